"""Broad phase: a hashed uniform grid with counting sort and Verlet lists with a skin.

Spheres are re-binned only when one has moved more than half the skin since the last build; facets are
binned once (tdem.topology.bin_facets). Sphere pairs are listed once each, in one pool of pair records
in compressed rows: the pairs owned by sphere i (the lower-numbered sphere of the pair) are
``pair_start[i] <= p < pair_start[i + 1]``, sorted by partner, each with its partner and tangential
spring; and every sphere has the list of the pairs in which it is the partner (``partner_pair``, in
owner order), from which it gathers the forces its owners computed, without atomics. Each sphere
keeps its own list of nearby facets.

Every pass of the rebuild runs in parallel (one loop per sphere, cell or block; only the block
offsets of a prefix sum, some sqrt(n) of them, are summed by one thread). Where threads fill a list
in an order that depends on the scheduling (the spheres of a cell, the partner lists), the list is
sorted afterwards, so lists, and therefore force sums, come out in the same order every run, serial
or parallel. On one thread (a serial grid) those lists are filled in order and left unsorted, and a
prefix sum is one pass: the same lists, and less code in the stepping kernel that holds the rebuild
(a World with sphere pairs compiled in about a quarter less CPU time). A pair's spring is carried
over a rebuild by merging the sphere's old and new rows (both sorted by partner), without a search.
Pairs inside one clump and group pairs without a contact law are never listed.
"""


import numpy as np
import taichi as ti

from tdem import fieldpool
from tdem.fieldio import FieldGroup, load_pairs
from tdem.math3d import closest_point_on_triangle
from tdem.model import Model
from tdem.rooms import HostCount, in_use
from tdem.scan import ExclusiveScan, fold_max, sort_range
from tdem.topology import HASH_PRIMES, bin_facets, next_pow2
from tdem.wire_contacts import wire_contact_clients

ivec3 = ti.types.vector(3, ti.i32)


def bodies_may_touch(model: Model) -> bool:
    """Whether two spheres of different bodies of ``model`` may touch: some two bodies whose groups
    have a contact law between them, not counting the nodes of a mesh with block-wire contacts
    (never paired: a block touches the mesh through its wires, tdem.wire_contacts)."""
    group = model.body_group
    if len(wire_contact_clients(model)):
        paired = np.ones(model.body_count, bool)
        paired[np.unique(model.wire_nodes)] = False
        group = group[paired]
    groups, counts = np.unique(group, return_counts=True)
    present = dict(zip(groups.tolist(), counts.tolist()))
    return any(a in present and b in present and (a != b or present[a] >= 2) for a, b in model.contact_laws)


@ti.func
def cell_bucket(c, table_size):
    """Bucket of cell c in a hash table of ``table_size`` buckets (a power of two: a constant, or
    a value read at run time)."""
    h = (c[0] * HASH_PRIMES[0]) ^ (c[1] * HASH_PRIMES[1]) ^ (c[2] * HASH_PRIMES[2])
    return h & (table_size - 1)


