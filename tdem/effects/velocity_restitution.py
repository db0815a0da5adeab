"""Velocity-dependent restitution: the normal dashpot of a slope contact is set for
e(v) = e0 (max(v, v_ref) / v_ref)^(-exponent), with v the body's normal speed at the start of the
impact (its velocity when it first touched, from the impact log) and e0 the law's restitution."""

import math

import taichi as ti

from .base import Effect


@ti.data_oriented
class VelocityRestitution(Effect, builtin="velocity_restitution"):
    @ti.func
    def contact_damping(self, i, b, normal, velocity, zeta):
        log = self.world.impacts
        v_in = velocity
        if log.in_contact[b] == 1:
            v_in = log.incoming_velocity[b]
        speed = ti.abs(v_in.dot(normal))
        out = zeta
        if self.exponent[b] > 0.0 and speed > self.reference_speed[b]:
            z = ti.min(zeta, 0.999999)
            ln_e0 = -z * math.pi / ti.sqrt(1.0 - z * z)
            ln_e = ln_e0 - self.exponent[b] * ti.log(speed / self.reference_speed[b])
            out = -ln_e / ti.sqrt(math.pi * math.pi + ln_e * ln_e)
        return out
