"""tdem.fieldpool: a World built after one of the same layout is gone takes that World's fields
(and so Taichi's compiled kernels), and starts exactly as a World on new fields does.

The pool's matching is checked on bare fields (no kernel compiles); the World on the small
verification drapery with air drag on (bodies, spheres, facets, wires, block-wire and wire-slope
contacts, an effect's fields): a World of a different Model of the same layout, stepped so every
field holds its own values, hands its fields to a World of the first Model, which must then hold,
field for field, what a World on new fields held after construction and after stepping (and
has taken the other World's compiled kernels, tdem.kernel_reuse, without tracing them).
"""

import gc
from pathlib import Path

import numpy as np
import pytest
import taichi as ti

from tdem import fieldpool, kernel_reuse

SCEN = Path(__file__).resolve().parents[1] / "scenarios" / "verification" / "drapery_small.yaml"


class Owner:
    """A stand-in owner: allocates fields of the given (kind, shape) requests in its scope."""

    def __init__(self, requests, layout=()):
        with fieldpool.owned_by(self, layout) as scope:
            self.fields = [fieldpool.field(ti.f64, shape=s) if kind == "scalar"
                           else fieldpool.vector_field(3, ti.f64, shape=s) for kind, s in requests]
        self.reused = scope.reused


class OtherOwner(Owner):
    pass


@pytest.fixture
def pool_put_back():
    """The pool as it was before the test, afterwards: clear() forgets every set, and the other
    tests' Worlds in this process would otherwise compile again (the small drapery's in
    test_state.py did, ~9 s of CPU)."""
    gc.collect()  # owners gone but not yet collected (reference cycles) hand their sets back first
    saved = list(fieldpool._free), fieldpool._generation, dict(fieldpool._in_use)
    yield
    gc.collect()
    fieldpool._free[:], fieldpool._generation = saved[0], saved[1]
    fieldpool._in_use.clear()
    fieldpool._in_use.update(saved[2])


def test_a_gone_owners_fields_go_to_the_next_owner_of_its_class_and_layout(pool_put_back):
    layout = [("scalar", 4), ("vector", 4), ("scalar", ())]
    a = Owner(layout)
    alive = Owner(layout)  # a live owner's fields are never handed on
    assert not alive.reused and not set(map(id, alive.fields)) & set(map(id, a.fields))
    held = list(a.fields)  # alive, so that no new field can take one of their ids
    ids = [id(f) for f in held]
    del a
    gc.collect()
    assert [id(f) for f in OtherOwner(layout).fields] != ids  # another class: its own fields
    assert not Owner(layout, layout=("another",)).reused  # another layout: the same
    b = Owner(layout)
    assert b.reused and [id(f) for f in b.fields] == ids
    del b
    gc.collect()
    partly = fieldpool.stats["partly"]
    c = Owner([("scalar", 4), ("vector", 5), ("scalar", ())])  # the same start, then not
    assert c.reused and fieldpool.stats["partly"] == partly + 1 and id(c.fields[0]) == ids[0] and id(c.fields[1]) not in ids and id(c.fields[2]) not in ids
    del c
    gc.collect()
    d = Owner([("scalar", 5)] + layout[1:])  # a first request that differs takes nothing
    assert not d.reused and not set(map(id, d.fields)) & set(ids)
    fieldpool.clear()  # (Taichi restarted): nothing from before comes back
    del d
    gc.collect()
    assert not Owner([("scalar", 5)] + layout[1:]).reused


