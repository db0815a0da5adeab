"""Contacts between block spheres and the drapery's wires, each wire taken as a capsule.

A mesh whose nodes alone carried the contact would let a block through wherever the nodes part:
the cells of a tension-only mesh shear and collapse freely (a square cell becomes a thin rhombus
whose long diagonal is twice the opening), so a sphere larger than the opening slips between two
nodes without stretching a wire. Here a block sphere touches the segment between a wire's two
nodes, with the wire's contact radius (the smaller of its nodes' radii), and the reaction is shared
by the two nodes in proportion to where the contact point sits (the lever rule: (1 - t) and t).

Every contact is a local minimum of the distance from the sphere to the mesh, counted once: a point
inside a wire (0 < t < 1) belongs to that wire; a node belongs to the first intact wire of the node
and only when no wire of the node comes closer (the sphere is in the node's "vertex region"). The
same rule as for the slope facets, so the force is continuous as a block rolls over a node from one
wire onto the next, and the tangential spring is carried over (by feature key) when it does.

Lists: each block sphere keeps the wires within reach (its radius + the wire's + the Verlet skin) at
the last rebuild of the grid, found through the drapery nodes in the 27 cells around it; each wire
keeps, in a counting-sorted reverse list, the (sphere, slot) entries that point to it, so that nodes
gather their share without atomics and the sums come out in the same order every run.
"""

import numpy as np
import taichi as ti

from tdem import fieldpool
from tdem.fieldio import load_pairs
from tdem.laws.base import Contact, book, no_books
from tdem.math3d import vec3
from tdem.scan import ExclusiveScan, fold_max, sort_range


def wire_contact_clients(model) -> np.ndarray:
    """Spheres that touch the wires: those of bodies that are not wire nodes and whose group has a
    contact law with a drapery node group. (S_c,) int."""
    if model.wire_count == 0 or not model.wire_contact:
        return np.zeros(0, np.int64)
    node_bodies = np.unique(model.wire_nodes)
    is_node = np.zeros(model.body_count, bool)
    is_node[node_bodies] = True
    node_groups = np.unique(model.body_group[node_bodies])
    touching = np.zeros(model.group_count, bool)
    for g in range(model.group_count):
        touching[g] = any(model.law(g, int(n)) is not None for n in node_groups)
    body = model.sphere_body
    keep = (~is_node[body]) & touching[model.body_group[body]]
    return np.nonzero(keep)[0]


def wire_half_reach(model) -> float:
    """Half the longest length a wire can have before it ruptures [m]: how far beyond a node a
    sphere touching the wire can be."""
    if model.wire_count == 0:
        return 0.0
    last = model.curve_strain[model.wire_curve, np.maximum(model.curve_points[model.wire_curve] - 1, 0)]
    return float(0.5 * np.max(model.wire_rest_length * (1.0 + np.maximum(last, 0.0))))


def wire_end_radii(model) -> np.ndarray:
    """(W, 2) radii of each wire's two end nodes [m]."""
    nodes = np.unique(model.wire_nodes)
    r_node = np.zeros(model.body_count)
    r_node[nodes] = model.sphere_radius[model.body_sphere_start[nodes]]
    return r_node[model.wire_nodes]


def cell_reach(model) -> float:
    """How far from a block sphere's centre the farthest node it must find may be [m]: the
    largest block sphere touching wires, the largest node and half the longest a wire may
    stretch (the radii 0 where no block touches the wires)."""
    clients = wire_contact_clients(model)
    client_max = node_max = 0.0
    if len(clients):
        client_max = float(model.sphere_radius[clients].max())
        node_max = float(wire_end_radii(model).max())
    return client_max + node_max + wire_half_reach(model)


