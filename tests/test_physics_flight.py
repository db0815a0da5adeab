"""Free flight: a thrown sphere follows the parabola; a spinning asymmetric clump keeps its
kinetic energy and angular momentum (torque-free rotation with the full inertia tensor)."""

import numpy as np

from dsl.builder import ModelBuilder
from tdem import World

from conftest import G


def test_free_flight_parabola():
    b = ModelBuilder()
    b.add_sphere("ball", radius=0.1, density=2650, position=[0, 0, 10], velocity=[3.0, -1.0, 5.0])
    dt = 1e-4
    w = World(b.finalize(), dt=dt)
    w.step(10000)  # 1 s
    t = w.time
    x = w.body_state()["position"][0]
    exact = np.array([3.0 * t, -1.0 * t, 10 + 5.0 * t - 0.5 * G * t * t])
    # leapfrog with a full first kick is exact up to g t dt / 2 = 4.9e-4 m here
    assert np.max(np.abs(x - exact)) < 0.5 * G * t * dt * 1.01
    v = w.body_state()["velocity"][0]
    assert abs(v[2] - (5.0 - G * t)) < 1e-9


def test_torque_free_clump_conserves_energy_and_momentum():
    b = ModelBuilder()
    b.set_gravity([0, 0, 0])
    spheres = [[0, 0, 0, 0.3], [0.35, 0, 0, 0.2], [0, 0.25, 0.1, 0.15], [-0.2, -0.1, 0.2, 0.18]]
    b.add_body("rock", spheres, density=2650, position=[0, 0, 0], angular_velocity=[2.0, 5.0, -3.0])
    w = World(b.finalize(), dt=2e-5)
    e0 = w.energy()["kinetic"]
    L0 = w.body_angmom.to_numpy()[0].copy()
    for _ in range(10):
        w.step(5000)  # 1 s in all
        e = w.energy()["kinetic"]
        assert abs(e - e0) / e0 < 1e-4  # rotational energy within 0.01 %
    L = w.body_angmom.to_numpy()[0]
    assert np.allclose(L, L0, rtol=0, atol=1e-12 * np.linalg.norm(L0))
    # it really tumbles: the angular velocity direction has moved
    w_end = w.body_state()["angular_velocity"][0]
    assert np.linalg.norm(np.cross(w_end / np.linalg.norm(w_end), np.array([2.0, 5.0, -3.0]) / np.sqrt(38))) > 0.05


def test_a_kinematic_body_moves_at_its_set_velocity_whatever_gravity():
    """World.set_body_kinematic drives the bodies it is given, a sequence of them in one kernel
    launch (a panel pull's clamps, tdem.panel_test) or one, at their set velocity whatever the
    loads; a body index outside the World or a velocity without three components is refused.
    (One ball, the parabola's World's layout: it takes that World's fields and kernels.)"""
    import pytest

    b = ModelBuilder()
    b.add_sphere("ball", radius=0.1, density=2650, position=[0, 0, 10], velocity=[3.0, -1.0, 5.0])
    w = World(b.finalize(), dt=1e-4)
    start = w.body_state()["position"][0].copy()
    w.set_body_kinematic([0], [1.0, 0.0, -0.5])
    w.step(1000)  # 0.1 s
    assert np.allclose(w.body_state()["position"][0] - start, [0.1, 0.0, -0.05], rtol=0, atol=1e-12)
    assert w.body_state()["velocity"][0].tolist() == [1.0, 0.0, -0.5]
    w.set_body_kinematic(0, [0.0, 2.0, 0.0])  # one body, as an int
    w.step(100)
    assert w.body_state()["velocity"][0].tolist() == [0.0, 2.0, 0.0]
    assert w.body_state()["angular_velocity"][0].tolist() == [0.0, 0.0, 0.0]
    with pytest.raises(IndexError):
        w.set_body_kinematic([1], [0.0, 0.0, 0.0])
    with pytest.raises(ValueError):
        w.set_body_kinematic(0, [1.0, 0.0])
