"""The step's series against the closed forms they stand for: the per-step rotation
(tdem.math3d.quat_from_rotation_vector, a Taylor series below 0.02 rad) and the carried
tangential spring (tdem.laws.base.carried_shear, a series while the normal turns little), each
within a few ulp of the exact formula evaluated in numpy, on both sides of the branch."""

import numpy as np
import taichi as ti

from tdem.laws.base import carried_shear
from tdem.math3d import quat_from_rotation_vector, vec3

ULP = np.finfo(np.float64).eps


@ti.kernel
def _rotations(rv: ti.types.ndarray(dtype=ti.f64, ndim=2), out: ti.types.ndarray(dtype=ti.f64, ndim=2)):
    for k in range(rv.shape[0]):
        q = quat_from_rotation_vector(vec3(rv[k, 0], rv[k, 1], rv[k, 2]))
        for c in ti.static(range(4)):
            out[k, c] = q[c]


@ti.kernel
def _carried(old: ti.types.ndarray(dtype=ti.f64, ndim=2), normal: ti.types.ndarray(dtype=ti.f64, ndim=2),
             out: ti.types.ndarray(dtype=ti.f64, ndim=2)):
    for k in range(old.shape[0]):
        ft = carried_shear(vec3(old[k, 0], old[k, 1], old[k, 2]), vec3(normal[k, 0], normal[k, 1], normal[k, 2]),
                           vec3(0.0, 0.0, 0.0), 1.0e-4)
        for c in ti.static(range(3)):
            out[k, c] = ft[c]


def _unit(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1)[:, None]


def test_the_rotation_of_a_step_is_the_exponential_map_to_round_off():
    rng = np.random.default_rng(7)
    angles = np.concatenate([np.logspace(-14, np.log10(0.5), 3000), [0.0, 0.0199999, 0.02, 0.0200001, 1.0, 3.0]])
    rv = _unit(rng, len(angles)) * angles[:, None]
    out = np.zeros((len(angles), 4))
    _rotations(rv, out)
    half = 0.5 * angles
    # sin(h)/angle, with its limit 1/2 at 0
    s = np.where(angles > 0, np.sin(half) / np.where(angles > 0, angles, 1.0), 0.5)
    exact = np.column_stack([np.cos(half), rv * s[:, None]])
    np.testing.assert_allclose(out, exact, rtol=4 * ULP, atol=4 * ULP * np.abs(exact).max())
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, rtol=0, atol=4 * ULP)


def test_the_carried_spring_keeps_its_magnitude_in_the_new_tangent_plane():
    rng = np.random.default_rng(11)
    n = 4000
    normal_old = _unit(rng, n)
    ft_old = rng.normal(size=(n, 3)) * 10.0 ** rng.uniform(-3, 4, size=(n, 1))
    ft_old -= normal_old * np.sum(ft_old * normal_old, axis=1)[:, None]  # tangent to the old normal
    # the normal turns by 1e-9 to 0.3 rad in a step: both sides of the series' range
    turn = 10.0 ** rng.uniform(-9, np.log10(0.3), size=n)
    axis = np.cross(normal_old, _unit(rng, n))
    axis /= np.linalg.norm(axis, axis=1)[:, None]
    normal = normal_old * np.cos(turn)[:, None] + np.cross(axis, normal_old) * np.sin(turn)[:, None]
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    out = np.zeros((n, 3))
    _carried(ft_old, normal, out)
    projected = ft_old - normal * np.sum(ft_old * normal, axis=1)[:, None]
    exact = projected * (np.linalg.norm(ft_old, axis=1) / np.linalg.norm(projected, axis=1))[:, None]
    scale = np.linalg.norm(ft_old, axis=1)[:, None]
    assert np.all(np.abs(out - exact) <= 8 * ULP * scale)
    assert np.all(np.abs(np.sum(out * normal, axis=1)) <= 8 * ULP * scale[:, 0])  # in the tangent plane
    small = turn < 1e-3
    assert small.sum() > 1000 and (~small).sum() > 300  # both branches were exercised
