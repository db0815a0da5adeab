"""Model against measurement: trials on one World, error metrics by phase and impact, where the
model fails, effect fitting (diagnose) and calibration.

One :class:`Trials` holds ONE World built with every effect that may be tried (the scenario's own
plus the candidates, switched off), and runs a trial by setting effect parameters (Taichi fields),
``World.reset()`` and a run, so hundreds of trials cost no recompilation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tdem.measurement import Measurement

PHASES = ("free_flight", "impact", "rolling_sliding", "drapery_contact")
IMPACT_WINDOW = 0.05
"""[s] the first part of a slope contact that counts as impact; the rest is rolling/sliding."""


@dataclass
class ModelTrack:
    """Model samples: t (N,), position/velocity (N,B,3), pair_contact (N,B) bool (touching another
    body: the drapery or a block), contacts: per body a list of (t_start, t_end) slope contacts,
    impacts: rows of tdem.impacts.IMPACT_COLUMNS."""

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    pair_contact: np.ndarray
    contacts: list[list[tuple[float, float]]]
    impacts: np.ndarray
    status: str = "completed"


class _Collector:
    def __init__(self, world):
        self.world = world
        self.t, self.p, self.v, self.pc, self.imp = [], [], [], [], []

    def on_sample(self, s):
        self.t.append(s.time)
        self.p.append(s.position.copy())
        self.v.append(s.velocity.copy())
        self.pc.append(self.world.body_pair_contacts())
        if len(s.impacts):
            self.imp.append(s.impacts)


class Trials:
    """Runs the model with effect settings on one reused World."""

    def __init__(self, world, duration: float, output_every: float):
        self.world, self.duration, self.output_every = world, float(duration), float(output_every)
        self.count = 0
        self.baseline = {e.name: (e.enabled, dict(e.values)) for e in world.effects}

    def run(self, settings: dict | None = None, observers=()) -> ModelTrack:
        """settings: effect name -> params dict (enabled with them) or None (disabled); effects not
        named keep the scenario's own state."""
        from tdem.simulation import Diverged, run

        w = self.world
        for e in w.effects:
            on, vals = self.baseline[e.name]
            e.set(**vals)
            e.enable(on)
        for name, params in (settings or {}).items():
            e = w.effect(name)
            if params is None:
                e.enable(False)
            else:
                e.set(**params)
                e.enable(True)
        w.reset()
        col = _Collector(w)
        status = "completed"
        try:
            run(w, self.duration, self.output_every, [col, *observers])
        except Diverged:
            status = "diverged"
        self.count += 1
        imp = np.concatenate(col.imp) if col.imp else np.zeros((0, 18))
        B = w.B
        contacts = [[] for _ in range(B)]
        for row in imp:
            contacts[int(row[0])].append((float(row[1]), float(row[2])))
        open_now = w.impacts.open_contacts()[:B]
        starts = w.impacts.start_time.to_numpy()[:B]
        for b in range(B):
            if open_now[b]:
                contacts[b].append((float(starts[b]), math.inf))
        return ModelTrack(np.array(col.t), np.array(col.p), np.array(col.v), np.array(col.pc),
                          contacts, imp, status)


# ------------------------------------------------------------------ interpolation and errors
def model_at(track: ModelTrack, b: int, t: np.ndarray, what: str = "position") -> np.ndarray:
    """Model position/velocity of body b at times t, linear between samples, clamped at the ends
    (before release the block is where it was released)."""
    src = getattr(track, what)[:, b, :]
    tt = np.clip(t, track.t[0], track.t[-1])
    return np.column_stack([np.interp(tt, track.t, src[:, k]) for k in range(3)])


def rmse(res: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(res * res, axis=1)))) if len(res) else float("nan")


def estimate_offset(track: ModelTrack, meas: Measurement, index: dict[str, int],
                    max_offset: float = 0.5) -> float:
    """Time offset tau [s] (model time = measured time + tau) minimising the position RMSE."""
    def cost(tau):
        sse, n = 0.0, 0
        for body, tr in meas.tracks.items():
            r = tr.position - model_at(track, index[body], tr.t + tau)
            sse += float(np.sum(r * r))
            n += r.shape[0]
        return sse / max(n, 1)

    grid = np.linspace(-max_offset, max_offset, 41)
    costs = [cost(x) for x in grid]
    k = int(np.argmin(costs))
    from scipy.optimize import minimize_scalar

    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    if hi - lo <= 0:
        return float(grid[k])
    r = minimize_scalar(cost, bounds=(lo, hi), method="bounded", options={"xatol": 1e-4})
    return float(r.x)


def residuals(track: ModelTrack, meas: Measurement, index: dict[str, int], offset: float) -> np.ndarray:
    """All position residuals (measured - model), bodies in file order, flattened (3M,)."""
    out = [(tr.position - model_at(track, index[b], tr.t + offset)).ravel() for b, tr in meas.tracks.items()]
    return np.concatenate(out)


