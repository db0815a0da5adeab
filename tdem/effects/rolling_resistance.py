"""Rolling resistance at slope contacts: a torque of magnitude mu_r F_n r opposing the rolling
angular velocity w_r = w - (w.n) n of the body (the slope is static), capped so that it can at most
stop the rolling within one step (no reversal, no chatter at rest)."""

import taichi as ti

from .base import Effect
from tdem.math3d import vec3


@ti.data_oriented
class RollingResistance(Effect, builtin="rolling_resistance"):
    @ti.func
    def contact_torque(self, i, b, normal, normal_force, radius, dt):
        w = self.world.body_angvel[b]
        w_roll = w - normal * w.dot(normal)
        speed = w_roll.norm()
        torque = vec3(0.0, 0.0, 0.0)
        if speed > 0.0 and normal_force > 0.0:
            magnitude = self.coefficient[b] * normal_force * radius
            inv_i = self.world.body_inv_inertia[b]
            i_min = 1.0 / ti.max(inv_i[0], ti.max(inv_i[1], inv_i[2]))
            magnitude = ti.min(magnitude, speed * i_min / dt)
            torque = -w_roll * (magnitude / speed)
        return torque
