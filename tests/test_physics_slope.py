"""Contact with slopes under gravity, against closed forms (one shared world).

- box clump sliding on a 30 deg incline with friction 20 deg: a = g (sin t - cos t tan phi) (2 %);
- sphere rolling without slip on a 20 deg incline (tan t <= 3.5 tan phi): a = 5/7 g sin t (1 %);
- sphere launched sliding on a floor: it stops slipping at v = 5 v0 / 7 (1 %), then rolls (w R = v);
- a sphere resting on a facet ridge, a fan vertex, a tessellated floor edge or vertex carries its
  weight once: its overlap is m g / k_n (1 %), not half of it.
"""

import math

import numpy as np
import pytest

from dsl.builder import ModelBuilder
from dsl.geometry.clumps import box
from dsl.geometry.slopes import incline
from tdem import World

from conftest import G, fit_slope, flat_square, sphere_mass

R = 0.1
RHO = 2650.0
BOX_INCLINE, BOX_FRICTION = 30.0, 20.0
ROLL_INCLINE, ROLL_FRICTION = 20.0, 30.0
V0 = 2.0
SLIP_MU = 0.3
KN_RIDGE = 1.0e5
RIDGE_CASES = ["floor_edge", "floor_vertex", "roof_edge", "roof_vertex"]


def _roof(y0, slope_deg=10.0):
    """Convex roof ridge along x at z=0, y=y0; 2 x 2 triangles per side, a ridge vertex at x=0."""
    s = math.tan(math.radians(slope_deg))
    verts, tris = [], []
    xs = [-1.0, 0.0, 1.0]
    for side in (-1, 1):
        base = len(verts)
        for x in xs:
            verts += [[x, y0, 0.0], [x, y0 + side * 1.0, -s * 1.0]]
        for i in range(2):
            a, b, c, d = base + 2 * i, base + 2 * i + 1, base + 2 * i + 3, base + 2 * i + 2
            tris += [[a, b, c], [a, c, d]] if side < 0 else [[a, c, b], [a, d, c]]
    return np.array(verts), np.array(tris)


@pytest.fixture(scope="module")
def slope_world():
    b = ModelBuilder()
    # box on a 30 deg incline
    v, t = incline(BOX_INCLINE, length=12.0, width=2.0, facet_size=20.0, origin=(0, 0, 0))
    b.add_facets(v, t, group="incline_box")
    b.set_contact("box", "incline_box", kn=1e7, friction_deg=BOX_FRICTION, restitution=0.3)
    shape = box([0.4, 0.4, 0.2], sphere_radius=0.05)
    th = math.radians(BOX_INCLINE)
    n = np.array([math.sin(th), 0.0, math.cos(th)])
    x0 = np.array([-3.0, 0.0, 3.0 * math.tan(th)])  # a point on the incline
    b.add_body("box", shape.spheres, density=RHO, position=x0 + n * 0.1, orientation_deg=[0, BOX_INCLINE, 0],
               group="box")
    # sphere rolling on a 20 deg incline
    v, t = incline(ROLL_INCLINE, length=12.0, width=2.0, facet_size=20.0, origin=(0, 10.0, 0))
    b.add_facets(v, t, group="incline_roll")
    b.set_contact("roller", "incline_roll", kn=1e6, friction_deg=ROLL_FRICTION, restitution=0.3)
    th = math.radians(ROLL_INCLINE)
    n = np.array([math.sin(th), 0.0, math.cos(th)])
    m = sphere_mass(R, RHO)
    x0 = np.array([-3.0, 10.0, 3.0 * math.tan(th)]) + n * (R - m * G * math.cos(th) / 1e6)
    b.add_sphere("roller", radius=R, density=RHO, position=x0, group="roller")
    # sphere launched sliding on a flat floor
    v, t = flat_square(half=2.0)
    b.add_facets(v + [0.0, -10.0, 0.0], t, group="floor")
    b.set_contact("slider", "floor", kn=1e6, friction_deg=math.degrees(math.atan(SLIP_MU)), restitution=0.3)
    b.add_sphere("slider", radius=R, density=RHO, position=[-1.5, -10.0, R - m * G / 1e6],
                 velocity=[V0, 0, 0], group="slider")
    # resting spheres: tessellated floor (edge and vertex) and a convex roof ridge (edge and vertex)
    b.set_contact("rest", "ridges", kn=KN_RIDGE, friction_deg=30, restitution=0.2)
    b.add_group("rest", local_damping=0.3)
    v, t = flat_square(half=1.0, n=2)
    b.add_facets(v + [0.0, -20.0, 0.0], t, group="ridges")
    vr, tr = _roof(-26.0)
    b.add_facets(vr, tr, group="ridges")
    places = {"floor_edge": [-0.5, -20.5, 0.0], "floor_vertex": [0.0, -20.0, 0.0],
              "roof_edge": [0.5, -26.0, 0.0], "roof_vertex": [0.0, -26.0, 0.0]}
    for name in RIDGE_CASES:
        b.add_sphere(name, radius=R, density=RHO, position=np.array(places[name]) + [0, 0, R + 2e-3],
                     group="rest")
    model = b.finalize()
    w = World(model, safety=0.1)
    samples = []
    while w.time < 1.2:
        w.step(10)
        s = w.body_state()
        samples.append((w.time, s["position"].copy(), s["velocity"].copy(), s["angular_velocity"].copy()))
    return dict(world=w, model=model, samples=samples)


