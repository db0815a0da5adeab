"""Elevation rasters as slopes: ESRI ASCII grids (.asc) and XYZ point grids, triangulated.

A raster is a regular grid of elevations z[i, j] at nodes (x_j, y_i). Each grid cell between four
nodes becomes two triangles wound counter-clockwise seen from above, so the triangulated surface
passes exactly through every node it keeps. ``coarsen = k`` keeps every k-th node along x and y
(and always the last row and column, so the extent is kept). Cells touching a NODATA node are left
out.

ESRI ASCII grid: a header of ``ncols``, ``nrows``, ``xllcorner``/``xllcenter``,
``yllcorner``/``yllcenter``, ``cellsize`` (or ``dx`` and ``dy``) and optional ``NODATA_value``,
then ``nrows`` rows of ``ncols`` elevations, northernmost (largest y) first. Values sit at cell
centres (``xllcorner + (j + 1/2) cellsize``), or at the given centres for ``xllcenter``.

XYZ grid: one ``x y z`` point per line (spaces, tabs, commas or semicolons; ``#`` comments), the
points forming a complete regular grid in any order.

Errors are GeometryError naming the raster file and, where there is one, its line.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from .slopes import GeometryError

_HEADER_KEYS = ("ncols", "nrows", "xllcorner", "xllcenter", "yllcorner", "yllcenter", "cellsize",
                "dx", "dy", "nodata_value")


def read_asc(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read an ESRI ASCII grid: returns (x (nx,), y (ny,) ascending, z (ny, nx) with NaN for
    NODATA) [m]."""
    path = Path(path)
    lines = path.read_text(errors="replace").splitlines()
    header: dict[str, float] = {}
    k = 0
    while k < len(lines):
        words = lines[k].split()
        if not words:
            k += 1
            continue
        key = words[0].lower()
        if key in _HEADER_KEYS:
            if len(words) != 2:
                raise GeometryError(f"{path} line {k + 1}: header '{words[0]}' needs one value")
            try:
                header[key] = float(words[1])
            except ValueError:
                raise GeometryError(f"{path} line {k + 1}: header '{words[0]}' value "
                                    f"'{words[1]}' is not a number") from None
            k += 1
            continue
        if re.match(r"^[A-Za-z_]", words[0]):
            raise GeometryError(f"{path} line {k + 1}: unknown header '{words[0]}' (an ESRI "
                                "ASCII grid header has ncols, nrows, xllcorner/xllcenter, "
                                "yllcorner/yllcenter, cellsize, NODATA_value)")
        break
    for need in ("ncols", "nrows"):
        if need not in header:
            raise GeometryError(f"{path}: missing header '{need}' (not an ESRI ASCII grid?)")
    if "cellsize" not in header and not ("dx" in header and "dy" in header):
        raise GeometryError(f"{path}: missing header 'cellsize'")
    for axis in ("x", "y"):
        if (f"{axis}llcorner" in header) == (f"{axis}llcenter" in header):
            raise GeometryError(f"{path}: give exactly one of '{axis}llcorner' or '{axis}llcenter'")
    nx, ny = header["ncols"], header["nrows"]
    if nx != int(nx) or ny != int(ny) or nx < 2 or ny < 2:
        raise GeometryError(f"{path}: ncols and nrows must be integers >= 2, got {nx:g} and {ny:g}")
    nx, ny = int(nx), int(ny)
    dx = header.get("dx", header.get("cellsize"))
    dy = header.get("dy", header.get("cellsize"))
    if not (dx > 0 and dy > 0):
        raise GeometryError(f"{path}: cellsize must be positive")
    rows = []
    first_data = k
    for k in range(first_data, len(lines)):
        words = lines[k].split()
        if not words:
            continue
        try:
            vals = [float(w) for w in words]
        except ValueError:
            bad = next(w for w in words if not _is_float(w))
            raise GeometryError(f"{path} line {k + 1}: '{bad}' is not a number") from None
        if len(rows) >= ny:
            raise GeometryError(f"{path} line {k + 1}: more than nrows = {ny} rows of data")
        if len(vals) != nx:
            raise GeometryError(f"{path} line {k + 1}: expected ncols = {nx} values, got {len(vals)}")
        rows.append(vals)
    if len(rows) != ny:
        raise GeometryError(f"{path}: expected nrows = {ny} rows of data, got {len(rows)}")
    z = np.array(rows[::-1], dtype=np.float64)  # row 0 = southernmost
    if not np.all(np.isfinite(z)):
        raise GeometryError(f"{path}: elevations must be finite numbers")
    if "nodata_value" in header:
        z[z == header["nodata_value"]] = np.nan
    x0 = header["xllcenter"] if "xllcenter" in header else header["xllcorner"] + dx / 2
    y0 = header["yllcenter"] if "yllcenter" in header else header["yllcorner"] + dy / 2
    return x0 + dx * np.arange(nx), y0 + dy * np.arange(ny), z


def _is_float(w: str) -> bool:
    try:
        float(w)
        return True
    except ValueError:
        return False


