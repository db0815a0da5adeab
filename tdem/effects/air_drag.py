"""Quadratic air drag: F = -1/2 rho cd A |v - wind| (v - wind) on every free body, A = pi R^2 with R
the body's bounding radius (see tdem.effects.params for the parameters)."""

import math

import taichi as ti

from tdem import fieldpool
from .base import Effect, body_bounding_radius
from tdem.math3d import vec3
from tdem.rooms import padded


@ti.data_oriented
class AirDrag(Effect, builtin="air_drag"):
    def setup(self, world) -> None:
        self.area = fieldpool.field(ti.f64, shape=world.body_room)  # [m^2] (tdem.rooms)

    def load(self, world) -> None:
        self.area.from_numpy(padded(math.pi * body_bounding_radius(world.model) ** 2, world.body_room))

    @ti.func
    def body_force(self, b, time):
        rel = self.world.body_vel[b] - self.wind[b]
        k = 0.5 * self.air_density[b] * self.cd[b] * self.area[b]
        return -k * rel.norm() * rel, vec3(0.0, 0.0, 0.0)
