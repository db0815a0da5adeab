"""Wire-mesh patterns of drapery panels, in panel coordinates (numpy only).

A panel is laid out in the plane (u, v): u across the slope [m], v down the slope [m], v = 0 the top
edge (where the anchors are). Each pattern returns its nodes, the links between them and the kind of
each link, which decides its section:

- SINGLE: one wire;
- TWIST: a double-twisted segment of a hexagonal mesh (two wires wound together: twice the section);
- SELVEDGE: the border wire, of its own diameter;
- ROPE: a support rope along the top edge (added by `with_top_rope`).

Hexagonal double-twisted mesh (EN 10223-3, e.g. type 8x10): twists are vertical segments of length
`twist_length`, their centres on rows v = t/2 + j H/2 at u = i D + ((j + 1) mod 2) D/2, with D =
`opening` (the distance between neighbouring twists of a row) and H = `mesh_height`: the first row
is shifted half a mesh, as YADE's hexaNet lays it. The bottom end of every twist is joined by single
wires to the top ends of the two twists below it, which closes the hexagons.

Every pattern has a selvedge: a straight wire down each side through the nodes on it, from corner to
corner (a corner node is added where a row has none there).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SINGLE, TWIST, SELVEDGE, ROPE = 0, 1, 2, 3

HEIGHT_PER_OPENING = 2.0
"""Default hexagonal mesh height H over the opening D: the proportions of the 8x10 mesh as Thoeni
et al. (2013) model it (YADE's hexaNet in examples/WireMatPM/wiretensiltest.py: D = 0.08 m,
H = 2 (a + b) = 0.16 m); its hexagon opening between twists of a column is H - t = 0.12 m."""
TWIST_PER_OPENING = 0.5
"""Default twist length t over the opening D (the same example: a = 0.04 m for D = 0.08 m)."""


@dataclass
class MeshPattern:
    nodes: np.ndarray
    """(N,2) node positions (u, v) [m]."""
    links: np.ndarray
    """(W,2) int node pairs."""
    kind: np.ndarray
    """(W,) int SINGLE, TWIST, SELVEDGE or ROPE."""
    top: np.ndarray
    """(K,) int nodes of the top edge, ordered by u."""

    @property
    def width(self) -> float:
        return float(np.ptp(self.nodes[:, 0]))

    @property
    def length(self) -> float:
        return float(np.ptp(self.nodes[:, 1]))


def _edge_chain(nodes: np.ndarray, members: np.ndarray, axis: int) -> np.ndarray:
    """Links joining `members` in order along `axis` (a selvedge or rope)."""
    order = members[np.argsort(nodes[members, axis], kind="stable")]
    return np.column_stack([order[:-1], order[1:]]) if len(order) > 1 else np.zeros((0, 2), int)


def _with_selvedge(nodes, links, kind) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Add the selvedge: a straight wire down each side of the panel (u = min and u = max) from
    corner to corner through the nodes on that side, as YADE's net tensile example
    (examples/WireMatPM/wiretensiltest.py) has it. A corner is added as a node where the top or
    bottom row has none; a link already joining two consecutive side nodes (a border twist)
    becomes part of the selvedge. Returns (nodes, links, kind)."""
    nodes = np.asarray(nodes, dtype=np.float64)
    links = np.asarray(links, dtype=np.int64).reshape(-1, 2)
    kind = np.asarray(kind, dtype=np.int64).copy()
    u_lo, u_hi = nodes[:, 0].min(), nodes[:, 0].max()
    v_lo, v_hi = nodes[:, 1].min(), nodes[:, 1].max()
    tol = 1e-9 * max(1.0, u_hi - u_lo, v_hi - v_lo)
    corners = [(u, v) for u in (u_lo, u_hi) for v in (v_lo, v_hi)
               if not np.any((np.abs(nodes[:, 0] - u) < tol) & (np.abs(nodes[:, 1] - v) < tol))]
    if corners:
        nodes = np.concatenate([nodes, np.array(corners)])
    existing = {tuple(sorted(p)): k for k, p in enumerate(links.tolist())}
    extra = []
    for u in (u_lo, u_hi):
        side = np.flatnonzero(np.abs(nodes[:, 0] - u) < tol)
        for a, b in _edge_chain(nodes, side, axis=1).tolist():
            k = existing.get(tuple(sorted((a, b))))
            if k is None:
                extra.append((a, b))
            else:
                kind[k] = SELVEDGE
    extra = np.array(extra, dtype=np.int64).reshape(-1, 2)
    return (nodes, np.concatenate([links, extra]).astype(np.int32),
            np.concatenate([kind, np.full(len(extra), SELVEDGE)]).astype(np.int32))


