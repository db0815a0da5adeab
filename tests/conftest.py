"""Shared helpers for the physics tests: one Taichi init per process, small model builders."""

import math
import os
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

G = 9.81


@pytest.fixture(scope="session", autouse=True)
def taichi_cpu():
    import tdem

    tdem.init("cpu")
    yield


@pytest.fixture(scope="module", autouse=True)
def taichi_field_trees():
    """Taichi frees fields only when it restarts, and one process holds at most 512 field trees
    (a World takes about ten): after a module whose Worlds brought the count past half of that,
    restart Taichi, once that module's Worlds are gone (the process's own world caches emptied
    too), so the whole suite runs in one process."""
    yield
    from tdem import backend

    if backend.current_arch() is not None and backend.snode_trees() > backend.SNODE_TREE_LIMIT // 2:
        import gc

        from tdem.app.sweeps import runner

        runner._worlds.clear()
        gc.collect()
        backend.restart()


def flat_square(half: float = 2.0, z: float = 0.0, n: int = 1):
    """A square floor [-half, half]^2 at height z split into 2 n^2 triangles (vertices, triangles)."""
    xs = np.linspace(-half, half, n + 1)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    verts = np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, z)])
    tris = []
    for i in range(n):
        for j in range(n):
            a = i * (n + 1) + j
            b, c, d = a + (n + 1), a + (n + 1) + 1, a + 1
            tris += [[a, b, c], [a, c, d]]
    return verts, np.array(tris)


def fit_slope(t, y):
    """Least-squares slope dy/dt."""
    return float(np.polyfit(np.asarray(t), np.asarray(y), 1)[0])


def sphere_mass(radius, density):
    return density * 4.0 / 3.0 * math.pi * radius ** 3