@ti.data_oriented
class CellBins:
    """Items binned once into the grid's cells (tdem.topology.FacetBins: the slope's facets, or
    its convex edges as flat triangles) in fields with room for twice the buckets and entries of
    the bins they are made for, so that Models of one layout whose spheres bin them into more
    take a gone World's fields (tdem.fieldpool) or reset this one. A kernel reads the items
    entered in cell c as ``lo, hi = bucket(c)`` and, for lo <= k < hi, ``entry_item[k]`` where
    ``holds(k, c)`` (a bucket also holds the entries of other cells)."""

    def __init__(self, bins=None, floor: int = 0):
        # floor: room for the bins of that many entries at least, so that slopes of one size
        # class share a layout (tdem.rooms; the bins of n entries have next_pow2(2 n) buckets)
        n = max(len(bins.entry_facet), floor) if bins is not None else 0
        T = next_pow2(2 * max(bins.table_size, next_pow2(max(2 * n, 16)))) if bins is not None else 1
        N = next_pow2(2 * max(n, 1)) if bins is not None else 1
        self.bucket_start = fieldpool.field(ti.i32, shape=T)
        self.bucket_count = fieldpool.field(ti.i32, shape=T)
        self.entry_cell = fieldpool.vector_field(3, ti.i32, shape=N)
        self.entry_item = fieldpool.field(ti.i32, shape=N)
        self.table_size = fieldpool.field(ti.i32, shape=())  # buckets in use (a power of two)

    def misfit(self, bins, what: str) -> str | None:
        """Why ``bins`` (of ``what``) do not fit these fields (None: they do)."""
        T, N = self.bucket_start.shape[0], self.entry_item.shape[0]
        if bins.table_size > T or len(bins.entry_facet) > N:
            return (f"{what}, binned for its spheres, need {len(bins.entry_facet)} grid entries and "
                    f"this World has room for {N}")
        return None

    def layout(self, bins) -> list[tuple]:
        """(field, array) pairs that load ``bins`` (which fit: misfit) into these fields; the
        entries past theirs are never read (each bucket lists its own)."""
        T, N, n = self.bucket_start.shape[0], self.entry_item.shape[0], len(bins.entry_facet)
        return [(self.bucket_start, np.pad(bins.bucket_start, (0, T - bins.table_size))),
                (self.bucket_count, np.pad(bins.bucket_count, (0, T - bins.table_size))),
                (self.entry_cell, np.pad(bins.entry_cell, ((0, N - n), (0, 0)))),
                (self.entry_item, np.pad(bins.entry_facet, (0, N - n))),
                (self.table_size, np.array(bins.table_size, np.int32))]

    @ti.func
    def bucket(self, c):
        """The range [lo, hi) of the entries in cell c's bucket."""
        h = cell_bucket(c, self.table_size[None])
        lo = self.bucket_start[h]
        return lo, lo + self.bucket_count[h]

    @ti.func
    def holds(self, k, c) -> ti.i32:
        """Whether entry k is of cell c (not of another cell hashed to its bucket)."""
        ce = self.entry_cell[k]
        return ce[0] == c[0] and ce[1] == c[1] and ce[2] == c[2]