@ti.data_oriented
class WireContacts:
    """Block-sphere ↔ wire-capsule contacts of a World (see the module docstring).

    capacity: wires listed per block sphere (raise it for blocks much larger than the opening).
    """

    # host copies of what the kernels read from fields (tdem.kernel_reuse: not traced)
    _host_state = ("half_reach", "node_radius_max", "client_radius_max")

    def __init__(self, world, capacity: int = 48):
        m = world.model
        self.world = world
        clients = wire_contact_clients(m)
        self.count = int(len(clients))
        self.active = self.count > 0
        self.capacity = int(capacity)
        if self.capacity > 63:
            raise ValueError("wire contact capacity must be at most 63")
        C, K, W = max(self.count, 1), self.capacity, max(m.wire_count, 1)
        self.client_sphere = fieldpool.field(ti.i32, shape=C)
        self.sphere_node = fieldpool.field(ti.i32, shape=world.sphere_room)  # node body, or -1
        self.wire_radius = fieldpool.field(ti.f64, shape=W)  # capsule radius [m]
        self.wire_reach = fieldpool.field(ti.f64, shape=W)  # largest node radius of the wire [m]
        self.candidate = fieldpool.field(ti.i32, shape=(C, K))
        self.candidate_count = fieldpool.field(ti.i32, shape=C)
        # double-buffered by step parity like the facet contacts: feature key (-1: no contact)
        # and the stored tangential force of each slot, and how many slots were written
        self.key = fieldpool.field(ti.i32, shape=(2, C, K))
        self.shear = fieldpool.vector_field(3, ti.f64, shape=(2, C, K))
        self.slots = fieldpool.field(ti.i32, shape=(2, C))
        self.history = fieldpool.field(ti.i32, shape=(C, K))  # old slot a new contact inherits (scratch)
        self.force = fieldpool.vector_field(3, ti.f64, shape=(C, K))  # on the block sphere [N]
        self.lever = fieldpool.field(ti.f64, shape=(C, K))  # t: the share of the wire's second node
        self.reverse_start = fieldpool.field(ti.i32, shape=W + 1)
        self.reverse_fill = fieldpool.field(ti.i32, shape=W)
        self.reverse_entry = fieldpool.field(ti.i32, shape=C * K)  # c * K + k
        self.reverse_scan = ExclusiveScan(W, serial=world.serial)
        self.overflow = fieldpool.field(ti.i32, shape=())
        # how far a block sphere looks for wires (the longest a wire may stretch, the largest
        # node): fields, so a World of this layout runs Models of other wire lengths and radii
        self.half_reach_field = fieldpool.field(ti.f64, shape=())  # [m]
        self.node_radius_max_field = fieldpool.field(ti.f64, shape=())  # [m]
        self.half_reach = self.node_radius_max = self.client_radius_max = 0.0
        reach = self.reach_layout(m)  # (the host copies too)
        if self.active:  # (else no kernel reads these fields: they stay as allocated, zero)
            layout = [(self.key, np.full(self.key.shape, -1, np.int32))]
            node_of_sphere = np.full(world.sphere_room, -1, np.int32)
            nodes = np.unique(m.wire_nodes)
            first = m.body_sphere_start[nodes]
            if np.any(m.body_sphere_count[nodes] != 1) or np.any(np.abs(m.sphere_offset[first]) > 0):
                raise ValueError("wire nodes must be single-sphere bodies centred on their sphere")
            node_of_sphere[first] = nodes
            layout += [(self.client_sphere, clients.astype(np.int32)), (self.sphere_node, node_of_sphere)]
            load_pairs(layout + self.reverse_scan.layout() + reach)

    def reach_layout(self, m) -> list[tuple]:
        """(field, array) pairs of the wires' capsule radii and reaches and of how far a block
        sphere looks for them, from Model ``m`` (this World's layout: the same wires, nodes and
        block spheres; World._load_model loads them), the host copies set."""
        self.half_reach = wire_half_reach(m)
        layout = []
        if self.active:
            ends = wire_end_radii(m)
            layout = [(self.wire_radius, ends.min(axis=1)), (self.wire_reach, ends.max(axis=1))]
            self.node_radius_max = float(ends.max())
            self.client_radius_max = float(m.sphere_radius[wire_contact_clients(m)].max())
        if not self.active:  # (read by the contacts' kernels only)
            return []
        return layout + [(self.half_reach_field, np.array(self.half_reach)),
                         (self.node_radius_max_field, np.array(self.node_radius_max))]

    # ------------------------------------------------------------------ lists
    @ti.func
    def _segment_point(self, x, w):
        """Closest point parameter t in [0, 1] on wire w to x."""
        wires = self.world.wires
        pa = self.world.body_pos[wires.node[w, 0]]
        ab = self.world.body_pos[wires.node[w, 1]] - pa
        t = 0.0
        l2 = ab.dot(ab)
        if l2 > 0.0:
            t = ti.min(ti.max((x - pa).dot(ab) / l2, 0.0), 1.0)
        return t, pa + t * ab

    @ti.func
    def _list_wires(self, c):
        wd = self.world
        grid = wd.grid
        wires = wd.wires
        i = self.client_sphere[c]
        xi = wd.sphere_pos[i]
        ri = wd.sphere_radius[i]
        reach = ri + self.node_radius_max_field[None] + grid.skin_field[None] + self.half_reach_field[None]
        ci = grid._cell_of(xi)
        count = 0
        for off in ti.grouped(ti.ndrange((-1, 2), (-1, 2), (-1, 2))):
            cell = ci + off
            h = grid._hash(cell, grid.table_size)
            start = grid.cell_start[h]
            for s in range(start, start + grid.cell_count[h]):
                j = grid.sorted_sphere[s]
                n = self.sphere_node[j]
                cj = grid.sphere_cell[j]
                if n >= 0 and cj[0] == cell[0] and cj[1] == cell[1] and cj[2] == cell[2]:
                    if (wd.sphere_pos[j] - xi).norm_sqr() < reach * reach:
                        for e in range(wires.node_wire_start[n], wires.node_wire_start[n + 1]):
                            w = wires.node_wire[e]
                            if wires.broken[w] == 0:
                                t, q = self._segment_point(xi, w)
                                r = ri + self.wire_reach[w] + grid.skin_field[None]
                                if (q - xi).norm_sqr() < r * r:
                                    listed = 0
                                    for k in range(count):
                                        if self.candidate[c, k] == w:
                                            listed = 1
                                    if listed == 0:
                                        if count < self.capacity:
                                            self.candidate[c, count] = w
                                            count += 1
                                        else:
                                            self.overflow[None] = 1
        self.candidate_count[c] = count

    @ti.func
    def relist(self):
        """Relist every block sphere's wires (after the grid was rebuilt) and the reverse lists.
        Keys and springs stay in their slots; new contacts find them by key (World._relist)."""
        ti.loop_config(serialize=self.world.serial)
        for c in range(self.count):
            self._list_wires(c)
        # the reverse lists: count per wire, prefix sum, scatter, each wire's entries sorted (so
        # they come out in (c, k) order whichever thread wrote them); every pass parallel
        serial = ti.static(self.world.serial)
        W = self.world.W
        ti.loop_config(serialize=serial)
        for w in range(W):
            self.reverse_fill[w] = 0
        ti.loop_config(serialize=serial)
        for c in range(self.count):
            for k in range(self.candidate_count[c]):
                ti.atomic_add(self.reverse_fill[self.candidate[c, k]], 1)
        self.reverse_scan.run(self.reverse_fill, self.reverse_start, W)
        ti.loop_config(serialize=serial)
        for w in range(W):
            self.reverse_fill[w] = 0
        ti.loop_config(serialize=serial)
        for c in range(self.count):
            for k in range(self.candidate_count[c]):
                w = self.candidate[c, k]
                slot = ti.atomic_add(self.reverse_fill[w], 1)
                self.reverse_entry[self.reverse_start[w] + slot] = c * self.capacity + k
        if ti.static(not serial):  # (one thread fills each list in (c, k) order)
            for w in range(W):
                sort_range(self.reverse_entry, self.reverse_start[w], self.reverse_start[w + 1])

    # ------------------------------------------------------------------ contacts
    @ti.func
    def _node_owns(self, x, w, n) -> ti.i32:
        """1 when node n's contact with a sphere at x is counted by wire w: w is n's first intact
        wire and no intact wire of n leads closer to x than n itself."""
        wires = self.world.wires
        pn = self.world.body_pos[n]
        owner = -1
        minimum = 1
        for e in range(wires.node_wire_start[n], wires.node_wire_start[n + 1]):
            v = wires.node_wire[e]
            if wires.broken[v] == 0:
                if owner < 0:
                    owner = v
                other = wires.node[v, 0]
                if other == n:
                    other = wires.node[v, 1]
                if (x - pn).dot(self.world.body_pos[other] - pn) > 0.0:
                    minimum = 0
        return ti.cast(owner == w and minimum == 1, ti.i32)

    @ti.func
    def contacts(self, c, old, new):
        """Wire contacts of block sphere c (compact index) for this step: adds their force,
        torque and energies to the sphere, stores each force and lever for the nodes."""
        wd = self.world
        wires = wd.wires
        i = self.client_sphere[c]
        b = wd.sphere_body[i]
        xi = wd.sphere_pos[i]
        ri = wd.sphere_radius[i]
        gi = wd.body_group[b]
        cb = wd.body_pos[b]
        vb = wd.body_vel[b]
        wb = wd.body_angvel[b]
        mb = wd.body_mass[b]
        dt = wd.dt_field[None]
        K = self.candidate_count[c]
        W = wd.W
        # 1) which slots touch, and which feature (wire interior w, or node n as W + n)
        for k in range(K):
            w = self.candidate[c, k]
            key = -1
            if wires.broken[w] == 0:
                t, q = self._segment_point(xi, w)
                radius = self.wire_radius[w]
                feature = w
                if t <= 0.0 or t >= 1.0:
                    n = wires.node[w, 0]
                    if t >= 1.0:
                        n = wires.node[w, 1]
                    feature = -1
                    radius = wd.sphere_radius[wd.body_sphere_start[n]]
                    if self._node_owns(xi, w, n) == 1:
                        feature = W + n
                if feature >= 0 and (q - xi).norm() < ri + radius:
                    key = feature
                self.lever[c, k] = t
            self.key[new, c, k] = key
        # 2) pair each contact with its old spring: same feature first, then a vanished one
        claimed = ti.i64(0)
        for k in range(K):
            self.history[c, k] = -1
            if self.key[new, c, k] >= 0:
                for o in range(self.slots[old, c]):
                    if self.key[old, c, o] == self.key[new, c, k]:
                        self.history[c, k] = o
                        claimed |= ti.i64(1) << o
                        break  # (a key is in the old slots once: one wire, or a node's one owner)
        for k in range(K):
            if self.key[new, c, k] >= 0 and self.history[c, k] == -1:
                for o in range(self.slots[old, c]):
                    if self.history[c, k] == -1 and self.key[old, c, o] >= 0 and (claimed >> o) & 1 == 0:
                        gone = 1
                        for s in range(K):
                            if self.key[new, c, s] == self.key[old, c, o]:
                                gone = 0
                                break
                        if gone == 1:
                            self.history[c, k] = o
                            claimed |= ti.i64(1) << o
                            break  # (this contact has its spring; the loop would do no more)
        # 3) the law
        books = no_books()
        for k in range(K):
            f_k = vec3(0.0, 0.0, 0.0)
            ft = vec3(0.0, 0.0, 0.0)
            if self.key[new, c, k] >= 0:
                w = self.candidate[c, k]
                na = wires.node[w, 0]
                nb = wires.node[w, 1]
                t = self.lever[c, k]
                pa = wd.body_pos[na]
                q = pa + t * (wd.body_pos[nb] - pa)
                radius = self.wire_radius[w]
                if self.key[new, c, k] >= W:
                    radius = wd.sphere_radius[wd.body_sphere_start[self.key[new, c, k] - W]]
                d = q - xi
                dist = d.norm()
                overlap = ri + radius - dist
                if dist > 0.0:
                    normal = d / dist
                    cp = xi + normal * (ri - 0.5 * overlap)
                    vq = (1.0 - t) * wd.body_vel[na] + t * wd.body_vel[nb]
                    vi = vb + wb.cross(cp - cb)
                    m_wire = (1.0 - t) * wd.body_mass[na] + t * wd.body_mass[nb]
                    m_eff = mb * m_wire / (mb + m_wire)
                    if (t < 1.0 and wd.body_fixed[na] != 0) or (t > 0.0 and wd.body_fixed[nb] != 0):
                        m_eff = mb  # an anchor does not give way
                    gn = wd.body_group[na]
                    ft_old = vec3(0.0, 0.0, 0.0)
                    o = self.history[c, k]
                    if o >= 0:
                        ft_old = self.shear[old, c, o]
                    spin = normal * (0.5 * wb.dot(normal))
                    # the wire taken as a sphere of its radius for the laws that use R*
                    contact = Contact(overlap=overlap, normal=normal, relative_velocity=vi - vq, spin=spin,
                                      shear=ft_old, effective_mass=m_eff,
                                      effective_radius=ri * radius / (ri + radius))
                    f, ft_new, e_el, w_f, w_d = wd.laws.force(gi, gn, contact, wd.laws.damping_ratio(gi, gn), dt)
                    f_k = f
                    ft = ft_new
                    books = book(books, f, cp - cb, e_el, w_f, w_d, overlap / ti.min(ri, radius))
            self.force[c, k] = f_k
            self.shear[new, c, k] = ft
        self.slots[new, c] = K
        wd.sphere_force[i] += books.force
        wd.sphere_torque[i] += books.torque
        wd.sphere_elastic[i] += books.elastic
        wd.sphere_friction_work[i] += books.friction_work
        wd.sphere_damping_work[i] += books.damping_work
        fold_max(wd.max_overlap_ratio, books.worst)

    @ti.func
    @ti.func
    def reaction(self, n, w, f):
        """``f`` [N] less node body n's share of the forces the blocks' contacts put on its wire w
        this step (the reaction on the wire): World._node_loads goes through the node's wires."""
        second = 0
        if self.world.wires.node[w, 1] == n:
            second = 1
        for r in range(self.reverse_start[w], self.reverse_start[w + 1]):
            entry = self.reverse_entry[r]
            c = entry // self.capacity
            k = entry % self.capacity
            t = self.lever[c, k]
            share = 1.0 - t
            if second == 1:
                share = t
            if share > 0.0:
                f -= share * self.force[c, k]
        return f

    # ------------------------------------------------------------------ host side
    def state_at(self, parity: int) -> dict[str, np.ndarray]:
        """Keys, springs and slot counts of one step parity (saved with an installed drapery)."""
        return {"wire_key": self.key.to_numpy()[parity], "wire_shear": self.shear.to_numpy()[parity],
                "wire_slots": self.slots.to_numpy()[parity]}

    def load_state_at(self, parity: int, data) -> None:
        """Put back what state_at gave, at step parity `parity`."""
        for field, name in ((self.key, "wire_key"), (self.shear, "wire_shear"), (self.slots, "wire_slots")):
            arr = field.to_numpy()
            arr[parity] = data[name]
            field.from_numpy(arr)

    def state_fields(self) -> dict:
        """Block-wire contacts (tdem.state): candidate lists, keys and springs of both step parities."""
        if not self.active:
            return {}
        return {n: getattr(self, n) for n in (
            "candidate", "candidate_count", "key", "shear", "slots", "history", "force", "lever",
            "reverse_start", "reverse_fill", "reverse_entry", "overflow")}

    def contact_count(self) -> int:
        if not self.active:
            return 0
        return int(np.count_nonzero(np.abs(self.force.to_numpy()[:self.count]).sum(axis=2) > 0))
