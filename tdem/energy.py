"""Energy bookkeeping of a World (numpy reductions of the fields, on demand).

total = kinetic + potential + elastic + friction_work + damping_work stays constant up to the
integration error; a run reports its drift. Velocities are leapfrog half-step values, so the kinetic
term carries an O(dt) error of its own.
"""

from __future__ import annotations

import numpy as np


def energy_balance(world) -> dict[str, float]:
    m = world.model
    B, S = world.B, world.S
    if B == 0:
        return dict(kinetic=0.0, translational=0.0, rotational=0.0, potential=0.0, elastic=0.0,
                    friction_work=0.0, damping_work=0.0, total=0.0)
    free = m.body_fixed == 0
    mass = m.body_mass
    v = world.body_vel.to_numpy()[:B]
    L = world.body_angmom.to_numpy()[:B]
    w = world.body_angvel.to_numpy()[:B]
    x = world.body_pos.to_numpy()[:B]
    translational = float(0.5 * np.sum((mass * np.einsum("ij,ij->i", v, v))[free]))
    rotational = float(0.5 * np.sum(np.einsum("ij,ij->i", L, w)[free]))
    potential = float(-np.sum((mass * (x @ m.gravity))[free]))
    elastic = float(np.sum(world.sphere_elastic.to_numpy()[:S]))
    friction = float(np.sum(world.sphere_friction_work.to_numpy()[:S]))
    damping = float(np.sum(world.sphere_damping_work.to_numpy()[:S]) + np.sum(world.body_damping_work.to_numpy()[:B]))
    kinetic = translational + rotational
    return dict(kinetic=kinetic, translational=translational, rotational=rotational,
                potential=potential, elastic=elastic, friction_work=friction, damping_work=damping,
                total=kinetic + potential + elastic + friction + damping)
