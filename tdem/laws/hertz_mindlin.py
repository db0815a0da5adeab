"""The Hertz-Mindlin contact law, with a viscous dashpot in the Tsuji / DEM-Engine form.

With R* the effective radius (r1 r2 / (r1 + r2); r against a flat facet), E* and G* the effective
moduli of the pair (tdem.laws.params.HertzMindlinLaw), u the overlap and a = sqrt(R* u):

- normal: F_n = 4/3 E* a u + c_n v_n (Hertz; the spring never pulls, the dashpot is not clipped,
  so the restitution does not depend on the impact speed); normal tangent stiffness S_n = 2 E* a;
- dashpot (Tsuji et al. 1992, as in Chrono DEM-Engine): c_n = 2 sqrt(5/6) zeta sqrt(S_n m*), with
  zeta = -beta = -ln e / sqrt(ln^2 e + pi^2) for a set restitution e;
- tangential (Mindlin no-slip): an incremental spring dF_t = -k_t du_t with k_t = 8 G* a, carried
  into the current tangent plane every step and capped by Coulomb, |F_t| <= mu max(F_n, 0).

Energies: stored E = 2/5 (4/3 E* a) u^2 + |F_t|^2 / (2 k_t). The incremental tangential force does
not follow the stiffness as it changes with the overlap, so |F_t|^2 / (2 k_t) changes without work
between steps; that change is booked with the friction work (positive while the overlap grows,
negative while it shrinks), so the World's energy total closes.
"""

import math

import taichi as ti

from tdem.laws.base import LawUnit, carried_shear, tangential_and_books
from tdem.math3d import vec3

TSUJI = 2.0 * math.sqrt(5.0 / 6.0)


@ti.func
def hertz_mindlin_contact(overlap: ti.f64, normal: vec3, relative_velocity: vec3, spin_about_normal: vec3,
                          shear_force_old: vec3, effective_modulus: ti.f64, effective_shear_modulus: ti.f64,
                          friction_coefficient: ti.f64, damping_ratio: ti.f64, effective_mass: ti.f64,
                          effective_radius: ti.f64, dt: ti.f64):
    """Force on the body whose velocity relative to its partner is `relative_velocity` [m/s]
    (as tdem.laws.linear.linear_contact; moduli E*, G* [Pa], R* [m]). Returns (force [N],
    shear_force_new [N], elastic energy [J], friction work this step [J], dashpot work this step [J])."""
    approach_speed = relative_velocity.dot(normal)  # > 0 while closing
    a = ti.sqrt(effective_radius * overlap)  # contact radius [m]
    normal_stiffness = 2.0 * effective_modulus * a  # S_n = dF/du [N/m]
    tangential_stiffness = 8.0 * effective_shear_modulus * a
    dashpot = TSUJI * damping_ratio * ti.sqrt(normal_stiffness * effective_mass)
    spring_force = 4.0 / 3.0 * effective_modulus * a * overlap
    normal_force = spring_force + dashpot * approach_speed

    ft = carried_shear(shear_force_old, normal, spin_about_normal, dt)
    friction_work = 0.0
    # the overlap a step ago (this step's approach moved it by v_n dt) set the last step's k_t:
    # the stored |F_t|^2 / 2 k_t changes with the stiffness; book that change.
    overlap_old = overlap - approach_speed * dt
    if overlap_old > 0.0 and tangential_stiffness > 0.0:
        stiffness_old = 8.0 * effective_shear_modulus * ti.sqrt(effective_radius * overlap_old)
        friction_work += 0.5 * ft.dot(ft) * (1.0 / stiffness_old - 1.0 / tangential_stiffness)
    force, ft, elastic, slider_work, work = tangential_and_books(
        normal, normal_force, dashpot * approach_speed, 0.4 * spring_force * overlap, ft,
        relative_velocity, approach_speed, tangential_stiffness, friction_coefficient, effective_mass, dt, 0.0)
    return force, ft, elastic, friction_work + slider_work, work


@ti.data_oriented
class HertzMindlin(LawUnit):
    """Hertz-Mindlin as a unit: E*, G*, mu and zeta per pair of groups
    (tdem.laws.params.HertzMindlinLaw)."""

    name = "hertz_mindlin"
    coefficients = ("e_star", "g_star", "mu", "zeta")

    @ti.func
    def force(self, ga, gb, contact, zeta, dt):
        return hertz_mindlin_contact(contact.overlap, contact.normal, contact.relative_velocity, contact.spin,
                                     contact.shear, self.e_star[ga, gb], self.g_star[ga, gb], self.mu[ga, gb],
                                     zeta, contact.effective_mass, contact.effective_radius, dt)
