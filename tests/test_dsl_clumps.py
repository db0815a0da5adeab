"""Mass properties of unions of overlapping spheres (dsl.geometry.clumps), no Taichi."""

import math

import numpy as np
import pytest

from dsl.geometry.clumps import box, box_sphere_centres, principal_frame, union_mass_properties

TOL = 5e-3  # 0.5 % relative: octree (finest cell <= r_min/12) vs a 200^3 voxel grid


def voxel_mass_properties(spheres, n=200):
    """Independent reference: cell-centre test on an n^3 grid over the bounding box, slab by slab.
    Returns (volume, centre, inertia tensor for unit density)."""
    s = np.asarray(spheres, float)
    lo = (s[:, :3] - s[:, 3:]).min(axis=0)
    hi = (s[:, :3] + s[:, 3:]).max(axis=0)
    h = (hi - lo) / n
    axes = [lo[i] + (np.arange(n) + 0.5) * h[i] for i in range(3)]
    X, Y = np.meshgrid(axes[0], axes[1], indexing="ij")
    dv = float(np.prod(h))
    vol = 0.0
    m1 = np.zeros(3)
    m2 = np.zeros((3, 3))
    for z in axes[2]:
        inside = np.zeros(X.shape, bool)
        for x, y, zc, r in s:
            inside |= (X - x) ** 2 + (Y - y) ** 2 + (z - zc) ** 2 <= r * r
        p = np.column_stack([X[inside], Y[inside], np.full(inside.sum(), z)])
        vol += p.shape[0] * dv
        m1 += p.sum(axis=0) * dv
        m2 += p.T @ p * dv
    com = m1 / vol
    second = m2 - vol * np.outer(com, com)
    return vol, com, np.eye(3) * np.trace(second) - second


def rel(a, b):
    return np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b))


@pytest.mark.parametrize("seed", [0, 1])
def test_random_overlapping_clump_matches_voxel_grid(seed):
    rng = np.random.default_rng(seed)
    spheres = np.column_stack([rng.uniform(-0.2, 0.2, (8, 3)), rng.uniform(0.08, 0.16, 8)])
    props = union_mass_properties(spheres)
    vol, com, inertia = voxel_mass_properties(spheres)
    size = (spheres[:, :3] + spheres[:, 3:]).max() - (spheres[:, :3] - spheres[:, 3:]).min()
    assert props.volume == pytest.approx(vol, rel=TOL)
    assert np.max(np.abs(props.centre - com)) < TOL * size
    assert rel(props.inertia, inertia) < TOL
    # union, not sum: overlapping spheres have less volume than the sum of their volumes
    assert props.volume < (4 / 3 * math.pi * spheres[:, 3] ** 3).sum() * 0.95


def test_highwall_block_matches_voxel_grid():
    spheres = [[0, 0, 0, .15], [.12, 0, 0, .13], [-.12, .02, 0, .12], [0, .11, .02, .12],
               [0, -.1, 0, .12], [.02, 0, .1, .12], [0, 0, -.1, .12], [.1, .08, .06, .1]]
    props = union_mass_properties(spheres)
    vol, com, inertia = voxel_mass_properties(spheres)
    assert props.volume == pytest.approx(vol, rel=TOL)
    assert rel(props.inertia, inertia) < TOL


def test_two_equal_spheres_lens_closed_form():
    r, d = 0.3, 0.25
    spheres = [[-d / 2, 0, 0, r], [d / 2, 0, 0, r]]
    props = union_mass_properties(spheres)
    lens = math.pi * (4 * r + d) * (2 * r - d) ** 2 / 12  # intersection of two balls
    exact = 2 * 4 / 3 * math.pi * r ** 3 - lens
    assert props.volume == pytest.approx(exact, rel=1e-3)
    assert np.allclose(props.centre, 0, atol=1e-6)
    # axial moment: integral of (pi/2) rho(x)^4 dx over the union (a solid of revolution)
    x = np.linspace(-d / 2 - r, d / 2 + r, 200001)
    rho2 = np.maximum(r * r - (np.abs(x) - d / 2) ** 2, 0.0)
    rho2 = np.where(np.abs(x) <= d / 2, np.maximum(r * r - (d / 2 - np.abs(x)) ** 2, rho2), rho2)
    i_axial = np.trapezoid(math.pi / 2 * rho2 ** 2, x)
    i_trans = np.trapezoid(math.pi * rho2 * (rho2 / 4 + x * x), x)
    assert props.inertia[0, 0] == pytest.approx(i_axial, rel=2e-3)
    assert props.inertia[1, 1] == pytest.approx(i_trans, rel=2e-3)
    assert props.inertia[2, 2] == pytest.approx(i_trans, rel=2e-3)
    assert abs(props.inertia[0, 1]) < 1e-6 * i_axial


def test_single_sphere_closed_form_and_contained_sphere():
    p = union_mass_properties([[1, 2, 3, 0.5]])
    v = 4 / 3 * math.pi * 0.125
    assert p.volume == pytest.approx(v)
    assert np.allclose(p.inertia, np.eye(3) * 0.4 * v * 0.25)
    # a sphere inside another adds nothing
    q = union_mass_properties([[0, 0, 0, 0.5], [0.1, 0, 0, 0.2]])
    assert q.volume == pytest.approx(v, rel=1e-3)
    assert np.allclose(q.inertia, np.eye(3) * 0.4 * v * 0.25, rtol=2e-3, atol=1e-6)


def test_principal_frame_is_a_rotation_diagonalising_the_tensor():
    rng = np.random.default_rng(5)
    spheres = np.column_stack([rng.uniform(-0.2, 0.2, (5, 3)), rng.uniform(0.1, 0.15, 5)])
    props = union_mass_properties(spheres)
    moments, rot = principal_frame(props.inertia)
    assert np.linalg.det(rot) == pytest.approx(1.0)
    assert np.allclose(rot.T @ rot, np.eye(3), atol=1e-12)
    assert np.allclose(rot @ np.diag(moments) @ rot.T, props.inertia, atol=1e-12)
    assert np.all(np.diff(moments) >= 0)


def test_box_filling():
    centres, r = box_sphere_centres([1.0, 0.6, 0.4])
    assert r == pytest.approx(0.1)  # default min(size)/4
    # spheres touch the faces, spacing <= r
    assert np.allclose(centres.min(axis=0) - r, [-0.5, -0.3, -0.2])
    assert np.allclose(centres.max(axis=0) + r, [0.5, 0.3, 0.2])
    for k in range(3):
        gaps = np.diff(np.unique(centres[:, k].round(12)))
        assert np.all(gaps <= r + 1e-12)
    b = box([0.4, 0.4, 0.4], sphere_radius=0.1)
    assert b.spheres.shape == (27, 4)
    v = b.mass_properties.volume
    # union of the spheres: edges and corners are rounded, about 80 % of the box for r = a/4
    assert 0.75 * 0.064 < v < 0.064
    with pytest.raises(ValueError):
        box([0.4, 0.4, 0.4], sphere_radius=0.3)
