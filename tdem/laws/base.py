"""Contact law units on Taichi fields, and the set of them a World holds.

A :class:`LawUnit` holds its coefficients per pair of groups, (G, G) Taichi fields named as in
its Model dataclass's ``coefficients()`` (tdem.laws.params), and implements

``force(self, ga, gb, contact, zeta, dt) -> (force, shear, elastic, friction_work, damping_work)``
    the force [N] on the body whose geometry and motion relative to its partner are ``contact``
    (a :data:`Contact`), the tangential force to keep for the next step [N], the energy stored in
    the contact now [J] and the work dissipated this step by friction and by the dashpot [J];
    ``zeta`` is the dashpot's damping ratio for this contact (the law's own, or as an effect
    changed it, see tdem.effects.velocity_restitution).

Every law shipped keeps the same history per contact: the tangential force F_t (3,) [N], carried
into the current tangent plane each step (``history`` below); the World stores it in its contact
slots. :class:`ContactLaws` is what the World holds: the units of the laws its Model uses and which
unit serves each pair of groups; a call site calls ``laws.force``, which compiles a branch per law
present (``ti.static``), so a World with only the linear law compiles only the linear law.
"""

from __future__ import annotations

import numpy as np
import taichi as ti

from tdem import fieldpool
from tdem.math3d import vec3

Contact = ti.types.struct(
    overlap=ti.f64,  # u_n > 0 [m]
    normal=vec3,  # unit vector from this body to the partner
    relative_velocity=vec3,  # of this body's contact point relative to the partner's [m/s]
    spin=vec3,  # mean angular velocity of the pair projected on the normal [rad/s]
    shear=vec3,  # the stored tangential force F_t of the last step [N]
    effective_mass=ti.f64,  # m* [kg]
    effective_radius=ti.f64,  # R* = r1 r2 / (r1 + r2), or r against a flat facet [m]
)
"""A contact as a law sees it (the same for sphere pairs, slope facets and wires)."""

Books = ti.types.struct(
    force=vec3,  # on the sphere [N]
    torque=vec3,  # about its body's centre of mass [N m]
    elastic=ti.f64,  # stored in its contacts now [J]
    friction_work=ti.f64,  # this step [J]
    damping_work=ti.f64,  # this step [J]
    worst=ti.f64,  # largest overlap / radius [-]
)
"""What a sphere's contacts of one kind add up to in a step (each call site keeps one)."""


@ti.func
def no_books():
    return Books(force=vec3(0.0, 0.0, 0.0), torque=vec3(0.0, 0.0, 0.0), elastic=0.0, friction_work=0.0,
                 damping_work=0.0, worst=0.0)


@ti.func
def book(books, force, lever, elastic, friction_work, damping_work, overlap_ratio):
    """books with one contact's force [N] acting at `lever` [m] from the body's centre, its energy
    terms [J] and its overlap over the smaller radius added."""
    books.force += force
    books.torque += lever.cross(force)
    books.elastic += elastic
    books.friction_work += friction_work
    books.damping_work += damping_work
    books.worst = ti.max(books.worst, overlap_ratio)
    return books


@ti.func
def carried_shear(shear_force_old, normal, spin_about_normal, dt):
    """The stored tangential force [N] carried into the current tangent plane (keeping its
    magnitude), then rotated with the pair's twist about the normal."""
    ft = shear_force_old
    old_mag2 = ft.dot(ft)
    if old_mag2 > 0.0:  # a new contact has none (square roots and divisions dominate a contact's cost)
        inv_old = 1.0 / old_mag2  # from the stored force alone: done while the geometry is computed
        along = ft.dot(normal)
        ft = ft - normal * along
        # |F_t|^2 falls by the part along the new normal, a fraction e = along^2 / |F_old|^2 (the
        # normal's turn in a step squared, ~1e-8): sqrt(1 / (1 - e)) = 1 + e/2 + 3e^2/8 to round-off
        # below e = 1e-6 (the next term 5e^3/16), with no division or root after the geometry
        e = along * along * inv_old
        if e < 1.0e-6:
            ft = ft * (1.0 + e * (0.5 + 0.375 * e))
        else:
            new_mag2 = ft.dot(ft)
            if new_mag2 > 0.0:
                ft = ft * ti.sqrt(old_mag2 / new_mag2)
    return ft + spin_about_normal.cross(ft) * dt


