"""Running a batch of sweep runs in one process: compile each run's scenario, put the runs that can
share a world into one (tdem.batch.merge_models), step it once for all, and hand back one record
per run as each run ends.

Each process keeps the Worlds it built (a few, most recently used first) and resets one to the
next batch's merged Model when the layout matches (World.layout_mismatch: the same slope, bodies
and spheres of the same size class, a batch of fewer blocks too), so a worker compiles its kernels
once, not once per batch. A
drapery run has a world to itself (its blocks would load every run's mesh), reset and with the
settled mesh loaded from the installation cache (a temporary one of the process when the scenario
says ``install.cache: false``).

A run ends when its own stop rule says so (all its blocks at rest, past the gauge or out of the
domain) or at the duration; its blocks are then held still and its observers stop listening, so the
record is what the run would give alone, stepped with the same dt. A batch that fails (a blow-up, an
overflow) is run again one run per world, so the error lands on the run that caused it.
"""

from __future__ import annotations

import os
import socket
import threading
import time
import traceback

import numpy as np

from tdem.app.assembly import Assembly, process_worlds

RECORD_VERSION = 1

_worlds = process_worlds()  # this process's worlds, most recently used first
_install_dir: list[str] = []
_lock = threading.Lock()  # a Dask worker with several threads runs one batch at a time here


def world_for(compiled, classes, model, dt: float):
    """A World for ``model`` (one run's, or a merged batch's) with the effects of ``classes``
    stepping at ``dt`` [s], from this process's cache of worlds (tdem.app.assembly.WorldCache:
    reset to ``model`` when the layout and effect classes match, without compiling). Returns
    (world, reused)."""
    return _worlds.get(compiled, classes, model=model, dt=dt)


def _process_install_dir() -> str:
    """A folder for this process's settled meshes when the scenario keeps none (removed at exit)."""
    if not _install_dir:
        import atexit
        import shutil
        import tempfile

        d = tempfile.mkdtemp(prefix="tdem-install-")
        atexit.register(shutil.rmtree, d, True)
        _install_dir.append(d)
    return _install_dir[0]


class PointMonitor:
    """Closest approach in plan of each watched body's centre to points of interest (at the
    samples): minimum distance [m], time, speed and kinetic energy there, whether within radius."""

    def __init__(self, points: list[dict], bodies: list[int], mass: np.ndarray):
        self.points = list(points)
        self.bodies = np.asarray(bodies, dtype=np.int64)
        self.mass = mass
        P, n = len(self.points), len(self.bodies)
        self.xy = np.array([p["position"] for p in self.points], dtype=np.float64).reshape(P, 2)
        self.best = np.full((P, n), np.inf)
        self.t = np.full((P, n), np.nan)
        self.speed = np.full((P, n), np.nan)
        self.first_reach = np.full((P, n), np.nan)

    def on_sample(self, s) -> None:
        if not self.points:
            return
        pos = s.position[self.bodies, :2]
        speed = np.linalg.norm(s.velocity[self.bodies], axis=1)
        d = np.linalg.norm(pos[None, :, :] - self.xy[:, None, :], axis=2)
        better = d < self.best
        self.best = np.where(better, d, self.best)
        self.t = np.where(better, s.time, self.t)
        self.speed = np.where(better, speed[None, :], self.speed)
        radius = np.array([p["radius"] for p in self.points])[:, None]
        new = (d <= radius) & np.isnan(self.first_reach)
        self.first_reach = np.where(new, s.time, self.first_reach)

    def of_body(self, k: int) -> dict:
        out = {}
        for j, p in enumerate(self.points):
            m = float(self.mass[self.bodies[k]])
            out[p["name"]] = {"min_distance": float(self.best[j, k]),
                              "reached": bool(self.best[j, k] <= p["radius"]),
                              "t_closest": float(self.t[j, k]),
                              "speed_closest": float(self.speed[j, k]),
                              "kinetic_energy_closest": 0.5 * m * float(self.speed[j, k]) ** 2,
                              "t_reached": None if np.isnan(self.first_reach[j, k]) else
                              float(self.first_reach[j, k])}
        return out


