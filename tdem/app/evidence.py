"""The evidence a diagnosis (tdem.app.diagnosis) weighs beside its fits: where the residual is.

residual_evidence: the residual an effect's fit removes must be in the phase where the effect acts
(tdem.app.comparison.PHASES: free flight, impact, rolling or sliding, drapery contact), read from
the growth of the position error by the base model's phase before and after the fit
(phase_growth), and at impacts from the rebound speed ratios (rebound_error). signatures: what the
measured tracks point to, set beside the fitted effects: in-flight deceleration against speed
squared and a steady sideways acceleration, from local parabolas where the data alone fly (drag, a
side force); the data lagging the model while it rolls (rolling resistance); and the measured over
the model's rebound ratio falling with impact speed (a velocity-dependent restitution).
"""

from __future__ import annotations

import math

import numpy as np

from tdem.app.comparison import PHASES, model_at, phases_at
from tdem.app.fitting import Evaluation
from tdem.app.measurement import Measurement

REBOUND_PATH_ERROR = 0.1
"""[m] the rebound-ratio signature uses the impacts where the data are within this of the model's
path (farther, the data's impact is not the model's)."""

def phase_growth(phase_track, track, meas: Measurement, index: dict, offset: float,
                 has_drapery: bool = False) -> dict[str, float]:
    """Net growth [m] of the (smoothed) position error while the model of `phase_track` is in each
    phase, summed over the tracks, for the model `track` at time offset `offset`."""
    from tdem.app.comparison import _smooth

    out = {p: 0.0 for p in PHASES}
    for body, tr in meas.tracks.items():
        b = index[body]
        tm = tr.t + offset
        err = np.linalg.norm(tr.position - model_at(track, b, tm), axis=1)
        spacing = float(np.median(np.diff(tr.t)))
        es = _smooth(err, max(1, int(round(0.1 / spacing))))
        growth = np.diff(es)
        ph = phases_at(phase_track, b, tm, has_drapery)[:-1]
        for k, p in enumerate(PHASES):
            out[p] += float(growth[ph == k].sum())
    return out


REBOUND_WINDOW_ERROR = 0.1
"""the largest relative difference between the model's rebound ratio taken by the parabolas of the
data's windows and its own (exact) one for which the windows are taken to see a rebound"""


def is_rebound(impact: dict) -> bool:
    """An impact the data's parabolas see as a rebound: the block left slower than it came (the
    model's own speeds), and the parabolas through the model's positions in the windows the data
    are read in give the model's own ratio back (within REBOUND_WINDOW_ERROR). Where a block rolls
    off a crest edge, the window before it is not a flight: the parabolas gave 4.2 for the model's
    exact 1.0 there (5.2 measured), and that one ratio outweighed a track's real rebounds in the
    evidence."""
    exact, sampled = impact.get("model_ratio"), impact.get("model_ratio_sampled")
    return (exact is not None and sampled is not None and 0.0 < exact < 1.0
            and abs(sampled - exact) <= REBOUND_WINDOW_ERROR * exact)


def rebound_error(track, meas: Measurement, index: dict, offset: float, gravity) -> float | None:
    """Mean |model - measured| rebound speed ratio at each track's first rebound (where the model
    and the data still fly the same path; the measured one from parabolas of the data either side,
    tdem.app.comparison.compare)."""
    from tdem.app.comparison import compare

    rep = compare(track, meas, index, offset, gravity)
    errs = []
    for b in rep["bodies"].values():
        first = [i for i in b["impacts"] if i.get("measured_ratio") is not None and is_rebound(i)]
        if first:
            errs.append(abs(first[0]["model_ratio_sampled"] - first[0]["measured_ratio"]))
    return float(np.mean(errs)) if errs else None


