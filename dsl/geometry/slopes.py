"""Slope surfaces as triangle meshes: (vertices (V,3) float64 [m], triangles (F,3) int32).

Generated surfaces are extruded profiles: a polyline in the x-z plane (x horizontal, downslope;
z up) swept over y in [-width/2, width/2]. Every profile segment and the y extent are split so no
triangle edge along the profile or along y exceeds ``facet_size`` (the quad diagonals are up to
sqrt(2) longer). Vertices are shared, so the surface is a connected manifold with boundary, and
every triangle is wound counter-clockwise seen from above/outside (normals point up and away from
the wall).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .rotations import matrix_from_euler_xyz_deg


class GeometryError(ValueError):
    """Invalid geometry input; ``subpath`` locates the offending key below the geometry's own
    section, e.g. ``('benches', 0, 'at')`` or ``('triangles', 3)``."""

    def __init__(self, message: str, subpath: tuple = ()) -> None:
        super().__init__(message)
        self.subpath = tuple(subpath)


MAX_GENERATED_FACETS = 1_000_000
"""Most facets a generated slope may have (2 per profile piece per strip across the width)."""


def _pieces(length: float, facet_size: float) -> int:
    return max(1, math.ceil(length / facet_size - 1e-9))


def _check_facet_count(points, width: float, facet_size: float) -> None:
    """GeometryError naming facet_size when the surface would have more than
    MAX_GENERATED_FACETS facets (before any array is made)."""
    pts = np.asarray(points, dtype=np.float64)
    lengths = np.hypot(*np.diff(pts, axis=0).T) if len(pts) > 1 else np.zeros(0)
    along = sum(_pieces(float(v), facet_size) for v in lengths if v > 0)
    count = 2.0 * along * _pieces(width, facet_size)
    if count > MAX_GENERATED_FACETS:
        raise GeometryError(f"facet_size {facet_size:g} m would make {count:.3g} facets, more than "
                            f"the {MAX_GENERATED_FACETS:.0e} a generated slope may have; use a "
                            "larger facet_size", ("facet_size",))


def _subdivide_profile(points: list[tuple[float, float]], facet_size: float) -> np.ndarray:
    """Split each segment of an x-z polyline into pieces no longer than facet_size [m]."""
    out = [np.asarray(points[0], dtype=np.float64)]
    for a, b in zip(points[:-1], points[1:]):
        a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
        length = float(np.hypot(*(b - a)))
        if length <= 0.0:
            continue
        n = _pieces(length, facet_size)
        for k in range(1, n + 1):
            out.append(a + (b - a) * (k / n))
    return np.array(out)


def extrude_profile(profile_xz, width: float, facet_size: float,
                    origin=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """Sweep an x-z polyline (ordered with x increasing downslope) over y in [-w/2, w/2].

    profile_xz: (P,2) [m]; width [m]; facet_size [m]. Returns (vertices, triangles), upward normals.
    """
    if width > 0 and facet_size > 0:
        _check_facet_count(profile_xz, width, facet_size)
    prof = _subdivide_profile([tuple(p) for p in np.asarray(profile_xz, float)], facet_size)
    if prof.shape[0] < 2:
        raise GeometryError("the profile has zero length")
    if not width > 0:
        raise GeometryError("width must be positive")
    m = _pieces(width, facet_size)
    ys = np.linspace(-width / 2.0, width / 2.0, m + 1)
    n_prof = prof.shape[0]
    vx = np.repeat(prof[:, 0], m + 1)
    vz = np.repeat(prof[:, 1], m + 1)
    vy = np.tile(ys, n_prof)
    vertices = np.column_stack([vx, vy, vz]) + np.asarray(origin, dtype=np.float64).reshape(1, 3)
    i, j = np.meshgrid(np.arange(n_prof - 1), np.arange(m), indexing="ij")
    i, j = i.ravel(), j.ravel()
    v00 = i * (m + 1) + j
    v10 = (i + 1) * (m + 1) + j
    v01 = v00 + 1
    v11 = v10 + 1
    # (profile direction) x (y direction) points up/outward for a profile with dx >= 0
    tri = np.concatenate([np.column_stack([v00, v10, v01]), np.column_stack([v10, v11, v01])])
    order = np.argsort(np.concatenate([2 * np.arange(len(v00)), 2 * np.arange(len(v00)) + 1]),
                       kind="stable")
    return vertices, tri[order].astype(np.int32)


def highwall_profile(height: float, face_angle_deg: float, crest_length: float = 5.0,
                     toe_length: float = 15.0, benches=()) -> list[tuple[float, float]]:
    """Corner points (x, z) [m] of a benched highwall profile, crest first.

    benches: iterable of (at [m], width [m]) or mappings {at, width, face_angle_deg}; 0 < at <
    height. A bench's optional face_angle_deg [deg] is the dip of the face below it (default the
    wall's face_angle_deg), so a wall of several faces with their own angles and heights is a
    list of benches.
    """
    if not height > 0:
        raise GeometryError("height must be positive")
    if not 0 < face_angle_deg <= 90:
        raise GeometryError("face_angle_deg must be in (0, 90]")
    if crest_length < 0 or toe_length < 0:
        raise GeometryError("crest_length and toe_length must not be negative")
    rows = []
    for k, b in enumerate(benches):
        if isinstance(b, dict):
            at, w, below = b["at"], b["width"], b.get("face_angle_deg", face_angle_deg)
        else:
            at, w, below = (tuple(b) + (face_angle_deg,))[:3]
        if not 0 < below <= 90:
            raise GeometryError("face_angle_deg must be in (0, 90]",
                                subpath=("benches", k, "face_angle_deg"))
        if not 0 < at < height:
            raise GeometryError(f"bench at {at:g} m is not strictly between the toe (0 m) and the "
                                f"crest ({height:g} m)", subpath=("benches", k, "at"))
        if not w > 0:
            raise GeometryError("bench width must be positive", subpath=("benches", k, "width"))
        rows.append((float(at), float(w), k, float(below)))
    rows.sort(key=lambda r: -r[0])
    for (a0, _, _, _), (a1, _, k1, _) in zip(rows[:-1], rows[1:]):
        if a0 == a1:
            raise GeometryError(f"two benches at the same elevation {a0:g} m", subpath=("benches", k1, "at"))
    def run_per_drop(angle_deg: float) -> float:
        angle = math.radians(angle_deg)
        return math.cos(angle) / math.sin(angle)  # 0 for a vertical face

    pts = []
    if crest_length > 0:
        pts.append((-float(crest_length), float(height)))
    x, z = 0.0, float(height)
    pts.append((x, z))
    angle = face_angle_deg
    for at, w, _, below in rows:
        x += (z - at) * run_per_drop(angle)
        z = at
        pts.append((x, z))
        x += w
        pts.append((x, z))
        angle = below
    x += z * run_per_drop(angle)
    pts.append((x, 0.0))
    if toe_length > 0:
        pts.append((x + float(toe_length), 0.0))
    return pts


def highwall(height: float, face_angle_deg: float, width: float, crest_length: float = 5.0,
             toe_length: float = 15.0, benches=(), facet_size: float = 2.0
             ) -> tuple[np.ndarray, np.ndarray]:
    """A benched highwall (see module doc): crest at z = height for x in [-crest_length, 0], face
    dipping at face_angle_deg [deg] towards +x down to z = 0, benches {at [m], width [m]}, toe
    ground of toe_length [m]; y in [-width/2, width/2] [m]; edges <= facet_size [m]."""
    if not facet_size > 0:
        raise GeometryError("facet_size must be positive")
    profile = highwall_profile(height, face_angle_deg, crest_length, toe_length, benches)
    return extrude_profile(profile, width, facet_size)


def incline(angle_deg: float, length: float, width: float, facet_size: float = 2.0,
            origin=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """A rectangular plane centred on ``origin`` [m], dipping at angle_deg [deg] towards +x:
    z - z0 = -tan(angle)·(x - x0); length [m] along the dip (in the plane), width [m] along y.
    angle 0 gives a flat floor."""
    if not 0 <= angle_deg < 90:
        raise GeometryError("angle_deg must be in [0, 90)")
    if not (length > 0 and width > 0 and facet_size > 0):
        raise GeometryError("length, width and facet_size must be positive")
    a = math.radians(angle_deg)
    half = length / 2.0
    profile = [(-half * math.cos(a), half * math.sin(a)), (half * math.cos(a), -half * math.sin(a))]
    return extrude_profile(profile, width, facet_size, origin)


def facets_from_arrays(vertices, triangles) -> tuple[np.ndarray, np.ndarray]:
    """Check and convert explicit facets: vertices (V,3) [m], triangles (F,3) 0-based indices.
    Raises GeometryError (with ``subpath``) on an index out of range or a zero-area triangle."""
    v = np.asarray(vertices, dtype=np.float64)
    t = np.asarray(triangles)
    if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 3:
        raise GeometryError("vertices must be a list of at least 3 [x, y, z] rows", subpath=("vertices",))
    if t.ndim != 2 or t.shape[1] != 3 or t.shape[0] < 1:
        raise GeometryError("triangles must be a list of [i, j, k] rows", subpath=("triangles",))
    if not np.all(np.isfinite(v)):
        raise GeometryError("vertex coordinates must be finite", subpath=("vertices",))
    t = t.astype(np.int64)
    for k, row in enumerate(t):
        if row.min() < 0 or row.max() >= v.shape[0]:
            raise GeometryError(f"triangle {k} uses vertex index out of range 0..{v.shape[0] - 1}",
                                subpath=("triangles", k))
    area2 = np.linalg.norm(np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]]), axis=1)
    scale = float(np.ptp(v, axis=0).max()) if v.shape[0] else 0.0
    bad = np.nonzero(area2 <= 1e-12 * max(scale, 1e-300) ** 2)[0]
    if scale <= 0.0:
        raise GeometryError("all vertices coincide (zero-size geometry)", subpath=("vertices",))
    if bad.size:
        raise GeometryError(f"triangle {int(bad[0])} has zero area", subpath=("triangles", int(bad[0])))
    return v.copy(), t.astype(np.int32)


def transform_vertices(vertices, scale: float = 1.0, rotate_deg=(0.0, 0.0, 0.0),
                       translate=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Scale [-], then rotate (intrinsic x-y-z Euler angles [deg]), then translate [m]."""
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3) * float(scale)
    rot = matrix_from_euler_xyz_deg(rotate_deg)
    return v @ rot.T + np.asarray(translate, dtype=np.float64).reshape(1, 3)


