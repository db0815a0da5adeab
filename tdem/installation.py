"""Installing a drapery: before any block is released, the mesh settles under gravity onto the slope
until its kinetic energy falls below a threshold. The settled state is saved to a cache file keyed
by everything that shapes it (slope, mesh, wires, contact laws, gravity, damping) and reused for
every later release of the same scenario instead of being recomputed.

Blocks are held in place while the mesh settles (they keep their release pose) and are released
afterwards. The mesh may come to rest on blocks placed under it, so blocks within half a metre of
the mesh as laid are part of the key; releases away from the mesh (most Monte Carlo releases of a
block above the drapery) share one installation.
"""

from __future__ import annotations

import hashlib
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from tdem.model import fields_with
from tdem.rotation import quat_to_matrix
from tdem.wire_contacts import wire_contact_clients, wire_half_reach

CACHE_VERSION = 5  # 5: the step's arithmetic changed in the last bits (series for the rotation and the carried spring)


@dataclass
class InstallResult:
    settled: bool
    """kinetic energy fell below the threshold (else max_time was reached)."""
    simulated_time: float
    """[s] of settling (0 when loaded from the cache)."""
    kinetic_energy: float
    """[J] of the mesh at the end."""
    steps: int
    wall_time: float
    from_cache: bool
    cache_file: str | None


def default_cache_dir() -> Path:
    return Path(os.environ.get("TDEM_CACHE", Path.home() / ".cache" / "tdem")) / "installed"


def _blocks_near_mesh(model, nodes: np.ndarray, margin: float = 0.5) -> np.ndarray:
    """Block spheres within `margin` [m] (plus their radius, the node's and half a wire) of a node
    as laid: the mesh may settle onto them, so they shape the installed state."""
    clients = wire_contact_clients(model)
    if len(clients) == 0 or len(nodes) == 0:
        return clients
    from scipy.spatial import cKDTree

    node_pos = model.body_position[nodes]
    r_node = float(model.sphere_radius[model.body_sphere_start[nodes]].max())
    body = model.sphere_body[clients]
    centre = model.body_position[body] + np.array(
        [quat_to_matrix(model.body_orientation[b]) @ o for b, o in zip(body, model.sphere_offset[clients])])
    reach = model.sphere_radius[clients] + r_node + wire_half_reach(model) + margin
    dist, _ = cKDTree(node_pos).query(centre)
    return clients[dist < reach]



def installation_key(model, nodes: np.ndarray, threshold: float, max_time: float, dt: float,
                     damping: float = 0.0, effects=()) -> str:
    """Hash of everything the settled mesh depends on: the world's own Model fields (slope, groups,
    laws, damping, gravity, wires; every role but the release state, tdem.model roles), every field
    of the mesh's node bodies and spheres, the blocks it may rest on, the effects acting while it
    settles (the classes and parameters of those switched on) and the settling settings."""
    h = hashlib.sha256()
    h.update(f"v{CACHE_VERSION} thr={threshold!r} tmax={max_time!r} dt={dt!r} damp={damping!r}".encode())

    def add(name, value):
        if isinstance(value, np.ndarray):
            a = np.ascontiguousarray(value)
            h.update(name.encode() + str(a.dtype).encode() + str(a.shape).encode() + a.tobytes())
        else:
            h.update(f"{name}={value!r}".encode())

    for name in fields_with("layout", "geometry", "parameter", exclude_per=("body", "sphere")):
        value = getattr(model, name)
        if name == "contact_laws":  # each law's own key: its kind and parameters
            value = [(pair, value[pair].key()) for pair in sorted(value)]
        add(name, value)
    spheres = model.body_sphere_start[nodes]
    for name in fields_with("geometry", "parameter", "initial", per=("body",)):
        add(name, getattr(model, name)[nodes])
    for name in fields_with("geometry", per=("sphere",)):
        add(name, getattr(model, name)[spheres])
    clients = _blocks_near_mesh(model, nodes)
    if len(clients):  # the mesh may come to rest on a block held under it
        bodies = np.unique(model.sphere_body[clients])
        for arr in (model.body_position[bodies], model.body_orientation[bodies], model.sphere_offset[clients],
                    model.sphere_radius[clients]):
            add("near", arr)
    for e in effects:  # an effect switched off does nothing to the mesh
        if not e.enabled:
            continue
        add(f"effect {type(e).__module__}.{type(e).__qualname__}",
            (e.enabled, sorted((k, v) for k, v in e.values.items())))
    return h.hexdigest()[:24]


