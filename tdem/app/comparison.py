"""Model against measurement: trials on one World, error metrics by phase and impact, where the
model fails, effect fitting (diagnose) and calibration.

One :class:`Trials` holds ONE World built with every effect that may be tried (the scenario's own
plus the candidates, switched off), and runs a trial by setting effect parameters (Taichi fields),
``World.reset()`` and a run, so hundreds of trials cost no recompilation. Trials known ahead (a
scan) can run as one population: copies of the Model in the same World, each copy's bodies with
its own effect values and, where the trials differ in base parameters (a restitution, a friction
angle), its own Model's contact laws and bodies (``Trials.run_population``, ``TrialModel``).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field

import numpy as np

from tdem.app.measurement import Measurement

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
    crossings: list = field(default_factory=list)
    """tdem.gauges.Crossing of the watched bodies (when the run was asked for them)."""
    impacts_lost: int = 0
    """impacts that ended while the World's impact log was full (ImpactLog.lost): their slope
    contacts are missing from ``contacts`` and ``impacts``, and so from the phases compared."""


@dataclass(frozen=True)
class TrialModel:
    """A Model trials may run on the Trials' World (``Trials.use_model``'s arguments): the
    scenario compiled with other base-parameter values. tag: what identifies it among kept runs
    (the values that made it)."""

    model: object
    timestep: float | None
    safety: float | None
    tag: object


class _Collector:
    """The samples a trial keeps: time, positions, velocities, pair contacts (packed with each
    sample: tdem.snapshot) and the impacts; a launch's samples come as arrays (on_samples)."""

    def __init__(self):
        self.t, self.p, self.v, self.pc, self.imp = [], [], [], [], []

    def on_sample(self, s):
        self.t.append(np.array([s.time]))
        self.p.append(s.position[None].copy())
        self.v.append(s.velocity[None].copy())
        self.pc.append(s.pair_contact[None].copy())
        if len(s.impacts):
            self.imp.append(s.impacts)

    def on_samples(self, a):
        # (views of the launch's own read-back, which nothing else keeps or writes)
        self.t.append(a.time)
        self.p.append(a.position)
        self.v.append(a.velocity)
        self.pc.append(a.pair_contact)
        if len(a.impacts):
            self.imp.append(a.impacts)