def _failed(item: dict, exc: BaseException, stage: str, dt: float | None = None, **extra) -> dict:
    msg = str(exc) or type(exc).__name__
    return {**_head(item), "status": "failed", "error": f"{type(exc).__name__}: {msg}",
            "error_stage": stage, "traceback": traceback.format_exc(limit=8), "dt": dt,
            "bodies": [], **extra}


def _head(item: dict) -> dict:
    from tdem.backend import recorded_cpu_threads

    return {"version": RECORD_VERSION, "run_id": item["run_id"], "index": item["index"],
            "point": item["point"], "replicate": item["replicate"], "seed": item["seed"],
            "values": item["values"], "host": socket.gethostname(), "pid": os.getpid(),
            "cpu_threads": recorded_cpu_threads()}


def _strip(name: str) -> str:
    return name.split("/", 1)[1] if "/" in name else name


def run_batch(scenario_path: str, items: list[dict], dt: float, arch: str = "cpu",
              points: list[dict] = (), on_result=None, batch_id: str = "",
              threads: int | None = None) -> list[dict]:
    """Run ``items`` (dicts with run_id, index, point, replicate, seed, values, overrides) of the
    scenario at ``scenario_path``, all with time step ``dt`` [s]. Returns one record per item (in
    item order); ``on_result(record)`` is called as each run ends. threads: Taichi's CPU threads
    in this process (None: its default, or the count it runs with; tdem.backend.init)."""
    with _lock:
        return _run_batch(scenario_path, items, dt, arch, points, on_result, batch_id, threads)


def _run_batch(scenario_path, items, dt, arch, points, on_result, batch_id, threads) -> list[dict]:
    import dsl
    import tdem

    tdem.init(arch, threads=threads)
    records: dict[str, dict] = {}

    def emit(rec: dict) -> None:
        records[rec["run_id"]] = rec
        if on_result is not None:
            on_result(rec)

    from tdem.app.assembly import effect_classes, effect_signature, load

    compiled = []
    for it in items:
        try:
            c = load(scenario_path, it["overrides"])[1]
            compiled.append((it, c, effect_classes(c)[0]))
        except Exception as exc:  # noqa: BLE001 - a failed run is recorded, the sweep goes on
            emit(_failed(it, exc, "compile", dt))
    groups = [compiled] if compiled else []
    if len(compiled) > 1:
        from tdem.batch import same_world

        base = compiled[0][1].model
        # runs share a world with the same effect classes, each run with its own values and
        # on/off (the parameters are per body, _simulate)
        sig = effect_signature(compiled[0][2])
        if any(c.drapery is not None or c.model.wire_count for _, c, _ in compiled) or \
                not all(same_world(base, c.model) for _, c, _ in compiled) or \
                any(effect_signature(classes) != sig for _, _, classes in compiled):
            groups = [[x] for x in compiled]
    for group in groups:
        try:
            _simulate(group, dt, points, emit, batch_id)
        except Exception as exc:  # noqa: BLE001
            pending = [x for x in group if x[0]["run_id"] not in records]
            if len(group) > 1:  # find the culprit: one world per run
                for one in pending:
                    try:
                        _simulate([one], dt, points, emit, batch_id)
                    except Exception as exc1:  # noqa: BLE001
                        emit(_failed(one[0], exc1, "simulate", dt, batch_id=batch_id, batch_size=1))
            else:
                for it, *_ in pending:
                    emit(_failed(it, exc, "simulate", dt, batch_id=batch_id, batch_size=1))
    return [records[it["run_id"]] for it in items]


