"""Rigid blocks made of overlapping spheres: shapes and mass properties of their union.

Mass properties are those of the *union* of the spheres (overlaps counted once), computed for unit
density by recursive octree subdivision of the bounding cube:

- a cell whose 8 corners are inside one sphere lies inside it (a ball is convex): its exact box
  moments are added;
- a cell farther than r from every sphere centre (box-to-point distance) is skipped;
- other cells are split in 8, down to ``max_depth``, where the cell-centre test decides.

Each cell only tests the spheres its parent was near, so the cost grows with the surface area,
not with the number of spheres squared. Units: lengths in m, volume in m^3, the unit-density
inertia tensor in m^5 (multiply by density [kg/m^3] to get kg m^2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

_CHILD_SIGNS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)],
                        dtype=np.float64)


@dataclass(frozen=True)
class MassProperties:
    """Unit-density mass properties of a shape, in the shape's own frame.

    volume [m^3]; centre: centre of mass (3,) [m]; inertia: (3,3) inertia tensor about the centre
    of mass for density 1 [m^5].
    """

    volume: float
    centre: np.ndarray
    inertia: np.ndarray


def union_mass_properties(spheres, max_depth: int | None = None,
                          cells_per_min_radius: float = 24.0) -> MassProperties:
    """Volume, centre of mass and unit-density inertia tensor of the union of spheres.

    spheres: (N,4) rows [x, y, z, r] [m]. The octree depth defaults to the one whose finest cell
    is at most ``min(r) / cells_per_min_radius`` (capped at 8 levels); relative errors are then
    below ~0.1 % on volume and inertia for typical clumps. A single sphere uses the closed form.
    """
    s = np.asarray(spheres, dtype=np.float64).reshape(-1, 4)
    if s.shape[0] == 0:
        raise ValueError("a clump needs at least one sphere")
    if np.any(s[:, 3] <= 0) or not np.all(np.isfinite(s)):
        raise ValueError("sphere radii must be positive and coordinates finite")
    centres, radii = s[:, :3], s[:, 3]
    if s.shape[0] == 1:
        r = radii[0]
        v = 4.0 / 3.0 * math.pi * r ** 3
        return MassProperties(v, centres[0].copy(), np.eye(3) * 0.4 * v * r * r)

    lo = (centres - radii[:, None]).min(axis=0)
    hi = (centres + radii[:, None]).max(axis=0)
    side = float((hi - lo).max()) * (1.0 + 1e-9)
    if max_depth is None:
        target = radii.min() / cells_per_min_radius
        max_depth = int(min(8, max(3, math.ceil(math.log2(side / target)))))

    # accumulators: volume, first moment, second moment (∫ x x^T dV)
    vol = 0.0
    m1 = np.zeros(3)
    m2 = np.zeros((3, 3))

    def add_boxes(c: np.ndarray, half: float) -> None:
        nonlocal vol, m1, m2
        if c.shape[0] == 0:
            return
        edge = 2.0 * half
        v = edge ** 3
        vol += v * c.shape[0]
        m1 += v * c.sum(axis=0)
        m2 += v * (c.T @ c) + np.eye(3) * (v * edge * edge / 12.0) * c.shape[0]

    cell_centre = ((lo + hi) / 2.0).reshape(1, 3)
    half = side / 2.0
    pair_cell = np.zeros(s.shape[0], dtype=np.int64)
    pair_sphere = np.arange(s.shape[0], dtype=np.int64)
    for depth in range(max_depth + 1):
        n_cells = cell_centre.shape[0]
        d = np.abs(cell_centre[pair_cell] - centres[pair_sphere])  # (P,3)
        r2 = radii[pair_sphere] ** 2
        near = (np.maximum(d - half, 0.0) ** 2).sum(axis=1) < r2
        pair_cell, pair_sphere, d, r2 = pair_cell[near], pair_sphere[near], d[near], r2[near]
        if depth == max_depth:
            inside = (d * d).sum(axis=1) <= r2
            hit = np.zeros(n_cells, dtype=bool)
            hit[pair_cell[inside]] = True
            add_boxes(cell_centre[hit], half)
            break
        full_pair = ((d + half) ** 2).sum(axis=1) <= r2  # farthest corner inside
        full = np.zeros(n_cells, dtype=bool)
        full[pair_cell[full_pair]] = True
        add_boxes(cell_centre[full], half)
        keep_pair = ~full[pair_cell]
        pair_cell, pair_sphere = pair_cell[keep_pair], pair_sphere[keep_pair]
        split = np.zeros(n_cells, dtype=bool)
        split[pair_cell] = True
        new_index = np.cumsum(split) - 1
        parents = cell_centre[split]
        half /= 2.0
        cell_centre = (parents[:, None, :] + _CHILD_SIGNS[None, :, :] * half).reshape(-1, 3)
        parent_of_pair = new_index[pair_cell]
        pair_cell = (parent_of_pair[:, None] * 8 + np.arange(8)[None, :]).reshape(-1)
        pair_sphere = np.repeat(pair_sphere, 8)

    com = m1 / vol
    second = m2 - vol * np.outer(com, com)  # ∫ (x - com)(x - com)^T dV
    inertia = np.eye(3) * np.trace(second) - second
    return MassProperties(float(vol), com, 0.5 * (inertia + inertia.T))


def principal_frame(inertia) -> tuple[np.ndarray, np.ndarray]:
    """Principal moments (ascending) and rotation R (det +1) with inertia = R diag(moments) R^T.

    The columns of R are the principal axes expressed in the input frame, so R maps principal-
    frame vectors to the input frame: x_input = R @ x_principal.
    """
    i = np.asarray(inertia, dtype=np.float64).reshape(3, 3)
    moments, axes = np.linalg.eigh(0.5 * (i + i.T))
    if np.linalg.det(axes) < 0:
        axes[:, 2] = -axes[:, 2]
    return moments, axes


@dataclass
class ClumpShape:
    """A rigid shape made of spheres, in its own frame.

    spheres: (N,4) rows [x, y, z, r] [m]; kind: 'sphere', 'clump' or 'box' (informative).
    """

    spheres: np.ndarray
    kind: str = "clump"
    _props: MassProperties | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        self.spheres = np.asarray(self.spheres, dtype=np.float64).reshape(-1, 4)
        if self.spheres.shape[0] == 0:
            raise ValueError("a shape needs at least one sphere")
        if np.any(self.spheres[:, 3] <= 0):
            raise ValueError("sphere radii must be positive")

    @property
    def mass_properties(self) -> MassProperties:
        """Unit-density mass properties of the union of the spheres (computed once)."""
        if self._props is None:
            self._props = union_mass_properties(self.spheres)
        return self._props

    def principal(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(principal moments for unit density [m^5], R shape<-principal, sphere offsets (N,3)
        in the principal frame relative to the centre of mass [m])."""
        props = self.mass_properties
        moments, rot = principal_frame(props.inertia)
        offsets = (self.spheres[:, :3] - props.centre) @ rot
        return moments, rot, offsets


