"""A constant body force field F = m a on every free body (wind load per unit mass, tilted gravity)."""

import taichi as ti

from .base import Effect
from .params import BUILTIN
from tdem.math3d import vec3

SPEC = BUILTIN["body_force"]


@ti.data_oriented
class BodyForce(Effect):
    name = "body_force"
    doc = SPEC.doc
    params = SPEC.params
    fit = SPEC.fit
    hint = SPEC.hint
    acts_in = SPEC.acts_in

    @ti.func
    def body_force(self, b, time):
        return self.world.body_mass[b] * self.acceleration[None], vec3(0.0, 0.0, 0.0)
