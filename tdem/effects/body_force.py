"""A constant body force field F = m a on every free body (wind load per unit mass, tilted gravity)."""

import taichi as ti

from .base import Effect
from tdem.math3d import vec3


@ti.data_oriented
class BodyForce(Effect, builtin="body_force"):
    @ti.func
    def body_force(self, b, time):
        return self.world.body_mass[b] * self.acceleration[b], vec3(0.0, 0.0, 0.0)