def sphere(radius: float) -> ClumpShape:
    """A single sphere of ``radius`` [m] centred on the origin."""
    if not radius > 0:
        raise ValueError("sphere radius must be positive")
    return ClumpShape(np.array([[0.0, 0.0, 0.0, float(radius)]]), kind="sphere")


def clump(spheres) -> ClumpShape:
    """A clump of overlapping spheres, rows [x, y, z, r] [m]."""
    return ClumpShape(np.asarray(spheres, dtype=np.float64), kind="clump")


def box_sphere_centres(size, sphere_radius: float | None = None) -> tuple[np.ndarray, float]:
    """Sphere centres filling a box of edge lengths ``size`` [m] centred on the origin.

    Spheres of radius r (default ``min(size) / 4``, at most ``min(size) / 2``) sit on a regular
    grid inset by r from the faces (so they touch the box faces), with spacing <= r along each
    axis. Returns (centres (N,3) [m], r [m]).
    """
    size = np.asarray(size, dtype=np.float64).reshape(3)
    if np.any(size <= 0):
        raise ValueError("box size must be positive along x, y and z")
    r = float(size.min() / 4.0 if sphere_radius is None else sphere_radius)
    if not r > 0:
        raise ValueError("box sphere_radius must be positive")
    if r > size.min() / 2.0 * (1 + 1e-12):
        raise ValueError(f"box sphere_radius {r:g} m exceeds half the smallest edge "
                         f"({size.min() / 2.0:g} m)")
    axes = []
    for a in size:
        span = max(a - 2.0 * r, 0.0)
        n = int(math.ceil(span / r - 1e-9)) + 1 if span > 0 else 1
        axes.append(np.linspace(-span / 2.0, span / 2.0, n))
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return grid, r


def box(size, sphere_radius: float | None = None) -> ClumpShape:
    """A box of edge lengths ``size`` [a, b, c] [m] filled with overlapping spheres (see
    :func:`box_sphere_centres`; default radius min(size)/4). Its mass properties are those of the
    union of the spheres (less than the box: edges and corners are rounded; about 80 % of a
    cube's volume with the default radius)."""
    centres, r = box_sphere_centres(size, sphere_radius)
    return ClumpShape(np.column_stack([centres, np.full(len(centres), r)]), kind="box")
