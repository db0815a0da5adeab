"""World.state() / World.load_state(): everything that evolves, as numpy arrays.

Run, save, run on; load, run on: the two continuations are the same bit for bit (every state
array, the clock). A clump bouncing on a tessellated slope (facet contact histories across facet
boundaries, sphere-pair springs between two blocks) and a drapery (wires with plastic strain,
block-wire contacts) are checked; reset equals a fresh World; a state saved to .npz reloads."""

from pathlib import Path

import numpy as np
import pytest

import dsl
from tdem.state import State

ROOT = Path(__file__).resolve().parents[1]


def _world(name, overrides=()):
    from tdem.app.assembly import assemble

    return assemble(ROOT / "scenarios" / "verification" / name, overrides, arch=None)


def _same(a: State, b: State):
    assert (a.time, a.step_count, a.parity) == (b.time, b.step_count, b.parity)
    assert a.arrays.keys() == b.arrays.keys()
    for k in a.arrays:
        assert np.array_equal(a.arrays[k], b.arrays[k], equal_nan=True), k


@pytest.fixture(scope="module")
def two_blocks():
    """Two clumps dropped onto the tessellated slope, one onto the other (pair springs too)."""
    a = _world("tessellated_drop.yaml")
    return a


def test_round_trip_is_bit_for_bit(two_blocks, tmp_path):
    w = two_blocks.world
    w.reset()
    w.step(1500)  # into the first contacts
    saved = w.state()
    path = saved.save(tmp_path / "s.npz")
    w.step(1500)
    first = w.state()
    assert first.step_count == 3000 and w.contact_count() >= 0

    w.reset()
    w.step(7)  # somewhere else entirely
    w.load_state(State.load(path))
    _same(w.state(), saved)
    w.step(1500)
    _same(w.state(), first)


def test_reset_is_a_fresh_world(two_blocks):
    from tdem.world import World

    w = two_blocks.world
    w.reset()
    w.step(500)
    w.reset()
    fresh = World(w.model, dt=w.dt)
    _same(w.state(), fresh.state())


def test_reset_to_larger_spheres_is_a_fresh_world_of_them(two_blocks):
    """The grid's cell size and Verlet skin follow the spheres (fields, not constants compiled
    in): a World reset to a Model whose spheres are smaller runs it exactly as a fresh World of
    that Model does, and the two, reset to a Model of larger spheres, run it alike (one from the
    other's grid, one from its own: a reset replaces the grid whole)."""
    from dataclasses import replace

    from tdem.world import World

    w = two_blocks.world
    own = w.model
    cell = w.grid.cell_size
    smaller = replace(own, sphere_radius=own.sphere_radius * 0.8)
    larger = replace(own, sphere_radius=own.sphere_radius * 1.25)
    try:
        assert w.layout_mismatch(smaller) is None and w.layout_mismatch(larger) is None
        w.reset(smaller)
        assert w.grid.cell_size == pytest.approx(cell * 0.8)
        w.step(800)
        fresh = World(smaller, dt=w.dt)
        fresh.step(800)
        _same(w.state(), fresh.state())
        for world in (w, fresh):
            world.reset(larger)
            world.step(800)
        assert w.grid.cell_size == fresh.grid.cell_size == pytest.approx(cell * 1.25)
        _same(w.state(), fresh.state())
        del fresh
    finally:
        w.reset(own)
    assert w.grid.cell_size == cell


def test_state_of_another_time_step_is_refused(two_blocks):
    w = two_blocks.world
    s = w.state()
    s.dt = w.dt * 2
    with pytest.raises(ValueError, match="dt"):
        w.load_state(s)


def test_drapery_state_round_trip(small_drapery):
    """The small verification drapery (wires, anchors, block-wire contacts): after its install
    (conftest.small_drapery), a block lands in the mesh; continuing from a state saved mid-impact
    is bit for bit."""
    w = small_drapery.world
    w.load_state(small_drapery.installed)
    assert w.has_wires and w.has_wire_contacts
    w.step(2000)
    saved = w.state()
    assert "wires.plastic_strain" in saved.arrays and "wire_contacts.shear" in saved.arrays
    w.step(2000)
    first = w.state()
    w.load_state(saved)
    w.step(2000)
    _same(w.state(), first)


@pytest.mark.parametrize("parallel", [False, True])
def test_field_group_loads_reads_and_fills_every_entry(parallel):
    """The one-launch field copies, in their CPU form (one serial task, a loop per shape over
    the entries of all its fields) and in their GPU form (a parallel loop per field, run here on
    the CPU's threads): every entry of 0-d, 1-d, 2-d and vector fields, integers and floats,
    several of one shape (one of them in 35 fields: two runs of a shape's loop), goes in and
    comes back where it belongs."""
    import taichi as ti

    from tdem.fieldio import FieldGroup

    fields = [ti.field(ti.f64, shape=()), ti.field(ti.i32, shape=7), ti.field(ti.f64, shape=(3, 5)),
              ti.Vector.field(3, ti.f64, shape=(4, 2)), ti.Vector.field(3, ti.f64, shape=()),
              ti.field(ti.f64, shape=7), ti.Vector.field(2, ti.i32, shape=(3, 5)), ti.field(ti.i32, shape=(4, 2))]
    fields += [ti.field(ti.f64, shape=4) for _ in range(35)]
    fill = [1.5, -1, 2.0, 0.25, 3.0, -2.5, 4, 6] + [0.5 * k for k in range(35)]
    group = FieldGroup(fields, fill=fill, parallel=parallel)
    assert group.parallel is parallel
    assert parallel or len(group.shape_runs) == 6  # 0-d, (7,), (3, 5), (4, 2) and (4,) twice
    rng = np.random.default_rng(7)
    arrays = [np.array(rng.normal()), rng.integers(-50, 50, 7), rng.normal(size=(3, 5)),
              rng.normal(size=(4, 2, 3)), rng.normal(size=3), rng.normal(size=7),
              rng.integers(-50, 50, (3, 5, 2)), rng.integers(-50, 50, (4, 2))]
    arrays += [rng.normal(size=4) for _ in range(35)]
    group.load(arrays)
    # every field of other shapes, and of the 35 the ends of both runs of their loop, by Taichi's own read
    for k in list(range(8)) + [8, 8 + 31, 8 + 32, len(fields) - 1]:
        assert np.array_equal(fields[k].to_numpy(), arrays[k]), k
    for got, a in zip(group.read(), arrays):
        assert np.array_equal(got, a)
    group.fill()
    for got, value in zip(group.read(), fill):
        assert np.all(got == value)
