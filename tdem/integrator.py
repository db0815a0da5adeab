"""Explicit rigid-body integration: leapfrog for translation, angular-momentum leapfrog with a
mid-step orientation predictor for rotation (the scheme of YADE's aspherical integrator after
Fincham / Omelyan), so torque-free clumps precess correctly with the full inertia tensor.

Cundall local non-viscous damping (per group) scales each force/torque component by
(1 - lambda sign(F_k v_k)); the work it removes is booked for the energy balance.
"""

import taichi as ti

from tdem.math3d import quat_from_rotation_vector, quat_mul, quat_to_matrix, vec3


@ti.func
def _local_damping(load: vec3, velocity: vec3, coefficient: ti.f64) -> vec3:
    out = load
    if coefficient > 0.0:
        for k in ti.static(range(3)):
            out[k] = load[k] * (1.0 - coefficient * ti.math.sign(load[k] * velocity[k]))
    return out


@ti.func
def _world_angular_velocity(q, angular_momentum, inv_inertia):
    R = quat_to_matrix(q)
    return R @ (inv_inertia * (R.transpose() @ angular_momentum))


@ti.func
def integrate_body(b, force_on_body: vec3, torque_on_body: vec3, dt: ti.f64, gravity: vec3,
                   body_pos: ti.template(), body_vel: ti.template(),
                   body_quat: ti.template(), body_angmom: ti.template(), body_angvel: ti.template(),
                   body_inv_inertia: ti.template(), body_mass: ti.template(), body_group: ti.template(),
                   group_local_damping: ti.template(), body_damping_work: ti.template()):
    """Advance body b by dt [s] under its contact load (force [N], torque about the centre of mass
    [N m]) and gravity."""
    m = body_mass[b]
    force = force_on_body + m * gravity
    torque = torque_on_body
    damping = group_local_damping[body_group[b]]
    v_old = body_vel[b]
    w_old = body_angvel[b]
    damped_force = _local_damping(force, v_old, damping)
    damped_torque = _local_damping(torque, w_old, damping)

    # translation (leapfrog: v at half steps)
    v_new = v_old + damped_force * (dt / m)
    body_vel[b] = v_new
    body_pos[b] = body_pos[b] + v_new * dt

    # rotation
    q = body_quat[b]
    inv_inertia = body_inv_inertia[b]
    L_old = body_angmom[b]
    L_new = L_old + damped_torque * dt
    w_half = vec3(0.0, 0.0, 0.0)
    if inv_inertia[0] == inv_inertia[1] and inv_inertia[1] == inv_inertia[2]:
        # isotropic body (a sphere): w = L / I in any frame, one exact rotation per step
        w_half = L_new * inv_inertia[0]
        body_quat[b] = quat_mul(quat_from_rotation_vector(w_half * dt), q).normalized()
        body_angvel[b] = w_half
    else:
        L_now = L_old + damped_torque * (0.5 * dt)  # angular momentum at the start of the step
        w_now = _world_angular_velocity(q, L_now, inv_inertia)
        q_half = quat_mul(quat_from_rotation_vector(w_now * (0.5 * dt)), q).normalized()
        w_half = _world_angular_velocity(q_half, L_new, inv_inertia)
        q_new = quat_mul(quat_from_rotation_vector(w_half * dt), q).normalized()
        body_quat[b] = q_new
        body_angvel[b] = _world_angular_velocity(q_new, L_new, inv_inertia)
    body_angmom[b] = L_new

    if damping > 0.0:
        body_damping_work[b] += ((force - damped_force).dot(v_new) + (torque - damped_torque).dot(w_half)) * dt
