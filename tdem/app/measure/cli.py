"""`tdem compare / diagnose / calibrate`: the model against measurements (application layer, like
tdem/app/cli.py: it joins dsl, the engine and viz).

    tdem compare   SCENARIO MEASURED --out DIR                       compare.json, compare.txt, recording.rrd
    tdem diagnose  SCENARIO MEASURED --out DIR [--plugin FILE ...]   diagnosis.json, diagnosis.txt
    tdem calibrate SCENARIO MEASURED --params effects.air_drag.cd,... --out DIR
                                                                     calibration.json, calibration.png,
                                                                     calibrated.yaml, recording.rrd
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tdem.app.cli import EXIT_OK, add_threads_option, warn_impacts_lost
from tdem.app.measure.models import BaseParameters, ScenarioModels


class BadInput(Exception):
    """A measurement file or an option of compare / diagnose / calibrate that cannot be used (exit 2)."""


@dataclass
class Setup:
    scenario: object
    compiled: object
    world: object
    trials: object
    meas: object
    index: dict
    candidates: list
    masses: dict
    radii: dict
    installer: object = None

    @property
    def has_drapery(self) -> bool:
        return self.compiled.drapery is not None


class _EffectsOnly:
    """What --params needs of the World, before it is built: its effects by name."""

    def __init__(self, classes):
        self.effects = [_Declared(cls, spec) for cls, spec in classes]

    def effect(self, name):
        for e in self.effects:
            if e.name == name:
                return e
        raise KeyError(name)


class _Declared:
    """An effect class with its scenario values, not yet built (no Taichi fields)."""

    def __init__(self, cls, spec):
        self.name, self.params, self.fit = cls.name, cls.params, cls.fit
        self.values = {p: s.default for p, s in cls.params.items()}
        self.values.update(spec.get("params", {}))


def prepare(scenario_path, measured_path, overrides=(), plugins=(), candidates: bool = False,
            crossings_path=None, params=None, threads: int | None = None) -> Setup:
    """Load the scenario (its effects on), the candidate effects (off), one World for all trials
    (a drapery is installed again after every reset), the measurement and optionally a measured
    gauge-crossing table; the World comes from tdem.app.assembly, as every command's does.
    Raises dsl.ScenarioError or BadInput."""
    import tdem
    from tdem.app import assembly
    from tdem.app.comparison import Trials
    from tdem.app.measurement import MeasurementError, load, load_crossings
    from tdem.effects.base import body_bounding_radius

    scenario, compiled = assembly.load(scenario_path, overrides)
    assembly.planned_steps(scenario, compiled)  # a run that cannot end is bad input here too
    classes, cand = assembly.effect_classes(compiled, candidates=candidates, plugins=plugins)
    model = compiled.model
    release = {n: model.body_position[i] for i, n in enumerate(model.body_names)}
    try:
        meas = load(measured_path, bodies=list(compiled.block_names), release=release)
    except MeasurementError as exc:
        raise BadInput(str(exc)) from None
    if meas.t_max > compiled.duration + 0.5:
        raise BadInput(f"{measured_path}: the measurement runs to t = {meas.t_max:g} s but the scenario "
                       f"stops at duration = {compiled.duration:g} s; run it longer, e.g. "
                       f"--set duration={np.ceil(meas.t_max + 0.5):g}")
    for w in meas.warnings:
        sys.stderr.write(f"tdem: warning: {w}\n")
    if params is not None:  # --params / --bounds of calibrate, checked before the World is built
        parse_params(params[0], Setup(scenario, compiled, _EffectsOnly(classes), None, meas, {}, cand, {}, {}),
                     params[1])
    if crossings_path is not None:
        try:
            meas.crossings = load_crossings(crossings_path, list(compiled.block_names),
                                            [g.name for g in compiled.gauges])
        except MeasurementError as exc:
            raise BadInput(str(exc)) from None
    # the World (kernel compilation, seconds) only once the inputs are known to be good; a
    # command before it in this process may have left one of this layout (assembly.process_worlds)
    tdem.init("cpu", threads=threads)  # (threads: tdem.backend.init; a drapery's trials step as a team)
    world, _ = assembly.process_worlds().get(compiled, classes)
    a = assembly.Assembly(scenario, compiled, world, classes, assembly.free_blocks(compiled), cand)
    index = {n: model.body_names.index(n) for n in meas.tracks}
    radius = body_bounding_radius(model)
    installer = a.reinstaller()
    trials = Trials(world, compiled.duration, compiled.output_every, after_reset=installer,
                    gauges=compiled.gauges, watch=sorted(index.values()))
    return Setup(scenario, compiled, world, trials, meas,
                 index, cand, {n: float(model.body_mass[i]) for n, i in index.items()},
                 {n: float(radius[i]) for n, i in index.items()}, installer)


def _write_json(path: Path, data) -> None:
    from tdem.app.output import write_json_atomic

    write_json_atomic(path, data)


def _impacts_lost(setup: Setup, data: dict) -> None:
    """The impacts the model runs lost (their impact log full) into the report, and a warning:
    those contacts are missing from the phases the comparison is split into."""
    data["impacts_lost"] = setup.trials.impacts_lost
    warn_impacts_lost(setup.trials.impacts_lost, setup.world.impacts.capacity,
                      "the model runs' slope contacts, and so from the phases compared")


def _record(setup: Setup, path: Path, settings=None, extra=None) -> None:
    """Run once more with a recording: model and measurement side by side with the residual."""
    from viz.observer import RecordingObserver

    rec = RecordingObserver(path, setup.compiled.model, gauges=setup.compiled.gauges, comparison=True,
                            scene=(setup.compiled.name, "comparison"))
    track = setup.trials.run(settings, observers=[rec])
    offset = extra.get("offset", 0.0) if extra else 0.0
    from tdem.app.comparison import model_at

    for body, tr in setup.meas.tracks.items():
        b = setup.index[body]
        rec.recording.log_measured(b, tr.t + offset, tr.position, simulated=model_at(track, b, tr.t + offset))
    if extra and extra.get("series"):
        import rerun as rr

        s = rec.recording.stream
        for k, v in enumerate(extra["series"]):
            s.set_time("iteration", sequence=k)
            s.log("plots/calibration/rmse", rr.Scalars(v))
    rec.close()
    return track


# ------------------------------------------------------------------ compare
def compare_table(rep: dict) -> str:
    from tdem.app.comparison import PHASES

    out = [f"time offset {rep['time_offset']:+.3f} s (model time = measured time + offset); "
           f"position RMSE {rep['position_rmse']:.4f} m"]
    for body, b in rep["bodies"].items():
        out += ["", f"{body}: {b['samples']} samples, t {b['t_range'][0]:.2f}-{b['t_range'][1]:.2f} s",
                f"  position RMSE {b['position_rmse']:.4f} m, max {b['position_max']:.4f} m at t = "
                f"{b['position_max_at']:.2f} s; speed RMSE {b['speed_rmse']:.3f} m/s",
                f"  run-out measured {b['run_out_measured']:.2f} m, model {b['run_out_model']:.2f} m "
                f"(error {b['run_out_error']:+.2f} m)",
                f"  {'phase':16s} {'time s':>7} {'RMSE m':>8} {'growth m':>9} {'share':>6}"]
        for name in PHASES:
            p = b["by_phase"][name]
            if p["samples"] == 0:
                continue
            out.append(f"  {name:16s} {p['time']:7.2f} {p['rmse']:8.4f} {p['error_growth']:+9.4f} "
                       f"{p['growth_share']:6.0%}")
        if b["impacts"]:
            # where each impact is (the model's contact point): a surface that rebounds otherwise
            # than the rest shows as the impacts there whose measured e parts from the model's
            out.append(f"  {'impact at t':>12} {'at x, y, z m':>20} {'model e':>8} {'measured e':>10} {'direction':>9}")
            for im in b["impacts"]:
                me = im.get("measured_ratio")
                meas_e = "         -" if me is None else f"{me:10.3f}"
                direction = "        -" if me is None else f"{im['direction_error_deg']:8.1f}°"
                at = ", ".join(f"{c:.1f}" for c in im["position"])
                out.append(f"  {im['t_start']:12.3f} {at:>20} {im['model_ratio'] or 0:8.3f} {meas_e} {direction}")
        if b.get("gauges"):
            out.append(f"  {'gauge':10s} {'#':>2} {'t meas s':>8} {'t model s':>9} {'dt s':>7} "
                       f"{'v meas':>7} {'v model':>7} {'dv m/s':>7} {'KE meas J':>10} {'KE model J':>10} "
                       f"{'dKE':>6}  measured from")
            for gq in b["gauges"]:
                def f(v, w, p):
                    return " " * (w - 1) + "-" if v is None else f"{v:{w}.{p}f}"
                dke = ("     -" if gq["kinetic_energy_error"] is None or not gq["kinetic_energy_measured"]
                       else f"{gq['kinetic_energy_error'] / gq['kinetic_energy_measured']:+6.0%}")
                out.append(f"  {gq['gauge']:10s} {gq['crossing']:2d} {f(gq['t_measured'], 8, 3)} "
                           f"{f(gq['t_model'], 9, 3)} {f(gq['arrival_error'], 7, 3)} "
                           f"{f(gq['speed_measured'], 7, 2)} {f(gq['speed_model'], 7, 2)} "
                           f"{f(gq['speed_error'], 7, 2)} {f(gq['kinetic_energy_measured'], 10, 0)} "
                           f"{f(gq['kinetic_energy_model'], 10, 0)} {dke}  "
                           f"{gq['source'] or gq['note']}")
        out.append(f"  where it fails (most error growth in: {b['fails_most_in']}):")
        for w in b["where_it_fails"]:
            x, y, z = w["model_position"]
            out.append(f"    t {w['t_from']:.2f}-{w['t_to']:.2f} s, {w['phase']}, at ({x:.1f}, {y:.1f}, {z:.1f}) m: "
                       f"error grows {w['growth_rate'] * 100:.1f} cm/s to {w['error_at_end']:.3f} m")
    return "\n".join(out)


def cmd_compare(args) -> int:
    from tdem.app.comparison import compare

    setup = prepare(args.scenario, args.measured, args.set or (), crossings_path=args.crossings,
                    threads=args.threads)
    out = _output_folder(args.out)
    track = setup.trials.run()
    offset = _offset(args, track, setup)
    model = setup.compiled.model
    rep = compare(track, setup.meas, setup.index, offset, model.gravity, has_drapery=setup.has_drapery,
                  masses=setup.masses, gauges=setup.compiled.gauges, slope=(model.vertices, model.facets))
    rep["scenario"], rep["measurement"] = str(args.scenario), str(args.measured)
    _impacts_lost(setup, rep)
    _write_json(out / "compare.json", rep)
    text = compare_table(rep)
    (out / "compare.txt").write_text(text + "\n")
    if not args.no_recording:
        _record(setup, out / "recording.rrd", extra={"offset": offset})
    print(text)
    return EXIT_OK


def _output_folder(path) -> Path:
    from tdem.app.cli import output_folder

    return output_folder(path)  # --out: an existing file or an unwritable folder is bad input


def _offset(args, track, setup) -> float:
    from tdem.app.comparison import estimate_offset

    if args.time_offset == "auto":
        return estimate_offset(track, setup.meas, setup.index)
    try:
        return float(args.time_offset)
    except ValueError:
        raise BadInput(f"--time-offset must be 'auto' or a number of seconds, got {args.time_offset!r}") from None


# ------------------------------------------------------------------ diagnose
def misfit_parameters(setup: Setup, overrides=()):
    """The base model's own uncertain parameters for diagnose's parameter-misfit rival: per
    contact law of a block with the slope (not the drapery), its restitution (or damping ratio),
    friction angle and normal stiffness, and the local damping of each block group, with search
    ranges about the scenario's values; and use_parameters(values), which recompiles the scenario
    with them and gives its parameters to the trials' World (None: the scenario's own), and whose
    model_for(values) gives that Model for a population of trials (tdem.app.measure.models)."""
    from tdem.app.fitting import BaseParameter

    out = []
    for pair, law in (setup.scenario.tree.get("contacts") or {}).items():
        if "drapery" in pair or not isinstance(law, dict):
            continue
        key = f"contacts.{pair}"
        damping = law.get("damping") or {}
        if "restitution" in damping:
            e = float(damping["restitution"])
            out.append(BaseParameter(f"{key}.damping.restitution", e, max(0.02, e - 0.3), min(0.98, e + 0.3),
                                     (0.1, 0.8, "rock restitution")))
        elif "ratio" in damping:
            z = float(damping["ratio"])
            out.append(BaseParameter(f"{key}.damping.ratio", z, max(0.0, z - 0.3), min(0.95, z + 0.3)))
        if "friction_deg" in law:
            f = float(law["friction_deg"])
            out.append(BaseParameter(f"{key}.friction_deg", f, max(1.0, f - 10.0), min(85.0, f + 10.0),
                                     (15.0, 50.0, "rock friction angles"), "deg"))
        if "kn" in law:
            k = float(law["kn"])
            out.append(BaseParameter(f"{key}.kn", k, k / 4.0, k * 4.0, None, "N/m", log=True))
    # the blocks' Cundall local damping: none on a falling rock in the paper, but a code the data
    # came from may have had it on (YADE's NewtonIntegrator: 0.2 in many of its scripts), and it
    # slows a flight's fall as no effect here does (it scales only what loads the body)
    m = setup.compiled.model
    for g in dict.fromkeys(int(m.body_group[m.body_names.index(n)]) for n in setup.compiled.block_names):
        d = float(m.group_local_damping[g])
        out.append(BaseParameter(f"groups.{m.group_names[g]}.local_damping", d, 0.0, min(0.9, d + 0.3),
                                 (0.0, 0.2, "Cundall local damping of a block (none in the paper)")))
    use_parameters = BaseParameters(ScenarioModels(setup, overrides))
    return out, use_parameters


def cmd_diagnose(args) -> int:
    from tdem.app.diagnosis import diagnose, table

    setup = prepare(args.scenario, args.measured, args.set or (), plugins=args.plugin or (), candidates=True,
                    threads=args.threads)
    if not setup.candidates:
        raise BadInput("no candidate effect left to try: the scenario already enables every built-in effect")
    out = _output_folder(args.out)
    from tdem.app.progress import Count

    sys.stderr.write(f"tdem: diagnosing {len(setup.candidates)} candidate effects "
                     f"({', '.join(setup.candidates)}) on one World\n")
    params, use = misfit_parameters(setup, args.set or ())
    # a bar over the model runs (their number depends on what the data ask for: no total)
    with Count("diagnosing", None, "trial") as bar:
        trial = setup.trials.run

        def counted(*a, **kw):
            result = trial(*a, **kw)
            bar.step()
            return result

        setup.trials.run = counted
        try:
            diag = diagnose(setup.trials, setup.candidates, setup.meas, setup.index, setup.masses,
                            setup.radii, setup.compiled.model.gravity, has_drapery=setup.has_drapery,
                            max_evaluations=args.max_evaluations, offset=_diagnose_offset(args),
                            parameters=params, use_parameters=use, log=bar.write)
        finally:
            setup.trials.run = trial
    diag["scenario"], diag["measurement"] = str(args.scenario), str(args.measured)
    _impacts_lost(setup, diag)
    _write_json(out / "diagnosis.json", diag)
    text = table(diag)
    (out / "diagnosis.txt").write_text(text + "\n")
    print(text)
    return EXIT_OK


def _diagnose_offset(args):
    if args.time_offset == "auto":
        return None
    try:
        return float(args.time_offset)
    except ValueError:
        raise BadInput(f"--time-offset must be 'auto' or a number of seconds, got {args.time_offset!r}") from None


# ------------------------------------------------------------------ calibrate
def parse_params(text: str, setup: Setup, bounds=()) -> list:
    """--params (comma-separated keys) -> [FitKey]; BadInput naming the key that cannot be fitted."""
    from dsl.schema import SCENARIO
    from tdem.app.measure.params import KeyError_, parse_bounds, resolve

    try:
        bmap = parse_bounds(bounds)
        keys = [resolve(k, setup.scenario, setup.world, bmap, SCENARIO) for k in text.split(",") if k.strip()]
    except KeyError_ as exc:
        raise BadInput(str(exc)) from None
    if not keys:
        raise BadInput("--params names no parameter")
    if len({k.text for k in keys}) != len(keys):
        raise BadInput(f"--params names a key twice: {text}")
    return keys


class Calibration:
    """The trials of a calibration: effect keys are set on the World, scenario keys recompile the
    scenario (with --set overrides) and hand its parameters to the same World."""

    def __init__(self, setup: Setup, keys, overrides=()):
        self.setup, self.keys, self.overrides = setup, keys, list(overrides)
        self.base = {c: None for c in setup.candidates}
        self.start = {k.effect: dict(setup.trials.baseline[k.effect][1]) for k in keys if k.kind == "effect"}
        self.models = ScenarioModels(setup, self.overrides)
        self._model_for = None

    def settings(self, x) -> dict:
        s = dict(self.base)
        vals = {n: dict(v) for n, v in self.start.items()}
        for k, v in zip(self.keys, x):
            if k.kind != "effect":
                continue
            if k.component is None:
                vals[k.effect][k.param] = float(v)
            else:
                vec = list(vals[k.effect][k.param])
                vec[k.component] = float(v)
                vals[k.effect][k.param] = tuple(vec)
        s.update(vals)
        return s

    def scenario_overrides(self, x) -> list[str]:
        return [f"{k.override}={float(v)!r}" for k, v in zip(self.keys, x) if k.kind == "scenario"]

    def model_for(self, x):
        """The TrialModel of the scenario keys' values x (None: no scenario key, the Model in
        use); dsl.ScenarioError where the scenario refuses a value."""
        extra = self.scenario_overrides(x)
        return self.models.model_for(extra) if extra else None

    def use(self, x) -> None:
        """Give the World the model of the scenario keys' values x (nothing for effect keys)."""
        extra = self.scenario_overrides(x)
        if not extra or extra == self._model_for:
            return
        try:
            self.models.use(extra)
        except ValueError as exc:
            raise BadInput(f"--params: {exc}") from None
        self._model_for = extra

    def run(self, x, observers=()):
        self.use(x)
        return self.setup.trials.run(self.settings(x), observers=observers)


