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


def _segment_gap(p, u, q, v):
    """Distance between the segments p + s u and q + t v (s, t in [0, 1]), as
    tdem.wire_slope_contacts._segment_segment finds their closest points (numpy, one pair)."""
    r = p - q
    a, e, f, c, b = u @ u, v @ v, v @ r, u @ r, u @ v
    denom = a * e - b * b
    s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > 1e-14 * a * e else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t, s = 0.0, min(max(-c / a, 0.0), 1.0)
    elif t > 1.0:
        t, s = 1.0, min(max((b - c) / a, 0.0), 1.0)
    return np.linalg.norm((p + s * u) - (q + t * v))


def test_each_wire_lists_the_convex_edges_within_reach_in_edge_order():
    """The edges binned into the grid's cells (each wire tests those of its midpoint's cell) give
    every wire the convex edges a pass over all of them finds within its radius plus the skin, in
    edge order: 60 wires of 0.2 m over a corrugated slope of 6 ridges (24 convex edges), half of
    them scattered, half laid across a ridge, as built and after the nodes moved by up to 4 cm and
    the lists were rebuilt."""
    ridges, ny = 6, 4
    xs = np.arange(2 * ridges + 1) * 0.5
    zs = np.where(np.arange(len(xs)) % 2 == 1, 0.3, 0.0)  # ridges at odd x samples
    ys = np.linspace(-1.0, 1.0, ny + 1)
    v = np.array([[x, y, z] for x, z in zip(xs, zs) for y in ys])
    t = []
    for i in range(len(xs) - 1):
        for j in range(ny):
            a, b2, c, d = i * (ny + 1) + j, i * (ny + 1) + j + 1, (i + 1) * (ny + 1) + j, (i + 1) * (ny + 1) + j + 1
            t += [[a, c, d], [a, d, b2]]  # wound up
    t = np.array(t)
    rng = np.random.default_rng(4)
    n = 60
    x0 = rng.uniform(0.1, 5.9, n)
    start = np.column_stack([x0, rng.uniform(-0.9, 0.9, n), np.interp(x0, xs, zs) + rng.uniform(0.0, 0.03, n)])
    turn = rng.uniform(0.0, 2 * np.pi, n)
    end = start + 0.2 * np.column_stack([np.cos(turn), np.sin(turn), rng.uniform(-0.2, 0.2, n)])
    # half of them laid across a ridge (some over the seam of two of its edges), just above it
    across = np.arange(n // 2)
    ridge = 0.5 + rng.integers(0, ridges, len(across)) * 1.0
    y = rng.uniform(-0.9, 0.9, len(across))
    lift = 0.3 + rng.uniform(-0.004, 0.012, len(across))
    start[across] = np.column_stack([ridge - 0.1, y, lift - 0.02])
    end[across] = np.column_stack([ridge + 0.1, y + rng.uniform(-0.1, 0.1, len(across)), lift - 0.02])
    along = across[:8]  # along a ridge over the seam of two of its edges (y = -0.5, 0 or 0.5)
    seam = rng.choice([-0.5, 0.0, 0.5], len(along))
    start[along] = np.column_stack([ridge[:8] + 0.003, seam - 0.1, lift[:8]])
    end[along] = np.column_stack([ridge[:8] - 0.003, seam + 0.1, lift[:8]])
    b = ModelBuilder()
    b.add_group("drapery")
    b.add_facets(v, t, group="slope")
    b.set_contact("drapery", "slope", kn=KN, friction_deg=30)
    nodes = b.add_nodes("n", np.concatenate([start, end]), radius=R, masses=0.1, group="drapery")
    b.add_wires([[nodes[k], nodes[n + k]] for k in range(n)], curve=b.add_curve([0.002, 0.3], [2000.0, 3000.0]))
    w = World(b.finalize(), safety=0.3)
    ws = w.wire_slope
    assert ws.count == ridges * ny
    edge_a, edge_b = ws.edge_a.to_numpy()[:ws.count], ws.edge_b.to_numpy()[:ws.count]
    listed_somewhere = listed_two = 0
    for moved in (False, True):
        if moved:  # the nodes shifted by up to 4 cm, the lists built again
            for k in nodes:
                w.set_body_position(k, w.body_state()["position"][k] + rng.uniform(-0.04, 0.04, 3))
            w.place_spheres_and_rebuild()
        pos = w.body_state()["position"]
        reach = R + w.grid.skin
        lists = ws.candidate.to_numpy()[:n]
        for k in range(n):
            p = pos[nodes[k]]
            u = pos[nodes[n + k]] - p
            near = [e for e in range(ws.count) if _segment_gap(p, u, edge_a[e], edge_b[e] - edge_a[e]) < reach]
            assert list(lists[k]) == near + [-1] * (4 - len(near)), (moved, k)
            listed_somewhere += len(near) > 0
            listed_two += len(near) > 1
    assert listed_somewhere > 20 and listed_two > 4  # (the case tests something)