@ti.func
def coulomb_slider(ft, sliding_velocity, tangential_stiffness, cap, dt):
    """The incremental tangential spring dF_t = -k_t v_s dt [N] behind a Coulomb slider with cap
    [N]; returns (F_t, work of the slider this step [J])."""
    friction_work = 0.0
    # (squared magnitudes are compared first: a sticking contact takes no square root)
    # 1) the cap fell below the stored force (the normal force dropped): the spring relaxes through
    #    the slider, which takes the released energy (|F_old|^2 - F_cap^2) / 2 k_t.
    mag2 = ft.dot(ft)
    if mag2 > cap * cap:
        mag = ti.sqrt(mag2)
        if tangential_stiffness > 0.0:
            friction_work += 0.5 * (mag2 - cap * cap) / tangential_stiffness
        ft = ft * (cap / mag)
    # 2) load the spring by this step's sliding; beyond the cap the slider slips by
    #    (|F_trial| - F_cap) / k_t at force F_cap.
    ft = ft - tangential_stiffness * sliding_velocity * dt
    mag2 = ft.dot(ft)
    if mag2 > cap * cap:
        mag = ti.sqrt(mag2)
        if tangential_stiffness > 0.0:
            friction_work += (mag - cap) * cap / tangential_stiffness
        ft = ft * (cap / mag)
    return ft, friction_work


@ti.func
def dashpot_work(dashpot_force, approach_speed, normal_force, effective_mass, dt):
    """Work of the normal dashpot force [N] this step [J]. It acts while the bodies move from the
    last half step's velocity to the next one (leapfrog): its work is F (v_prev + v_next) / 2 dt,
    v_next estimated from this contact's own normal force on the effective mass; with v_prev alone
    the work of an impact came out a few percent (~ dt / contact time) too large and the energy
    total stepped up."""
    approach_next = approach_speed
    if effective_mass > 0.0:
        approach_next -= normal_force / effective_mass * dt
    return dashpot_force * 0.5 * (approach_speed + approach_next) * dt


@ti.func
def tangential_and_books(normal, normal_force, dashpot_force, spring_energy, ft, relative_velocity,
                         approach_speed, tangential_stiffness, friction_coefficient, effective_mass, dt,
                         pull_friction):
    """What every law does once it has its normal force [N]: the carried tangential force `ft` [N]
    loaded by this step's sliding behind the Coulomb cap mu max(F_n, 0) (pull_friction 1: mu |F_n|,
    friction also while the dashpot pulls, as YADE's FrictViscoPM), the stored energy (the normal
    spring's `spring_energy` [J] plus |F_t|^2 / 2 k_t) and the dashpot's work. Returns
    (force [N], F_t [N], elastic energy [J], slider work [J], dashpot work [J])."""
    sliding_velocity = relative_velocity - normal * approach_speed
    pressing = ti.max(normal_force, 0.0)
    if pull_friction > 0.0:
        pressing = ti.abs(normal_force)
    ft, friction_work = coulomb_slider(ft, sliding_velocity, tangential_stiffness,
                                       friction_coefficient * pressing, dt)
    elastic = spring_energy
    if tangential_stiffness > 0.0:
        elastic += 0.5 * ft.dot(ft) / tangential_stiffness
    work = dashpot_work(dashpot_force, approach_speed, normal_force, effective_mass, dt)
    return -normal * normal_force + ft, ft, elastic, friction_work, work


