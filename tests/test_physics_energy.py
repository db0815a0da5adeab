"""A clump dropped on a tessellated, uneven slope with no damping at all (restitution 1, no local
damping) keeps its total energy — kinetic + potential + elastic in the springs + friction work —
within 1 % of the energy released (m g drop + initial kinetic energy) while it bounces and rolls over
facet faces, edges and vertices."""

import math

import numpy as np

from dsl.builder import ModelBuilder
from tdem import World


def bumpy_slope(n=40, size=20.0, dip_deg=25.0, bump=0.25):
    xs = np.linspace(-size / 2, size / 2, n + 1)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    Z = -math.tan(math.radians(dip_deg)) * X + bump * np.sin(1.7 * X) * np.cos(2.3 * Y)
    verts = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    tris = []
    for i in range(n):
        for j in range(n):
            a = i * (n + 1) + j
            tris += [[a, a + n + 1, a + n + 2], [a, a + n + 2, a + 1]]
    return verts, np.array(tris)


SAFETY = 0.05  # drift measured: 0.6 % here, ~1.2 % at 0.1, ~3 % at 0.2 (it is O(dt))


def test_undamped_clump_on_tessellated_slope_conserves_energy():
    b = ModelBuilder()
    v, t = bumpy_slope()
    b.add_facets(v, t, group="slope")
    b.set_contact("block", "slope", kn=2e6, kt_over_kn=0.3, friction_deg=30)
    spheres = [[0, 0, 0, 0.2], [0.25, 0, 0.05, 0.15], [-0.1, 0.2, 0, 0.15], [0, -0.15, 0.15, 0.12]]
    b.add_body("rock", spheres, density=2650, position=[-8.0, 0.3, 4.7], velocity=[1.0, 0.2, 0],
               angular_velocity=[0, 2.0, 1.0])
    model = b.finalize()
    w = World(model, safety=SAFETY)
    m = model.body_mass[0]
    e0 = w.energy()
    z0 = w.body_state()["position"][0, 2]
    worst = 0.0
    z_min = z0
    bounces = 0
    in_contact = False
    while w.time < 3.0:
        w.step(5)
        e = w.energy()
        worst = max(worst, abs(e["total"] - e0["total"]))
        z_min = min(z_min, w.body_state()["position"][0, 2])
        touching = w.contact_count() > 0
        bounces += int(touching and not in_contact)
        in_contact = touching
    released = m * 9.81 * (z0 - z_min) + e0["kinetic"]
    assert bounces >= 3, "the clump should hit the slope several times"
    assert w.energy()["friction_work"] > 0.01 * released, "friction should have worked"
    print(f"bounces {bounces}, drift {worst:.3g} J of {released:.3g} J, friction {w.energy()['friction_work']:.3g} J")
    assert worst / released < 0.01, f"energy drift {worst:.3g} J of {released:.3g} J released"


def test_damped_impact_energy_balance_at_a_coarse_step():
    """A sphere hitting a floor with restitution 0.4 at ~30 steps per contact: the dissipated work
    accounted for (dashpot + friction) matches the energy lost, so the total stays within 0.3 % of
    the impact energy (the dashpot work counted with the last half step's velocity alone made
    it step up by ~3 %, i.e. ~ dt / contact time)."""
    from dsl.builder import damping_ratio_from_restitution

    b = ModelBuilder()
    b.add_facets(np.array([[-2, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0.0]]),
                 np.array([[0, 1, 2], [0, 2, 3]]), group="floor")
    b.set_contact("block", "floor", kn=1e6, kt_over_kn=0.3, friction_deg=30,
                  damping_ratio=damping_ratio_from_restitution(0.4))
    b.add_body("ball", [[0, 0, 0, 0.1]], density=2650, position=[0.3, 0.3, 0.5],
               velocity=[0.5, 0, 0])
    model = b.finalize()
    m = model.body_mass[0]
    t_contact = math.pi * math.sqrt(m / 1e6)
    w = World(model, dt=t_contact / 30)
    e0 = w.energy()["total"]
    impact = m * 9.81 * 0.4 + 0.5 * m * 0.25
    while w.time < 0.45:  # the first impact (~0.29 s) and its rebound, not the second impact
        w.step(50)
    e = w.energy()
    assert e["damping_work"] > 0.5 * impact  # the impact happened and was damped
    assert abs(e["total"] - e0) < 3e-3 * impact, (e["total"] - e0) / impact
