"""Wires of the drapery: tension-only, elasto-plastic links between node bodies.

The force follows a piecewise-linear force-strain curve taken from a tensile test of the wire (the
implied first point is (0, 0)); unloading and reloading run along the elastic stiffness k0 from a
remembered plastic strain, and the link ruptures (for good) past the curve's last strain. k0 is the
curve's steepest slope, so that first loading follows the whole curve: the initial slope for a
wire's curve (which flattens as the wire yields), a later one for a mesh panel's curve (which
stiffens as the mesh straightens, curve_units: force_per_width), or the curve's own unloading
slope where the model gives one (Model.curve_unload_slope: a distorted wire unloads along its
undistorted stiffness). YADE's WirePM models (double twist, distorted wires; Thoeni et al. 2013)
are curves per link, built by tdem.wire_models; tdem's own model of two twist sections may lower
the initial stiffness by a factor alpha (the link then follows min(alpha k0 eps, curve(eps))) and
add slack through the rest length. Forces are computed per wire and gathered per node through a
node -> wire list, so the sum order is fixed and runs are reproducible.
"""

import numpy as np
import taichi as ti

from tdem import fieldpool
from tdem.fieldio import load_pairs
from tdem.math3d import vec3
from tdem.model import Model
from tdem.topology import next_pow2

RUPTURE_COLUMNS = ["wire", "t", "x", "y", "z", "strain"]


def curve_elastic_slope(model: Model) -> np.ndarray:
    """(C,) elastic stiffness k0 of each curve [N per unit strain]: its unloading slope where the
    model gives one (a distorted wire's undistorted stiffness, tdem.wire_models), else its
    steepest segment, (0, 0) included; either way k0 eps is nowhere below the curve."""
    out = np.zeros(model.curve_points.shape[0])
    for c, n in enumerate(model.curve_points):
        e = np.concatenate([[0.0], model.curve_strain[c, :n]])
        f = np.concatenate([[0.0], model.curve_force[c, :n]])
        out[c] = max(np.max(np.diff(f) / np.diff(e)), float(model.curve_unload_slope[c]))
    return out


def wire_axial_stiffness(model: Model) -> np.ndarray:
    """(W,) elastic axial stiffness alpha k0 / l0 of each wire [N/m]."""
    k0 = curve_elastic_slope(model)[model.wire_curve]
    return model.wire_stiffness_factor * k0 / model.wire_rest_length


def node_wire_stiffness(model: Model) -> np.ndarray:
    """(B,) sum of the axial stiffnesses of the wires on each body [N/m] (for the time step)."""
    out = np.zeros(model.body_count)
    if model.wire_count:
        k = wire_axial_stiffness(model)
        np.add.at(out, model.wire_nodes[:, 0], k)
        np.add.at(out, model.wire_nodes[:, 1], k)
    return out


