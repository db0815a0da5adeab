"""Gauges: planes or plan polylines that record every block crossing (barrier and ditch design).

A :class:`Gauge` is either

- a plane through ``point`` with unit ``normal`` (a portal, a barrier line, the toe), crossed when
  the block's centre of mass changes side; or
- a polyline in plan (x, y) standing as a vertical curtain, crossed when the centre's path in plan
  passes through one of its segments.

Between two samples the centre's path is the cubic Hermite curve through both positions with both
velocities (exact for free flight, a parabola), so the crossing time and position are interpolated
to well below the sampling interval; the velocity and angular velocity are interpolated linearly in
time between the samples' (exact under constant acceleration, and consistent with the velocities
trajectory.csv reports, whatever the integrator's staggering of positions and velocities).
At the crossing the :class:`GaugeMonitor` records time, position, velocity, speed, rotational
speed, kinetic energy (translation + rotation) and the passing height of the centre of mass above
the slope surface below the crossing point.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tdem.rotation import rotational_energy
from tdem.surface import height_above_surface


@dataclass
class Gauge:
    """name; kind 'plane' (point (3,) [m], normal (3,) unit) or 'polyline' (points (P,2) [m] in
    plan, P >= 2)."""

    name: str
    kind: str
    point: np.ndarray | None = None
    normal: np.ndarray | None = None
    points: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.kind == "plane":
            self.point = np.asarray(self.point, dtype=np.float64).reshape(3)
            n = np.asarray(self.normal, dtype=np.float64).reshape(3)
            norm = np.linalg.norm(n)
            if not norm > 0:
                raise ValueError(f"gauge '{self.name}': the plane normal must not be zero")
            self.normal = n / norm
        elif self.kind == "polyline":
            self.points = np.asarray(self.points, dtype=np.float64).reshape(-1, 2)
            if self.points.shape[0] < 2:
                raise ValueError(f"gauge '{self.name}': a polyline needs at least 2 points")
            seg = np.diff(self.points, axis=0)
            if np.any(np.hypot(seg[:, 0], seg[:, 1]) <= 0):
                raise ValueError(f"gauge '{self.name}': two consecutive polyline points coincide")
        else:
            raise ValueError(f"unknown gauge kind {self.kind!r}")

    def segments(self) -> list[tuple[np.ndarray, np.ndarray, float, float]]:
        """Planes to test: (point (3,), unit normal (3,), segment start s0, end s1) where s runs
        along the in-plane direction d = z x n for polylines (s0 = -inf, s1 = inf for a plane)."""
        if self.kind == "plane":
            return [(self.point, self.normal, -np.inf, np.inf)]
        out = []
        for a, b in zip(self.points[:-1], self.points[1:]):
            d = b - a
            length = float(np.hypot(*d))
            n = np.array([d[1], -d[0], 0.0]) / length  # right of the direction of travel
            out.append((np.array([a[0], a[1], 0.0]), n, 0.0, length))
        return out


CROSSING_FIELDS = ["gauge", "body", "t", "x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz",
                   "speed", "angular_speed", "kinetic_energy", "passing_height", "direction"]


@dataclass
class Crossing:
    """One block crossing one gauge: gauge name, body index, time t [s], position (3,) [m],
    velocity (3,) [m/s], angular velocity (3,) [rad/s], speed [m/s], angular_speed [rad/s],
    kinetic_energy [J], passing_height [m] (centre of mass above the surface below it, NaN if no
    surface is below), direction +1 when crossing along the normal (right to left of a polyline
    traced from its first point), -1 against it."""

    gauge: str
    body: int
    t: float
    position: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray
    speed: float
    angular_speed: float
    kinetic_energy: float
    passing_height: float
    direction: int

    def as_dict(self, body_names: list[str] | None = None) -> dict:
        return {"gauge": self.gauge,
                "body": body_names[self.body] if body_names else self.body,
                "t": float(self.t), "position": [float(v) for v in self.position],
                "velocity": [float(v) for v in self.velocity],
                "angular_velocity": [float(v) for v in self.angular_velocity],
                "speed": float(self.speed), "angular_speed": float(self.angular_speed),
                "kinetic_energy": float(self.kinetic_energy),
                "passing_height": float(self.passing_height), "direction": int(self.direction)}


def hermite(p0, v0, p1, v1, h: float, tau):
    """Position and velocity on the cubic Hermite curve at fractions tau in [0, 1] of a step h
    [s]; p/v (3,) arrays, tau scalar or (T,). Returns (positions (T,3), velocities (T,3))."""
    tau = np.atleast_1d(np.asarray(tau, dtype=np.float64))[:, None]
    t2, t3 = tau * tau, tau * tau * tau
    pos = ((2 * t3 - 3 * t2 + 1) * p0 + (t3 - 2 * t2 + tau) * h * v0
           + (-2 * t3 + 3 * t2) * p1 + (t3 - t2) * h * v1)
    vel = ((6 * t2 - 6 * tau) * p0 + (3 * t2 - 4 * tau + 1) * h * v0
           + (-6 * t2 + 6 * tau) * p1 + (3 * t2 - 2 * tau) * h * v1) / h
    return pos, vel


def _first_root(f0: float, f1: float, c: np.ndarray) -> float:
    """First root in [0, 1] of the cubic with coefficients c (highest first), given values f0 at
    0 and f1 at 1 of opposite sign; falls back to the linear root."""
    roots = np.roots(c) if np.any(np.abs(c[:-1]) > 1e-14 * (abs(f0) + abs(f1))) else []
    real = [r.real for r in np.atleast_1d(roots) if abs(r.imag) < 1e-9 and -1e-9 <= r.real <= 1 + 1e-9]
    if real:
        return float(min(max(min(real), 0.0), 1.0))
    return float(f0 / (f0 - f1))


@dataclass
class GaugeMonitor:
    """Observer (``on_sample``) that detects gauge crossings of the given bodies.

    gauges; body_mass (B,) [kg]; principal_inertia (B,3) [kg m^2]; bodies: indices to watch;
    vertices/triangles: the slope, for passing heights (may be empty)."""

    gauges: list[Gauge]
    body_mass: np.ndarray
    principal_inertia: np.ndarray
    bodies: list[int]
    vertices: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    triangles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.int32))
    crossings: list[Crossing] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._prev = None
        self._segments = [(g, g.segments()) for g in self.gauges]
        self._idx = np.asarray(self.bodies, dtype=np.int64)

    def on_sample(self, s) -> None:
        prev, self._prev = self._prev, s
        if prev is None or s.time <= prev.time or not self.gauges or self._idx.size == 0:
            return
        h = s.time - prev.time
        idx = self._idx
        p0, p1 = prev.position[idx], s.position[idx]
        v0, v1 = prev.velocity[idx], s.velocity[idx]
        found: list[Crossing] = []
        for gauge, segs in self._segments:
            for q, n, s_lo, s_hi in segs:
                planar = gauge.kind == "polyline"
                nn = n if not planar else np.array([n[0], n[1], 0.0])
                f0 = (p0 - q) @ nn
                f1 = (p1 - q) @ nn
                hit = np.nonzero(((f0 < 0) & (f1 >= 0)) | ((f0 >= 0) & (f1 < 0)))[0]
                for k in hit:
                    b = int(idx[k])
                    # f(tau) of the Hermite curve is a cubic: coefficients from the basis
                    a0, a1 = f0[k], f1[k]
                    m0, m1 = h * float(v0[k] @ nn), h * float(v1[k] @ nn)
                    c = np.array([2 * a0 + m0 - 2 * a1 + m1, -3 * a0 - 2 * m0 + 3 * a1 - m1, m0, a0])
                    tau = _first_root(a0, a1, c)
                    pos, vel = hermite(p0[k], v0[k], p1[k], v1[k], h, tau)
                    pos = pos[0]
                    vel = (1 - tau) * v0[k] + tau * v1[k]
                    if planar:
                        d = np.array([-n[1], n[0]])  # along the segment
                        along = float((pos[:2] - q[:2]) @ d)
                        if not (s_lo - 1e-9 <= along <= s_hi + 1e-9):
                            continue
                    w = (1 - tau) * prev.angular_velocity[b] + tau * s.angular_velocity[b]
                    orient = prev.orientation[b] if tau < 0.5 else s.orientation[b]
                    ke = 0.5 * self.body_mass[b] * float(vel @ vel) + rotational_energy(
                        self.principal_inertia[b], orient, w)
                    if self.triangles.shape[0]:
                        height = float(height_above_surface(pos[None], self.vertices,
                                                            self.triangles)[0])
                    else:
                        height = float("nan")
                    found.append(Crossing(gauge.name, b, prev.time + tau * h, pos, vel, w,
                                          float(np.linalg.norm(vel)), float(np.linalg.norm(w)),
                                          ke, height, 1 if a1 >= 0 else -1))
        # a path through a polyline vertex crosses two segments at the same instant: keep one
        found.sort(key=lambda c: (c.t, c.body, c.gauge))
        for c in found:
            if any(o.gauge == c.gauge and o.body == c.body and abs(o.t - c.t) < 1e-9 * max(h, 1)
                   and o.direction == c.direction for o in self.crossings[-8:]):
                continue
            self.crossings.append(c)

    def crossed(self, gauge: str) -> np.ndarray:
        """(B,) bool: the body has crossed the gauge at least once."""
        out = np.zeros(len(self.body_mass), dtype=bool)
        for c in self.crossings:
            if c.gauge == gauge:
                out[c.body] = True
        return out

    def of_body(self, body: int) -> list[Crossing]:
        return [c for c in self.crossings if c.body == body]
