"""Normal and oblique impacts on a facet against closed forms (one shared world, no gravity).

- undamped linear spring: contact time pi sqrt(m/k) (tolerance 0.5 %), restitution 1 (0.5 %);
- spring-dashpot: e = exp(-zeta pi / sqrt(1 - zeta^2)) for e = 0.1 ... 0.9 (tolerance 1 %);
- oblique impact in the sliding regime (tan(theta) > 3.5 mu (1 + e)): tangential restitution
  e_t = 1 - mu (1 + e) v_n / v_t and spin w' = 5 mu (1 + e) v_n / (2 R) (tolerance 2 %);
- with friction_while_pulling (YADE's cap, |F_t| <= mu |F_n|), the same impact at e = 0.3 (k_t =
  k_n) takes the tangential impulse mu * integral |F_n| dt of the closed-form damped oscillator
  (2 %), which differs from mu * integral max(F_n, 0) dt (the default cap) by more than 4 %;
- at a coarse step (13 steps per contact) the rebound does not depend on where in a step the
  impact begins (spread below 2 % over 12 onsets) and keeps e within 5 %.
"""

import math

import numpy as np
import pytest

from dsl.builder import ModelBuilder, damping_ratio_from_restitution
from tdem import World

from conftest import flat_square, sphere_mass

R = 0.1
RHO = 2650.0
KN = 1.0e6
RESTITUTIONS = [1.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]
OBLIQUE = [(0.5, 0.3), (1.0, 0.3)]  # (e, mu)
PULLING = (0.3, 0.3)  # (e, mu) of the impact with friction_while_pulling
V_N, V_T = 1.0, 4.0


def _floor_and_laws() -> ModelBuilder:
    """The floor and the contact laws of the impacts (one group per case), without spheres: the
    impacts' World runs the coarse-step test too (World.reset to its Model: one compile)."""
    b = ModelBuilder()
    b.set_gravity([0, 0, 0])
    verts, tris = flat_square(half=8.0, n=4)
    b.add_facets(verts, tris, group="floor")
    for k, e in enumerate(RESTITUTIONS):
        b.set_contact(f"normal{k}", "floor", kn=KN, kt_over_kn=0.3, friction_deg=30, restitution=e)
    for k, (e, mu) in enumerate(OBLIQUE):
        b.set_contact(f"oblique{k}", "floor", kn=KN, kt_over_kn=0.3, friction_deg=math.degrees(math.atan(mu)),
                      restitution=e)
    e, mu = PULLING
    b.set_contact("pulling", "floor", kn=KN, kt_over_kn=1.0, friction_deg=math.degrees(math.atan(mu)),
                  restitution=e, friction_while_pulling=True)
    return b


@pytest.fixture(scope="module")
def impacts():
    b = _floor_and_laws()
    for k, e in enumerate(RESTITUTIONS):
        b.add_sphere(f"n{k}", radius=R, density=RHO, position=[-6.0 + 1.3 * k, -3.0, R + 1e-3],
                     velocity=[0, 0, -V_N], group=f"normal{k}")
    for k, (e, mu) in enumerate(OBLIQUE):
        b.add_sphere(f"o{k}", radius=R, density=RHO, position=[-6.0, 2.0 + 2.0 * k, R + 1e-3],
                     velocity=[V_T, 0, -V_N], group=f"oblique{k}")
    b.add_sphere("p", radius=R, density=RHO, position=[-6.0, 6.0, R + 1e-3], velocity=[V_T, 0, -V_N],
                 group="pulling")
    m = sphere_mass(R, RHO)
    dt = math.sqrt(m / KN) / 300.0
    w = World(b.finalize(), dt=dt)
    n = len(RESTITUTIONS) + len(OBLIQUE) + 1
    t_in = np.full(n, np.nan)
    t_out = np.full(n, np.nan)
    steps = int(round(4e-3 / dt)) + int(round(math.pi * math.sqrt(m / KN) * 1.3 / dt))
    for _ in range(steps):
        w.step(1)
        z = w.body_pos.to_numpy()[:n, 2]
        inside = z < R
        t_in = np.where(np.isnan(t_in) & inside, w.time, t_in)
        t_out = np.where(~np.isnan(t_in) & np.isnan(t_out) & ~inside, w.time, t_out)
    assert not np.any(np.isnan(t_out)), "some sphere never left the floor"
    return dict(world=w, mass=m, dt=dt, contact_time=t_out - t_in, state=w.body_state())


def test_undamped_contact_time_and_restitution(impacts):
    m, dt = impacts["mass"], impacts["dt"]
    expected = math.pi * math.sqrt(m / KN)
    assert abs(impacts["contact_time"][0] - expected) / expected < 0.005
    vz = impacts["state"]["velocity"][0, 2]
    assert abs(vz / V_N - 1.0) < 0.005


