"""Blocks from closed rock meshes: the solid's mass properties and a filling with N spheres.

The mesh must be watertight (every edge shared by exactly two faces, consistently wound); its
volume, centre of mass and inertia tensor (unit density) come from trimesh's exact polyhedral
integrals.

Filling (greedy coverage of inscribed spheres):

1. a regular grid of about ``samples`` points over the bounding box; the points inside the solid
   (generalised winding number > 1/2) are the volume to cover;
2. every inside point is a candidate centre, with the radius of the largest sphere centred there
   that stays inside the solid (its distance to the surface);
3. N times, the candidate whose sphere covers the most still-uncovered inside points is taken.

The inscribed spheres never leave the solid, so their union's volume is below the solid's
(fit 'inscribed'). With fit 'volume' (the default) every radius is then scaled by one factor,
found by a few fixed-point steps, until the union's volume equals the solid's (to ~0.5 %): the
spheres bulge slightly out of flat faces and fall short of sharp corners, and the principal
inertias come much closer to the solid's. The report (:class:`FillReport`) states the differences
for volume and each principal moment.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tdem.surface import closest_distance, winding_number

from .clumps import ClumpShape, MassProperties, principal_frame, union_mass_properties
from .slopes import GeometryError, trimesh_load


@dataclass
class FillReport:
    """How the clump compares with the solid (unit density): volumes [m^3], principal moments
    [m^5], relative errors (clump - solid) / solid [-]."""

    solid_volume: float
    clump_volume: float
    volume_error: float
    solid_principal_inertia: list
    clump_principal_inertia: list
    inertia_errors: list
    sphere_count: int
    solid_centre: list
    clump_centre_offset: float
    """distance between the two centres of mass [m]"""

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def load_solid(path: str | Path, scale: float = 1.0):
    """Read a closed mesh with trimesh; returns the trimesh.Trimesh (scaled). Raises
    FileNotFoundError or GeometryError (unreadable, no triangles, not watertight)."""
    import trimesh

    path = Path(path)
    mesh = trimesh_load(path, "block mesh", force="mesh", process=True)
    if not hasattr(mesh, "faces") or len(mesh.faces) == 0:
        raise GeometryError(f"block mesh {path} contains no triangles")
    mesh.apply_scale(float(scale))
    if not mesh.is_watertight:
        edges = trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)
        raise GeometryError(f"block mesh {path} is not watertight: {len(edges)} edge(s) belong to "
                            "only one face (a hole in the surface); a block mesh must be a closed "
                            "surface so its volume and inertia are defined")
    if not mesh.is_winding_consistent:
        raise GeometryError(f"block mesh {path} is not consistently wound (some faces are flipped)")
    if mesh.volume < 0:
        mesh.invert()
    if not mesh.volume > 0:
        raise GeometryError(f"block mesh {path} encloses no volume")
    return mesh


def solid_mass_properties(mesh) -> MassProperties:
    """Unit-density volume [m^3], centre [m] and inertia tensor about the centre [m^5]."""
    inertia = np.asarray(mesh.moment_inertia, dtype=np.float64) / float(mesh.density)
    return MassProperties(float(mesh.volume), np.asarray(mesh.center_mass, dtype=np.float64),
                          0.5 * (inertia + inertia.T))


def fill_spheres(vertices, triangles, count: int, samples: int = 6000) -> np.ndarray:
    """(N,4) spheres [x, y, z, r] inscribed in the closed mesh, chosen by greedy coverage."""
    v = np.asarray(vertices, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64)
    lo, hi = v.min(axis=0), v.max(axis=0)
    ext = hi - lo
    h = float(np.prod(ext) / samples) ** (1.0 / 3.0)
    axes = [lo[k] + h * (np.arange(max(2, int(np.ceil(ext[k] / h)))) + 0.5) for k in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    inside = grid[winding_number(grid, v, t) > 0.5]
    if inside.shape[0] < 1:
        raise GeometryError("the block mesh is too thin to be filled with spheres")
    radius = closest_distance(inside, v, t)
    ok = radius > 0.25 * h
    cand, rad = inside[ok], radius[ok]
    if cand.shape[0] == 0:
        cand, rad = inside, np.maximum(radius, 1e-9)
    d2 = ((cand[:, None, :] - inside[None, :, :]) ** 2).sum(axis=-1)
    cover = (d2 <= (rad[:, None] ** 2)).astype(np.float32)  # (candidates, points)
    uncovered = np.ones(inside.shape[0], dtype=np.float32)
    chosen = []
    for _ in range(int(count)):
        gain = cover @ uncovered
        gain[chosen] = -1.0
        k = int(np.argmax(gain))
        if gain[k] <= 0 and chosen:
            break  # everything is covered: fewer spheres suffice
        chosen.append(k)
        uncovered *= 1.0 - cover[k]
    return np.column_stack([cand[chosen], rad[chosen]])


def fit_volume(spheres: np.ndarray, volume: float, iterations: int = 4) -> np.ndarray:
    """Spheres with every radius scaled by one factor so their union's volume is ``volume``."""
    s = np.array(spheres, dtype=np.float64)
    factor = 1.0
    for _ in range(iterations):
        trial = s.copy()
        trial[:, 3] *= factor
        factor *= (volume / union_mass_properties(trial).volume) ** (1.0 / 3.0)
    s[:, 3] *= factor
    return s


def mesh_block(path: str | Path, count: int, scale: float = 1.0, mass_from: str = "solid",
               fit: str = "volume") -> tuple[ClumpShape, FillReport]:
    """A block from a closed mesh file filled with ``count`` spheres. fit 'volume' or
    'inscribed' (see module doc); mass_from 'solid': the body gets the solid's mass properties
    (the spheres give its contact surface); 'spheres': the union of the spheres'. Returns
    (shape, report)."""
    mesh = load_solid(path, scale)
    solid = solid_mass_properties(mesh)
    spheres = fill_spheres(mesh.vertices, mesh.faces, count)
    if fit == "volume":
        spheres = fit_volume(spheres, solid.volume)
    union = union_mass_properties(spheres)
    ms, _ = principal_frame(solid.inertia)
    mc, _ = principal_frame(union.inertia)
    report = FillReport(
        solid_volume=solid.volume, clump_volume=union.volume,
        volume_error=(union.volume - solid.volume) / solid.volume,
        solid_principal_inertia=ms.tolist(), clump_principal_inertia=mc.tolist(),
        inertia_errors=((mc - ms) / ms).tolist(), sphere_count=int(spheres.shape[0]),
        solid_centre=solid.centre.tolist(),
        clump_centre_offset=float(np.linalg.norm(union.centre - solid.centre)))
    props = solid if mass_from == "solid" else union
    shape = ClumpShape(spheres, kind="mesh", _props=props)
    return shape, report