def _series(samples, body, t_from, t_to):
    t = np.array([s[0] for s in samples])
    keep = (t >= t_from) & (t <= t_to)
    pos = np.array([s[1][body] for s in samples])[keep]
    vel = np.array([s[2][body] for s in samples])[keep]
    ang = np.array([s[3][body] for s in samples])[keep]
    return t[keep], pos, vel, ang


def test_box_slides_at_coulomb_acceleration(slope_world):
    th = math.radians(BOX_INCLINE)
    expected = G * (math.sin(th) - math.cos(th) * math.tan(math.radians(BOX_FRICTION)))
    t, pos, vel, _ = _series(slope_world["samples"], 0, 0.2, 1.0)
    down = np.array([math.cos(th), 0.0, -math.sin(th)])
    a = fit_slope(t, vel @ down)
    assert abs(a - expected) / expected < 0.02, f"a = {a:.4f}, expected {expected:.4f}"


def test_sphere_rolls_without_slip_at_five_sevenths(slope_world):
    th = math.radians(ROLL_INCLINE)
    expected = 5.0 / 7.0 * G * math.sin(th)
    t, pos, vel, ang = _series(slope_world["samples"], 1, 0.2, 1.0)
    down = np.array([math.cos(th), 0.0, -math.sin(th)])
    speed = vel @ down
    a = fit_slope(t, speed)
    assert abs(a - expected) / expected < 0.01, f"a = {a:.4f}, expected {expected:.4f}"
    # no slip: w R grows with v (the undamped tangential spring makes both oscillate by ~1 cm/s
    # about the rolling solution, so compare the fitted accelerations)
    assert abs(fit_slope(t, ang[:, 1] * R) - a) / a < 0.01


def test_slip_to_roll_transition(slope_world):
    t_roll = 2 * V0 / (7 * SLIP_MU * G)
    t, pos, vel, ang = _series(slope_world["samples"], 2, t_roll + 0.1, 0.6)
    final = vel[:, 0]
    assert np.all(np.abs(final / (5 * V0 / 7) - 1) < 0.01), final[[0, -1]]
    assert abs(np.mean(ang[:, 1] * R) / np.mean(final) - 1) < 0.01
    # before the transition it slides, decelerating at mu g
    t, pos, vel, ang = _series(slope_world["samples"], 2, 0.03, t_roll - 0.03)
    assert abs(fit_slope(t, vel[:, 0]) + SLIP_MU * G) / (SLIP_MU * G) < 0.02


@pytest.mark.parametrize("case", RIDGE_CASES)
def test_resting_on_shared_feature_carries_weight_once(slope_world, case):
    body = 3 + RIDGE_CASES.index(case)
    m = slope_world["model"].body_mass[body]
    w = slope_world["world"]
    z = w.body_state()["position"][body, 2]
    overlap = R - z
    expected = m * G / KN_RIDGE
    assert abs(overlap - expected) / expected < 0.01, f"overlap {overlap:.4e} vs m g / kn {expected:.4e}"
    fz = w.sphere_state()["force"][slope_world["model"].body_sphere_start[body], 2]
    assert abs(fz - m * G) / (m * G) < 0.01
    assert np.linalg.norm(w.body_state()["velocity"][body]) < 1e-3
