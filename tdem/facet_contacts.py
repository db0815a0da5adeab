"""Contacts between the spheres and the slope's triangular facets (Thoeni et al. 2014, sec. 2.2).

A sphere touches a facet where the facet's closest point to its centre (on the face, an edge or a
vertex) lies within its radius. Where that point is on an edge or a vertex shared by several
facets, only one of them keeps the contact, and only if the point is a local minimum of the
distance to the whole surface (FacetContacts.is_distance_minimum): one force on a ridge, a fan
vertex or a tessellated plane, and still two in a concave corner touched on both faces.

Each kept contact is keyed by its feature (face, edge or vertex, FacetContacts.feature_key) and
finds its tangential spring in the slots of the step before by that key; a contact whose feature
changed (a sphere rolling from a face over an edge onto the next face) inherits the history of
the facet contact that vanished, so the spring and its energy are not lost at facet boundaries.
The force is the contact law of the sphere's group against the facet's (tdem.laws), against a
flat wall of infinite mass (effective mass the body's, effective radius the sphere's), with the
effects that change a contact's damping or add a contact torque (tdem.effects).

The fields are the World's (tdem.world: the slope's vertices, facets, edges and their facet
lists; the per-sphere contact slots, double-buffered by step parity); this unit is their code.
"""

import taichi as ti

from tdem.laws.base import Contact, book
from tdem.math3d import REGION_EDGE0, REGION_VERTEX0, closest_point_on_triangle, vec3


