"""A user's effect plugin (outside the tdem package): linear (Stokes-like) air resistance
F = -k m (v - wind_x e_x), per unit mass k [1/s]."""

import taichi as ti

import tdem.effects as fx
from tdem.effects.base import Effect
from tdem.math3d import vec3


@fx.register
@ti.data_oriented
class LinearDrag(Effect):
    name = "linear_drag"
    doc = "Linear air resistance F = -k m v."
    params = {"k": fx.Param("1/s", 0.0, 0.0, 2.0, "Resistance per unit mass.")}
    fit = ("k",)
    hint = "deceleration proportional to speed"

    @ti.func
    def body_force(self, b, time):
        return -self.k[b] * self.world.body_mass[b] * self.world.body_vel[b], vec3(0.0, 0.0, 0.0)
