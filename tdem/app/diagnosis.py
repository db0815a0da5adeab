"""Which missing effect explains the residual between the model and measured tracks.

Every candidate effect is fitted to the data on one reused World (tdem.app.comparison.Trials), by fits
that cannot lose: the effect's null (its parameters at 0, the base model itself) is always a trial;
a coarse scan over the parameter's search range comes before a bounded Brent search in the bracket
around the best scan point; where the best sits on an end of the range the search goes on beyond it
(doubling the distance from the null) up to the parameter's hard bounds, and a value outside the
effect's physical range is reported as such, not refused. A vector effect is fitted component by
component (forward selection: a component is kept only when it lowers the Bayesian information
criterion by BIC_MIN), and the vertical part of a body force is gravity: it is fitted among the base
model's own parameters. The time offset between the measuring clock and the model is fitted with
every trial (no run: the model is only interpolated again), in a window taken from the release when
the measured tracks start at rest there.

Beside the effects stands their rival, "parameter misfit": the base model's own uncertain
parameters (restitution or damping, friction, stiffness, the blocks' local damping, gravity; a
coordinate search) fitted without any effect. Its RMSE is the structural floor, the best the base
model reaches with its parameters free; an effect explains the residual only when it cuts the RMSE
by EXPLAINS_CUT, lowers the BIC by BIC_MIN and beats that rival. The evidence is checked: the
residual removed by an effect must be in the phase where the effect acts (growth of the error by
phase, rebound ratios at impacts), the model-free signatures read from the data are set beside it,
every track's own optimum (from the same runs) must agree with the joint fit, the gain of the track
that gains most must not come at the other tracks' expense (one track's near miss of an edge is no
evidence), and each fitted value carries an uncertainty (the larger of the profile curvature and
the spread across tracks). Once an effect is accepted, the others are fitted again with it on (forward
selection), so two effects at once are found too; a further effect is taken only when all of its
evidence agrees (EXPLAINS_CUT_NEXT).

The fits are in tdem.app.fitting, the evidence weighed beside them in tdem.app.evidence; this module
chooses.
"""

from __future__ import annotations

import math

import numpy as np

from tdem.app.comparison import PHASES, noise_floor
from tdem.app.evidence import residual_evidence, signatures
from tdem.app.fitting import (BaseParameter, Evaluation, Knob, Objective, ScalarFit, bic_delta, effect_knobs,
                              fit_scalar, knob_settings, larger, profile_sigma, release_offset, track_optima)
from tdem.app.measurement import Measurement

EXPLAINS_CUT = 0.3
"""an effect explains the residual when it cuts the RMSE by at least this fraction (and lowers the
BIC by BIC_MIN, and beats the parameter-misfit rival)."""
EXPLAINS_CUT_NEXT = 0.1
"""the cut a further effect needs beside those selected (what is left may be mostly the model's
structure), with every piece of evidence bearing it out: a value clear of no effect, tracks that
agree, the other tracks no worse for the gain of its best one, the residual in its phase and,
where the data form a signature that reads the effect (tdem.app.evidence.signatures), that
signature."""
BIC_MIN = 10.0
"""a parameter, a vector component or an effect is kept only when it lowers the BIC by this much."""
LEFT_OVER = 10.0
"""what the selected effects (or, where none is, wrong parameters) leave, in noise floors, beyond
which the verdict says they explain only part of the residual and that what makes the rest is not
among the candidates: the effects the corpus hides leave 1.6-4.5 noise floors once found (the two
codes' own difference), and effects outside the candidates left 30-160 (YADE's local damping taken
for a drag or a rolling resistance, a wind for a body force; benchmarks/blind_corpus.py). Also
beyond it: a systematic part, sqrt(RMSE^2 - floor^2), larger than the blocks' mean radius (on data
five times noisier the wind's 0.46 m was 5.7 noise floors, and the path still a block off)."""
OFFSET_WINDOW = 1.0
"""[s] half-width of the time-offset search when the tracks do not start at their release."""

GRAVITY = ("body_force", "acceleration", 2)
"""the vertical body force, fitted as gravity among the base parameters"""