def residual_evidence(acts_in, base: Evaluation, fitted: Evaluation, meas, index, gravity,
                      has_drapery=False) -> dict:
    """Is the residual the effect removes in the phase where it acts? Growth of the error by phase
    (the base model's phases) before and after; at impacts the rebound ratios. agrees: the phase
    carries at least a fifth of the base error's growth and the effect removes half of it there
    (impacts: a third of the rebound-ratio error)."""
    g0 = phase_growth(base.track, base.track, meas, index, base.offset, has_drapery)
    g1 = phase_growth(base.track, fitted.track, meas, index, fitted.offset, has_drapery)
    pos = sum(max(0.0, v) for v in g0.values()) or 1.0
    detail = {p: {"growth_before": g0[p], "growth_after": g1[p], "share_before": max(0.0, g0[p]) / pos}
              for p in PHASES if p != "drapery_contact" or has_drapery}
    checks = []
    for p in acts_in:
        if p == "impact":
            e0 = rebound_error(base.track, meas, index, base.offset, gravity)
            e1 = rebound_error(fitted.track, meas, index, fitted.offset, gravity)
            detail["impact"]["rebound_ratio_error_before"], detail["impact"]["rebound_ratio_error_after"] = e0, e1
            checks.append(e0 is not None and e1 is not None and e0 > 0.02 and e1 <= (1 - 1 / 3) * e0)
        elif p in detail:
            d = detail[p]
            checks.append(d["share_before"] >= 0.2 and d["growth_after"] <= 0.5 * d["growth_before"])
    return {"phases": detail, "agrees": bool(any(checks))}


