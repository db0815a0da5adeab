"""The World: Taichi fields for one compiled Model and the explicit step.

A step: contact forces per sphere (sphere pairs in tdem.pair_contacts, slope facets in
tdem.facet_contacts, wires in tdem.wire_contacts and tdem.wire_slope_contacts; gathered, no float
atomics, so runs are reproducible), rigid-body
integration per body, sphere world positions rebuilt from the body pose, and the Verlet-list rebuild
when a sphere has moved more than half the skin. A serial World runs many steps per kernel launch on
one thread, a CPU team the same on several threads (each its share of every loop, meeting at a
barrier after each), a parallel World (a GPU) one step per launch with Taichi's parallel loops. Data flows one way:
Model (numpy) -> fields -> step() x n -> numpy read-back.
"""


import numpy as np
import taichi as ti

from tdem import backend, fieldpool
from tdem.broadphase import Broadphase, bodies_may_touch
from tdem.facet_contacts import FacetContacts
from tdem.fieldio import FieldGroup, load_pairs
from tdem.impacts import IMPACT_COLUMNS, ImpactLog, by_end_time
from tdem.integrator import integrate_body
from tdem.launch import QuickLaunch
from tdem.laws.base import Books, ContactLaws, law_names
from tdem.math3d import quat_to_matrix, vec3
from tdem.model import Model, fields_with, first_difference
from tdem.pair_contacts import PairContacts
from tdem.scan import fold_max
from tdem.rotation import quat_to_matrix as quat_to_matrix_np
from tdem.rooms import (BODY_FLOOR, EDGE_FLOOR, FACET_BIN_FLOOR, FACET_FLOOR, GROUP_FLOOR, SPHERE_FLOOR,
                        VERTEX_FLOOR, HostCount, in_use, padded, room)
from tdem.snapshot import IMPACT_SCALAR, OVERFLOW_CONTACTS, OVERFLOW_GRID, OVERFLOW_WIRE_CONTACTS, Snapshot
from tdem.timestep import CriticalStep, chosen_step, critical_timestep
from tdem.topology import facet_topology, weld_vertices
from tdem.wire_contacts import WireContacts, wire_contact_clients
from tdem.wire_contacts import cell_reach as wire_cell_reach
from tdem.wire_slope_contacts import WireSlopeContacts
from tdem.wires import Wires, node_wire_stiffness

SphereFrame = ti.types.struct(body=ti.i32, position=vec3, radius=ti.f64, group=ti.i32, centre=vec3,
                              velocity=vec3, angular_velocity=vec3, mass=ti.f64)
"""A sphere and its body as its contact passes read them (World._sphere_of)."""


LAYOUT = fields_with("layout")
"""Model fields built into a World once (tdem.model roles): it runs only Models equal in them."""
BODY_GEOMETRY = fields_with("geometry", per=("body", "sphere"))
"""What effects take from the bodies when they bind (bounding radii): equal for a World with effects."""
MAX_STEPS_PER_LAUNCH = 4096
_NO_IMPACTS = np.zeros((0, len(IMPACT_COLUMNS)))
MAX_SAMPLES_PER_LAUNCH = 64
"""Most output intervals World.step_and_snapshots packs in one launch (a serial World on one
thread without wires), within MAX_STEPS_PER_CHUNK steps and MAX_SPHERE_STEPS_PER_CHUNK sphere-steps
(a launch of a larger World lasts no longer than 4096 steps of 256 spheres: a fraction of a second,
so progress and Ctrl-C are not held up)."""
MAX_STEPS_PER_CHUNK = 16 * MAX_STEPS_PER_LAUNCH
MAX_SPHERE_STEPS_PER_CHUNK = 256 * MAX_STEPS_PER_LAUNCH
"""Most steps one kernel launch runs (a serial world): long enough that the launch costs nothing,
short enough that the host sees progress and interrupts."""
REBUILD_PENDING = 1 << 30
"""Added to the steps a many-steps launch reports when it stopped for the host to rebuild the
lists (World.rebuild_apart)."""
MAX_STEPS_PER_BATCH = 64
"""Most steps a World with parallel loops (one launch per step: a GPU) launches in one batch
without reading anything back, by default (World.max_steps_per_batch; World._step_batch chooses
each batch from the lists' lifetime, within 1 and that); the run is the same bit for bit whatever
the batch."""
TEAM_SLOT_STRIDE = 4096
"""Iterations of the team loop per member (see World._steps): each member's one working
iteration falls in a block of Taichi's CPU range-for of its own."""
ENERGY_BLOCK = 256
"""Bodies, spheres or wires per block of the energy sums: each block is summed in index order by
one thread, the blocks' sums in block order by one thread, so the sums are the same whichever
threads did the work (serial or parallel World, CPU or GPU)."""
energy_terms = ti.types.vector(8, ti.f64)


class CapacityError(RuntimeError):
    """A per-sphere list (neighbours, facets or contacts) overflowed its capacity."""


class _SlopeFacets:
    """The slope's facets as the World's fields hold them (host arrays): vertices, welded facet
    vertices, edges, groups, normals and the edge and vertex facet lists, and their rooms."""

    def __init__(self, m: Model):
        welded = weld_vertices(m.vertices, m.facets)
        topo = facet_topology(welded, m.vertices.shape[0])
        self.topology = topo
        self.count = m.facet_count
        normal = np.zeros((m.facet_count, 3))
        if m.facet_count:
            tri = m.vertices[m.facets]
            normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            normal /= np.maximum(np.linalg.norm(normal, axis=1), 1e-300)[:, None]
        self.arrays = [m.vertices, welded, topo.facet_edges, m.facet_group, normal, topo.edge_facet_start,
                       topo.edge_facets, topo.vertex_facet_start, topo.vertex_facets]
        V = room(m.vertices.shape[0], VERTEX_FLOOR)
        E = room(len(topo.edges), EDGE_FLOOR)
        # (vertices, facets, edges, entries of the edges' and of the vertices' facet lists)
        self.rooms = (V, room(m.facet_count, FACET_FLOOR), E, room(len(topo.edge_facets), 2 * EDGE_FLOOR),
                      room(len(topo.vertex_facets), 3 * FACET_FLOOR))


DEFAULT_SKIN = 0.2
"""The Verlet skin a World takes when given none, over its smallest sphere radius (what it costs:
benchmarks/bench_skin.py)."""


