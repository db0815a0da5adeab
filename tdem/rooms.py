"""How many entries a World's fields have room for: its layout class.

Taichi compiles a kernel for the fields it touches, and a field's shape is part of the compiled
code. A World whose fields had exactly its Model's counts (bodies, spheres, facets, groups)
compiled every kernel again for a Model of one block more or one facet less, though the code
was the same: the test suite spent a third of its compile time so, and a script building
Worlds of a few blocks on different slopes paid 3-5 s for each.

A World's fields have *room* for the counts instead: the smallest power of two at least the
count and a floor (a few tens of bodies, a few hundred facets), so that small Worlds share one
layout class, and larger ones a class per doubling; above LARGE entries, a multiple of LARGE
(at most LARGE entries more than the count, not twice as many). The kernels loop over the
counts in use, which they read from fields at run time (World.bodies_in_use and its siblings),
and never over the room; entries past the counts are never read. Worlds of one class take a gone
one's fields and compiled kernels (tdem.fieldpool, tdem.kernel_reuse) whatever their counts, and
World.reset loads a Model of other counts of the World's class.
"""


import taichi as ti

LARGE = 4096
"""Counts above which rooms grow in steps of LARGE entries instead of doubling."""

BODY_FLOOR = 64
SPHERE_FLOOR = 64
FACET_FLOOR = 256
VERTEX_FLOOR = 256
EDGE_FLOOR = 512
GROUP_FLOOR = 16  # (room for the group copies of a population of trials on their own Models)
FACET_BIN_FLOOR = 8192  # entries of the facet bins (a facet in each cell its box overlaps)


def room(count: int, floor: int = 1) -> int:
    """Entries a field holds for ``count`` items: one for exactly one item (see in_use), else a
    power of two >= max(count, floor, 2) up to LARGE, above it the next multiple of LARGE (none
    is a count the kernels read like any other, not a room of one)."""
    if count == 1:
        return 1
    n = max(int(count), int(floor), 2)
    if n > LARGE:
        return -(-n // LARGE) * LARGE
    p = 1
    while p < n:
        p *= 2
    return p


def padded(a, n: int, fill=0):
    """``a`` (numpy) with its first axis grown to ``n`` entries of ``fill`` (a field's room)."""
    import numpy as np

    a = np.asarray(a)
    if a.shape[0] == n:
        return a
    out = np.full((n,) + a.shape[1:], fill, dtype=a.dtype)
    out[:a.shape[0]] = a
    return out


class HostCount:
    """A count of the Model's items (bodies, spheres, ...) for the host only: read in a kernel it
    would be compiled in, and a World of the same layout class but other counts that takes this
    one's compiled kernels (tdem.kernel_reuse, which does not fingerprint it) would run with the
    wrong bound. Kernels read the counts in use from fields (World.bodies_in_use and its
    siblings); reading this one while Taichi traces a kernel raises."""

    def __set_name__(self, owner, name):
        self.name = name
        self.key = "_" + name

    def __get__(self, obj, objtype=None):
        if obj is None:
            return self
        from taichi.lang import impl

        if impl.inside_kernel():
            raise RuntimeError(f"{type(obj).__name__}.{self.name} is a host count: a kernel reads the "
                               "count in use from its field (tdem.rooms)")
        return obj.__dict__[self.key]

    def __set__(self, obj, value):
        obj.__dict__[self.key] = value


@ti.func
def in_use(count: ti.template(), room: ti.template()):
    """The items in use of fields with room for ``room`` (a constant): ``count[None]``, a 0-d
    field, or the constant 1 in a room of one. A loop over one item is then no loop: LLVM
    compiled a World of one body or one sphere ~1 s of CPU faster so than with the loop over a
    count it could not see (the stepping kernel of normal_impact, 1.4-2.6 s against 2.4-4.5 s)."""
    n = 1
    if ti.static(room > 1):
        n = count[None]
    return n