def _mesh_kinetic_energy(world, nodes: np.ndarray) -> float:
    v = world.body_vel.to_numpy()[nodes]
    return float(0.5 * np.sum(world.model.body_mass[nodes] * np.einsum("ij,ij->i", v, v)))


def _save(path: Path, world, nodes: np.ndarray) -> None:
    spheres = world.model.body_sphere_start[nodes]
    p = world.parity
    # a name of this process's own: two processes settling the same mesh at once (sweep
    # workers, parallel test workers) each write whole files, and the last rename wins
    part = path.with_name(f"{path.name}.{os.getpid()}.part.npz")
    np.savez(part, position=world.body_pos.to_numpy()[nodes],
             plastic_strain=world.wires.plastic_strain.to_numpy(), broken=world.wires.broken.to_numpy(),
             peak=world.wires.peak_tension.to_numpy(),
             slots=world.contact_slots.to_numpy()[p, spheres], keys=world.contact_key.to_numpy()[p, spheres],
             shear=world.contact_shear.to_numpy()[p, spheres],
             # the energy stored in contacts and wires now, so the first sample after a reload
             # books the same total as the state that was saved (the energy-gain check uses it)
             sphere_elastic=world.sphere_elastic.to_numpy(), wire_elastic=world.wires.elastic_energy.to_numpy(),
             **(world.wire_contacts.state_at(p) if world.has_wire_contacts else {}),
             **(dict(world.wire_slope.state(), edge_elastic=world.wire_slope.elastic.to_numpy())
                if world.has_wire_slope else {}))
    os.replace(part, path)


def _load(path: Path, world, nodes: np.ndarray) -> None:
    data = np.load(path)
    pos = world.body_pos.to_numpy()
    vel = world.body_vel.to_numpy()
    pos[nodes] = data["position"]
    vel[nodes] = 0.0
    world.body_pos.from_numpy(pos)
    world.body_vel.from_numpy(vel)
    world.wires.plastic_strain.from_numpy(data["plastic_strain"])
    world.wires.broken.from_numpy(data["broken"])
    world.wires.peak_tension.from_numpy(data["peak"])
    spheres = world.model.body_sphere_start[nodes]
    p = world.parity
    for field, name in ((world.contact_slots, "slots"), (world.contact_key, "keys"), (world.contact_shear, "shear")):
        arr = field.to_numpy()
        arr[p, spheres] = data[name]
        field.from_numpy(arr)
    if world.has_wire_contacts:
        world.wire_contacts.load_state_at(p, data)
    if world.has_wire_slope:
        world.wire_slope.load_state(data)
        world.wire_slope.elastic.from_numpy(data["edge_elastic"])
    world.sphere_elastic.from_numpy(data["sphere_elastic"])
    world.wires.elastic_energy.from_numpy(data["wire_elastic"])
    world.place_spheres_and_rebuild()