def cmd_calibrate(args) -> int:
    import dsl
    from tdem.app.comparison import estimate_offset, residuals, rmse

    setup = prepare(args.scenario, args.measured, args.set or (), plugins=args.plugin or (), candidates=True,
                    params=(args.params, args.bounds), threads=args.threads)
    keys = parse_params(args.params, setup, args.bounds)
    out = _output_folder(args.out)
    cal = Calibration(setup, keys, args.set or ())
    x_start = np.array([k.start for k in keys])
    base = setup.trials.run(cal.base)
    offset = _offset(args, base, setup)
    rmse0 = rmse(residuals(base, setup.meas, setup.index, offset).reshape(-1, 3))
    lo = np.array([k.lower for k in keys])
    hi = np.array([k.upper for k in keys])
    history = []
    sys.stderr.write(f"tdem: calibrating {', '.join(f'{k.text} in [{k.lower:g}, {k.upper:g}]' for k in keys)}"
                     f"; start RMSE {rmse0:.4f} m\n")

    from tdem.app.progress import Count

    budget = args.max_evaluations or 30 * len(keys)
    bar = Count("calibrating", budget, "trial")

    def cost(x):
        x = np.clip(np.atleast_1d(x), lo, hi)
        bar.step()
        try:
            track = cal.run(x)
        except dsl.ScenarioError as exc:  # a value the scenario refuses counts as a failed trial
            bar.write(f"  refused: {exc}")
            history.append((x.tolist(), 1e3))
            return 1e3
        tau = estimate_offset(track, setup.meas, setup.index) if args.time_offset == "auto" else offset
        r = residuals(track, setup.meas, setup.index, tau)
        e = rmse(r.reshape(-1, 3)) if track.status == "completed" and np.all(np.isfinite(r)) else 1e3
        history.append((x.tolist(), e))
        best = min(h[1] for h in history)
        bar.write(f"  iteration {len(history):3d}: " + ", ".join(f"{v:.5g}" for v in x)
                  + f"  RMSE {e:.4f} m  (best {best:.4f})")
        return e

    def ahead(points):
        """The trials at points run as one population (Trials.run_population), a scenario key's
        each on its own Model, so that cost() then finds them done."""
        try:
            models = [cal.model_for(x) for x in points]
        except dsl.ScenarioError:  # (a value refused: cost reports it, one by one)
            return
        setup.trials.run_population([cal.settings(x) for x in points], models)

    with bar:
        if len(keys) == 1:
            # a scan of five points over the bounds first, then Brent in the bracket of the best:
            # Brent alone over the whole range stopped at a local minimum (cd 36.7 where the data
            # of the YADE corpus need 9.9, benchmarks/bench_diagnose.py)
            scan_then_brent(cost, ahead, np.array(x_start, float), 0, lo, hi, max(budget - SCAN_POINTS, 3))
        else:
            several(cost, ahead, x_start, lo, hi, budget)
    best_x, best_e = min(history, key=lambda h: h[1])
    fitted = {k.text: float(v) for k, v in zip(keys, best_x)}
    report = {"scenario": str(args.scenario), "measurement": str(args.measured), "time_offset": offset,
              "rmse_before": rmse0, "rmse_after": best_e, "rmse_cut": 1 - best_e / rmse0 if rmse0 else 0.0,
              "fitted": fitted, "start": {k.text: k.start for k in keys},
              "bounds": {k.text: [k.lower, k.upper] for k in keys},
              "iterations": [{"x": h[0], "rmse": h[1]} for h in history]}
    _impacts_lost(setup, report)
    _write_json(out / "calibration.json", report)
    _plot(history, rmse0, out / "calibration.png", list(fitted))
    write_calibrated(setup.scenario, Path(args.scenario), cal.settings(best_x), keys, out / "calibrated.yaml",
                     list(args.set or ()) + cal.scenario_overrides(best_x))
    if not args.no_recording:
        cal.use(best_x)
        _record(setup, out / "recording.rrd", cal.settings(best_x),
                {"offset": offset, "series": [h[1] for h in history]})
    print(f"calibrated {', '.join(f'{k} = {v:.5g}' for k, v in fitted.items())}: position RMSE "
          f"{rmse0:.4f} -> {best_e:.4f} m ({report['rmse_cut']:.0%} less) in {len(history)} runs; wrote "
          f"{out}/calibration.json, calibration.png, calibrated.yaml"
          + ("" if args.no_recording else ", recording.rrd"))
    return EXIT_OK


