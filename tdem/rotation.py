"""Rotations in numpy (host side); the kernels have their own in tdem.math3d."""

from __future__ import annotations

import numpy as np


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of the quaternion q = (w, x, y, z) (normalised here)."""
    w, x, y, z = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def rotational_energy(inertia: np.ndarray, orientation: np.ndarray, omega: np.ndarray) -> float:
    """0.5 w . I w [J] for principal moments inertia (3,) [kg m^2], quaternion (w,x,y,z) principal ->
    world and world angular velocity omega (3,) [rad/s]."""
    wb = quat_to_matrix(orientation).T @ np.asarray(omega, dtype=np.float64)
    return 0.5 * float(np.dot(inertia * wb, wb))
