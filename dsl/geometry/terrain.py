"""Slope surfaces beyond the plain generators: named parts, seeded roughness, regions.

- Parts: each facet of a slope can carry a part name: the highwall generator names its facets
  ``crest``, ``face``, ``bench`` and ``toe``; a mesh file names them after its objects/groups
  (OBJ ``o``/``g``, GLB nodes...). Regions select facets by part, box or elevation range.
- Roughness: a seeded, smooth random field (a sum of random cosine modes with a Gaussian spectrum,
  so its correlation is exp(-r^2 / (2 l^2)) for correlation length l) displaces every vertex
  along its (area-weighted) normal; ``amplitude`` is the standard deviation of the displacement.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .rotations import matrix_from_euler_xyz_deg
from .slopes import GeometryError, facets_from_arrays, highwall_profile, trimesh_load

ROUGHNESS_MODES = 96


def roughness_field(points, amplitude: float, correlation_length: float, seed: int) -> np.ndarray:
    """(P,) smooth random field at points (P,3) [m] with standard deviation ``amplitude`` [m] and
    Gaussian correlation of length ``correlation_length`` [m]; the same seed gives the same field."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    rng = np.random.default_rng(int(seed))
    k = rng.normal(0.0, 1.0 / float(correlation_length), size=(ROUGHNESS_MODES, 3))
    phase = rng.uniform(0.0, 2.0 * math.pi, size=ROUGHNESS_MODES)
    return float(amplitude) * math.sqrt(2.0 / ROUGHNESS_MODES) * np.cos(p @ k.T + phase).sum(axis=1)


def vertex_normals(vertices, triangles) -> np.ndarray:
    """(V,3) unit area-weighted vertex normals (zero for unused vertices)."""
    v = np.asarray(vertices, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64)
    fn = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    n = np.zeros_like(v)
    for c in range(3):
        np.add.at(n, t[:, c], fn)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)


def roughen(vertices, triangles, amplitude: float, correlation_length: float, seed: int
            ) -> np.ndarray:
    """Vertices displaced along their normals by :func:`roughness_field`."""
    v = np.asarray(vertices, dtype=np.float64)
    d = roughness_field(v, amplitude, correlation_length, seed)
    return v + vertex_normals(v, triangles) * d[:, None]


def highwall_parts(height: float, face_angle_deg: float, crest_length: float, toe_length: float,
                   benches, vertices, triangles) -> np.ndarray:
    """(F,) part name of each highwall facet: 'crest', 'face', 'bench' or 'toe' (by the profile
    segment under the facet's centroid)."""
    pts = np.array(highwall_profile(height, face_angle_deg, crest_length, toe_length, benches))
    labels = []
    for a, b in zip(pts[:-1], pts[1:]):
        if abs(b[1] - a[1]) > 1e-12:
            labels.append("face")
        elif abs(a[1] - height) < 1e-12 and b[0] <= 1e-12:
            labels.append("crest")
        elif abs(a[1]) < 1e-12:
            labels.append("toe")
        else:
            labels.append("bench")
    v, t = np.asarray(vertices), np.asarray(triangles)
    cen = v[t].mean(axis=1)[:, [0, 2]]
    dist = np.empty((cen.shape[0], len(labels)))
    for k, (a, b) in enumerate(zip(pts[:-1], pts[1:])):
        ab = b - a
        s = np.clip(((cen - a) @ ab) / float(ab @ ab), 0.0, 1.0)
        dist[:, k] = np.linalg.norm(cen - (a + s[:, None] * ab), axis=1)
    return np.array(labels, dtype=object)[dist.argmin(axis=1)]


def load_mesh_parts(path: str | Path, scale: float = 1.0, rotate_deg=(0.0, 0.0, 0.0),
                    translate=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read a mesh file with trimesh keeping its objects/groups apart: (vertices, triangles,
    part name of each triangle). Coincident vertices of different parts are welded."""
    import trimesh

    path = Path(path)
    kwargs = ({"split_objects": True, "split_groups": True, "group_material": False,
               "maintain_order": True} if path.suffix.lower() == ".obj" else {})
    loaded = trimesh_load(path, process=False, **kwargs)
    pieces = []
    if isinstance(loaded, trimesh.Scene):
        for node in loaded.graph.nodes_geometry:
            transform, geom_name = loaded.graph[node]
            geom = loaded.geometry[geom_name]
            if not hasattr(geom, "faces") or len(geom.faces) == 0:
                continue
            verts = trimesh.transform_points(np.asarray(geom.vertices, float), transform)
            pieces.append((str(geom_name), verts, np.asarray(geom.faces)))
    elif hasattr(loaded, "faces") and len(loaded.faces):
        pieces.append((path.stem, np.asarray(loaded.vertices, float), np.asarray(loaded.faces)))
    if not pieces:
        raise GeometryError(f"mesh file {path} contains no triangles")
    verts, tris, names = [], [], []
    offset = 0
    for name, v, f in pieces:
        verts.append(v)
        tris.append(f + offset)
        names += [name] * len(f)
        offset += len(v)
    v = np.concatenate(verts)
    t = np.concatenate(tris)
    # weld coincident vertices (STL-style meshes and part seams)
    span = float(np.ptp(v, axis=0).max()) or 1.0
    key = np.round(v / (span * 1e-9)).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    v, t = v[first], inverse.reshape(-1)[t]
    area2 = np.linalg.norm(np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]]), axis=1)
    good = area2 > 1e-12 * span * span
    t, names = t[good], np.array(names, dtype=object)[good]
    v = v * float(scale) @ matrix_from_euler_xyz_deg(rotate_deg).T + np.asarray(translate, float)
    v, t = facets_from_arrays(v, t)
    return v, t, names


def select_facets(vertices, triangles, parts, part: str | None = None, box=None,
                  elevation=None) -> np.ndarray:
    """(F,) bool of the facets selected by part name, by a box [[xmin, ymin, zmin], [xmax, ymax,
    zmax]] containing the facet centroid, or by an elevation range [zmin, zmax] of the centroid."""
    v, t = np.asarray(vertices), np.asarray(triangles)
    cen = v[t].mean(axis=1)
    if part is not None:
        return np.asarray(parts) == part
    if box is not None:
        lo, hi = np.asarray(box[0], float), np.asarray(box[1], float)
        return np.all((cen >= lo) & (cen <= hi), axis=1)
    lo, hi = elevation
    return (cen[:, 2] >= lo) & (cen[:, 2] <= hi)