SCAN_POINTS = 5
"""points of the scan across a parameter's bounds before Brent searches the bracket of the best"""


def scan_then_brent(cost, ahead, x, k: int, lo, hi, brent_steps: int, span=None) -> tuple[np.ndarray, float]:
    """Parameter k of x alone, the others held: SCAN_POINTS evenly over [lo[k], hi[k]] (or over
    `span`, a part of it), run ahead as one population, then Brent in the bracket of the best
    scan point. Returns x with parameter k at the best value tried, and its cost (cost: x ->
    RMSE)."""
    from scipy.optimize import minimize_scalar

    a0, b0 = span if span is not None else (lo[k], hi[k])
    grid = np.linspace(a0, b0, SCAN_POINTS)

    def at(v):
        y = np.array(x, float)
        y[k] = v
        return y

    ahead([at(v) for v in grid])
    tried = {float(v): cost(at(v)) for v in grid}
    i = int(np.argmin([tried[float(v)] for v in grid]))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]

    def f(v):
        tried[float(v)] = cost(at(v))
        return tried[float(v)]

    minimize_scalar(f, bounds=(a, b), method="bounded",
                    options={"xatol": 1e-3 * (hi[k] - lo[k]), "maxiter": brent_steps})
    v = min(tried, key=tried.get)
    return at(v), tried[v]