@ti.data_oriented
class FacetContacts:
    """The sphere-facet contact pass of a World (its fields, read and written in place)."""

    def __init__(self, world):
        self.world = world

    @ti.func
    def region(self, x, f):
        """The closest point of facet f to x [m] and its region (face, edge or vertex, tdem.math3d)."""
        w = self.world
        a = w.vertex[w.facet_vertex[f, 0]]
        b = w.vertex[w.facet_vertex[f, 1]]
        c = w.vertex[w.facet_vertex[f, 2]]
        return closest_point_on_triangle(x, a, b, c)

    @ti.func
    def is_distance_minimum(self, x, f, region, group) -> ti.i32:
        """1 if the closest point of facet f (on an edge or vertex) is a local minimum of the distance
        to the whole surface and f is the lowest-numbered facet owning that feature.

        A point on an edge or vertex shared by several facets is the true contact only if every facet
        owning that feature (that the sphere's group has a law with) also finds it closest; otherwise
        a neighbour offers a nearer point and that neighbour's contact stands.
        """
        w = self.world
        keep = 1
        if region >= REGION_EDGE0:
            # a vertex's facets or an edge's, in one loop: the closest-point walk is inlined once
            # here (each copy is a good part of the stepping kernel's compile)
            on_vertex = region >= REGION_VERTEX0
            feature = 0
            lo, hi = 0, 0
            if on_vertex:
                feature = w.facet_vertex[f, region - REGION_VERTEX0]
                lo, hi = w.vertex_facet_start[feature], w.vertex_facet_start[feature + 1]
            else:
                feature = w.facet_edge[f, region - REGION_EDGE0]
                lo, hi = w.edge_facet_start[feature], w.edge_facet_start[feature + 1]
            for s in range(lo, hi):
                g = 0
                if on_vertex:
                    g = w.vertex_facets[s]
                else:
                    g = w.edge_facets[s]
                if g != f and w.law_active[group, w.facet_group[g]] == 1:
                    q, r2 = self.region(x, g)
                    if on_vertex:
                        if r2 < REGION_VERTEX0:
                            keep = 0
                        elif w.facet_vertex[g, r2 - REGION_VERTEX0] != feature:
                            keep = 0
                        elif g < f:
                            keep = 0
                    else:
                        if r2 < REGION_EDGE0 or r2 >= REGION_VERTEX0:
                            keep = 0
                        elif w.facet_edge[g, r2 - REGION_EDGE0] != feature:
                            keep = 0
                        elif g < f:
                            keep = 0
        return keep

    @ti.func
    def feature_key(self, f, region) -> ti.i32:
        """Negative contact key of a facet feature (face, edge or vertex); spheres use keys >= 0."""
        w = self.world
        code = f
        if region >= REGION_VERTEX0:
            code = w.facet_room + w.edge_room + w.facet_vertex[f, region - REGION_VERTEX0]
        elif region >= REGION_EDGE0:
            code = w.facet_room + w.facet_edge[f, region - REGION_EDGE0]
        return -1 - code

    @ti.func
    def add(self, i, old, new, sphere, start):
        """Sphere i's facet contacts (slots ``old`` of the step before, ``new`` of this one) added to
        the Books ``start`` (tdem.laws.base, its worst overlap ratio included). Returns the books, the
        contacts kept (the new slots filled) and the work done by the effects' contact torques [J]."""
        w = self.world
        b, xi, ri, gi = sphere.body, sphere.position, sphere.radius, sphere.group
        cb, vb, wb, mb = sphere.centre, sphere.velocity, sphere.angular_velocity, sphere.mass
        dt = w.dt_field[None]
        books = start
        effect_work = 0.0
        n_new = 0
        # three passes: find the kept features, pair them with their shear history, then apply the
        # law. The slots hold facet contacts only (sphere pairs keep their springs in their pair
        # records).
        for k in range(w.grid.facet_neighbour_count[i]):
            f_id = w.grid.facet_neighbour[i, k]
            q, region = self.region(xi, f_id)
            if (q - xi).norm() < ri:
                if self.is_distance_minimum(xi, f_id, region, gi) == 1:
                    if n_new < w.contact_capacity:
                        w.contact_key[new, i, n_new] = self.feature_key(f_id, region)
                        w.contact_facet[i, n_new] = f_id
                        w.contact_point[i, n_new] = q
                        n_new += 1
                    else:
                        w.contact_overflow[None] = 1
        # (each search stops at its match: a feature has one contact (is_distance_minimum), so a
        # key is in the old slots once. Searches that ran on were vectorised by LLVM for a few
        # slots: these passes were a fifth of a facet World's stepping kernel, and the stops take
        # about half of that away)
        claimed = ti.i64(0)
        for s in range(n_new):
            w.contact_history[i, s] = -1
            for o in range(w.contact_slots[old, i]):
                if w.contact_key[old, i, o] == w.contact_key[new, i, s]:
                    w.contact_history[i, s] = o
                    claimed |= ti.i64(1) << o
                    break
        for s in range(n_new):
            if w.contact_history[i, s] == -1:
                for o in range(w.contact_slots[old, i]):
                    if w.contact_history[i, s] == -1 and w.contact_key[old, i, o] < 0:
                        if (claimed >> o) & 1 == 0:
                            w.contact_history[i, s] = o
                            claimed |= ti.i64(1) << o
                            break
        for s in range(n_new):
            f_id = w.contact_facet[i, s]
            d = w.contact_point[i, s] - xi
            dist = d.norm()
            overlap = ri - dist
            gf = w.facet_group[f_id]
            normal = -w.facet_normal[f_id]
            if dist > 0.0:
                normal = d / dist
            cp = xi + normal * (ri - 0.5 * overlap)
            vi = vb + wb.cross(cp - cb)
            spin = normal * (0.5 * wb.dot(normal))
            ft_old = vec3(0.0, 0.0, 0.0)
            o = w.contact_history[i, s]
            if o >= 0:
                ft_old = w.contact_shear[old, i, o]
            zeta = w.laws.damping_ratio(gi, gf)
            if ti.static(len(w._damping_effects) > 0):
                for e in ti.static(w._damping_effects):
                    if e.active[b] == 1:
                        zeta = e.contact_damping(i, b, normal, vb, zeta)
            contact = Contact(overlap=overlap, normal=normal, relative_velocity=vi, spin=spin, shear=ft_old,
                              effective_mass=mb, effective_radius=ri)  # a facet is flat
            f, ft, e_el, w_f, w_d = w.laws.force(gi, gf, contact, zeta, dt)
            w.contact_shear[new, i, s] = ft
            books = book(books, f, cp - cb, e_el, w_f, w_d, overlap / ri)
            if ti.static(len(w._torque_effects) > 0):
                fn = -f.dot(normal)
                for e in ti.static(w._torque_effects):
                    if e.active[b] == 1:
                        extra = e.contact_torque(i, b, normal, fn, ri, dt)
                        books.torque += extra
                        effect_work -= extra.dot(wb) * dt
        return books, n_new, effect_work
