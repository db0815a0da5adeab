"""Uniaxial tensile test of a mesh panel: pull one clamp at constant speed, read its force.

The panel (a Model whose clamp nodes are fixed bodies, e.g. dsl.mesh_test.tensile_panel) is held
at one clamp while the other moves at `speed` along the pull; the force is the mesh's reaction on
the moving clamp, divided by the panel's width, against the panel strain displacement / length,
as EN 10223-3 reports a panel test. The pull stops after the peak, once the force has fallen
below a fraction of it (the panel tore), or a quarter of the wires broke, or at max_strain.
"""

from dataclasses import dataclass

import numpy as np

from tdem.world import World


@dataclass
class TensileCurve:
    """Samples of a pull, the first at rest (0, 0): strain [-], displacement [m] of the moving
    clamp, force_per_width [N/m] on it, broken wires so far; peak [N/m] and where it was; why the
    pull stopped."""

    strain: np.ndarray
    displacement: np.ndarray
    force_per_width: np.ndarray
    broken: np.ndarray
    wire_count: int
    stopped: str
    """'torn' (force below the drop fraction of the peak), 'quarter_broken' or 'max_strain'."""

    @property
    def peak_index(self) -> int:
        return int(np.argmax(self.force_per_width))

    @property
    def peak(self) -> float:
        """Peak force per width [N/m]."""
        return float(self.force_per_width[self.peak_index])

    @property
    def strain_at_peak(self) -> float:
        return float(self.strain[self.peak_index])

    @property
    def displacement_at_peak(self) -> float:
        """[m]"""
        return float(self.displacement[self.peak_index])

    def force_at(self, strain) -> np.ndarray:
        """Force per width [N/m] at `strain`, interpolated on the rising branch (up to the peak)."""
        k = self.peak_index + 1
        return np.interp(strain, self.strain[:k], self.force_per_width[:k])


def pull(model, pulled_nodes, length: float, width: float, direction, speed: float = 0.2,
         sample_strain: float = 0.001, max_strain: float = 1.0, drop: float = 0.5,
         safety: float = 0.3) -> TensileCurve:
    """Pull `pulled_nodes` (fixed bodies of `model`) at `speed` [m/s] along the unit vector
    `direction`; the panel is `length` [m] between its clamps and `width` [m] across.

    sample_strain: strain between samples [-]; max_strain: where the pull ends at the latest;
    drop: after the peak and a first rupture, the pull ends once the force is below drop x peak;
    safety: time step as a fraction of the critical one."""
    pulled = np.asarray(pulled_nodes, dtype=np.int64)
    unit = np.asarray(direction, dtype=np.float64)
    unit = unit / np.linalg.norm(unit)
    w = World(model, safety=safety)
    for body in pulled:
        w.set_body_kinematic(int(body), speed * unit)
    # The free nodes start in the uniform stretch the pull will impose (speed growing from the
    # fixed clamp to the moving one), not at rest: a jerk from rest would leave them ringing, and
    # that ringing shows in the clamp force wherever the curve stiffens.
    along = model.body_position @ unit
    start = along[model.wire_nodes].min()
    for body in np.flatnonzero(model.body_fixed == 0):
        frac = np.clip((along[body] - start) / length, 0.0, 1.0)
        w.set_body_velocity(int(body), speed * frac * unit)
    wire_count = int(model.wire_count)
    steps = max(1, int(np.ceil(sample_strain * length / speed / w.dt)))
    strain, disp, force, broken = [0.0], [0.0], [0.0], [0]
    stopped, peak = "max_strain", 0.0
    while strain[-1] < max_strain:
        w.step(steps)
        d = speed * w.time
        # the mesh pulls the moving clamp back, against the pull
        f = -float(np.sum(w.body_loads()[pulled] @ unit))
        n_broken = int(w.wires.state()["broken"].sum())
        strain.append(d / length)
        disp.append(d)
        force.append(f / width)
        broken.append(n_broken)
        peak = max(peak, f / width)
        if n_broken > 0 and f / width < drop * peak:
            stopped = "torn"
            break
        if n_broken > wire_count // 4:
            stopped = "quarter_broken"
            break
    return TensileCurve(np.array(strain), np.array(disp), np.array(force),
                        np.array(broken, dtype=np.int64), wire_count, stopped)


def equivalent_curve(curve: TensileCurve, fractions=(0.1, 0.5, 0.75, 0.9)) -> np.ndarray:
    """Rows [strain, force per width N/m] of a curve with the same rise to the same peak: the first
    strains at which the measured force reaches each fraction of the peak, then the peak. Strains
    increase; this is what a square equivalent mesh takes as its wire curve with curve_units:
    force_per_width (the wire breaks past the last row, at the peak)."""
    k = curve.peak_index
    if k == 0:
        raise ValueError("the pull never loaded the panel")
    e, f = curve.strain[:k + 1], curve.force_per_width[:k + 1]
    rows = []
    for frac in fractions:
        target = frac * curve.peak
        i = int(np.argmax(f >= target))  # first sample at or above it (i >= 1: f[0] = 0)
        s = e[i - 1] + (target - f[i - 1]) / (f[i] - f[i - 1]) * (e[i] - e[i - 1])
        if not rows or s > rows[-1][0]:
            rows.append([s, target])
    if curve.strain_at_peak > rows[-1][0]:
        rows.append([curve.strain_at_peak, curve.peak])
    else:  # the peak sample is the last crossing: it becomes the peak row
        rows[-1] = [curve.strain_at_peak, curve.peak]
    return np.array(rows)
