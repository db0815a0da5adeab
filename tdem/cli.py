"""The `tdem` command line and the scenario-run API built on it.

This is the application layer: it is the one module of the package that joins dsl (scenario files),
the engine (tdem.World, tdem.simulation) and viz (the Rerun recording). The engine modules never
import dsl or viz.

    tdem run SCENARIO.yaml --out DIR [--set key.path=value ...] [--arch cpu|cuda] [--no-recording]
    tdem validate SCENARIO.yaml [--set ...]
    tdem view OUT_DIR [--print-command]
    tdem schema
    tdem mesh-test SCENARIO.yaml [--set ...] [--width 1.0] [--length 0.5] [--direction along|across]
                   [--out DIR]   (uniaxial tensile test of the scenario's drapery mesh)
    tdem compare | diagnose | calibrate SCENARIO.yaml MEASURED.csv --out DIR   (tdem/measure/cli.py)
    tdem sweep SWEEP.yaml --out DIR [--scheduler ADDRESS] [--workers N] [--batch N] [--csv]
    tdem sweep-compare WITH_DIR WITHOUT_DIR [--out DIR]

Bad input exits with code 2 and one paragraph naming the file, line and key; an unstable run stops
with code 2 and a message naming dt and the critical dt, keeping what it had written.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from tdem.progress import SimulatedTime

EXIT_OK = 0
EXIT_BAD_INPUT = 2


class RecordingObserver:
    """Feeds samples to a viz.recording.Recording written beside its final name, renamed on close.

    Blocks are logged as poses with their plots; the impacts each sample carries become events; the
    drapery's node bodies (the ends of the model's wires) are drawn as wires, coloured by tension /
    rupture force when the sample carries the wire state (``Sample.wires``: a dict with ``tension``
    (W,) [N], ``broken`` (W,) and optionally ``anchor_forces`` (A,3) [N], anchors in node order)."""

    def __init__(self, path: Path, model, dt: float | None = None, gauges=(), scene: tuple[str, ...] = (),
                 comparison: bool = False):
        import numpy as np

        from viz.recording import Recording, application_id

        self.path = path
        self.part = path.with_name(path.name + ".part")
        wires = np.asarray(getattr(model, "wire_nodes", np.zeros((0, 2))), dtype=np.int64).reshape(-1, 2)
        self.nodes = np.unique(wires)  # drapery node bodies
        bodies = np.setdiff1d(np.arange(model.body_count), self.nodes)
        gauges = list(gauges or ())
        self.recording = Recording(self.part, model, application_id(*scene), dt=dt, bodies=bodies,
                                   drapery=self.nodes.size > 0, gauges=bool(gauges), comparison=comparison)
        self.recording.log_static()
        self._gauges_drawn = False
        if gauges:
            self.log_gauges(gauges)
        if self.nodes.size:
            self.wires = np.searchsorted(self.nodes, wires)  # wire ends as indices into self.nodes
            c = np.asarray(model.wire_curve, dtype=np.int64)
            last = np.asarray(model.curve_points, dtype=np.int64)[c] - 1
            self.rupture_force = np.asarray(model.curve_force)[c, last]
            anchors = np.flatnonzero(np.asarray(model.body_fixed)[self.nodes] != 0)
            self.recording.log_drapery_static(anchors, model.body_position[self.nodes])

    def on_sample(self, s) -> None:
        rec = self.recording
        rec.log_sample(s.time, s.step, s.position, s.orientation, s.velocity, s.angular_velocity, s.energy)
        impacts = getattr(s, "impacts", None)
        if impacts is not None and len(impacts):
            if self.nodes.size:  # mesh nodes touching the slope are not rockfall impacts
                import numpy as np

                impacts = impacts[~np.isin(impacts[:, 0].astype(np.int64), self.nodes)]
            rec.log_impacts(impacts)
        if self.nodes.size:
            state = getattr(s, "wires", None) or {}
            tension = state.get("tension")
            ratio = None if tension is None else tension / self.rupture_force
            rec.log_drapery(s.time, s.step, s.position[self.nodes], self.wires, ratio, state.get("broken"),
                            state.get("anchor_forces"))

    def log_gauges(self, gauges) -> None:
        """Draw gauges (tdem.gauges.Gauge objects or {name, kind, points} dicts), once."""
        if not self._gauges_drawn:
            self.recording.log_gauges(gauges)
            self._gauges_drawn = True

    def log_crossings(self, crossings) -> None:
        """Log gauge crossings (tdem.gauges.Crossing objects or dicts) as events."""
        self.recording.log_gauge_crossings(crossings)

    def close(self) -> None:
        self.recording.close()
        os.replace(self.part, self.path)


@dataclass
class RunOutcome:
    summary: dict
    out_dir: Path
    exit_code: int
    message: str = ""


def _print_error(message: str) -> None:
    sys.stderr.write(f"tdem: error: {message}\n")


def run_scenario(scenario_path: str | os.PathLike, out_dir: str | os.PathLike, overrides=(),
                 arch: str = "cpu", recording: bool = True, progress: bool | None = None,
                 quiet: bool = False) -> RunOutcome:
    """Run one scenario file into out_dir (trajectory.csv, summary.json, recording.rrd).

    Raises dsl.ScenarioError for bad input (before anything is written). An unstable run does not
    raise: its outcome has exit_code 2, status "diverged" in the summary and the kept output.
    """
    import dsl
    import tdem
    from tdem import simulation
    from tdem.events import RockfallMonitor
    from tdem.backend import actual_arch
    from tdem.output import BlockStatistics, TrajectoryWriter, remove_stale, write_json_atomic

    import numpy as np

    scenario = dsl.load(scenario_path, overrides=list(overrides))
    compiled = dsl.compile(scenario)
    planned_steps(scenario, compiled)  # a run that cannot end: refused before Taichi starts
    tdem.init(arch)
    from tdem.world import World

    model = compiled.model
    try:
        world = World(model, dt=compiled.timestep, safety=compiled.safety or 0.2)
    except ValueError as exc:
        raise scenario.error(("timestep",), str(exc)) from None

    out = output_folder(out_dir)
    block_set = set(compiled.block_names)
    blocks = [b for b in range(model.body_count) if not model.body_fixed[b] and model.body_names[b] in block_set]
    installation = None
    drapery_monitor = None
    if compiled.drapery is not None:
        from tdem.drapery_monitor import DraperyMonitor
        from tdem.installation import install

        inst = compiled.drapery["install"]
        if not quiet:
            sys.stderr.write(f"tdem: installing the drapery ({len(compiled.drapery['nodes'])} nodes, "
                             f"{model.wire_count} wires): settling under gravity...\n")
        with SimulatedTime("installing the drapery", inst["max_time"],
                           enabled=None if progress is None else progress) as settling:
            try:
                installation = install(world, compiled.drapery["nodes"],
                                       np.asarray(blocks, dtype=np.int64),
                                       kinetic_threshold=inst["kinetic_threshold"],
                                       max_time=inst["max_time"], use_cache=inst["cache"],
                                       progress=settling)
            except RuntimeError as exc:  # the mesh blew up while settling
                raise scenario.error(("timestep",), f"{exc} (dt = {world.dt:.4g} s, critical "
                                     f"{world.critical.dt:.4g} s)") from None
        if not quiet:
            how = "from the cache" if installation.from_cache else (
                f"in {installation.simulated_time:.2f} s simulated ({installation.wall_time:.1f} s)")
            sys.stderr.write(f"tdem: drapery installed {how}"
                             f"{'' if installation.settled else ' (NOT settled: max_time reached)'}\n")
        drapery_monitor = DraperyMonitor(compiled.drapery["rupture_force"], world.anchor_bodies)
    writer = TrajectoryWriter(out / "trajectory.csv", model.body_names, blocks)
    stats = BlockStatistics(model.body_mass, model.body_principal_inertia, blocks)
    monitor = RockfallMonitor(model, model.body_names, blocks, compiled.gauges, compiled.stop)
    observers = [writer, stats, monitor]
    if drapery_monitor is not None:
        observers.append(drapery_monitor)
        monitor.event_sources = [drapery_monitor.events]
    # One Rerun application id per scenario: the viewer gives every recording of an id the layout and
    # camera of the first one it opened, so runs of one scenario share them, other scenarios get theirs.
    rec = (RecordingObserver(out / "recording.rrd", model, gauges=compiled.gauges,
                             scene=(compiled.name,)) if recording else None)
    if rec is not None:
        observers.append(rec)
    if world.dt > world.critical.dt and not quiet:
        sys.stderr.write(f"tdem: warning: dt = {world.dt:.4g} s is above the critical time step "
                         f"{world.critical.dt:.4g} s; the run may become unstable\n")
    if not quiet:
        sys.stderr.write(
            f"tdem: {compiled.name}: {model.body_count} bodies, {model.sphere_count} spheres, "
            f"{model.facet_count} facets; dt = {world.dt:.4g} s (critical {world.critical.dt:.4g} s), "
            f"{int(round(compiled.duration / world.dt))} steps\n")
    status, message, exit_code = "completed", "", EXIT_OK
    bar = SimulatedTime(compiled.name, compiled.duration, enabled=None if progress is None else progress)
    wall0 = time.perf_counter()
    result = None
    try:
        result = simulation.run(world, compiled.duration, compiled.output_every, observers, progress=bar,
                                stop=monitor.stop)
    except simulation.Diverged as exc:
        status, message, exit_code = "diverged", str(exc), EXIT_BAD_INPUT
    finally:
        bar.close()
        writer.close()
        monitor.write_events(out / "events.csv")
        if rec is not None:
            if hasattr(rec, "log_gauges") and compiled.gauges:
                rec.log_gauges(compiled.gauges)
                rec.log_crossings(monitor.gauges.crossings)
            rec.close()
    wall = time.perf_counter() - wall0

    e_first = stats.first.energy if stats.first else {}
    e_last = stats.last.energy if stats.last else {}
    released = 0.0
    if stats.first is not None and stats.last is not None:
        released = abs(e_first.get("potential", 0.0) - e_last.get("potential", 0.0)) + e_first.get("kinetic", 0.0)
    drift = result.max_energy_drift if result else None
    summary = {
        "scenario": compiled.name,
        "source": str(scenario_path),
        "status": status,
        "message": message,
        "tdem_version": tdem.__version__,
        "arch": actual_arch(),
        "parameters": compiled.effective,
        "dt": world.dt,
        "critical_dt": world.critical.dt,
        "dt_safety": world.dt / world.critical.dt if world.critical.dt > 0 else None,
        "steps": world.step_count,
        "simulated_time": world.time,
        "duration": compiled.duration,
        "wall_time": wall,
        "steps_per_second": world.step_count / wall if wall > 0 else None,
        "output_every": compiled.output_every,
        "samples": result.samples if result else None,
        "energy": {
            "initial": e_first,
            "final": e_last,
            "max_drift": drift,
            "max_drift_relative_to_released": (drift / released) if (drift is not None and released > 0) else None,
        },
        "broadphase": world.grid.stats(),
        "blocks": monitor.summarize(stats.per_block(model.body_names), compiled.bodies),
        "gauges": monitor.gauge_summary(),
        "drapery": None if drapery_monitor is None else {
            **drapery_monitor.summary(model.wire_count),
            "installation": vars(installation)},
        "stop": {"when": list(compiled.stop.when), "stopped_early": bool(
            result is not None and world.step_count < int(round(compiled.duration / world.dt)))},
    }
    written = ["trajectory.csv", "events.csv"] + (["recording.rrd"] if rec is not None else []) + \
        ["summary.json"]
    summary["outputs"] = written
    write_json_atomic(out / "summary.json", summary)
    remove_stale(out, written, OUTPUT_NAMES)
    return RunOutcome(summary, out, exit_code, message)


OUTPUT_NAMES = ("trajectory.csv", "events.csv", "recording.rrd", "summary.json")
"""What `tdem run` writes into its folder (summary.json lists those of each run)."""


def output_folder(path) -> Path:
    """The --out folder, created and checked writable (tdem.output.prepare_output_folder); a
    ScenarioError naming --out when it cannot hold the outputs."""
    import dsl
    from tdem.output import OutputFolderError, prepare_output_folder

    try:
        return prepare_output_folder(path)
    except OutputFolderError as exc:
        raise dsl.ScenarioError(str(exc), file="--out") from None


def planned_steps(scenario, compiled) -> int:
    """The time steps of the scenario's run, as tdem.World chooses its step (the fixed dt, or
    safety x the critical step of the Model and its wires), without starting Taichi; a
    ScenarioError at the key to change (duration, timestep, output.every) for a run that cannot
    be done (tdem.simulation.check_run_length), shared by tdem run and tdem validate."""
    from tdem.simulation import RunTooLong, check_run_length
    from tdem.timestep import critical_timestep

    model = compiled.model
    wires = None
    if model.wire_count:  # (tdem.wires loads Taichi: only for a model with wires)
        from tdem.wires import node_wire_stiffness

        wires = node_wire_stiffness(model)
    critical = critical_timestep(model, wires).dt
    fixed = compiled.timestep is not None
    if fixed:
        dt = compiled.timestep
    elif critical == float("inf"):
        raise scenario.error(("timestep",), "no contact can happen, so no automatic time step: "
                             "give a fixed dt (timestep: {dt: ...})")
    else:
        dt = (compiled.safety or 0.2) * critical
    try:
        return check_run_length(compiled.duration, dt, compiled.output_every,
                                None if fixed else critical, dt_fixed=fixed)
    except RunTooLong as exc:
        raise scenario.error(tuple(exc.key.split(".")), str(exc)) from None


def _cmd_run(args) -> int:
    import dsl

    from tdem.backend import BackendUnavailable

    try:
        outcome = run_scenario(args.scenario, args.out, args.set or (), arch=args.arch,
                               recording=not args.no_recording)
    except (dsl.ScenarioError, BackendUnavailable) as exc:
        _print_error(str(exc))
        return EXIT_BAD_INPUT
    if outcome.exit_code != EXIT_OK:
        _print_error(outcome.message)
        return outcome.exit_code
    s = outcome.summary
    sys.stderr.write(f"tdem: {s['steps']} steps, {s['simulated_time']:.3f} s simulated in "
                     f"{s['wall_time']:.1f} s; wrote {outcome.out_dir}/trajectory.csv, summary.json"
                     f"{', recording.rrd' if not args.no_recording else ''}\n")
    for name, b in s["blocks"].items():
        run_out = "left the model" if b["run_out"] is None else f"{b['run_out']:.2f} m"
        sys.stderr.write(f"  {name}: final position [{', '.join(f'{v:.2f}' for v in b['final_position'])}] m, "
                         f"run-out {run_out}, peak speed {b['peak_speed']:.2f} m/s, "
                         f"peak kinetic energy {b['peak_kinetic_energy'] / 1e3:.2f} kJ\n")
    return EXIT_OK


def _cmd_validate(args) -> int:
    import dsl
    from dsl.sweep import is_sweep_file, load_sweep

    if not args.set and is_sweep_file(args.scenario):  # a sweep file: check it as a sweep
        from tdem import sweeps

        try:
            sweep = load_sweep(args.scenario)
            sweeps.plan(sweep)  # every run's scenario and time step, as tdem sweep checks them
        except dsl.ScenarioError as exc:
            _print_error(str(exc))
            return EXIT_BAD_INPUT
        print(f"{args.scenario}: ok — sweep '{sweep.tree['sweep']}', {len(sweep.runs)} runs")
        return EXIT_OK
    try:
        scenario = dsl.load(args.scenario, overrides=args.set or ())
        compiled = dsl.compile(scenario)
        steps = planned_steps(scenario, compiled)
    except dsl.ScenarioError as exc:
        _print_error(str(exc))
        return EXIT_BAD_INPUT
    m = compiled.model
    print(f"{args.scenario}: ok — scenario '{compiled.name}', {m.body_count} bodies, "
          f"{m.sphere_count} spheres, {m.facet_count} facets, {compiled.duration:g} s, {steps} steps")
    return EXIT_OK


def _cmd_view(args) -> int:
    from viz.viewer import ViewerError, open_viewer, viewer_command

    try:
        if args.print_command:
            import shlex

            print(shlex.join(viewer_command(args.out_dir)))
            return EXIT_OK
        return open_viewer(args.out_dir)
    except ViewerError as exc:
        _print_error(str(exc))
        return EXIT_BAD_INPUT


def _cmd_sweep(args) -> int:
    import dsl
    from tdem import sweeps
    from tdem.backend import BackendUnavailable

    try:
        df = sweeps.run(args.sweep, args.out, workers=args.workers, scheduler=args.scheduler,
                        batch=args.batch, arch=args.arch, csv=True if args.csv else None,
                        plots=False if args.no_plots else None, quiet=False,
                        max_runs=args.max_runs)
    except dsl.ScenarioError as exc:
        _print_error(str(exc))
        return EXIT_BAD_INPUT
    except BackendUnavailable as exc:
        _print_error(str(exc))
        return EXIT_BAD_INPUT
    except sweeps.SweepError as exc:
        _print_error(str(exc))
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        _print_error(f"interrupted: finished runs are in {args.out}/runs; run the same command "
                     "again to continue")
        return 130
    runs = df.drop_duplicates("run_id") if len(df) else df
    failed = int((runs["status"] != "ok").sum()) if len(runs) else 0
    sys.stderr.write(f"tdem sweep: {len(runs)} runs ({failed} failed), {len(df)} releases; wrote "
                     f"{args.out}/results.parquet, hazard.json\n")
    return EXIT_OK


def _cmd_sweep_compare(args) -> int:
    from tdem import sweeps

    try:
        eff = sweeps.compare(args.with_dir, args.without_dir, args.out)
    except (OSError, KeyError, ValueError) as exc:
        _print_error(f"cannot compare {args.with_dir} with {args.without_dir}: {exc}")
        return EXIT_BAD_INPUT
    out = args.out or args.with_dir
    for g, e in eff["gauges"].items():
        r = e["kinetic_energy"]["p95"]["reduction"]
        sys.stderr.write(f"  gauge {g}: P95 kinetic energy reduced by "
                         f"{'n/a' if r is None else f'{r * 100:.0f} %'}, crossing probability "
                         f"{e['probability']['without']} -> {e['probability']['with']}\n")
        v, z = e.get("speed", {}).get("mean"), e.get("crossing_zone", {}).get("y_extent")
        if v and z:
            f = lambda x: "n/a" if x is None else f"{x:.3g}"  # noqa: E731
            sys.stderr.write(f"    mean speed {f(v['without'])} -> {f(v['with'])} m/s; crossing zone "
                             f"P5-P95 width in y {f(z['without'])} -> {f(z['with'])} m\n")
    sys.stderr.write(f"tdem sweep-compare: wrote {out}/efficiency.json\n")
    return EXIT_OK


def _cmd_schema(args) -> int:
    import json

    import dsl

    print(json.dumps(dsl.json_schema(), indent=2))
    return EXIT_OK


def _cmd_mesh_test(args) -> int:
    import numpy as np

    import dsl
    import tdem
    from dsl.mesh_test import tensile_panel
    from tdem.backend import BackendUnavailable
    from tdem.output import write_csv_atomic
    from tdem.panel_test import equivalent_curve, pull

    try:
        panel = tensile_panel(dsl.load(args.scenario, overrides=args.set or ()), width=args.width,
                              length=args.length, direction=args.direction)
    except dsl.ScenarioError as exc:
        _print_error(str(exc))
        return EXIT_BAD_INPUT
    except ValueError as exc:
        _print_error(f"{args.scenario}: {exc}")
        return EXIT_BAD_INPUT
    try:
        out = output_folder(args.out) if args.out else None  # checked before the long pull
        tdem.init(args.arch)
    except (dsl.ScenarioError, BackendUnavailable) as exc:
        _print_error(str(exc))
        return EXIT_BAD_INPUT
    spec = panel.spec
    print(f"tdem mesh-test: {spec.pattern} mesh, opening {spec.opening:g} m, wire "
          f"{spec.wire.diameter * 1e3:g} mm; panel {panel.width:.3g} m wide (the width the clamp "
          f"carries) x {panel.length:.3g} m between clamps, pulled {args.direction}; "
          f"{len(panel.pulled) + len(panel.clamped)} of its {panel.model.body_count} nodes in the "
          f"clamps, "
          f"{panel.wire_count} wires")
    curve = pull(panel.model, panel.pulled, panel.length, panel.width, panel.direction)
    rows = np.unique(np.append(np.round(np.linspace(0, len(curve.strain) - 1, 14)).astype(int),
                               curve.peak_index))  # ~15 rows, the peak among them
    print(f"{'strain':>8} {'displacement m':>15} {'kN/m':>8} {'broken':>7}")
    for i in rows:
        print(f"{curve.strain[i]:8.3f} {curve.displacement[i]:15.4f} "
              f"{curve.force_per_width[i] / 1e3:8.2f} {curve.broken[i]:7d}")
    print(f"peak {curve.peak / 1e3:.1f} kN/m at strain {curve.strain_at_peak:.3f} (displacement "
          f"{curve.displacement_at_peak:.3f} m), {curve.broken[-1]} wires broken")
    if curve.peak > 0:
        eq = equivalent_curve(curve)
        # strains in positional decimals (YAML 1.1 reads 1e-05 as a string), forces in N/m
        points = ", ".join(f"[{np.format_float_positional(e, 4, unique=False, fractional=False)}, "
                           f"{f:.0f}]" for e, f in eq)
        print("for an equivalent square mesh (drapery.pattern: square, any opening), its wire:")
        print(f"  curve: [{points}]")
        print("  curve_units: force_per_width")
    if out is not None:
        write_csv_atomic(out / "mesh_test.csv", {
            "strain": curve.strain, "displacement": curve.displacement,
            "force_per_width": curve.force_per_width, "broken": curve.broken})
        print(f"wrote {out / 'mesh_test.csv'}")
    return EXIT_OK


def _count(minimum: int):
    """argparse type: an integer >= minimum (a count of workers, runs, a batch size)."""

    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'") from None
        if n < minimum:
            raise argparse.ArgumentTypeError(f"must be {minimum} or more, got {n}")
        return n

    parse.__name__ = "count"
    return parse


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # usage errors are bad input too: exit 2 with one line
        self.print_usage(sys.stderr)
        _print_error(message)
        sys.exit(EXIT_BAD_INPUT)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="tdem", description="3-D DEM rockfall simulator (Thoeni et al. 2014 model) on Taichi")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    r = sub.add_parser("run", help="run a scenario: writes trajectory.csv, summary.json, recording.rrd")
    r.add_argument("scenario", help="scenario YAML file")
    r.add_argument("--out", required=True, help="output folder (created if missing)")
    r.add_argument("--set", action="append", metavar="KEY.PATH=VALUE",
                   help="override a scenario value, e.g. --set blocks.0.release.velocity=[2,0,0]")
    r.add_argument("--arch", choices=["cpu", "cuda"], default="cpu", help="Taichi backend (default cpu)")
    r.add_argument("--no-recording", action="store_true", help="do not write recording.rrd")
    r.set_defaults(func=_cmd_run)
    v = sub.add_parser("validate", help="check a scenario (or sweep) file without running it")
    v.add_argument("scenario")
    v.add_argument("--set", action="append", metavar="KEY.PATH=VALUE")
    v.set_defaults(func=_cmd_validate)
    w = sub.add_parser("view", help="open OUT_DIR/recording.rrd in the Rerun viewer")
    w.add_argument("out_dir", metavar="OUT_DIR", help="a folder written by tdem run --out")
    w.add_argument("--print-command", action="store_true", help="print the viewer command instead of running it")
    w.set_defaults(func=_cmd_view)
    sw = sub.add_parser("sweep", help="run a parameter sweep / Monte Carlo study (continues an "
                        "interrupted one): results.parquet, hazard.json, plots/")
    sw.add_argument("sweep", help="sweep YAML file (see docs/sweep-reference.md)")
    sw.add_argument("--out", required=True, help="output folder (created if missing; an existing "
                    "one of the same sweep is continued)")
    sw.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler, e.g. "
                    "tcp://10.0.0.5:8786 (default: a local cluster)")
    sw.add_argument("--workers", type=_count(0), default=None, help="local cluster worker processes "
                    "(default: the CPU count); 0 runs in this process without Dask")
    sw.add_argument("--batch", type=_count(1), default=None, help="runs per world (default: the sweep "
                    "file's batch)")
    sw.add_argument("--csv", action="store_true", help="also write results.csv")
    sw.add_argument("--no-plots", action="store_true", help="do not write plots/*.png")
    sw.add_argument("--max-runs", type=_count(0), default=None, help="start at most this many runs now")
    sw.add_argument("--arch", choices=["cpu", "cuda"], default="cpu")
    sw.set_defaults(func=_cmd_sweep)
    sc = sub.add_parser("sweep-compare", help="drapery efficiency from a sweep with and one "
                        "without the drapery: efficiency.json and plots")
    sc.add_argument("with_dir", metavar="WITH_DIR")
    sc.add_argument("without_dir", metavar="WITHOUT_DIR")
    sc.add_argument("--out", default=None, help="output folder (default: WITH_DIR)")
    sc.set_defaults(func=_cmd_sweep_compare)
    s = sub.add_parser("schema", help="print the scenario JSON Schema")
    s.set_defaults(func=_cmd_schema)
    mt = sub.add_parser("mesh-test", help="uniaxial tensile test of the scenario's drapery mesh: "
                        "force per metre of width against strain, and the curve of an equivalent "
                        "square mesh")
    mt.add_argument("scenario", help="scenario YAML file with a drapery section")
    mt.add_argument("--set", action="append", metavar="KEY.PATH=VALUE",
                    help="override a scenario value, e.g. --set drapery.opening=0.08")
    mt.add_argument("--width", type=float, default=1.0, help="panel width across the pull [m] "
                    "(default 1.0)")
    mt.add_argument("--length", type=float, default=None, help="panel length along the pull, "
                    "clamp to clamp [m] (default 0.5, or 2.5 openings for a coarse mesh)")
    mt.add_argument("--direction", choices=["along", "across"], default="along",
                    help="pull along the panel's fall line (a hexagonal mesh's twists) or across it")
    mt.add_argument("--out", default=None, help="folder for mesh_test.csv (created if missing)")
    mt.add_argument("--arch", choices=["cpu", "cuda"], default="cpu", help="Taichi backend (default cpu)")
    mt.set_defaults(func=_cmd_mesh_test)
    from tdem.measure.cli import add_parsers as _measure_parsers

    _measure_parsers(sub)  # compare, diagnose, calibrate
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
