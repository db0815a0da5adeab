"""Uniaxial tensile test of a mesh panel: pull one clamp quasi-statically, read its force.

The panel (a Model whose clamp nodes are fixed bodies, e.g. dsl.mesh_test.tensile_panel) starts at
rest, held at one clamp while the other speeds up from rest to `speed` along the pull; the force is
the mesh's reaction on the moving clamp, divided by the panel's width, against the panel strain
displacement / length, as EN 10223-3 reports a panel test. The pull goes on past the peak until
the panel has parted (no chain of unbroken wires joins the clamps) or only strands hold it, or to
max_strain.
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
    """'torn' (no chain of unbroken wires joins the clamps any more), 'spent' (a few strands hold,
    long past the peak: see pull) or 'max_strain'."""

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


def pull(model, pulled_nodes, length: float, width: float, direction, speed: float | None = None,
         ramp_time: float = 0.02, sample_strain: float = 0.0005, max_strain: float = 1.0,
         safety: float = 0.3) -> TensileCurve:
    """Pull `pulled_nodes` (fixed bodies of `model`) along the unit vector `direction`, from rest;
    the panel is `length` [m] between its clamps and `width` [m] across.

    speed: clamp speed [m/s] once ramped up (default: strain rate 0.1 /s, as YADE's net tensile
    example, examples/WireMatPM/wiretensiltest.py); ramp_time: the clamp speeds up linearly from
    rest over this long [s], so that the start sends no jerk through the mesh; sample_strain:
    strain between samples [-]; max_strain: where the pull ends at the latest, unless the panel
    parted before (no chain of unbroken wires joins the clamps: the whole curve to rupture is
    recorded) or is spent (wires broke, the strain is 2x the peak's and the force below a quarter
    of the peak: a few strands hold); safety: time step as a fraction of the critical one."""
    pulled = np.asarray(pulled_nodes, dtype=np.int64)
    unit = np.asarray(direction, dtype=np.float64)
    unit = unit / np.linalg.norm(unit)
    speed = 0.1 * length if speed is None else float(speed)
    w = World(model, safety=safety)
    start = float(model.body_position[pulled[0]] @ unit)
    held = np.setdiff1d(np.flatnonzero(model.body_fixed != 0), pulled)
    wire_count = int(model.wire_count)
    steps = max(1, int(np.ceil(sample_strain * length / speed / w.dt)))
    strain, disp, force, broken = [0.0], [0.0], [0.0], [0]
    stopped, peak = "max_strain", 0.0

    clamp_speed = None  # the speed the clamps were last set to (they keep it until set again)

    def advance(n: int) -> None:
        """n steps; while ramping, the clamp speed is raised every 50 steps at most."""
        nonlocal clamp_speed
        done = 0
        while done < n:
            k = min(n - done, 50) if w.time < ramp_time else n - done
            v = speed * min(1.0, (w.time + 0.5 * k * w.dt) / ramp_time) if ramp_time > 0 else speed
            if v != clamp_speed:
                w.set_body_kinematic(pulled, v * unit)
                clamp_speed = v
            w.step(k)
            done += k

    while strain[-1] < max_strain:
        advance(steps)
        d = float(w.body_state()["position"][pulled[0]] @ unit) - start
        # the mesh pulls the moving clamp back, against the pull
        f = -float(np.sum(w.body_loads()[pulled] @ unit))
        state = w.wires.broken_flags()
        n_broken = int(state.sum())
        strain.append(d / length)
        disp.append(d)
        force.append(f / width)
        broken.append(n_broken)
        peak = max(peak, f / width)
        if n_broken > broken[-2] and _parted(model, state, pulled, held):
            stopped = "torn"
            break
        k = int(np.argmax(force))
        if n_broken > 0 and strain[-1] > 2.0 * strain[k] and force[-1] < 0.25 * force[k]:
            stopped = "spent"  # what still holds is a few strands, long past the peak
            break
    return TensileCurve(np.array(strain), np.array(disp), np.array(force),
                        np.array(broken, dtype=np.int64), wire_count, stopped)


def _parted(model, broken: np.ndarray, pulled: np.ndarray, held: np.ndarray) -> bool:
    """True when no chain of unbroken wires joins a pulled node to a held one."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    links = model.wire_nodes[~broken]
    n = model.body_count
    graph = coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    return not np.isin(label[pulled], label[held]).any()


def equivalent_curve(curve: TensileCurve, fractions=(0.1, 0.5, 0.75, 0.9)) -> np.ndarray:
    """Rows [strain, force per width N/m] of a curve with the same rise to the same peak: the
    strains at which the measured force rises through each fraction of the peak for good, then
    the peak. Strains
    increase; this is what a square equivalent mesh takes as its wire curve with curve_units:
    force_per_width (the wire breaks past the last row, at the peak)."""
    k = curve.peak_index
    if k == 0:
        raise ValueError("the pull never loaded the panel")
    e, f = curve.strain[:k + 1], curve.force_per_width[:k + 1]
    rows = []
    for frac in fractions:
        target = frac * curve.peak
        # the sample after the last one below it: the rise the force keeps to the peak (a
        # start-up spike that reaches the fraction early and falls back is not a crossing)
        i = int(np.flatnonzero(f < target)[-1]) + 1
        s = e[i - 1] + (target - f[i - 1]) / (f[i] - f[i - 1]) * (e[i] - e[i - 1])
        if not rows or s > rows[-1][0]:
            rows.append([s, target])
    if curve.strain_at_peak > rows[-1][0]:
        rows.append([curve.strain_at_peak, curve.peak])
    else:  # the peak sample is the last crossing: it becomes the peak row
        rows[-1] = [curve.strain_at_peak, curve.peak]
    return np.array(rows)
