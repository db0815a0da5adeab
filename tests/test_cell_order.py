"""Bodies renumbered in the Z order of their cells (tdem.cell_order): the Z-order key against a
bit-by-bit interleave, an order that depends only on where the bodies are, a renumbered Model that
is the same world (names, clumps, wires, state) and maps back exactly. The World on a renumbered
pile is checked in tests/test_broadphase.py, on that module's compiled pile."""

import numpy as np
import pytest

from dsl import ModelBuilder
from tdem.cell_order import MORTON_BITS, cell_order, morton_keys, renumber_bodies, sorted_by_cell
from tdem.model import fields_with


def _interleaved(c) -> int:
    key = 0
    for bit in range(MORTON_BITS):
        for axis in range(3):
            key |= ((int(c[axis]) >> bit) & 1) << (3 * bit + axis)
    return key


def test_morton_keys_interleave_the_bits_of_x_y_and_z():
    rng = np.random.default_rng(1)
    cells = np.concatenate([rng.integers(0, 1 << MORTON_BITS, (200, 3)), [[0, 0, 0], [(1 << MORTON_BITS) - 1] * 3,
                                                                          [1, 0, 0], [0, 1, 0], [0, 0, 1]]])
    assert morton_keys(cells).tolist() == [_interleaved(c) for c in cells]
    with pytest.raises(ValueError):
        morton_keys([[0, 0, 1 << MORTON_BITS]])


@pytest.mark.parametrize("curve", ["rows", "z"])
def test_the_order_depends_only_on_where_the_bodies_are(curve):
    """A lattice, one point per cell, given in any order comes out as the same sequence of points:
    row by row (x fastest, then y, then z) for ``rows``, and for ``z`` with the eight points of a
    2 x 2 x 2 block of cells consecutive."""
    g = np.stack(np.meshgrid(*[np.arange(8)] * 3, indexing="ij"), -1).reshape(-1, 3) * 0.1 + 0.05
    shuffled = g[np.random.default_rng(2).permutation(len(g))]
    ordered = shuffled[cell_order(shuffled, 0.1, curve)]
    assert np.array_equal(g[cell_order(g, 0.1, curve)], ordered)
    cells = np.floor(ordered / 0.1).astype(int)
    if curve == "rows":
        assert np.array_equal(cells, np.stack(np.meshgrid(*[np.arange(8)] * 3, indexing="ij"), -1)
                              .reshape(-1, 3)[:, ::-1])
    else:
        blocks = cells[:64].reshape(8, 8, 3) // 2
        assert all((b == b[0]).all() for b in blocks)
    with pytest.raises(ValueError):
        cell_order(g, 0.0, curve)


def _clumps_and_wires():
    """Spheres, a two-sphere clump and three nodes joined by two wires, in no spatial order."""
    mb = ModelBuilder()
    mb.set_contact("rock", "rock", kn=1e6)
    mb.add_sphere("far", 0.1, density=2000, position=(5.0, 0.0, 0.0), group="rock")
    mb.add_body("clump", [[0.0, 0.0, 0.0, 0.1], [0.15, 0.0, 0.0, 0.08]], density=2000, position=(0.0, 0.0, 1.0),
                group="rock")
    nodes = mb.add_nodes("n", [[3.0, 0.0, 0.0], [0.5, 0.0, 0.0], [2.0, 0.0, 0.0]], radius=0.05, masses=[1.0] * 3)
    mb.add_sphere("near", 0.1, density=2000, position=(0.0, 0.0, 0.0), velocity=(1.0, 2.0, 3.0), group="rock")
    mb.add_wires([[nodes[0], nodes[1]], [nodes[1], nodes[2]]], mb.add_curve([0.01, 0.02], [1e3, 2e3]))
    return mb.finalize()


def test_a_renumbered_model_is_the_same_world_and_maps_back():
    m = _clumps_and_wires()
    r = sorted_by_cell(m, cell_size=0.5)
    assert r.order.tolist() != list(range(m.body_count))  # the test would show nothing otherwise
    n = r.model
    name = {b: m.body_names[b] for b in range(m.body_count)}
    new = {nm: k for k, nm in enumerate(n.body_names)}
    for b in range(m.body_count):  # each body keeps its name, state and spheres
        k = new[name[b]]
        assert r.inverse[b] == k and r.order[k] == b
        for f in fields_with(per=("body",)):
            if f not in ("body_names", "body_sphere_start"):
                assert np.array_equal(getattr(n, f)[k], getattr(m, f)[b]), f
        s0, s1 = m.body_sphere_start[b], m.body_sphere_start[b] + m.body_sphere_count[b]
        t0 = n.body_sphere_start[k]
        assert np.array_equal(n.sphere_radius[t0:t0 + s1 - s0], m.sphere_radius[s0:s1])
        assert np.array_equal(n.sphere_offset[t0:t0 + s1 - s0], m.sphere_offset[s0:s1])
        assert (n.sphere_body[t0:t0 + s1 - s0] == k).all()
    # every wire links the same two bodies
    assert [[n.body_names[i] for i in w] for w in n.wire_nodes] == [[m.body_names[i] for i in w] for w in m.wire_nodes]
    assert np.array_equal(r.to_original(n.body_position), m.body_position)
    assert np.array_equal(r.to_renumbered(m.body_velocity), n.body_velocity)
    # the inverse renumbering gives the Model back, field for field
    back = renumber_bodies(n, r.inverse).model
    for f in fields_with():
        a, b = getattr(back, f), getattr(m, f)
        assert (np.array_equal(a, b) if isinstance(a, np.ndarray) else a == b), f
    with pytest.raises(ValueError):
        renumber_bodies(m, [0] * m.body_count)
