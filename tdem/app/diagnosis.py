"""Which missing effect explains the residual: fit each candidate effect's parameters to the
measurement on one reused World, and score it with a complexity penalty (BIC), beside model-free
signatures read from the data and the residual."""

from __future__ import annotations

import math

import numpy as np

from tdem.app.comparison import (PHASES, Trials, estimate_offset, model_at, noise_floor, phases_at, residuals,
                             rmse)
from tdem.app.measurement import Measurement

EXPLAINS_CUT = 0.3
"""a candidate 'explains' the residual when it cuts the RMSE by at least this fraction and its
penalised score improves."""


def _vector(effect, names):
    """(x0, lower, upper, unpack) for the parameters `names` of an effect (vectors flattened)."""
    x0, lo, hi, layout = [], [], [], []
    for n in names:
        p = effect.params[n]
        size = p.size or 1
        for c in range(size):
            span = p.maximum - p.minimum
            start = 0.0 if p.minimum < 0.0 < p.maximum else p.minimum + 0.02 * span
            if p.minimum == 0.0:
                start = 0.02 * span
            x0.append(min(max(start, p.minimum + 1e-6 * span), p.maximum - 1e-6 * span))
            lo.append(p.minimum)
            hi.append(p.maximum)
        layout.append((n, p.size))

    def unpack(x):
        out, k = {}, 0
        for n, size in layout:
            if size:
                out[n] = tuple(float(v) for v in x[k:k + size])
                k += size
            else:
                out[n] = float(x[k])
                k += 1
        return out

    return np.array(x0), np.array(lo), np.array(hi), unpack


def _pack(params: dict, names, effect) -> np.ndarray:
    out = []
    for n in names:
        v = params[n]
        out += list(v) if effect.params[n].size else [v]
    return np.array(out, dtype=float)


def fit_effect(trials: Trials, name: str, meas: Measurement, index: dict, offset: float | None,
               max_evaluations: int = 16, names=None, start_offset: float | None = None,
               polish: int = 5, polish_width: float = 0.005):
    """Fit an effect's fit parameters (bounded) and the time offset (None: free) to the data.

    One parameter: a bounded Brent search of min over the offset of the RMSE (max_evaluations
    runs at most). Several: three Gauss-Newton steps of a bounded trust-region least squares with
    the offset as one more unknown (no run: the model is only interpolated again) and
    finite-difference Jacobians of a per-mille of each range; it starts where every fit of the
    effect starts, so its first runs are shared between fits (see Trials). Then each parameter
    is polished by a bounded 1-D search within +-polish_width of its range (polish runs each,
    offset re-estimated): the RMSE is not smooth at the scale of one time step (a contact that
    starts a step earlier rebounds a little differently), which a Gauss-Newton step cannot
    resolve. start_offset: where the offset starts (default: its estimate for the model without
    the effect). Returns (params, rmse, evaluations, history [(params, rmse, offset)])."""
    from scipy.optimize import least_squares, minimize_scalar

    effect = trials.world.effect(name)
    names = tuple(names or effect.fit)
    x0, lo, hi, unpack = _vector(effect, names)
    fixed = {k: v for k, v in trials.baseline[name][1].items() if k not in names}
    history = []
    cache = {}
    free = offset is None
    k = x0.size

    def track_of(x):
        key = tuple(np.round(x, 12))
        if key not in cache:
            params = {**fixed, **unpack(x)}
            cache[key] = (params, trials.run({name: params}))
        return cache[key]

    def score(params, track, tau):
        r = residuals(track, meas, index, tau)
        ok = track.status == "completed" and np.all(np.isfinite(r))
        history.append((params, rmse(r.reshape(-1, 3)) if ok else 1e3, tau))
        return r if ok else np.full_like(r, 1e3)

    def cost(x):
        params, track = track_of(x)
        tau = estimate_offset(track, meas, index) if free else offset
        score(params, track, tau)
        return history[-1][1]

    if k == 1:
        minimize_scalar(lambda v: cost(np.array([v])), bounds=(lo[0], hi[0]), method="bounded",
                        options={"xatol": 2e-3 * (hi[0] - lo[0]), "maxiter": max_evaluations})
        best = min(history, key=lambda h: h[1])
        return best[0], best[1], len(cache), history

    if free and start_offset is None:
        start_offset = estimate_offset(trials.run({name: None}), meas, index)
    if free:
        z0 = np.append(x0, np.clip(start_offset, -0.5, 0.5))
        zlo, zhi = np.append(lo, -0.5), np.append(hi, 0.5)
    else:
        z0, zlo, zhi = x0, lo, hi
    step = np.append(1e-3 * (hi - lo), 1e-3)[:z0.size]
    residual_at = {}

    def fun(z):
        params, track = track_of(z[:k])
        r = score(params, track, float(z[k]) if free else offset)
        residual_at[tuple(z)] = r
        return r

    def jac(z):
        r0 = residual_at[tuple(z)]
        J = np.empty((r0.size, z.size))
        for i in range(z.size):
            h = step[i] if z[i] + step[i] <= zhi[i] else -step[i]
            zz = z.copy()
            zz[i] += h
            J[:, i] = (fun(zz) - r0) / h
        return J

    # the trust region starts a tenth of each range wide (10 ms for the offset); the unknowns are
    # the changes from the start, as scipy sizes the first region by the start's own size
    scale = np.append(0.1 * (hi - lo), 0.01)[:z0.size]
    least_squares(lambda u: fun(z0 + u), np.zeros_like(z0), jac=lambda u: jac(z0 + u),
                  bounds=(zlo - z0, zhi - z0), x_scale=scale, max_nfev=3, xtol=1e-3, ftol=1e-4)
    for i in range(k):
        x = _pack(min(history, key=lambda h: h[1])[0], names, effect)
        width = polish_width * (hi[i] - lo[i])

        def along(v, x=x, i=i):
            xx = x.copy()
            xx[i] = v
            return cost(xx)

        minimize_scalar(along, bounds=(max(lo[i], x[i] - width), min(hi[i], x[i] + width)),
                        method="bounded", options={"xatol": 1e-2 * width, "maxiter": polish})
    best = min(history, key=lambda h: h[1])
    return best[0], best[1], len(cache), history