@ti.data_oriented
class Broadphase:
    """The grid and the lists of one World.

    neighbour_capacity: neighbours per sphere, on average over the spheres, that the pair pool
    holds (pair_capacity = S * neighbour_capacity / 2 pairs; one sphere may have many more than the
    mean); facet_capacity: facets listed per sphere."""

    # host copies of what the kernels read from fields (tdem.kernel_reuse: not traced)
    # (and the Model's sphere count: the kernels read the spheres in use from a field, tdem.rooms)
    _host_state = ("cell_size", "skin", "_binned", "_last_bins", "_n_spheres")
    n_spheres = HostCount()

    def __init__(self, model: Model, sphere_pos, sphere_body, sphere_radius, body_group,
                 facet_vertex, vertex, facet_group, law_active, cell_size: float, skin: float,
                 neighbour_capacity: int, facet_capacity: int, serial: bool = False, no_pairs=None,
                 spheres_in_use=None, sphere_room: int | None = None, facet_bin_floor: int = 0):
        # no_pairs: optional per-sphere i32 field; spheres where it is >= 0 are never paired with
        # another sphere (drapery nodes whose block contacts go through their wires)
        # A Model whose bodies cannot touch has no pair to list (one body: spheres of one clump
        # never touch; blocks of one group without a law between them, the batched runs of a
        # sweep or a diagnosis), one without facets none of those: the rebuild leaves those
        # passes out (it bins each sphere's cell only, for its facets), and the kernels compile
        # without them (World.layout_mismatch refuses a Model whose bodies may touch)
        self.no_pairs = no_pairs
        self.has_no_pairs = no_pairs is not None
        self.has_pairs = bodies_may_touch(model)
        self.has_facets = model.facet_count > 0
        self.bins_cells = self.has_pairs or self.has_no_pairs  # (the wire contacts read the cells)
        # spheres_in_use: the World's 0-d field of the spheres in use (the fields have room for
        # sphere_room, tdem.rooms); without it (a grid of its own) exactly the Model's
        self.n_spheres = model.sphere_count
        self._own_count = None  # (a grid of its own counts its spheres itself: scalar_layout)
        if spheres_in_use is None:
            spheres_in_use = fieldpool.field(ti.i32, shape=())
            self._own_count = spheres_in_use
        self.spheres_in_use = spheres_in_use
        self.serial = bool(serial)
        S = sphere_room if sphere_room is not None else max(self.n_spheres, 1)
        self.sphere_room = S
        # the cell size and the skin are fields, not constants compiled in: a World of this
        # layout runs Models whose spheres are larger or smaller (World.layout_mismatch)
        self.cell_size = float(cell_size)
        self.skin = float(skin)
        self.cell_size_field = fieldpool.field(ti.f64, shape=())  # [m]
        self.skin_field = fieldpool.field(ti.f64, shape=())  # [m]
        self.neighbour_capacity = int(neighbour_capacity)
        self.facet_capacity = int(facet_capacity)
        self.pair_capacity = max(1, min(S * (S - 1) // 2, S * self.neighbour_capacity // 2))
        self.sphere_pos, self.sphere_body, self.sphere_radius = sphere_pos, sphere_body, sphere_radius
        self.body_group, self.facet_vertex, self.vertex = body_group, facet_vertex, vertex
        self.facet_group, self.law_active = facet_group, law_active

        self.table_size = next_pow2(max(2 * S, 16))
        T, P = self.table_size, self.pair_capacity
        self.scan = ExclusiveScan(T, serial=self.serial)  # of the cells' and the spheres' counts
        self.cell_count = fieldpool.field(ti.i32, shape=T)
        self.cell_start = fieldpool.field(ti.i32, shape=T + 1)  # spheres of cell h: sorted_sphere[start[h]:start[h+1]]
        self.cell_fill = fieldpool.field(ti.i32, shape=T)
        self.sorted_sphere = fieldpool.field(ti.i32, shape=S)
        self.sphere_cell = fieldpool.vector_field(3, ti.i32, shape=S)
        self.sphere_hash = fieldpool.field(ti.i32, shape=S)
        self.reference_pos = fieldpool.vector_field(3, ti.f64, shape=S)  # positions at the last build [m]
        # pair p = (i, pair_partner[p]) with i < partner, owned by i: p in [pair_start[i], pair_start[i+1])
        self.pair_start = fieldpool.field(ti.i32, shape=S + 1)
        self.pair_partner = fieldpool.field(ti.i32, shape=P)
        self.pair_shear = fieldpool.vector_field(3, ti.f64, shape=P)  # tangential spring, force on the owner [N]
        # the pair's force on its owner at the last step [N] (World._pair_contacts writes it); a
        # rebuild carries it over with the spring, so it always matches the lists (a sample reads
        # which bodies touch from it)
        self.pair_force = fieldpool.vector_field(3, ti.f64, shape=P)
        # the pairs in which sphere j is the partner: partner_pair[partner_start[j]:partner_start[j+1]]
        self.partner_start = fieldpool.field(ti.i32, shape=S + 1)
        self.partner_pair = fieldpool.field(ti.i32, shape=P)
        self.pair_tally = fieldpool.field(ti.i32, shape=S)  # scratch: per-sphere counts and fill levels
        # the lists of the last build, while the next one takes their springs over (scratch)
        self.previous_start = fieldpool.field(ti.i32, shape=S + 1)
        self.previous_partner = fieldpool.field(ti.i32, shape=P)
        self.previous_shear = fieldpool.vector_field(3, ti.f64, shape=P)
        self.previous_force = fieldpool.vector_field(3, ti.f64, shape=P)
        self.facet_neighbour = fieldpool.field(ti.i32, shape=(S, self.facet_capacity))
        self.facet_neighbour_count = fieldpool.field(ti.i32, shape=S)
        self.max_displacement_squared = fieldpool.field(ti.f64, shape=())  # [m^2]: a square, no root per sphere
        self.overflow = fieldpool.field(ti.i32, shape=())
        # 0, read where relist's loops start: with bounds it can see (a small World's few spheres
        # and cells), LLVM unrolled the loops whole, the cells' sorts among them, into the
        # stepping kernel (the small drapery's stepping and rebuild kernels compiled in 6.2-6.7 s
        # of CPU against 7.6-7.8 s, five alternating cold runs each)
        self.loop_start = fieldpool.field(ti.i32, shape=())  # (0: scalar_layout)
        self.rebuild_count = fieldpool.field(ti.i32, shape=())
        # what stats() reads, in one launch (two Python-scope reads and a to_numpy compiled three)
        self._stats_fields = FieldGroup([self.rebuild_count, self.pair_start, self.facet_neighbour_count])

        self._binned = None
        self._last_bins = None
        _, bins = self._bins_for(model, self.cell_size, self.skin)
        self.facet_bins = CellBins(bins, facet_bin_floor)
        self.load_geometry(model, self.cell_size, self.skin)

    def _bins_for(self, model: Model, cell_size: float, skin: float):
        """(key, FacetBins) of the slope's facets for cells of ``cell_size`` and ``model``'s
        largest sphere plus ``skin`` [m]; the last ones are kept (binning is a host loop over the
        facets, tens of microseconds each: a reset checks and loads the same bins)."""
        r_max = float(model.sphere_radius.max()) if model.sphere_count else 0.0
        key = (float(cell_size), float(skin), r_max)
        if self._last_bins is None or self._last_bins[0] != key:
            self._last_bins = (key, bin_facets(model.vertices, model.facets, cell_size, r_max + skin))
        return self._last_bins

    def geometry_misfit(self, model: Model, cell_size: float, skin: float) -> str | None:
        """Why ``model``'s facets, binned for cells of ``cell_size`` [m] and its largest sphere
        plus ``skin`` [m], do not fit this grid's fields (None: they do)."""
        key, bins = self._bins_for(model, cell_size, skin)
        return None if key == self._binned else self.facet_bins.misfit(bins, "its slope facets")

    def load_geometry(self, model: Model, cell_size: float, skin: float) -> None:
        """Cells of ``cell_size`` [m], a Verlet skin of ``skin`` [m] and ``model``'s facets binned
        for them (its largest sphere plus the skin) into the fields the kernels read (the same
        slope as this grid's Model: World.layout_mismatch); the lists are to be rebuilt after
        (World.reset does)."""
        key, bins = self._bins_for(model, cell_size, skin)
        if key == self._binned:
            return
        why = self.facet_bins.misfit(bins, "its slope facets")
        if why is not None:
            raise ValueError(why)
        self.cell_size, self.skin = float(cell_size), float(skin)
        # (the scan's layout is the same every time: loaded with the rest, one kernel)
        load_pairs(self.facet_bins.layout(bins) + self.scan.layout() + self.scalar_layout()
                   + [(self.cell_size_field, np.array(self.cell_size)), (self.skin_field, np.array(self.skin))])
        self._binned = key

    def scalar_layout(self) -> list:
        """(0-d field, value) of the grid's constants, loaded with its geometry (a Python-scope
        write compiles a kernel per field): the loops' start, and the sphere count of a grid
        that counts its own."""
        own = [] if self._own_count is None else [(self._own_count, np.array(self.n_spheres))]
        return [(self.loop_start, np.array(0))] + own

    @ti.func
    def _cell_of(self, x):
        return ti.floor(x / self.cell_size_field[None], ti.i32)

    @ti.func
    def _hash(self, c, table_size: ti.template()):
        return cell_bucket(c, table_size)

    @ti.func
    def _list_partners(self, i, base, end, write: ti.template()) -> ti.i32:
        """Sphere i's partners: the higher-numbered spheres within reach (radii + skin) in the 27
        cells around it, with a law for their groups. Counts them (write 0) or writes them to
        pair_partner[base:end] (write 1; end caps the count, the pool may be full)."""
        xi = self.sphere_pos[i]
        ri = self.sphere_radius[i]
        bi = self.sphere_body[i]
        gi = self.body_group[bi]
        ci = self.sphere_cell[i]
        count = 0
        paired_i = 1
        if ti.static(self.has_no_pairs):
            if self.no_pairs[i] >= 0:
                paired_i = 0
        if paired_i == 1:
            for off in ti.grouped(ti.ndrange((-1, 2), (-1, 2), (-1, 2))):
                c = ci + off
                h = self._hash(c, self.table_size)
                for k in range(self.cell_start[h], self.cell_start[h] + self.cell_count[h]):
                    j = self.sorted_sphere[k]
                    # cheapest tests first: the index, the cell (a hashed cell may hold others),
                    # the distance, then the bodies and groups (half the candidates stop at the first)
                    if j > i:
                        cj = self.sphere_cell[j]
                        if cj[0] == c[0] and cj[1] == c[1] and cj[2] == c[2]:
                            reach = ri + self.sphere_radius[j] + self.skin_field[None]
                            if (self.sphere_pos[j] - xi).norm_sqr() < reach * reach:
                                bj = self.sphere_body[j]
                                paired = 1
                                if ti.static(self.has_no_pairs):
                                    if self.no_pairs[j] >= 0:
                                        paired = 0
                                if paired == 1 and bj != bi and self.law_active[gi, self.body_group[bj]] == 1:
                                    if ti.static(write):
                                        if base + count < end:
                                            self.pair_partner[base + count] = j
                                    count += 1
        return count

    @ti.func
    def _list_facets(self, i):
        """Sphere i's facets within reach (radius + skin) in its cell, with a law for its group."""
        xi = self.sphere_pos[i]
        ri = self.sphere_radius[i]
        gi = self.body_group[self.sphere_body[i]]
        ci = self.sphere_cell[i]
        n_facets = 0
        lo, hi = self.facet_bins.bucket(ci)
        for k in range(lo, hi):
            if self.facet_bins.holds(k, ci):
                f = self.facet_bins.entry_item[k]
                if self.law_active[gi, self.facet_group[f]] == 1:
                    a = self.vertex[self.facet_vertex[f, 0]]
                    b = self.vertex[self.facet_vertex[f, 1]]
                    c = self.vertex[self.facet_vertex[f, 2]]
                    q, region = closest_point_on_triangle(xi, a, b, c)
                    reach = ri + self.skin_field[None]
                    if (q - xi).norm_sqr() < reach * reach:
                        if n_facets < self.facet_capacity:
                            self.facet_neighbour[i, n_facets] = f
                            n_facets += 1
                        else:
                            self.overflow[None] = 1
        self.facet_neighbour_count[i] = n_facets

    @ti.func
    def relist(self):
        """Re-bin all spheres (counting sort) and rebuild the pair and facet lists, keeping the
        tangential springs and last forces of the pairs that stay listed. At a kernel's top level (World._rebuild)
        its loops run in parallel (unless serial), inside a World's many-steps loop in that
        loop's thread. Where no two bodies may touch (has_pairs) the pair passes are left out,
        and the cells too unless the wire contacts look nodes up in them (bins_cells)."""
        S = in_use(self.spheres_in_use, ti.static(self.sphere_room))
        z = self.loop_start[None]  # 0 (see __init__)
        if ti.static(self.has_pairs):
            # 1) keep the old rows: their springs are merged into the new ones (5)
            ti.loop_config(serialize=self.serial)
            for i in range(z, S + 1):
                self.previous_start[i] = self.pair_start[i]
            ti.loop_config(serialize=self.serial)
            for i in range(z, S):
                for p in range(self.pair_start[i], self.pair_start[i + 1]):
                    self.previous_partner[p] = self.pair_partner[p]
                    self.previous_shear[p] = self.pair_shear[p]
                    self.previous_force[p] = self.pair_force[p]
        if ti.static(self.bins_cells):
            # 2) bin the spheres: count per cell, prefix sum, scatter, each cell's spheres sorted
            ti.loop_config(serialize=self.serial)
            for h in range(z, self.table_size):
                self.cell_count[h] = 0
                self.cell_fill[h] = 0
            ti.loop_config(serialize=self.serial)
            for i in range(z, S):
                c = self._cell_of(self.sphere_pos[i])
                self.sphere_cell[i] = c
                h = self._hash(c, self.table_size)
                self.sphere_hash[i] = h
                ti.atomic_add(self.cell_count[h], 1)
            self.scan.run(self.cell_count, self.cell_start, self.table_size)
            ti.loop_config(serialize=self.serial)
            for i in range(z, S):
                h = self.sphere_hash[i]
                self.sorted_sphere[self.cell_start[h] + ti.atomic_add(self.cell_fill[h], 1)] = i
            if ti.static(not self.serial):  # (one thread scatters each cell's spheres in order)
                for h in range(z, self.table_size):
                    sort_range(self.sorted_sphere, self.cell_start[h], self.cell_start[h + 1])
        # 3) count each sphere's partners (and list its facets), prefix sum into rows
        ti.loop_config(serialize=self.serial)
        for i in range(z, S):
            if ti.static(self.has_pairs):
                self.pair_tally[i] = self._list_partners(i, 0, 0, False)
            if ti.static(not self.bins_cells):  # (its cell, from which its facets are listed)
                self.sphere_cell[i] = self._cell_of(self.sphere_pos[i])
            if ti.static(self.has_facets):
                self._list_facets(i)
            self.reference_pos[i] = self.sphere_pos[i]
        if ti.static(self.has_pairs):
            self._fill_pair_rows()
        self.rebuild_count[None] += 1

    @ti.func
    def _fill_pair_rows(self):
        """relist's passes 3 (the rows' prefix sum) to 6 (the partner lists)."""
        S = in_use(self.spheres_in_use, ti.static(self.sphere_room))
        z = self.loop_start[None]  # 0 (see __init__)
        P = ti.static(self.pair_capacity)
        self.scan.run(self.pair_tally, self.pair_start, S)
        ti.loop_config(serialize=self.serial)
        for i in range(z, S + 1):
            if self.pair_start[i] > P:  # the pool is full: the rows past it are cut (CapacityError)
                self.overflow[None] = 1
                self.pair_start[i] = P
        # 4) fill the rows, sorted by partner; 5) the springs of the pairs that were listed before
        ti.loop_config(serialize=self.serial)
        for i in range(z, S):
            a, b = self.pair_start[i], self.pair_start[i + 1]
            self._list_partners(i, a, b, True)
            sort_range(self.pair_partner, a, b)
            q = self.previous_start[i]
            q_end = self.previous_start[i + 1]
            for p in range(a, b):
                j = self.pair_partner[p]
                while q < q_end and self.previous_partner[q] < j:
                    q += 1
                shear = ti.Vector([0.0, 0.0, 0.0])
                force = ti.Vector([0.0, 0.0, 0.0])  # (a pair in contact is always listed again)
                if q < q_end and self.previous_partner[q] == j:
                    shear = self.previous_shear[q]
                    force = self.previous_force[q]
                self.pair_shear[p] = shear
                self.pair_force[p] = force
            self.pair_tally[i] = 0
        # 6) each sphere's partner list: count, prefix sum, fill, sorted (owner order)
        ti.loop_config(serialize=self.serial)
        for i in range(z, S):
            for p in range(self.pair_start[i], self.pair_start[i + 1]):
                ti.atomic_add(self.pair_tally[self.pair_partner[p]], 1)
        self.scan.run(self.pair_tally, self.partner_start, S)
        ti.loop_config(serialize=self.serial)
        for i in range(z, S):
            self.pair_tally[i] = 0
        ti.loop_config(serialize=self.serial)
        for i in range(z, S):
            for p in range(self.pair_start[i], self.pair_start[i + 1]):
                j = self.pair_partner[p]
                self.partner_pair[self.partner_start[j] + ti.atomic_add(self.pair_tally[j], 1)] = p
        if ti.static(not self.serial):  # (one thread fills each list in owner order)
            for j in range(z, S):
                sort_range(self.partner_pair, self.partner_start[j], self.partner_start[j + 1])

    @ti.func
    def track_displacement(self, i):
        """Fold the square of sphere i's displacement since the last build into the running maximum."""
        d = self.sphere_pos[i] - self.reference_pos[i]
        fold_max(self.max_displacement_squared, d.dot(d))

    @ti.func
    def take_rebuild_flag(self) -> ti.i32:
        """1 when some sphere has moved more than half the skin since the last build; resets."""
        flag = 0
        half_skin = 0.5 * self.skin_field[None]
        if self.max_displacement_squared[None] > half_skin * half_skin:
            flag = 1
        self.max_displacement_squared[None] = 0.0
        return flag

    def state_fields(self) -> dict:
        """The lists and the sphere-pair springs kept in them (tdem.state): what a step changes
        (the previous rows and the tallies are scratch of the rebuild)."""
        return {n: getattr(self, n) for n in (
            "cell_count", "cell_start", "cell_fill", "sorted_sphere", "sphere_cell", "sphere_hash",
            "reference_pos", "pair_start", "pair_partner", "pair_shear", "pair_force", "partner_start", "partner_pair",
            "facet_neighbour", "facet_neighbour_count", "max_displacement_squared", "overflow", "rebuild_count")}

    def pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """(owner, partner) sphere of every listed pair (numpy, in pair order)."""
        S = self.n_spheres
        start = self.pair_start.to_numpy()[:S + 1]
        owner = np.repeat(np.arange(S, dtype=np.int32), np.diff(start))
        return owner, self.pair_partner.to_numpy()[:start[-1] if S else 0]

    def stats(self) -> dict[str, float]:
        """Rebuilds so far, listed pairs, and the mean pairs and facets a sphere lists."""
        S = self.n_spheres
        rebuilds, start, facets = self._stats_fields.read()
        pairs = int(start[S]) if S else 0
        return {
            "rebuilds": int(rebuilds),
            "pairs": pairs,
            "mean_neighbours": 2.0 * pairs / S if S else 0.0,
            "mean_facets": float(np.mean(facets[:S])) if S else 0.0,
        }
