"""WirePM's wire models: the force-strain curve each drapery link follows (numpy only).

tdem's wire law (tdem.wires) takes one piecewise-linear force-strain curve per link, strain relative
to the link's initial length l0, unloading along its steepest slope k0. The models of Thoeni et al.
(2013, Comput. Geotech. 49, 158-169), as YADE implements them (pkg/dem/WirePM.cpp, WireMat.type),
are curves built here from the single wire's tensile test (eps_i, F_i = sigma_i A), i = 1..n:

- type 0, double twist (Bertrand et al. 2008): a twist keeps *one* section; its stiffness is
  k_DT = 2 (lambda_k k_h + (1 - lambda_k) k), with k = F_1 / (eps_1 l0) the single wire's and
  k_h/k = (l0 d / A) / (48 cos(alpha) (41/9 (1 + nu) + 17/4 tan^2(alpha))), alpha = atan(l0 / (3 pi d)),
  the stiffness of the helix the two wires wind (d the wire diameter, nu its Poisson ratio). All
  forces are scaled by k_DT/k, and the strains after the first point by lambda_eps (the first
  point keeps its strain, so the initial slope is k_DT l0). Single wires keep their curve.
  (double_twist_ratio, double_twist_curve)
- type 2, distorted wires: each link is longer than the distance between its nodes by
  dl = lambda_u r l0, r from a triangular distribution on [0, 1] with mode 0.5 (seeded). Its curve is
  the wire's at the distorted length l0' = l0 + dl, shifted by dl: points (eps_i l0' + dl, F_i),
  reached from zero on a soft ramp through (dl + lambda_F eps_1 l0', lambda_F F_1) (no extra point
  when lambda_F = 1: the ramp runs straight to the first point). Unloading and reloading run along
  the undistorted stiffness F_1 / (eps_1 l0'), which is the steepest slope of the shifted curve,
  as tdem.wires unloads. (distortion_shift, distorted_curve)

The third model is tdem's own (no function here): twists of two wire sections at the wire's
strains, slack as a force-free gap in the rest length and a factor on the initial stiffness.

tdem.wires unloads every curve along its steepest slope and loads on the curve past the elastic
line; WirePM unloads along the first point's stiffness and loads past the largest elongation
reached. The two are the same law whenever the first slope is the steepest, as it is for a wire's
tensile test and for every curve built here from one (checked in double_twist_curve).
"""

from __future__ import annotations

import math

import numpy as np


def double_twist_ratio(diameter: float, twist_length: float, lambda_k: float, poisson: float) -> float:
    """k_DT / k of a double twist [-]: twice the mix lambda_k k_h + (1 - lambda_k) k of the helix
    stiffness k_h and the straight wire's k (diameter [m], twist_length l0 [m], Poisson ratio nu)."""
    d, l0 = float(diameter), float(twist_length)
    area = math.pi * d * d / 4.0
    alpha = math.atan(l0 / (3.0 * math.pi * d))
    helix = (l0 * d / area) / (48.0 * math.cos(alpha) * (41.0 / 9.0 * (1.0 + poisson)
                                                          + 17.0 / 4.0 * math.tan(alpha) ** 2))
    return 2.0 * (lambda_k * helix + (1.0 - lambda_k))


def double_twist_curve(strain, force, ratio: float,
                       lambda_eps: float) -> tuple[np.ndarray, np.ndarray, float]:
    """(strains [-], forces [N], unloading slope [N per unit strain]) of a double twist from one
    wire's curve (strain, force): forces times `ratio` (double_twist_ratio), strains after the
    first times lambda_eps; it unloads along its first slope. Raises ValueError when that is not a
    curve the wire law takes (strains increasing, no slope steeper than the first)."""
    e = np.asarray(strain, dtype=np.float64).copy()
    f = np.asarray(force, dtype=np.float64) * ratio
    e[1:] *= lambda_eps
    unload = f[0] / e[0]
    _check_curve(e, f, unload, "the double twist's curve (lambda_eps times the strains after the first)")
    return e, f, unload


def distortion_shift(count: int, lambda_u: float, seed: int) -> np.ndarray:
    """(count,) relative distortions dl / l0 = lambda_u r, r triangular on [0, 1], mode 0.5 [-]."""
    rng = np.random.default_rng(int(seed))
    return float(lambda_u) * rng.triangular(0.0, 0.5, 1.0, size=int(count))


def distorted_curve(strain, force, shift: float,
                    lambda_f: float) -> tuple[np.ndarray, np.ndarray, float]:
    """(strains [-], forces [N], unloading slope [N per unit strain]) of a distorted link, strain
    relative to the distance l0 between its nodes, from the wire's curve (strain, force) and its
    distortion shift = dl / l0: points eps_i (1 + shift) + shift, led by the ramp point
    (shift + lambda_f eps_1 (1 + shift), lambda_f F_1) when lambda_f < 1; it unloads along the
    undistorted stiffness F_1 / (eps_1 (1 + shift))."""
    e0 = np.asarray(strain, dtype=np.float64)
    f = np.asarray(force, dtype=np.float64).copy()
    unload = f[0] / (e0[0] * (1.0 + shift))
    e = e0 * (1.0 + shift) + shift
    if lambda_f < 1.0:
        e = np.concatenate([[shift + lambda_f * (e[0] - shift)], e])
        f = np.concatenate([[lambda_f * f[0]], f])
    _check_curve(e, f, unload, "the distorted wire's curve")
    return e, f, unload


def _check_curve(e: np.ndarray, f: np.ndarray, unload: float, what: str) -> None:
    steps = np.diff(np.concatenate([[0.0], e]))
    if np.any(steps <= 0):
        raise ValueError(f"{what} has strains that do not increase: {np.round(e, 6).tolist()}")
    slopes = np.diff(np.concatenate([[0.0], f])) / steps
    if np.any(slopes > unload * (1.0 + 1e-9)):
        raise ValueError(f"{what} is steeper later than its unloading stiffness {unload:.4g} N "
                         f"(WirePM unloads along the first point's stiffness, and loads past the "
                         f"largest elongation reached: the same law only when no slope is steeper)")