def trimesh_load(path: Path, what: str = "mesh file", **kwargs):
    """``trimesh.load(path, **kwargs)`` with every failure a GeometryError that says what is
    wrong with the file (trimesh raises many exception types, and an ImportError of an optional
    decoder such as charset_normalizer for text that is not UTF-8). FileNotFoundError when
    there is no such file."""
    import trimesh

    path = Path(path)
    if path.is_dir():
        raise GeometryError(f"{what} {path} is a folder, not a file")
    if not path.is_file():
        raise FileNotFoundError(f"{what} not found: {path}")
    try:
        return trimesh.load(str(path), **kwargs)
    except ImportError as exc:
        raise GeometryError(f"cannot read {what} {path}: it is neither UTF-8 text nor a binary "
                            f"mesh trimesh recognises (decoding other text needs {exc.name or exc}: "
                            "pip install charset-normalizer, or save the file as UTF-8)") from None
    except MemoryError:
        raise GeometryError(f"cannot read {what} {path}: it is too large to load") from None
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise GeometryError(f"cannot read {what} {path}: {exc or type(exc).__name__}") from None


def load_mesh_file(path: str | Path, scale: float = 1.0, rotate_deg=(0.0, 0.0, 0.0),
                   translate=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """Read a triangle mesh with trimesh (STL, OBJ, PLY, OFF, GLB...), merge duplicate vertices,
    apply the transform. Raises FileNotFoundError or GeometryError."""
    path = Path(path)
    mesh = trimesh_load(path, force="mesh", process=True)
    faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))))
    verts = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), dtype=np.float64)
    if faces.size == 0 or verts.size == 0:
        raise GeometryError(f"mesh file {path} contains no triangles")
    verts = transform_vertices(verts, scale, rotate_deg, translate)
    return facets_from_arrays(verts, faces)