class Trials:
    """Runs the model with effect settings on one reused World.

    after_reset(world): called after every ``World.reset()`` (re-installs a drapery, which is not
    part of the reset). gauges / watch: gauges and the body indices whose crossings every run
    records. The last `keep` runs are kept by their settings (the effects' states and the
    Model): a trial asked for again (the base model, the first probes of a fit that starts where
    another did) costs no run; runs with observers are always run."""

    keep = 24
    keep_bytes = 256 * 2 ** 20
    """at most this many runs and this much memory are kept"""

    def __init__(self, world, duration: float, output_every: float, after_reset=None, gauges=(),
                 watch=()):
        self.world, self.duration, self.output_every = world, float(duration), float(output_every)
        self.after_reset = after_reset
        self.gauges, self.watch = list(gauges), list(watch)
        self.count = 0
        self.population_runs = 0
        """how many of the ``count`` runs ran in populations (run_population)"""
        self.reused = 0
        self.impacts_lost = 0
        """impacts lost by all the runs so far (ModelTrack.impacts_lost), for the commands' reports"""
        self.baseline = {e.name: (e.enabled, dict(e.values)) for e in world.effects}
        self._model_version = 0
        self._kept: dict = {}

    def use_model(self, model, timestep: float | None, safety: float | None, tag=None) -> None:
        """Later trials run `model` (same geometry as the World's; ValueError otherwise), e.g. the
        scenario with another friction angle, restitution, density or release velocity. tag: what
        identifies the model among kept runs (the values that made it); None: a new one."""
        from tdem.reparam import load_parameters

        load_parameters(self.world, model, timestep, safety)
        self._unnamed = getattr(self, "_unnamed", 0) + 1
        self._model_version = tag if tag is not None else ("model", self._unnamed)

    def _resolve(self, settings: dict | None, version=None) -> tuple[dict, tuple]:
        """Each effect's (on, values) for ``settings`` (on top of the scenario's own state), and
        the key the run is kept under (on the Model of tag ``version``; None: the one in use)."""
        state = {}
        for e in self.world.effects:
            on, vals = self.baseline[e.name]
            state[e.name] = (on, dict(vals))
        for name, params in (settings or {}).items():
            on, vals = state[self.world.effect(name).name]
            state[name] = (False, vals) if params is None else (True, {**vals, **params})
        for e in self.world.effects:  # (normalised as Effect.set keeps them)
            on, vals = state[e.name]
            state[e.name] = (on, e.checked(vals))
        key = (self._model_version if version is None else version, self.duration) + tuple(
            (e.name, state[e.name][0], tuple(sorted(state[e.name][1].items()))) for e in self.world.effects)
        return state, key

    def run(self, settings: dict | None = None, observers=()) -> ModelTrack:
        """settings: effect name -> params dict (enabled with them) or None (disabled); effects not
        named keep the scenario's own state. Do not modify the returned track (it may be kept)."""
        from tdem.gauges import GaugeMonitor

        w = self.world
        state, key = self._resolve(settings)
        for e in w.effects:
            on, vals = state[e.name]
            e.set(**vals)
            e.enable(on)
        if not observers and key in self._kept:
            self.reused += 1
            return self._kept[key]
        w.reset()
        if self.after_reset is not None:
            self.after_reset(w)
        monitor = None
        if self.gauges and self.watch:
            m = w.model
            monitor = GaugeMonitor(self.gauges, m.body_mass, m.body_principal_inertia, self.watch,
                                   m.vertices, m.facets)
        col, status, lost = self._simulate([*observers] + ([monitor] if monitor is not None else []))
        self.count += 1
        track = self._track(col, status, lost, np.arange(w.B), monitor.crossings if monitor is not None else [])
        self._keep(key, track)
        return track

    def run_population(self, settings_list, models=None) -> int:
        """Run the trials of ``settings_list`` not kept yet as one population: copies of the
        World's Model in it (tdem.batch.merge_models), each copy's bodies with its own effect
        values (Effect.set_for), stepped together; each copy's track is what ``run`` gives for
        its settings, bit for bit (the copies never touch), and is kept, so that ``run`` of
        those settings costs no run. models: per settings the TrialModel it runs on (after
        ``use_model`` of it), or None for the Model in use: copies of other Models bring their
        own contact laws (copies of the body groups), masses and releases. Returns how many were
        run: none where the World has no room for the copies or their groups (tdem.rooms), the
        Models' time steps differ, a drapery is re-installed after resets, a copy diverged or
        lost impacts, or the trials record gauge crossings (then ``run`` runs them one by
        one)."""
        from tdem.batch import merge_models
        from tdem.reparam import geometry_difference
        from tdem.timestep import chosen_step

        w = self.world
        models = [None] * len(settings_list) if models is None else list(models)
        todo, keys = [], set()
        for settings, choice in zip(settings_list, models):
            state, key = self._resolve(settings, None if choice is None else choice.tag)
            if key not in self._kept and key not in keys:
                todo.append((state, key, choice))
                keys.add(key)
        if len(todo) < 2 or self.after_reset is not None or (self.gauges and self.watch) or len(todo) > self.keep:
            return 0
        single, dt = w.model, w.dt
        if any(c is not None and geometry_difference(single, c.model) is not None for _, _, c in todo):
            return 0  # (run refuses it: use_model's ValueError)
        try:
            steps = {dt if c is None else chosen_step(c.model, c.timestep, c.safety)[0] for _, _, c in todo}
        except ValueError:  # (run reports it, as use_model does)
            return 0
        if len(steps) != 1:
            return 0
        try:
            merged, copies = merge_models([single if c is None else c.model for _, _, c in todo],
                                          [f"trial{k}" for k in range(len(todo))])
        except ValueError:  # (Models that cannot share a World: run one by one)
            return 0
        if w.layout_mismatch(merged) is not None:
            return 0
        w.reset(merged, steps.pop())
        try:
            for (state, _, _), bodies in zip(todo, copies):
                for e in w.effects:
                    on, vals = state[e.name]
                    e.set_for(bodies, **vals)
                    e.enable_for(bodies, on)
            col, status, lost = self._simulate([])
            if status != "completed" or lost:
                self.impacts_lost -= lost  # (run counts them, one by one)
                return 0
            tracks = [self._track(col, status, 0, bodies, []) for bodies in copies]
        finally:
            w.reset(single, dt)  # (every body as set and enable gave all: run sets them again)
        self.count += len(todo)
        self.population_runs += len(todo)
        for (_, key, _), track in zip(todo, tracks):
            self._keep(key, track)
        return len(todo)

    def _simulate(self, observers) -> tuple["_Collector", str, int]:
        """Run the reset World for the duration: (samples, status, impacts lost)."""
        from tdem.simulation import Diverged, run

        w = self.world
        col = _Collector()
        status = "completed"
        try:
            run(w, self.duration, self.output_every, [col, *observers])
        except Diverged:
            status = "diverged"
        lost = int(w.impacts.lost[None])  # (a reset World starts at 0)
        self.impacts_lost += lost
        return col, status, lost

    def _track(self, col, status: str, lost: int, bodies: np.ndarray, crossings) -> ModelTrack:
        """The ModelTrack of ``bodies`` (the World's indices, in order: a trial's bodies, or one
        copy's of a population) from the samples, their bodies numbered from 0."""
        w = self.world
        bodies = np.asarray(bodies)
        imp = np.concatenate(col.imp) if col.imp else np.zeros((0, 18))
        local = np.full(w.B, -1)
        local[bodies] = np.arange(bodies.size)
        if len(imp):
            own = local[imp[:, 0].astype(np.int64)]
            imp = imp[own >= 0]  # (a copy: the body column renumbered in it)
            imp[:, 0] = own[own >= 0]
        contacts = [[] for _ in range(bodies.size)]
        for row in imp:
            contacts[int(row[0])].append((float(row[1]), float(row[2])))
        open_now = w.impacts.open_contacts()[:w.B][bodies]
        starts = w.impacts.start_time.to_numpy()[:w.B][bodies]
        for k in range(bodies.size):
            if open_now[k]:
                contacts[k].append((float(starts[k]), math.inf))
        t, p, v, pc = (np.concatenate(x) for x in (col.t, col.p, col.v, col.pc))
        return ModelTrack(t, p[:, bodies], v[:, bodies], pc[:, bodies], contacts, imp, status, crossings, lost)

    def _keep(self, key, track: ModelTrack) -> None:
        self._kept[key] = track
        size = track.position.nbytes + track.velocity.nbytes + track.pair_contact.nbytes
        while self._kept and (len(self._kept) > self.keep or len(self._kept) * size > self.keep_bytes):
            self._kept.pop(next(iter(self._kept)))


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


