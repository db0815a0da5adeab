"""Contacts between spheres (Thoeni et al. 2014, sec. 2.2): each listed pair computed once.

The broad phase (tdem.broadphase) lists each sphere pair within reach once, in the row of its
lower-numbered sphere, the owner. The owner computes the pair's force (the contact law of the two
bodies' groups, tdem.laws, with the reduced mass of the two bodies, or the free body's mass
against a fixed one) and keeps its tangential spring in the pair record. The partner gets the
opposite force without atomics, so a run gives the same numbers every time: in a parallel World
it gathers the records of its pairs in owner order (PairContacts.gathered); on one thread, where
the spheres come in index order, each owner adds the force and its torque about the partner's
body centre to the partner's sums, which the partner reads later in the same loop: the same terms
in the same order, so the same bits.

The fields are the World's (tdem.world) and the broad phase's; this unit is their code.
"""

import taichi as ti

from tdem.laws.base import Contact, book, no_books
from tdem.math3d import vec3
from tdem.scan import fold_max


@ti.data_oriented
class PairContacts:
    """The sphere-pair contact pass of a World (its fields, read and written in place)."""

    def __init__(self, world):
        self.world = world

    @ti.func
    def owned(self, i, sphere):
        """The pairs sphere i owns (tdem.broadphase: i is the lower-numbered sphere): each pair's
        force computed once, its spring kept in the pair record and its force and contact point
        stored there for the partner (gathered, no atomics), or added to the partner's
        sums (one thread). Returns the Books of their sum on sphere i (its pair count and worst
        overlap stored)."""
        w = self.world
        b, xi, ri, gi = sphere.body, sphere.position, sphere.radius, sphere.group
        cb, vb, wb, mb = sphere.centre, sphere.velocity, sphere.angular_velocity, sphere.mass
        dt = w.dt_field[None]
        books = no_books()
        pairs = 0
        grid = w.grid
        if ti.static(grid.has_pairs):  # (bodies that cannot touch list none: no loop, no law)
            for p in range(grid.pair_start[i], grid.pair_start[i + 1]):
                j = grid.pair_partner[p]
                d = w.sphere_pos[j] - xi
                d2 = d.dot(d)
                rj = w.sphere_radius[j]
                reach = ri + rj
                dist = 0.0
                overlap = 0.0
                if d2 < reach * reach:  # a listed pair apart (a third of them in a pile) takes no root
                    dist = ti.sqrt(d2)
                    overlap = reach - dist
                pair_force = vec3(0.0, 0.0, 0.0)
                shear = vec3(0.0, 0.0, 0.0)
                cp = xi
                if overlap > 0.0 and dist > 0.0:
                    bj = w.sphere_body[j]
                    gj = w.body_group[bj]
                    normal = d * (1.0 / dist)  # one division, not three
                    cp = xi + normal * (ri - 0.5 * overlap)
                    vi = vb + wb.cross(cp - cb)
                    vj = w.body_vel[bj] + w.body_angvel[bj].cross(cp - w.body_pos[bj])
                    mj = w.body_mass[bj]
                    m_eff = mb * mj / (mb + mj)
                    if w.body_fixed[bj] == 1:
                        m_eff = mb
                    elif w.body_fixed[b] == 1:
                        m_eff = mj
                    spin = normal * (0.5 * (wb + w.body_angvel[bj]).dot(normal))
                    contact = Contact(overlap=overlap, normal=normal, relative_velocity=vi - vj, spin=spin,
                                      shear=grid.pair_shear[p], effective_mass=m_eff,
                                      effective_radius=ri * rj / (ri + rj))
                    f, ft, e_el, w_f, w_d = w.laws.force(gi, gj, contact, w.laws.damping_ratio(gi, gj), dt)
                    pair_force = f
                    shear = ft
                    books = book(books, f, cp - cb, e_el, w_f, w_d, overlap / ti.min(ri, rj))
                    pairs += 1
                    if ti.static(w.partner_sums):
                        # the partner's gather in advance: its owners come in owner order, as its
                        # list has them, and it has not read them yet (it comes later in the loop)
                        w.partner_force[j] += -f
                        w.partner_torque[j] += (cp - w.body_pos[bj]).cross(-f)
                grid.pair_shear[p] = shear
                w.pair_force[p] = pair_force
                if ti.static(not w.partner_sums):
                    w.pair_point[p] = cp
        w.pair_contact_count[i] = pairs
        fold_max(w.max_overlap_ratio, books.worst)
        return books


    @ti.func
    def gathered(self, i, cb):
        """The force [N] and torque about its body's centre cb [N m] on sphere i of the pairs in
        which it is the partner (computed by their owners, the lower-numbered spheres), in owner
        order. A serial World's owners summed them already, in the same order, from +0 (pairs
        not touching add a zero force and a zero torque in a parallel World: a sum that starts at
        +0 is unchanged by adding a zero of either sign, so skipping them changes no bit)."""
        w = self.world
        force = vec3(0.0, 0.0, 0.0)
        torque = vec3(0.0, 0.0, 0.0)
        if ti.static(w.partner_sums):
            force = w.partner_force[i]
            torque = w.partner_torque[i]
            w.partner_force[i] = vec3(0.0, 0.0, 0.0)
            w.partner_torque[i] = vec3(0.0, 0.0, 0.0)
        elif ti.static(w.grid.has_pairs):
            grid = w.grid
            for r in range(grid.partner_start[i], grid.partner_start[i + 1]):
                p = grid.partner_pair[r]
                f = -w.pair_force[p]
                force += f
                torque += (w.pair_point[p] - cb).cross(f)
        return force, torque

