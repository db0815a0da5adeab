"""What the drapery did during a run (numpy observer): wire tensions against their rupture forces,
broken wires with time and place, and the anchor forces over time."""

from __future__ import annotations

import numpy as np

from tdem.simulation import Sample


class DraperyMonitor:
    def __init__(self, rupture_force: np.ndarray, anchor_bodies: np.ndarray):
        self.rupture_force = np.asarray(rupture_force, dtype=np.float64)
        self.anchor_bodies = np.asarray(anchor_bodies)
        self.ruptures: list[np.ndarray] = []
        self.max_tension_ratio = 0.0
        self.max_tension = 0.0
        self.time_of_max_tension = 0.0
        self.peak_anchor_force = np.zeros(len(self.anchor_bodies))
        self.series_t: list[float] = []
        self.series_anchor_total: list[float] = []
        self.series_max_ratio: list[float] = []

    def on_sample(self, s: Sample) -> None:
        w = s.wires
        if w is None:
            return
        ratio = w["tension"] / self.rupture_force
        top = float(ratio.max()) if len(ratio) else 0.0
        if top > self.max_tension_ratio:
            self.max_tension_ratio = top
            self.max_tension = float(w["tension"].max())
            self.time_of_max_tension = s.time
        forces = np.linalg.norm(w["anchor_forces"], axis=1)
        self.peak_anchor_force = np.maximum(self.peak_anchor_force, forces)
        self.series_t.append(s.time)
        self.series_anchor_total.append(float(np.linalg.norm(w["anchor_forces"].sum(axis=0))))
        self.series_max_ratio.append(top)
        if len(w["ruptures"]):
            self.ruptures.append(w["ruptures"])

    def rupture_rows(self) -> np.ndarray:
        return np.concatenate(self.ruptures) if self.ruptures else np.zeros((0, 6))

    def events(self) -> list[dict]:
        """Ruptures as events.csv rows (type wire_rupture; name = wire index)."""
        return [{"t": float(r[1]), "type": "wire_rupture", "body": "", "name": f"wire {int(r[0])}",
                 "x": float(r[2]), "y": float(r[3]), "z": float(r[4])} for r in self.rupture_rows()]

    def summary(self, wire_count: int) -> dict:
        rows = self.rupture_rows()
        return {
            "wires": int(wire_count),
            "broken_wires": int(len(rows)),
            "ruptures": [{"wire": int(r[0]), "t": float(r[1]), "position": r[2:5].tolist(),
                          "strain": float(r[5])} for r in rows],
            "max_tension": self.max_tension,
            "max_tension_ratio": self.max_tension_ratio,
            "time_of_max_tension": self.time_of_max_tension,
            "anchors": int(len(self.anchor_bodies)),
            "peak_anchor_force": self.peak_anchor_force.tolist(),
            "max_anchor_force": float(self.peak_anchor_force.max()) if len(self.peak_anchor_force) else 0.0,
            "anchor_force_total": {"t": self.series_t, "force": self.series_anchor_total},
        }
