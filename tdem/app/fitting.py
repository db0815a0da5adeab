"""The fits of a diagnosis (tdem.app.diagnosis): what a fit can turn, the objective, one-dimensional fits.

A Knob is one scalar a fit turns: an effect parameter (or one component of a vector parameter) or a
base-model parameter. The Objective runs a setting of effects and base parameters on the reused
World of tdem.app.comparison.Trials and scores it against the measured tracks with the time offset
between the two clocks fitted (no run: the model is only interpolated again). fit_scalar fits one
knob by a fit that cannot lose: the knob's null is always a trial, a coarse scan over its search
range comes before a bounded Brent search in the bracket of the best scan point, and where the best
sits on an end of the range the search goes on beyond it up to the knob's hard bounds. Each fit
keeps every run it made, from which the profile uncertainty and each track's own optimum are read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tdem.app.comparison import model_at
from tdem.app.measurement import Measurement


# ------------------------------------------------------------------ what a fit can turn
@dataclass(frozen=True)
class Knob:
    """One scalar a fit turns: an effect parameter (or one component of a vector parameter), or a
    base-model parameter (effect None). Searched in u = log10(value) when `log`."""

    label: str
    effect: str | None
    param: str
    component: int | None
    null: float
    search: tuple[float, float]
    bounds: tuple[float, float]
    physical: tuple[float, float, str] | None = None
    unit: str = ""
    log: bool = False


def effect_knobs(effect) -> list[Knob]:
    """The knobs of an effect's fitted parameters (vector components as the Param says)."""
    out = []
    for p in effect.fit:
        spec = effect.params[p]
        search = spec.search or (spec.minimum, spec.maximum)
        comps = [None] if spec.size is None else list(spec.components or range(spec.size))
        for c in comps:
            null = min(max(0.0, spec.minimum), spec.maximum)
            label = p if c is None else f"{p}[{c}]"
            out.append(Knob(label, effect.name, p, c, null, tuple(search), (spec.minimum, spec.maximum),
                            spec.physical, spec.unit))
    return out


@dataclass(frozen=True)
class BaseParameter:
    """A base-model parameter the parameter-misfit rival may change (a scenario value, applied by
    the caller's `use_parameters`): its nominal value, search range, physical range, log scale."""

    name: str
    nominal: float
    lower: float
    upper: float
    physical: tuple[float, float, str] | None = None
    unit: str = ""
    log: bool = False

    def knob(self) -> Knob:
        return Knob(self.name, None, self.name, None, self.nominal, (self.lower, self.upper),
                    (self.lower, self.upper), self.physical, self.unit, self.log)


# ------------------------------------------------------------------ the objective
@dataclass
class Evaluation:
    rmse: float
    sse: np.ndarray
    """per measured track [m^2]"""
    offset: float
    track: object
    ok: bool


