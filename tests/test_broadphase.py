"""The broad phase's pair lists (tdem.broadphase): one record per sphere pair within reach, rows
sorted by partner, partner lists in owner order, and the same lists and the same run bit for bit
whether the rebuild runs serially or in parallel (where threads fill lists in an order of their
own and the lists are sorted afterwards)."""

import numpy as np
import pytest

from dsl import ModelBuilder

RADIUS = 0.05  # m
SIDE, LAYERS = 6, 6  # a 6 x 6 x 6 lattice of spheres
STEPS = 1500  # 0.15 s at dt = 1e-4 s: the lattice falls into a pile


def _pile():
    """216 spheres on a jittered lattice (gap 0.1 r) in an open box of 10 triangles: they fall
    onto the floor and each other, so the lists are rebuilt many times while pairs come and go."""
    mb = ModelBuilder()
    mb.set_contact("grain", "grain", kn=1e5, friction_deg=30, restitution=0.5)
    mb.set_contact("grain", "wall", kn=1e5, friction_deg=30, restitution=0.5)
    s = 2.1 * RADIUS
    lx = SIDE * s
    h = LAYERS * s + 4 * RADIUS
    v = np.array([[0, 0, 0], [lx, 0, 0], [lx, lx, 0], [0, lx, 0],
                  [0, 0, h], [lx, 0, h], [lx, lx, h], [0, lx, h]], float)
    t = np.array([[0, 1, 2], [0, 2, 3], [0, 4, 5], [0, 5, 1], [1, 5, 6], [1, 6, 2],
                  [2, 6, 7], [2, 7, 3], [3, 7, 4], [3, 4, 0]])
    mb.add_facets(v, t, group="wall")
    rng = np.random.default_rng(7)
    for k in range(SIDE * SIDE * LAYERS):
        ix, iy, iz = k % SIDE, (k // SIDE) % SIDE, k // (SIDE * SIDE)
        centre = np.array([(ix + 0.5) * s, (iy + 0.5) * s, 2 * RADIUS + iz * s])
        centre += rng.uniform(-0.05 * RADIUS, 0.05 * RADIUS, 3)
        mb.add_sphere(f"g{k}", RADIUS, density=2650, position=tuple(centre), group="grain")
    return mb.finalize()


def _state(world):
    s = world.body_state()
    e = world.energy()
    return np.concatenate([s["position"].ravel(), s["velocity"].ravel(), s["angular_velocity"].ravel(),
                           [e[k] for k in sorted(e)]])


@pytest.fixture(scope="module")
def piles():
    """The pile stepped by a serial World and by a parallel one (one launch per step, the
    rebuild's loops on all threads)."""
    import tdem

    model = _pile()
    serial = tdem.World(model, dt=1e-4, parallel_threshold=10 ** 9)
    parallel = tdem.World(model, dt=1e-4, parallel_threshold=0, cpu_team=False)
    assert serial.serial and not parallel.serial
    serial.step(STEPS)
    parallel.step(STEPS)
    return serial, parallel


def test_every_pair_within_reach_is_listed_once_in_sorted_rows(piles):
    w = piles[0]
    w.check()  # no list overflowed
    assert w.grid.stats()["rebuilds"] > 5 and w.contact_count() > 200
    owner, partner = w.grid.pairs()
    S = w.S
    assert np.all(partner > owner)
    key = owner.astype(np.int64) * S + partner
    assert np.all(np.diff(key) > 0)  # sorted by owner, then partner: each pair once
    # exactly the pairs within reach (radii + skin) at the last build, found by brute force
    x = w.grid.reference_pos.to_numpy()[:S]
    i, j = np.triu_indices(S, 1)
    d = x[j] - x[i]
    reach = 2 * RADIUS + w.skin
    near = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2] < reach * reach
    assert np.array_equal(key, i[near].astype(np.int64) * S + j[near])
    _check_partner_lists(w)


