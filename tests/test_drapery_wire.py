"""One wire between two clamps reproduces its tensile curve point by point (1e-9 relative),
unloads and reloads along the initial stiffness from the remembered plastic strain, and breaks for
good past the last point, logging the rupture. A stiffening curve (a mesh panel's, which straightens
before its wires stretch) is followed all the way too, and unloads along its steepest slope."""

import math

import numpy as np
import pytest

from dsl.builder import ModelBuilder
from tdem import World

D = 2.7e-3
AREA = math.pi * D * D / 4
CURVE = np.array([[0.0019, 2.5e8], [0.0192, 3.22e8], [0.05, 3.83e8], [0.35, 5.66e8]])  # strain, stress
L0 = 0.1


@pytest.fixture(scope="module")
def clamp():
    b = ModelBuilder()
    b.set_gravity([0, 0, 0])
    nodes = b.add_nodes("n", [[0, 0, 0], [L0, 0, 0]], radius=0.005, masses=1e-3, fixed=[True, True])
    c = b.add_curve(CURVE[:, 0], CURVE[:, 1] * AREA)
    b.add_wires([nodes], curve=c)
    w = World(b.finalize(), dt=1e-6)

    def pull(strain):
        w.set_body_position(1, [L0 * (1 + strain), 0, 0])
        w.step(1)
        return float(w.wires.state()["tension"][0])

    return w, pull


def envelope(eps):
    return np.interp(eps, np.concatenate([[0], CURVE[:, 0]]), np.concatenate([[0], CURVE[:, 1]])) * AREA


def test_wire_follows_curve_unloads_elastically_and_breaks(clamp):
    w, pull = clamp
    k0 = CURVE[0, 1] * AREA / CURVE[0, 0]
    # loading through every point of the curve and between them
    for eps in [0.001, 0.0019, 0.01, 0.0192, 0.03, 0.05]:
        assert pull(eps) == pytest.approx(envelope(eps), rel=1e-9)
    # unload: elastic with the initial stiffness from the plastic strain left at eps = 0.05
    plastic = 0.05 - envelope(0.05) / k0
    assert w.wires.state()["plastic_strain"][0] == pytest.approx(plastic, rel=1e-9)
    assert 0.048 > plastic
    for eps in [0.0495, 0.048]:
        assert pull(eps) == pytest.approx(k0 * (eps - plastic), rel=1e-9)
    assert pull(plastic - 0.001) == 0.0  # slack below the plastic strain: tension only
    # reload: elastic again until the curve, then on it
    assert pull(0.0495) == pytest.approx(k0 * (0.0495 - plastic), rel=1e-9)
    assert pull(0.2) == pytest.approx(envelope(0.2), rel=1e-9)
    assert pull(0.3499) == pytest.approx(envelope(0.3499), rel=1e-9)
    assert not w.wires.state()["broken"][0]
    # rupture past the last point, and it stays broken
    assert pull(0.351) == 0.0
    assert w.wires.state()["broken"][0]
    ruptures = w.wires.drain_ruptures()
    assert len(ruptures) == 1 and ruptures[0][0] == 0 and ruptures[0][5] == pytest.approx(0.351)
    assert pull(0.1) == 0.0


def test_stiffening_curve_is_followed_and_unloads_along_its_steepest_slope(clamp):
    """On the clamp's World reset to a wire of another curve (World.reset loads the curves:
    another wire product is not another layout, and compiles nothing)."""
    curve = np.array([[0.1, 765.0], [0.15, 5587.5], [0.25, 8812.5], [0.387, 11700.0]])  # strain, N
    b = ModelBuilder()
    b.set_gravity([0, 0, 0])
    nodes = b.add_nodes("n", [[0, 0, 0], [L0, 0, 0]], radius=0.005, masses=1e-3, fixed=[True, True])
    b.add_wires([nodes], curve=b.add_curve(curve[:, 0], curve[:, 1]))
    w = clamp[0]
    w.reset(b.finalize())

    def pull(strain):
        w.set_body_position(1, [L0 * (1 + strain), 0, 0])
        w.step(1)
        return float(w.wires.state()["tension"][0])

    on_curve = lambda eps: np.interp(eps, np.concatenate([[0], curve[:, 0]]),  # noqa: E731
                                     np.concatenate([[0], curve[:, 1]]))
    for eps in [0.05, 0.1, 0.12, 0.15, 0.2]:
        assert pull(eps) == pytest.approx(on_curve(eps), rel=1e-9)
    k0 = (5587.5 - 765.0) / 0.05  # the steepest segment
    plastic = 0.2 - on_curve(0.2) / k0
    assert pull(0.19) == pytest.approx(k0 * (0.19 - plastic), rel=1e-9)
    assert pull(0.3) == pytest.approx(on_curve(0.3), rel=1e-9)