@ti.data_oriented
class Wires:
    def __init__(self, model: Model, rupture_capacity: int | None = None, body_room: int | None = None):
        # body_room: bodies the World's fields have room for (tdem.rooms; default the Model's)
        W = model.wire_count
        self.count = W
        n = max(W, 1)
        # the curve table padded to powers of two (at least 8 points; each curve's own count is
        # in curve_points): Models of one layout whose curves differ in number or length take a
        # gone World's fields (tdem.fieldpool) all the same
        C = next_pow2(max(model.curve_points.shape[0], 1))
        P = next_pow2(max(model.curve_strain.shape[1], 8))
        self.node = fieldpool.field(ti.i32, shape=(n, 2))
        self.rest_length = fieldpool.field(ti.f64, shape=n)
        self.curve = fieldpool.field(ti.i32, shape=n)
        self.stiffness_factor = fieldpool.field(ti.f64, shape=n)
        self.curve_strain = fieldpool.field(ti.f64, shape=(C, P))
        self.curve_force = fieldpool.field(ti.f64, shape=(C, P))
        self.curve_points = fieldpool.field(ti.i32, shape=C)
        self.curve_slope = fieldpool.field(ti.f64, shape=C)  # k0 [N per unit strain]
        self.plastic_strain = fieldpool.field(ti.f64, shape=n)
        self.broken = fieldpool.field(ti.i32, shape=n)
        self.tension = fieldpool.field(ti.f64, shape=n)  # [N], >= 0
        self.strain = fieldpool.field(ti.f64, shape=n)
        self.direction = fieldpool.vector_field(3, ti.f64, shape=n)  # unit, node 0 -> node 1
        self.elastic_energy = fieldpool.field(ti.f64, shape=n)  # [J] now
        self.plastic_work = fieldpool.field(ti.f64, shape=n)  # [J] accumulated
        self.peak_tension = fieldpool.field(ti.f64, shape=n)  # [N] over the run
        # a wire ruptures once (it stays broken until the World is reset or loads a state, which
        # restore the log with it), so a log of one row per wire never loses one
        self.rupture_capacity = n if rupture_capacity is None else int(rupture_capacity)
        self.rupture_count = fieldpool.field(ti.i32, shape=())
        self.rupture_record = fieldpool.field(ti.f64, shape=(self.rupture_capacity, len(RUPTURE_COLUMNS)))
        # node -> wires (CSR): wire index and +1 when the node is the wire's first end, -1 otherwise
        B = body_room if body_room is not None else max(model.body_count, 1)
        self.node_wire_start = fieldpool.field(ti.i32, shape=B + 1)
        self.node_wire = fieldpool.field(ti.i32, shape=max(2 * W, 1))
        self.node_wire_sign = fieldpool.field(ti.f64, shape=max(2 * W, 1))
        # the wires in the order of their lower-numbered node (stable): a team of threads
        # (tdem.World cpu_team) takes contiguous shares of this order, so that a member updates
        # the wires of the nodes it moves. Meshes number their wires by direction (all the wires
        # of one direction, then the next), so shares of wire indices would give each member the
        # wires of every node, half of them written on another core every step
        self.team_order = fieldpool.field(ti.i32, shape=n)
        start = np.zeros(B + 1, np.int32)
        layout = []  # (field, array): loaded in one kernel (a from_numpy each compiles one each)
        if W:
            ends = model.wire_nodes.reshape(-1)
            wires = np.repeat(np.arange(W, dtype=np.int32), 2)
            signs = np.tile(np.array([1.0, -1.0]), W)
            order = np.argsort(ends, kind="stable")
            counts = np.bincount(ends, minlength=model.body_count)
            np.cumsum(counts, out=start[1:model.body_count + 1])
            start[model.body_count + 1:] = start[model.body_count]
            layout += [(self.node, model.wire_nodes), (self.node_wire, wires[order]),
                       (self.node_wire_sign, signs[order]),
                       (self.team_order, np.argsort(model.wire_nodes.min(axis=1), kind="stable").astype(np.int32))
                       ] + self._material(model)
        layout.append((self.node_wire_start, start))
        if W:  # (without wires the fields stay as allocated, zero, and no kernel reads them)
            load_pairs(layout)

    def _material(self, model: Model) -> list[tuple]:
        """(field, array) of what the wires are made of: rest lengths, curves (padded to the
        table) and stiffness factors."""
        C, P = self.curve_strain.shape
        cs = np.zeros((C, P))
        cf = np.zeros((C, P))
        c, p = model.curve_strain.shape
        cs[:c, :p] = model.curve_strain
        cf[:c, :p] = model.curve_force
        points = np.zeros(C, np.int32)
        points[:c] = model.curve_points
        slope = np.zeros(C)
        slope[:c] = curve_elastic_slope(model)
        return [(self.rest_length, model.wire_rest_length), (self.curve, model.wire_curve),
                (self.stiffness_factor, model.wire_stiffness_factor), (self.curve_strain, cs),
                (self.curve_force, cf), (self.curve_points, points), (self.curve_slope, slope)]

    def curve_misfit(self, model: Model) -> str | None:
        """Why ``model``'s curves do not fit this table (None: they do, and load_material takes them)."""
        C, P = self.curve_strain.shape
        c, p = model.curve_strain.shape
        if c > C or p > P:
            return f"its wire curves ({c} of up to {p} points) do not fit the table of {C} curves of {P} points"
        return None

    def load_material(self, model: Model) -> None:
        """Take ``model``'s rest lengths, curves and stiffness factors (World.reset to a Model of
        another wire product; the wire graph stays)."""
        if self.count:
            load_pairs(self._material(model))

    @ti.func
    def _envelope(self, c, eps, k0):
        """Force [N] of curve c at strain eps on the first loading path, softened to the elastic
        stiffness k0 [N per unit strain] (below the curve only with a stiffness factor < 1)."""
        force = 0.0
        prev_e = 0.0
        prev_f = 0.0
        for k in range(self.curve_points[c]):
            e = self.curve_strain[c, k]
            f = self.curve_force[c, k]
            if eps > prev_e and eps <= e:
                force = prev_f + (f - prev_f) * (eps - prev_e) / (e - prev_e)
                break  # (the strains increase, dsl checks: no later segment holds eps)
            prev_e = e
            prev_f = f
        return ti.min(force, k0 * eps)

    @ti.func
    def update(self, w, body_pos: ti.template(), time: ti.f64):
        """Tension of wire w from its nodes' positions; books energy and logs a rupture."""
        a = self.node[w, 0]
        b = self.node[w, 1]
        d = body_pos[b] - body_pos[a]
        length = d.norm()
        tension = 0.0
        if self.broken[w] == 0 and length > 0.0:
            l0 = self.rest_length[w]
            c = self.curve[w]
            factor = self.stiffness_factor[w]
            eps = (length - l0) / l0
            last = self.curve_points[c] - 1
            if eps > self.curve_strain[c, last]:
                self.broken[w] = 1
                k = ti.atomic_add(self.rupture_count[None], 1)
                if k < self.rupture_capacity:
                    mid = 0.5 * (body_pos[a] + body_pos[b])
                    self.rupture_record[k, 0] = ti.cast(w, ti.f64)
                    self.rupture_record[k, 1] = time
                    for q in ti.static(range(3)):
                        self.rupture_record[k, 2 + q] = mid[q]
                    self.rupture_record[k, 5] = eps
                self.elastic_energy[w] = 0.0  # released into the rupture
            else:
                k0 = factor * self.curve_slope[c]
                trial = k0 * (eps - self.plastic_strain[w])
                # a slack wire (trial <= 0) is below its envelope (>= 0 at eps > 0, k0 eps <= trial
                # at eps <= 0, as the plastic strain is >= 0): no flow, and no search of the curve
                if trial > 0.0:
                    envelope = self._envelope(c, eps, k0)
                    if trial > envelope:
                        # plastic flow on the curve: the new plastic strain is where unloading would end
                        new_plastic = eps - envelope / k0
                        self.plastic_work[w] += envelope * (new_plastic - self.plastic_strain[w]) * l0
                        self.plastic_strain[w] = new_plastic
                        trial = envelope
                tension = ti.max(trial, 0.0)
                self.elastic_energy[w] = 0.5 * tension * tension * l0 / k0
            self.strain[w] = eps
            self.direction[w] = d / length
        self.tension[w] = tension
        # (wire w is this loop iteration's alone: a plain maximum, not an atomic's compare-and-swap)
        self.peak_tension[w] = ti.max(self.peak_tension[w], tension)

    @ti.func
    def pull(self, s, w) -> vec3:
        """The pull [N] of wire w on the node of its entry s in the node lists (node_wire[s] is
        w): World._node_loads sums them over the node's wires."""
        return self.node_wire_sign[s] * self.tension[w] * self.direction[w]

    def state_fields(self) -> dict:
        """What loading does to the wires (tdem.state): plastic strains, broken flags, tensions,
        energies, peaks and the ruptures not yet drained. Rest lengths are Model parameters."""
        return {n: getattr(self, n) for n in (
            "plastic_strain", "broken", "tension", "strain", "direction", "elastic_energy", "plastic_work",
            "peak_tension", "rupture_count", "rupture_record")}

    def drain_ruptures(self) -> np.ndarray:
        """Ruptures since the last drain, rows as RUPTURE_COLUMNS, sorted by time then wire."""
        n = int(self.rupture_count[None])
        if n == 0:
            return np.zeros((0, len(RUPTURE_COLUMNS)))
        rows = self.rupture_record.to_numpy()[:min(n, self.rupture_capacity)].copy()
        self.rupture_count[None] = 0
        return rows[np.lexsort((rows[:, 0], rows[:, 1]))]

    def broken_flags(self) -> np.ndarray:
        """(W,) bool: the wires broken so far (one field read: what a pull checks every sample)."""
        return self.broken.to_numpy()[:self.count].astype(bool)

    def state(self) -> dict[str, np.ndarray]:
        W = self.count
        return {
            "tension": self.tension.to_numpy()[:W],
            "strain": self.strain.to_numpy()[:W],
            "plastic_strain": self.plastic_strain.to_numpy()[:W],
            "broken": self.broken.to_numpy()[:W].astype(bool),
            "peak_tension": self.peak_tension.to_numpy()[:W],
        }