@ti.data_oriented
class World:
    """Mutable simulation state of a Model on Taichi fields.

    dt: fixed time step [s], or None for safety × the critical step (see tdem.timestep).
    skin: Verlet skin [m] (default DEFAULT_SKIN = 0.2 × the smallest sphere radius).
    neighbour_capacity: neighbours per sphere, on average, that the pair pool holds (one record
      per pair, S * neighbour_capacity / 2 of them; tdem.broadphase); facet_capacity /
      contact_capacity: per-sphere list sizes (facets within reach, facet contacts).
    parallel_threshold: worlds with fewer spheres run their loops serially, many steps per
      launch (less overhead); None: by arch and CPU threads (tdem.backend.parallel_threshold).
    cpu_team: on a CPU, a World from the threshold up runs many steps per launch too, its loops
      shared by a team of threads (tdem.backend.cpu_team_size) that meet at a spin barrier
      between the loops (a parallel loop's thread-pool dispatch costs ~100 us on a virtual
      machine, several per step); False: one launch per step with Taichi's parallel loops, as on
      a GPU. Bit for bit the same either way.
    effects: tdem.effects Effect instances compiled into the step kernel (each can be switched on
      and off and have its parameters changed between steps without recompiling); none by default,
      and a World without effects compiles exactly the base kernel.
    """

    # a World built like a gone one takes its compiled kernel instances (tdem.kernel_reuse); the
    # kernels never read these attributes (the clock goes in as arguments, dt as a field)
    _kernel_reuse = True
    # (the Model's counts too, and the slope's topology and the drapery's node lists: the
    # kernels read the counts from fields and the rest from fields loaded from them, tdem.rooms)
    _host_state = ("_pool_set", "dt", "critical", "time", "step_count", "_parity", "blew_up",
                   "_B", "_S", "_F", "_G", "_E", "topology", "drapery_nodes", "anchor_bodies")
    # bodies, spheres, facets, groups and slope edges of the Model (the host's, tdem.rooms)
    B, S, F, G, E = HostCount(), HostCount(), HostCount(), HostCount(), HostCount()

    def __init__(self, model: Model, dt: float | None = None, safety: float | None = None,
                 skin: float | None = None, neighbour_capacity: int = 32, facet_capacity: int = 32,
                 contact_capacity: int = 24, parallel_threshold: int | None = None, effects=(),
                 cpu_team: bool = True):
        # fields of a World of the same layout that is gone are taken again, with their compiled
        # kernels (tdem.fieldpool)
        # (its layout class: the fields' rooms, tdem.rooms, not the Model's counts, so that Worlds
        # of a few bodies more or fewer, or of another slope, share compiled kernels)
        facets = _SlopeFacets(model)
        rooms = (room(model.body_count, BODY_FLOOR), room(model.sphere_count, SPHERE_FLOOR),
                 room(model.group_count, GROUP_FLOOR)) + facets.rooms
        layout = rooms + (tuple(law_names(model)), model.wire_count, skin, neighbour_capacity, facet_capacity, contact_capacity,
                          parallel_threshold, cpu_team, tuple(type(e).__qualname__ for e in effects))
        with fieldpool.owned_by(self, layout) as pooled:
            self._pool_set = pooled.claimed  # every field of this World, in allocation order
            if backend.current_arch() is None:
                backend.init("cpu")
            self.model = model
            self.critical: CriticalStep
            self.dt, self.critical = chosen_step(model, dt, safety)
            self.time = 0.0
            self.step_count = 0
            self._parity = 0

            S = model.sphere_count
            self.F = model.facet_count  # (the body, sphere and group counts: _count)
            self.body_room, self.sphere_room, self.group_room = rooms[:3]
            # the counts in use, read by the kernels at run time (their loops' bounds)
            self.bodies_in_use = fieldpool.field(ti.i32, shape=())
            self.spheres_in_use = fieldpool.field(ti.i32, shape=())
            self._count(model)
            self._skin_given = skin
            self.contact_capacity = int(contact_capacity)
            # Thread-pool dispatch costs tens of microseconds per parallel loop on CPU: small worlds
            # (a few blocks, a drapery of a few thousand nodes) run every loop on one thread.
            if parallel_threshold is None:
                parallel_threshold = backend.parallel_threshold()
            self._parallel_threshold = int(parallel_threshold)
            self.serial = S < self._parallel_threshold
            # threads sharing each many-steps launch; above the threshold a CPU World steps as a team
            team = backend.cpu_team_size() if cpu_team and not self.serial else 1
            if team > 1:
                self.serial = True  # many steps per launch, every loop inside it (on its share)
            self.team = team
            # A World with wires rebuilds its Verlet lists in a launch of its own (the many-steps
            # launch stops at the step that asks for it): LLVM's time on one function grows faster
            # than its length, and the stepping kernel with the wire forces, the wire contacts and
            # the rebuild in one loop took 8.3-9.7 s of CPU to compile (small drapery), the two
            # apart 4.2 + 2.6 s; such a World steps ~100 us and rebuilds every ~200 steps, so the
            # extra launch costs it nothing to speak of. A team of threads does the same (a 37-node
            # mesh's team World: built in 6.7 s instead of 11 s). Others keep the rebuild inside (a
            # small world steps in a microsecond, and rebuilds every ~100 steps).
            self.rebuild_apart = self.serial and model.wire_count > 0
            # one thread only: each pair's owner adds its force to the partner's sums (no gather)
            self.partner_sums = self.serial and team == 1
            # one thread without wires packs many samples per launch (step_and_snapshots)
            self._many_samples = self.serial and team == 1 and model.wire_count == 0
            if not 1 <= self.contact_capacity <= 63:
                raise ValueError("contact_capacity must be in [1, 63]")

            self._allocate_bodies(model)
            self._allocate_spheres(model)
            self._allocate_facets(facets)
            self._allocate_laws(model)
            self.W = model.wire_count
            self.wire_contacts = WireContacts(self)
            self.has_wire_contacts = self.wire_contacts.active
            cell_size, skin = self._grid_geometry(model)
            self.grid = Broadphase(model, self.sphere_pos, self.sphere_body, self.sphere_radius,
                                   self.body_group, self.facet_vertex, self.vertex, self.facet_group,
                                   self.law_active, cell_size=cell_size, skin=skin,
                                   neighbour_capacity=neighbour_capacity, facet_capacity=facet_capacity,
                                   serial=self.serial,
                                   no_pairs=self.wire_contacts.sphere_node if self.has_wire_contacts else None,
                                   spheres_in_use=self.spheres_in_use, sphere_room=self.sphere_room,
                                   facet_bin_floor=FACET_BIN_FLOOR if model.facet_count else 0)
            # force of pair p (tdem.broadphase) on its owner, the lower-numbered sphere [N] (read back
            # by body_pair_contacts), and the contact point [m]: the partner gathers both in a parallel
            # World (PairContacts.gathered); the points are written and read within a step (not state)
            # and a serial World has no use for them
            self.pair_force = self.grid.pair_force
            self.pair_point = fieldpool.vector_field(3, ti.f64, shape=1 if self.partner_sums else self.grid.pair_capacity)
            # a serial World's owners add each pair's force [N] and torque about the partner's body
            # centre [N m] on the partner here instead, zero again once the partner has read them
            self.partner_force = fieldpool.vector_field(3, ti.f64, shape=self.sphere_room if self.partner_sums else 1)
            self.partner_torque = fieldpool.vector_field(3, ti.f64, shape=self.sphere_room if self.partner_sums else 1)
            # the team's meeting point (_team_barrier): barriers each member passed in this launch,
            # and what member 0 decided for all (rebuild the lists) or counted (steps done)
            self.team_passed = fieldpool.field(ti.i32, shape=team)
            self.team_flag = fieldpool.field(ti.i32, shape=())
            self.steps_done = fieldpool.field(ti.i32, shape=())
            # a World with parallel loops steps in batches of launches that read nothing back
            # (_step): a batch is open while it has no flags; a step that asks for a rebuild or
            # leaves a non-finite state sets them, and the batch's later steps do nothing
            self.batch_steps = fieldpool.field(ti.i32, shape=())  # steps the batch did
            self.batch_flags = fieldpool.field(ti.i32, shape=())  # what closed it: 1 rebuild, 2 non-finite
            self.max_steps_per_batch = MAX_STEPS_PER_BATCH  # (host: _step_batch)
            self._lists_lasted = 16  # steps the last lists lasted (a guess before the first rebuild)
            self._steps_since_rebuild = 0
            self.impacts = ImpactLog(self.body_room)
            self.has_wires = model.wire_count > 0
            self.wires = Wires(model, body_room=self.body_room)
            self.pair_contacts = PairContacts(self)  # spheres against spheres
            self.facet_contacts = FacetContacts(self)  # spheres against the slope's facets
            # wires against the slope's convex edges (tdem.wire_slope_contacts)
            self.wire_slope = WireSlopeContacts(self)
            self.has_wire_slope = self.wire_slope.active
            self.drapery_nodes = np.unique(model.wire_nodes)  # bodies at the ends of wires
            self.anchor_bodies = self.drapery_nodes[model.body_fixed[self.drapery_nodes] != 0]
            self.body_load = fieldpool.vector_field(3, ti.f64, shape=self.body_room)  # contact + wire force [N]
            self.max_overlap_ratio = fieldpool.field(ti.f64, shape=())
            self.nonfinite = fieldpool.field(ti.i32, shape=())  # a body's state became NaN or infinite this launch
            # one row per block of ENERGY_BLOCK bodies, spheres or wires (energy_sums)
            self.energy_partial = fieldpool.vector_field(energy_terms.n, energy_terms.dtype,
                                                         shape=max(self.body_room, self.sphere_room, model.wire_count, 1)
                                                         // ENERGY_BLOCK + 1)
            self.blew_up = False  # step() stopped at a non-finite state
            n = self.body_room
            self.body_peak_speed = fieldpool.field(ti.f64, shape=n)  # over every step [m/s]
            self.body_peak_speed_time = fieldpool.field(ti.f64, shape=n)  # [s]
            self.body_peak_kinetic = fieldpool.field(ti.f64, shape=n)  # translation + rotation [J]
            self.contact_overflow = fieldpool.field(ti.i32, shape=())
            self.dt_field = fieldpool.field(ti.f64, shape=())
            self.gravity = fieldpool.vector_field(3, ti.f64, shape=())
            self._scalar_group = load_pairs(self._scalar_layout())
            self._bind_effects(effects)
            self._snapshot = Snapshot(self)  # packed sample read-back
            self._reset_fields = self._state_fields()
            self._no_sample = np.zeros(1)
            # the run loop's kernels, launched without Taichi's per-call Python (tdem.launch)
            self._launch_steps, self._launch_step = QuickLaunch(self._steps), QuickLaunch(self._step)
            self._launch_rebuild = QuickLaunch(self._rebuild)
            self._launch_batch_result = QuickLaunch(self._batch_result)
            if pooled.reused:  # the fields hold what a World of this layout that is gone left
                self.reset()  # (as a fresh World starts: state cleared, bodies loaded, lists built)
            else:
                self._place_spheres()
                self._rebuild_lists()

    def _count(self, m: Model) -> None:
        """Take the Model's body and sphere counts: the host's (B, S) and the fields the kernels
        loop over (a World runs Models of other counts in its layout class, layout_mismatch), and
        its group count (the kernels look groups up, they never loop over them); the fields take
        them with the World's other scalars (_scalar_layout)."""
        self.B, self.S, self.G = m.body_count, m.sphere_count, m.group_count

    def _scalar_layout(self) -> list:
        """(0-d field, value) of the World's scalars the kernels read: the time step [s], gravity
        [m/s^2], the bodies and spheres in use and the impact log's constant (the grid loads its
        own with its geometry, Broadphase.scalar_layout). One FieldGroup load for them all (at
        construction, and in reset for another Model or time step): a Python-scope write
        (``field[None] = v``) compiles an accessor kernel per field, ~50 ms each (seven of them
        were ~0.4 s of a World's build)."""
        return ([(self.dt_field, np.array(self.dt)), (self.gravity, np.asarray(self.model.gravity, float)),
                 (self.bodies_in_use, np.array(self.B)), (self.spheres_in_use, np.array(self.S))]
                + self.impacts.scalar_layout())

    @property
    def skin(self) -> float:
        """The Verlet skin [m] of the grid (for the Model loaded: _grid_geometry)."""
        return self.grid.skin

    def _grid_geometry(self, model: Model) -> tuple[float, float]:
        """(cell size, Verlet skin) [m] of the grid for ``model``: the skin the World was given,
        or a fifth of the smallest sphere radius; cells that hold the largest pair of spheres
        and, where blocks touch wires, every node of a wire a block sphere in the 27 cells
        around it may touch (tdem.wire_contacts.cell_reach)."""
        S = model.sphere_count
        r_min = float(model.sphere_radius.min()) if S else 1.0
        r_max = float(model.sphere_radius.max()) if S else 1.0
        skin = float(self._skin_given) if self._skin_given is not None else DEFAULT_SKIN * r_min
        return max(2.0 * r_max, wire_cell_reach(model)) + skin, skin

    # ---------------------------------------------------------------- effects
    def _bind_effects(self, effects) -> None:
        self.effects = list(effects)
        names = [e.name for e in self.effects]
        if len(set(names)) != len(names):
            raise ValueError(f"an effect is listed twice: {names}")
        self.has_effects = bool(self.effects)
        self._body_effects = [e for e in self.effects if e.has_body_force]
        self._damping_effects = [e for e in self.effects if e.has_contact_damping]
        self._torque_effects = [e for e in self.effects if e.has_contact_torque]
        if self.has_effects:  # work done against the effects' forces and torques [J]
            self.body_effect_work = fieldpool.field(ti.f64, shape=self.body_room)
            self.sphere_effect_work = fieldpool.field(ti.f64, shape=self.sphere_room)
        for e in self.effects:
            e.bind(self)

    def effect(self, name: str):
        """The effect called name (KeyError if the World was not built with it)."""
        for e in self.effects:
            if e.name == name:
                return e
        raise KeyError(f"this World has no effect {name!r} (it has {[e.name for e in self.effects]})")

    # ---------------------------------------------------------------- allocation
    def _allocate_bodies(self, m: Model) -> None:
        n = self.body_room
        self.body_pos = fieldpool.vector_field(3, ti.f64, shape=n)
        self.body_vel = fieldpool.vector_field(3, ti.f64, shape=n)
        self.body_quat = fieldpool.vector_field(4, ti.f64, shape=n)
        self.body_angmom = fieldpool.vector_field(3, ti.f64, shape=n)  # world frame [kg m^2/s]
        self.body_angvel = fieldpool.vector_field(3, ti.f64, shape=n)  # world frame [rad/s]
        self.body_inv_inertia = fieldpool.vector_field(3, ti.f64, shape=n)  # principal [1/(kg m^2)]
        self.body_mass = fieldpool.field(ti.f64, shape=n)
        self.body_group = fieldpool.field(ti.i32, shape=n)
        self.body_fixed = fieldpool.field(ti.i32, shape=n)
        self.body_sphere_start = fieldpool.field(ti.i32, shape=n)
        self.body_sphere_count = fieldpool.field(ti.i32, shape=n)
        self.body_damping_work = fieldpool.field(ti.f64, shape=n)  # local damping, accumulated [J]
        self._load_bodies(m)

    def _load_bodies(self, m: Model) -> None:
        if m.body_count:
            if self.__dict__.get("_body_fields") is None:
                self._body_fields = FieldGroup([
                    self.body_pos, self.body_vel, self.body_quat, self.body_inv_inertia, self.body_mass,
                    self.body_group, self.body_fixed, self.body_sphere_start, self.body_sphere_count,
                    self.body_angvel, self.body_angmom])
            n = self.body_room
            self._body_fields.load([padded(a, n) for a in (
                m.body_position, m.body_velocity,
                m.body_orientation / np.linalg.norm(m.body_orientation, axis=1)[:, None],
                1.0 / m.body_principal_inertia, m.body_mass, m.body_group, m.body_fixed,
                m.body_sphere_start, m.body_sphere_count, m.body_angular_velocity,
                self._angular_momentum(m.body_orientation, m.body_angular_velocity))])

    def _angular_momentum(self, quat: np.ndarray, angvel: np.ndarray) -> np.ndarray:
        """World angular momentum L = R I R^T w for each body."""
        out = np.zeros_like(angvel)
        for b in range(len(quat)):
            R = quat_to_matrix_np(quat[b])
            out[b] = R @ (self.model.body_principal_inertia[b] * (R.T @ angvel[b]))
        return out

    def _allocate_spheres(self, m: Model) -> None:
        n = self.sphere_room
        self.sphere_body = fieldpool.field(ti.i32, shape=n)
        self.sphere_offset = fieldpool.vector_field(3, ti.f64, shape=n)
        self.sphere_radius = fieldpool.field(ti.f64, shape=n)
        self.sphere_pos = fieldpool.vector_field(3, ti.f64, shape=n)
        self.sphere_force = fieldpool.vector_field(3, ti.f64, shape=n)
        self.sphere_torque = fieldpool.vector_field(3, ti.f64, shape=n)  # about the owner's centre of mass
        self.sphere_elastic = fieldpool.field(ti.f64, shape=n)  # energy stored in its contacts now [J]
        self.sphere_friction_work = fieldpool.field(ti.f64, shape=n)  # accumulated [J]
        self.sphere_damping_work = fieldpool.field(ti.f64, shape=n)  # dashpots, accumulated [J]
        C = self.contact_capacity
        # Contact history, double-buffered by step parity: partner key and stored shear force.
        self.contact_slots = fieldpool.field(ti.i32, shape=(2, n))
        self.contact_key = fieldpool.field(ti.i32, shape=(2, n, C))
        self.contact_shear = fieldpool.vector_field(3, ti.f64, shape=(2, n, C))
        self.contact_facet_count = fieldpool.field(ti.i32, shape=n)
        self.pair_contact_count = fieldpool.field(ti.i32, shape=n)  # sphere pairs this sphere owns in contact
        self.contact_facet = fieldpool.field(ti.i32, shape=(n, C))  # facet of each facet contact (scratch)
        self.contact_history = fieldpool.field(ti.i32, shape=(n, C))  # old slot it inherits from (scratch)
        self.contact_point = fieldpool.vector_field(3, ti.f64, shape=(n, C))  # nearest facet point (scratch)
        self._load_spheres(m)

    def _load_spheres(self, m: Model) -> None:
        if m.sphere_count:
            if self.__dict__.get("_sphere_fields") is None:
                self._sphere_fields = FieldGroup([self.sphere_body, self.sphere_offset, self.sphere_radius])
            n = self.sphere_room
            self._sphere_fields.load([padded(a, n) for a in (m.sphere_body, m.sphere_offset, m.sphere_radius)])

    def _allocate_facets(self, facets: "_SlopeFacets") -> None:
        topo = facets.topology
        self.topology = topo
        self.E = int(len(topo.edges))
        V, F, E, EF, VF = facets.rooms
        self.facet_room, self.edge_room = F, E  # (the facet features' contact keys, tdem.facet_contacts)
        self.vertex = fieldpool.vector_field(3, ti.f64, shape=V)
        self.facet_vertex = fieldpool.field(ti.i32, shape=(F, 3))
        self.facet_edge = fieldpool.field(ti.i32, shape=(F, 3))
        self.facet_group = fieldpool.field(ti.i32, shape=F)
        self.facet_normal = fieldpool.vector_field(3, ti.f64, shape=F)
        self.edge_facet_start = fieldpool.field(ti.i32, shape=E + 1)
        self.edge_facets = fieldpool.field(ti.i32, shape=EF)
        self.vertex_facet_start = fieldpool.field(ti.i32, shape=V + 1)
        self.vertex_facets = fieldpool.field(ti.i32, shape=VF)
        if facets.count:
            fields = [self.vertex, self.facet_vertex, self.facet_edge, self.facet_group, self.facet_normal,
                      self.edge_facet_start, self.edge_facets, self.vertex_facet_start, self.vertex_facets]
            FieldGroup(fields).load([padded(a, f.shape[0]) for f, a in zip(fields, facets.arrays)])

    def _allocate_laws(self, m: Model) -> None:
        """The contact law units of the laws the Model uses (tdem.laws.base.ContactLaws); which
        pairs of groups touch at all (law_active) is read by the broad phase."""
        G = self.group_room
        self.laws = ContactLaws(m, G)
        self.law_active = self.laws.active
        self.group_local_damping = fieldpool.field(ti.f64, shape=G)
        self._law_fields = None
        self._load_laws(m)

    def _load_laws(self, m: Model) -> None:
        pairs = self.laws.field_arrays(m)
        if m.group_count:
            pairs.append((self.group_local_damping, padded(m.group_local_damping, self.group_room)))
        self._law_fields = load_pairs(pairs, self._law_fields)  # one kernel, not one per field

    # ---------------------------------------------------------------- contact physics
    @ti.func
    def _pair_contacts(self, i):
        """The pairs sphere i owns, its books stored for the facet pass (_facet_contacts): a loop
        of its own, before the facet contacts and the gather, where threads share the spheres
        (one function each in a parallel World; the dense pile steps a few percent faster so)."""
        books = self.pair_contacts.owned(i, self._sphere_of(i))
        self.sphere_force[i] = books.force
        self.sphere_torque[i] = books.torque
        self.sphere_elastic[i] = books.elastic
        self.sphere_friction_work[i] += books.friction_work
        self.sphere_damping_work[i] += books.damping_work

    @ti.func
    def _sphere_contacts(self, i, old, new):
        """Sphere i's pairs, then its facets and its partners' sums, in one pass (one thread: the
        owners of i's pairs, lower-numbered, came before it in the loop and added their forces to
        its sums already): its books stay in registers and its sphere and body are read once;
        the two passes' arithmetic in the same order, so the same bits (the main job's mesh steps
        ~7 % faster so, the pile ~2 %)."""
        sphere = self._sphere_of(i)
        self._facets_then_gather(i, old, new, self.pair_contacts.owned(i, sphere), sphere)

    @ti.func
    def _sphere_of(self, i) -> SphereFrame:
        """Sphere i as its contacts see it: its body, centre, radius and group, and the body's
        centre of mass, velocity, angular velocity and mass (read once for both of its passes)."""
        b = self.sphere_body[i]
        return SphereFrame(body=b, position=self.sphere_pos[i], radius=self.sphere_radius[i],
                           group=self.body_group[b], centre=self.body_pos[b], velocity=self.body_vel[b],
                           angular_velocity=self.body_angvel[b], mass=self.body_mass[b])

    @ti.func
    def _facet_contacts(self, i, old, new):
        """Sphere i's slope-facet contacts, added to the books its pairs stored (_pair_contacts),
        then the forces of the pairs in which it is the partner."""
        self._facets_then_gather(i, old, new, Books(
            force=self.sphere_force[i], torque=self.sphere_torque[i], elastic=self.sphere_elastic[i],
            friction_work=0.0, damping_work=0.0, worst=0.0), self._sphere_of(i))

    @ti.func
    def _facets_then_gather(self, i, old, new, pair_books, sphere):
        """Sphere i's slope-facet contacts added to the Books ``pair_books`` of its pairs (their works
        not stored yet; zero where _pair_contacts stored them: a work sum is never -0, so adding
        +0 changes no bit), then the forces of the pairs in which it is the partner."""
        books = Books(force=pair_books.force, torque=pair_books.torque, elastic=pair_books.elastic,
                      friction_work=0.0, damping_work=0.0, worst=0.0)
        effect_work = 0.0
        n_new = 0
        if ti.static(self.grid.has_facets):  # (a layout without facets: none of this)
            books, n_new, effect_work = self.facet_contacts.add(i, old, new, sphere, books)
        self.contact_slots[new, i] = n_new
        self.contact_facet_count[i] = n_new
        gathered_force, gathered_torque = self.pair_contacts.gathered(i, sphere.centre)
        self.sphere_force[i] = books.force + gathered_force
        self.sphere_torque[i] = books.torque + gathered_torque
        self.sphere_elastic[i] = books.elastic
        # the pairs' works added first, then the facets' (as when the pair pass stored them)
        self.sphere_friction_work[i] = self.sphere_friction_work[i] + pair_books.friction_work + books.friction_work
        self.sphere_damping_work[i] = self.sphere_damping_work[i] + pair_books.damping_work + books.damping_work
        if ti.static(len(self._torque_effects) > 0):
            self.sphere_effect_work[i] += effect_work
        fold_max(self.max_overlap_ratio, books.worst)

    # ---------------------------------------------------------------- kernels
    @ti.func
    def _bodies(self):
        """The bodies in use (tdem.rooms.in_use)."""
        return in_use(self.bodies_in_use, ti.static(self.body_room))

    @ti.func
    def _spheres(self):
        """The spheres in use (tdem.rooms.in_use)."""
        return in_use(self.spheres_in_use, ti.static(self.sphere_room))

    @ti.func
    def _place_sphere(self, i):
        b = self.sphere_body[i]
        offset = self.sphere_offset[i]
        pos = self.body_pos[b]
        if offset.dot(offset) > 0.0:  # (a one-sphere body sits at its centre: no rotation to apply)
            pos += quat_to_matrix(self.body_quat[b]) @ offset
        self.sphere_pos[i] = pos

    @ti.kernel
    def _place_spheres_kernel(self):
        for i in range(self._spheres()):
            self._place_sphere(i)

    def _place_spheres(self) -> None:
        """Sphere world positions from the body poses (a serial World does it in its stepping
        kernel: one kernel fewer to compile)."""
        if self.serial:
            self._launch_steps(0, self.step_count, self._parity + 16, self._no_sample)
        else:
            self._place_spheres_kernel()

    @ti.func
    def _share(self, n, member):
        """The range [lo, hi) of n items that team member ``member`` steps (all n for one thread):
        contiguous shares, fixed for the World, so every run splits the work the same way."""
        lo, hi = 0, n
        if ti.static(self.team > 1):
            lo = n * member // self.team
            hi = n * (member + 1) // self.team
        if ti.static(not self.serial):  # a closed batch's later steps do nothing (_step)
            hi = n * ti.cast(self.batch_flags[None] == 0, ti.i32)
        return lo, hi

    @ti.func
    def _team_wire(self, j):
        """The wire at place j of the loops over wires: j itself, or in a team the j-th in the
        order of their nodes (tdem.wires team_order). Each wire's update and edge contacts are
        its own, so the order changes no number."""
        w = j
        if ti.static(self.team > 1):
            w = self.wires.team_order[j]
        return w

    @ti.func
    def _team_barrier(self, member):
        """Wait until every member of the team has arrived here (nothing with one thread). Each
        member counts the barriers it passed in a slot of its own and spins until every slot
        has reached its count: the loops between barriers last microseconds to milliseconds, and
        the atomics order each member's writes before the others' reads after it. (One shared
        counter does not do: Taichi turns atomic adds to a scalar field into per-thread sums.)"""
        if ti.static(self.team > 1):
            passed = self.team_passed[member] + 1
            ti.atomic_max(self.team_passed[member], passed)
            for j in range(self.team):
                while ti.atomic_max(self.team_passed[j], 0) < passed:  # (counts are >= 0)
                    pass

    @ti.func
    def _advance(self, old, new, step, member) -> ti.i32:
        """One time step from step index ``step`` (time step * dt) with contact histories read at
        parity ``old`` and written at ``new``; returns 1 when the Verlet lists must be rebuilt.
        member: this thread's place in the team (0 for one thread; tdem.World ``cpu_team``); each
        loop is the member's share, and the members meet after every loop, where a parallel
        World's loops end."""
        dt = self.dt_field[None]
        time = ti.cast(step, ti.f64) * dt
        lo, hi = self._share(self._spheres(), member)
        if ti.static(self.partner_sums):  # one thread: each sphere's pairs and facets in one pass
            for i in range(lo, hi):
                self._sphere_contacts(i, old, new)
        else:
            ti.loop_config(serialize=self.serial)
            for i in range(lo, hi):
                self._pair_contacts(i)
            self._team_barrier(member)
            ti.loop_config(serialize=self.serial)
            for i in range(lo, hi):
                self._facet_contacts(i, old, new)
            self._team_barrier(member)
        if ti.static(self.has_wire_contacts):
            c0, c1 = self._share(self.wire_contacts.count, member)
            ti.loop_config(serialize=self.serial)
            for c in range(c0, c1):
                self.wire_contacts.contacts(c, old, new)
            self._team_barrier(member)
        if ti.static(self.has_wires):
            w0, w1 = self._share(self.W, member)
            ti.loop_config(serialize=self.serial)
            for j in range(w0, w1):
                self.wires.update(self._team_wire(j), self.body_pos, time)
            self._team_barrier(member)
        if ti.static(self.has_wire_slope):
            w0, w1 = self._share(self.W, member)
            ti.loop_config(serialize=self.serial)
            for j in range(w0, w1):
                self.wire_slope.contacts(self._team_wire(j))
            self._team_barrier(member)
        b0, b1 = self._share(self._bodies(), member)
        ti.loop_config(serialize=self.serial)
        for b in range(b0, b1):
            self._advance_body(b, step)
        self._team_barrier(member)
        ti.loop_config(serialize=self.serial)
        for i in range(lo, hi):
            self._place_sphere(i)
            self.grid.track_displacement(i)
        self._team_barrier(member)
        flag = 0
        if ti.static(self.team > 1):
            if member == 0:  # one member reads and resets the running maximum, all get its verdict
                self.team_flag[None] = self.grid.take_rebuild_flag()
            self._team_barrier(member)
            flag = self.team_flag[None]
        else:
            flag = self.grid.take_rebuild_flag()
        return flag

    @ti.func
    def _advance_body(self, b, step):
        """Body b through step index ``step``: its spheres' contact loads and its wires' summed,
        its impacts tracked, then moved (integrate_body; a kinematic body at its set velocity) and
        watched at the step's end."""
        dt = self.dt_field[None]
        time = ti.cast(step, ti.f64) * dt
        force = vec3(0.0, 0.0, 0.0)
        torque = vec3(0.0, 0.0, 0.0)
        facet_contacts = 0
        s0 = self.body_sphere_start[b]
        for s in range(s0, s0 + self.body_sphere_count[b]):
            force += self.sphere_force[s]
            torque += self.sphere_torque[s]
            facet_contacts += self.contact_facet_count[s]
        if ti.static(self.has_wires):
            pulls, reactions, edge_shares = self._node_loads(b)
            force += pulls
            if ti.static(self.has_wire_contacts):
                force += reactions
            if ti.static(self.has_wire_slope):
                force += edge_shares
        self.body_load[b] = force
        if ti.static(self.grid.has_facets):  # (impacts are on facets)
            self.impacts.track(b, facet_contacts, time, self.body_pos[b], self.body_vel[b],
                               self.body_angvel[b])
        if self.body_fixed[b] == 2:  # kinematic: moves at its set velocity, feels nothing
            self.body_pos[b] += self.body_vel[b] * self.dt_field[None]
        elif self.body_fixed[b] == 0:
            if ti.static(len(self._body_effects) > 0):
                extra_f = vec3(0.0, 0.0, 0.0)
                extra_t = vec3(0.0, 0.0, 0.0)
                for e in ti.static(self._body_effects):
                    if e.active[b] == 1:
                        fe, te = e.body_force(b, time)
                        extra_f += fe
                        extra_t += te
                integrate_body(b, force + extra_f, torque + extra_t, self.dt_field[None], self.gravity[None],
                               self.body_pos, self.body_vel, self.body_quat, self.body_angmom,
                               self.body_angvel, self.body_inv_inertia, self.body_mass, self.body_group,
                               self.group_local_damping, self.body_damping_work)
                self.body_effect_work[b] -= (extra_f.dot(self.body_vel[b])
                                             + extra_t.dot(self.body_angvel[b])) * self.dt_field[None]
            else:
                integrate_body(b, force, torque, self.dt_field[None], self.gravity[None], self.body_pos,
                               self.body_vel, self.body_quat, self.body_angmom, self.body_angvel,
                               self.body_inv_inertia, self.body_mass, self.body_group,
                               self.group_local_damping, self.body_damping_work)
        self._watch_body(b, ti.cast(step + 1, ti.f64) * dt)

    @ti.func
    def _node_loads(self, b):
        """The loads [N] on body b through its wires (none unless it is a drapery node): the
        wires' pulls, the reactions of the blocks' contacts on them and its share of their edge
        contacts, each summed over its wires in one pass over them (in the order of the node
        lists, as three passes had them)."""
        wires = self.wires
        pulls = vec3(0.0, 0.0, 0.0)
        reactions = vec3(0.0, 0.0, 0.0)
        edge_shares = vec3(0.0, 0.0, 0.0)
        for s in range(wires.node_wire_start[b], wires.node_wire_start[b + 1]):
            w = wires.node_wire[s]
            pulls += wires.pull(s, w)
            if ti.static(self.has_wire_contacts):
                reactions = self.wire_contacts.reaction(b, w, reactions)
            if ti.static(self.has_wire_slope):
                edge_shares = self.wire_slope.share(s, w, edge_shares)
        return pulls, reactions, edge_shares

    @ti.func
    def _watch_body(self, b, time):
        """After body b was advanced to ``time`` [s]: its peak speed and kinetic energy over every
        step, and the non-finite flag (the run blew up)."""
        v = self.body_vel[b]
        v2 = v.dot(v)
        peak = self.body_peak_speed[b]
        if v2 > peak * peak * (1.0 - 1.0e-12):  # (the root only near or above the peak)
            speed = ti.sqrt(v2)
            if speed > peak:
                self.body_peak_speed[b] = speed
                self.body_peak_speed_time[b] = time
        kinetic = 0.5 * self.body_mass[b] * v.dot(v) + 0.5 * self.body_angmom[b].dot(self.body_angvel[b])
        self.body_peak_kinetic[b] = ti.max(self.body_peak_kinetic[b], kinetic)
        finite = 1
        for k in ti.static(range(3)):
            if not (ti.abs(self.body_pos[b][k]) <= 1.0e300 and ti.abs(v[k]) <= 1.0e300
                    and ti.abs(self.body_angvel[b][k]) <= 1.0e300):
                finite = 0
        if finite == 0:
            self.nonfinite[None] = 1

    @ti.func
    def _relist(self):
        self.grid.relist()
        if ti.static(self.has_wire_contacts):
            self.wire_contacts.relist()
        if ti.static(self.has_wire_slope):
            self.wire_slope.relist()

    @ti.kernel
    def _rebuild(self):
        """The Verlet rebuild alone: at the kernel's top level each of its loops is a task of
        its own (parallel, or serial in a serial World), compiled as a function of its own."""
        if ti.static(not self.serial):
            # the last batch of steps read (_step_batch): its counts as a fresh World has them,
            # so that a World on a gone World's fields, once reset, is a fresh one
            self.batch_steps[None] = 0
            self.batch_flags[None] = 0
        self._relist()

    @ti.kernel
    def _step(self, old: ti.i32, new: ti.i32, step: ti.i64, first: ti.i32):
        """One step per launch (worlds whose loops run in parallel: a GPU), in a batch that the
        host launches without reading anything back, so that on a GPU the launches queue while
        the device works; ``first`` opens the batch. A step that asks for a Verlet rebuild or
        leaves a body's state non-finite closes it (sets batch_flags), and the batch's later steps
        do nothing (their loops are empty: _share); the host reads what the batch did once (_batch_result), and
        rebuilds the lists or stops there."""
        if first == 1:
            self.batch_steps[None] = 0
            self.batch_flags[None] = 0
            self.nonfinite[None] = 0
        flag = self._advance(old, new, step, 0)
        if self.batch_flags[None] == 0:
            self.batch_steps[None] += 1
            self.batch_flags[None] = flag + 2 * self.nonfinite[None]

    @ti.kernel
    def _batch_result(self) -> ti.i32:
        """What the last batch of _step launches did: 4 x its steps + 1 (the lists are to be
        rebuilt) + 2 (a body's state is non-finite)."""
        return 4 * self.batch_steps[None] + self.batch_flags[None]

    @ti.kernel
    def _steps(self, n: ti.i32, step: ti.i64, mode: ti.i32,
               sample: ti.types.ndarray(dtype=ti.f64, ndim=1)) -> ti.i32:
        """Up to n steps in one launch (serial worlds, and CPU teams) from step index ``step``. mode: the history
        parity (bit 0), rebuild the Verlet lists first (bit 1), pack the sample into ``sample`` at
        the end (bit 2, see Snapshot) and keep the largest overlap ratio instead of resetting it
        (bit 3), place the spheres from the body poses first (bit 4), and from bit 5 on a count
        of output intervals K >= 1 (0 reads as 1): K times n steps, a sample packed after each
        (Snapshot.o_anchors entries apart; one thread, no wires: World.step_and_snapshots). The lists
        are rebuilt here whenever a sphere moved more than half the skin; a
        rebuild_apart World stops after that step instead and adds REBUILD_PENDING to the count
        (the host rebuilds, and the sample is packed in the next launch). Stops after a step that
        left a body's state non-finite (that sample packed, no later one). Returns the number of
        steps done (few scalar arguments: each costs microseconds of launch)."""
        self.nonfinite[None] = 0
        ti.loop_config(serialize=True)  # (a parallel loop would cost a thread-pool dispatch)
        for member in range(self.team):  # a loop of its own: done before the team starts
            self.team_passed[member] = 0
        # one member of the team per TEAM_SLOT_STRIDE iterations (Taichi gives a CPU thread blocks of
        # up to 1024 iterations: fewer, and two members would run one after the other on one
        # thread, the first waiting forever for the second); one thread: a plain serial loop
        stride = ti.static(TEAM_SLOT_STRIDE if self.team > 1 else 1)
        ti.loop_config(serialize=self.team == 1)
        for slot in range(self.team * stride):
            if slot % stride == 0:
                member = slot // stride
                parity = mode & 1
                relist = (mode >> 1) & 1
                intervals = ti.max(mode >> 5, 1)
                if (mode >> 4) & 1 == 1:
                    lo, hi = self._share(self._spheres(), member)
                    for i in range(lo, hi):
                        self._place_sphere(i)
                    self._team_barrier(member)
                done = 0
                pending = 0  # rebuild_apart: the step just done asks for a rebuild (the host's)
                # one call site each for the step, the rebuild and the packing: each is inlined
                # once (compile time)
                if ti.static(self._many_samples):
                    # the launch's intervals in one loop over its steps, a sample at the end of
                    # each after the rebuild its last step asked for, as one launch per interval
                    # has it (a loop around the step loop, one per interval, made LLVM take a
                    # tenth longer over the kernel)
                    interval = 0
                    total = intervals * n
                    for k in range(total + 1):
                        if relist == 1:
                            self._relist()
                            relist = 0
                        last = 0  # this iteration ends the launch
                        if k == (interval + 1) * n:  # an interval's end: its sample
                            if (mode >> 2) & 1 == 1:
                                self._snapshot.pack(sample, 1 - ((mode >> 3) & 1),
                                                    interval * self._snapshot.sample_size(), step + done)
                            # the launch ends early at a non-finite state, or with the impact
                            # log half full (the host drains it before the next launch)
                            if (k == total or self.nonfinite[None] != 0
                                    or self.impacts.count[None] >= self.impacts.drain_at[None]):
                                last = 1
                            interval += 1
                        if last == 1:
                            break
                        if k < total and self.nonfinite[None] == 0:
                            old = (parity + done) % 2
                            relist = self._advance(old, 1 - old, step + done, member)
                            done += 1
                else:
                    # one interval per launch (a team, a World with wires: with the sample after
                    # the step loop, LLVM takes less time over the wires' larger sample)
                    for k in range(n + 1):
                        if ti.static(not self.rebuild_apart):
                            if relist == 1:
                                if member == 0:  # the rebuild is one thread's (the others wait for it)
                                    self._relist()
                                self._team_barrier(member)
                                relist = 0
                        if k < n and self.nonfinite[None] == 0 and pending == 0:
                            old = (parity + k) % 2
                            relist = self._advance(old, 1 - old, step + k, member)
                            done += 1
                            if ti.static(self.rebuild_apart):
                                if relist == 1 and self.nonfinite[None] == 0:
                                    pending = 1
                    if member == 0:
                        if (mode >> 2) & 1 == 1 and pending == 0:
                            self._snapshot.pack(sample, 1 - ((mode >> 3) & 1), 0, step + done)
                if member == 0:
                    self.steps_done[None] = done + REBUILD_PENDING * pending
        return self.steps_done[None]

    @ti.func
    def energy_sums(self):
        """(translational, rotational, potential, elastic, friction work, damping work, wire plastic
        work, work against the effects) [J], summed in blocks of ENERGY_BLOCK in a fixed order, so
        the numbers are the same every run, serial or parallel (and the same in World.energy and
        in a packed sample)."""
        out = self._energy_in_blocks(self._bodies(), 0) + self._energy_in_blocks(self._spheres(), 1)
        if ti.static(self.has_wires or self.has_wire_slope):
            out += self._energy_in_blocks(self.W, 2)
        return out

    @ti.func
    def _energy_in_blocks(self, n, kind: ti.template()):
        """The sum of _energy_terms(j, kind) over j < n: blocks in parallel, then their sums."""
        blocks = (n + ENERGY_BLOCK - 1) // ENERGY_BLOCK
        ti.loop_config(serialize=self.serial)
        for k in range(blocks):
            part = energy_terms(0.0)
            for j in range(k * ENERGY_BLOCK, ti.min(k * ENERGY_BLOCK + ENERGY_BLOCK, n)):
                part += self._energy_terms(j, kind)
            self.energy_partial[k] = part
        total = energy_terms(0.0)
        ti.loop_config(serialize=True)
        for k in range(blocks):
            total += self.energy_partial[k]
        return total

    @ti.func
    def _energy_terms(self, j, kind: ti.template()):
        """The energy_sums terms of body j (kind 0), sphere j (1) or wire j (2)."""
        t = energy_terms(0.0)
        if ti.static(kind == 0):
            if self.body_fixed[j] == 0:
                m = self.body_mass[j]
                v = self.body_vel[j]
                t[0] = 0.5 * m * v.dot(v)
                t[1] = 0.5 * self.body_angmom[j].dot(self.body_angvel[j])
                t[2] = -m * self.gravity[None].dot(self.body_pos[j])
            t[5] = self.body_damping_work[j]
            if ti.static(self.has_effects):
                t[7] = self.body_effect_work[j]
        elif ti.static(kind == 1):
            t[3] = self.sphere_elastic[j]
            t[4] = self.sphere_friction_work[j]
            t[5] = self.sphere_damping_work[j]
            if ti.static(self.has_effects):
                t[7] = self.sphere_effect_work[j]
        else:
            if ti.static(self.has_wires):
                t[3] += self.wires.elastic_energy[j]
                t[6] = self.wires.plastic_work[j]
            if ti.static(self.has_wire_slope):
                t[3] += self.wire_slope.elastic[j]
                t[4] = self.wire_slope.friction_work[j]
                t[5] = self.wire_slope.damping_work[j]
        return t

    # ---------------------------------------------------------------- public API
    def step(self, n: int = 1) -> int:
        """Advance n time steps; returns the number done, which is n unless a body's state became
        non-finite (the run blew up: ``blew_up`` is then set and stepping stops there).

        Serial worlds run up to MAX_STEPS_PER_LAUNCH steps in one kernel launch, the Verlet lists
        rebuilt on the device; parallel ones launch once per step, in batches read back once
        (_step_batch). Both give the same state bit for bit."""
        return self._advance_host(int(n), None)[0]

    def step_and_snapshot(self, n: int) -> tuple[int, dict]:
        """step(n), then take_snapshot(); a serial World packs the sample at the end of its last
        stepping launch (one launch per output interval)."""
        d = self.__dict__  # attribute reads on a data-oriented class cost a microsecond each
        snapshot = d["_snapshot"]
        snapshot.set_anchors(d["anchor_bodies"])
        out = snapshot.buffer() if d["serial"] else None
        done, packed = self._advance_host(int(n), out)
        return done, snapshot.unpack(out) if packed else self.take_snapshot()

    def intervals_per_launch(self, n: int) -> int:
        """How many output intervals of n steps step_and_snapshots runs in one launch: up to
        MAX_SAMPLES_PER_LAUNCH (within MAX_STEPS_PER_CHUNK steps and MAX_SPHERE_STEPS_PER_CHUNK
        sphere-steps) for a serial World on one thread without wires; 1 for the others (a World
        with wires rebuilds its lists in launches of its own, a team or a parallel World steps
        larger worlds, where a sample costs little)."""
        d = self.__dict__
        if not d["_many_samples"] or n < 1:
            return 1
        return max(1, min(MAX_SAMPLES_PER_LAUNCH, MAX_STEPS_PER_CHUNK // n,
                          MAX_SPHERE_STEPS_PER_CHUNK // (n * max(d["_S"], 1))))

    def step_and_snapshots(self, n: int, intervals: int) -> list[dict]:
        """``intervals`` times step_and_snapshot(n): the samples (take_snapshot's dicts, each with
        the impacts that ended in its interval under ``"impacts"``, as the run loop drains them),
        several packed in one launch where intervals_per_launch allows, the same bit for bit as
        one launch each. Stops at a sample whose interval left a body's state non-finite (that
        sample is the last; ``blew_up`` is set when the steps stopped there)."""
        d = self.__dict__
        snaps: list[dict] = []
        if self.intervals_per_launch(n) == 1:
            while len(snaps) < intervals:
                done, snap = self.step_and_snapshot(n)
                snaps.append(snap)
                if done < n:
                    break
            return snaps
        for rows, impacts in self._packed_launches(n, intervals):
            batch = d["_snapshot"].unpack_rows(rows)
            for snap, rows_of_sample in zip(batch, impacts):
                snap["impacts"] = rows_of_sample
            snaps += batch
        return snaps

    def step_and_sample_arrays(self, n: int, intervals: int) -> list[dict]:
        """step_and_snapshots(n, intervals) for a World that packs many samples per launch
        (intervals_per_launch > 1; it has no wires), each launch's samples as arrays over them
        (Snapshot.unpack_arrays) with ``"impacts"``, the rows of every sample in turn as
        step_and_snapshots gives each, and ``"impact_end"`` (n,), where each sample's rows end:
        the same numbers, without a dict per sample (a diagnosis's trials read hundreds)."""
        if self.intervals_per_launch(n) == 1:
            raise ValueError("this World packs one sample per launch: step_and_snapshots")
        snapshot = self.__dict__["_snapshot"]
        out = []
        for rows, impacts in self._packed_launches(n, intervals):
            arrays = snapshot.unpack_arrays(rows)
            arrays["impacts"] = np.concatenate(impacts) if impacts else _NO_IMPACTS.copy()
            arrays["impact_end"] = np.cumsum([len(r) for r in impacts], dtype=np.int64)
            out.append(arrays)
        return out

    def _packed_launches(self, n: int, intervals: int):
        """Launches of up to intervals_per_launch(n) intervals of n steps, each sample packed,
        until ``intervals`` samples are: yields each launch's rows (Snapshot.packed_rows) and per
        sample the impacts that ended in its interval (as the run loop drains them). Stops after
        a sample whose interval left a body's state non-finite (``blew_up`` set)."""
        d = self.__dict__
        per_launch = self.intervals_per_launch(n)
        snapshot = d["_snapshot"]
        log = d["impacts"]
        done = 0
        while done < intervals:
            k = min(per_launch, intervals - done)
            buf = snapshot.buffers(k)
            did = int(d["_launch_steps"](n, d["step_count"], d["_parity"] + 4 + 32 * k, buf))
            d["step_count"] += did
            d["_parity"] = (d["_parity"] + did) % 2
            d["time"] = d["step_count"] * d["dt"]
            rows = snapshot.packed_rows(buf)
            packed = len(rows)
            # the impacts logged over the launch, in log order: each sample's share is what a
            # drain at that sample would have given
            counts = rows[:, snapshot.o_scalars + IMPACT_SCALAR].astype(np.int64).tolist()
            logged = log.drain(counts[-1], sort=False) if counts and counts[-1] else None
            impacts, start = [], 0
            for count in counts:
                impacts.append(by_end_time(logged[start:count]) if count > start else _NO_IMPACTS.copy())
                start = count
            done += packed
            if packed:
                yield rows, impacts
            if packed < k or did < packed * n:
                # a non-finite state (the steps stopped), or the impact log half full (the
                # launch stopped at a sample: the next one drains it)
                if did < packed * n or int(self.nonfinite[None]):
                    d["blew_up"] = True
                    return

    def _advance_host(self, n: int, sample) -> tuple[int, bool]:
        """Steps done, and whether the last launch packed ``sample`` (serial worlds)."""
        d = self.__dict__
        done = 0
        packed = False
        serial = d["serial"]
        steps = d["_launch_steps"] if serial else None
        while done < n or (serial and sample is not None and not packed):
            if serial:
                chunk = min(n - done, MAX_STEPS_PER_LAUNCH)
                pack = sample is not None and done + chunk >= n
                did = int(steps(chunk, d["step_count"], d["_parity"] + 4 * pack,
                                sample if pack else d["_no_sample"]))
                pending = did >= REBUILD_PENDING
                if pending:  # (rebuild_apart) the lists are rebuilt before the next step
                    did -= REBUILD_PENDING
                packed = pack and not pending
                blew_up = did < chunk and not pending
            else:
                did, blew_up = self._step_batch(n - done)
            done += did
            d["step_count"] += did
            d["_parity"] = (d["_parity"] + did) % 2
            d["time"] = d["step_count"] * d["dt"]
            if serial and pending:
                d["_launch_rebuild"]()
            if blew_up:
                d["blew_up"] = True
                break
        return done, packed

    def _step_batch(self, n: int) -> tuple[int, bool]:
        """Up to n steps of a World with parallel loops, in one batch of launches with one read
        after the last (_step): the steps done and whether a body's state became non-finite.
        The lists are rebuilt where a step asked for it. A batch is half the steps that the last
        lists lasted or that these have lasted, whichever is more (within 1 and
        max_steps_per_batch): a batch closed early spends its later launches, a long one saves
        reads."""
        d = self.__dict__
        most = min(d["max_steps_per_batch"], MAX_STEPS_PER_LAUNCH)  # (4 x the steps fit the i32 read)
        k = min(n, max(1, min(most, max(d["_lists_lasted"], d["_steps_since_rebuild"]) // 2)))
        launch, step, parity = d["_launch_step"], d["step_count"], d["_parity"]
        for s in range(k):
            old = (parity + s) % 2
            launch(old, 1 - old, step + s, int(s == 0))
        result = int(d["_launch_batch_result"]())
        did, flags = result >> 2, result & 3
        d["_steps_since_rebuild"] += did
        if flags & 1:
            self._rebuild_lists()
            d["_lists_lasted"] = d["_steps_since_rebuild"]
            d["_steps_since_rebuild"] = 0
        return did, bool(flags & 2)

    def _rebuild_lists(self) -> None:
        if self.serial and not self.rebuild_apart:  # the stepping kernel holds the rebuild
            self._launch_steps(0, self.step_count, self._parity + 2, self._no_sample)
            return
        self._launch_rebuild()  # a launch of its own (parallel and rebuild_apart Worlds)

    def check(self) -> None:
        """Raise CapacityError if a per-sphere list overflowed since the last check."""
        self.raise_overflow(self.take_snapshot(reset_overlap=False)["overflow"])
        if self.has_wire_slope and self.wire_slope.overflow[None]:
            raise CapacityError("a drapery wire came within reach of more convex slope edges than "
                                "its list holds (tdem.wire_slope_contacts.CAPACITY)")

    @staticmethod
    def raise_overflow(bits: int) -> None:
        """Raise CapacityError for the overflow bits (tdem.snapshot.OVERFLOW_*) that are set."""
        if bits & (OVERFLOW_CONTACTS | OVERFLOW_GRID):
            raise CapacityError(
                "a per-sphere neighbour, facet or contact list overflowed; raise neighbour_capacity, "
                "facet_capacity or contact_capacity (or use larger facets / fewer overlapping spheres)")
        if bits & OVERFLOW_WIRE_CONTACTS:
            raise CapacityError(
                "a block sphere had more drapery wires within reach than its list holds; raise "
                "the wire contact capacity (blocks much larger than the mesh opening)")

    def take_snapshot(self, reset_overlap: bool = True) -> dict:
        """Everything a run samples, in one kernel launch (see tdem.snapshot.Snapshot.unpack);
        resets the largest overlap ratio (like max_overlap_ratio_since_check) unless told not to.
        A serial World packs it in its stepping kernel (no kernel of its own to compile)."""
        d = self.__dict__
        snapshot = d["_snapshot"]
        snapshot.set_anchors(d["anchor_bodies"])
        out = snapshot.buffer()
        if d["serial"]:
            d["_launch_steps"](0, d["step_count"], d["_parity"] + 4 + 8 * (not reset_overlap), out)
        else:
            snapshot.launch_pack(out, int(reset_overlap), d["step_count"])
        return snapshot.unpack(out)

    def body_state(self) -> dict[str, np.ndarray]:
        """Current body state: position (B,3) [m], orientation (B,4) wxyz, velocity (B,3) [m/s],
        angular_velocity (B,3) [rad/s, world]. Velocities are the leapfrog half-step values."""
        packed = self.take_snapshot(reset_overlap=False)["bodies"]
        return {"position": packed[:, 0:3], "orientation": packed[:, 3:7],
                "velocity": packed[:, 7:10], "angular_velocity": packed[:, 10:13]}

    def set_body_velocity(self, body: int, velocity=None, angular_velocity=None) -> None:
        """Set a body's velocity [m/s] and/or world angular velocity [rad/s]."""
        if velocity is not None:
            self.body_vel[body] = [float(v) for v in velocity]
        if angular_velocity is not None:
            w = np.asarray(angular_velocity, float)
            q = self.body_quat.to_numpy()[body]
            self.body_angvel[body] = w.tolist()
            R = quat_to_matrix_np(q)
            L = R @ (self.model.body_principal_inertia[body] * (R.T @ w))
            self.body_angmom[body] = L.tolist()

    def set_body_position(self, body: int, position) -> None:
        """Move a body's centre of mass [m] (e.g. a fixed clamp driven in a test); its spheres follow
        at the next step."""
        self.body_pos[body] = [float(v) for v in position]

    def set_body_fixed(self, body: int, fixed: bool) -> None:
        """Hold (True) or release (False) a body; a held body keeps its pose and feels no load."""
        self.body_fixed[body] = int(bool(fixed))
        if fixed:
            self.body_vel[body] = [0.0, 0.0, 0.0]
            self.body_angvel[body] = [0.0, 0.0, 0.0]
            self.body_angmom[body] = [0.0, 0.0, 0.0]

    def place_spheres_and_rebuild(self) -> None:
        """Rebuild sphere positions and the Verlet lists after body poses were set from outside."""
        self._place_spheres()
        self._rebuild_lists()

    def restart_clock(self) -> None:
        """Time and step back to 0 and the dissipated-work books and the peaks emptied (after an installation
        phase), keeping the state."""
        self.time = 0.0
        self.step_count = 0
        if self.__dict__.get("_clock_fields") is None:
            self._clock_fields = FieldGroup([
                self.sphere_friction_work, self.sphere_damping_work, self.body_damping_work,
                self.wires.plastic_work, self.body_peak_speed, self.body_peak_speed_time, self.body_peak_kinetic,
                self.wire_slope.friction_work, self.wire_slope.damping_work])
        self._clock_fields.fill()

    def layout_mismatch(self, model: Model) -> str | None:
        """Why this World's compiled kernels cannot run ``model`` (None: they can, see reset):
        the slope, the wire count and the wire graph must be the same, the bodies and spheres of
        its layout class (tdem.rooms: 2 to 64 bodies share one) and the groups as many as its
        per-group fields have room for (a sweep's batches of runs with groups of their own,
        tdem.batch); masses, poses, spheres (their radii too: the grid's cell size and skin are
        fields, set from the spheres, so long as the slope's facets binned for them fit the grid's
        room), laws, rest lengths and wire curves (that fit the World's curve table) may differ."""
        a, b = self.model, model
        if a is b:
            return None
        # other body and sphere counts of the World's layout class are run (the kernels loop over
        # the counts in use, tdem.rooms; a room of one holds one item only), but not across the
        # threshold between a serial and a parallel World
        for what, x, y, floor, have in (("body count", a.body_count, b.body_count, BODY_FLOOR, self.body_room),
                                        ("sphere count", a.sphere_count, b.sphere_count, SPHERE_FLOOR, self.sphere_room)):
            if y != x and room(y, floor) != have:
                return f"{what} {y} != {x} (and not of this World's layout class: room for {have}, tdem.rooms)"
        if (b.sphere_count < self._parallel_threshold) != (a.sphere_count < self._parallel_threshold):
            return (f"sphere count {b.sphere_count} != {a.sphere_count}, on the other side of the parallel threshold "
                    f"({self._parallel_threshold} spheres)")
        if b.group_count > self.group_room:  # (per-group fields: any count they have room for)
            return f"group count {b.group_count} != {a.group_count} (room for {self.group_room}, tdem.rooms)"
        if a.wire_count != b.wire_count:
            return f"wire count {b.wire_count} != {a.wire_count}"
        if not self.grid.has_pairs and bodies_may_touch(b):
            return "its bodies may touch (a contact law between their groups): this World compiled without sphere pairs"
        if law_names(a) != law_names(b):
            return f"the contact laws used differ ({law_names(b)} != {law_names(a)}: each law is compiled in)"
        what = first_difference(a, b, LAYOUT)
        if what == "wire_contact" and a.wire_count:
            return "block-wire contact is on in one and off in the other"
        if what is not None and what != "wire_contact":
            return f"{what} differ"
        if self.has_wire_contacts:
            clients = wire_contact_clients(b)
            if not np.array_equal(clients, wire_contact_clients(a)):
                return "the spheres touching the wires differ"
        fixed = [e.name for e in self.effects if not e.reloads_bodies]
        if fixed and first_difference(a, b, BODY_GEOMETRY) is not None:
            return (f"effect {', '.join(fixed)} fills per-body data in its setup and has no load "
                    "(tdem.effects.base.Effect.load): a World with it resets only to Models with the same spheres")
        # (the cell size and the skin follow the spheres; the facets and the convex edges binned
        # for them must fit)
        cell_size, skin = self._grid_geometry(b)
        return (self.grid.geometry_misfit(b, cell_size, skin) or self.wire_slope.misfit(b, cell_size, skin)
                or self.wires.curve_misfit(b))

    def _load_model(self, m: Model) -> None:
        """Make ``m`` this World's Model: its per-body, per-sphere and per-group arrays, contact
        laws, gravity and wire rest lengths go into the existing fields (no recompilation)."""
        why = self.layout_mismatch(m)
        if why is not None:
            raise ValueError(f"this World cannot run that Model: {why}")
        self.model = m
        self._count(m)
        self.grid.n_spheres = m.sphere_count
        self._snapshot.count_bodies()
        self.critical = critical_timestep(m, node_wire_stiffness(m))
        self.grid.load_geometry(m, *self._grid_geometry(m))
        wire_layout = self.wire_contacts.reach_layout(m) + self.wire_slope.geometry_layout(m)
        if wire_layout:  # (none without wires)
            load_pairs(wire_layout)
        self._load_bodies(m)
        self._load_spheres(m)
        self._load_laws(m)
        self.wires.load_material(m)
        self.drapery_nodes = np.unique(m.wire_nodes)
        self.anchor_bodies = self.drapery_nodes[m.body_fixed[self.drapery_nodes] != 0]
        for e in self.effects:  # every body's parameters as set for all (set_for's are gone), and
            e.reset_bodies()    # their per-body data (an air drag's areas) for m's bodies
            e.load(self)

    def _state_fields(self) -> tuple[list[str], FieldGroup, FieldGroup]:
        """Every part's declared state fields (tdem.state) as one FieldGroup, so reset, state()
        and load_state() are one kernel launch each (fill values: contact keys -1, the rest 0);
        and the block-wire contact fields of a World without any, cleared as a fresh World has
        them."""
        names, fields, fill = [], [], []
        for part, declared in self._state_parts():
            for name, f in declared.items():
                names.append(f"{part}.{name}")
                fields.append(f)
                fill.append(-1 if (part, name) in (("wire_contacts", "key"), ("wire_slope", "candidate")) else 0)
        extra = []
        if not self.wire_contacts.active:
            wc = self.wire_contacts
            extra = [wc.key, wc.shear, wc.slots, wc.force, wc.lever, wc.history, wc.overflow]
        return names, FieldGroup(fields, fill), FieldGroup(extra)  # (zero: as allocated, never loaded)

    def reset(self, model: Model | None = None, dt: float | None = None) -> None:
        """Back to the Model's initial state, exactly as a fresh World of the same Model and effects
        starts: body poses and velocities, contact histories, neighbour lists, energy books, the
        impact log and the wires. Effect parameters are kept (set them for the next trial); with
        ``model``, every body takes the values ``set`` and ``enable`` gave all (tdem.effects.base).

        model: start from this Model instead (one of the same layout, see layout_mismatch), and
        keep it; dt: new time step [s]. The World then runs exactly as a fresh
        ``World(model, dt=...)`` would, without compiling its kernels again (sweeps reuse worlds)."""
        if model is not None:
            self._load_model(model)
        if dt is not None:
            if not dt > 0:
                raise ValueError(f"time step must be positive, got {dt}")
            self.dt = float(dt)
        if model is not None or dt is not None:  # its counts, gravity and time step
            load_pairs(self._scalar_layout(), self._scalar_group)
        m = self.model
        self.time = 0.0
        self.step_count = 0
        self._parity = 0
        self.blew_up = False
        self._reset_fields[1].fill()
        self._reset_fields[2].fill()
        self._load_bodies(m)
        self._place_spheres()
        self._rebuild_lists()

    # ---------------------------------------------------------------- state
    def state_fields(self) -> dict:
        """The World's own evolving fields (tdem.state): body poses, velocities and loads, whether
        each body is held, sphere positions and forces, the slope-contact histories (both step
        parities), the energy books and the overlap and overflow watches."""
        names = ["body_pos", "body_vel", "body_quat", "body_angmom", "body_angvel", "body_damping_work",
                 "body_load", "body_fixed", "sphere_pos", "sphere_force", "sphere_torque", "sphere_elastic",
                 "sphere_friction_work", "sphere_damping_work", "contact_slots", "contact_key", "contact_shear",
                 "contact_facet_count", "pair_contact_count", "contact_facet", "contact_history",
                 "max_overlap_ratio", "contact_overflow", "nonfinite", "body_peak_speed",
                 "body_peak_speed_time", "body_peak_kinetic"]
        if self.has_effects:
            names += ["body_effect_work", "sphere_effect_work"]
        return {n: getattr(self, n) for n in names}

    def _state_parts(self) -> list[tuple[str, dict]]:
        """Every part's declared state fields, by part name."""
        parts = [("world", self.state_fields()), ("grid", self.grid.state_fields()),
                 ("impacts", self.impacts.state_fields()), ("wires", self.wires.state_fields()),
                 ("wire_contacts", self.wire_contacts.state_fields()),
                 ("wire_slope", self.wire_slope.state_fields())]
        parts += [(f"effects.{e.name}", e.state_fields()) for e in self.effects]
        return parts

    @property
    def parity(self) -> int:
        """Which slot of the double-buffered contact histories holds the current step."""
        return self._parity

    def state(self):
        """Everything that evolves, as a tdem.state.State of numpy arrays (a copy)."""
        from tdem.state import State

        names, group, _ = self._reset_fields
        arrays = {n: a.astype(np.int32 if f.dtype == ti.i32 else np.float64)
                  for n, a, f in zip(names, group.read(), group.fields)}
        # (the fields have room for more: a World of other counts in its layout class could load
        # the arrays, and is refused by these)
        arrays["world.counts"] = self._counts()
        return State(arrays, self.time, self.step_count, self._parity, self.dt)

    def _counts(self) -> np.ndarray:
        """The Model's bodies, spheres, facets, groups and wires."""
        return np.array([self.B, self.S, self.F, self.G, self.W], np.int32)

    def load_state(self, state) -> None:
        """Continue from ``state`` (taken from this World or one of the same layout, Model and
        effects): the World then steps on bit for bit as the one it was taken from. The time step
        must be the state's (ValueError otherwise: the stored springs and clock belong to it)."""
        if state.dt != self.dt:
            raise ValueError(f"the state was taken at dt = {state.dt!r} s, this World steps at {self.dt!r} s")
        names, group, _ = self._reset_fields
        missing = [n for n in names if n not in state.arrays]
        if missing or "world.counts" not in state.arrays:
            raise ValueError(f"the state has no {', '.join((missing or ['world.counts'])[:3])} (taken from a World of "
                             "another kind)")
        if not np.array_equal(state.arrays["world.counts"], self._counts()):
            raise ValueError(f"the state does not fit this World: it has (bodies, spheres, facets, groups, wires) "
                             f"{tuple(state.arrays['world.counts'].tolist())}, this World {tuple(self._counts().tolist())}")
        try:
            group.load([state.arrays[n] for n in names])
        except ValueError as exc:
            raise ValueError(f"the state does not fit this World: {exc}") from None
        self.time, self.step_count, self._parity = float(state.time), int(state.step_count), int(state.parity)
        self.blew_up = bool(self.nonfinite[None])

    def set_body_kinematic(self, body, velocity) -> None:
        """Drive a body, or each of a sequence of bodies, at a constant velocity [m/s], whatever
        the loads (a test clamp, a moving boundary); set_body_fixed releases or holds it again.
        One kernel launch for all of them (a field entry written from Python is a launch of its
        own: four per body, which was most of a panel pull's time, tdem.panel_test)."""
        bodies = np.ascontiguousarray(np.atleast_1d(np.asarray(body, dtype=np.int32)))
        v = [float(x) for x in velocity]
        if len(v) != 3:
            raise ValueError(f"a velocity has 3 components, got {len(v)}")
        if bodies.size and not (0 <= bodies.min() and bodies.max() < self.B):
            raise IndexError(f"body index out of range 0..{self.B - 1}: {bodies.tolist()}")
        self._drive_kinematic(bodies, v[0], v[1], v[2])

    @ti.kernel
    def _drive_kinematic(self, bodies: ti.types.ndarray(dtype=ti.i32, ndim=1), vx: ti.f64, vy: ti.f64,
                         vz: ti.f64):
        for k in range(bodies.shape[0]):
            b = bodies[k]
            self.body_fixed[b] = 2
            self.body_vel[b] = vec3(vx, vy, vz)
            self.body_angvel[b] = vec3(0.0, 0.0, 0.0)
            self.body_angmom[b] = vec3(0.0, 0.0, 0.0)

    def body_loads(self) -> np.ndarray:
        """(B,3) contact + wire force on each body at the last step [N], gravity excluded; for a
        fixed body (an anchor) it is the force the mesh and contacts exert on it."""
        return self.body_load.to_numpy()[:self.B]

    def wire_state(self) -> dict[str, np.ndarray] | None:
        """Wire tensions (W,) [N], broken (W,) flags, peak tensions, the force of the mesh on each
        anchor (A,3) [N] (anchors = fixed wire-end bodies, in body order) and the ruptures since
        the last call; None without wires."""
        if not self.has_wires:
            return None
        state = self.wires.state()
        state["anchor_forces"] = self.body_loads()[self.anchor_bodies]
        state["ruptures"] = self.wires.drain_ruptures()
        return state

    def sphere_state(self) -> dict[str, np.ndarray]:
        S = self.S
        return {
            "position": self.sphere_pos.to_numpy()[:S],
            "force": self.sphere_force.to_numpy()[:S],
            "radius": self.model.sphere_radius,
        }

    def energy(self) -> dict[str, float]:
        """Energy balance [J]: kinetic (translational + rotational), potential (gravity), elastic
        (stored in contact springs), friction_work and damping_work (dissipated so far), and their
        total, which stays constant up to the integration error. Velocities are leapfrog
        half-step values, so the kinetic term carries an O(dt) error of its own."""
        return self.take_snapshot(reset_overlap=False)["energy"]

    def energy_from_terms(self, terms) -> dict[str, float]:
        """The energy dict from the 8 sums of energy_sums (see energy), as Python floats (the
        packed sample's numbers through numpy's tolist)."""
        tr, rot, pot, el, fw, dw, pw, ew = terms
        kin = tr + rot
        has_effects = self.__dict__["has_effects"]
        out = dict(kinetic=kin, translational=tr, rotational=rot, potential=pot, elastic=el,
                   friction_work=fw, damping_work=dw, plastic_work=pw,
                   total=kin + pot + el + fw + dw + pw)
        if has_effects:  # work against the effects (drag, rolling resistance, body force)
            out["effect_work"] = ew
            out["total"] += ew
        return out

    def body_pair_contacts(self) -> np.ndarray:
        """(B,) bool: bodies touching another body (a block or the drapery) at the last step (a
        packed sample's column, tdem.snapshot.BODY_COLUMNS)."""
        return self.take_snapshot(reset_overlap=False)["pair_contact"]

    def contact_count(self) -> int:
        """Number of active contacts (a sphere pair counts once; block-wire contacts included)."""
        return self.take_snapshot(reset_overlap=False)["contacts"]

    def max_overlap_ratio_since_check(self) -> float:
        """Largest overlap / sphere radius seen since the last call (and reset it)."""
        return self.take_snapshot()["max_overlap_ratio"]
