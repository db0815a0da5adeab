"""One output sample of a World read back in one kernel launch.

The run loop samples a World every output interval. Reading each quantity on its own (body state,
energy, contact counts, overflow flags, overlap, impact and rupture counts, wire tensions) costs a
kernel launch or a field copy each, more than the stepping between two samples on a small world.
`Snapshot.take()` packs them all into one f64 array in one launch and unpacks it into numpy views.
The energy terms are World.energy_sums, so they are the numbers World.energy gives bit for bit.
"""


import numpy as np
import taichi as ti

BODY_COLUMNS = 16
"""Per body: position (3) [m], orientation wxyz (4), velocity (3) [m/s], angular velocity (3)
[rad/s], and over every step so far: peak speed [m/s], its time [s], peak kinetic energy [J]."""
ENERGY_TERMS = 8
SCALARS = 6  # facet + pair contacts, wire contacts, impacts, ruptures, overflow bits, max overlap
WIRE_COLUMNS = 5  # tension [N], strain, plastic strain, broken, peak tension [N]

OVERFLOW_CONTACTS, OVERFLOW_GRID, OVERFLOW_WIRE_CONTACTS = 1, 2, 4


@ti.data_oriented
class Snapshot:
    """Packed read-back of one World (built by the World, one kernel compiled on first use)."""

    def __init__(self, world):
        self.world = world
        B, W = world.B, world.W
        self.anchors = np.asarray(world.anchor_bodies, dtype=np.int32)
        self.A = len(self.anchors)
        self.anchor = ti.field(ti.i32, shape=max(self.A, 1))
        if self.A:
            self.anchor.from_numpy(self.anchors)
        self.o_energy = B * BODY_COLUMNS
        self.o_scalars = self.o_energy + ENERGY_TERMS
        self.o_wires = self.o_scalars + SCALARS
        self.o_anchors = self.o_wires + (WIRE_COLUMNS * W if world.has_wires else 0)
        self.size = self.o_anchors + (3 * self.A if world.has_wires else 0)

    @ti.kernel
    def _pack(self, out: ti.types.ndarray(dtype=ti.f64, ndim=1)):
        w = self.world
        ti.loop_config(serialize=w.serial)
        for b in range(w.B):
            o = b * BODY_COLUMNS
            for k in ti.static(range(3)):
                out[o + k] = w.body_pos[b][k]
                out[o + 7 + k] = w.body_vel[b][k]
                out[o + 10 + k] = w.body_angvel[b][k]
            for k in ti.static(range(4)):
                out[o + 3 + k] = w.body_quat[b][k]
            out[o + 13] = w.body_peak_speed[b]
            out[o + 14] = w.body_peak_speed_time[b]
            out[o + 15] = w.body_peak_kinetic[b]
        e = w.energy_sums()
        for k in ti.static(range(ENERGY_TERMS)):
            out[self.o_energy + k] = e[k]
        contacts = 0
        ti.loop_config(serialize=True)
        for i in range(w.S):
            contacts += w.contact_facet_count[i] + w.pair_contact_count[i]
        wire_contacts = 0
        overflow = w.contact_overflow[None] * OVERFLOW_CONTACTS + w.grid.overflow[None] * OVERFLOW_GRID
        if ti.static(w.has_wire_contacts):
            wc = w.wire_contacts
            ti.loop_config(serialize=True)
            for c in range(wc.count):
                for k in range(wc.capacity):
                    f = wc.force[c, k]
                    if f[0] != 0.0 or f[1] != 0.0 or f[2] != 0.0:
                        wire_contacts += 1
            overflow += wc.overflow[None] * OVERFLOW_WIRE_CONTACTS
        s = self.o_scalars
        out[s + 0] = ti.cast(contacts, ti.f64)
        out[s + 1] = ti.cast(wire_contacts, ti.f64)
        out[s + 2] = ti.cast(w.impacts.count[None], ti.f64)
        out[s + 3] = ti.cast(w.wires.rupture_count[None], ti.f64)
        out[s + 4] = ti.cast(overflow, ti.f64)
        out[s + 5] = w.max_overlap_ratio[None]
        w.max_overlap_ratio[None] = 0.0
        if ti.static(w.has_wires):
            ws = w.wires
            ti.loop_config(serialize=w.serial)
            for i in range(w.W):
                o = self.o_wires + i * WIRE_COLUMNS
                out[o + 0] = ws.tension[i]
                out[o + 1] = ws.strain[i]
                out[o + 2] = ws.plastic_strain[i]
                out[o + 3] = ti.cast(ws.broken[i], ti.f64)
                out[o + 4] = ws.peak_tension[i]
            for a in range(self.A):
                for k in ti.static(range(3)):
                    out[self.o_anchors + 3 * a + k] = w.body_load[self.anchor[a]][k]

    def take(self) -> dict:
        """The World now, in one launch: ``bodies`` (B, 16) as BODY_COLUMNS, ``energy`` (the
        World.energy dict), ``contacts`` (sphere-facet, sphere pairs and block-wire),
        ``impact_count`` and ``rupture_count`` (logged, not yet drained), ``overflow`` (bits
        OVERFLOW_*), ``max_overlap_ratio`` (largest overlap / radius since the previous take, which
        this take resets) and, with wires, ``wires`` (W, 5) as WIRE_COLUMNS and ``anchor_forces``
        (A, 3) [N]."""
        w = self.world
        out = np.empty(self.size)
        self._pack(out)
        s = out[self.o_scalars:self.o_wires]
        snap = {
            "bodies": out[:self.o_energy].reshape(w.B, BODY_COLUMNS),
            "energy": w.energy_from_terms(out[self.o_energy:self.o_scalars]),
            "contacts": int(s[0]) + int(s[1]),
            "impact_count": int(s[2]),
            "rupture_count": int(s[3]),
            "overflow": int(s[4]),
            "max_overlap_ratio": float(s[5]),
        }
        if w.has_wires:
            snap["wires"] = out[self.o_wires:self.o_anchors].reshape(w.W, WIRE_COLUMNS)
            snap["anchor_forces"] = out[self.o_anchors:].reshape(self.A, 3)
        return snap
