"""tdem.kernel_reuse: an object that would trace the same kernel code on the same fields takes a
gone object's compiled kernel instance (no trace); one that differs in anything its kernel could
read (a Python value, a field, an array, a function's closure) traces its own.

The fingerprints on plain objects (no kernel compiles); the hand-over on a small data-oriented
class whose kernel bakes a Python value in, on fields from tdem.fieldpool (two tiny kernels). The
World-level check, a World on a gone World's fields with its kernels handed on holding exactly what
a fresh World holds, is test_fieldpool.py's."""

import gc
from pathlib import Path

import numpy as np
import taichi as ti

from tdem import fieldpool, kernel_reuse
from tdem.kernel_reuse import fingerprint


class Plain:
    def __init__(self, **attrs):
        self.__dict__.update(attrs)


class Clocked(Plain):
    _host_state = ("time",)


class Cache:
    _host_only = True

    def __init__(self, v):
        self.v = v


def test_fingerprints_follow_everything_an_object_reaches():
    base = dict(n=3, x=0.1, flag=True, name="a", shape=(2, 3), arr=np.arange(4.0), child=Plain(k=1))
    a = fingerprint(Plain(**base))
    assert a is not None and a == fingerprint(Plain(**base)) and hash(a) == hash(fingerprint(Plain(**base)))
    for change in (dict(n=4), dict(x=0.1 + 1e-16), dict(flag=False), dict(name="b"), dict(shape=(3, 2)),
                   dict(arr=np.arange(4.0) + [0, 0, 0, 1e-12]), dict(arr=np.arange(4)), dict(child=Plain(k=2)),
                   dict(extra=None)):
        assert fingerprint(Plain(**{**base, **change})) != a, change
    assert fingerprint(Plain(n=True)) != fingerprint(Plain(n=1))  # a bool is not an int

    def closure(k):
        return lambda x: x * k
    assert fingerprint(Plain(f=closure(2))) == fingerprint(Plain(f=closure(2)))
    assert fingerprint(Plain(f=closure(2))) != fingerprint(Plain(f=closure(3)))  # a closure's value
    assert fingerprint(Plain(f=lambda x: x)) != fingerprint(Plain(f=lambda x: x))  # another code object

    shared = Plain(k=1)  # the same object twice is not two equal objects
    assert fingerprint(Plain(a=shared, b=shared)) != fingerprint(Plain(a=Plain(k=1), b=Plain(k=1)))
    cyclic = Plain()
    cyclic.me = cyclic
    assert fingerprint(cyclic) is not None

    assert fingerprint(Clocked(time=0.0, n=1)) == fingerprint(Clocked(time=5.0, n=1))  # host state
    assert fingerprint(Clocked(time=0.0, n=1)) != fingerprint(Plain(time=0.0, n=1))  # the class counts
    assert fingerprint(Plain(c=Cache(1))) == fingerprint(Plain(c=Cache(2)))  # a host-only object
    assert fingerprint(Plain(o=object())) is None  # a value it cannot read: Taichi's own key


def test_fields_count_by_identity():
    a, b = ti.field(ti.f64, shape=3), ti.field(ti.f64, shape=3)
    v = ti.Vector.field(3, ti.f64, shape=2)
    assert fingerprint(Plain(f=a)) == fingerprint(Plain(f=a))
    assert fingerprint(Plain(f=a)) != fingerprint(Plain(f=b))
    assert fingerprint(Plain(f=[a, v])) != fingerprint(Plain(f=[v, a]))


@ti.data_oriented
class Scaler:
    """out[i] = scale * x[i]: ``scale`` a Python float compiled into the kernel."""

    _kernel_reuse = True

    def __init__(self, scale: float):
        with fieldpool.owned_by(self, ("test_kernel_reuse",)):
            self.x = fieldpool.field(ti.f64, shape=4)
            self.out = fieldpool.field(ti.f64, shape=4)
        self.scale = scale
        self.x.from_numpy(np.arange(4.0))

    @ti.kernel
    def apply(self):
        for i in range(4):
            self.out[i] = self.scale * self.x[i]


