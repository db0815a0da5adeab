"""One output sample of a World read back in one kernel launch.

The run loop samples a World every output interval. Reading each quantity on its own (body state,
energy, contact counts, overflow flags, overlap, impact and rupture counts, wire tensions) costs a
kernel launch or a field copy each, more than the stepping between two samples on a small world.
`Snapshot.pack` packs them all into one f64 array and `unpack` makes numpy views of it. A serial
World packs it in its stepping kernel (World.take_snapshot, World.step_and_snapshot: no kernel of
its own to compile, and at the end of a stepping launch no launch of its own either), and a
serial World on one thread without wires packs many samples in one launch, each at its place in
one array (World.step_and_snapshots). The energy terms are World.energy_sums, so they are the
numbers World.energy gives bit for bit.
"""


import numpy as np
import taichi as ti

from tdem import fieldpool
from tdem.fieldio import FieldGroup, load_pairs
from tdem.launch import QuickLaunch
from tdem.rooms import HostCount

BODY_COLUMNS = 17
"""Per body: position (3) [m], orientation wxyz (4), velocity (3) [m/s], angular velocity (3)
[rad/s], over every step so far: peak speed [m/s], its time [s], peak kinetic energy [J]; and 1
where it touched another body (a block or the drapery) at the last step, else 0."""
ENERGY_TERMS = 8
SCALARS = 7  # facet + pair contacts, wire contacts, impacts, ruptures, overflow bits, max overlap, step
TOUCHING_COLUMN = 16  # of BODY_COLUMNS
IMPACT_SCALAR = 2  # of SCALARS
STEP_SCALAR = 6  # of SCALARS
WIRE_COLUMNS = 5  # tension [N], strain, plastic strain, broken, peak tension [N]

OVERFLOW_CONTACTS, OVERFLOW_GRID, OVERFLOW_WIRE_CONTACTS = 1, 2, 4