@pytest.mark.parametrize("k", range(1, len(RESTITUTIONS)))
def test_spring_dashpot_restitution(impacts, k):
    e = RESTITUTIONS[k]
    zeta = damping_ratio_from_restitution(e)
    assert abs(math.exp(-zeta * math.pi / math.sqrt(1 - zeta * zeta)) - e) < 1e-12
    measured = impacts["state"]["velocity"][k, 2] / V_N
    assert abs(measured - e) / e < 0.01, f"e = {e}: measured {measured:.4f}"
    # damped contact lasts pi / (omega sqrt(1 - zeta^2))
    expected_time = math.pi * math.sqrt(impacts["mass"] / KN) / math.sqrt(1 - zeta * zeta)
    assert abs(impacts["contact_time"][k] - expected_time) / expected_time < 0.01


@pytest.mark.parametrize("k", range(len(OBLIQUE)))
def test_oblique_impact_sliding_regime(impacts, k):
    e, mu = OBLIQUE[k]
    assert V_T / V_N > 3.5 * mu * (1 + e)  # the sliding regime
    idx = len(RESTITUTIONS) + k
    v = impacts["state"]["velocity"][idx]
    w = impacts["state"]["angular_velocity"][idx]
    e_t = 1 - mu * (1 + e) * V_N / V_T
    spin = 5 * mu * (1 + e) * V_N / (2 * R)
    assert abs(v[2] / V_N - e) / e < 0.01
    assert abs(v[0] / V_T - e_t) / e_t < 0.02
    assert abs(w[1] - spin) / spin < 0.02
    assert abs(w[0]) < 1e-9 and abs(w[2]) < 1e-9


def test_friction_while_the_dashpot_pulls(impacts):
    e, mu = PULLING
    m = impacts["mass"]
    zeta = damping_ratio_from_restitution(e)
    omega = math.sqrt(KN / m)
    omega_d = omega * math.sqrt(1 - zeta * zeta)
    t = np.linspace(0.0, math.pi / omega_d, 200001)
    x = V_N / omega_d * np.exp(-zeta * omega * t) * np.sin(omega_d * t)
    v = V_N * np.exp(-zeta * omega * t) * (np.cos(omega_d * t) - zeta * omega / omega_d * np.sin(omega_d * t))
    force = KN * x + 2 * zeta * math.sqrt(m * KN) * v
    j_abs = float(np.sum(np.abs(force[1:]) + np.abs(force[:-1])) * 0.5 * (t[1] - t[0]))
    j_pos = float(np.sum(np.maximum(force[1:], 0) + np.maximum(force[:-1], 0)) * 0.5 * (t[1] - t[0]))
    assert j_abs > 1.04 * j_pos  # the two caps differ here
    vx = impacts["state"]["velocity"][len(RESTITUTIONS) + len(OBLIQUE), 0]
    tangential_impulse = m * (V_T - vx)
    # 2 %: the tangential spring (k_t = k_n here) reloads from zero behind the cap as F_n changes sign
    assert abs(tangential_impulse / (mu * j_abs) - 1) < 0.02


def test_restitution_at_coarse_steps_does_not_jump_with_the_impact_time(impacts):
    """At a coarse step (dt = sqrt(m/k)/4, about 13 steps per contact) the same impact begun at
    different fractions of a step rebounds alike: the dashpot is capped by the overlap rate in the
    contact's first and last step (without it the rebound speeds here spread by 17 %) and
    raised by T_c / (T_c - dt) so the restitution keeps its value. Tolerances: spread of the
    rebound speeds over 12 onsets below 2 %, their mean within 5 % of e = 0.4."""
    e = 0.4
    onsets = 12
    ball = f"normal{RESTITUTIONS.index(e)}"  # kn, kt = 0.3 kn, 30 degrees, e = 0.4
    b = _floor_and_laws()
    m = sphere_mass(R, RHO)
    dt = math.sqrt(m / KN) / 4.0
    for k in range(onsets):  # start heights a twelfth of a step's travel apart
        b.add_sphere(f"s{k}", radius=R, density=RHO, position=[-6.0 + 1.0 * k, 0.0, R + 1e-3 + k * V_N * dt / onsets],
                     velocity=[0, 0, -V_N], group=ball)
    w = impacts["world"]  # (12 balls in its layout class: no compile)
    w.reset(b.finalize(), dt=dt)
    w.step(int(round((2e-3 + 2 * dt) / V_N / dt)) + 60)
    rebound = w.body_state()["velocity"][:, 2]
    assert np.all(w.body_state()["position"][:, 2] > R)  # all have left the floor
    spread = (rebound.max() - rebound.min()) / rebound.mean()
    assert spread < 0.02, f"rebound speeds {rebound}"
    assert rebound.mean() / V_N == pytest.approx(e, rel=0.05)