def _instances():
    return len(Scaler.apply._primal.compiled_kernels)


def test_a_kernel_is_handed_on_only_to_an_object_that_would_trace_the_same_code():
    assert kernel_reuse.install() and kernel_reuse.enabled
    gc.collect()
    first = Scaler(2.0)
    first.apply()
    assert first.out.to_numpy().tolist() == [0.0, 2.0, 4.0, 6.0]
    compiled, reused = _instances(), kernel_reuse.stats["reused"]
    del first
    gc.collect()

    again = Scaler(2.0)  # the same fields (the pool's) and the same value: the same code
    again.apply()
    assert kernel_reuse.stats["reused"] == reused + 1 and _instances() == compiled
    assert again.out.to_numpy().tolist() == [0.0, 2.0, 4.0, 6.0]
    del again
    gc.collect()

    other = Scaler(3.0)  # the same fields, another value compiled in: traced anew, and right
    other.apply()
    assert kernel_reuse.stats["reused"] == reused + 1 and _instances() == compiled + 1
    assert other.out.to_numpy().tolist() == [0.0, 3.0, 6.0, 9.0]

    alive = Scaler(3.0)  # the same value on new fields (the first set is in use): its own instance
    alive.x.from_numpy(np.ones(4))
    alive.apply()
    assert _instances() == compiled + 2 and alive.out.to_numpy().tolist() == [3.0] * 4
    assert other.out.to_numpy().tolist() == [0.0, 3.0, 6.0, 9.0]


def test_switched_off_every_object_traces_its_own():
    gc.collect()
    first = Scaler(5.0)
    first.apply()
    compiled = _instances()
    del first
    gc.collect()
    kernel_reuse.enabled = False
    try:
        again = Scaler(5.0)
        again.apply()
        assert _instances() == compiled + 1
        assert again.out.to_numpy().tolist() == [0.0, 5.0, 10.0, 15.0]
    finally:
        kernel_reuse.enabled = True


def test_a_world_of_another_model_on_handed_on_kernels_steps_as_one_that_traced_its_own():
    """Nothing of a Model is compiled into a World's kernels: a World of another gravity, stiffness,
    friction, restitution, release and ball radius (the grid's cell and skin follow it) on the
    kernels a gone World traced steps exactly as a World of its Model that traced its own (on
    other fields, so that both are alive)."""
    import dsl
    from tdem.app.assembly import build_world

    scenario = Path(__file__).resolve().parents[1] / "scenarios" / "verification" / "normal_impact.yaml"
    other = ["gravity=[0.8,-0.4,-9.0]", "contacts.ball-floor.kn=3.0e6", "contacts.ball-floor.friction_deg=12",
             "contacts.ball-floor.damping.restitution=0.7", "blocks[0].release.velocity=[1.5,-0.5,-1.0]",
             "blocks[0].shape.radius=0.13"]

    def world(overrides):
        return build_world(dsl.compile(dsl.load(scenario, overrides=overrides)))

    gc.collect()
    first = world([])
    first.step(300)
    del first
    gc.collect()
    before = dict(kernel_reuse.stats)
    handed = world(other)
    handed.step(10)  # the stepping kernels' first calls
    assert kernel_reuse.stats["reused"] - before["reused"] >= 3
    kernel_reuse.enabled = False
    try:
        own = world(other)
        own.step(10)
    finally:
        kernel_reuse.enabled = True
    assert own._pool_set is not handed._pool_set
    assert handed.grid.cell_size == own.grid.cell_size > 2 * 0.13
    rose = False
    while handed.time < 0.5:  # through the impact (at ~0.2 s) and the rebound
        handed.step(200)
        own.step(200)
        a, b = handed.body_state(), own.body_state()
        assert all(np.array_equal(a[k], b[k]) for k in a), f"another Model stepped otherwise at {handed.time} s"
        rose = rose or a["velocity"][0, 2] > 0
    assert rose and handed.energy() == own.energy()


