"""Wires bear on the slope's convex edges (tdem.wire_slope_contacts).

- Convex edges: of a ridge (two facets folding down, 80 deg each side) the ridge line is found and
  the flat seams of a plane are not.
- A wire of two unequal node masses laid across the ridge, its nodes hanging free in the air on
  either side, comes to rest on the ridge (without the contact it falls through): the ridge
  carries the whole weight (1e-6), each node gets its own weight back by the lever rule (1e-6),
  the wire sits where the rule balances (s = m_b / (m_a + m_b), 1e-3) and sinks into the ridge by
  the spring's overlap (m_a + m_b) g / kn (1 %).
"""

import numpy as np
import pytest

from dsl.builder import ModelBuilder
from tdem import World
from tdem.topology import facet_topology, weld_vertices
from tdem.wire_slope_contacts import convex_edges

KN = 2.0e4  # N/m
R = 0.01  # node radius [m]


def _roof(height=3.0, half_width=0.53, length=2.0):
    """A ridge along y at x = 0, z = 0, faces falling at ~80 deg to x = +-half_width."""
    v = np.array([[0, -length / 2, 0], [0, length / 2, 0], [half_width, -length / 2, -height],
                  [half_width, length / 2, -height], [-half_width, -length / 2, -height],
                  [-half_width, length / 2, -height]], float)
    t = np.array([[0, 2, 3], [0, 3, 1], [0, 1, 5], [0, 5, 4]])
    return v, t


def test_convex_edges_of_a_ridge_and_a_plane():
    v, t = _roof()
    tri = v[t]
    assert np.all(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])[:, 2] > 0)  # up and out
    topo = facet_topology(weld_vertices(v, t), len(v))
    edges, _ = convex_edges(v, t, topo.edges, topo.edge_facet_start, topo.edge_facets, np.ones(4, bool))
    assert sorted(map(tuple, np.sort(topo.edges[edges], axis=1))) == [(0, 1)]
    plane = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    pt = np.array([[0, 1, 2], [0, 2, 3]])
    topo = facet_topology(pt, 4)
    edges, _ = convex_edges(plane, pt, topo.edges, topo.edge_facet_start, topo.edge_facets, np.ones(2, bool))
    assert len(edges) == 0


def _wire_on_ridge(masses, edge_contact=True):
    v, t = _roof()
    b = ModelBuilder()
    b.add_group("drapery", local_damping=0.3)
    if edge_contact:
        b.add_facets(v, t, group="slope")
        b.set_contact("drapery", "slope", kn=KN, friction_deg=30)
    s = masses[1] / sum(masses)  # where the ridge balances the wire
    ends = np.array([[-s, 0.1, R], [1.0 - s, 0.1, R]])
    nodes = b.add_nodes("n", ends, radius=R, masses=np.array(masses), group="drapery")
    b.add_wires([nodes], curve=b.add_curve([0.002, 0.3], [2000.0, 3000.0]))
    return World(b.finalize(), safety=0.3), nodes, s


def test_a_wire_rests_on_a_ridge_by_the_lever_rule():
    masses = (0.3, 0.1)
    w, nodes, s = _wire_on_ridge(masses)
    w.step(int(3.0 / w.dt))
    pos = w.body_state()["position"][nodes]
    load = w.body_loads()[nodes, 2]
    weight = np.array(masses) * 9.81
    print("loads", load, "weights", weight, "heights", pos[:, 2])
    assert load.sum() == pytest.approx(weight.sum(), rel=1e-6)
    assert load == pytest.approx(weight, rel=1e-6)
    # the ridge at x = 0 sits at s along the wire, and the wire sinks into it by the overlap
    at = -pos[0, 0] / (pos[1, 0] - pos[0, 0])
    assert at == pytest.approx(s, abs=1e-3)
    assert R - np.interp(0.0, pos[:, 0], pos[:, 2]) == pytest.approx(weight.sum() / KN, rel=0.01)
    assert np.abs(w.body_state()["velocity"][nodes]).max() < 1e-6


def test_without_the_slope_the_wire_falls():
    w, nodes, _ = _wire_on_ridge((0.3, 0.1), edge_contact=False)
    w.step(int(0.2 / w.dt))
    assert w.body_state()["position"][nodes, 2].max() < -0.1
