"""Contacts between the drapery's wires and the slope's convex edges, each wire a capsule.

The mesh touches the slope at its node spheres (the facet contacts of tdem.world). A straight
wire between two nodes that both lie above the rock can still cut into it, but only across a
convex edge of the slope (a crest, a bench lip): the rock near a concave edge or under one facet
lies on one side of a plane, which a segment with both ends above it never crosses. So each
wire, a capsule of its nodes' smaller radius, touches the convex edges of the facets its node
group has a contact law with; the contact point is the closest point of the wire's interior
(0 < s < 1) to the edge's interior, and the reaction is shared by the wire's two nodes by the
lever rule ((1 - s) and s), as the block-wire contacts of tdem.wire_contacts. The force is the
contact law of the node group against the facet group (tdem.laws: normal spring and dashpot,
tangential spring capped by Coulomb friction), the tangential force kept per (wire, edge).

An edge is convex where the facets on it fold down: the far vertex of one facet lies below the
other's plane (normals point up and away from the rock, as the slope generators wind them) by
more than `fold` (1 degree) of turn. Wire ends (s = 0 or 1) are the node spheres' own contacts.

Lists: each wire keeps up to CAPACITY convex edges within reach (its radius + the Verlet skin) at
each rebuild of the grid, in edge order; a spring follows its edge from one list to the next. The
edges are binned once into the grid's cells (tdem.topology.bin_facets, each edge a flat
triangle) with a reach that covers any wire whose midpoint lies in the cell: the wire's radius,
the skin and half the longest a wire may stretch. A wire tests the edges of its midpoint's cell
only (a brute-force pass over every convex edge took 2.7 of the main job's 3.9 ms per rebuild).
"""

from __future__ import annotations

import math

import numpy as np
import taichi as ti

from tdem import fieldpool
from tdem.broadphase import CellBins
from tdem.fieldio import load_pairs
from tdem.wire_contacts import wire_half_reach
from tdem.laws.base import Contact
from tdem.math3d import vec3
from tdem.scan import fold_max
from tdem.topology import bin_facets, weld_vertices

CAPACITY = 4  # convex edges per wire