class Objective:
    """Runs one setting (effects, base parameters) and scores it against the measurement with the
    time offset fitted (model time = measured time + offset) in `window`, or a fixed offset."""

    def __init__(self, trials, meas: Measurement, index: dict, window, use_parameters=None):
        self.trials, self.meas, self.index = trials, meas, index
        self.window = window
        self.use_parameters = use_parameters
        self.bodies = list(meas.tracks)
        self.counts = np.array([3 * meas.tracks[b].t.size for b in self.bodies])
        self._params = None

    @property
    def n(self) -> int:
        return int(self.counts.sum())

    def sse_at(self, track, tau: float) -> np.ndarray:
        out = np.empty(len(self.bodies))
        for k, body in enumerate(self.bodies):
            tr = self.meas.tracks[body]
            r = tr.position - model_at(track, self.index[body], tr.t + tau)
            out[k] = float(np.sum(r * r))
        return out

    def offset(self, track) -> float:
        if isinstance(self.window, (int, float)):
            return float(self.window)
        from scipy.optimize import minimize_scalar

        lo, hi = self.window
        grid = np.linspace(lo, hi, max(5, int(round((hi - lo) / 0.01)) + 1))
        costs = np.array([self.sse_at(track, x).sum() for x in grid])
        k = int(np.argmin(costs))
        a, b = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
        if b <= a:
            return float(grid[k])
        r = minimize_scalar(lambda x: self.sse_at(track, x).sum(), bounds=(a, b), method="bounded",
                            options={"xatol": 1e-4})
        return float(r.x) if r.fun <= costs[k] else float(grid[k])

    def _use(self, params: dict | None) -> None:
        """Give the trials the base-parameter values ``params`` (when they changed)."""
        if self.use_parameters is not None and params != self._params:
            self.use_parameters(params)
            self._params = dict(params) if params else None

    def prefetch(self, runs) -> int:
        """Run the (settings, params) of ``runs`` ahead as one population (Trials.run_population);
        their evaluations then cost no run. Runs of other base parameters join it as copies of
        their own Models where ``use_parameters`` tells them (its ``model_for(params)``, a
        TrialModel); else only runs that share their base parameters do. Returns how many were
        run so."""
        runs = list(runs)
        if len(runs) < 2:
            return 0
        if all(p == runs[0][1] for _, p in runs):
            self._use(runs[0][1])
            return self.trials.run_population([s for s, _ in runs])
        model_for = getattr(self.use_parameters, "model_for", None)
        if model_for is None:
            return 0
        return self.trials.run_population([s for s, _ in runs], [model_for(p) for _, p in runs])

    def __call__(self, settings: dict, params: dict | None = None) -> Evaluation:
        self._use(params)
        track = self.trials.run(settings)
        ok = track.status == "completed"
        tau = self.offset(track) if ok else 0.0
        sse = self.sse_at(track, tau) if ok else np.full(len(self.bodies), np.inf)
        ok = ok and bool(np.all(np.isfinite(sse)))
        if not ok:
            sse = np.full(len(self.bodies), 1e6 * self.n)
        return Evaluation(float(math.sqrt(sse.sum() / (self.n / 3))), sse, tau, track, ok)


def release_offset(track, meas: Measurement, index: dict, noise: float, span: float = 0.25) -> float | None:
    """The time offset from the release, when every measured track starts at rest at its release
    point: fitted (model time = measured time + offset) to the samples from just before each track
    leaves its release point (the first sample farther than 5 noise) to `span` seconds after, where
    the model is the release and a short free flight; None when a track does not start there."""
    from scipy.optimize import minimize_scalar

    thr = max(5.0 * noise, 0.02)
    pieces, guesses = [], []
    for body, tr in meas.tracks.items():
        b = index[body]
        p0 = track.position[0, b]
        d = np.linalg.norm(tr.position - p0, axis=1)
        if d.size < 3 or d[0] > thr or d[1] > thr or not (d > thr).any():
            return None
        k = int(np.argmax(d > thr))
        dm = np.linalg.norm(track.position[:, b] - p0, axis=1)
        if not (dm > thr).any():
            return None
        j = int(np.argmax(dm > thr))
        guesses.append(float(track.t[j] - tr.t[k]))
        sel = (tr.t >= tr.t[max(k - 3, 0)]) & (tr.t <= tr.t[k] + span)
        pieces.append((b, tr.t[sel], tr.position[sel]))

    def cost(tau):
        return sum(float(np.sum((p - model_at(track, b, t + tau)) ** 2)) for b, t, p in pieces)

    g = float(np.median(guesses))
    grid = np.linspace(g - 0.06, g + 0.06, 25)
    k = int(np.argmin([cost(x) for x in grid]))
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    return float(minimize_scalar(cost, bounds=(a, b), method="bounded", options={"xatol": 1e-5}).x)


# ------------------------------------------------------------------ settings
def knob_settings(base: dict, baseline: dict, values: dict[Knob, float]) -> tuple[dict, dict | None]:
    """(effect settings, base-parameter values) for knob values on top of `base` (effect name ->
    params or None). An effect whose knobs all sit at their null is switched off (the same run)."""
    settings = {k: (dict(v) if v is not None else None) for k, v in base.items()}
    params = {}
    touched = {}
    for knob, v in values.items():
        if knob.effect is None:
            if v != knob.null:
                params[knob.param] = float(v)
            continue
        cur = settings.get(knob.effect) or dict(baseline[knob.effect][1])
        if knob.component is None:
            cur[knob.param] = float(v)
        else:
            vec = list(cur[knob.param])
            vec[knob.component] = float(v)
            cur[knob.param] = tuple(vec)
        settings[knob.effect] = cur
        touched.setdefault(knob.effect, []).append(v != knob.null)
    for name, moved in touched.items():
        if not any(moved) and base.get(name) is None:
            settings[name] = None
    return settings, (params or None)