def install(world, nodes: np.ndarray, hold: np.ndarray, kinetic_threshold: float = 1e-3,
            max_time: float = 5.0, check_every: float = 0.01, cache_dir: str | os.PathLike | None = None,
            use_cache: bool = True, settling_damping: float = 0.0,
            progress: Callable[[float, float], None] | None = None) -> InstallResult:
    """Settle the mesh (bodies `nodes`) with the bodies `hold` held still; then release them.

    kinetic_threshold [J]: the mesh is settled when its kinetic energy is below it;
    max_time [s]: give up settling (the result says settled=False); settling_damping: a floor on
    the groups' Cundall local damping while settling (0: the scenario's own; strong damping was
    seen to slow the settling of the small test drapery, 0.7 needing > 3 s against 1 s at 0.2). The world's clock is reset to 0
    and its energy books restart, so a run starts from the installed mesh. ``world`` is expected
    at its Model's initial state (new or reset); with the cache, a run starts from the saved
    mesh whether it settled it or loaded it, so it is the same run either way. ``progress`` is
    called after each check with (simulated time, max_time) [s].
    """
    wall0 = time.perf_counter()
    nodes = np.asarray(nodes, dtype=np.int64)
    hold = np.asarray(hold, dtype=np.int64)
    held_fixed = world.model.body_fixed[hold].copy()
    for b in hold:
        world.set_body_fixed(int(b), True)
    path = None
    if use_cache:
        folder = Path(cache_dir) if cache_dir is not None else default_cache_dir()
        folder.mkdir(parents=True, exist_ok=True)
        key = installation_key(world.model, nodes, kinetic_threshold, max_time, world.dt, settling_damping,
                               world.effects)
        path = folder / f"{key}.npz"
    damping = world.group_local_damping.to_numpy()
    world.group_local_damping.from_numpy(np.maximum(damping, settling_damping))
    if path is not None and path.exists():
        _load(path, world, nodes)
        result = InstallResult(True, 0.0, 0.0, 0, time.perf_counter() - wall0, True, str(path))
    else:
        per_check = max(1, int(round(check_every / world.dt)))
        ke = float("inf")
        settled = False
        while world.time < max_time:
            world.step(per_check)
            world.check()
            ke = _mesh_kinetic_energy(world, nodes)
            if progress is not None:
                progress(world.time, max_time)
            if not np.isfinite(ke):
                raise RuntimeError("the drapery became unstable while settling; lower the time step")
            # at least a few checks, so a mesh released at rest is not taken as settled at once
            if ke < kinetic_threshold and world.time > 10 * check_every:
                settled = True
                break
        steps, settle_time = world.step_count, world.time
        if path is not None and settled:
            _save(path, world, nodes)
            # start from what was saved, as every later run will (the saved state leaves out the
            # nodes' spins and the grid's lists): the run that settled the mesh is no different
            world.reset()
            _load(path, world, nodes)
        result = InstallResult(settled, settle_time, ke, steps, time.perf_counter() - wall0, False,
                               str(path) if (path is not None and settled) else None)
    world.group_local_damping.from_numpy(damping)
    for b, was in zip(hold, held_fixed):
        world.set_body_fixed(int(b), bool(was))
        if not was:  # released with its scenario velocity and spin
            world.set_body_velocity(int(b), world.model.body_velocity[b], world.model.body_angular_velocity[b])
    world.wires.drain_ruptures()
    world.impacts.drain()
    world.restart_clock()
    return result


class Reinstaller:
    """The drapery installation for repeated trials on one World (``after_reset`` of
    tdem.app.comparison.Trials): World.reset() puts the mesh back where it was built, so every trial
    loads the settled mesh again. The first call installs as `tdem run` does (from the scenario's
    cache or by settling) and keeps the installed mesh in a private cache; every call then loads
    it from there, so all trials start from the same state as a run from the cache does. A trial
    that changes what the mesh depends on (a contact law, the time step) settles once more and is
    cached under its own key."""

    def __init__(self, nodes, hold, kinetic_threshold: float = 1e-3, max_time: float = 5.0,
                 use_cache: bool = True):
        import tempfile

        self.nodes = np.asarray(nodes, dtype=np.int64)
        self.hold = np.asarray(hold, dtype=np.int64)
        self.kinetic_threshold, self.max_time, self.use_cache = kinetic_threshold, max_time, use_cache
        self._dir = tempfile.TemporaryDirectory(prefix="tdem-installed-")
        self.first: InstallResult | None = None
        self.calls = 0

    @property
    def cache_dir(self) -> Path:
        return Path(self._dir.name)

    def _install(self, world, **kw) -> InstallResult:
        return install(world, self.nodes, self.hold, kinetic_threshold=self.kinetic_threshold,
                       max_time=self.max_time, **kw)

    def __call__(self, world) -> InstallResult:
        self.calls += 1
        if self.first is None:
            self.first = self._install(world, use_cache=self.use_cache)
            key = installation_key(world.model, self.nodes, self.kinetic_threshold, self.max_time, world.dt,
                                   effects=world.effects)
            _save(self.cache_dir / f"{key}.npz", world, self.nodes)
            world.reset()
        return self._install(world, use_cache=True, cache_dir=self.cache_dir)
