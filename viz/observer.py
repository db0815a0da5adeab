"""The Rerun observer of a run: feeds the samples of tdem.simulation.run to a
viz.recording.Recording, written beside its final name and renamed into place on close (so a
recording is never left half-written)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from viz.recording import Recording, application_id


class RecordingObserver:
    """Feeds samples to a viz.recording.Recording written beside its final name, renamed on close.

    Blocks are logged as poses with their plots; the impacts each sample carries become events; the
    drapery's node bodies (the ends of the model's wires) are drawn as wires, coloured by tension /
    rupture force when the sample carries the wire state (``Sample.wires``: a dict with ``tension``
    (W,) [N], ``broken`` (W,) and optionally ``anchor_forces`` (A,3) [N], anchors in node order)."""

    def __init__(self, path: Path, model, dt: float | None = None, gauges=(), scene: tuple[str, ...] = (),
                 comparison: bool = False):
        self.path = path
        self.part = path.with_name(path.name + ".part")
        wires = np.asarray(getattr(model, "wire_nodes", np.zeros((0, 2))), dtype=np.int64).reshape(-1, 2)
        self.nodes = np.unique(wires)  # drapery node bodies
        bodies = np.setdiff1d(np.arange(model.body_count), self.nodes)
        gauges = list(gauges or ())
        self.recording = Recording(self.part, model, application_id(*scene), dt=dt, bodies=bodies,
                                   drapery=self.nodes.size > 0, gauges=bool(gauges), comparison=comparison)
        self.recording.log_static()
        self._gauges_drawn = False
        if gauges:
            self.log_gauges(gauges)
        if self.nodes.size:
            self.wires = np.searchsorted(self.nodes, wires)  # wire ends as indices into self.nodes
            c = np.asarray(model.wire_curve, dtype=np.int64)
            last = np.asarray(model.curve_points, dtype=np.int64)[c] - 1
            self.rupture_force = np.asarray(model.curve_force)[c, last]
            anchors = np.flatnonzero(np.asarray(model.body_fixed)[self.nodes] != 0)
            self.recording.log_drapery_static(anchors, model.body_position[self.nodes])

    def on_sample(self, s) -> None:
        rec = self.recording
        rec.log_sample(s.time, s.step, s.position, s.orientation, s.velocity, s.angular_velocity, s.energy)
        impacts = getattr(s, "impacts", None)
        if impacts is not None and len(impacts):
            if self.nodes.size:  # mesh nodes touching the slope are not rockfall impacts
                impacts = impacts[~np.isin(impacts[:, 0].astype(np.int64), self.nodes)]
            rec.log_impacts(impacts)
        if self.nodes.size:
            state = getattr(s, "wires", None) or {}
            tension = state.get("tension")
            ratio = None if tension is None else tension / self.rupture_force
            rec.log_drapery(s.time, s.step, s.position[self.nodes], self.wires, ratio, state.get("broken"),
                            state.get("anchor_forces"))

    def log_gauges(self, gauges) -> None:
        """Draw gauges (tdem.gauges.Gauge objects or {name, kind, points} dicts), once."""
        if not self._gauges_drawn:
            self.recording.log_gauges(gauges)
            self._gauges_drawn = True

    def log_crossings(self, crossings) -> None:
        """Log gauge crossings (tdem.gauges.Crossing objects or dicts) as events."""
        self.recording.log_gauge_crossings(crossings)

    def close(self) -> None:
        self.recording.close()
        os.replace(self.part, self.path)
