"""`tdem compare / diagnose / calibrate`: the model against measurements (application layer, like
tdem/cli.py: it joins dsl, the engine and viz).

    tdem compare   SCENARIO MEASURED --out DIR                       compare.json, compare.txt, recording.rrd
    tdem diagnose  SCENARIO MEASURED --out DIR [--plugin FILE ...]   diagnosis.json, diagnosis.txt
    tdem calibrate SCENARIO MEASURED --params effects.air_drag.cd,... --out DIR
                                                                     calibration.json, calibration.png,
                                                                     calibrated.yaml, recording.rrd
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tdem.cli import EXIT_BAD_INPUT, EXIT_OK, _print_error


class BadInput(Exception):
    pass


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


def prepare(scenario_path, measured_path, overrides=(), plugins=(), candidates: bool = False) -> Setup:
    """Load the scenario (its effects on), the candidate effects (off), one World for all trials,
    and the measurement. Raises dsl.ScenarioError or BadInput."""
    import dsl
    import tdem
    from tdem import effects as fx
    from tdem.comparison import Trials
    from tdem.effects.base import body_bounding_radius
    from tdem.measurement import MeasurementError, load

    scenario = dsl.load(scenario_path, overrides=list(overrides))
    compiled = dsl.compile(scenario)
    tdem.init("cpu")
    if compiled.drapery is not None:
        raise BadInput("compare/diagnose/calibrate do not handle scenarios with a drapery yet "
                       "(its installation is not part of World.reset)")
    effects = []
    for spec in dsl.effect_specs(scenario):
        try:
            cls = fx.load_plugin(spec["file"], spec["name"]) if spec["file"] else fx.builtin_class(spec["name"])
            effects.append(cls(spec["params"], active=True))
        except ValueError as exc:
            raise scenario.error(spec["key"], str(exc)) from None
    names = {e.name for e in effects}
    cand = []
    if candidates:
        for name in fx.BUILTIN:
            if name not in names:
                effects.append(fx.builtin_class(name)(active=False))
                cand.append(name)
        for p in plugins:
            try:
                cls = fx.load_plugin(p)
            except ValueError as exc:
                raise BadInput(str(exc)) from None
            if cls.name not in names and cls.name not in cand:
                effects.append(cls(active=False))
                cand.append(cls.name)
    from tdem.world import World

    model = compiled.model
    world = World(model, dt=compiled.timestep, safety=compiled.safety or 0.2, effects=effects)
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
    index = {n: model.body_names.index(n) for n in meas.tracks}
    radius = body_bounding_radius(model)
    return Setup(scenario, compiled, world, Trials(world, compiled.duration, compiled.output_every), meas,
                 index, cand, {n: float(model.body_mass[i]) for n, i in index.items()},
                 {n: float(radius[i]) for n, i in index.items()})


def _write_json(path: Path, data) -> None:
    from tdem.output import write_json_atomic

    write_json_atomic(path, data)


def _record(setup: Setup, path: Path, settings=None, extra=None) -> None:
    """Run once more with a recording: model and measurement side by side with the residual."""
    from tdem.cli import RecordingObserver

    rec = RecordingObserver(path, setup.compiled.model, gauges=setup.compiled.gauges, comparison=True,
                            scene=(setup.compiled.name, "comparison"))
    track = setup.trials.run(settings, observers=[rec])
    offset = extra.get("offset", 0.0) if extra else 0.0
    from tdem.comparison import model_at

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
    from tdem.comparison import PHASES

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
            out.append(f"  {'impact at t':>12} {'model e':>8} {'measured e':>10} {'direction':>9}")
            for im in b["impacts"]:
                me = im.get("measured_ratio")
                meas_e = "         -" if me is None else f"{me:10.3f}"
                direction = "        -" if me is None else f"{im['direction_error_deg']:8.1f}°"
                out.append(f"  {im['t_start']:12.3f} {im['model_ratio'] or 0:8.3f} {meas_e} {direction}")
        out.append(f"  where it fails (most error growth in: {b['fails_most_in']}):")
        for w in b["where_it_fails"]:
            x, y, z = w["model_position"]
            out.append(f"    t {w['t_from']:.2f}-{w['t_to']:.2f} s, {w['phase']}, at ({x:.1f}, {y:.1f}, {z:.1f}) m: "
                       f"error grows {w['growth_rate'] * 100:.1f} cm/s to {w['error_at_end']:.3f} m")
    return "\n".join(out)


def cmd_compare(args) -> int:
    from tdem.comparison import compare, estimate_offset

    setup = prepare(args.scenario, args.measured, args.set or ())
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    track = setup.trials.run()
    offset = _offset(args, track, setup)
    rep = compare(track, setup.meas, setup.index, offset, setup.compiled.model.gravity,
                  masses=setup.masses)
    rep["scenario"], rep["measurement"] = str(args.scenario), str(args.measured)
    _write_json(out / "compare.json", rep)
    text = compare_table(rep)
    (out / "compare.txt").write_text(text + "\n")
    if not args.no_recording:
        _record(setup, out / "recording.rrd", extra={"offset": offset})
    print(text)
    return EXIT_OK


def _offset(args, track, setup) -> float:
    from tdem.comparison import estimate_offset

    if args.time_offset == "auto":
        return estimate_offset(track, setup.meas, setup.index)
    try:
        return float(args.time_offset)
    except ValueError:
        raise BadInput(f"--time-offset must be 'auto' or a number of seconds, got {args.time_offset!r}") from None


# ------------------------------------------------------------------ diagnose
def cmd_diagnose(args) -> int:
    from tdem.diagnosis import diagnose, table

    setup = prepare(args.scenario, args.measured, args.set or (), plugins=args.plugin or (), candidates=True)
    if not setup.candidates:
        raise BadInput("no candidate effect left to try: the scenario already enables every built-in effect")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sys.stderr.write(f"tdem: diagnosing {len(setup.candidates)} candidate effects "
                     f"({', '.join(setup.candidates)}) on one World\n")
    diag = diagnose(setup.trials, setup.candidates, setup.meas, setup.index, setup.masses, setup.radii,
                    setup.compiled.model.gravity, max_evaluations=args.max_evaluations,
                    log=lambda s: sys.stderr.write(s + "\n"))
    diag["scenario"], diag["measurement"] = str(args.scenario), str(args.measured)
    _write_json(out / "diagnosis.json", diag)
    text = table(diag)
    (out / "diagnosis.txt").write_text(text + "\n")
    print(text)
    return EXIT_OK


# ------------------------------------------------------------------ calibrate
def parse_params(text: str, world) -> list[tuple[str, str, int | None]]:
    """'effects.air_drag.cd,effects.body_force.acceleration.1' -> [(effect, param, component)]."""
    out = []
    for key in [k.strip() for k in text.split(",") if k.strip()]:
        parts = key.split(".")
        if len(parts) not in (3, 4) or parts[0] != "effects":
            raise BadInput(f"--params: '{key}' is not an effect parameter; give effects.<effect>.<parameter> "
                           f"(a vector component as effects.<effect>.<parameter>.<0|1|2>)")
        try:
            eff = world.effect(parts[1])
        except KeyError:
            raise BadInput(f"--params: no effect '{parts[1]}'; effects: "
                           f"{', '.join(e.name for e in world.effects)}") from None
        if parts[2] not in eff.params:
            raise BadInput(f"--params: effect {parts[1]} has no parameter '{parts[2]}' "
                           f"(it has {', '.join(eff.params)})")
        prm = eff.params[parts[2]]
        comp = None
        if prm.size:
            if len(parts) != 4 or parts[3] not in [str(i) for i in range(prm.size)]:
                raise BadInput(f"--params: '{key}': {parts[2]} is a vector; name a component, e.g. {key}.0")
            comp = int(parts[3])
        elif len(parts) == 4:
            raise BadInput(f"--params: '{key}': {parts[2]} is a scalar")
        out.append((parts[1], parts[2], comp))
    if not out:
        raise BadInput("--params names no parameter")
    return out


def cmd_calibrate(args) -> int:
    from scipy.optimize import minimize, minimize_scalar

    from tdem.comparison import estimate_offset, residuals, rmse

    setup = prepare(args.scenario, args.measured, args.set or (), plugins=args.plugin or (), candidates=True)
    keys = parse_params(args.params, setup.world)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    trials = setup.trials
    base_settings = {c: None for c in setup.candidates}
    base = trials.run(base_settings)
    offset = _offset(args, base, setup)
    rmse0 = rmse(residuals(base, setup.meas, setup.index, offset).reshape(-1, 3))
    start = {}
    for name, p, comp in keys:
        vals = dict(trials.baseline[name][1])
        start[name] = vals
    lo = np.array([setup.world.effect(n).params[p].minimum for n, p, c in keys])
    hi = np.array([setup.world.effect(n).params[p].maximum for n, p, c in keys])

    def settings_of(x):
        s = dict(base_settings)
        vals = {n: dict(v) for n, v in start.items()}
        for (n, p, c), v in zip(keys, x):
            if c is None:
                vals[n][p] = float(v)
            else:
                vec = list(vals[n][p])
                vec[c] = float(v)
                vals[n][p] = tuple(vec)
        s.update(vals)
        return s

    history = []
    sys.stderr.write(f"tdem: calibrating {', '.join(f'{n}.{p}' + ('' if c is None else f'.{c}') for n, p, c in keys)}"
                     f"; start RMSE {rmse0:.4f} m\n")

    def cost(x):
        x = np.clip(np.atleast_1d(x), lo, hi)
        track = trials.run(settings_of(x))
        tau = estimate_offset(track, setup.meas, setup.index) if args.time_offset == "auto" else offset
        r = residuals(track, setup.meas, setup.index, tau)
        e = rmse(r.reshape(-1, 3)) if track.status == "completed" and np.all(np.isfinite(r)) else 1e3
        history.append((x.tolist(), e))
        best = min(h[1] for h in history)
        sys.stderr.write(f"  iteration {len(history):3d}: " + ", ".join(f"{v:.5g}" for v in x)
                         + f"  RMSE {e:.4f} m  (best {best:.4f})\n")
        return e

    if len(keys) == 1:
        minimize_scalar(lambda v: cost([v]), bounds=(lo[0], hi[0]), method="bounded",
                        options={"xatol": 1e-3 * (hi[0] - lo[0]), "maxiter": args.max_evaluations})
    else:
        x0 = np.clip([0.0 if lo_ < 0 < hi_ else lo_ + 0.05 * (hi_ - lo_) for lo_, hi_ in zip(lo, hi)], lo, hi)
        minimize(cost, x0, method="Powell", bounds=list(zip(lo, hi)),
                 options={"maxfev": args.max_evaluations, "xtol": 1e-3, "ftol": 1e-5})
    best_x, best_e = min(history, key=lambda h: h[1])
    best_settings = settings_of(best_x)
    fitted = {f"effects.{n}.{p}" + ("" if c is None else f".{c}"): v for (n, p, c), v in zip(keys, best_x)}
    report = {"scenario": str(args.scenario), "measurement": str(args.measured), "time_offset": offset,
              "rmse_before": rmse0, "rmse_after": best_e, "rmse_cut": 1 - best_e / rmse0 if rmse0 else 0.0,
              "fitted": fitted, "iterations": [{"x": h[0], "rmse": h[1]} for h in history]}
    _write_json(out / "calibration.json", report)
    _plot(history, rmse0, out / "calibration.png", list(fitted))
    write_calibrated(setup.scenario, Path(args.scenario), best_settings, keys, out / "calibrated.yaml",
                     args.set or ())
    if not args.no_recording:
        _record(setup, out / "recording.rrd", best_settings, {"offset": offset, "series": [h[1] for h in history]})
    print(f"calibrated {', '.join(f'{k} = {v:.5g}' for k, v in fitted.items())}: position RMSE "
          f"{rmse0:.4f} -> {best_e:.4f} m ({report['rmse_cut']:.0%} less) in {len(history)} runs; wrote "
          f"{out}/calibration.json, calibration.png, calibrated.yaml"
          + ("" if args.no_recording else ", recording.rrd"))
    return EXIT_OK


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
    effects = data.setdefault("effects", {}) or {}
    data["effects"] = effects
    for name in {n for n, _, _ in keys}:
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


def run_command(func, args) -> int:
    import dsl

    try:
        return func(args)
    except dsl.ScenarioError as exc:
        _print_error(str(exc))
        return EXIT_BAD_INPUT
    except BadInput as exc:
        _print_error(str(exc))
        return EXIT_BAD_INPUT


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
            p.add_argument("--max-evaluations", type=int, default=16 if name == "diagnose" else 30,
                           help="model runs per fitted effect (diagnose) or in all (calibrate)")
        if name == "calibrate":
            p.add_argument("--params", required=True,
                           help="comma-separated effects.<effect>.<parameter>[.<component>] to fit")
        if name != "diagnose":
            p.add_argument("--no-recording", action="store_true", help="do not write recording.rrd")
        p.set_defaults(func=lambda a, f=func: run_command(f, a))
        common.append(p)
