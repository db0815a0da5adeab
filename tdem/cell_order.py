"""Bodies numbered in the order of the grid cells their centres lie in.

A World reads a sphere's contact partners by index: the pair pass of sphere i loads the position,
radius, body and velocities of every partner j it lists, and i's own data sit at index i of each
field. Where spheres that touch have nearby numbers, those loads hit the cache lines the previous
spheres brought in; where the numbering is unrelated to position (a pile generated in random order,
bodies appended as a user's script met them), each partner is a cache miss once the state outgrows
the cache. ``sorted_by_cell`` renumbers a Model's bodies, and with them their spheres, in the
order of the cells of a uniform grid they lie in: row by row (``rows``, the default: x fastest,
then y, then z, as a lattice is numbered, so a sphere's partners in the next row and the next
layer come at nearly fixed offsets, which the processor's prefetch follows as the pass runs) or
along a Z-order (Morton) curve (``z``: cells near in every direction near in number, at every
scale; on this CPU it was no faster, benchmarks/README.md "Sphere order"). It is done once, on the host, before the World is built: the bodies of
a pile move little relative to their neighbours, so the order stays good for the run.

The renumbered Model describes the same world: each body keeps its name, its spheres (in their own
order), its group and its state, and every wire links the same two bodies. Only indices change,
so a result indexed by body (World.body_state, per-body effect values, the bodies a script holds
or releases) is in the new numbering; ``BodyOrder.to_original`` and ``to_renumbered`` map arrays
between the two. The physics is the same to round-off: a pair is computed by its lower-numbered
sphere and forces are summed in index order, so sums come in another order.

Pure numpy: no Taichi (a Model transform, like the Model itself).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from tdem.model import Model, fields_with

MORTON_BITS = 21
"""Bits of each cell coordinate in the Z-order key (3 x 21 = 63 bits: 2 million cells a side)."""


@dataclass(frozen=True)
class BodyOrder:
    """A Model with its bodies renumbered, and the map between the numberings."""

    model: Model
    """The renumbered Model."""
    order: np.ndarray
    """(B,) int: body k of ``model`` is body ``order[k]`` of the original Model."""
    inverse: np.ndarray
    """(B,) int: body b of the original Model is body ``inverse[b]`` of ``model``."""

    def to_original(self, per_body: np.ndarray) -> np.ndarray:
        """Rows of an array indexed by the renumbered bodies (its first axis), in the original
        bodies' order."""
        return np.asarray(per_body)[self.inverse]

    def to_renumbered(self, per_body: np.ndarray) -> np.ndarray:
        """Rows of an array indexed by the original bodies, in the renumbered bodies' order."""
        return np.asarray(per_body)[self.order]


def _spread_bits(v: np.ndarray) -> np.ndarray:
    """Each of the low MORTON_BITS bits of v (uint64) moved to every third bit position."""
    v = v & np.uint64((1 << MORTON_BITS) - 1)
    for shift, mask in ((32, 0x1F00000000FFFF), (16, 0x1F0000FF0000FF), (8, 0x100F00F00F00F00F),
                        (4, 0x10C30C30C30C30C3), (2, 0x1249249249249249)):
        v = (v | (v << np.uint64(shift))) & np.uint64(mask)
    return v


def morton_keys(cells: np.ndarray) -> np.ndarray:
    """(N,) uint64 Z-order keys of integer cell coordinates (N,3), each at least 0 and below
    2**MORTON_BITS: the bits of x, y and z interleaved (x lowest)."""
    c = np.asarray(cells, dtype=np.int64)
    if c.size and (c.min() < 0 or c.max() >= 1 << MORTON_BITS):
        raise ValueError(f"cell coordinates must be in [0, 2**{MORTON_BITS})")
    c = c.astype(np.uint64)
    return _spread_bits(c[:, 0]) | (_spread_bits(c[:, 1]) << np.uint64(1)) | (_spread_bits(c[:, 2]) << np.uint64(2))


CURVES = ("rows", "z")
"""The orders cell_order knows: ``rows``, the cells row by row (x fastest, then y, then z), as a
lattice is numbered; ``z``, the Z-order (Morton) curve through them."""


def cell_order(positions: np.ndarray, cell_size: float, curve: str = "rows") -> np.ndarray:
    """(N,) int indices that put the points (N,3) [m] in the order ``curve`` (CURVES) of the
    cells of edge ``cell_size`` [m] they lie in (the grid starting at the points' lowest corner);
    points of one cell keep their order (a stable sort), so equal inputs give equal orders."""
    x = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    if not cell_size > 0:
        raise ValueError("cell_size must be positive")
    if curve not in CURVES:
        raise ValueError(f"unknown curve {curve!r}; curves: {CURVES}")
    if len(x) == 0:
        return np.zeros(0, np.int64)
    cells = np.floor((x - x.min(axis=0)) / cell_size).astype(np.int64)
    if curve == "rows":
        return np.lexsort((cells[:, 0], cells[:, 1], cells[:, 2]))  # (stable: the last key sorts first)
    if cells.max() >= 1 << MORTON_BITS:  # a domain too long for the key: coarser cells keep the order local
        cells >>= int(cells.max()).bit_length() - MORTON_BITS
    return np.argsort(morton_keys(cells), kind="stable")


def renumber_bodies(model: Model, order) -> BodyOrder:
    """``model`` with body ``order[k]`` as body k (``order`` a permutation of its bodies), each
    body's spheres following it in their own order, and the wires relinked to the same bodies."""
    B = model.body_count
    order = np.asarray(order, dtype=np.int64).reshape(-1)
    if order.shape != (B,) or not np.array_equal(np.sort(order), np.arange(B)):
        raise ValueError(f"order must be a permutation of the model's {B} bodies")
    inverse = np.empty(B, np.int64)
    inverse[order] = np.arange(B)
    count = model.body_sphere_count[order].astype(np.int64)
    start = np.cumsum(count) - count  # where each renumbered body's spheres start
    # the old index of each new sphere: its body's old first sphere, plus its place in the body
    spheres = np.repeat(model.body_sphere_start[order] - start, count) + np.arange(int(count.sum()))
    changed = {}
    for name in fields_with(per=("body",)):  # every per-body field (tdem.model.FIELD_ROLES)
        value = getattr(model, name)
        changed[name] = [value[b] for b in order.tolist()] if isinstance(value, list) else value[order]
    for name in fields_with(per=("sphere",)):
        changed[name] = getattr(model, name)[spheres]
    # the fields that hold body indices: where each body's spheres start, whose each sphere is,
    # and the bodies each wire links
    changed["body_sphere_start"] = start.astype(np.int32)
    changed["sphere_body"] = np.repeat(np.arange(B), count).astype(np.int32)
    changed["wire_nodes"] = inverse[model.wire_nodes].astype(np.int32).reshape(-1, 2)
    return BodyOrder(dataclasses.replace(model, **changed), order, inverse)


def sorted_by_cell(model: Model, cell_size: float | None = None, curve: str = "rows") -> BodyOrder:
    """``model`` with its bodies in the order ``curve`` (CURVES) of the cells their centres of
    mass lie in at the start. ``cell_size`` [m] defaults to the largest sphere's diameter (about
    the World's grid cell: tdem.broadphase bins spheres in cells of a diameter and a skin)."""
    if cell_size is None:
        cell_size = 2.0 * float(model.sphere_radius.max()) if model.sphere_count else 1.0
    return renumber_bodies(model, cell_order(model.body_position, cell_size, curve))
