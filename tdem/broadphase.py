"""Broad phase: a hashed uniform grid with counting sort and Verlet lists with a skin.

Spheres are re-binned only when one has moved more than half the skin since the last build; facets are
binned once (tdem.topology.bin_facets). Every sphere keeps its own list of neighbour spheres (both
directions, so forces are gathered without atomics) and of nearby facets. The scatter and the prefix
sum run serially so that lists, and therefore force sums, come out in the same order every run.
Pairs inside one clump and group pairs without a contact law are never listed.
"""


import numpy as np
import taichi as ti

from tdem.fieldio import FieldGroup
from tdem.math3d import closest_point_on_triangle
from tdem.model import Model
from tdem.topology import HASH_PRIMES, bin_facets, next_pow2

ivec3 = ti.types.vector(3, ti.i32)


@ti.data_oriented
class Broadphase:
    def __init__(self, model: Model, sphere_pos, sphere_body, sphere_radius, body_group,
                 facet_vertex, vertex, facet_group, law_active, cell_size: float, skin: float,
                 neighbour_capacity: int, facet_capacity: int, serial: bool = False, no_pairs=None):
        # no_pairs: optional per-sphere i32 field; spheres where it is >= 0 are never paired with
        # another sphere (drapery nodes whose block contacts go through their wires)
        self.no_pairs = no_pairs
        self.has_no_pairs = no_pairs is not None
        self.n_spheres = model.sphere_count
        self.serial = bool(serial)
        S = max(self.n_spheres, 1)
        self.cell_size = float(cell_size)
        self.skin = float(skin)
        self.neighbour_capacity = int(neighbour_capacity)
        self.facet_capacity = int(facet_capacity)
        self.sphere_pos, self.sphere_body, self.sphere_radius = sphere_pos, sphere_body, sphere_radius
        self.body_group, self.facet_vertex, self.vertex = body_group, facet_vertex, vertex
        self.facet_group, self.law_active = facet_group, law_active

        self.table_size = next_pow2(max(2 * S, 16))
        T = self.table_size
        self.cell_count = ti.field(ti.i32, shape=T)
        self.cell_start = ti.field(ti.i32, shape=T)
        self.cell_fill = ti.field(ti.i32, shape=T)
        self.sorted_sphere = ti.field(ti.i32, shape=S)
        self.sphere_cell = ti.Vector.field(3, ti.i32, shape=S)
        self.sphere_hash = ti.field(ti.i32, shape=S)
        self.reference_pos = ti.Vector.field(3, ti.f64, shape=S)  # positions at the last build [m]
        self.neighbour = ti.field(ti.i32, shape=(S, self.neighbour_capacity))
        self.neighbour_count = ti.field(ti.i32, shape=S)
        # tangential spring of the pair (i, neighbour[i, k]), kept by the lower-numbered sphere and
        # carried over when the lists are rebuilt; and where i sits in its neighbour's list
        self.neighbour_shear = ti.Vector.field(3, ti.f64, shape=(S, self.neighbour_capacity))
        self.neighbour_mirror = ti.field(ti.i32, shape=(S, self.neighbour_capacity))
        self.previous_neighbour = ti.field(ti.i32, shape=(S, self.neighbour_capacity))
        self.previous_shear = ti.Vector.field(3, ti.f64, shape=(S, self.neighbour_capacity))
        self.previous_count = ti.field(ti.i32, shape=S)
        self.facet_neighbour = ti.field(ti.i32, shape=(S, self.facet_capacity))
        self.facet_neighbour_count = ti.field(ti.i32, shape=S)
        self.max_displacement = ti.field(ti.f64, shape=())
        self.overflow = ti.field(ti.i32, shape=())
        self.rebuild_count = ti.field(ti.i32, shape=())

        r_max = float(model.sphere_radius.max()) if model.sphere_count else 0.0
        bins = bin_facets(model.vertices, model.facets, self.cell_size, r_max + self.skin)
        self.facet_table_size = bins.table_size
        N = max(len(bins.entry_facet), 1)
        self.facet_bucket_start = ti.field(ti.i32, shape=bins.table_size)
        self.facet_bucket_count = ti.field(ti.i32, shape=bins.table_size)
        self.facet_entry_cell = ti.Vector.field(3, ti.i32, shape=N)
        self.facet_entry = ti.field(ti.i32, shape=N)
        fields = [self.facet_bucket_start, self.facet_bucket_count]
        arrays = [bins.bucket_start, bins.bucket_count]
        if len(bins.entry_facet):
            fields += [self.facet_entry_cell, self.facet_entry]
            arrays += [bins.entry_cell, bins.entry_facet]
        FieldGroup(fields).load(arrays)  # one kernel, not one per field

    @ti.func
    def _cell_of(self, x):
        return ti.floor(x / self.cell_size, ti.i32)

    @ti.func
    def _hash(self, c, table_size: ti.template()):
        h = (c[0] * HASH_PRIMES[0]) ^ (c[1] * HASH_PRIMES[1]) ^ (c[2] * HASH_PRIMES[2])
        return h & (table_size - 1)

    @ti.func
    def _build_lists(self, i):
        xi = self.sphere_pos[i]
        ri = self.sphere_radius[i]
        bi = self.sphere_body[i]
        gi = self.body_group[bi]
        ci = self.sphere_cell[i]
        count = 0
        for off in ti.grouped(ti.ndrange((-1, 2), (-1, 2), (-1, 2))):
            c = ci + off
            h = self._hash(c, self.table_size)
            start = self.cell_start[h]
            for k in range(start, start + self.cell_count[h]):
                j = self.sorted_sphere[k]
                cj = self.sphere_cell[j]
                if j != i and cj[0] == c[0] and cj[1] == c[1] and cj[2] == c[2]:
                    bj = self.sphere_body[j]
                    paired = 1
                    if ti.static(self.has_no_pairs):
                        if self.no_pairs[i] >= 0 or self.no_pairs[j] >= 0:
                            paired = 0
                    if paired == 1 and bj != bi and self.law_active[gi, self.body_group[bj]] == 1:
                        reach = ri + self.sphere_radius[j] + self.skin
                        if (self.sphere_pos[j] - xi).norm_sqr() < reach * reach:
                            if count < self.neighbour_capacity:
                                self.neighbour[i, count] = j
                                count += 1
                            else:
                                self.overflow[None] = 1
        self.neighbour_count[i] = count
        n_facets = 0
        h = self._hash(ci, self.facet_table_size)
        start = self.facet_bucket_start[h]
        for k in range(start, start + self.facet_bucket_count[h]):
            ce = self.facet_entry_cell[k]
            if ce[0] == ci[0] and ce[1] == ci[1] and ce[2] == ci[2]:
                f = self.facet_entry[k]
                if self.law_active[gi, self.facet_group[f]] == 1:
                    a = self.vertex[self.facet_vertex[f, 0]]
                    b = self.vertex[self.facet_vertex[f, 1]]
                    c = self.vertex[self.facet_vertex[f, 2]]
                    q, region = closest_point_on_triangle(xi, a, b, c)
                    reach = ri + self.skin
                    if (q - xi).norm_sqr() < reach * reach:
                        if n_facets < self.facet_capacity:
                            self.facet_neighbour[i, n_facets] = f
                            n_facets += 1
                        else:
                            self.overflow[None] = 1
        self.facet_neighbour_count[i] = n_facets
        self.reference_pos[i] = xi

    @ti.kernel
    def rebuild(self):
        """Re-bin all spheres (counting sort) and rebuild every sphere's Verlet lists, keeping the
        tangential springs of the pairs that stay listed (one launch; see relist)."""
        self.relist()

    @ti.func
    def relist(self):
        """What rebuild does, as a function: at a kernel's top level its loops run in parallel
        (unless serial), inside a World's many-steps loop they run in that loop's thread."""
        ti.loop_config(serialize=self.serial)
        for i in range(self.n_spheres):
            self.previous_count[i] = self.neighbour_count[i]
            for k in range(self.neighbour_count[i]):
                self.previous_neighbour[i, k] = self.neighbour[i, k]
                self.previous_shear[i, k] = self.neighbour_shear[i, k]
        for h in range(self.table_size):
            self.cell_count[h] = 0
        ti.loop_config(serialize=self.serial)
        for i in range(self.n_spheres):
            c = self._cell_of(self.sphere_pos[i])
            self.sphere_cell[i] = c
            h = self._hash(c, self.table_size)
            self.sphere_hash[i] = h
            ti.atomic_add(self.cell_count[h], 1)
        # exclusive prefix sum and the scatter run serially: Taichi has no CPU scan, and a fixed
        # order keeps the lists (and so the force sums) identical run to run
        ti.loop_config(serialize=True)
        for h in range(self.table_size):
            if h == 0:
                running = 0
                for k in range(self.table_size):
                    self.cell_start[k] = running
                    running += self.cell_count[k]
                    self.cell_fill[k] = 0
        ti.loop_config(serialize=True)
        for i in range(self.n_spheres):
            h = self.sphere_hash[i]
            self.sorted_sphere[self.cell_start[h] + self.cell_fill[h]] = i
            self.cell_fill[h] += 1
        ti.loop_config(serialize=self.serial)
        for i in range(self.n_spheres):
            self._build_lists(i)
        ti.loop_config(serialize=self.serial)
        for i in range(self.n_spheres):
            self._link_pairs(i)
        self.rebuild_count[None] += 1

    @ti.func
    def _link_pairs(self, i):
        """Mirror slots of sphere i's list, and its owned pairs' springs from the previous list."""
        for k in range(self.neighbour_count[i]):
            j = self.neighbour[i, k]
            mirror = -1
            for m in range(self.neighbour_count[j]):
                if self.neighbour[j, m] == i:
                    mirror = m
            if mirror < 0:
                self.overflow[None] = 1  # only a full list can break the symmetry
            self.neighbour_mirror[i, k] = mirror
            shear = ti.Vector([0.0, 0.0, 0.0])
            if j > i:
                for m in range(self.previous_count[i]):
                    if self.previous_neighbour[i, m] == j:
                        shear = self.previous_shear[i, m]
            self.neighbour_shear[i, k] = shear

    @ti.func
    def track_displacement(self, i):
        """Fold sphere i's displacement since the last build into the running maximum."""
        ti.atomic_max(self.max_displacement[None], (self.sphere_pos[i] - self.reference_pos[i]).norm())

    @ti.func
    def take_rebuild_flag(self) -> ti.i32:
        """1 when some sphere has moved more than half the skin since the last build; resets."""
        flag = 0
        if self.max_displacement[None] > 0.5 * self.skin:
            flag = 1
        self.max_displacement[None] = 0.0
        return flag

    def state_fields(self) -> dict:
        """The lists and the sphere-pair springs kept in them (tdem.state): what a step changes."""
        return {n: getattr(self, n) for n in (
            "cell_count", "cell_start", "cell_fill", "sorted_sphere", "sphere_cell", "sphere_hash",
            "reference_pos", "neighbour", "neighbour_count", "neighbour_shear", "neighbour_mirror",
            "previous_neighbour", "previous_shear", "previous_count", "facet_neighbour",
            "facet_neighbour_count", "max_displacement", "overflow", "rebuild_count")}

    def stats(self) -> dict[str, float]:
        S = self.n_spheres
        return {
            "rebuilds": int(self.rebuild_count[None]),
            "mean_neighbours": float(np.mean(self.neighbour_count.to_numpy()[:S])) if S else 0.0,
            "mean_facets": float(np.mean(self.facet_neighbour_count.to_numpy()[:S])) if S else 0.0,
        }
