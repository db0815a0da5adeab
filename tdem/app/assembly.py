"""One path from a scenario to a running world, for every command.

``tdem run``, ``compare``, ``diagnose``, ``calibrate``, ``sweep``, ``mesh-test`` and the Python API
all build their World here: the compiled scenario's effects (built-ins and plugins, with their
parameters checked against their bounds), the time step, the drapery installation and the
monitors of a run. A broken plugin, an out-of-bounds parameter or an impossible time step fails
the same way for all of them: a :class:`dsl.ScenarioError` naming the file, line and key.

    from tdem.app import assemble
    a = assemble("scenarios/highwall_rockfall.yaml", overrides=["effects.air_drag.cd=0.8"])
    a.install()                       # settles a drapery (no-op without one)
    result = a.run()                  # the scenario's duration, sampling and stop rule
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import dsl
from tdem.timestep import chosen_step


def load(scenario, overrides=()) -> tuple:
    """(Scenario, CompiledScenario) of a scenario file (or an already loaded Scenario)."""
    if not isinstance(scenario, dsl.Scenario):
        scenario = dsl.load(scenario, overrides=list(overrides))
    return scenario, dsl.compile(scenario)


def planned_steps(scenario, compiled) -> int:
    """The time steps of the scenario's run, as tdem.World chooses its step (the fixed dt, or
    safety x the critical step of the Model and its wires), without starting Taichi; a
    ScenarioError at the key to change (duration, timestep, output.every) for a run that cannot
    be done (tdem.simulation.check_run_length), shared by tdem run and tdem validate."""
    from tdem.simulation import RunTooLong, check_run_length

    fixed = compiled.timestep is not None
    try:
        dt, critical = chosen_step(compiled.model, compiled.timestep, compiled.safety)
    except ValueError as exc:
        raise scenario.error(("timestep",), str(exc)) from None
    critical = critical.dt
    try:
        return check_run_length(compiled.duration, dt, compiled.output_every,
                                None if fixed else critical, dt_fixed=fixed)
    except RunTooLong as exc:
        raise scenario.error(tuple(exc.key.split(".")), str(exc)) from None


def effect_classes(compiled, candidates: bool = False, plugins=()) -> tuple[list, list[str]]:
    """The effect classes and their specs for a compiled scenario (or a loaded dsl.Scenario, for
    a command that does not compile it whole, such as mesh-test): its own effects (on, with their
    parameters), then, when ``candidates``, every built-in it lacks and each plugin file of
    ``plugins`` (off, at their defaults), for diagnose to try. Returns ([(class, spec)], the
    candidate names). A plugin that is missing, fails to import or registers nothing is a
    ScenarioError at its key (scenario plugins) or naming its file (``plugins``)."""
    from tdem import effects as fx

    out, names = [], set()
    for spec in (compiled.effects if hasattr(compiled, "effects") else dsl.effect_specs(compiled)):
        try:
            cls = fx.load_plugin(spec["file"], spec["name"]) if spec["file"] else fx.builtin_class(spec["name"])
        except (ValueError, KeyError) as exc:
            raise compiled.error(spec["key"], str(exc).strip("'\"")) from None
        if cls.name in names:
            raise compiled.error(spec["key"], f"effect {cls.name!r} is listed twice")
        for p, v in spec.get("params", {}).items():  # checked before any Taichi field exists
            if p not in cls.params:
                raise compiled.error(spec["key"] + ("params",), f"effect {cls.name!r} has no parameter {p!r}; "
                                     f"it has {', '.join(cls.params) or 'none'}")
            try:
                cls.params[p].check(p, v)
            except ValueError as exc:
                raise compiled.error(spec["key"] + ("params", p), str(exc)) from None
        names.add(cls.name)
        out.append((cls, dict(spec, name=cls.name, active=spec.get("active", True))))
    cand = []
    if candidates:
        for name in fx.BUILTIN:
            if name not in names:
                out.append((fx.builtin_class(name), {"name": name, "params": {}, "active": False}))
                cand.append(name)
        for p in plugins:
            try:
                cls = fx.load_plugin(p)
            except ValueError as exc:
                raise dsl.ScenarioError(str(exc), file=str(p)) from None
            if cls.name not in names and cls.name not in cand:
                out.append((cls, {"name": cls.name, "params": {}, "active": False, "file": str(p)}))
                cand.append(cls.name)
    return out, cand


def create_effects(compiled, classes) -> list:
    """Effect instances (Taichi fields) of ``effect_classes``; a parameter a plugin does not have
    or that is out of its bounds is a ScenarioError at the scenario key."""
    out = []
    for cls, spec in classes:
        try:
            out.append(cls(spec.get("params", {}), active=spec.get("active", True)))
        except ValueError as exc:
            if "key" in spec:
                raise compiled.error(spec["key"], str(exc)) from None
            raise dsl.ScenarioError(str(exc), file=spec.get("file") or compiled.source) from None
    return out


def effect_signature(classes) -> tuple:
    """What a World's compiled kernels take from its effects: the classes, in order (parameter
    values and on/off are fields, set without recompiling)."""
    return tuple((cls.__module__, cls.__qualname__) for cls, _ in classes)


def build_world(compiled, effects=(), dt: float | None = None, model=None):
    """A new World for the compiled scenario (or ``model``, e.g. a merged batch of its runs) with
    ``effects``; a time step the World refuses is a ScenarioError at ``timestep``."""
    from tdem.world import World

    try:
        return World(model if model is not None else compiled.model,
                     dt=compiled.timestep if dt is None else dt, safety=compiled.safety,
                     effects=effects)
    except ValueError as exc:
        raise compiled.error(("timestep",), str(exc)) from None


def configure_effects(world, classes, bodies=None) -> None:
    """Set a World's effects (same classes, see effect_signature) to the specs' values and on/off:
    for every body, or for the bodies of index ``bodies`` only (one run of a merged batch)."""
    for e, (_, spec) in zip(world.effects, classes):
        params = world_defaults(e)
        params.update(spec.get("params", {}))
        if bodies is None:
            e.set(**params)
            e.enable(spec.get("active", True))
        else:
            e.set_for(bodies, **params)
            e.enable_for(bodies, spec.get("active", True))


def world_defaults(effect) -> dict:
    return {p: s.default for p, s in effect.params.items()}


class WorldCache:
    """Worlds kept for reuse by layout and effect classes (their Taichi fields are never freed, so
    only a few): a sweep worker or a test compiles its kernels once, not once per run."""

    def __init__(self, keep: int = 3):
        self.keep = keep
        self.worlds: list[tuple[tuple, object]] = []

    def let_go(self, owner: tuple) -> bool:
        """Drop the kept Worlds whose fields a new World of this pool key (tdem.fieldpool.owner_key:
        its layout and effect classes) would take; True if any. A World dropped here and still in
        use elsewhere stays valid: its fields come back only when it is gone. Only Worlds without
        effects: a new World's effects are made before it, on fields of their own while the kept
        World's are alive, so its kernels compile anyway, and the cache would only lose the World
        its next command resets (~10 ms) instead of building one (seconds); and never for an
        effect, which does not say which World it is for."""
        kept = [(sig, w) for sig, w in self.worlds if w.effects or w._pool_set.owner != owner]
        dropped = len(kept) < len(self.worlds)
        self.worlds = kept
        return dropped

    def clear(self) -> None:
        self.worlds.clear()

    def __getitem__(self, k: int):
        """The k-th kept World, most recently used first."""
        return self.worlds[k][1]

    def __len__(self) -> int:
        return len(self.worlds)

    def get(self, compiled, classes, model=None, dt: float | None = None):
        """(world, reused): one kept World reset to ``model`` at ``dt`` with the effects set from
        ``classes``, or a new one."""
        model = compiled.model if model is None else model
        sig = effect_signature(classes)
        for k, (s, w) in enumerate(self.worlds):
            if s == sig and w.layout_mismatch(model) is None:
                w.reset(model, dt=dt if dt is not None else chosen_step(model, compiled.timestep, compiled.safety)[0])
                configure_effects(w, classes)
                self.worlds.insert(0, self.worlds.pop(k))
                return w, True
        w = build_world(compiled, create_effects(compiled, classes), dt=dt, model=model)
        # a new World of a kept one's layout takes its fields instead (registered here, not at
        # construction: tdem.fieldpool imports Taichi, which `tdem view` does not need)
        from tdem import fieldpool

        fieldpool.add_keeper(self)  # (a weak set: once)
        self.worlds.insert(0, (sig, w))
        del self.worlds[self.keep:]
        return w, False


_process_worlds = WorldCache(3)


def process_worlds() -> WorldCache:
    """This process's kept Worlds, shared by the commands of tdem.app.cli and the sweep runner: a
    second command on the same layout in one process (a script calling ``cli.main``, the tests)
    resets a World instead of compiling one. Each command run alone is unchanged by it: a reset
    World runs as a fresh one, bit for bit."""
    return _process_worlds


@dataclass
class Assembly:
    """A compiled scenario and the World that runs it.

    blocks: the free block bodies (not the drapery's nodes); candidates: the names of the
    candidate effects built in, switched off (diagnose); installation: the drapery's
    tdem.installation.InstallResult once installed."""

    scenario: object
    compiled: object
    world: object
    effect_classes: list
    blocks: np.ndarray
    candidates: list[str] = field(default_factory=list)
    installation: object = None

    @property
    def model(self):
        return self.world.model

    @property
    def has_drapery(self) -> bool:
        return self.compiled.drapery is not None

    def install(self, cache_dir=None, quiet: bool = True, progress: bool | None = False):
        """Settle the drapery under gravity (or load it from the cache) before the blocks go;
        nothing without a drapery. progress: a bar over the settling time (None: on a terminal).
        A mesh that blows up while settling is a ScenarioError at ``timestep``. Returns the
        InstallResult (or None)."""
        if not self.has_drapery:
            return None
        from tdem.app.progress import SimulatedTime
        from tdem.installation import install

        inst = self.compiled.drapery["install"]
        if not quiet:
            sys.stderr.write(f"tdem: installing the drapery ({len(self.compiled.drapery['nodes'])} nodes, "
                             f"{self.model.wire_count} wires): settling under gravity...\n")
        with SimulatedTime("installing the drapery", inst["max_time"], enabled=progress) as settling:
            try:
                self.installation = install(self.world, self.compiled.drapery["nodes"], self.blocks,
                                            kinetic_threshold=inst["kinetic_threshold"], max_time=inst["max_time"],
                                            use_cache=inst["cache"] or cache_dir is not None, cache_dir=cache_dir,
                                            progress=settling)
            except RuntimeError as exc:  # the mesh blew up while settling
                w = self.world
                raise self.compiled.error(("timestep",), f"{exc} (dt = {w.dt:.4g} s, critical "
                                          f"{w.critical.dt:.4g} s)") from None
        if not quiet:
            r = self.installation
            how = "from the cache" if r.from_cache else (
                f"in {r.simulated_time:.2f} s simulated ({r.wall_time:.1f} s)")
            sys.stderr.write(f"tdem: drapery installed {how}"
                             f"{'' if r.settled else ' (NOT settled: max_time reached)'}\n")
        return self.installation

    def reinstaller(self):
        """The drapery installation to repeat after every reset of a trial (None without one)."""
        if not self.has_drapery:
            return None
        from tdem.installation import Reinstaller

        inst = self.compiled.drapery["install"]
        return Reinstaller(self.compiled.drapery["nodes"], self.blocks, inst["kinetic_threshold"],
                           inst["max_time"], inst["cache"])

    def monitors(self, out_dir: str | os.PathLike | None = None, recording: bool = False):
        """The observers of a run (see RunObservers)."""
        return RunObservers(self, out_dir, recording)

    def run(self, observers=(), stop=None, progress=None):
        """Run the scenario's duration with its sampling; returns the tdem.simulation.RunResult
        (raises tdem.simulation.Diverged). stop(sample) -> bool ends it early; None: the
        scenario's own stop rule (at rest, past a gauge, out of the domain)."""
        from tdem import simulation

        c = self.compiled
        observers = list(observers)
        if stop is None:
            from tdem.app.events import RockfallMonitor

            rule = RockfallMonitor(self.model, self.model.body_names, list(self.blocks), c.gauges, c.stop)
            observers.append(rule)
            stop = rule.stop
        return simulation.run(self.world, c.duration, c.output_every, observers, progress=progress, stop=stop)


def free_blocks(compiled, model=None) -> np.ndarray:
    """The scenario's block bodies that are free (not drapery nodes, not fixed)."""
    model = compiled.model if model is None else model
    names = set(compiled.block_names)
    return np.array([b for b in range(model.body_count) if not model.body_fixed[b] and model.body_names[b] in names],
                    dtype=np.int64)


def assemble(scenario, overrides=(), arch: str | None = "cpu", candidates: bool = False, plugins=(),
             cache: WorldCache | None = None, before_world=None, threads: int | None = None) -> Assembly:
    """A scenario (file or loaded dsl.Scenario) -> Assembly: compiled, with its effects (and the
    candidates when asked), in a World (from ``cache`` when one of the same layout is kept).
    arch: the Taichi backend to initialise (None: leave it as it is); threads: its CPU threads
    (None: Taichi's default, or the count it already runs with; see tdem.backend.init). The drapery is not
    installed yet (``Assembly.install``). Raises dsl.ScenarioError for bad input.
    before_world: called once the scenario, its effects and the arch are known good, before the
    World compiles its kernels (seconds): `tdem run` checks its --out folder there."""
    import tdem

    scenario, compiled = load(scenario, overrides)
    planned_steps(scenario, compiled)  # a run that cannot end: refused before Taichi starts
    classes, cand = effect_classes(compiled, candidates=candidates, plugins=plugins)
    if arch is not None:
        tdem.init(arch, threads=threads)
    if before_world is not None:
        before_world()
    if cache is not None:
        world, _ = cache.get(compiled, classes)
    else:
        world = build_world(compiled, create_effects(compiled, classes))
    return Assembly(scenario, compiled, world, classes, free_blocks(compiled), cand)


class RunObservers:
    """The observers of a `tdem run`: trajectory.csv (TrajectoryWriter), the block peaks
    (BlockStatistics), impacts, gauges, stop rule and events (RockfallMonitor), the drapery's
    wires and anchors (DraperyMonitor) and the Rerun recording (viz.observer.RecordingObserver).
    Files go to ``out_dir`` (none without one) and are renamed into place on close."""

    def __init__(self, assembly: Assembly, out_dir=None, recording: bool = False):
        from tdem.app.events import RockfallMonitor
        from tdem.app.output import BlockStatistics, TrajectoryWriter

        a, c, model = assembly, assembly.compiled, assembly.model
        blocks = list(a.blocks)
        self.out = None if out_dir is None else Path(out_dir)
        self.stats = BlockStatistics(model.body_mass, model.body_principal_inertia, blocks)
        self.monitor = RockfallMonitor(model, model.body_names, blocks, c.gauges, c.stop)
        self.writer = None if self.out is None else TrajectoryWriter(self.out / "trajectory.csv",
                                                                     model.body_names, blocks)
        self.drapery = None
        if a.has_drapery:
            from tdem.app.drapery_monitor import DraperyMonitor

            self.drapery = DraperyMonitor(c.drapery["rupture_force"], a.world.anchor_bodies)
            self.monitor.event_sources = [self.drapery.events]
        self.recording = None
        if recording and self.out is not None:
            import viz.observer

            # one Rerun application id per scenario: the viewer keeps one layout per id
            self.recording = viz.observer.RecordingObserver(self.out / "recording.rrd", model,
                                                            gauges=c.gauges, scene=(c.name,))
        self.compiled = c

    @property
    def written(self) -> list[str]:
        """The files this run writes into its folder (summary.json aside)."""
        if self.out is None:
            return []
        return ["trajectory.csv", "events.csv"] + (["recording.rrd"] if self.recording is not None else [])

    @property
    def all(self) -> list:
        return [o for o in (self.writer, self.stats, self.monitor, self.drapery, self.recording) if o is not None]

    def stop(self, sample) -> bool:
        return self.monitor.stop(sample)

    def close(self) -> None:
        """Close every file (also after a failed run: what was written is kept)."""
        if self.writer is not None:
            self.writer.close()
        if self.out is not None:
            self.monitor.write_events(self.out / "events.csv")
        if self.recording is not None:
            if self.compiled.gauges:
                self.recording.log_gauges(self.compiled.gauges)
                self.recording.log_crossings(self.monitor.gauges.crossings)
            self.recording.close()