def _check_partner_lists(w):
    """Each sphere's partner list holds the pairs in which it is the partner, in owner order."""
    owner, partner = w.grid.pairs()
    start = w.grid.partner_start.to_numpy()[:w.S + 1]
    entries = w.grid.partner_pair.to_numpy()[:start[-1]]
    assert start[-1] == len(owner)
    for sphere in range(w.S):
        pairs = entries[start[sphere]:start[sphere + 1]]
        assert np.array_equal(pairs, np.nonzero(partner == sphere)[0])


def test_parallel_rebuild_gives_the_serial_lists_and_run(piles):
    serial, parallel = piles
    assert np.array_equal(_state(parallel), _state(serial))
    for a, b in zip(parallel.grid.pairs(), serial.grid.pairs()):
        assert np.array_equal(a, b)
    assert parallel.grid.stats()["rebuilds"] == serial.grid.stats()["rebuilds"]
    _check_partner_lists(parallel)


def _clump_on_an_incline(far_body: bool):
    """A three-sphere clump thrown spinning onto a tilted floor of two triangles, with friction
    (it bounces, slides and rolls); with ``far_body`` a fixed sphere 40 m away in a group of its
    own with a contact law against the block: a second body it may touch (the World lists pairs)."""
    mb = ModelBuilder()
    mb.set_contact("block", "floor", kn=2e6, friction_deg=35, restitution=0.4)
    if far_body:
        mb.set_contact("block", "far", kn=2e6, friction_deg=35, restitution=0.4)
    v = np.array([[-3, -3, 0.3], [3, -3, -0.3], [3, 3, -0.3], [-3, 3, 0.3]], float)
    mb.add_facets(v, np.array([[0, 1, 2], [0, 2, 3]]), group="floor")
    mb.add_body("rock", [[0, 0, 0, 0.1], [0.12, 0, 0, 0.08], [0, 0.1, 0.05, 0.07]], density=2650,
                position=(-1.0, 0.2, 0.6), velocity=(2.0, 0.3, -1.0), angular_velocity=(1.0, -4.0, 2.0))
    if far_body:
        mb.add_sphere("far", 0.1, density=2650, position=(40.0, 0.0, 0.5), group="far", fixed=True)
    return mb.finalize()


def test_bodies_that_cannot_touch_leave_the_pairs_out_and_step_as_with_them():
    """A Model whose bodies cannot touch (one body: spheres of one clump never touch; or no
    contact law between their groups) compiles its stepping and rebuild without the sphere pairs
    (tdem.broadphase has_pairs), one without facets without the facet contacts: the clump on the
    incline alone steps bit for bit as beside a second body it may touch, whose World runs the
    pair passes (and finds no pair)."""
    import tdem
    from tdem.broadphase import bodies_may_touch

    two = ModelBuilder()
    two.set_contact("block", "floor", kn=1e6)
    for k in range(2):
        two.add_sphere(f"b{k}", 0.1, density=2650, position=(k, 0.0, 0.5), group="block")
    assert not bodies_may_touch(two.finalize())  # two blocks, no block-block law
    two.set_contact("block", "block", kn=1e6)
    assert bodies_may_touch(two.finalize())

    alone = tdem.World(_clump_on_an_incline(False), dt=2e-5)
    beside = tdem.World(_clump_on_an_incline(True), dt=2e-5)
    assert not alone.grid.has_pairs and alone.grid.has_facets
    assert beside.grid.has_pairs and beside.grid.has_facets
    for w in (alone, beside):
        w.step(30000)  # 0.6 s: bounces, then slides and rolls down the floor
        w.check()
    a, b = alone.body_state(), beside.body_state()
    for key in ("position", "velocity", "angular_velocity", "orientation"):
        assert np.array_equal(a[key][0], b[key][0]), key
    assert alone.grid.stats()["rebuilds"] == beside.grid.stats()["rebuilds"] > 3
    assert beside.grid.stats()["pairs"] == 0
    assert a["position"][0][0] > -0.5  # it moved down the incline (+x)