# ------------------------------------------------------------------ one-dimensional fit
@dataclass
class ScalarFit:
    knob: Knob
    value: float
    best: Evaluation
    evaluations: dict = field(default_factory=dict)
    """value -> Evaluation (every run of this fit)"""
    extended: bool = False


def fit_scalar(objective: Objective, knob: Knob, make, null_eval: Evaluation | None = None,
               scan: int = 4, max_evaluations: int = 6, center: float | None = None) -> ScalarFit:
    """Fit one knob: make(value) -> (settings, params). The null is a trial (null_eval when the
    caller has it); `scan` points over the search range (or around `center`) first; beyond its
    end up to the bounds while the best sits there; then Brent in the bracket of the best."""
    from scipy.optimize import minimize_scalar

    to_u = (lambda v: math.log10(v)) if knob.log else (lambda v: v)
    to_v = (lambda u: 10.0 ** u) if knob.log else (lambda u: u)
    evals: dict[float, Evaluation] = {}
    if null_eval is not None:
        evals[float(knob.null)] = null_eval

    def value(u) -> float:
        """The knob's value at u, within its bounds."""
        return float(min(max(to_v(float(u)), knob.bounds[0]), knob.bounds[1]))

    def f(u):
        v = value(u)
        if v not in evals:
            evals[v] = objective(*make(v))
        return float(evals[v].sse.sum())

    def bracket():
        """The best value so far, its u, the sorted u's tried, its index and its neighbours."""
        us = sorted(to_u(v) for v in evals)
        best_v = min(evals, key=lambda v: evals[v].sse.sum())
        best = to_u(best_v)
        i = us.index(min(us, key=lambda u: abs(u - best)))
        return best_v, best, us, i, us[max(i - 1, 0)], us[min(i + 1, len(us) - 1)]

    lo, hi = to_u(knob.search[0]), to_u(knob.search[1])
    if center is not None:
        w = 0.25 * (hi - lo)
        lo, hi = max(lo, to_u(center) - w), min(hi, to_u(center) + w)
    grid = np.linspace(lo, hi, scan + (0 if center is not None else 1))
    # the null and the scan are known ahead: one population run (Objective.prefetch), then
    # evaluated in order as before
    ahead = [value(u) for u in [to_u(knob.null), *grid]]
    objective.prefetch([make(v) for v in dict.fromkeys(ahead) if v not in evals])
    f(to_u(knob.null))
    for u in grid:
        f(u)
    ulo, uhi = to_u(knob.bounds[0]), to_u(knob.bounds[1])
    extended = False
    for _ in range(6):  # a prior, not a wall: go on past the end the best sits on
        us = sorted(to_u(v) for v in evals)
        best = to_u(min(evals, key=lambda v: evals[v].sse.sum()))
        if best >= us[-1] - 1e-12 and us[-1] < uhi - 1e-12:
            ref = to_u(knob.null) if knob.null < to_v(best) and not knob.log else us[0]
            nxt = min(uhi, best + max(best - ref, 0.25 * (hi - lo)))
        elif best <= us[0] + 1e-12 and us[0] > ulo + 1e-12:
            ref = to_u(knob.null) if knob.null > to_v(best) and not knob.log else us[-1]
            nxt = max(ulo, best - max(ref - best, 0.25 * (hi - lo)))
        else:
            break
        extended = extended or not (lo <= nxt <= hi)
        f(nxt)
    best_v, best, us, i, a, b = bracket()
    if best_v == knob.null and 0 < i < len(us) - 1:
        # the null won the scan: one run at the vertex of the parabola through it and its
        # neighbours decides whether the data ask for the knob at all (the local search follows
        # only if that run improves on the null)
        uu = np.array(us[i - 1:i + 2])
        c = _parabola(uu, [f(u) for u in uu])
        improved = False
        if c[0] > 0:
            vertex = uu[1] - c[1] / (2 * c[0])
            improved = a < vertex < b and f(vertex) < f(uu[1])
        if not improved:
            # a minimum narrower than the scan (a restitution 1 % off moves every rebound): look
            # closer on both sides, a quarter and a sixteenth of the way to each neighbour
            for nb in (a, b):
                if any(f(best + (nb - best) / k) < f(best) for k in (4.0, 16.0)):
                    break
        best_v, best, us, i, a, b = bracket()
    elif best_v == knob.null and len(us) > 1:
        # the null won at an end of the range: look closer to it (a quarter, a sixteenth of the way
        # to its neighbour) before deciding the data do not ask for the knob
        nb = us[1] if i == 0 else us[-2]
        for k in (4.0, 16.0):
            if f(best + (nb - best) / k) < f(best):
                break
        best_v, best, us, i, a, b = bracket()
    if b > a and max_evaluations > 0 and best_v != knob.null:
        minimize_scalar(f, bounds=(a, b), method="bounded",
                        options={"xatol": 1e-2 * (b - a), "maxiter": max_evaluations})
    v = min(evals, key=lambda x: evals[x].sse.sum())
    return ScalarFit(knob, v, evals[v], evals, extended)


