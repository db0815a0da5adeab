"""Impacts of bodies with the slope, detected every step (a contact lasts a few ms, shorter than
the output interval): an impact starts when a body's first sphere touches a facet and ends when its
last one leaves. Each finished impact is logged with its incoming and outgoing velocities.
"""

import numpy as np
import taichi as ti

from tdem import fieldpool
from tdem.launch import QuickLaunch
from tdem.math3d import vec3

IMPACT_COLUMNS = ["body", "t_start", "t_end", "x", "y", "z", "vx_in", "vy_in", "vz_in",
                  "vx_out", "vy_out", "vz_out", "wx_in", "wy_in", "wz_in", "wx_out", "wy_out", "wz_out"]


def by_end_time(rows: np.ndarray) -> np.ndarray:
    """Impact rows sorted by end time, then body."""
    return rows[np.lexsort((rows[:, 0], rows[:, 2]))]


@ti.data_oriented
class ImpactLog:
    """Per-body contact state and a buffer of finished impacts (drained by the run loop)."""

    _kernel_reuse = True  # (tdem.kernel_reuse)

    def __init__(self, body_count: int, capacity: int = 4096):
        n = max(body_count, 1)
        self.capacity = int(capacity)
        self.in_contact = fieldpool.field(ti.i32, shape=n)
        self.start_time = fieldpool.field(ti.f64, shape=n)
        self.start_position = fieldpool.vector_field(3, ti.f64, shape=n)  # centre of mass at first touch [m]
        self.incoming_velocity = fieldpool.vector_field(3, ti.f64, shape=n)  # [m/s]
        self.incoming_angular_velocity = fieldpool.vector_field(3, ti.f64, shape=n)  # [rad/s]
        self.count = fieldpool.field(ti.i32, shape=())
        self.lost = fieldpool.field(ti.i32, shape=())
        # a launch of many samples ends at a sample once this many impacts wait in the log (half
        # of it: one interval's impacts then still fit; World.step_and_snapshots drains it)
        self.drain_at = fieldpool.field(ti.i32, shape=())  # (capacity // 2: scalar_layout)
        self.record = fieldpool.field(ti.f64, shape=(self.capacity, len(IMPACT_COLUMNS)))
        # the logged rows only, read in a launch of their own: record.to_numpy() copied the whole
        # buffer (4096 rows, 0.9 ms) at every sample with an impact, a tenth of a diagnosis
        self._launch_take_rows = QuickLaunch(self._take_rows)

    def scalar_layout(self) -> list:
        """(0-d field, value) of the log's constants, for its World's one load of scalars."""
        return [(self.drain_at, np.array(self.capacity // 2))]

    @ti.func
    def track(self, b, facet_contacts, time, position: vec3, velocity: vec3, angular_velocity: vec3):
        """Call once per body per step with its number of facet contacts, before integrating."""
        if facet_contacts > 0 and self.in_contact[b] == 0:
            self.in_contact[b] = 1
            self.start_time[b] = time
            self.start_position[b] = position
            self.incoming_velocity[b] = velocity
            self.incoming_angular_velocity[b] = angular_velocity
        elif facet_contacts == 0 and self.in_contact[b] == 1:
            self.in_contact[b] = 0
            k = ti.atomic_add(self.count[None], 1)
            if k < self.capacity:
                self.record[k, 0] = ti.cast(b, ti.f64)
                self.record[k, 1] = self.start_time[b]
                self.record[k, 2] = time
                for c in ti.static(range(3)):
                    self.record[k, 3 + c] = self.start_position[b][c]
                    self.record[k, 6 + c] = self.incoming_velocity[b][c]
                    self.record[k, 9 + c] = velocity[c]
                    self.record[k, 12 + c] = self.incoming_angular_velocity[b][c]
                    self.record[k, 15 + c] = angular_velocity[c]
            else:
                ti.atomic_add(self.lost[None], 1)

    def state_fields(self) -> dict:
        """Open contacts and the impacts logged and not yet drained (tdem.state)."""
        return {n: getattr(self, n) for n in ("in_contact", "start_time", "start_position", "incoming_velocity",
                                              "incoming_angular_velocity", "count", "lost", "record")}

    def drain(self, count: int | None = None, sort: bool = True) -> np.ndarray:
        """Finished impacts since the last drain, (N, len(IMPACT_COLUMNS)), sorted by end time
        (by_end_time; sort False: in the order they were logged); count: how many were logged,
        when the caller read it already (a packed sample)."""
        n = int(self.count[None]) if count is None else int(count)
        if n == 0:
            return np.zeros((0, len(IMPACT_COLUMNS)))
        n = min(n, self.capacity)
        rows = np.empty(n * len(IMPACT_COLUMNS))
        self._launch_take_rows(rows, n)
        rows = rows.reshape(n, len(IMPACT_COLUMNS))
        return by_end_time(rows) if sort else rows

    @ti.kernel
    def _take_rows(self, out: ti.types.ndarray(dtype=ti.f64, ndim=1), n: ti.i32):
        """The first n rows of the log into ``out`` (row after row), and the log emptied."""
        width = ti.static(len(IMPACT_COLUMNS))
        ti.loop_config(serialize=True)  # (a few rows: no thread-pool dispatch)
        for k in range(n):
            for c in ti.static(range(width)):
                out[k * width + c] = self.record[k, c]
        self.count[None] = 0

    def open_contacts(self) -> np.ndarray:
        """Bodies in contact with the slope now (rolling, sliding or resting): (B,) int."""
        return self.in_contact.to_numpy()