def test_a_class_value_set_anew_counts():
    class Tuned(Plain):
        k = 1
    a, held = fingerprint(Tuned(n=1)), fingerprint(Plain(cls=Tuned))
    Tuned.k = 2
    assert fingerprint(Tuned(n=1)) != a
    assert fingerprint(Plain(cls=Tuned)) != held  # a class held as a value too


def test_another_taichi_program_gives_other_fingerprints():
    """After a Taichi restart (tdem.backend.restart) SNode ids start again: a field then may have a
    gone one's ids, so fingerprints hold the program; installing again in one program keeps it."""
    program = kernel_reuse._program
    kernel_reuse.install()
    assert kernel_reuse._program == program
    a = fingerprint(Plain(n=1))
    kernel_reuse._program += 1
    try:
        assert fingerprint(Plain(n=1)) != a
    finally:
        kernel_reuse._program = program
    assert fingerprint(Plain(n=1)) == a


def test_slots_and_partials_count_and_opaque_values_leave_taichis_key():
    import functools

    class Slotted:
        __slots__ = ("k",)

        def __init__(self, k):
            self.k = k
    assert fingerprint(Plain(s=Slotted(1))) != fingerprint(Plain(s=Slotted(2)))  # a slot's value counts
    partial = functools.partial
    assert fingerprint(Plain(f=partial(max, 1))) != fingerprint(Plain(f=partial(max, 2)))  # its own state
    assert fingerprint(Plain(f=partial(max, 1))) == fingerprint(Plain(f=partial(max, 1)))
    assert fingerprint(Plain(o=iter([1, 2]))) is None  # a C object whose repr is an address