def profile_sigma(fit: ScalarFit, n: int, k: int, per_track: int | None = None) -> float | None:
    """Standard error of the knob from the curvature of the SSE near its best value (Delta chi^2
    = 1 with the residual variance SSE_min / (n - k)); None where the curvature is not positive."""
    xs = np.array(sorted(fit.evaluations))
    sse = np.array([fit.evaluations[x].sse.sum() if per_track is None else fit.evaluations[x].sse[per_track]
                    for x in xs])
    if xs.size < 3:
        return None
    i = int(np.argmin(sse))
    order = np.argsort(np.abs(xs - xs[i]))[:5]
    if np.unique(xs[order]).size < 3:
        return None
    c = np.polyfit(xs[order] - xs[i], sse[order], 2)
    if c[0] <= 0:
        return None
    s2 = sse[i] / max(n - k, 1)
    return float(math.sqrt(s2 / c[0]))


def track_optima(fit: ScalarFit) -> list[float]:
    """Each track's own best value of the knob, from the fit's runs (a parabola through the best
    run and its neighbours, kept between them)."""
    xs = np.array(sorted(fit.evaluations))
    out = []
    for t in range(fit.best.sse.size):
        s = np.array([fit.evaluations[x].sse[t] for x in xs])
        i = int(np.argmin(s))
        v = xs[i]
        if 0 < i < xs.size - 1:
            c = _parabola(xs[i - 1:i + 2], s[i - 1:i + 2])
            if c[0] > 0:
                v = float(np.clip(xs[i] - c[1] / (2 * c[0]), xs[i - 1], xs[i + 1]))
        out.append(float(v))
    return out


def _parabola(x, y) -> tuple[float, float]:
    """(a, b) of the parabola y(x1) + b (x - x1) + a (x - x1)^2 through three points (x0 < x1 < x2),
    by divided differences: exact, where a least-squares fit warned of its conditioning when the
    points were close against their magnitude (a stiffness near 1e8)."""
    (x0, x1, x2), (y0, y1, y2) = x, y
    left, right = (y1 - y0) / (x1 - x0), (y2 - y1) / (x2 - x1)
    a = (right - left) / (x2 - x0)
    return float(a), float(left + a * (x1 - x0))


def larger(*values):
    """The largest of the values that are known (None: none is)."""
    known = [v for v in values if v is not None and math.isfinite(v)]
    return max(known) if known else None


def bic_delta(n: int, sse0: float, sse1: float, k: int) -> float:
    """Change of the Bayesian information criterion from adding k parameters (negative is better)."""
    return n * math.log(max(sse1, 1e-300) / max(sse0, 1e-300)) + k * math.log(n)