def convex_edges(vertices: np.ndarray, facets: np.ndarray, edges: np.ndarray, edge_facet_start: np.ndarray,
                 edge_facets: np.ndarray, usable: np.ndarray, fold_deg: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Convex edges of a facet mesh: (K,) edge indices and (K,) the facet whose group the contact
    law is read from (the first of its two). usable (F,) bool: facets the wires may touch."""
    tri = vertices[facets]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1), 1e-300)[:, None]
    cos_fold = math.cos(math.radians(fold_deg))
    out, owner = [], []
    for e in range(len(edges)):
        on = edge_facets[edge_facet_start[e]:edge_facet_start[e + 1]]
        if len(on) != 2 or not (usable[on[0]] or usable[on[1]]):
            continue
        a, b = on
        if normal[a] @ normal[b] > cos_fold:
            continue  # (nearly) flat
        far = [v for v in facets[b] if v not in edges[e]][0]
        if (vertices[far] - vertices[edges[e][0]]) @ normal[a] < 0.0:  # folds down: convex
            out.append(e)
            owner.append(a if usable[a] else b)
    return np.array(out, dtype=np.int32), np.array(owner, dtype=np.int32)


@ti.func
def _segment_segment(p, u, q, v):
    """Parameters (s, t) in [0, 1] of the closest points p + s u and q + t v of two segments."""
    r = p - q
    a = u.dot(u)
    e = v.dot(v)
    f = v.dot(r)
    c = u.dot(r)
    b = u.dot(v)
    denom = a * e - b * b
    s = 0.0
    if denom > 1e-14 * a * e:
        s = ti.min(ti.max((b * f - c * e) / denom, 0.0), 1.0)
    t = (b * s + f) / e
    if t < 0.0:
        t = 0.0
        s = ti.min(ti.max(-c / a, 0.0), 1.0)
    elif t > 1.0:
        t = 1.0
        s = ti.min(ti.max((b - c) / a, 0.0), 1.0)
    return s, t


@ti.data_oriented
class WireSlopeContacts:
    """Wire-capsule ↔ convex slope edge contacts of a World (see the module docstring)."""

    def __init__(self, world):
        m = world.model
        self.world = world
        W = m.wire_count
        nodes = np.unique(m.wire_nodes) if W else np.zeros(0, np.int64)
        edges, owner = np.zeros(0, np.int32), np.zeros(0, np.int32)
        if W and m.facet_count:
            node_groups = np.unique(m.body_group[nodes])
            usable = np.array([any(m.law(int(g), int(fg)) is not None for g in node_groups)
                               for fg in m.facet_group]) if m.facet_count else np.zeros(0, bool)
            topo = world.topology
            edges, owner = convex_edges(m.vertices, weld_vertices(m.vertices, m.facets), topo.edges,
                                        topo.edge_facet_start, topo.edge_facets, usable)
        self.count = int(len(edges))
        self.active = W > 0 and self.count > 0
        n, E, K = max(W, 1), max(self.count, 1), CAPACITY
        self.edge_a = fieldpool.vector_field(3, ti.f64, shape=E)
        self.edge_b = fieldpool.vector_field(3, ti.f64, shape=E)
        self.edge_group = fieldpool.field(ti.i32, shape=E)
        self.wire_radius = fieldpool.field(ti.f64, shape=n)
        self.candidate = fieldpool.field(ti.i32, shape=(n, K))  # edge index, -1: empty slot
        self.shear = fieldpool.vector_field(3, ti.f64, shape=(n, K))  # tangential spring force [N]
        self.force = fieldpool.vector_field(3, ti.f64, shape=(n, K))  # on the wire [N]
        self.lever = fieldpool.field(ti.f64, shape=(n, K))  # s: the share of the wire's second node
        self.elastic = fieldpool.field(ti.f64, shape=n)  # [J] now
        self.friction_work = fieldpool.field(ti.f64, shape=n)  # [J] accumulated
        self.damping_work = fieldpool.field(ti.f64, shape=n)  # [J] accumulated
        self.overflow = fieldpool.field(ti.i32, shape=())
        layout = []  # (field, array): loaded in one kernel, not a from_numpy each
        self._ends = np.zeros((0, 2, 3))
        self._binned = None
        bins = None
        if self.active:
            ends = world.topology.edges[edges]
            self._ends = np.stack([m.vertices[ends[:, 0]], m.vertices[ends[:, 1]]], axis=1)  # (K, 2, 3)
            layout = [(self.edge_a, self._ends[:, 0]), (self.edge_b, self._ends[:, 1]),
                      (self.edge_group, m.facet_group[owner].astype(np.int32))]
            bins = self._bin_edges(m, world.grid.cell_size, world.grid.skin)
        self.edge_bins = CellBins(bins)
        if self.active:  # (else no kernel reads the fields: they stay as allocated, zero)
            layout.append((self.candidate, np.full(self.candidate.shape, -1, np.int32)))
            load_pairs(layout + self.geometry_layout(m, bins))

    # host copies of what the kernels read from fields (tdem.kernel_reuse: not traced)
    _host_state = ("_binned",)

    def _bin_edges(self, m, cell_size: float, skin: float):
        """The convex edges binned into cells of ``cell_size`` [m], each entered in every cell
        within the reach of a wire of Model m whose midpoint lies there (its radius, ``skin``
        and half the longest a wire may stretch; tdem.topology.FacetBins, an edge as a flat
        triangle)."""
        first = m.body_sphere_start[m.wire_nodes]
        reach = float(m.sphere_radius[first].min(axis=1).max()) + skin + wire_half_reach(m)
        K = len(self._ends)
        corners = np.stack([self._ends[:, 0], self._ends[:, 1], self._ends[:, 1]], axis=1).reshape(-1, 3)
        return bin_facets(corners, np.arange(3 * K, dtype=np.int64).reshape(K, 3), cell_size, reach)

    @staticmethod
    def _edge_key(m, cell_size: float, skin: float) -> tuple:
        """What the edges' bins depend on besides the slope: the cell, the skin, the largest
        wire radius and half the longest wire."""
        first = m.body_sphere_start[m.wire_nodes]
        return (float(cell_size), float(skin), float(m.sphere_radius[first].min(axis=1).max()),
                wire_half_reach(m))

    def misfit(self, m, cell_size: float, skin: float) -> str | None:
        """Why Model m's edge bins for cells of ``cell_size`` and ``skin`` [m] do not fit this
        World's fields (None: they do)."""
        if not self.active or self._edge_key(m, cell_size, skin) == self._binned:
            return None
        return self.edge_bins.misfit(self._bin_edges(m, cell_size, skin), "its convex slope edges")

    def geometry_layout(self, m, bins=None) -> list[tuple]:
        """(field, array) pairs of the wires' capsule radii and of the edges' bins for Model m
        (this World's layout, its grid loaded for m: World._load_model loads them)."""
        if not self.active:
            return []
        first = m.body_sphere_start[m.wire_nodes]
        layout = [(self.wire_radius, m.sphere_radius[first].min(axis=1))]
        grid = self.world.grid
        key = self._edge_key(m, grid.cell_size, grid.skin)
        if key == self._binned:
            return layout
        if bins is None:
            bins = self._bin_edges(m, grid.cell_size, grid.skin)
        why = self.edge_bins.misfit(bins, "its convex slope edges")
        if why is not None:
            raise ValueError(why)
        self._binned = key
        return layout + self.edge_bins.layout(bins)

    @ti.func
    def relist(self):
        """Relist each wire's convex edges within reach; springs follow their edges (World._relist)."""
        wd = self.world
        wires = wd.wires
        ti.loop_config(serialize=wd.serial)
        for w in range(wd.W):
            old_edge = ti.Vector([-1] * CAPACITY)
            old_shear = ti.Matrix.zero(ti.f64, CAPACITY, 3)
            for k in ti.static(range(CAPACITY)):
                old_edge[k] = self.candidate[w, k]
                for q in ti.static(range(3)):
                    old_shear[k, q] = self.shear[w, k][q]
                self.candidate[w, k] = -1
                self.shear[w, k] = vec3(0.0, 0.0, 0.0)
                self.force[w, k] = vec3(0.0, 0.0, 0.0)
            if wires.broken[w] == 0:
                p = wd.body_pos[wires.node[w, 0]]
                u = wd.body_pos[wires.node[w, 1]] - p
                reach = self.wire_radius[w] + wd.grid.skin_field[None]
                # the edges within reach, in edge order (the slots' order, and so the sums over
                # them, as a pass over every edge had them), from the midpoint's cell
                found = ti.Vector([-1] * CAPACITY)
                count = 0
                c = wd.grid._cell_of(p + 0.5 * u)
                lo, hi = self.edge_bins.bucket(c)
                for k in range(lo, hi):
                    if self.edge_bins.holds(k, c):
                        e = self.edge_bins.entry_item[k]
                        q = self.edge_a[e]
                        s, t = _segment_segment(p, u, q, self.edge_b[e] - q)
                        gap = (p + s * u) - (q + t * (self.edge_b[e] - q))
                        if gap.norm_sqr() < reach * reach:
                            if count < CAPACITY:
                                # insert e in order: the larger ones found move up a slot
                                slot = count
                                for j in ti.static(range(CAPACITY - 1, 0, -1)):
                                    if j <= count and found[j - 1] > e:
                                        found[j] = found[j - 1]
                                        slot = j - 1
                                found[slot] = e
                                count += 1
                            else:
                                self.overflow[None] = 1
                for slot in ti.static(range(CAPACITY)):
                    e = found[slot]
                    if e >= 0:
                        self.candidate[w, slot] = e
                        for k in ti.static(range(CAPACITY)):
                            if old_edge[k] == e:
                                self.shear[w, slot] = vec3(old_shear[k, 0], old_shear[k, 1], old_shear[k, 2])

    @ti.func
    def contacts(self, w):
        """Edge contacts of wire w for this step: stores each force (on the wire) and lever."""
        wd = self.world
        wires = wd.wires
        elastic = 0.0
        if self.candidate[w, 0] >= 0:  # (slots fill from the first: most wires list no edge)
            na = wires.node[w, 0]
            nb = wires.node[w, 1]
            gn = wd.body_group[na]
            dt = wd.dt_field[None]
            for k in ti.static(range(CAPACITY)):
                e = self.candidate[w, k]
                if e >= 0:  # an empty slot keeps the zeros relist gave it
                    f_k = vec3(0.0, 0.0, 0.0)
                    ft = vec3(0.0, 0.0, 0.0)
                    s = 0.0
                    if wires.broken[w] == 0:
                        p = wd.body_pos[na]
                        u = wd.body_pos[nb] - p
                        q = self.edge_a[e]
                        v = self.edge_b[e] - q
                        s, t = _segment_segment(p, u, q, v)
                        d = (q + t * v) - (p + s * u)  # from the wire to the edge
                        dist = d.norm()
                        overlap = self.wire_radius[w] - dist
                        if overlap > 0.0 and dist > 0.0 and s > 0.0 and s < 1.0 and t > 0.0 and t < 1.0:
                            normal = d / dist
                            vel = (1.0 - s) * wd.body_vel[na] + s * wd.body_vel[nb]
                            m_eff = (1.0 - s) * wd.body_mass[na] + s * wd.body_mass[nb]
                            gf = self.edge_group[e]
                            # the wire against the edge as a sphere of its radius against a facet
                            contact = Contact(overlap=overlap, normal=normal, relative_velocity=vel,
                                              spin=vec3(0.0, 0.0, 0.0), shear=self.shear[w, k],
                                              effective_mass=m_eff, effective_radius=self.wire_radius[w])
                            f, ft_new, e_el, w_f, w_d = wd.laws.force(gn, gf, contact, wd.laws.damping_ratio(gn, gf),
                                                                      dt)
                            f_k = f
                            ft = ft_new
                            elastic += e_el
                            self.friction_work[w] += w_f
                            self.damping_work[w] += w_d
                            fold_max(wd.max_overlap_ratio, overlap / self.wire_radius[w])
                    self.force[w, k] = f_k
                    self.shear[w, k] = ft
                    self.lever[w, k] = s
        self.elastic[w] = elastic

    @ti.func
    def share(self, s, w, f):
        """``f`` [N] plus the share of the node of entry s in the node lists (node_wire[s] is w)
        in wire w's edge contacts this step: World._node_loads goes through the node's wires."""
        if self.candidate[w, 0] >= 0:  # (slots fill from the first: most wires list no edge)
            first = self.world.wires.node_wire_sign[s] > 0.0
            for k in ti.static(range(CAPACITY)):
                if self.candidate[w, k] >= 0:  # an empty slot's force is zero: adding it changes no bit
                    lever = self.lever[w, k]
                    part = lever
                    if first:
                        part = 1.0 - lever
                    f += part * self.force[w, k]
        return f

    # ------------------------------------------------------------------ host side
    def state(self) -> dict[str, np.ndarray]:
        """Lists and springs (saved with an installed drapery)."""
        return {"edge_candidate": self.candidate.to_numpy(), "edge_shear": self.shear.to_numpy()}

    def load_state(self, data) -> None:
        """Put back what state gave; the forces and levers zeroed, as relist leaves them (a slot
        that lists no edge is never written by a step: contacts)."""
        shape = self.force.shape
        load_pairs([(self.candidate, np.asarray(data["edge_candidate"], np.int32)),
                    (self.shear, np.asarray(data["edge_shear"], np.float64)),
                    (self.force, np.zeros(shape + (3,))), (self.lever, np.zeros(shape))])  # one launch

    def state_fields(self) -> dict:
        """Wire-edge contacts (tdem.state): candidate lists, springs, forces and energy books."""
        if not self.active:
            return {}
        return {n: getattr(self, n) for n in ("candidate", "shear", "force", "lever", "elastic",
                                              "friction_work", "damping_work", "overflow")}

    def energy(self) -> tuple[float, float, float]:
        """(elastic now, friction work, damping work) [J] of the edge contacts."""
        W = self.world.W
        return (float(self.elastic.to_numpy()[:W].sum()), float(self.friction_work.to_numpy()[:W].sum()),
                float(self.damping_work.to_numpy()[:W].sum()))