@ti.data_oriented
class Snapshot:
    """Packed read-back of one World (built by the World); ``pack`` is a Taichi function."""

    # (tdem.kernel_reuse) the anchors' host copies: the kernels read the anchor fields
    _kernel_reuse = True
    # and the host's offsets in a sample of its World's bodies (the kernels reckon them from the
    # bodies in use: tdem.rooms)
    _host_state = ("anchors", "_anchor_source", "_B", "o_energy", "o_scalars", "o_wires", "o_anchors")
    B = HostCount()

    def __init__(self, world):
        self.world = world
        W = world.W
        self.anchors = None  # (the first set_anchors writes the fields: pooled ones hold another World's)
        self._anchor_source = None
        self.anchor = fieldpool.field(ti.i32, shape=world.body_room)  # bodies whose load is read [N]
        self.anchor_count = fieldpool.field(ti.i32, shape=())
        # both in one kernel (a from_numpy and a Python-scope write compile one each)
        self._anchor_group = FieldGroup([self.anchor, self.anchor_count])
        # 1 where a body touches another at the last step (scratch of pack: a sample carries it, so
        # a trial's phases need no read of the pair forces at the samples where bodies meet)
        self.touching = fieldpool.field(ti.i32, shape=world.body_room)
        self.W, self.has_wires = W, world.has_wires
        self.count_bodies()
        self.set_anchors(world.anchor_bodies)
        self.launch_pack = QuickLaunch(self._pack)  # a parallel World's sample (tdem.launch)

    def count_bodies(self) -> None:
        """The offsets in a sample of the World's bodies as it has them now (World.reset to a
        Model of other counts)."""
        self.B = B = self.world.B
        self.o_energy = B * BODY_COLUMNS
        self.o_scalars = self.o_energy + ENERGY_TERMS
        self.o_wires = self.o_scalars + SCALARS
        self.o_anchors = self.o_wires + (WIRE_COLUMNS * self.W if self.has_wires else 0)

    def set_anchors(self, anchors) -> None:
        """The bodies whose load (World.body_load) a sample reads (the drapery's anchors)."""
        d = self.__dict__  # attribute reads on a data-oriented class cost a microsecond each
        if anchors is d["_anchor_source"]:
            return
        d["_anchor_source"] = anchors
        anchors = np.asarray(anchors, dtype=np.int32)
        if d["anchors"] is not None and np.array_equal(anchors, d["anchors"]):
            return
        self.anchors = anchors
        full = np.zeros(self.world.body_room, np.int32)
        full[:len(anchors)] = anchors
        load_pairs([(self.anchor, full), (self.anchor_count, np.array(len(anchors)))], d["_anchor_group"])

    def buffer(self) -> np.ndarray:
        """An array to pack one sample into."""
        return np.empty(self.size())

    def buffers(self, count: int) -> np.ndarray:
        """An array to pack ``count`` samples into, one after the other (World.step_and_snapshots),
        each marked unpacked until a sample is packed there (packed_rows)."""
        size = self.size()
        out = np.empty(count * size)
        out[self.o_scalars + STEP_SCALAR::size] = -1.0  # a packed sample's step is >= 0
        return out

    def packed_rows(self, out: np.ndarray) -> np.ndarray:
        """The samples a launch packed into ``buffers`` (the first ones, in order): (packed,
        size()) rows."""
        size = self.size()
        packed = int(np.count_nonzero(out[self.__dict__["o_scalars"] + STEP_SCALAR::size] >= 0.0))
        return out[:packed * size].reshape(packed, size)

    def unpack_arrays(self, rows: np.ndarray) -> dict:
        """The samples of ``rows`` (packed_rows) as arrays over them, for a World without wires:
        ``bodies`` (n, B, BODY_COLUMNS), ``pair_contact`` (n, B) bool, ``energy_terms`` (n, 8)
        (World.energy_from_terms' sums), ``contacts``, ``impact_count``, ``rupture_count``,
        ``overflow``, ``step`` (n,) int, ``max_overlap_ratio`` (n,) and ``finite`` (n,) bool: what
        unpack gives each sample."""
        if self.__dict__["has_wires"]:
            raise ValueError("unpack_arrays is for a World without wires (its samples carry them: unpack)")
        return self._columns(rows)

    def _columns(self, rows: np.ndarray) -> dict:
        d = self.__dict__
        o_energy, o_scalars, o_wires = d["o_energy"], d["o_scalars"], d["o_wires"]
        n = rows.shape[0]
        scalars = rows[:, o_scalars:o_wires]
        bodies = rows[:, :o_energy].reshape(n, d["_B"], BODY_COLUMNS)
        count = scalars[:, :5].astype(np.int64)
        return {"bodies": bodies, "pair_contact": bodies[:, :, TOUCHING_COLUMN] != 0.0,
                "energy_terms": rows[:, o_energy:o_scalars], "contacts": count[:, 0] + count[:, 1],
                "impact_count": count[:, IMPACT_SCALAR], "rupture_count": count[:, 3], "overflow": count[:, 4],
                "max_overlap_ratio": scalars[:, 5], "step": scalars[:, STEP_SCALAR].astype(np.int64),
                "finite": np.isfinite(rows[:, :o_energy]).all(axis=1)}

    def unpack(self, out: np.ndarray) -> dict:
        """Views of a packed sample (World.take_snapshot): ``bodies`` (B, BODY_COLUMNS) as
        BODY_COLUMNS, ``pair_contact`` (B,) bool (its touching column), ``energy`` (the World.energy
        dict), ``contacts`` (sphere-facet, sphere pairs and block-wire), ``impact_count`` and
        ``rupture_count`` (logged, not yet drained), ``overflow`` (bits OVERFLOW_*),
        ``max_overlap_ratio`` (largest overlap / radius since the previous sample, which packing
        resets), ``step`` (the World's step count when it was packed), ``finite`` (whether every
        body's entry is a finite number) and, with wires, ``wires`` (W, 5) as WIRE_COLUMNS and
        ``anchor_forces`` (A, 3) [N]."""
        return self.unpack_rows(out[:self.size()].reshape(1, -1))[0]

    def unpack_rows(self, rows: np.ndarray) -> list[dict]:
        """unpack of each row of ``rows`` (samples, size(): packed_rows), the numbers of all of
        them read in a few numpy calls (a per-sample cost of a diagnosis)."""
        d = self.__dict__
        o_wires, o_anchors = d["o_wires"], d["o_anchors"]
        a = self._columns(rows)
        bodies, touching = a["bodies"], a["pair_contact"]
        energies = a["energy_terms"].tolist()
        contacts, impacts, ruptures, overflow, ratio, step, finite = (
            a[k].tolist() for k in ("contacts", "impact_count", "rupture_count", "overflow", "max_overlap_ratio",
                                    "step", "finite"))
        energy_from_terms = d["world"].energy_from_terms
        snaps = []
        for j in range(rows.shape[0]):
            snap = {
                "bodies": bodies[j],
                "pair_contact": touching[j],
                "energy": energy_from_terms(energies[j]),
                "contacts": contacts[j],
                "impact_count": impacts[j],
                "rupture_count": ruptures[j],
                "overflow": overflow[j],
                "max_overlap_ratio": ratio[j],
                "step": step[j],
                "finite": finite[j],
            }
            if d["has_wires"]:
                snap["wires"] = rows[j, o_wires:o_anchors].reshape(d["W"], WIRE_COLUMNS)
                snap["anchor_forces"] = rows[j, o_anchors:].reshape(-1, 3)
            snaps.append(snap)
        return snaps

    def size(self) -> int:
        """Entries of one packed sample."""
        d = self.__dict__
        return d["o_anchors"] + (3 * len(d["anchors"]) if d["has_wires"] else 0)

    @ti.func
    def _offsets(self):
        """(o_energy, o_scalars, o_wires, o_anchors) of a sample of the bodies in use."""
        o_energy = self.world._bodies() * BODY_COLUMNS
        o_scalars = o_energy + ENERGY_TERMS
        o_wires = o_scalars + SCALARS
        return o_energy, o_scalars, o_wires, o_wires + ti.static(WIRE_COLUMNS * self.W if self.has_wires else 0)

    @ti.func
    def sample_size(self):
        """Entries of a packed sample without the anchors' loads (size() of a World without wires)."""
        _, _, _, o_anchors = self._offsets()
        return o_anchors

    @ti.func
    def pack(self, out: ti.template(), reset_overlap, base, step):
        """Pack the World's sample into out[base:base + size()]; step: the World's step count."""
        w = self.world
        o_energy, o_scalars, o_wires, o_anchors = self._offsets()
        ti.loop_config(serialize=w.serial)
        for b in range(w._bodies()):
            self.touching[b] = 0
        contacts = 0  # integer sums: the same in any order (parallel in a parallel World)
        grid = w.grid
        ti.loop_config(serialize=w.serial)
        for i in range(w._spheres()):
            contacts += w.contact_facet_count[i] + w.pair_contact_count[i]
            if ti.static(grid.has_pairs):  # (bodies that cannot touch list no pair)
                if w.pair_contact_count[i] > 0:  # (writes of 1 only: no race that matters in parallel)
                    for p in range(grid.pair_start[i], grid.pair_start[i + 1]):
                        f = w.pair_force[p]
                        if f[0] != 0.0 or f[1] != 0.0 or f[2] != 0.0:
                            self.touching[w.sphere_body[i]] = 1
                            self.touching[w.sphere_body[grid.pair_partner[p]]] = 1
        wire_contacts = 0
        overflow = w.contact_overflow[None] * OVERFLOW_CONTACTS + w.grid.overflow[None] * OVERFLOW_GRID
        if ti.static(w.has_wire_contacts):
            wc = w.wire_contacts
            ti.loop_config(serialize=w.serial)
            for c in range(wc.count):
                for k in range(wc.capacity):
                    f = wc.force[c, k]
                    if f[0] != 0.0 or f[1] != 0.0 or f[2] != 0.0:
                        wire_contacts += 1
                        # the block, and the wire's nodes that share the force (lever t: the
                        # second node's share)
                        self.touching[w.sphere_body[wc.client_sphere[c]]] = 1
                        wire = wc.candidate[c, k]
                        t = wc.lever[c, k]
                        if t < 1.0:
                            self.touching[w.wires.node[wire, 0]] = 1
                        if t > 0.0:
                            self.touching[w.wires.node[wire, 1]] = 1
            overflow += wc.overflow[None] * OVERFLOW_WIRE_CONTACTS
        ti.loop_config(serialize=w.serial)
        for b in range(w._bodies()):
            o = base + b * BODY_COLUMNS
            for k in ti.static(range(3)):
                out[o + k] = w.body_pos[b][k]
                out[o + 7 + k] = w.body_vel[b][k]
                out[o + 10 + k] = w.body_angvel[b][k]
            for k in ti.static(range(4)):
                out[o + 3 + k] = w.body_quat[b][k]
            out[o + 13] = w.body_peak_speed[b]
            out[o + 14] = w.body_peak_speed_time[b]
            out[o + 15] = w.body_peak_kinetic[b]
            out[o + TOUCHING_COLUMN] = ti.cast(self.touching[b], ti.f64)
        e = w.energy_sums()
        for k in ti.static(range(ENERGY_TERMS)):
            out[base + o_energy + k] = e[k]
        s = base + o_scalars
        out[s + 0] = ti.cast(contacts, ti.f64)
        out[s + 1] = ti.cast(wire_contacts, ti.f64)
        out[s + 2] = ti.cast(w.impacts.count[None], ti.f64)
        out[s + 3] = ti.cast(w.wires.rupture_count[None], ti.f64)
        out[s + 4] = ti.cast(overflow, ti.f64)
        out[s + 5] = w.max_overlap_ratio[None]
        out[s + STEP_SCALAR] = ti.cast(step, ti.f64)
        if reset_overlap == 1:
            w.max_overlap_ratio[None] = 0.0
        if ti.static(w.has_wires):
            ws = w.wires
            ti.loop_config(serialize=w.serial)
            for i in range(w.W):
                o = base + o_wires + i * WIRE_COLUMNS
                out[o + 0] = ws.tension[i]
                out[o + 1] = ws.strain[i]
                out[o + 2] = ws.plastic_strain[i]
                out[o + 3] = ti.cast(ws.broken[i], ti.f64)
                out[o + 4] = ws.peak_tension[i]
            ti.loop_config(serialize=w.serial)
            for a in range(self.anchor_count[None]):
                for k in ti.static(range(3)):
                    out[base + o_anchors + 3 * a + k] = w.body_load[self.anchor[a]][k]

    @ti.kernel
    def _pack(self, out: ti.types.ndarray(dtype=ti.f64, ndim=1), reset_overlap: ti.i32, step: ti.i64):
        self.pack(out, reset_overlap, 0, step)
