"""The `tdem` command line and the scenario-run API built on it.

This is the application layer: it is the one module of the package that joins dsl (scenario files),
the engine (tdem.World, tdem.simulation) and viz (the Rerun recording). The engine modules never
import dsl or viz.

    tdem run SCENARIO.yaml --out DIR [--set key.path=value ...] [--arch cpu|cuda] [--threads N] [--no-recording]
    tdem validate SCENARIO.yaml [--set ...]
    tdem view OUT_DIR [--print-command]
    tdem schema
    tdem mesh-test SCENARIO.yaml [--set ...] [--width 1.0] [--length 0.5] [--direction along|across]
                   [--speed V] [--damping 0.5]
                   [--out DIR]   (uniaxial tensile test of the scenario's drapery mesh)
    tdem compare | diagnose | calibrate SCENARIO.yaml MEASURED.csv --out DIR   (tdem/app/measure/cli.py)
    tdem sweep SWEEP.yaml --out DIR [--scheduler ADDRESS] [--workers N] [--batch N] [--csv]
    tdem sweep-compare WITH_DIR WITHOUT_DIR [--out DIR]

Bad input exits with code 2 and one paragraph naming the file, line and key; an unstable run stops
with code 2 and a message naming dt and the critical dt, keeping what it had written.
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from tdem.app.progress import SimulatedTime

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_BROKEN_PIPE = 141
"""The reader of the output went away (`tdem schema | head`): 128 + SIGPIPE, as a shell reports
a tool that SIGPIPE stopped."""


@dataclass
class RunOutcome:
    summary: dict
    out_dir: Path
    exit_code: int
    message: str = ""


def _print_error(message: str) -> None:
    sys.stderr.write(f"tdem: error: {message}\n")


def _bad_input_errors() -> tuple[type[Exception], ...]:
    """What a command raises for bad input (a scenario or measurement file, an option, an output
    folder, a missing device): main prints its one paragraph and exits 2. Imported only while an
    exception is matched (an except clause is evaluated then), so a command starts no faster or
    slower for it."""
    import dsl
    from tdem.app.measure.cli import BadInput
    from tdem.app.sweeps import SweepError
    from tdem.backend import BackendUnavailable
    from viz.viewer import ViewerError

    return dsl.ScenarioError, BackendUnavailable, SweepError, BadInput, ViewerError


def warn_impacts_lost(count: int, capacity: int, missing_from: str) -> None:
    """The warning of a run (or of the model runs of a comparison) whose impact log was full when
    ``count`` impacts ended: they are missing from ``missing_from``."""
    if count:
        sys.stderr.write(f"tdem: warning: {count} impacts ended while the impact log was full ({capacity} "
                         f"rows between two samples) and are missing from {missing_from}; sample more "
                         "often (output.every)\n")


def run_scenario(scenario_path: str | os.PathLike, out_dir: str | os.PathLike, overrides=(),
                 arch: str = "cpu", recording: bool = True, progress: bool | None = None,
                 quiet: bool = False, cache=None, threads: int | None = None) -> RunOutcome:
    """Run one scenario file into out_dir (trajectory.csv, summary.json, events.csv, recording.rrd),
    its world built by tdem.app.assembly (effects, drapery installation, monitors).

    Raises dsl.ScenarioError for bad input (before anything is written). An unstable run does not
    raise: its outcome has exit_code 2, status "diverged" in the summary and the kept output.
    cache: a tdem.app.assembly.WorldCache to reuse compiled worlds across calls (tests, scripts).
    threads: Taichi's CPU threads (tdem.backend.init; None: its default, one per core).
    """
    import tdem
    from tdem import simulation
    from tdem.app.assembly import assemble
    from tdem.app.output import remove_stale, write_json_atomic
    from tdem.backend import actual_arch, recorded_cpu_threads

    folder = []  # a bad --out is refused before the World compiles, bad input before --out is made
    a = assemble(scenario_path, overrides, arch=arch, cache=cache, threads=threads,
                 before_world=lambda: folder.append(output_folder(out_dir)))
    compiled, world, model = a.compiled, a.world, a.model
    out = folder[0]
    a.install(quiet=quiet, progress=progress)
    obs = a.monitors(out, recording=recording)
    if world.dt > world.critical.dt and not quiet:
        sys.stderr.write(f"tdem: warning: dt = {world.dt:.4g} s is above the critical time step "
                         f"{world.critical.dt:.4g} s; the run may become unstable\n")
    if not quiet:
        fx = ", ".join(e.name for e in world.effects if e.enabled)
        sys.stderr.write(
            f"tdem: {compiled.name}: {model.body_count} bodies, {model.sphere_count} spheres, "
            f"{model.facet_count} facets; dt = {world.dt:.4g} s (critical {world.critical.dt:.4g} s), "
            f"{int(round(compiled.duration / world.dt))} steps{f'; effects: {fx}' if fx else ''}"
            f"{f'; stepped by a team of {world.team} threads' if world.team > 1 else ''}\n")
    status, message, exit_code = "completed", "", EXIT_OK
    bar = SimulatedTime(compiled.name, compiled.duration, enabled=None if progress is None else progress)
    wall0 = time.perf_counter()
    result = None
    try:
        result = a.run(obs.all, stop=obs.stop, progress=bar)
    except simulation.Diverged as exc:
        status, message, exit_code = "diverged", str(exc), EXIT_BAD_INPUT
    finally:
        bar.close()
        obs.close()
    wall = time.perf_counter() - wall0
    if result is not None and not quiet:
        warn_impacts_lost(result.impacts_lost, world.impacts.capacity, "events.csv")

    stats, monitor = obs.stats, obs.monitor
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
        "cpu_threads": recorded_cpu_threads(),
        "team": world.team,  # threads stepping this World together (1: one thread; tdem.World)
        "parameters": compiled.effective,
        "effects": {e.name: {"active": e.enabled, **{k: list(v) if isinstance(v, tuple) else v
                                                     for k, v in e.values.items()}} for e in world.effects},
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
        "impacts_lost": result.impacts_lost if result else None,
        "energy": {
            "initial": e_first,
            "final": e_last,
            "max_drift": drift,
            "max_drift_relative_to_released": (drift / released) if (drift is not None and released > 0) else None,
        },
        "broadphase": world.grid.stats(),
        "blocks": monitor.summarize(stats.per_block(model.body_names), compiled.bodies),
        "gauges": monitor.gauge_summary(),
        "drapery": None if obs.drapery is None else {
            **obs.drapery.summary(model.wire_count),
            "installation": vars(a.installation)},
        "stop": {"when": list(compiled.stop.when), "stopped_early": bool(
            result is not None and world.step_count < int(round(compiled.duration / world.dt)))},
    }
    written = obs.written + ["summary.json"]
    summary["outputs"] = written
    write_json_atomic(out / "summary.json", summary)
    remove_stale(out, written, OUTPUT_NAMES)
    return RunOutcome(summary, out, exit_code, message)


OUTPUT_NAMES = ("trajectory.csv", "events.csv", "recording.rrd", "summary.json")
"""What `tdem run` writes into its folder (summary.json lists those of each run)."""


def output_folder(path) -> Path:
    """The --out folder, created and checked writable (tdem.app.output.prepare_output_folder); a
    ScenarioError naming --out when it cannot hold the outputs."""
    import dsl
    from tdem.app.output import OutputFolderError, prepare_output_folder

    try:
        return prepare_output_folder(path)
    except OutputFolderError as exc:
        raise dsl.ScenarioError(str(exc), file="--out") from None


def _cmd_run(args) -> int:
    from tdem.app.assembly import process_worlds

    outcome = run_scenario(args.scenario, args.out, args.set or (), arch=args.arch,
                           recording=not args.no_recording, cache=process_worlds(), threads=args.threads)
    if outcome.exit_code != EXIT_OK:
        _print_error(outcome.message)
        return outcome.exit_code
    s = outcome.summary
    written = [n for n in OUTPUT_NAMES if (outcome.out_dir / n).exists()]  # (what is there, said so)
    sys.stderr.write(f"tdem: {s['steps']} steps, {s['simulated_time']:.3f} s simulated in "
                     f"{s['wall_time']:.1f} s; wrote {outcome.out_dir}/{', '.join(written)}\n")
    for name, b in s["blocks"].items():
        run_out = "left the model" if b["run_out"] is None else f"{b['run_out']:.2f} m"
        sys.stderr.write(f"  {name}: final position [{', '.join(f'{v:.2f}' for v in b['final_position'])}] m, "
                         f"run-out {run_out}, peak speed {b['peak_speed']:.2f} m/s, "
                         f"peak kinetic energy {b['peak_kinetic_energy'] / 1e3:.2f} kJ\n")
    return EXIT_OK


def _cmd_validate(args) -> int:
    from dsl.sweep import is_sweep_file, load_sweep

    if not args.set and is_sweep_file(args.scenario):  # a sweep file: check it as a sweep
        from tdem.app import sweeps

        sweep = load_sweep(args.scenario)
        sweeps.plan(sweep)  # every run's scenario and time step, as tdem sweep checks them
        print(f"{args.scenario}: ok — sweep '{sweep.tree['sweep']}', {len(sweep.runs)} runs")
        return EXIT_OK
    from tdem.app.assembly import effect_classes, load, planned_steps

    scenario, compiled = load(args.scenario, args.set or ())
    steps = planned_steps(scenario, compiled)
    effect_classes(compiled)  # plugins load and their parameters are in bounds
    m = compiled.model
    print(f"{args.scenario}: ok — scenario '{compiled.name}', {m.body_count} bodies, "
          f"{m.sphere_count} spheres, {m.facet_count} facets, {compiled.duration:g} s, {steps} steps")
    return EXIT_OK


def _cmd_view(args) -> int:
    from viz.viewer import open_viewer, viewer_command

    if args.print_command:
        import shlex

        print(shlex.join(viewer_command(args.out_dir)))
        return EXIT_OK
    return open_viewer(args.out_dir)


def _cmd_sweep(args) -> int:
    from tdem.app import sweeps

    try:
        df = sweeps.run(args.sweep, args.out, workers=args.workers, scheduler=args.scheduler,
                        batch=args.batch, arch=args.arch, csv=True if args.csv else None,
                        plots=False if args.no_plots else None, quiet=False,
                        max_runs=args.max_runs)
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
    from tdem.app import sweeps

    try:
        eff = sweeps.compare(args.with_dir, args.without_dir, args.out)
    except (OSError, KeyError, ValueError) as exc:
        _print_error(f"cannot compare {args.with_dir} with {args.without_dir}: {exc}")
        return EXIT_BAD_INPUT
    out = args.out or args.with_dir

    def f(x):
        return "n/a" if x is None else f"{x:.3g}"

    for g, e in eff["gauges"].items():
        r = e["kinetic_energy"]["p95"]["reduction"]
        sys.stderr.write(f"  gauge {g}: P95 kinetic energy reduced by "
                         f"{'n/a' if r is None else f'{r * 100:.0f} %'}, crossing probability "
                         f"{f(e['probability']['without'])} -> {f(e['probability']['with'])}\n")
        v, z = e.get("speed", {}).get("mean"), e.get("crossing_zone", {}).get("y_extent")
        if v and z:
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
    from tdem.app.output import write_csv_atomic
    from tdem.panel_test import equivalent_curve, pull

    from tdem.app.assembly import effect_classes

    if (args.speed is not None and not args.speed > 0) or not 0.0 <= args.damping < 1.0:
        _print_error(f"tdem mesh-test: --speed must be > 0 m/s and --damping in [0, 1) (got "
                     f"{args.speed}, {args.damping})")
        return EXIT_BAD_INPUT
    try:
        # the scenario is read and checked by the one assembly path, its effects too (a broken
        # plugin fails here as in every command); the flat panel of a lab tensile test is pulled
        # without them (no gravity, no drag: the mesh's own response)
        scenario = dsl.load(args.scenario, overrides=args.set or ())
        effect_classes(scenario)  # (a panel's scenario may have no slope: it is not compiled whole)
        panel = tensile_panel(scenario, width=args.width, length=args.length, direction=args.direction,
                              local_damping=args.damping)
    except ValueError as exc:  # (not a ScenarioError, which main reports as it stands)
        _print_error(f"{args.scenario}: {exc}")
        return EXIT_BAD_INPUT
    tdem.init(args.arch, threads=args.threads)  # (a missing device or a busy Taichi: before --out is made)
    out = output_folder(args.out) if args.out else None  # checked before the long pull
    spec = panel.spec
    print(f"tdem mesh-test: {spec.pattern} mesh, opening {spec.opening:g} m, wire "
          f"{spec.wire.diameter * 1e3:g} mm; panel {panel.width:.3g} m wide (the width the clamp "
          f"carries) x {panel.length:.3g} m between clamps, pulled {args.direction}; "
          f"{len(panel.pulled) + len(panel.clamped)} of its {panel.model.body_count} nodes in the "
          f"clamps, "
          f"{panel.wire_count} wires")
    curve = pull(panel.model, panel.pulled, panel.length, panel.width, panel.direction,
                 speed=args.speed)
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


THREADS_HELP = ("CPU threads (default: one per core, which other processes may share); chosen, the run "
                "owns them and a world from 256 spheres steps as a team of them (tdem.backend)")


def add_threads_option(parser) -> None:
    """--threads N of a command that runs worlds (tdem.backend.init's threads)."""
    parser.add_argument("--threads", type=_count(1), default=None, metavar="N", help=THREADS_HELP)


def versions() -> str:
    """tdem's version and the Taichi it runs on (read from the installed packages' metadata, so
    without importing Taichi)."""
    from importlib.metadata import PackageNotFoundError, version

    import tdem

    try:
        taichi = version("taichi")
    except PackageNotFoundError:
        taichi = "not installed"
    return f"tdem {tdem.__version__} (taichi {taichi})"


@functools.lru_cache(maxsize=1)
def build_parser() -> argparse.ArgumentParser:
    """The `tdem` command line, built once per process (10 ms of argparse; a sweep script or a test
    that calls main() many times would build it each time). Parsing leaves the parser unchanged."""
    p = _Parser(prog="tdem", description="3-D DEM rockfall simulator (Thoeni et al. 2014 model) on Taichi")
    p.add_argument("--version", action="version", version=versions())
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    r = sub.add_parser("run", help="run a scenario: writes trajectory.csv, summary.json, recording.rrd")
    r.add_argument("scenario", help="scenario YAML file")
    r.add_argument("--out", required=True, help="output folder (created if missing)")
    r.add_argument("--set", action="append", metavar="KEY.PATH=VALUE",
                   help="override a scenario value, e.g. --set blocks.0.release.velocity=[2,0,0]")
    r.add_argument("--arch", choices=["cpu", "cuda"], default="cpu", help="Taichi backend (default cpu)")
    add_threads_option(r)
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
    mt.add_argument("--speed", type=float, default=None, help="clamp speed once ramped up from "
                    "rest [m/s] (default: strain rate 0.1 /s, as YADE's net tensile example)")
    mt.add_argument("--damping", type=float, default=0.5, help="local damping of the nodes [-] "
                    "(default 0.5, as YADE's net tensile example)")
    mt.add_argument("--out", default=None, help="folder for mesh_test.csv (created if missing)")
    mt.add_argument("--arch", choices=["cpu", "cuda"], default="cpu", help="Taichi backend (default cpu)")
    add_threads_option(mt)
    mt.set_defaults(func=_cmd_mesh_test)
    from tdem.app.measure.cli import add_parsers as _measure_parsers

    _measure_parsers(sub)  # compare, diagnose, calibrate
    return p


def main(argv=None) -> int:
    # stdout carries tdem's own output (a schema, a validation line, a sweep table), which Taichi's
    # banner at its import would precede; `tdem --version` names the Taichi version instead
    os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")
    args = build_parser().parse_args(argv)
    try:
        code = int(args.func(args))
        sys.stdout.flush()  # (here, so that a closed pipe is caught below, not at the exit's flush)
        return code
    except BrokenPipeError:
        # nothing more to say to a reader that is gone; stdout goes to devnull so that the
        # interpreter's own flush at exit does not raise again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except _bad_input_errors() as exc:
        _print_error(str(exc))
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