# ------------------------------------------------------------------ fitting one candidate
def _fit_candidate(objective: Objective, trials, name: str, base: dict, start: Evaluation,
                   max_evaluations: int, log=None) -> dict:
    """Fit effect `name` on top of `base` settings (start: the evaluation of `base`); components
    of a vector by forward selection."""
    eff = trials.world.effect(name)
    knobs = effect_knobs(eff)
    baseline = trials.baseline
    n = objective.n
    kept: dict[Knob, float] = {}
    fits: dict[Knob, ScalarFit] = {}
    current = start
    remaining = list(knobs)
    first = True
    while remaining:
        trial = {}
        for kn in remaining:
            f = fit_scalar(objective, kn, lambda v, kn=kn: knob_settings(base, baseline, {**kept, kn: v}),
                           null_eval=current, max_evaluations=max_evaluations)
            trial[kn] = f
        best = min(trial.values(), key=lambda f: f.best.sse.sum())
        gain = bic_delta(n, current.sse.sum(), best.best.sse.sum(), 1)
        if first or gain < -BIC_MIN:
            if not first and gain >= -BIC_MIN:
                break
            kept[best.knob] = best.value
            fits[best.knob] = best
            current = best.best
            remaining.remove(best.knob)
            first = False
            if len(knobs) > 1 and bic_delta(n, start.sse.sum(), current.sse.sum(), 1) >= -BIC_MIN:
                break  # not even the best component pays for itself
        else:
            break
    k = len(kept)
    values = dict(kept)
    fitted, unc, per_track = {}, {}, {}
    for kn, f in fits.items():
        sig = profile_sigma(f, n, k)
        opt = track_optima(f)
        across = float(np.std(opt, ddof=1) / math.sqrt(len(opt))) if len(opt) > 1 else None
        unc[kn.label] = larger(sig, across)
        fitted[kn.label] = values[kn]
        per_track[kn.label] = dict(zip(objective.bodies, opt))
    return {"effect": name, "knobs": knobs, "kept": kept, "fits": fits, "fitted": fitted, "uncertainty": unc,
            "per_track_values": per_track, "best": current, "free_parameters": k,
            "dropped": [kn.label for kn in knobs if kn not in kept]}


def _fit_between(objective: Objective, trials, base_settings: dict, selected: list, solo: dict, current: Evaluation,
                 max_evaluations: int) -> dict:
    """Fit an effect beside those already selected: alone, each of them also took up the other's
    part, so the search runs along the segment from the selected effects' values (t = 0, the
    current model) to this effect's own fit on the base model (t = 1, the selected ones off), then
    each of this effect's knobs about the best point of it (the selected ones held there)."""
    from scipy.optimize import minimize_scalar

    sel = {kn: v for t in selected for kn, v in t["kept"].items()}
    own = dict(solo["kept"])

    def point(t):
        vals = {kn: kn.null + (1 - t) * (v - kn.null) for kn, v in sel.items()}
        vals.update({kn: kn.null + t * (v - kn.null) for kn, v in own.items()})
        return vals

    evals = {0.0: current}

    def f(t):
        t = float(min(max(t, 0.0), 1.0))
        if t not in evals:
            evals[t] = objective(*knob_settings(base_settings, trials.baseline, point(t)))
        return float(evals[t].sse.sum())

    for t in (0.125, 0.25, 0.5, 1.0):
        f(t)
    ts = sorted(evals)
    tb = min(evals, key=lambda t: evals[t].sse.sum())
    i = ts.index(tb)
    a, b = ts[max(i - 1, 0)], ts[min(i + 1, len(ts) - 1)]
    if tb != 0.0 and b > a:
        minimize_scalar(f, bounds=(a, b), method="bounded", options={"xatol": 1e-2 * (b - a), "maxiter": max_evaluations})
    tb = min(evals, key=lambda t: evals[t].sse.sum())
    vals = point(tb)
    best = evals[tb]
    fits = {}
    for kn in own:
        fixed = {k: v for k, v in vals.items() if k is not kn}
        f_kn = fit_scalar(objective, kn, lambda x, kn=kn, fixed=fixed: knob_settings(base_settings, trials.baseline,
                                                                                {**fixed, kn: x}),
                          scan=2, max_evaluations=4, center=vals[kn] if vals[kn] != kn.null else None)
        if f_kn.best.sse.sum() <= best.sse.sum():
            vals[kn], best = f_kn.value, f_kn.best
        fits[kn] = f_kn
    n = objective.n
    kept = {kn: vals[kn] for kn in own}
    unc, per_track = {}, {}
    for kn, f_kn in fits.items():
        sig = profile_sigma(f_kn, n, len(kept))
        opt = track_optima(f_kn)
        across = float(np.std(opt, ddof=1) / math.sqrt(len(opt))) if len(opt) > 1 else None
        unc[kn.label] = larger(sig, across)
        per_track[kn.label] = dict(zip(objective.bodies, opt))
    return {"effect": solo["effect"], "knobs": solo["knobs"], "kept": kept, "fits": fits,
            "fitted": {kn.label: v for kn, v in kept.items()}, "uncertainty": unc, "per_track_values": per_track,
            "best": best, "free_parameters": len(kept), "dropped": solo["dropped"],
            "others": {kn: vals[kn] for kn in sel}}


def _range_note(kn: Knob, value: float, sigma: float) -> dict:
    if kn.physical is None:
        return {"inside": None, "text": ""}
    lo, hi, what = kn.physical
    inside = lo - sigma <= value <= hi + sigma
    rng = f"{lo:g}–{hi:g}" + (f" {kn.unit}" if kn.unit and kn.unit != "-" else "")
    if inside:
        text = f"within the range of {what} ({rng})"
    else:
        text = f"beyond the range of {what} ({rng})"
    return {"inside": bool(inside), "range": [lo, hi], "of": what, "text": text}