def read_xyz(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read an XYZ point grid: returns (x (nx,), y (ny,) ascending, z (ny, nx)) [m]."""
    path = Path(path)
    pts = []
    for k, line in enumerate(path.read_text(errors="replace").splitlines()):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        words = [w for w in re.split(r"[\s,;]+", line) if w]
        if len(words) != 3:
            raise GeometryError(f"{path} line {k + 1}: expected 3 numbers 'x y z', got "
                                f"{len(words)} fields")
        try:
            pts.append([float(w) for w in words])
        except ValueError:
            bad = next(w for w in words if not _is_float(w))
            raise GeometryError(f"{path} line {k + 1}: '{bad}' is not a number") from None
    if len(pts) < 4:
        raise GeometryError(f"{path}: an XYZ grid needs at least 2 x 2 points, got {len(pts)}")
    p = np.array(pts)
    if not np.all(np.isfinite(p)):
        raise GeometryError(f"{path}: coordinates must be finite numbers")
    span = float(np.ptp(p[:, :2], axis=0).max()) or 1.0
    xs, ys = _axis_values(p[:, 0], span), _axis_values(p[:, 1], span)
    if xs.size < 2 or ys.size < 2:
        raise GeometryError(f"{path}: the points do not span a 2-D grid")
    if xs.size * ys.size != p.shape[0]:
        raise GeometryError(f"{path}: {p.shape[0]} points do not form a complete regular grid "
                            f"({xs.size} distinct x by {ys.size} distinct y = {xs.size * ys.size} "
                            "nodes)")
    for name, axis in (("x", xs), ("y", ys)):
        d = np.diff(axis)
        if np.ptp(d) > 1e-6 * max(d.max(), 1e-300):
            raise GeometryError(f"{path}: the {name} spacing is not uniform "
                                f"({d.min():g} to {d.max():g} m)")
    ix = np.searchsorted(xs, p[:, 0] - 1e-9 * span)
    iy = np.searchsorted(ys, p[:, 1] - 1e-9 * span)
    z = np.full((ys.size, xs.size), np.nan)
    seen = np.zeros_like(z, dtype=bool)
    if np.any(seen[iy, ix]) or len(set(zip(iy.tolist(), ix.tolist()))) != p.shape[0]:
        raise GeometryError(f"{path}: two points share the same grid node")
    z[iy, ix] = p[:, 2]
    return xs, ys, z


def _axis_values(values: np.ndarray, span: float) -> np.ndarray:
    """Distinct values of a coordinate, merging ones closer than 1e-9 of the span."""
    v = np.sort(values)
    keep = np.concatenate([[True], np.diff(v) > 1e-9 * span])
    return v[keep]


def read_raster(path: str | Path, fmt: str = "auto"):
    """Read a raster file as (x, y, z); fmt 'asc', 'xyz' or 'auto' (by the file's suffix:
    .asc/.grd -> asc, otherwise xyz)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"raster file not found: {path}")
    if fmt == "auto":
        fmt = "asc" if path.suffix.lower() in (".asc", ".grd") else "xyz"
    return read_asc(path) if fmt == "asc" else read_xyz(path)


def triangulate_grid(x, y, z, coarsen: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Triangulate a grid z (ny, nx) at nodes (x (nx,), y (ny,)) keeping every ``coarsen``-th node
    (and the last). Returns (vertices (V,3), triangles (F,3)) with upward normals."""
    coarsen = int(coarsen)
    if coarsen < 1:
        raise GeometryError("coarsen must be an integer >= 1")
    x, y, z = np.asarray(x, float), np.asarray(y, float), np.asarray(z, float)

    def keep(n: int) -> np.ndarray:
        idx = np.arange(0, n, coarsen)
        return idx if idx[-1] == n - 1 else np.append(idx, n - 1)

    jx, iy = keep(x.size), keep(y.size)
    xs, ys, zs = x[jx], y[iy], z[np.ix_(iy, jx)]
    ny, nx = zs.shape
    X, Y = np.meshgrid(xs, ys)
    node = np.arange(ny * nx).reshape(ny, nx)
    a, b = node[:-1, :-1].ravel(), node[:-1, 1:].ravel()
    c, d = node[1:, 1:].ravel(), node[1:, :-1].ravel()
    tris = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    order = np.argsort(np.concatenate([2 * np.arange(len(a)), 2 * np.arange(len(a)) + 1]),
                       kind="stable")
    tris = tris[order]
    zf = zs.ravel()
    tris = tris[np.all(np.isfinite(zf[tris]), axis=1)]
    if tris.shape[0] == 0:
        raise GeometryError("the raster has no cell with four valid elevations")
    used = np.unique(tris)
    remap = np.full(zf.size, -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    verts = np.column_stack([X.ravel(), Y.ravel(), zf])[used]
    return verts, remap[tris].astype(np.int32)


def raster_spacing(x, y) -> tuple[float, float]:
    return float(np.diff(x).mean()), float(np.diff(y).mean())


def load_raster(path: str | Path, coarsen: int = 1, fmt: str = "auto"
                ) -> tuple[np.ndarray, np.ndarray]:
    """Read and triangulate a raster file (see module doc)."""
    x, y, z = read_raster(path, fmt)
    if math.prod(z.shape) < 4:
        raise GeometryError(f"{path}: a raster needs at least 2 x 2 nodes")
    return triangulate_grid(x, y, z, coarsen)