def smooth_track(t: np.ndarray, p: np.ndarray, v: np.ndarray | None = None,
                 window: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """Smoothed position and velocity (M,3) at the measured times t [s] from noisy positions p
    [m]: a least-squares quadratic in time over the samples within +-window/2 of each time (exact
    in free flight; its derivative gives the velocity, never a difference of raw samples). Given
    measured velocities v [m/s], the velocity is their local linear fit instead."""
    ps, vs = np.zeros_like(p), np.zeros_like(p)
    for k in range(t.size):
        m = np.flatnonzero(np.abs(t - t[k]) <= 0.5 * window)
        if m.size < 5:
            m = np.argsort(np.abs(t - t[k]))[:5]
        tt = t[m] - t[k]
        co = np.polyfit(tt, p[m], 2)  # (3 coefficients, 3 coordinates)
        ps[k], vs[k] = co[2], co[1]
        if v is not None:
            vs[k] = np.polyfit(tt, v[m], 1)[1]
    return ps, vs


_SPEEDS: dict[bytes, np.ndarray] = {}
"""Speeds of measured tracks by the digest of their samples: a diagnosis compares one measurement
with a model track dozens of times, and the local fits cost a millisecond per hundred samples."""


def _speed_from_positions(t: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Speed [m/s] at the times t from the positions p (smooth_track's local fits)."""
    t, p = np.ascontiguousarray(t, float), np.ascontiguousarray(p, float)
    key = hashlib.blake2b(t.tobytes() + p.tobytes(), digest_size=16).digest()
    if key not in _SPEEDS:
        if len(_SPEEDS) >= 64:
            _SPEEDS.pop(next(iter(_SPEEDS)))
        _SPEEDS[key] = np.linalg.norm(smooth_track(t, p)[1], axis=1)
    return _SPEEDS[key].copy()


def _fit_velocity(t, p, g, t_ref):
    """Velocity at t_ref of a free-flight parabola fitted to (t, p) with gravity g."""
    tt = t - t_ref
    q = p - 0.5 * np.outer(tt * tt, g)
    return np.array([np.polyfit(tt, q[:, c], 1)[0] for c in range(3)])


# ------------------------------------------------------------------ gauges
def measured_crossings(tr, gauges, mass: float, vertices=None, triangles=None,
                       window: float = 0.2) -> list:
    """Gauge crossings of a measured track (tdem.gauges.Crossing, body 0, measured clock): the
    gauge monitor run on the smoothed track (:func:`smooth_track`: positions and velocities from
    local quadratic fits, or the measured velocities' local fit), so the crossing time is
    interpolated on the Hermite path and the speed is never a difference of noisy samples.
    Kinetic energy is translational only (the spin is not measured)."""
    from types import SimpleNamespace

    from tdem.gauges import GaugeMonitor

    ps, vs = smooth_track(tr.t, tr.position, tr.velocity, window)
    mon = GaugeMonitor(list(gauges), np.array([mass]), np.ones((1, 3)), [0],
                       np.zeros((0, 3)) if vertices is None else vertices,
                       np.zeros((0, 3), np.int32) if triangles is None else triangles)
    zero, quat = np.zeros((1, 3)), np.array([[1.0, 0.0, 0.0, 0.0]])
    for k in range(tr.t.size):
        mon.on_sample(SimpleNamespace(time=float(tr.t[k]), position=ps[k:k + 1], velocity=vs[k:k + 1],
                                      angular_velocity=zero, orientation=quat))
    return mon.crossings


def gauge_comparison(model_crossings: list, measured: list, table: list | None, offset: float,
                     mass: float, source: str) -> list[dict]:
    """Per gauge and crossing (k-th measured with k-th model crossing of the same gauge): arrival
    time, speed and kinetic energy measured and model, errors model - measured. Times in the
    measured clock (model time - offset). table: rows (gauge, t, speed or None) of a measured
    gauge-crossing table, which take the place of the track's crossings of that gauge."""
    out = []
    names = list(dict.fromkeys([c.gauge for c in model_crossings] + [c.gauge for c in measured]
                               + [r[0] for r in (table or [])]))
    for g in names:
        mod = sorted((c for c in model_crossings if c.gauge == g), key=lambda c: c.t)
        trk = sorted((c for c in measured if c.gauge == g), key=lambda c: c.t)
        rows = sorted((r for r in (table or []) if r[0] == g), key=lambda r: r[1])
        if rows:
            meas = []
            for k, (_, t, speed) in enumerate(rows):
                # a table without speeds takes the track's speed at the same crossing
                if speed is None and k < len(trk):
                    speed, src = trk[k].speed, f"crossing table (speed from {source})"
                else:
                    src = "crossing table"
                meas.append((t, speed, src, None))
        else:
            meas = [(c.t, c.speed, source, c.position.tolist()) for c in trk]
        for k in range(max(len(mod), len(meas))):
            e = {"gauge": g, "crossing": k + 1}
            m = mod[k] if k < len(mod) else None
            d = meas[k] if k < len(meas) else None
            ke_m = None if m is None else 0.5 * mass * m.speed ** 2
            ke_d = None if d is None or d[1] is None else 0.5 * mass * d[1] ** 2
            e.update({
                "source": None if d is None else d[2],
                "t_measured": None if d is None else float(d[0]),
                "t_model": None if m is None else float(m.t - offset),
                "speed_measured": None if d is None or d[1] is None else float(d[1]),
                "speed_model": None if m is None else float(m.speed),
                "kinetic_energy_measured": ke_d,
                "kinetic_energy_model": ke_m,
                "kinetic_energy_model_total": None if m is None else float(m.kinetic_energy),
                "position_measured": None if d is None else d[3],
                "position_model": None if m is None else m.position.tolist(),
            })
            both = m is not None and d is not None
            e["arrival_error"] = e["t_model"] - e["t_measured"] if both else None
            e["speed_error"] = (e["speed_model"] - e["speed_measured"]
                                if both and e["speed_measured"] is not None else None)
            e["kinetic_energy_error"] = ke_m - ke_d if both and ke_d is not None else None
            e["note"] = None if both else ("the model does not cross" if m is None else
                                           "the measured block does not cross")
            out.append(e)
    return out


# ------------------------------------------------------------------ compare
def compare(track: ModelTrack, meas: Measurement, index: dict[str, int], offset: float, gravity,
            has_drapery: bool = False, masses: dict[str, float] | None = None, gauges=(),
            slope=None) -> dict:
    """The comparison report (compare.json): per body the errors overall, by phase, by impact,
    at the gauges (track.crossings against the measured track's, or meas.crossings where a
    gauge-crossing table was given) and where the model fails. slope: (vertices, triangles) for
    passing heights."""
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
                # the model's rebound by the same parabolas through its positions at the measured
                # times (what the measured ratio is to be compared with: the fit's own bias, e.g.
                # a bounce or roll inside the window, is then the same on both sides), and how far
                # the data are from the model there (a ratio means little once the paths part)
                pb = model_at(track, b, tr.t[before] + offset)
                pa = model_at(track, b, tr.t[after] + offset)
                mvi = _fit_velocity(tr.t[before], pb, g, t0)
                mvo = _fit_velocity(tr.t[after], pa, g, t1)
                entry["model_ratio_sampled"] = float(np.linalg.norm(mvo) / max(np.linalg.norm(mvi), 1e-12))
                entry["path_error"] = float(max(np.linalg.norm(tr.position[before] - pb, axis=1).max(),
                                                np.linalg.norm(tr.position[after] - pa, axis=1).max()))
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
        if gauges:
            mass = masses.get(body, float("nan")) if masses else float("nan")
            meas_c = measured_crossings(tr, gauges, mass, *(slope or (None, None)))
            source = "measured velocities" if tr.velocity is not None else "smoothed positions"
            entry["gauges"] = gauge_comparison([c for c in track.crossings if c.body == b], meas_c,
                                               meas.crossings.get(body), offset, mass, source)
        if masses and body in masses:
            entry["final_kinetic_energy_measured"] = 0.5 * masses[body] * float(v_meas[-1]) ** 2
            entry["final_kinetic_energy_model"] = 0.5 * masses[body] * float(v_model[-1]) ** 2
        report["bodies"][body] = entry
    report["position_rmse"] = rmse(np.concatenate(all_res))
    return report


NOISE_WINDOW_SAMPLES = 6
"""the fewest samples in a window of noise_floor's local quadratic fits: three leave a quadratic
no residual at all (25 Hz data in 0.12 s windows gave a noise floor of 4e-15 m for 5 cm of
noise), six leave it three degrees of freedom"""


def noise_floor(meas: Measurement, window: float = 0.12) -> float:
    """Measurement noise (per-sample position scatter, 3-D RMS [m]) from local quadratic fits of
    the data alone, over windows of `window` [s] or NOISE_WINDOW_SAMPLES samples, whichever is
    longer (the median over the windows keeps those that hold a contact out)."""
    scat = []
    for tr in meas.tracks.values():
        t, p = tr.t, tr.position
        step = max(NOISE_WINDOW_SAMPLES, int(round(window / float(np.median(np.diff(t))))))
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
    from tdem.app.measurement import Track

    rng = np.random.default_rng(seed)
    t_end = track.t[-1] if t_end is None else t_end
    t = np.arange(0.0, t_end + 1e-9, 1.0 / rate)
    out = {}
    for body, b in names.items():
        p = model_at(track, b, t)
        out[body] = Track(t.copy(), p + rng.normal(0.0, noise, p.shape))
    return out
