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


def test_bodies_that_cannot_touch_list_no_pairs():
    """A Model whose bodies cannot touch (one body: spheres of one clump never touch; or no
    contact law between their groups) compiles its stepping and rebuild without the sphere pairs
    (tdem.broadphase has_pairs); the physics tests of one block on a slope run such Worlds, the
    pile's Worlds above the pair passes, and benchmarks/contact_digest.py gives the same digests
    with and without (the one-block highwall and normal impact among them)."""
    from tdem.broadphase import bodies_may_touch

    two = ModelBuilder()
    two.set_contact("block", "floor", kn=1e6)
    two.add_sphere("b0", 0.1, density=2650, position=(0.0, 0.0, 0.5), group="block")
    assert not bodies_may_touch(two.finalize())  # one body
    two.add_sphere("b1", 0.1, density=2650, position=(1.0, 0.0, 0.5), group="block")
    assert not bodies_may_touch(two.finalize())  # two blocks, no block-block law
    two.set_contact("block", "block", kn=1e6)
    assert bodies_may_touch(two.finalize())


def test_facet_bins_enter_each_facet_in_every_cell_its_inflated_box_overlaps():
    """tdem.topology.bin_facets: each facet is entered once in every cell of `cell_size` that its
    bounding box grown by `reach` overlaps, facet after facet (cells in i, j, k order), and the
    entries are sorted by bucket (stably) with each bucket's start and count: checked against a
    loop over the facets on 200 random triangles of mixed sizes."""
    from tdem.topology import bin_facets, cell_hash

    rng = np.random.default_rng(7)
    v = rng.uniform(-4.0, 4.0, (150, 3))
    t = rng.integers(0, len(v), (200, 3))
    cell, reach = 0.9, 0.25
    bins = bin_facets(v, t, cell, reach)
    cells, facets = [], []
    for f, tri in enumerate(v[t]):
        lo = np.floor((tri.min(axis=0) - reach) / cell).astype(int)
        hi = np.floor((tri.max(axis=0) + reach) / cell).astype(int)
        for i in range(lo[0], hi[0] + 1):
            for j in range(lo[1], hi[1] + 1):
                for k in range(lo[2], hi[2] + 1):
                    cells.append((i, j, k))
                    facets.append(f)
    cells, facets = np.array(cells, np.int32), np.array(facets, np.int32)
    order = np.argsort(cell_hash(cells, bins.table_size), kind="stable")
    assert bins.table_size >= 2 * len(facets)
    assert np.array_equal(bins.entry_cell, cells[order]) and np.array_equal(bins.entry_facet, facets[order])
    h = cell_hash(bins.entry_cell, bins.table_size)
    for b in np.unique(h):
        assert np.all(h[bins.bucket_start[b]:bins.bucket_start[b] + bins.bucket_count[b]] == b)
    assert bins.bucket_count.sum() == len(facets)


def test_a_pile_renumbered_by_cell_is_the_same_pile_with_nearer_partners(piles):
    """tdem.cell_order on the pile, its spheres first shuffled: the serial World reset to the
    shuffled Model and to the cell-sorted one (the same layout: the module's compiled kernels)
    steps the same pile, body for body by name, to round-off (forces are summed in another order);
    and in the sorted numbering a listed pair's two spheres are much nearer in index, which is
    what the sort is for. The World is left as the fixture made it."""
    from tdem.cell_order import renumber_bodies, sorted_by_cell

    w = piles[0]
    model = w.model
    shuffled = renumber_bodies(model, np.random.default_rng(5).permutation(model.body_count))
    cells = sorted_by_cell(shuffled.model)
    runs = {}
    for name, m, to_original in (("shuffled", shuffled.model, shuffled.order),
                                 ("sorted", cells.model, shuffled.order[cells.order])):
        w.reset(m)
        owner, partner = w.grid.pairs()
        spread = float(np.median(partner - owner))
        w.step(STEPS)
        pos = np.empty((model.body_count, 3))
        pos[to_original] = w.body_state()["position"]
        assert m.body_names == [model.body_names[b] for b in to_original]
        runs[name] = pos, spread, w.contact_count()
    w.reset(model)
    w.step(STEPS)
    ref = w.body_state()["position"]
    for pos, spread, contacts in runs.values():  # (the same positions to ~1e-16 m when written)
        assert np.abs(pos - ref).max() < 1e-12 and contacts == w.contact_count()
    # a listed pair's index distance, median: 67.5 shuffled, 6 sorted (when written)
    assert runs["sorted"][1] < 0.2 * runs["shuffled"][1]


def test_the_skin_changes_the_rebuilds_and_not_one_bit_of_the_run(piles):
    """A listed pair apart adds nothing, each touching pair is listed at any skin (a sphere moves
    less than half of it between builds), rows are sorted and springs carried by partner: the
    pile falling through a narrower skin (a quarter, loaded into the same fields:
    Broadphase.load_geometry) is rebuilt more often and steps to the same state bit for bit
    (benchmarks/bench_skin.py times the trade). The World is left as the fixture made it."""
    w = piles[0]
    grid = w.grid
    wide = grid.skin
    expected, rebuilds = _state(w), grid.stats()["rebuilds"]
    runs = []
    for skin in (0.25 * wide, wide):
        grid.load_geometry(w.model, grid.cell_size, skin)
        w.reset()
        w.step(STEPS)
        runs.append((_state(w), grid.stats()["rebuilds"], grid.stats()["pairs"]))
    (narrow, narrow_rebuilds, narrow_pairs), (again, again_rebuilds, again_pairs) = runs
    assert np.array_equal(again, expected) and again_rebuilds == rebuilds
    assert np.array_equal(narrow, expected)
    assert narrow_rebuilds > 2 * rebuilds and narrow_pairs < again_pairs