def total_rmse(track, meas, index, offset) -> float:
    r = residuals(track, meas, index, offset).reshape(-1, 3)
    return rmse(r)


# ------------------------------------------------------------------ phases
def phases_at(track: ModelTrack, b: int, t: np.ndarray, has_drapery: bool) -> np.ndarray:
    """Phase label (index into PHASES) of body b in the model at times t (model time)."""
    out = np.zeros(t.size, dtype=np.int64)
    for (t0, t1) in track.contacts[b]:
        inside = (t >= t0) & (t <= t1)
        long_contact = (t1 - t0) > 2 * IMPACT_WINDOW
        out[inside & ((t - t0 <= IMPACT_WINDOW) | (not long_contact))] = 1
        out[inside & (t - t0 > IMPACT_WINDOW) & long_contact] = 2
    # impacts shorter than the sample spacing still mark the samples next to them
    for (t0, t1) in track.contacts[b]:
        near = (t >= t0 - 0.5 * IMPACT_WINDOW) & (t <= min(t1, t0 + IMPACT_WINDOW) + 0.5 * IMPACT_WINDOW)
        out[near & (out == 0)] = 1
    if track.pair_contact.size:
        k = np.clip(np.searchsorted(track.t, t), 0, track.t.size - 1)
        touching = track.pair_contact[k, b]
        out[touching & (out == 0)] = 3 if has_drapery else 1
    return out


