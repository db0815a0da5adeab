"""Facet mesh topology and the static facet bins (numpy, computed once per World).

The sphere–facet contact test needs to know which facets share an edge or a vertex, so that a sphere
touching a ridge or a vertex shared by several facets gets one force, not one per facet.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Hash constants for the uniform grid; the Taichi side uses the same ones (tdem.broadphase).
HASH_PRIMES = (73856093, 19349663, 83492791)


def cell_hash(cells: np.ndarray, table_size: int) -> np.ndarray:
    """Hash of integer cell coordinates (N,3) into [0, table_size), wrapping like int32 arithmetic."""
    c = cells.astype(np.int64)
    h = np.zeros(len(c), dtype=np.int64)
    for k, p in enumerate(HASH_PRIMES):
        prod = (c[:, k] * p) & 0xFFFFFFFF  # int32 wrap of the product, as Taichi's i32 multiply
        h ^= prod
    return (h & (table_size - 1)).astype(np.int32)


def next_pow2(n: int) -> int:
    p = 1
    while p < n:
        p *= 2
    return p


@dataclass
class FacetTopology:
    """Edges and adjacency of a triangle mesh.

    edges: (E,2) vertex indices; facet_edges: (F,3) edge index of (v0v1, v1v2, v2v0);
    edge_facet_start/edge_facets: CSR list of facets on each edge;
    vertex_facet_start/vertex_facets: CSR list of facets on each vertex.
    """

    edges: np.ndarray
    facet_edges: np.ndarray
    edge_facet_start: np.ndarray
    edge_facets: np.ndarray
    vertex_facet_start: np.ndarray
    vertex_facets: np.ndarray


def _csr(keys: np.ndarray, values: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    order = np.argsort(keys, kind="stable")
    counts = np.bincount(keys, minlength=n)
    start = np.zeros(n + 1, dtype=np.int32)
    np.cumsum(counts, out=start[1:])
    return start, values[order].astype(np.int32)


def weld_vertices(vertices: np.ndarray, facets: np.ndarray, tolerance: float = 1e-9) -> np.ndarray:
    """Facets re-indexed so that coincident vertices (closer than tolerance x the mesh size) are one.

    Mesh files such as STL store every triangle with its own corners; without welding, a ridge
    between two such triangles would not be known as shared.
    """
    if len(vertices) == 0:
        return facets
    scale = max(float(np.ptp(vertices, axis=0).max()), 1.0)
    keys = np.round(vertices / (tolerance * scale)).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    canonical = first[inverse.reshape(-1)]
    return canonical[facets].astype(np.int32)


def facet_topology(facets: np.ndarray, vertex_count: int) -> FacetTopology:
    """Topology of a triangle mesh; pass facets through weld_vertices first for mesh files."""
    F = len(facets)
    if F == 0:
        z = np.zeros(1, np.int32)
        return FacetTopology(np.zeros((0, 2), np.int32), np.zeros((0, 3), np.int32), z, z, z, z)
    half = np.stack([facets[:, [0, 1]], facets[:, [1, 2]], facets[:, [2, 0]]], axis=1).reshape(-1, 2)
    undirected = np.sort(half, axis=1)
    edges, inverse = np.unique(undirected, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    facet_edges = inverse.reshape(F, 3).astype(np.int32)
    facet_of_half = np.repeat(np.arange(F, dtype=np.int32), 3)
    e_start, e_facets = _csr(inverse, facet_of_half, len(edges))
    v_keys = facets.reshape(-1)
    v_start, v_facets = _csr(v_keys, facet_of_half, vertex_count)
    return FacetTopology(edges.astype(np.int32), facet_edges, e_start, e_facets, v_start, v_facets)


@dataclass
class FacetBins:
    """Facets binned once into the cells of a hashed uniform grid.

    A facet is entered in every cell that its bounding box, inflated by `reach`, overlaps; a sphere
    then looks up only the cell holding its centre, so no facet is seen twice.
    entry_cell: (N,3) cell of each entry (to reject hash collisions); entry_facet: (N,);
    bucket_start/bucket_count: (T,) per hash bucket, entries sorted by bucket.
    """

    cell_size: float
    table_size: int
    bucket_start: np.ndarray
    bucket_count: np.ndarray
    entry_cell: np.ndarray
    entry_facet: np.ndarray


def bin_facets(vertices: np.ndarray, facets: np.ndarray, cell_size: float, reach: float,
               max_entries: int = 50_000_000) -> FacetBins:
    """Bin facets (F,3) into cells of `cell_size` [m], with AABBs inflated by `reach` [m]."""
    if len(facets):
        tri = vertices[facets]  # (F,3,3)
        lo = np.floor((tri.min(axis=1) - reach) / cell_size).astype(np.int64)
        hi = np.floor((tri.max(axis=1) + reach) / cell_size).astype(np.int64)
        span = hi - lo + 1
        counts = span.prod(axis=1)
        if counts.sum() > max_entries:
            raise ValueError(
                f"facet binning needs more than {max_entries} entries: facets are much larger than "
                f"the contact cell ({cell_size:.3g} m); split the slope into smaller facets")
        # every facet's cells lo + (i, j, k) over its span, i slowest and k fastest, facet after
        # facet: one pass of numpy over all entries (a loop over the facets took ~50 us each)
        ents = np.repeat(np.arange(len(facets), dtype=np.int32), counts)
        first = np.cumsum(counts) - counts  # each facet's first entry
        local = np.arange(int(counts.sum()), dtype=np.int64) - np.repeat(first, counts)
        ny, nz = span[ents, 1], span[ents, 2]
        cells = (lo[ents] + np.column_stack([local // (ny * nz), (local // nz) % ny, local % nz])).astype(np.int32)
    else:
        cells = np.zeros((0, 3), np.int32)
        ents = np.zeros(0, np.int32)
    table = next_pow2(max(2 * len(ents), 16))
    h = cell_hash(cells, table)
    order = np.argsort(h, kind="stable")
    h_sorted = h[order]
    count = np.bincount(h_sorted, minlength=table).astype(np.int32)
    start = np.zeros(table, np.int32)
    if table > 1:
        np.cumsum(count[:-1], out=start[1:])
    return FacetBins(cell_size, table, start, count, cells[order], ents[order])
