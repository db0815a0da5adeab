"""The contact law of Thoeni et al. (2014), eq. 1–3, with a viscous normal dashpot.

F_n = k_n u_n + c_n v_n while the bodies overlap (u_n > 0; the spring never pulls), with
c_n = 2 zeta sqrt(m_eff k_n); the dashpot force is not clipped, so the coefficient of restitution of
a contact is exactly e = exp(-zeta pi / sqrt(1 - zeta^2)). The tangential force is an incremental
spring, dF_t = -k_t du_t, kept per contact, carried into the current tangent plane every step and capped
by Coulomb, |F_t| <= mu max(F_n, 0), or mu |F_n| where the pair's law says friction_while_pulling
(YADE's FrictViscoPM: friction goes on while the dashpot pulls). Energies are returned so the run
can show its balance.
"""

import taichi as ti

from tdem.laws.base import LawUnit, carried_shear, tangential_and_books
from tdem.math3d import vec3


@ti.func
def linear_contact(overlap: ti.f64, normal: vec3, relative_velocity: vec3, spin_about_normal: vec3,
                   shear_force_old: vec3, normal_stiffness: ti.f64, tangential_stiffness: ti.f64,
                   friction_coefficient: ti.f64, damping_ratio: ti.f64, effective_mass: ti.f64,
                   dt: ti.f64, pull_friction: ti.f64):
    """Force on the body whose velocity relative to its partner is `relative_velocity` [m/s].

    normal: unit vector from this body to the partner; overlap u_n [m] > 0;
    relative_velocity: leapfrog half-step value, whose dt-multiple is exactly the last relative
    displacement. (Extrapolating it to the current time for the dashpot was tried: it sharpens
    the restitution at coarse steps but makes the stiff rocking modes of a resting clump chatter
    and over-brake a sliding block, so the dashpot uses it too, as YADE does.)
    spin_about_normal: mean angular velocity of the pair projected on the normal [rad/s], which
    twists the stored shear force with the contact; shear_force_old: stored F_t [N];
    pull_friction: 1 to cap F_t by mu |F_n| also while the normal force pulls, 0 by mu max(F_n, 0).
    Returns (force [N], shear_force_new [N], elastic energy [J], friction work this step [J],
    dashpot work this step [J]).
    """
    approach_speed = relative_velocity.dot(normal)  # > 0 while closing
    root_mk = ti.sqrt(effective_mass * normal_stiffness)
    dashpot = 2.0 * damping_ratio * root_mk
    # In the steps a contact begins and ends, the bodies overlap for only part of the step: the
    # dashpot speed is capped by the overlap rate |overlap/dt| there, so the damping impulse grows
    # and fades with the part of the step spent in contact instead of jumping to c v as the overlap
    # appears or vanishes (which moved the rebound by several percent when an impact moved by a
    # fraction of a step at coarse steps, and made fits against measurements sawtooths). Capped
    # so, the dashpot acts over one step less than the contact lasts, T_c - dt: its coefficient is
    # raised by T_c / (T_c - dt) to keep the restitution (T_c: the contact time of this law).
    damped_speed = approach_speed
    if ti.abs(approach_speed) * dt > overlap:  # (compared so: no division on the common path)
        damped_speed = ti.math.sign(approach_speed) * (overlap / dt)
    if damping_ratio > 0.0 and damping_ratio < 1.0:
        # T_c = pi sqrt(m/k) / sqrt(1 - zeta^2) = pi sqrt(m k) / (k q), q = sqrt(1 - zeta^2): with
        # both sides of T_c > 2 dt and of T_c / (T_c - dt) multiplied by k q, one division and
        # no second square root of m k per contact
        q = ti.sqrt(1.0 - damping_ratio * damping_ratio)
        contact_time_kq = 3.141592653589793 * root_mk
        step_kq = dt * normal_stiffness * q
        if contact_time_kq > 2.0 * step_kq:
            dashpot *= contact_time_kq / (contact_time_kq - step_kq)
    normal_force = normal_stiffness * overlap + dashpot * damped_speed

    ft = carried_shear(shear_force_old, normal, spin_about_normal, dt)
    return tangential_and_books(normal, normal_force, dashpot * damped_speed,
                                0.5 * normal_stiffness * overlap * overlap, ft, relative_velocity,
                                approach_speed, tangential_stiffness, friction_coefficient,
                                effective_mass, dt, pull_friction)


@ti.data_oriented
class Linear(LawUnit):
    """The linear law as a unit: k_n, k_t, mu, zeta and whether friction goes on while the dashpot
    pulls, per pair of groups (tdem.laws.params.LinearLaw)."""

    name = "linear"
    coefficients = ("kn", "kt", "mu", "zeta", "pull_friction")

    @ti.func
    def force(self, ga, gb, contact, zeta, dt):
        return linear_contact(contact.overlap, contact.normal, contact.relative_velocity, contact.spin,
                              contact.shear, self.kn[ga, gb], self.kt[ga, gb], self.mu[ga, gb], zeta,
                              contact.effective_mass, dt, self.pull_friction[ga, gb])