def signatures(base: Evaluation, meas: Measurement, index: dict, masses: dict, radii: dict, gravity,
               has_drapery=False, noise: float = 0.017) -> list[dict]:
    """Model-free (or residual) signatures pointing to physics: in-flight deceleration against
    speed squared and sideways acceleration (local parabolas of the data where the data alone fly:
    a parabola to within twice the noise (3-D RMS `noise` [m]) falling at g within 30 %), the data
    lagging the model while rolling, and rebound ratios falling with impact speed. Each names the
    effect it reads ("reads": air_drag, body_force by its sideways part, rolling_resistance,
    velocity_restitution) whether or not it points to it ("points_to"); one the data cannot form
    (too few flights, rolls or rebounds that the data and the model share) is left out."""
    g = np.asarray(gravity, float)
    track, offset = base.track, base.offset
    out = []
    pooled = {"v2": [], "dec": [], "side": [], "cd_per": []}
    for body, tr in meas.tracks.items():
        b = index[body]
        tm = tr.t + offset
        t, p = tr.t, tr.position
        step = max(5, int(round(0.5 / float(np.median(np.diff(t))))))
        acc_along, v2, acc_side = [], [], []
        for k in range(0, t.size - step, max(1, step // 2)):
            sl = slice(k, k + step)
            tt = t[sl] - t[sl].mean()
            co = np.array([np.polyfit(tt, p[sl, c], 2) for c in range(3)])
            fit = np.column_stack([np.polyval(co[c], tt) for c in range(3)])
            a = 2 * co[:, 0] - g
            # a free flight in the data alone: a parabola to the noise, falling at about g
            if np.sqrt(np.mean((p[sl] - fit) ** 2)) > 2.0 * noise / math.sqrt(3) or \
                    abs(2 * co[2, 0] - g[2]) > 0.3 * abs(g[2]):
                continue
            v = co[:, 1]
            sp = np.linalg.norm(v)
            if sp < 0.5:
                continue
            acc_along.append(-a.dot(v) / sp)
            v2.append(sp * sp)
            h = np.array([-v[1], v[0], 0.0])
            if np.linalg.norm(h) > 1e-9:
                acc_side.append(a.dot(h / np.linalg.norm(h)))
        area_per_mass = 1.225 * math.pi * radii[body] ** 2 / (2 * masses[body])
        if len(v2) >= 2:
            v2a, da = np.array(v2), np.array(acc_along)
            kfit = float(np.dot(v2a, da) / np.dot(v2a, v2a))
            out.append({"body": body, "signature": "in-flight deceleration ~ speed^2", "value": kfit, "unit": "1/m",
                        "implied_cd": kfit / area_per_mass, "points_to": None, "reads": "air_drag",
                        "text": f"{body}: in flight the data decelerate by {kfit:.3g}·v² "
                                f"(as air drag with cd ≈ {kfit / area_per_mass:.2g}; {len(v2)} windows)"})
            pooled["v2"] += list(v2a * area_per_mass)
            pooled["dec"] += list(da)
        pooled["side"] += acc_side
    if len(pooled["v2"]) >= 4:
        x, y = np.array(pooled["v2"]), np.array(pooled["dec"])  # x: v^2 rho A / 2m, so y = cd x
        cd = float(np.dot(x, y) / np.dot(x, x))
        sigma = float(np.sqrt(np.sum((y - cd * x) ** 2) / max(x.size - 1, 1)))
        se = sigma / float(np.sqrt(np.dot(x, x)))
        strong = cd > 3 * se and cd * x.max() > 0.05
        out.append({"body": None, "signature": "in-flight deceleration ~ speed^2 (all tracks)", "value": cd,
                    "uncertainty": se, "unit": "-", "implied_cd": cd, "points_to": "air_drag" if strong else None,
                    "reads": "air_drag",
                    "text": f"all tracks: in flight the data decelerate as air drag with cd = {cd:.3g} ± {se:.2g} "
                            f"({x.size} windows)"})
    if len(pooled["side"]) >= 4:
        a = np.array(pooled["side"])
        a_side = float(a.mean())
        se = float(a.std(ddof=1) / math.sqrt(a.size))
        out.append({"body": None, "signature": "steady sideways acceleration in flight (all tracks)",
                    "value": a_side, "uncertainty": se, "unit": "m/s^2",
                    "points_to": "body_force" if abs(a_side) > max(3 * se, 0.03) else None,
                    "reads": "body_force",
                    "text": f"all tracks: sideways acceleration in flight {a_side:+.3g} ± {se:.2g} m/s² "
                            f"({a.size} windows)"})
    for body, tr in meas.tracks.items():
        b = index[body]
        tm = tr.t + offset
        ph = phases_at(track, b, tm, has_drapery)
        res = tr.position - model_at(track, b, tm)
        vel = model_at(track, b, tm, "velocity")
        roll = ph == 2
        if roll.sum() >= 10:
            sp = np.linalg.norm(vel[roll], axis=1)
            along = np.einsum("ij,ij->i", res[roll], vel[roll]) / np.maximum(sp, 1e-9)
            tt = tm[roll] - tm[roll][0]
            A = np.column_stack([np.ones_like(tt), tt, 0.5 * tt * tt])
            coef = np.linalg.lstsq(A, along, rcond=None)[0]
            out.append({"body": body, "signature": "rolling: data fall behind the model", "value": float(coef[2]),
                        "unit": "m/s^2", "points_to": "rolling_resistance" if coef[2] < -0.05 else None,
                        "reads": "rolling_resistance",
                        "text": f"{body}: while rolling the data lag the model by an extra "
                                f"{-coef[2]:+.3g} m/s² along the motion"
                                + (" (the model rolls too far)" if coef[2] < -0.05 else "")})
    # rebound ratios (measured over model) against the impact speed, all tracks together
    from tdem.app.comparison import compare

    rep = compare(track, meas, index, offset, g)
    speed, ratio = [], []
    for b in rep["bodies"].values():
        for im in b["impacts"]:
            # impacts where the data still follow the model's path (within REBOUND_PATH_ERROR), the
            # model's rebound taken by the same parabolas as the data's
            if (im.get("measured_ratio") and im["model_ratio_sampled"] > 0 and im["path_error"] <= REBOUND_PATH_ERROR
                    and is_rebound(im)):
                speed.append(float(np.linalg.norm(im["model_v_in"])))
                ratio.append(im["measured_ratio"] / im["model_ratio_sampled"])
    if len(speed) >= 4 and np.ptp(np.log(speed)) > 0.3:
        x, y = np.log(speed), np.log(ratio)
        slope, icpt = np.polyfit(x, y, 1)
        r = y - (slope * x + icpt)
        se = float(np.sqrt(np.sum(r * r) / max(len(x) - 2, 1)) / max(np.sqrt(np.sum((x - x.mean()) ** 2)), 1e-9))
        out.append({"body": None, "signature": "rebound ratio against impact speed", "value": float(slope),
                    "unit": "-", "points_to": "velocity_restitution" if slope < -max(2.5 * se, 0.05) else None,
                    "reads": "velocity_restitution",
                    "text": f"rebound ratios (measured / model) scale as impact speed^{slope:+.2f} "
                            f"(± {se:.2f}, {len(x)} impacts)"})
    return out
