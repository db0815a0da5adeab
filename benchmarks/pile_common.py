"""The settling-pile benchmark case, shared by the tdem bench and the YADE script.

Pure numpy (it is imported inside YADE's own Python too). Everything is SI.

Equal spheres of radius ``radius`` start on a loose cubic lattice (centre spacing
``SPACING`` radii, small random jitter) inside an open box of 10 triangles (floor + 4 walls)
and fall under gravity onto the floor and each other. Contact: linear spring k_n, incremental
tangential spring k_t = KT_OVER_KN k_n, Coulomb friction 30 deg, viscous normal dashpot giving a
restitution of 0.5 for a sphere pair (damping ratio from e with the reduced mass), no local damping.
"""

from __future__ import annotations

import math

import numpy as np

RADIUS = 0.01          # m
DENSITY = 2650.0       # kg/m^3
KN = 1.0e5             # N/m  (= E r with E = 1e7 Pa; overlap under a 50-sphere column ~ 0.5 % of r)
KT_OVER_KN = 0.3
FRICTION_DEG = 30.0
RESTITUTION = 0.5
GRAVITY = (0.0, 0.0, -9.81)
SPACING = 2.4          # lattice spacing in radii (gap 0.4 r)
JITTER = 0.1           # uniform jitter amplitude in radii, per coordinate
DT_SAFETY = 0.3        # dt = DT_SAFETY * sqrt(m / k_n)
SEED = 12345


def damping_ratio(e: float) -> float:
    """zeta of a linear spring-dashpot with restitution e: e = exp(-zeta pi / sqrt(1 - zeta^2))."""
    le = math.log(e)
    return -le / math.sqrt(math.pi ** 2 + le ** 2)


def sphere_mass(radius: float = RADIUS, density: float = DENSITY) -> float:
    return density * 4.0 / 3.0 * math.pi * radius ** 3


def time_step(radius: float = RADIUS) -> float:
    return DT_SAFETY * math.sqrt(sphere_mass(radius) / KN)


def lattice_shape(n: int) -> tuple[int, int, int]:
    """Columns in x and y and layers in z for n spheres (a roughly cubic block; last layer partial)."""
    nx = max(1, int(math.ceil(n ** (1.0 / 3.0))))
    nz = int(math.ceil(n / (nx * nx)))
    return nx, nx, nz


def pile(n: int, radius: float = RADIUS, seed: int = SEED) -> dict:
    """Initial sphere centres (n,3), the box (vertices (10... ,3), triangles (10,3)) and the parameters."""
    nx, ny, nz = lattice_shape(n)
    s = SPACING * radius
    i = np.arange(n)
    ix, iy, iz = i % nx, (i // nx) % ny, i // (nx * ny)
    centres = np.stack([(ix + 0.5) * s, (iy + 0.5) * s, radius + (SPACING - 2.0) * radius + iz * s], axis=1)
    rng = np.random.default_rng(seed)
    centres = centres + rng.uniform(-JITTER * radius, JITTER * radius, size=(n, 3))

    lx, ly = nx * s, ny * s
    h = float(centres[:, 2].max() + 2.0 * s)
    # 8 corners: bottom 0-3, top 4-7
    v = np.array(
        [[0, 0, 0], [lx, 0, 0], [lx, ly, 0], [0, ly, 0], [0, 0, h], [lx, 0, h], [lx, ly, h], [0, ly, h]],
        dtype=np.float64,
    )
    tri = np.array(
        [
            [0, 1, 2], [0, 2, 3],  # floor (normal +z)
            [0, 4, 5], [0, 5, 1],  # y = 0 wall
            [1, 5, 6], [1, 6, 2],  # x = lx wall
            [2, 6, 7], [2, 7, 3],  # y = ly wall
            [3, 7, 4], [3, 4, 0],  # x = 0 wall
        ],
        dtype=np.int64,
    )
    m = sphere_mass(radius)
    return dict(
        n=n,
        radius=radius,
        density=DENSITY,
        mass=m,
        centres=centres,
        box_vertices=v,
        box_triangles=tri,
        kn=KN,
        kt=KT_OVER_KN * KN,
        friction_deg=FRICTION_DEG,
        restitution=RESTITUTION,
        damping_ratio=damping_ratio(RESTITUTION),
        gravity=np.array(GRAVITY),
        dt=time_step(radius),
        lattice=(nx, ny, nz),
    )


def settle_time(case: dict) -> float:
    """Simulated time after which the pile is dense (free fall of the top layer, twice, + 0.3 s).

    Measured with YADE on the 1k pile: the contact count stops growing after about 0.6-0.8 s."""
    h = float(case["centres"][:, 2].max())
    g = float(np.linalg.norm(case["gravity"]))
    return 2.0 * math.sqrt(2.0 * h / g) + 0.3


def warmup_steps(case: dict) -> int:
    return int(math.ceil(settle_time(case) / case["dt"]))


def dashpot(kn: float, m_eff: float, zeta: float) -> float:
    """c_n = 2 zeta sqrt(m_eff k_n)."""
    return 2.0 * zeta * math.sqrt(m_eff * kn)
