"""The contact law of Thoeni et al. (2014), eq. 1–3, with a viscous normal dashpot.

F_n = k_n u_n + c_n v_n while the bodies overlap (u_n > 0; the spring never pulls), with
c_n = 2 zeta sqrt(m_eff k_n); the dashpot force is not clipped, so the coefficient of restitution of
a contact is exactly e = exp(-zeta pi / sqrt(1 - zeta^2)). The tangential force is an incremental
spring, dF_t = -k_t du_t, kept per contact, carried into the current tangent plane every step and capped
by Coulomb, |F_t| <= mu max(F_n, 0). Energies are returned so the run can show its balance.
"""

import taichi as ti

from tdem.math3d import vec3


@ti.func
def linear_contact(overlap: ti.f64, normal: vec3, relative_velocity: vec3, spin_about_normal: vec3,
                   shear_force_old: vec3, normal_stiffness: ti.f64, tangential_stiffness: ti.f64,
                   friction_coefficient: ti.f64, damping_ratio: ti.f64, effective_mass: ti.f64,
                   dt: ti.f64):
    """Force on the body whose velocity relative to its partner is `relative_velocity` [m/s].

    normal: unit vector from this body to the partner; overlap u_n [m] > 0;
    relative_velocity: leapfrog half-step value, whose dt-multiple is exactly the last relative
    displacement. (Extrapolating it to the current time for the dashpot was tried: it sharpens
    the restitution at coarse steps but makes the stiff rocking modes of a resting clump chatter
    and over-brake a sliding block, so the dashpot uses it too, as YADE does.)
    spin_about_normal: mean angular velocity of the pair projected on the normal [rad/s], which
    twists the stored shear force with the contact; shear_force_old: stored F_t [N].
    Returns (force [N], shear_force_new [N], elastic energy [J], friction work this step [J],
    dashpot work this step [J]).
    """
    approach_speed = relative_velocity.dot(normal)  # > 0 while closing
    dashpot = 2.0 * damping_ratio * ti.sqrt(effective_mass * normal_stiffness)
    # In the steps a contact begins and ends, the bodies overlap for only part of the step: the
    # dashpot speed is capped by the overlap rate |overlap/dt| there, so the damping impulse grows
    # and fades with the part of the step spent in contact instead of jumping to c v as the overlap
    # appears or vanishes (which moved the rebound by several percent when an impact moved by a
    # fraction of a step at coarse steps, and made fits against measurements sawtooths). Capped
    # so, the dashpot acts over one step less than the contact lasts, T_c - dt: its coefficient is
    # raised by T_c / (T_c - dt) to keep the restitution (T_c: the contact time of this law).
    damped_speed = ti.min(ti.max(approach_speed, -overlap / dt), overlap / dt)
    if damping_ratio > 0.0 and damping_ratio < 1.0:
        contact_time = 3.141592653589793 * ti.sqrt(effective_mass / normal_stiffness) / ti.sqrt(
            1.0 - damping_ratio * damping_ratio)
        if contact_time > 2.0 * dt:
            dashpot *= contact_time / (contact_time - dt)
    normal_force = normal_stiffness * overlap + dashpot * damped_speed

    # Carry the stored shear force into the current tangent plane (keeping its magnitude), then
    # rotate it with the pair's twist about the normal.
    ft = shear_force_old
    old_mag = ft.norm()
    ft = ft - normal * ft.dot(normal)
    new_mag = ft.norm()
    if new_mag > 0.0:
        ft = ft * (old_mag / new_mag)
    ft = ft + spin_about_normal.cross(ft) * dt

    friction_work = 0.0
    cap = friction_coefficient * ti.max(normal_force, 0.0)
    # 1) the cap fell below the stored force (the normal force dropped): the spring relaxes through
    #    the slider, which takes the released energy (|F_old|^2 - F_cap^2) / 2 k_t.
    mag = ft.norm()
    if mag > cap:
        if tangential_stiffness > 0.0:
            friction_work += 0.5 * (mag * mag - cap * cap) / tangential_stiffness
        ft = ft * (cap / mag)
    # 2) load the spring by this step's sliding; beyond the cap the slider slips by
    #    (|F_trial| - F_cap) / k_t at force F_cap.
    sliding_velocity = relative_velocity - normal * approach_speed
    ft = ft - tangential_stiffness * sliding_velocity * dt
    mag = ft.norm()
    if mag > cap:
        if tangential_stiffness > 0.0:
            friction_work += (mag - cap) * cap / tangential_stiffness
        ft = ft * (cap / mag)

    elastic = 0.5 * normal_stiffness * overlap * overlap
    if tangential_stiffness > 0.0:
        elastic += 0.5 * ft.dot(ft) / tangential_stiffness
    # The dashpot force of this step acts while the bodies move from the last half step's velocity
    # to the next one (leapfrog): its work is F (v_prev + v_next) / 2 dt. v_next is estimated from
    # this contact's own normal force on the effective mass; with v_prev alone the work of an
    # impact came out a few percent (~ dt / contact time) too large and the energy total stepped up.
    approach_next = approach_speed
    if effective_mass > 0.0:
        approach_next -= normal_force / effective_mass * dt
    dashpot_work = dashpot * damped_speed * 0.5 * (approach_speed + approach_next) * dt
    force = -normal * normal_force + ft
    return force, ft, elastic, friction_work, dashpot_work