def bic_delta(n: int, sse0: float, sse1: float, k: int) -> float:
    """Change of the Bayesian information criterion from adding k parameters (negative is better)."""
    return n * math.log(max(sse1, 1e-300) / max(sse0, 1e-300)) + k * math.log(n)


def signatures(trials: Trials, base, meas: Measurement, index: dict, offset: float, masses: dict,
               radii: dict, gravity, has_drapery=False) -> list[dict]:
    """Model-free (or residual) signatures pointing to physics."""
    g = np.asarray(gravity, float)
    out = []
    for body, tr in meas.tracks.items():
        b = index[body]
        tm = tr.t + offset
        ph = phases_at(base, b, tm, has_drapery)
        flight = ph == 0
        # 1) in-flight non-gravity acceleration vs speed^2, from local parabolas of the data
        t, p = tr.t, tr.position
        step = max(5, int(round(0.5 / float(np.median(np.diff(t))))))
        acc_along, v2, acc_side = [], [], []
        for k in range(0, t.size - step, max(1, step // 2)):
            sl = slice(k, k + step)
            if not flight[sl].all():
                continue
            tt = t[sl] - t[sl].mean()
            co = np.array([np.polyfit(tt, p[sl, c], 2) for c in range(3)])
            a = 2 * co[:, 0] - g
            v = co[:, 1]
            sp = np.linalg.norm(v)
            if sp < 0.5:
                continue
            acc_along.append(-a.dot(v) / sp)
            v2.append(sp * sp)
            h = np.array([-v[1], v[0], 0.0])
            if np.linalg.norm(h) > 1e-9:
                acc_side.append(a.dot(h / np.linalg.norm(h)))
        if len(v2) >= 4:
            v2a, da = np.array(v2), np.array(acc_along)
            kfit = float(np.dot(v2a, da) / np.dot(v2a, v2a))
            pred = kfit * v2a
            r2 = 1 - np.sum((da - pred) ** 2) / max(np.sum((da - da.mean()) ** 2), 1e-300)
            cd = 2 * kfit * masses[body] / (1.225 * math.pi * radii[body] ** 2)
            se = float(np.std(da - pred) / np.sqrt(max(len(da) / 5.0, 1.0)) / max(np.mean(v2a), 1e-9))
            strong = kfit > 3 * se and kfit * v2a.max() > 0.05
            out.append({"body": body, "signature": "in-flight deceleration ~ speed^2",
                        "value": kfit, "unit": "1/m", "r2": float(r2), "implied_cd": cd,
                        "points_to": "air_drag" if strong else None,
                        "text": f"{body}: in flight the data decelerate by {kfit:.3g}·v² "
                                f"(R² {r2:.2f}, as air drag with cd ≈ {cd:.2g})"})
        if len(acc_side) >= 4:
            a_side = float(np.mean(acc_side))
            se = float(np.std(acc_side) / np.sqrt(max(len(acc_side) / 5.0, 1.0)))
            out.append({"body": body, "signature": "steady sideways acceleration in flight", "value": a_side,
                        "unit": "m/s^2", "points_to": "body_force" if abs(a_side) > max(3 * se, 0.03) else None,
                        "text": f"{body}: sideways acceleration in flight {a_side:+.3g} m/s²"})
        # 2) residual in rolling: model ahead of the data along the motion
        res = tr.position - model_at(base, b, tm)
        vel = model_at(base, b, tm, "velocity")
        roll = ph == 2
        if roll.sum() >= 10:
            sp = np.linalg.norm(vel[roll], axis=1)
            along = np.einsum("ij,ij->i", res[roll], vel[roll]) / np.maximum(sp, 1e-9)
            tt = tm[roll] - tm[roll][0]
            A = np.column_stack([np.ones_like(tt), tt, 0.5 * tt * tt])
            coef = np.linalg.lstsq(A, along, rcond=None)[0]
            out.append({"body": body, "signature": "rolling: data fall behind the model", "value": float(coef[2]),
                        "unit": "m/s^2", "points_to": "rolling_resistance" if coef[2] < -0.05 else None,
                        "text": f"{body}: while rolling the data lag the model by an extra "
                                f"{-coef[2]:+.3g} m/s² along the motion"
                                + (" (the model rolls too far)" if coef[2] < -0.05 else "")})
    return out


def diagnose(trials: Trials, candidates: list[str], meas: Measurement, index: dict, masses: dict,
             radii: dict, gravity, has_drapery=False, max_evaluations: int = 16, log=None,
             offset: float | None = None) -> dict:
    """Rank the candidate effects; offset: the time offset [s], None to fit it with each."""
    base = trials.run({c: None for c in candidates})
    fixed_offset = offset
    offset = estimate_offset(base, meas, index) if fixed_offset is None else fixed_offset
    r0 = residuals(base, meas, index, offset)
    n = r0.size
    sse0 = float(np.sum(r0 * r0))
    rmse0 = rmse(r0.reshape(-1, 3))
    floor = noise_floor(meas)
    rows = []
    for name in candidates:
        eff = trials.world.effect(name)
        params, r1, nev, hist = fit_effect(trials, name, meas, index, fixed_offset, max_evaluations,
                                           start_offset=offset)
        k = sum((eff.params[p].size or 1) for p in eff.fit)
        sse1 = (r1 ** 2) * (n / 3)
        score = bic_delta(n, sse0, sse1, k)
        cut = 1 - r1 / rmse0 if rmse0 > 0 else 0.0
        rows.append({"effect": name, "fitted": {p: params[p] for p in eff.fit}, "parameters": params,
                     "free_parameters": k, "rmse_before": rmse0, "rmse_after": r1, "rmse_cut": cut,
                     "score": score, "evaluations": nev, "explains": bool(cut >= EXPLAINS_CUT and score < 0),
                     "hint": eff.hint})
        if log:
            log(f"  {name:22s} rmse {rmse0:.4f} -> {r1:.4f} m ({cut:+.0%}), score {score:.1f}, "
                f"{nev} trials")
    rows.sort(key=lambda r: r["score"])
    for i, r in enumerate(rows):
        r["rank"] = i + 1
    sig = signatures(trials, base, meas, index, offset, masses, radii, gravity, has_drapery)
    best = rows[0] if rows else None
    if best and best["explains"]:
        verdict = (f"{best['effect']} explains the residual: RMSE {best['rmse_before']:.3g} -> "
                   f"{best['rmse_after']:.3g} m ({best['rmse_cut']:.0%} less) with "
                   + ", ".join(f"{p} = {_fmt(v)}" for p, v in best["fitted"].items()))
    else:
        verdict = (f"no candidate effect explains the residual (best cut "
                   f"{(best['rmse_cut'] if best else 0):.0%}); RMSE {rmse0:.3g} m against a noise floor of "
                   f"{floor:.3g} m estimated from the data")
    return {"time_offset": offset, "rmse_base": rmse0, "noise_floor": floor, "samples": int(n // 3),
            "ranking": rows, "signatures": sig, "verdict": verdict, "trials": trials.count}


def _fmt(v):
    if isinstance(v, tuple):
        return "[" + ", ".join(f"{x:.3g}" for x in v) + "]"
    return f"{v:.4g}"


def table(diag: dict) -> str:
    lines = [f"base model: position RMSE {diag['rmse_base']:.4f} m over {diag['samples']} samples "
             f"(noise floor {diag['noise_floor']:.4f} m, time offset {diag['time_offset']:+.3f} s)", "",
             f"{'rank':>4}  {'effect':22s} {'fitted':28s} {'RMSE after':>10} {'cut':>6} {'score':>9}  explains",
             ]
    for r in diag["ranking"]:
        fitted = ", ".join(f"{p}={_fmt(v)}" for p, v in r["fitted"].items())
        lines.append(f"{r['rank']:>4}  {r['effect']:22s} {fitted:28s} {r['rmse_after']:10.4f} "
                     f"{r['rmse_cut']:6.0%} {r['score']:9.1f}  {'yes' if r['explains'] else 'no'}")
    lines.append("")
    lines.append("signatures in the data:")
    for s in diag["signatures"]:
        lines.append(f"  - {s['text']}" + (f"  -> {s['points_to']}" if s.get("points_to") else ""))
    lines += ["", "verdict: " + diag["verdict"]]
    return "\n".join(lines)
