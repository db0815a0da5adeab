"""Taichi fields handed on from a World that is gone to the next one of the same layout.

Taichi compiles a kernel once per set of fields it touches: its compile cache is keyed by the
kernel's code and by the identities of the fields in it, and a new field never has the identity
of an old one. So a second World of the same Model, built after the first was dropped, compiled
every kernel again (4-10 s of CPU for a World of a few blocks or a small drapery), and a test
suite, a sweep script or a notebook that builds World after World spent most of its time there.

Every field of tdem is allocated here, in the scope of the object that owns it (a World, an
Effect: ``owned_by``). When the owner is garbage collected its fields come back to a pool, as one
set in their allocation order; the next owner of the same class and layout (a World's layout
class, tdem.rooms, and options) whose requests (kind, dtype, shape, in order) match the set's takes the set's fields,
and Taichi's cache then finds every kernel already compiled (only its Python front end runs
again). The fields come as the last
owner left them: the new owner brings them to its initial state (a World resets itself, which
gives a fresh World's state exactly, tdem.World.reset; zeroing them here would take a kernel
over every field, itself seconds to compile). Nothing changes in what runs: the same shapes,
the same code.

A set is taken whole or from its start: at the first request that differs, the owner allocates
new fields from there on (a different layout compiles, as before). Fields outside any scope are
plain Taichi fields, never pooled. ``clear`` forgets every set (Taichi restarted: tdem.backend).

Owners kept alive only for reuse (tdem.app's caches of Worlds) would hold their fields from a new
owner of the same layout, which then compiled everything again: such a keeper registers with
``add_keeper``, and when no set is free for an owner the pool asks the keepers to let go of the
owners they keep of that class and layout (``keeper.let_go(owner)``), and looks again.
"""

from __future__ import annotations

import gc
import weakref
from contextlib import contextmanager

import taichi as ti


class _Set:
    """Fields of one owner in allocation order, with their request keys; owner: its class name
    and layout (owned_by)."""

    __slots__ = ("owner", "keys", "fields", "generation")

    def __init__(self, owner: tuple, generation: int):
        self.owner = owner
        self.keys: list[tuple] = []
        self.fields: list = []
        self.generation = generation


class _Scope:
    """The allocations of one owner under way: the set it draws from, and how far."""

    def __init__(self, owner: tuple, generation: int):
        self.claimed = _Set(owner, generation)
        self.source: _Set | None = None
        self.looked = False  # the first request picked a source set (or found none)
        self.diverged = False  # a request differed from the source's: new fields from there

    @property
    def reused(self) -> bool:
        return self.source is not None

    def claim(self, key: tuple, make):
        k = len(self.claimed.keys)
        if not self.looked:
            self.looked = True
            self.source = _take(self.claimed.owner, key)
        src = self.source
        if not self.diverged and src is not None and k < len(src.keys) and src.keys[k] == key:
            field = src.fields[k]
        else:
            self.diverged = True
            field = make()
        self.claimed.keys.append(key)
        self.claimed.fields.append(field)
        return field

    def finish(self) -> _Set:
        """The owner's set; a source it did not use to its end keeps its tail in the set, so a
        longer layout can take it whole later."""
        src = self.source
        stats["new" if src is None else "partly" if self.diverged else "reused"] += 1
        if src is not None and not self.diverged:
            n = len(self.claimed.keys)
            self.claimed.keys.extend(src.keys[n:])
            self.claimed.fields.extend(src.fields[n:])
        return self.claimed


_free: list[_Set] = []  # sets whose owners are gone, oldest first
_scopes: list[_Scope] = []  # nested owners (an Effect made while a World is built)
_in_use: dict[tuple, int] = {}  # live owners per class and layout holding a set
_keepers = weakref.WeakSet()  # holders of owners kept only for reuse (add_keeper)
_generation = 0  # bumped by clear(): a set of an earlier Taichi never comes back
stats = {"reused": 0, "partly": 0, "new": 0}
"""Owners whose fields all came from a set of the pool, owners that took a set and then needed
fields it did not have, owners on new fields (for tests and benchmarks)."""


def _oldest_free(owner: tuple, key: tuple) -> _Set | None:
    return next((s for s in _free if s.owner == owner and s.keys and s.keys[0] == key), None)


def _take(owner: tuple, key: tuple) -> _Set | None:
    """The oldest free set of an owner of this class and layout whose first request is ``key``."""
    s = _oldest_free(owner, key)
    if s is None and _in_use.get(owner, 0) > 0:
        gc.collect()  # an owner of this class may be unreachable yet (reference cycles)
        s = _oldest_free(owner, key)
        if s is None and any([keeper.let_go(owner) for keeper in list(_keepers)]):
            gc.collect()  # a kept owner let go: its fields come back when it is collected
            s = _oldest_free(owner, key)
    if s is not None:
        _free.remove(s)
    return s


def owner_key(owner, layout=()) -> tuple:
    """The key under which ``owner``'s fields are pooled (its class and layout, owned_by)."""
    return (type(owner).__qualname__, tuple(layout))


def add_keeper(keeper) -> None:
    """Register an object that keeps owners alive only to reuse them (held weakly): it must have
    ``let_go(owner_key) -> bool``, which drops the owners it keeps whose class and layout are
    ``owner_key`` and says whether it dropped any. The pool calls it when a new owner of that
    key finds no free set."""
    _keepers.add(keeper)


def _release(s: _Set) -> None:
    if s.generation != _generation:  # of a Taichi before the last restart: its fields are gone
        return
    _in_use[s.owner] -= 1
    _free.append(s)


@contextmanager
def owned_by(owner, layout=()):
    """Fields allocated inside belong to ``owner`` and go back to the pool when it is collected.
    layout: what decides the owner's requests (a World's sizes and options), so that it takes
    only sets of owners of its class with the same, never the start of another layout's.
    Yields the scope: ``scope.reused`` says whether the owner took fields of one gone before,
    which hold what that one left in them (the owner brings them to its initial state)."""
    scope = _Scope(owner_key(owner, layout), _generation)
    _scopes.append(scope)
    try:
        yield scope
    finally:
        _scopes.pop()
    s = scope.finish()
    if s.fields:
        _in_use[s.owner] = _in_use.get(s.owner, 0) + 1
        weakref.finalize(owner, _release, s)


def _shape(shape) -> tuple:
    return tuple(int(d) for d in shape) if isinstance(shape, (tuple, list)) else (int(shape),)


def field(dtype, shape):
    """ti.field(dtype, shape=shape), from the pool when the owner's layout allows."""
    shape = _shape(shape)
    if not _scopes:
        return ti.field(dtype, shape=shape)
    return _scopes[-1].claim(("scalar", 1, str(dtype), shape), lambda: ti.field(dtype, shape=shape))


def vector_field(n: int, dtype, shape):
    """ti.Vector.field(n, dtype, shape=shape), from the pool when the owner's layout allows."""
    shape = _shape(shape)
    if not _scopes:
        return ti.Vector.field(n, dtype, shape=shape)
    return _scopes[-1].claim(("vector", int(n), str(dtype), shape),
                             lambda: ti.Vector.field(n, dtype, shape=shape))


def clear() -> None:
    """Forget every set (Taichi restarted: their fields are gone)."""
    global _generation
    _generation += 1
    _free.clear()
    _in_use.clear()