def _describe(name: str, kn: Knob, value: float, note: dict) -> str:
    if note.get("inside") is False:
        if name == "air_drag" and value > kn.physical[1]:
            return "a drag-like resistance stronger than air"
        if name == "air_drag":
            return "less drag than air would give"
        if kn.effect is None and kn.param == "gravity":
            return "gravity off by more than it can be"
        return f"stronger than {kn.physical[2]}" if abs(value) > max(abs(kn.physical[0]), abs(kn.physical[1])) \
            else f"outside {kn.physical[2]}"
    return ""


def _row(objective, cand: dict, start: Evaluation, rmse_before: float, rival_rmse: float | None, meas, index,
         gravity, acts_in, has_drapery) -> dict:
    n = objective.n
    best = cand["best"]
    k = max(cand["free_parameters"], 1)
    score = bic_delta(n, start.sse.sum(), best.sse.sum(), k)
    cut = 1 - best.rmse / rmse_before if rmse_before > 0 else 0.0
    ranges, notes = {}, []
    for kn, v in cand["kept"].items():
        note = _range_note(kn, v, cand["uncertainty"][kn.label] or 0.0)
        what = _describe(cand["effect"], kn, v, note)
        if what:
            note["text"] += f": {what}"
        ranges[kn.label] = note
    evidence = residual_evidence(acts_in, start, best, meas, index, gravity, has_drapery) if cand["kept"] else \
        {"phases": {}, "agrees": False}
    per = {}
    agree = True
    for kn, v in cand["kept"].items():
        opts = cand["per_track_values"][kn.label]
        sig = cand["uncertainty"][kn.label] or 0.0
        tol = max(0.5 * abs(v - kn.null), 3 * sig)
        for body, x in opts.items():
            ok = abs(x - v) <= tol
            per.setdefault(body, {})[kn.label] = {"value": x, "agrees": bool(ok)}
            agree = agree and ok
    for t, body in enumerate(objective.bodies):
        r0 = math.sqrt(start.sse[t] / (objective.counts[t] / 3))
        r1 = math.sqrt(best.sse[t] / (objective.counts[t] / 3))
        per.setdefault(body, {})["rmse_before"], per[body]["rmse_after"] = r0, r1
    if not agree:
        want = [b for b, d in per.items() if all(d[kn.label]["agrees"] for kn in cand["kept"])]
        notes.append(f"the tracks disagree: only {', '.join(want) or 'none'} agree with the joint value")
    significant = all(abs(v - kn.null) > 2 * (cand["uncertainty"][kn.label] or 0.0) for kn, v in cand["kept"].items())
    if cand["kept"] and not significant:
        notes.append("its value is within two uncertainties of no effect")
    alone = without_best_track(objective, start, best, k)
    if not alone["holds"] and score < -BIC_MIN:
        notes.append(f"its gain comes from {alone['left_out']} alone, at the other tracks' expense "
                     f"(their RMSE {-alone['rmse_cut']:+.0%}, score {alone['score']:+.1f})")
    explains = bool(cut >= EXPLAINS_CUT and score < -BIC_MIN and (rival_rmse is None or best.rmse < rival_rmse)
                    and significant and agree and alone["holds"])
    return {"effect": cand["effect"], "fitted": _pack(cand), "uncertainty": dict(cand["uncertainty"]),
            "components_kept": [kn.label for kn in cand["kept"]], "components_dropped": cand["dropped"],
            "physical_range": ranges, "free_parameters": cand["free_parameters"],
            "rmse_before": rmse_before, "rmse_after": best.rmse, "rmse_cut": cut, "score": score,
            "time_offset": best.offset, "acts_in": list(acts_in), "residual_agrees": evidence["agrees"],
            "significant": bool(significant),
            "residual": evidence["phases"], "per_track": per, "tracks_agree": bool(agree),
            "without_best_track": alone, "notes": notes,
            "explains": explains, "evaluations": sum(len(f.evaluations) for f in cand["fits"].values())}


def without_best_track(objective: Objective, start: Evaluation, best: Evaluation, k: int) -> dict:
    """Does a fit's gain hold without the track that gains most from it? The SSE of the other
    tracks, before (`start`) and after (`best`): their RMSE cut and BIC change (k parameters).
    holds: it does not make them worse, their BIC rising by less than BIC_MIN (they may not feel
    the effect at all: a rolling resistance when only one track rolls). A gain that one track
    buys at the others' expense, as a free parameter absorbing a near miss of an edge that the
    model and the data take differently, is not evidence for an effect. Always true with one
    track."""
    if len(objective.bodies) < 2:
        return {"left_out": None, "rmse_cut": None, "score": None, "holds": True}
    t = int(np.argmax(start.sse - best.sse))
    keep = np.arange(len(objective.bodies)) != t
    s0, s1 = float(start.sse[keep].sum()), float(best.sse[keep].sum())
    score = bic_delta(int(objective.counts[keep].sum()), s0, s1, k)
    cut = 1 - math.sqrt(s1 / s0) if s0 > 0 else 0.0
    return {"left_out": objective.bodies[t], "rmse_cut": cut, "score": score, "holds": bool(score < BIC_MIN)}