def several(cost, ahead, x_start, lo, hi, budget: int) -> None:
    """Several parameters: sweeps of scan_then_brent over each in turn (the first over each
    whole range, later ones over a quarter of it about the value found), until a sweep gains
    under 1 % or the budget is spent, then Powell from the best with what is left. (Powell
    alone, from the scenario's values, stopped at 0.94 m on YADE tracks of a drag of cd 5
    against a wind of 4 m/s, where these sweeps reach 0.068 m with cd 5.27 and a wind of 3.71:
    a wind is nothing until there is a drag, and its line searches never left the first valley.)"""
    from scipy.optimize import minimize

    calls = {"n": 0}

    def counted(x):
        calls["n"] += 1
        return cost(x)

    x = np.clip(np.array(x_start, float), lo, hi)
    best = counted(x)
    per = SCAN_POINTS + 5
    sweep = 0
    while budget - calls["n"] >= per * len(x):
        before = best
        for k in range(len(x)):
            span = None
            if sweep:
                half = 0.125 * (hi[k] - lo[k])
                span = (max(lo[k], x[k] - half), min(hi[k], x[k] + half))
            y, e = scan_then_brent(counted, ahead, x, k, lo, hi, per - SCAN_POINTS, span)
            if e < best:
                x, best = y, e
        sweep += 1
        if best > 0.99 * before:
            break
    left = budget - calls["n"]
    if left >= 2 * len(x):
        minimize(counted, x, method="Powell", bounds=list(zip(lo, hi)),
                 options={"maxfev": left, "xtol": 1e-3, "ftol": 1e-5})