def test_a_world_of_other_counts_in_its_layout_class_steps_as_one_that_traced_its_own():
    """tdem.rooms: a World's fields have room for a size class of bodies, spheres and facets, and
    its kernels loop over the counts in use. Three balls on a floor of 32 facets, built after a
    World of two balls on a floor of 2 is gone, take its fields and its compiled kernels, and step
    exactly as a World of their Model that traced its own (on other fields, so that both are
    alive)."""
    import dataclasses

    import dsl
    from tdem import World
    from tdem.batch import merge_models

    def build_world(compiled, model=None):
        # (a contact capacity of its own: a layout class no other test leaves a gone World of)
        return World(compiled.model if model is None else model, safety=compiled.safety, contact_capacity=23)

    def balls(model, n):  # the ball n times, each 0.5 m back along x and 0.4 m along -y, falling faster
        return merge_models([dataclasses.replace(model, body_position=model.body_position + [-0.5 * k, -0.4 * k, 0.1 * k],
                                                 body_velocity=model.body_velocity + [0.5 * k, 0.0, -1.0 * k])
                             for k in range(n)])[0]

    scenario = Path(__file__).resolve().parents[1] / "scenarios" / "verification" / "normal_impact.yaml"
    gc.collect()
    floor = dsl.compile(dsl.load(scenario))
    first = build_world(floor, balls(floor.model, 2))
    first.step(300)
    rooms = (first.body_room, first.sphere_room, first.facet_room)
    two_balls = first.state()
    del first
    gc.collect()
    compiled = dsl.compile(dsl.load(scenario, overrides=["slope.generate.facet_size=0.5"]))
    three = balls(compiled.model, 3)
    assert (three.body_count, three.facet_count) == (3, 32)
    before, pooled = dict(kernel_reuse.stats), dict(fieldpool.stats)
    handed = build_world(compiled, model=three)
    handed.step(10)  # the stepping kernels' first calls
    assert (handed.body_room, handed.sphere_room, handed.facet_room) == rooms
    assert fieldpool.stats["reused"] == pooled["reused"] + 1  # every field the gone World's
    assert kernel_reuse.stats["reused"] - before["reused"] >= 3
    import pytest
    with pytest.raises(ValueError, match="does not fit this World"):  # (the arrays would: the same rooms)
        handed.load_state(two_balls)
    kernel_reuse.enabled = False
    try:
        own = build_world(compiled, model=three)
        own.step(10)
    finally:
        kernel_reuse.enabled = True
    assert own._pool_set is not handed._pool_set
    bounced = 0
    while handed.time < 0.6:  # both balls through their impacts and rebounds
        handed.step(200)
        own.step(200)
        a, b = handed.body_state(), own.body_state()
        assert a["position"].shape == (3, 3)
        assert all(np.array_equal(a[k], b[k]) for k in a), f"the World of other counts stepped otherwise at {handed.time} s"
        bounced = max(bounced, int(np.sum(a["velocity"][:, 2] > 0)))
    assert bounced == 3 and handed.energy() == own.energy()
    # reset to a Model of other counts in the class (a sweep's smaller last batch), the World
    # runs it as a fresh World of it (here on own's fields and kernels once own is gone)
    two = balls(compiled.model, 2)
    assert handed.layout_mismatch(two) is None
    assert "body count" in handed.layout_mismatch(balls(compiled.model, 1))  # a room of one
    handed.reset(two)
    del own
    gc.collect()
    fresh = build_world(compiled, model=two)
    assert fresh._pool_set is not handed._pool_set and (fresh.B, handed.B, handed.S) == (2, 2, 2)
    while fresh.time < 0.6:
        handed.step(200)
        fresh.step(200)
        a, b = handed.take_snapshot(), fresh.take_snapshot()
        assert a["bodies"].shape == (2, a["bodies"].shape[1])
        assert np.array_equal(a["bodies"], b["bodies"]) and a["energy"] == b["energy"], handed.time
    a, b = handed.body_state(), fresh.body_state()
    assert all(np.array_equal(a[k], b[k]) for k in a) and handed.grid.stats() == fresh.grid.stats()
    # no body is a count like any other, not a room of one (whose loops run over one body: a
    # World of none stepped one of zeros, a NaN sample and a corrupted heap): a World of the
    # slope alone is of this class, and steps and samples nothing
    from tdem.model import fields_with

    empty = dataclasses.replace(two, **{n: getattr(two, n)[:0] for n in fields_with(per=("body", "sphere"))})
    del fresh
    gc.collect()
    none = World(empty, dt=handed.dt, contact_capacity=23)  # (no contact: no automatic step)
    assert (none.B, none.body_room, none.sphere_room) == (0,) + rooms[:2]
    none.step(10)
    sample = none.take_snapshot()
    assert sample["bodies"].shape[0] == 0 and sample["finite"] and sample["contacts"] == 0
    assert set(none.energy().values()) == {0.0} and none.body_state()["position"].shape == (0, 3)
    handed.reset(empty)
    assert handed.take_snapshot()["bodies"].shape[0] == 0


def test_a_kernel_cannot_read_a_host_count():
    """A World's counts (World.B, World.S, ...) would be compiled into a kernel that read them,
    and a World of other counts taking that kernel would loop over the wrong number: reading one
    while Taichi traces a kernel raises, naming the field to read instead."""
    import pytest

    from tdem.rooms import HostCount, room

    class Counted:
        n = HostCount()

    c = Counted()
    c.n = 3
    assert c.n == 3 and c.__dict__ == {"_n": 3}
    out = ti.field(ti.i32, shape=())

    @ti.kernel
    def reads_it():
        out[None] = c.n

    with pytest.raises(Exception, match="host count"):
        reads_it()
    # rooms: one for one item, else powers of two from the floor up to 4096, then multiples of 4096
    assert [room(n, 64) for n in (0, 1, 2, 64, 65, 4096, 4097, 10000)] == [64, 1, 64, 64, 128, 4096, 8192, 12288]