def test_a_world_on_a_gone_worlds_fields_is_a_fresh_world():
    import dsl
    from tdem.app.assembly import build_world, create_effects, effect_classes
    from tdem.fieldio import FieldGroup

    def world(overrides):
        c = dsl.compile(dsl.load(SCEN, overrides=["effects={air_drag: {cd: 0.8}}"] + overrides))
        return build_world(c, create_effects(c, effect_classes(c)[0]))

    def fields(w):  # every field, in one kernel launch (one compile for these fields)
        return FieldGroup(w._pool_set.fields).read()

    gc.collect()
    before = dict(fieldpool.stats)
    fresh = world([])
    assert fresh.has_wires and fresh.has_wire_contacts and fresh.effects
    at_start = fields(fresh)
    fresh.step(1500)
    after = fields(fresh)
    del fresh
    gc.collect()
    other = world(["gravity=[0.5,0.3,-11.0]", "groups.drapery.local_damping=0.05",
                   "blocks[0].release.position=[0.3,2.4,8.5]", "contacts.drapery-slope.friction_deg=20",
                   "blocks[0].shape.radius=0.3"])  # (a larger block: the wire-contact reach and the cells grow)
    other.step(1500)  # its own values in every field it steps
    assert sum(not np.array_equal(a, b) for a, b in zip(fields(other), after)) > 10
    del other
    gc.collect()
    handed_on = kernel_reuse.stats["reused"]
    again = world([])
    # the Worlds' fields (with their effects' parameters, per body: allocated when bound)
    assert fieldpool.stats["reused"] >= before["reused"] + 2
    # and its compiled kernels, traced for the other Model (tdem.kernel_reuse): what follows checks
    # that nothing of a Model is compiled into them
    assert kernel_reuse.stats["reused"] > handed_on
    start = fields(again)
    assert len(start) == len(at_start)
    differ = [k for k, (a, b) in enumerate(zip(at_start, start)) if not np.array_equal(a, b)]
    assert differ == [], f"fields {differ} of {len(start)} differ from a new World's after construction"
    again.step(1500)
    differ = [k for k, (a, b) in enumerate(zip(after, fields(again))) if not np.array_equal(a, b)]
    assert differ == [], f"fields {differ} of {len(start)} differ from a new World's after 1500 steps"


def _two_nodes(anchored: bool):
    """Two nodes of 10 mm joined by one wire, 1 m apart: both anchored or both free (the same
    layout: the same counts, the anchors are data)."""
    from dsl.builder import ModelBuilder

    b = ModelBuilder()
    b.add_group("drapery")
    curve = b.add_curve([0.35], [1e6])
    nodes = b.add_nodes("n", [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], radius=0.01, masses=0.2,
                        fixed=[anchored, anchored])
    b.add_wires([[nodes[0], nodes[1]]], curve)
    return b.finalize()


def test_a_world_without_anchors_on_the_fields_of_one_with_anchors_packs_none():
    """A World's sample holds the load of its anchors; a World with none, on the fields of a gone
    World with two, must not read the gone World's anchor count (it packed two anchors' forces
    past the end of its sample buffer, and the heap corruption crashed the process at exit)."""
    from tdem import World

    anchored = World(_two_nodes(True), dt=1e-4)
    assert len(anchored.anchor_bodies) == 2
    assert anchored.take_snapshot()["anchor_forces"].shape == (2, 3)
    del anchored
    gc.collect()
    reused = fieldpool.stats["reused"]
    free = World(_two_nodes(False), dt=1e-4)
    assert fieldpool.stats["reused"] == reused + 1  # it took the anchored World's fields
    assert len(free.anchor_bodies) == 0 and free._snapshot.anchor_count[None] == 0
    assert free.take_snapshot()["anchor_forces"].shape == (0, 3)


def test_a_world_built_after_a_command_kept_one_of_its_layout_takes_its_fields():
    """A World built directly (a script, a test) while a tdem.app WorldCache keeps one of its
    layout for the next command: the cache lets its World go (a pool keeper) and the new World
    takes its fields, with their compiled kernels, instead of compiling its own beside it."""
    import dsl
    from tdem.app.assembly import WorldCache, build_world, create_effects, effect_classes

    c = dsl.compile(dsl.load(SCEN.parent / "normal_impact.yaml"))
    classes = effect_classes(c)[0]
    cache = WorldCache()
    kept, _ = cache.get(c, classes)  # as a command keeps it
    ids = [id(f) for f in kept._pool_set.fields]
    owner = kept._pool_set.owner
    # Worlds of this layout that other keepers hold (an earlier command of this process: the
    # suite run in one process, -n 0) would be let go with this one and, older, taken first
    for keeper in [k for k in fieldpool._keepers if k is not cache]:
        keeper.let_go(owner)
    del kept
    gc.collect()
    assert len(cache) == 1
    # sets of this layout that earlier tests in this process left free would be taken first
    parked = [s for s in fieldpool._free if s.owner == owner]
    fieldpool._free[:] = [s for s in fieldpool._free if s.owner != owner]
    try:
        before = dict(fieldpool.stats)
        built = build_world(c, create_effects(c, classes))
        assert fieldpool.stats["reused"] == before["reused"] + 1 and fieldpool.stats["new"] == before["new"]
        assert [id(f) for f in built._pool_set.fields] == ids and len(cache) == 0
        assert not cache.let_go(built._pool_set.owner)  # nothing kept: nothing to let go
    finally:
        fieldpool._free.extend(parked)