def _plot(history, rmse0, path: Path, labels) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    e = np.array([h[1] for h in history])
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=100)
    ax.plot(np.arange(1, e.size + 1), e, "o-", ms=3, label="trial")
    ax.plot(np.arange(1, e.size + 1), np.minimum.accumulate(e), "-", lw=2, label="best so far")
    ax.axhline(rmse0, color="grey", ls="--", lw=1, label="before calibration")
    ax.set_xlabel("iteration (model run)")
    ax.set_ylabel("position RMSE [m]")
    ax.set_yscale("log")
    ax.set_title("calibrating " + ", ".join(labels), fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def write_calibrated(scenario, path: Path, settings: dict, keys, out: Path, overrides=()) -> None:
    """The scenario with the calibrated effects enabled and set, file paths made absolute."""
    import yaml

    from dsl.overrides import apply_overrides
    from dsl.yamlsource import load_yaml_file

    data, source = load_yaml_file(path)
    data = apply_overrides(data, source, list(overrides)) if overrides else data
    base = Path(scenario.base_dir)

    def absolute(x):
        if isinstance(x, dict):
            return {k: absolute(v) for k, v in x.items()}
        if isinstance(x, list):
            return [absolute(v) for v in x]
        if isinstance(x, str) and ("/" in x or "." in x) and (base / x).is_file() and not Path(x).is_absolute():
            return str((base / x).resolve())
        return x

    data = absolute(dict(data))
    effect_names = {k.effect for k in keys if k.kind == "effect"}
    if not effect_names:
        out.write_text(f"# calibrated by `tdem calibrate` from {path}\n" + yaml.safe_dump(data, sort_keys=False))
        return
    effects = data.setdefault("effects", {}) or {}
    data["effects"] = effects
    for name in effect_names:
        vals = settings[name]
        plugin = next((p for p in effects.get("plugins", []) or []
                       if p.get("name") == name or _plugin_name(base, p) == name), None)
        clean = {k: (list(v) if isinstance(v, tuple) else v) for k, v in vals.items()}
        if plugin is not None:
            plugin["params"] = clean
        elif name in _builtin_names():
            effects[name] = clean
    header = (f"# calibrated by `tdem calibrate` from {path}\n")
    out.write_text(header + yaml.safe_dump(data, sort_keys=False))


def _builtin_names():
    from tdem.effects import BUILTIN

    return set(BUILTIN)


def _plugin_name(base, p):
    from tdem.effects import load_plugin

    try:
        return load_plugin(Path(base) / p["file"], p.get("name")).name
    except ValueError:
        return None


def add_parsers(sub) -> None:
    common = []
    for name, func, help_ in (("compare", cmd_compare, "compare the model with a measured track"),
                              ("diagnose", cmd_diagnose, "rank candidate effects by how much of the residual each explains"),
                              ("calibrate", cmd_calibrate, "fit effect parameters to a measured track")):
        p = sub.add_parser(name, help=help_)
        p.add_argument("scenario", help="scenario YAML file")
        p.add_argument("measured", help="measurement CSV: t,body,x,y,z[,vx,vy,vz]")
        p.add_argument("--out", required=True, help="output folder (created if missing)")
        p.add_argument("--set", action="append", metavar="KEY.PATH=VALUE", help="override a scenario value")
        p.add_argument("--time-offset", default="auto",
                       help="model time = measured time + offset [s]; 'auto' (default) estimates it")
        if name != "compare":
            p.add_argument("--plugin", action="append", metavar="FILE", help="an effect plugin file to try too")
            p.add_argument("--max-evaluations", type=int, default=6 if name == "diagnose" else None,
                           help="Brent steps per fitted parameter after its scan (diagnose) or model runs in "
                                "all (calibrate; default 30 per parameter)")
        if name == "calibrate":
            p.add_argument("--params", required=True,
                           help="comma-separated keys to fit: effects.<effect>.<parameter>[.<component>] "
                                "or any numeric scenario value in --set syntax (e.g. "
                                "contacts.block-slope.damping.restitution, blocks[0].release.velocity[0])")
            p.add_argument("--bounds", action="append", metavar="KEY=LO:HI",
                           help="search range of a --params key (needed where the schema gives none)")
        if name == "compare":
            p.add_argument("--crossings", metavar="CSV",
                           help="measured gauge crossings: gauge,body,t[,speed] (light barriers, radar)")
        if name != "diagnose":
            p.add_argument("--no-recording", action="store_true", help="do not write recording.rrd")
        add_threads_option(p)
        p.set_defaults(func=func)  # bad input (ScenarioError, BadInput) is reported by tdem.app.cli.main
        common.append(p)