def _pack(cand: dict) -> dict:
    """fitted values by parameter (vectors whole, unfitted components at their null)."""
    out = {}
    for kn in cand["knobs"]:
        v = cand["kept"].get(kn, kn.null)
        if kn.component is None:
            out[kn.param] = v
        else:
            vec = out.get(kn.param, [0.0, 0.0, 0.0])
            vec = list(vec)
            vec[kn.component] = v
            out[kn.param] = vec
    return {p: (tuple(v) if isinstance(v, list) else v) for p, v in out.items()}


# ------------------------------------------------------------------ the rival
def fit_parameter_misfit(objective: Objective, trials, base_settings: dict, start: Evaluation,
                         parameters: list[BaseParameter], gravity: bool, max_evaluations: int) -> dict:
    """The base model with its own parameters free (each parameter fitted alone, scanned at five
    points across its range, then Brent; then a coordinate sweep in the order of their gains alone):
    the structural floor. gravity: also
    the vertical body force (body_force must be in the World)."""
    knobs = [p.knob() for p in parameters]
    if gravity:
        spec = trials.world.effect(GRAVITY[0]).params[GRAVITY[1]]
        g = 0.001 * 9.81  # gravity is known to 0.1 %: its search range is a wall
        knobs.append(Knob("gravity", GRAVITY[0], GRAVITY[1], GRAVITY[2], 0.0, (-g, g),
                          (max(spec.minimum, -g), min(spec.maximum, g)), (-g, g, "gravity (known to 0.1 %)"),
                          "m/s^2"))
    def make(kn, values):
        return lambda v: knob_settings(base_settings, trials.baseline, {**values, kn: v})

    # each knob alone from the scenario's values first; then a coordinate sweep in the order of what
    # each gained alone (greedy from the wrong end, a knob moved first, as a slightly better
    # restitution, can keep the one that matters, as the friction, from its own best)
    solo = {kn: fit_scalar(objective, kn, make(kn, {}), null_eval=start, scan=4, max_evaluations=max_evaluations)
            for kn in knobs}
    order = sorted(knobs, key=lambda kn: solo[kn].best.sse.sum())
    values: dict[Knob, float] = {}
    current = start
    fits = {}
    for kn in order:
        f = solo[kn] if not values else fit_scalar(objective, kn, make(kn, dict(values)), null_eval=current,
                                                   scan=4, max_evaluations=max_evaluations)
        if f.best.sse.sum() < current.sse.sum():
            values[kn] = f.value
            current = f.best
        fits[kn] = f
    n = objective.n
    moved = [kn for kn in values if values[kn] != kn.null]
    unc = {}
    for kn in moved:
        sig = profile_sigma(fits[kn], n, len(moved))
        opt = track_optima(fits[kn])
        across = float(np.std(opt, ddof=1) / math.sqrt(len(opt))) if len(opt) > 1 else None
        unc[kn.label] = larger(sig, across)
    fitted = {kn.label: values[kn] for kn in moved}
    nominal = {kn.label: kn.null for kn in knobs}
    ranges = {kn.label: _range_note(kn, values[kn], unc[kn.label] or 0.0) for kn in moved}
    score = bic_delta(n, start.sse.sum(), current.sse.sum(), max(len(moved), 1))
    objective(*knob_settings(base_settings, trials.baseline, {}))  # back to the scenario's parameters
    return {"fitted": fitted, "nominal": nominal, "uncertainty": unc, "physical_range": ranges,
            "rmse_after": current.rmse, "score": score, "best": current,
            "evaluations": sum(len(f.evaluations) for f in {id(f): f for f in [*solo.values(), *fits.values()]}.values())}


# ------------------------------------------------------------------ diagnose
def diagnose(trials, candidates: list[str], meas: Measurement, index: dict, masses: dict, radii: dict, gravity,
             has_drapery=False, max_evaluations: int = 6, log=None, offset: float | None = None,
             parameters: list[BaseParameter] = (), use_parameters=None, max_effects: int = 2,
             rival: bool = True) -> dict:
    """Rank the candidate effects against the parameter-misfit rival, and select up to
    max_effects of them (forward selection). offset: the time offset [s] (None: fitted with every
    trial); parameters / use_parameters: the base-model parameters of the rival and how to give
    the World their values (use_parameters(None) restores the scenario's)."""
    say = log or (lambda s: None)
    base_settings = {c: None for c in candidates}
    floor = noise_floor(meas)
    first = trials.run(base_settings)
    window = offset
    offset_source = "given"
    if offset is None:
        window = release_offset(first, meas, index, floor)
        offset_source = "release" if window is not None else "fitted with every trial"
        window = (-OFFSET_WINDOW, OFFSET_WINDOW) if window is None else window
    duration = trials.duration
    latest = window[1] if isinstance(window, tuple) else window
    trials.duration = min(duration, meas.t_max + latest + 2 * trials.output_every)  # no run past the data
    try:
        return _diagnose(trials, candidates, meas, index, masses, radii, gravity, has_drapery, max_evaluations,
                         say, window, offset_source, floor, base_settings, parameters if rival else (),
                         use_parameters, max_effects, rival)
    finally:
        trials.duration = duration


