"""Geometric queries on a triangle surface (the slope, a rock mesh), plain numpy, SI units.

- :func:`closest_distance`: distance from points to the nearest triangle (faces, edges, vertices);
- :func:`elevations_at`: where vertical lines through (x, y) points cross the surface;
- :func:`height_above_surface`: height of points above the surface directly below them;
- :func:`winding_number`: the generalised winding number of a closed mesh (1 inside, 0 outside).

Used by the gauges (passing height), by dsl's release checks and by the mesh-filling of blocks.
Work is chunked so a (points x triangles) pass never holds more than ~4 million pairs.
"""

from __future__ import annotations

import numpy as np

_PAIRS = 4_000_000


def _chunks(n_points: int, n_tri: int):
    step = max(1, _PAIRS // max(n_tri, 1))
    for s in range(0, n_points, step):
        yield slice(s, min(n_points, s + step))


def _closest_sq(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Squared distance from points p (P,1,3) to triangles a, b, c (1,F,3) -> (P,F).

    Ericson's Voronoi-region test (Real-Time Collision Detection, 5.1.5), vectorised."""
    ab, ac = b - a, c - a
    ap = p - a
    d1 = np.einsum("...k,...k->...", ab, ap)
    d2 = np.einsum("...k,...k->...", ac, ap)
    bp = p - b
    d3 = np.einsum("...k,...k->...", ab, bp)
    d4 = np.einsum("...k,...k->...", ac, bp)
    cp = p - c
    d5 = np.einsum("...k,...k->...", ab, cp)
    d6 = np.einsum("...k,...k->...", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    shape = np.broadcast_shapes(d1.shape, va.shape)
    # default: inside the face
    denom = va + vb + vc
    with np.errstate(divide="ignore", invalid="ignore"):
        v = np.where(denom != 0, vb / denom, 0.0)
        w = np.where(denom != 0, vc / denom, 0.0)
        u = 1.0 - v - w
        # edges
        t_ab = np.where(d1 - d3 != 0, d1 / (d1 - d3), 0.0)
        t_ac = np.where(d2 - d6 != 0, d2 / (d2 - d6), 0.0)
        t_bc = np.where((d4 - d3) + (d5 - d6) != 0, (d4 - d3) / ((d4 - d3) + (d5 - d6)), 0.0)
    bary = np.stack([np.broadcast_to(u, shape), np.broadcast_to(v, shape),
                     np.broadcast_to(w, shape)], axis=-1).copy()

    def put(mask, uu, vv, ww):
        mask = np.broadcast_to(mask, shape)
        bary[..., 0] = np.where(mask, uu, bary[..., 0])
        bary[..., 1] = np.where(mask, vv, bary[..., 1])
        bary[..., 2] = np.where(mask, ww, bary[..., 2])

    # apply regions in reverse priority so the first matching rule wins
    put((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), 0.0, 1.0 - t_bc, t_bc)
    put((vb <= 0) & (d2 >= 0) & (d6 <= 0), 1.0 - t_ac, 0.0, t_ac)
    put((d6 >= 0) & (d5 <= d6), 0.0, 0.0, 1.0)
    put((vc <= 0) & (d1 >= 0) & (d3 <= 0), 1.0 - t_ab, t_ab, 0.0)
    put((d3 >= 0) & (d4 <= d3), 0.0, 1.0, 0.0)
    put((d1 <= 0) & (d2 <= 0), 1.0, 0.0, 0.0)
    q = bary[..., 0:1] * a + bary[..., 1:2] * b + bary[..., 2:3] * c
    diff = p - q
    return np.einsum("...k,...k->...", diff, diff)


def closest_distance(points, vertices, triangles) -> np.ndarray:
    """(P,) distance [m] from each point (P,3) to the nearest of the triangles (F,3) of vertices."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    out = np.full(p.shape[0], np.inf)
    if t.shape[0] == 0:
        return out
    a, b, c = v[t[:, 0]][None], v[t[:, 1]][None], v[t[:, 2]][None]
    for sl in _chunks(p.shape[0], t.shape[0]):
        out[sl] = np.sqrt(_closest_sq(p[sl][:, None, :], a, b, c).min(axis=1))
    return out


def elevations_at(xy, vertices, triangles, min_normal_z: float = 1e-9):
    """Where the vertical line through each (x, y) crosses the surface.

    Returns (z (P,F) with NaN where triangle f does not lie over the point; vertical triangles,
    |n_z| < min_normal_z, are skipped)."""
    q = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    n = np.cross(b - a, c - a)
    area2 = n[:, 2]  # twice the signed area of the xy projection
    ok = np.abs(area2) > min_normal_z * np.linalg.norm(n, axis=1)
    out = np.full((q.shape[0], t.shape[0]), np.nan)
    for sl in _chunks(q.shape[0], t.shape[0]):
        px, py = q[sl, 0:1], q[sl, 1:2]
        with np.errstate(divide="ignore", invalid="ignore"):
            l1 = ((b[:, 0] - px) * (c[:, 1] - py) - (c[:, 0] - px) * (b[:, 1] - py)) / area2
            l2 = ((c[:, 0] - px) * (a[:, 1] - py) - (a[:, 0] - px) * (c[:, 1] - py)) / area2
        l3 = 1.0 - l1 - l2
        tol = -1e-12
        inside = ok & (l1 >= tol) & (l2 >= tol) & (l3 >= tol)
        z = l1 * a[:, 2] + l2 * b[:, 2] + l3 * c[:, 2]
        out[sl] = np.where(inside, z, np.nan)
    return out


def surface_below(points, vertices, triangles, tolerance: float = 1e-9) -> np.ndarray:
    """(P,) elevation [m] of the highest surface crossing at or below each point (P,3), NaN where
    there is none."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    z = elevations_at(p[:, :2], vertices, triangles)
    below = np.where(z <= p[:, 2:3] + tolerance, z, -np.inf)
    best = below.max(axis=1) if z.shape[1] else np.full(p.shape[0], -np.inf)
    return np.where(np.isfinite(best), best, np.nan)


def surface_above(points, vertices, triangles, tolerance: float = 1e-9) -> np.ndarray:
    """(P,) elevation [m] of the lowest surface crossing above each point, NaN where none."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    z = elevations_at(p[:, :2], vertices, triangles)
    above = np.where(z > p[:, 2:3] + tolerance, z, np.inf)
    best = above.min(axis=1) if z.shape[1] else np.full(p.shape[0], np.inf)
    return np.where(np.isfinite(best), best, np.nan)


def height_above_surface(points, vertices, triangles) -> np.ndarray:
    """(P,) vertical height [m] of each point above the surface directly below it (NaN when no
    surface lies below the point)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return p[:, 2] - surface_below(p, vertices, triangles)


def winding_number(points, vertices, triangles) -> np.ndarray:
    """(P,) generalised winding number of a closed, consistently wound triangle mesh at each
    point: ~1 inside (for outward normals), ~0 outside (Van Oosterom & Strackee solid angles)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    out = np.zeros(p.shape[0])
    A, B, C = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    for sl in _chunks(p.shape[0], t.shape[0]):
        a = A[None] - p[sl][:, None]
        b = B[None] - p[sl][:, None]
        c = C[None] - p[sl][:, None]
        la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
        det = np.einsum("...k,...k->...", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("...k,...k->...", a, b) * lc
               + np.einsum("...k,...k->...", b, c) * la + np.einsum("...k,...k->...", c, a) * lb)
        out[sl] = (2.0 * np.arctan2(det, den)).sum(axis=1) / (4.0 * np.pi)
    return out
