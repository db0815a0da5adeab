"""Slope generators, explicit facets, mesh files and rotations (dsl.geometry), no Taichi."""

import math
from collections import Counter

import numpy as np
import pytest

from dsl.geometry.rotations import (matrix_from_euler_xyz_deg, matrix_from_quat,
                                    quat_from_euler_xyz_deg, quat_from_matrix, quat_multiply)
from dsl.geometry.slopes import (GeometryError, facets_from_arrays, highwall, highwall_profile,
                                 incline, load_mesh_file)


def edge_counts(tri):
    c = Counter()
    for a, b, d in tri:
        for e in ((a, b), (b, d), (d, a)):
            c[tuple(sorted(e))] += 1
    return c


def normals(v, t):
    return np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])


HW = dict(height=24.0, face_angle_deg=72.0, width=20.0, crest_length=5.0, toe_length=15.0,
          benches=[{"at": 12.0, "width": 3.0}], facet_size=2.0)


def test_highwall_is_a_manifold_surface_with_consistent_upward_winding():
    v, t = highwall(**HW)
    assert v.dtype == np.float64 and t.dtype == np.int32
    counts = edge_counts(t)
    assert max(counts.values()) == 2  # no edge shared by more than two triangles
    half = HW["width"] / 2
    x_min, x_max = v[:, 0].min(), v[:, 0].max()
    for (a, b), n in counts.items():
        on_boundary = (np.isclose(abs(v[a, 1]), half) and np.isclose(v[a, 1], v[b, 1])) or \
                      (np.isclose(v[a, 0], x_min) and np.isclose(v[b, 0], x_min)) or \
                      (np.isclose(v[a, 0], x_max) and np.isclose(v[b, 0], x_max))
        assert n == (1 if on_boundary else 2)
    # a disk: V - E + F = 1; every vertex used
    assert v.shape[0] - len(counts) + t.shape[0] == 1
    assert len(np.unique(t)) == v.shape[0]
    # consistent winding: each interior edge appears once in each direction
    directed = Counter((a, b) for tri in t for a, b in ((tri[0], tri[1]), (tri[1], tri[2]),
                                                        (tri[2], tri[0])))
    assert max(directed.values()) == 1
    n = normals(v, t)
    assert np.all(n[:, 2] > 0)  # upward/outward everywhere (face is not overhanging)


def test_highwall_elevations_and_facet_size():
    v, t = highwall(**HW)
    run = 1 / math.tan(math.radians(72))
    x_bench0, x_bench1 = 12 * run, 12 * run + 3
    x_toe = x_bench1 + 12 * run

    def z_of(x):
        if x <= 0:
            return 24.0
        if x <= x_bench0:
            return 24 - x / run
        if x <= x_bench1:
            return 12.0
        if x <= x_toe:
            return 12 - (x - x_bench1) / run
        return 0.0

    assert all(z == pytest.approx(z_of(x), abs=1e-9) for x, z in v[:, [0, 2]])
    assert v[:, 0].min() == pytest.approx(-5.0)
    assert v[:, 0].max() == pytest.approx(x_toe + 15.0)
    assert v[:, 1].min() == pytest.approx(-10.0) and v[:, 1].max() == pytest.approx(10.0)
    assert v[:, 2].max() == pytest.approx(24.0) and v[:, 2].min() == pytest.approx(0.0)
    # edges along the profile and along y are <= facet_size (diagonals up to sqrt(2) more)
    lengths = [np.linalg.norm(v[a] - v[b]) for a, b in edge_counts(t)]
    assert max(lengths) <= 2.0 * math.sqrt(2) + 1e-9
    for a, b in edge_counts(t):
        d = np.abs(v[a] - v[b])
        if d[1] < 1e-12 or np.hypot(d[0], d[2]) < 1e-12:  # profile or y edge
            assert np.linalg.norm(d) <= 2.0 + 1e-9


def test_highwall_vertical_face_and_bad_bench():
    v, t = highwall(10, 90, 4, benches=[], facet_size=1.0)
    assert np.all(normals(v, t)[:, 2] >= -1e-12)
    assert max(edge_counts(t).values()) == 2
    with pytest.raises(GeometryError) as err:
        highwall_profile(10, 70, benches=[{"at": 12, "width": 1}])
    assert err.value.subpath == ("benches", 0, "at")


def test_incline_plane_and_flat_floor():
    v, t = incline(30, 10, 4, facet_size=2.0, origin=[1, 2, 3])
    assert np.allclose(v[:, 2] - 3, -math.tan(math.radians(30)) * (v[:, 0] - 1))
    assert np.allclose(v.mean(axis=0), [1, 2, 3])
    assert np.allclose(np.linalg.norm(normals(v, t), axis=1).sum() / 2, 40.0)  # area 10 x 4
    assert np.all(normals(v, t)[:, 2] > 0)
    f, ft = incline(0, 2, 2, facet_size=0.5)
    assert np.allclose(f[:, 2], 0) and ft.shape == (32, 3)


def test_explicit_facets_checks():
    v, t = facets_from_arrays([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    assert v.dtype == np.float64 and t.dtype == np.int32
    with pytest.raises(GeometryError) as err:
        facets_from_arrays([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2], [0, 1, 3]])
    assert err.value.subpath == ("triangles", 1)
    with pytest.raises(GeometryError):
        facets_from_arrays([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2]])  # zero area


def test_mesh_file_with_transform(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    box = trimesh.creation.box(extents=[2, 2, 2])
    path = tmp_path / "box.stl"
    box.export(path)
    v, t = load_mesh_file(path, scale=2.0, rotate_deg=[0, 0, 90], translate=[10, 0, 0])
    assert t.shape == (12, 3) and v.shape == (8, 3)  # duplicate STL vertices merged
    assert np.allclose(v.min(axis=0), [8, -2, -2]) and np.allclose(v.max(axis=0), [12, 2, 2])
    with pytest.raises(FileNotFoundError):
        load_mesh_file(tmp_path / "missing.stl")


def test_quaternions():
    angles = [10, 20, 30]
    m = matrix_from_euler_xyz_deg(angles)
    q = quat_from_euler_xyz_deg(angles)
    assert np.allclose(matrix_from_quat(q), m)
    assert np.isclose(np.linalg.norm(q), 1) and q[0] >= 0
    # intrinsic x-y-z: R = Rx Ry Rz
    qx, qy, qz = (quat_from_euler_xyz_deg(a) for a in ([10, 0, 0], [0, 20, 0], [0, 0, 30]))
    assert np.allclose(quat_multiply(quat_multiply(qx, qy), qz), q)
    # 90 deg about z maps x to y
    assert np.allclose(matrix_from_quat(quat_from_euler_xyz_deg([0, 0, 90])) @ [1, 0, 0], [0, 1, 0])
    rng = np.random.default_rng(0)
    for _ in range(20):  # all branches of the matrix -> quaternion conversion
        a, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        a *= np.sign(np.linalg.det(a))
        assert np.allclose(matrix_from_quat(quat_from_matrix(a)), a)
    assert np.allclose(matrix_from_quat(quat_from_matrix(np.diag([1, -1, -1]))), np.diag([1, -1, -1]))