def _diagnose(trials, candidates, meas, index, masses, radii, gravity, has_drapery, max_evaluations, say, window,
              offset_source, floor, base_settings, parameters, use_parameters, max_effects, rival=True) -> dict:
    objective = Objective(trials, meas, index, window, use_parameters)
    start = objective(base_settings)
    rmse0 = start.rmse
    say(f"  base model: RMSE {rmse0:.4f} m, time offset {start.offset:+.3f} s ({offset_source})")
    sig = signatures(start, meas, index, masses, radii, gravity, has_drapery, floor)
    want_gravity = rival and GRAVITY[0] in [e.name for e in trials.world.effects]
    rival = None
    if parameters or want_gravity:
        # twice the local search of an effect: a base parameter moves every impact, and its minimum
        # is narrow (on the YADE control the best restitution, 0.393 for 0.4, lies in a dip 0.005
        # wide that four Brent steps did not reach)
        r = fit_parameter_misfit(objective, trials, base_settings, start, list(parameters), want_gravity,
                                 max_evaluations=2 * max_evaluations)
        cut = 1 - r["rmse_after"] / rmse0 if rmse0 > 0 else 0.0
        rival = {"effect": "parameter misfit", "fitted": r["fitted"], "nominal": r["nominal"],
                 "uncertainty": r["uncertainty"], "physical_range": r["physical_range"],
                 "rmse_before": rmse0, "rmse_after": r["rmse_after"], "rmse_cut": cut, "score": r["score"],
                 "evaluations": r["evaluations"], "time_offset": r["best"].offset,
                 "explains": bool(cut >= EXPLAINS_CUT and r["score"] < -BIC_MIN)}
        say(f"  {'parameter misfit':22s} rmse {rmse0:.4f} -> {r['rmse_after']:.4f} m ({cut:+.0%}) "
            + ", ".join(f"{k}={_fmt(v)}" for k, v in r["fitted"].items()))
    rival_rmse = rival["rmse_after"] if rival else None

    selected, rounds = [], []
    alone = {}  # effect -> (its fit on the base model, whether it explained alone)
    on = dict(base_settings)
    current = start
    remaining = list(candidates)
    while remaining and len(selected) < max_effects:
        rows = []
        cands = {}
        # the residual signatures against the model as it now stands (the model-free ones are the same)
        sig_now = sig if not selected else signatures(current, meas, index, masses, radii, gravity, has_drapery,
                                                      floor)
        for name in remaining:
            if name == GRAVITY[0] and not any(
                    kn.component != GRAVITY[2] for kn in effect_knobs(trials.world.effect(name))):
                continue
            if not selected:
                cand = _fit_candidate(objective, trials, name, on, current, max_evaluations)
                alone[name] = (cand, False)
            elif alone[name][1]:  # it explained alone: between its own optimum and the selected ones'
                cand = _fit_between(objective, trials, base_settings, selected, alone[name][0], current,
                                    max_evaluations)
            else:
                # it did not explain alone, which a larger effect can hide (a side force's drift
                # swamps a speed-dependent restitution's): fitted anew beside the selected ones
                cand = _fit_candidate(objective, trials, name, on, current, max_evaluations)
            acts = tuple(getattr(trials.world.effect(name), "acts_in", ()) or PHASES[:3])
            row = _row(objective, cand, current, current.rmse, rival_rmse if not selected else None, meas, index,
                       gravity, acts, has_drapery)
            row["signature_agrees"] = any(s.get("points_to") == name for s in sig_now)
            # what it explains beyond what wrong parameters explain (the structural floor)
            ref = min(row["rmse_before"], rival_rmse) if (rival_rmse is not None and not selected) else row["rmse_before"]
            row["cut_beyond_floor"] = 1 - row["rmse_after"] / ref if ref > 0 else 0.0
            if selected:
                # a further effect: what is left beside the selected ones may be the model's own
                # structure, which any free parameter absorbs in part, so it must pay for itself
                # on every track but the best one and all its evidence must agree
                needs = {f"a cut of {EXPLAINS_CUT_NEXT:.0%}": row["rmse_cut"] >= EXPLAINS_CUT_NEXT,
                         f"a score below -{BIC_MIN:g}": row["score"] < -BIC_MIN,
                         "a value clear of no effect": row["significant"],
                         "tracks that agree": row["tracks_agree"],
                         "other tracks no worse": row["without_best_track"]["holds"],
                         f"the residual in {'/'.join(acts)}": row["residual_agrees"],
                         # (none formed that reads it: too few shared flights, rolls or rebounds)
                         "a signature": (row["signature_agrees"]
                                         or not any(s.get("reads") == name for s in sig_now))}
                row["explains"] = all(needs.values())
                row["lacks"] = [k for k, ok in needs.items() if not ok]
                if not row["explains"] and row["rmse_cut"] >= EXPLAINS_CUT_NEXT:
                    row["notes"].append("not taken as a further effect: it lacks " + ", ".join(row["lacks"]))
            elif row["explains"] and not (row["residual_agrees"] or row["signature_agrees"]):
                row["explains"] = False
                row["lacks"] = [f"the residual in {'/'.join(acts)}", "a signature"]
                row["notes"].append(f"neither the residual in {'/'.join(acts)} nor a signature bears it out")
            rows.append(row)
            cands[name] = cand
            say(f"  {name:22s} rmse {row['rmse_before']:.4f} -> {row['rmse_after']:.4f} m ({row['rmse_cut']:+.0%}), "
                f"score {row['score']:.1f}, " + ", ".join(f"{k}={_fmt(v)}" for k, v in row["fitted"].items()))
        rows.sort(key=lambda r: r["score"])
        for i, r in enumerate(rows):
            r["rank"] = i + 1
            if not selected:
                alone[r["effect"]] = (alone[r["effect"]][0], r["explains"])
        if not rows:
            break
        rounds.append({"with": [s["effect"] for s in selected], "rmse_before": current.rmse, "ranking": rows})
        pick = _choose(rows)
        if pick is None:
            break
        cand = cands[pick["effect"]]
        for t in selected:  # where the joint fit moved the effects selected before
            for kn in t["kept"]:
                t["kept"][kn] = cand.get("others", {}).get(kn, t["kept"][kn])
        selected.append({"effect": pick["effect"], "fitted": pick["fitted"], "uncertainty": pick["uncertainty"],
                         "rmse_after": pick["rmse_after"], "kept": dict(cand["kept"])})
        on = knob_settings(on, trials.baseline, cand["kept"])[0]
        current = cand["best"]
        remaining.remove(pick["effect"])
        if len(selected) > 1:  # all selected effects' values together, from where forward selection left them
            current = _polish(objective, trials, base_settings, selected, current)
            on = knob_settings(base_settings, trials.baseline,
                           {k: x for t in selected for k, x in t["kept"].items()})[0]
    final_rmse = current.rmse
    for s in selected:
        s["kept"] = {kn.label: v for kn, v in s["kept"].items()}
    ranking = rounds[0]["ranking"] if rounds else []
    scale = float(np.mean([radii[b] for b in meas.tracks])) if radii else None
    verdict = _verdict(selected, ranking, rival, rmse0, final_rmse, floor, rounds, scale)
    return {"time_offset": start.offset, "time_offset_source": offset_source,
            "time_offset_window": list(window) if isinstance(window, tuple) else window,
            "rmse_base": rmse0, "noise_floor": floor, "samples": int(objective.n // 3),
            "tracks": objective.bodies, "ranking": ranking, "parameter_misfit": rival,
            "structural_floor": rival_rmse, "rounds": rounds, "selected": selected, "rmse_final": final_rmse,
            "signatures": sig, "verdict": verdict, "trials": trials.count}


def _polish(objective, trials, base_settings, selected, current, max_evaluations: int = 24) -> Evaluation:
    """Nelder-Mead over every selected knob together (scaled by its value, a simplex of +-25 %),
    from the forward-selection values; keeps the best run (never worse than `current`)."""
    from scipy.optimize import minimize

    knobs = [(s, kn) for s in selected for kn in s["kept"]]
    x0 = np.array([s["kept"][kn] for s, kn in knobs])
    scale = np.where(np.abs(x0) > 0, np.abs(x0), 1.0)
    best = {"e": current, "x": x0}

    def f(u):
        x = u * scale
        vals = {}
        for (s, kn), v in zip(knobs, x):
            vals[kn] = float(min(max(v, kn.bounds[0]), kn.bounds[1]))
        e = objective(*knob_settings(base_settings, trials.baseline, vals))
        if e.sse.sum() < best["e"].sse.sum():
            best["e"], best["x"] = e, np.array(list(vals.values()))
        return float(e.sse.sum())

    u0 = x0 / scale
    simplex = [u0] + [u0 + 0.25 * np.eye(u0.size)[i] * np.sign(u0[i] or 1.0) for i in range(u0.size)]
    minimize(f, u0, method="Nelder-Mead", options={"initial_simplex": np.array(simplex), "maxfev": max_evaluations,
                                                    "xatol": 5e-3, "fatol": 1e-9})
    for (s, kn), v in zip(knobs, best["x"]):
        s["kept"][kn] = float(v)
    for s in selected:
        s["fitted"] = _pack({"knobs": effect_knobs(trials.world.effect(s["effect"])), "kept": s["kept"]})
        s["polished_together"] = True
    return best["e"]


def _choose(rows):
    """The effect to accept from a round: among those that explain, the best score, unless one
    with the evidence (residual in its phase, a signature) on its side comes within 10 % of its
    RMSE."""
    ok = [r for r in rows if r["explains"]]
    if not ok:
        return None
    best = ok[0]
    supported = [r for r in ok if r["residual_agrees"] and r.get("signature_agrees")]
    if supported and supported[0] is not best and not (best["residual_agrees"] and best.get("signature_agrees")):
        if supported[0]["rmse_after"] <= 1.1 * best["rmse_after"]:
            return supported[0]
    return best


def _unsettled(rows, beyond_floor: bool) -> dict | None:
    """The first row that the fit statistics bear out (a cut of EXPLAINS_CUT, or that far beyond the
    rival's RMSE, a significant value, tracks that agree, the other tracks no worse) but that was
    not taken: its residual or signature did not bear it out."""
    for r in rows:
        if (not r["explains"] and r.get("lacks") and r["significant"] and r["tracks_agree"]
                and r["without_best_track"]["holds"] and r["score"] < -BIC_MIN and r["rmse_cut"] >= EXPLAINS_CUT
                and (not beyond_floor or r["cut_beyond_floor"] >= EXPLAINS_CUT)):
            return r
    return None


def _values(row) -> str:
    return ", ".join(f"{p} = {_fmt(v)}" for p, v in row["fitted"].items())


def _left_large(rmse: float, floor: float, scale: float | None) -> bool:
    """Is an RMSE [m] more than the noise explains: over LEFT_OVER noise floors, or a systematic
    part over `scale` (the blocks' mean radius [m])?"""
    return rmse > LEFT_OVER * floor or (scale is not None and math.sqrt(max(0.0, rmse ** 2 - floor ** 2)) > scale)


def _verdict(selected, ranking, rival, rmse0, final, floor, rounds=(), scale=None) -> str:
    """The diagnosis in one sentence; scale: the blocks' mean radius [m] (see LEFT_OVER)."""
    if selected:
        parts = [f"{s['effect']} ({_values(s)})" for s in selected]
        partly = _left_large(final, floor, scale)
        text = (" and ".join(parts) + f" explain{'s' if len(selected) == 1 else ''} "
                f"{'part of ' if partly else ''}the residual: RMSE {rmse0:.3g} -> {final:.3g} m "
                f"({1 - final / rmse0:.0%} less)")
        if rival is not None:
            text += f"; wrong parameters alone reach {rival['rmse_after']:.3g} m"
        last = rounds[-1] if rounds else None
        further = _unsettled(last["ranking"], False) if last and len(last["with"]) == len(selected) else None
        if further is not None:
            # what is left, and a further effect that would take it but lacks the evidence
            text += (f"; {final:.3g} m is left ({final / floor:.3g} x the noise floor): {further['effect']} "
                     f"({_values(further)}) would cut it by {further['rmse_cut']:.0%}, but it lacks "
                     f"{' and '.join(further['lacks'])} (not taken)")
        elif partly:
            # no candidate takes the rest: what made it is not among them (or the model's geometry,
            # which no effect mends), so the fitted values stand in for it and are not to be trusted
            text += (f"; {final:.3g} m is left ({final / floor:.3g} x the noise floor) and no other candidate "
                     "takes it: what makes it is not among them (an effect they lack, or the model's own "
                     "geometry), and the fitted "
                     f"value{'s' if len(selected) > 1 or len(selected[0]['fitted']) > 1 else ''} may stand in "
                     "for it")
        return text
    best = ranking[0] if ranking else None
    text = (f"no candidate effect explains the residual (best cut {(best['rmse_cut'] if best else 0):.0%}); "
            f"RMSE {rmse0:.3g} m against a noise floor of {floor:.3g} m")
    if rival is not None:
        text += (f"; the base model with its own parameters free reaches {rival['rmse_after']:.3g} m "
                 f"({rival['rmse_cut']:.0%} less)")
        # a candidate that fits well beyond what wrong parameters reach, held back only for want of
        # evidence in its phase: the data cannot tell the two apart, so the verdict takes no side
        u = _unsettled(ranking, True)
        if u is not None:
            text += (f", but {u['effect']} ({_values(u)}) reaches {u['rmse_after']:.3g} m, "
                     f"{u['cut_beyond_floor']:.0%} beyond that, with neither its residual nor a signature "
                     "bearing it out: the data cannot tell the two apart (more tracks through its phase would)")
        elif rival["explains"] and _left_large(rival["rmse_after"], floor, scale):
            # as for an effect: wrong values take much of it, but what is left is not noise
            text += (": wrong parameters explain part of it" + _moved(rival)
                     + f"; {rival['rmse_after']:.3g} m is left ({rival['rmse_after'] / floor:.3g} x the noise "
                     "floor), which neither they nor a candidate take: what makes it is not among them")
        elif rival["explains"]:
            text += ": wrong parameters explain it" + _moved(rival)
        elif _left_large(rmse0, floor, scale):
            if best is not None and best["rmse_cut"] >= EXPLAINS_CUT:
                # a candidate takes much of it, but its evidence did not bear it out
                lacks = f" (it lacks {' and '.join(best['lacks'])})" if best.get("lacks") else ""
                text += (f": {best['effect']} ({_values(best)}) would take {best['rmse_cut']:.0%} of it, but "
                         f"the evidence does not bear it out{lacks}; see its row")
            else:
                text += (": neither a candidate nor the base model's own parameters take it, so what makes it "
                         "is not among them (`tdem compare` shows where along the tracks the error grows)")
    return text


def _moved(rival) -> str:
    """The values the rival moved from the scenario's, in the order it took them (the largest gain
    alone first), each with its uncertainty: the verdict's note of which parameters are wrong ("" when
    it moved none)."""
    moved = []
    for key, value in (rival.get("fitted") or {}).items():
        was, sigma = (rival.get("nominal") or {}).get(key), (rival.get("uncertainty") or {}).get(key)
        moved.append(f"{key} {_fmt(value)}" + (f" ± {sigma:.2g}" if sigma else "")
                     + (f", was {_fmt(was)}" if was is not None else ""))
    return f" ({'; '.join(moved)})" if moved else ""


def _fmt(v):
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(f"{x:.3g}" for x in v) + "]"
    return f"{v:.4g}"


def _fmt_pm(v, s):
    if s is None or not math.isfinite(s):
        return _fmt(v)
    return f"{v:.3g} ± {s:.2g}"


def table(diag: dict) -> str:
    """The text report: per candidate the fitted value ± uncertainty, in or beyond its physical
    range, RMSE before/after, the cut (and the cut beyond the structural floor, what wrong
    parameters reach), where it acts and whether the residual agrees; the parameter-misfit line;
    the signatures; the verdict."""
    lines = [f"base model: position RMSE {diag['rmse_base']:.4f} m over {diag['samples']} samples of "
             f"{len(diag['tracks'])} tracks (noise floor {diag['noise_floor']:.4f} m, time offset "
             f"{diag['time_offset']:+.3f} s, {diag['time_offset_source']})"]
    for k, rnd in enumerate(diag["rounds"]):
        lines += ["", ("candidates" if not rnd["with"] else f"with {' + '.join(rnd['with'])} on")
                  + f" (RMSE before {rnd['rmse_before']:.4f} m):",
                  f"{'rank':>4}  {'effect':21s} {'fitted ± uncertainty':30s} {'RMSE before → after':>19} {'cut':>5} "
                  f"{'beyond floor':>12} {'score':>8}  {'acts in':16s} {'residual':8s} explains"]
        for r in rnd["ranking"]:
            fitted = ", ".join(f"{p}={_fmt_pm(v, r['uncertainty'].get(p))}" for p, v in _labels(r)) or "-"
            lines.append(f"{r['rank']:>4}  {r['effect']:21s} {fitted:30s} "
                         f"{r['rmse_before']:8.4f} → {r['rmse_after']:8.4f} "
                         f"{r['rmse_cut']:5.0%} {r['cut_beyond_floor']:12.0%} {r['score']:8.1f}  "
                         f"{'+'.join(_short(p) for p in r['acts_in']):16s} "
                         f"{'agrees' if r['residual_agrees'] else 'no':8s} {'yes' if r['explains'] else 'no'}")
            extra = [n["text"] for n in r["physical_range"].values() if n.get("text")] + r["notes"]
            if r["components_dropped"] and r["components_kept"]:
                extra.append(f"components not needed: {', '.join(r['components_dropped'])}")
            for e in extra:
                lines.append(f"{'':6s}{e}")
        if k == 0 and diag.get("parameter_misfit"):
            p = diag["parameter_misfit"]
            vals = ", ".join(f"{n}={_fmt_pm(v, p['uncertainty'].get(n))} (was {_fmt(p['nominal'][n])})"
                             for n, v in p["fitted"].items()) or "none moved"
            lines.append(f"{'rival':>4}  {'parameter misfit':21s} {vals}")
            lines.append(f"{'':6s}RMSE {p['rmse_before']:.4f} -> {p['rmse_after']:.4f} m ({p['rmse_cut']:.0%}), "
                         f"score {p['score']:.1f}: the structural floor (base model, own parameters free)"
                         + "".join(f"; {n['text']}" for n in p["physical_range"].values() if n.get("text")))
    lines.append("")
    lines.append("signatures in the data:")
    for s in diag["signatures"]:
        lines.append(f"  - {s['text']}" + (f"  -> {s['points_to']}" if s.get("points_to") else ""))
    lines += ["", "verdict: " + diag["verdict"]]
    return "\n".join(lines)


def _labels(row):
    """(label, value) of the fitted components of a row."""
    out = []
    for label in row["components_kept"]:
        if "[" in label:
            p, c = label[:-1].split("[")
            out.append((label, row["fitted"][p][int(c)]))
        else:
            out.append((label, row["fitted"][label]))
    return out


def _short(phase: str) -> str:
    return {"free_flight": "flight", "impact": "impact", "rolling_sliding": "rolling",
            "drapery_contact": "drapery"}[phase]