def _simulate(group, dt: float, points, emit, batch_id: str) -> None:
    from tdem import simulation
    from tdem.batch import merge_models
    from tdem.app.events import RockfallMonitor
    from tdem.app.output import BlockStatistics

    wall0 = time.perf_counter()
    models = [c.model for _, c, _ in group]
    if len(group) == 1:
        model, indices = models[0], [np.arange(models[0].body_count)]
    else:
        model, indices = merge_models(models, [it["run_id"] for it, _, _ in group])
    world, reused = world_for(group[0][1], group[0][2], model, dt)
    if len(group) > 1:  # each run's effect values and on/off on its own bodies (the runs' classes
        # are the World's, in their order: the group was formed so)
        from tdem.app.assembly import configure_effects

        for (_, _, classes), idx in zip(group, indices):
            configure_effects(world, classes, bodies=idx)
    compile_wall = time.perf_counter() - wall0
    runs = []
    for (it, c, classes), idx in zip(group, indices):
        names = set(c.block_names)
        own = [b for b in range(c.model.body_count)
               if not c.model.body_fixed[b] and c.model.body_names[b] in names]
        blocks = [int(idx[b]) for b in own]
        stats = BlockStatistics(model.body_mass, model.body_principal_inertia, blocks)
        monitor = RockfallMonitor(model, model.body_names, blocks, c.gauges, c.stop)
        pm = PointMonitor(list(points), blocks, model.body_mass)
        observers = [stats, monitor, pm]
        drapery = installed = None
        if c.drapery is not None:
            from tdem.app.drapery_monitor import DraperyMonitor
            # a drapery run has a world to itself; cached always (the process's own folder when
            # the scenario keeps none), so every run of the sweep starts from the same mesh
            run = Assembly(c.scenario, c, world, classes, np.asarray(blocks, dtype=np.int64))
            installed = run.install(cache_dir=None if c.drapery["install"]["cache"] else _process_install_dir())
            drapery = DraperyMonitor(c.drapery["rupture_force"], world.anchor_bodies)
            observers.append(drapery)
        runs.append(dict(item=it, compiled=c, blocks=blocks, stats=stats, monitor=monitor,
                         points=pm, observers=observers, drapery=drapery, installed=installed))
    active = list(range(len(runs)))
    duration = max(c.duration for _, c, _ in group)
    output_every = group[0][1].output_every

    def finish(r: int, sample) -> None:
        run = runs[r]
        c = run["compiled"]
        for b in run["blocks"]:
            world.set_body_fixed(b, True)
        stats, monitor = run["stats"], run["monitor"]
        per = stats.per_block(model.body_names)
        fates = monitor.per_block()
        bodies = []
        gauge_names = [g.name for g in c.gauges]
        info = {b["name"]: b for b in c.bodies}
        for k, b in enumerate(run["blocks"]):
            full = model.body_names[b]
            name = _strip(full) if len(group) > 1 else full
            entry = {"body": name, "block": info.get(name, {}).get("block"),
                     "mc_index": info.get(name, {}).get("index"),
                     "mass": float(model.body_mass[b]), **per[full], **fates[full]}
            crossings = entry.pop("gauge_crossings")
            for cr in crossings:
                cr["body"] = name
            first = {}
            for cr in crossings:
                first.setdefault(cr["gauge"], cr)
            entry["gauges"] = {g: first.get(g) for g in gauge_names}
            entry["crossings"] = len(crossings)
            entry["points"] = run["points"].of_body(k)
            bodies.append(entry)
        dm = run["drapery"]
        rec = {**_head(run["item"]), "status": "ok", "error": None, "dt": world.dt,
               "critical_dt": world.critical.dt, "batch_id": batch_id, "batch_size": len(group),
               "simulated_time": float(sample.time), "steps": int(sample.step),
               "duration": c.duration, "stopped_early": bool(sample.time < c.duration - 0.5 * world.dt),
               "compile_wall_time": compile_wall, "world_reused": reused,
               "wall_time": time.perf_counter() - wall0, "gauges": gauge_names,
               "installation": None if run["installed"] is None else
               {k: getattr(run["installed"], k) for k in ("settled", "from_cache", "simulated_time", "wall_time")},
               "drapery": None if dm is None else {k: v for k, v in dm.summary(model.wire_count).items()
                                                    if k != "anchor_force_total"},
               "bodies": bodies}
        emit(rec)

    class Dispatch:
        def on_sample(self, s) -> None:
            for r in active:
                for o in runs[r]["observers"]:
                    o.on_sample(s)

    def stop(s) -> bool:
        for r in list(active):
            c = runs[r]["compiled"]
            if runs[r]["monitor"].stop(s) or s.time >= c.duration - 0.5 * world.dt:
                finish(r, s)
                active.remove(r)
        return not active

    result_sample = {}

    class Last:
        def on_sample(self, s) -> None:
            result_sample["s"] = s

    simulation.run(world, duration, output_every, [Dispatch(), Last()], stop=stop)
    for r in list(active):  # runs that went to the duration
        finish(r, result_sample["s"])
        active.remove(r)