def _smooth(x: np.ndarray, n: int) -> np.ndarray:
    if n <= 1 or x.size < n:
        return x
    k = np.ones(n) / n
    pad = np.concatenate([np.full(n // 2, x[0]), x, np.full(n - 1 - n // 2, x[-1])])
    return np.convolve(pad, k, mode="valid")


def _speed_from_positions(t: np.ndarray, p: np.ndarray, window: float = 0.1) -> np.ndarray:
    """Measured speed by a local linear fit over +-window/2 (the data are not interpolated)."""
    v = np.zeros_like(p)
    for k in range(t.size):
        m = np.abs(t - t[k]) <= 0.5 * window
        if m.sum() < 3:
            m = np.argsort(np.abs(t - t[k]))[:3]
        tt = t[m] - t[k]
        for c in range(3):
            v[k, c] = np.polyfit(tt, p[m, c], 1)[0]
    return np.linalg.norm(v, axis=1)


def _fit_velocity(t, p, g, t_ref):
    """Velocity at t_ref of a free-flight parabola fitted to (t, p) with gravity g."""
    tt = t - t_ref
    q = p - 0.5 * np.outer(tt * tt, g)
    return np.array([np.polyfit(tt, q[:, c], 1)[0] for c in range(3)])


# ------------------------------------------------------------------ compare
def compare(track: ModelTrack, meas: Measurement, index: dict[str, int], offset: float, gravity,
            has_drapery: bool = False, masses: dict[str, float] | None = None) -> dict:
    """The comparison report (compare.json): per body the errors overall, by phase, by impact and
    where the model fails."""
    g = np.asarray(gravity, float)
    report = {"time_offset": offset, "bodies": {}}
    all_res = []
    for body, tr in meas.tracks.items():
        b = index[body]
        tm = tr.t + offset
        sim = model_at(track, b, tm)
        res = tr.position - sim
        all_res.append(res)
        err = np.linalg.norm(res, axis=1)
        kmax = int(np.argmax(err))
        v_model = np.linalg.norm(model_at(track, b, tm, "velocity"), axis=1)
        v_meas = (np.linalg.norm(tr.velocity, axis=1) if tr.velocity is not None
                  else _speed_from_positions(tr.t, tr.position))
        p0 = track.position[0, b]
        runout_meas = float(np.linalg.norm((tr.position[-1] - p0)[:2]))
        runout_model = float(np.linalg.norm((sim[-1] - p0)[:2]))
        ph = phases_at(track, b, tm, has_drapery)
        # error growth by phase: net increase of the smoothed error over steps that start in it
        spacing = float(np.median(np.diff(tr.t)))
        es = _smooth(err, max(1, int(round(0.1 / spacing))))
        growth = np.diff(es)
        by_phase = {}
        total_pos = 0.0
        for k, name in enumerate(PHASES):
            m = ph == k
            gm = ph[:-1] == k
            by_phase[name] = {"samples": int(m.sum()), "time": float(m.sum() * spacing),
                              "rmse": rmse(res[m]) if m.any() else None,
                              "error_growth": float(growth[gm].sum()) if gm.any() else 0.0}
            total_pos += max(0.0, by_phase[name]["error_growth"])
        for name in PHASES:
            by_phase[name]["growth_share"] = (max(0.0, by_phase[name]["error_growth"]) / total_pos
                                              if total_pos > 0 else 0.0)
        # impacts: measured rebound from parabolas fitted just before and after each model impact
        impacts = []
        rows = track.impacts[track.impacts[:, 0].astype(int) == b] if len(track.impacts) else []
        for row in rows:
            t0, t1 = row[1] - offset, row[2] - offset
            before = (tr.t >= t0 - 0.15) & (tr.t <= t0 - 0.005)
            after = (tr.t >= t1 + 0.005) & (tr.t <= t1 + 0.15)
            ends = [c for c in track.contacts[b] if c[0] > row[2] + 1e-9]
            if ends:
                after &= tr.t + offset < ends[0][0] - 0.005
            entry = {"t_start": float(row[1]), "t_end": float(row[2]), "position": row[3:6].tolist(),
                     "model_v_in": row[6:9].tolist(), "model_v_out": row[9:12].tolist()}
            mi, mo = np.linalg.norm(row[6:9]), np.linalg.norm(row[9:12])
            entry["model_ratio"] = float(mo / mi) if mi > 0 else None
            if before.sum() >= 3 and after.sum() >= 3:
                vi = _fit_velocity(tr.t[before], tr.position[before], g, t0)
                vo = _fit_velocity(tr.t[after], tr.position[after], g, t1)
                entry["measured_v_in"], entry["measured_v_out"] = vi.tolist(), vo.tolist()
                entry["measured_ratio"] = float(np.linalg.norm(vo) / np.linalg.norm(vi))
                c = np.dot(vo, row[9:12]) / max(np.linalg.norm(vo) * mo, 1e-12)
                entry["direction_error_deg"] = float(np.degrees(np.arccos(np.clip(c, -1, 1))))
            impacts.append(entry)
        # where it fails: windows where the smoothed error grows fastest
        win = max(2, int(round(0.2 / spacing)))
        rate = np.array([(es[min(k + win, es.size - 1)] - es[k]) / (tr.t[min(k + win, es.size - 1)] - tr.t[k])
                         for k in range(max(es.size - 1, 1))]) if es.size > 1 else np.zeros(0)
        windows = []
        used = np.zeros(rate.size, bool)
        for k in np.argsort(-rate):
            if len(windows) == 3 or rate[k] <= 0:
                break
            if used[max(0, k - win):k + win].any():
                continue
            used[k] = True
            k1 = min(k + win, tr.t.size - 1)
            counts = np.bincount(ph[k:k1 + 1], minlength=len(PHASES))
            windows.append({"t_from": float(tr.t[k]), "t_to": float(tr.t[k1]),
                            "growth_rate": float(rate[k]), "phase": PHASES[int(np.argmax(counts))],
                            "model_position": sim[(k + k1) // 2].tolist(),
                            "error_at_end": float(err[k1])})
        worst_phase = max(PHASES, key=lambda n: by_phase[n]["growth_share"])
        entry = {
            "samples": int(tr.t.size), "t_range": [float(tr.t[0]), float(tr.t[-1])],
            "position_rmse": rmse(res), "position_max": float(err[kmax]), "position_max_at": float(tr.t[kmax]),
            "speed_rmse": float(np.sqrt(np.mean((v_meas - v_model) ** 2))),
            "run_out_measured": runout_meas, "run_out_model": runout_model,
            "run_out_error": runout_model - runout_meas,
            "final_position_error": res[-1].tolist(),
            "by_phase": by_phase, "impacts": impacts, "where_it_fails": windows,
            "fails_most_in": worst_phase,
        }
        if masses and body in masses:
            entry["final_kinetic_energy_measured"] = 0.5 * masses[body] * float(v_meas[-1]) ** 2
            entry["final_kinetic_energy_model"] = 0.5 * masses[body] * float(v_model[-1]) ** 2
        report["bodies"][body] = entry
    report["position_rmse"] = rmse(np.concatenate(all_res))
    return report


def noise_floor(meas: Measurement, window: float = 0.12) -> float:
    """Measurement noise (per-sample position scatter, 3-D RMS [m]) from local quadratic fits of
    the data alone."""
    scat = []
    for tr in meas.tracks.values():
        t, p = tr.t, tr.position
        step = max(3, int(round(window / float(np.median(np.diff(t))))))
        for k in range(0, t.size - step, step):
            tt = t[k:k + step] - t[k]
            for c in range(3):
                co = np.polyfit(tt, p[k:k + step, c], 2)
                r = p[k:k + step, c] - np.polyval(co, tt)
                scat.append(np.sum(r * r) / max(step - 3, 1))
    return float(np.sqrt(3 * np.median(scat))) if scat else 0.0


def synthetic(track: ModelTrack, names: dict[str, int], rate: float = 50.0, noise: float = 0.01,
              seed: int = 0, t_end: float | None = None):
    """Synthetic measurements from a model track: positions at `rate` [Hz] (interpolated from the
    model samples), Gaussian noise of `noise` [m] per coordinate. Returns {body: Track}."""
    from tdem.measurement import Track

    rng = np.random.default_rng(seed)
    t_end = track.t[-1] if t_end is None else t_end
    t = np.arange(0.0, t_end + 1e-9, 1.0 / rate)
    out = {}
    for body, b in names.items():
        p = model_at(track, b, t)
        out[body] = Track(t.copy(), p + rng.normal(0.0, noise, p.shape))
    return out