@ti.data_oriented
class LawUnit:
    """Base of the law units: coefficient fields per pair of groups, loaded from the Model. Every
    law has a viscous normal dashpot set from a damping ratio ``zeta`` (a coefficient of each),
    which contact_damping effects change per contact."""

    name: str = ""
    coefficients: tuple[str, ...] = ()
    history = "the tangential force F_t (3,) [N], carried into the tangent plane every step"

    def __init__(self, group_count: int):
        G = max(group_count, 1)
        self.G = G
        for c in self.coefficients:
            setattr(self, c, fieldpool.field(ti.f64, shape=(G, G)))

    def coefficient_arrays(self, model) -> list[tuple]:
        """(field, array) of each coefficient: the Model's pairs that use this law (others 0)."""
        arrays = {c: np.zeros((self.G, self.G)) for c in self.coefficients}
        for (a, b), law in model.contact_laws.items():
            if law.name == self.name:
                for c, v in law.coefficients().items():
                    arrays[c][a, b] = arrays[c][b, a] = v
        return [(getattr(self, c), arrays[c]) for c in self.coefficients]

    @ti.func
    def damping_ratio(self, ga, gb) -> ti.f64:
        return self.zeta[ga, gb]


def _unit_classes() -> dict[str, type]:
    from .hertz_mindlin import HertzMindlin
    from .linear import Linear

    return {"linear": Linear, "hertz_mindlin": HertzMindlin}


def law_names(model) -> list[str]:
    """The laws a Model uses, in a fixed order (that of tdem.laws.params.LAWS)."""
    from .params import LAWS

    used = {law.name for law in model.contact_laws.values()}
    return [n for n in LAWS if n in used]


@ti.data_oriented
class ContactLaws:
    """The law units of a World: one per law its Model uses, and per pair of groups whether it
    has a law (``active``) and which unit serves it (``kind``, an index into ``units``). The
    fields are filled by :meth:`load` (not here, so that a World allocates its fields together:
    every field made after a kernel ran costs Taichi another SNode tree, of which a process has
    a limited number)."""

    def __init__(self, model, group_room: int | None = None):
        # group_room: groups the fields have room for (tdem.rooms; default the Model's)
        G = group_room if group_room is not None else max(model.group_count, 1)
        self.G = G
        classes = _unit_classes()
        self.names = law_names(model)
        self.units = [classes[n](G) for n in self.names]
        self.active = fieldpool.field(ti.i32, shape=(G, G))
        self.kind = fieldpool.field(ti.i32, shape=(G, G))

    def field_arrays(self, model) -> list[tuple]:
        """(field, array) pairs that load the coefficients of `model` (which must use the same
        laws); the World loads them with its other per-group fields in one kernel."""
        if law_names(model) != self.names:
            raise ValueError(f"this World's contact laws are {self.names}, the Model's "
                             f"{law_names(model)}")
        active = np.zeros((self.G, self.G), np.int32)
        kind = np.zeros((self.G, self.G), np.int32)
        for (a, b), law in model.contact_laws.items():
            active[a, b] = active[b, a] = 1
            kind[a, b] = kind[b, a] = self.names.index(law.name)
        pairs = [(self.active, active), (self.kind, kind)]
        for u in self.units:
            pairs += u.coefficient_arrays(model)
        return pairs

    @ti.func
    def damping_ratio(self, ga, gb) -> ti.f64:
        """zeta of the dashpot of the pair's law."""
        zeta = 0.0
        if ti.static(len(self.units) == 1):
            zeta = self.units[0].damping_ratio(ga, gb)
        else:
            for k in ti.static(range(len(self.units))):
                if self.kind[ga, gb] == k:
                    zeta = self.units[k].damping_ratio(ga, gb)
        return zeta

    @ti.func
    def force(self, ga, gb, contact, zeta, dt):
        """The pair's law applied to `contact` (see LawUnit.force)."""
        f = vec3(0.0, 0.0, 0.0)
        shear = vec3(0.0, 0.0, 0.0)
        elastic = 0.0
        friction_work = 0.0
        damping_work = 0.0
        if ti.static(len(self.units) == 1):
            f, shear, elastic, friction_work, damping_work = self.units[0].force(ga, gb, contact, zeta, dt)
        else:
            for k in ti.static(range(len(self.units))):
                if self.kind[ga, gb] == k:
                    f, shear, elastic, friction_work, damping_work = self.units[k].force(
                        ga, gb, contact, zeta, dt)
        return f, shear, elastic, friction_work, damping_work