def hexagonal(width: float, length: float, opening: float, mesh_height: float | None = None,
              twist_length: float | None = None) -> MeshPattern:
    """Double-twisted hexagonal mesh covering width x length [m] (see the module docstring).

    Defaults: mesh_height = 2 opening, twist_length = 0.5 opening (8x10: D = 0.08, H = 0.16,
    t = 0.04 m, as Thoeni et al. (2013) model it; HEIGHT_PER_OPENING, TWIST_PER_OPENING).
    """
    D = float(opening)
    H = HEIGHT_PER_OPENING * D if mesh_height is None else float(mesh_height)
    t = TWIST_PER_OPENING * D if twist_length is None else float(twist_length)
    if not (D > 0 and H > 0 and 0 < t < H / 2):
        raise ValueError("hexagonal mesh needs opening > 0, mesh_height > 0 and 0 < twist_length < mesh_height / 2")
    if width < D or length < H:
        raise ValueError(f"a hexagonal panel must be at least one mesh wide ({D:g} m) and long ({H:g} m)")
    rows = int(math.floor((length - t) / (H / 2))) + 1
    cols = int(math.floor(width / D)) + 1
    index = {}
    nodes = []
    links, kind = [], []
    for j in range(rows):
        shift = ((j + 1) % 2) * D / 2
        for i in range(cols):
            u = i * D + shift
            if u > width + 1e-9:
                continue
            v = t / 2 + j * H / 2
            index[(i, j)] = len(nodes)
            nodes.append((u, v - t / 2))
            nodes.append((u, v + t / 2))
            links.append((index[(i, j)], index[(i, j)] + 1))
            kind.append(TWIST)
    for (i, j), top in index.items():
        bottom = top + 1
        # the twists of the next row sit half a mesh to either side
        below = [(i, j + 1), (i + 1, j + 1)] if j % 2 == 0 else [(i, j + 1), (i - 1, j + 1)]
        for key in below:
            if key in index:
                links.append((bottom, index[key]))
                kind.append(SINGLE)
    nodes, links, kind = _with_selvedge(np.array(nodes, dtype=np.float64), np.array(links), np.array(kind))
    top = np.flatnonzero(np.isclose(nodes[:, 1], 0.0) | (nodes[:, 1] < 1e-9))
    top = top[np.argsort(nodes[top, 0])]
    return MeshPattern(nodes, links, kind, top)


def square(width: float, length: float, opening: float) -> MeshPattern:
    """Square (welded) mesh: nodes every `opening` [m] in u and v, wires along both directions."""
    a = float(opening)
    if not a > 0 or width < a or length < a:
        raise ValueError("a square mesh needs opening > 0 and a panel at least one mesh wide and long")
    nu = int(math.floor(width / a + 1e-9)) + 1
    nv = int(math.floor(length / a + 1e-9)) + 1
    U, V = np.meshgrid(np.arange(nu) * a, np.arange(nv) * a, indexing="ij")
    nodes = np.column_stack([U.ravel(), V.ravel()])
    idx = np.arange(nu * nv).reshape(nu, nv)
    links = np.concatenate([np.column_stack([idx[:-1, :].ravel(), idx[1:, :].ravel()]),
                            np.column_stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()])])
    kind = np.full(len(links), SINGLE)
    border = (nodes[links[:, 0], 0] == nodes[links[:, 1], 0]) & np.isin(nodes[links[:, 0], 0], [0.0, (nu - 1) * a])
    kind[border] = SELVEDGE
    return MeshPattern(nodes, links.astype(np.int32), kind.astype(np.int32), idx[:, 0].copy())


def diamond(width: float, length: float, opening: float) -> MeshPattern:
    """Diamond chain-link mesh: square meshes of side `opening` [m] standing on a corner."""
    a = float(opening)
    s = a / math.sqrt(2.0)
    if not a > 0 or width < 2 * s or length < 2 * s:
        raise ValueError("a diamond mesh needs opening > 0 and a panel at least one mesh wide and long")
    nu = int(math.floor(width / s + 1e-9)) + 1
    nv = int(math.floor(length / s + 1e-9)) + 1
    index = {}
    nodes = []
    for i in range(nu):
        for j in range(nv):
            if (i + j) % 2 == 0:
                index[(i, j)] = len(nodes)
                nodes.append((i * s, j * s))
    links = []
    for (i, j), n in index.items():
        for key in ((i + 1, j + 1), (i - 1, j + 1)):
            if key in index:
                links.append((n, index[key]))
    nodes, links, kind = _with_selvedge(np.array(nodes, dtype=np.float64), np.array(links),
                                        np.zeros(len(links), int))
    top = np.flatnonzero(nodes[:, 1] < 1e-9)
    return MeshPattern(nodes, links, kind, top[np.argsort(nodes[top, 0])])


PATTERNS = {"hexagonal": hexagonal, "square": square, "diamond": diamond}


def with_top_rope(pattern: MeshPattern) -> MeshPattern:
    """The pattern with a ROPE chain joining its top-edge nodes in order of u; a mesh link that
    joins two consecutive top nodes is replaced by the rope's (no two links share a node pair)."""
    rope = _edge_chain(pattern.nodes, pattern.top, axis=0)
    key = lambda pairs: np.sort(pairs, axis=1) @ np.array([1, len(pattern.nodes)])  # noqa: E731
    keep = ~np.isin(key(pattern.links), key(rope))
    return MeshPattern(pattern.nodes, np.concatenate([pattern.links[keep], rope]).astype(np.int32),
                       np.concatenate([pattern.kind[keep], np.full(len(rope), ROPE)]).astype(np.int32),
                       pattern.top)
