"""events.csv and the per-block rockfall results: gauge crossings, impacts with the slope, rest and
leaving the domain, collected by one observer (:class:`RockfallMonitor`).

events.csv has one row per event, sorted by time, columns :data:`EVENT_COLUMNS` (SI units; empty
where a column does not apply):

- ``gauge``: a gauge crossing; ``name`` is the gauge, x..wz the interpolated centre-of-mass
  position, velocity and angular velocity at the crossing, with speed, angular_speed,
  kinetic_energy, passing_height (centre above the slope surface below it) and direction (+1/-1);
- ``impact``: an impact with the slope; ``t`` its start, ``t_end`` its end, x,y,z the centre at
  first touch, vx..wz the incoming velocities and vx_out..wz_out the outgoing ones, speed and
  angular_speed the incoming ones;
- ``rest``: the block came to rest (t and position where its rest period began);
- ``left_domain``: the block left the domain box.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from tdem.gauges import Gauge, GaugeMonitor
from tdem.stopping import FateTracker, StopRule

EVENT_COLUMNS = ["t", "type", "body", "name", "x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz",
                 "speed", "angular_speed", "kinetic_energy", "passing_height", "direction",
                 "t_end", "vx_out", "vy_out", "vz_out", "wx_out", "wy_out", "wz_out"]


def _fmt(v) -> str:
    if v is None:
        return ""
    if isinstance(v, str):
        return v
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    v = float(v)
    return "" if not math.isfinite(v) else f"{v:.9g}"


class RockfallMonitor:
    """Observer: gauge crossings, slope impacts, fates; ``stop(sample)`` for simulation.run."""

    def __init__(self, model, body_names: list[str], bodies: list[int], gauges: list[Gauge] = (),
                 rule: StopRule | None = None):
        self.names = list(body_names)
        self.bodies = list(bodies)
        self.gauges = GaugeMonitor(list(gauges), model.body_mass, model.body_principal_inertia,
                                   self.bodies, model.vertices, model.facets)
        self.fates = FateTracker(rule or StopRule(), self.bodies, model.body_count,
                                 crossed=self.gauges.crossed)
        self.impacts: list[np.ndarray] = []
        self._watched = set(self.bodies)

    def on_sample(self, s) -> None:
        self.gauges.on_sample(s)
        self.fates.on_sample(s)
        if s.impacts is not None and len(s.impacts):
            rows = np.asarray(s.impacts)
            keep = [r for r in rows if int(r[0]) in self._watched]
            self.impacts.extend(keep)

    def stop(self, sample) -> bool:
        return self.fates.should_stop(sample)

    # --- results ------------------------------------------------------------------------------
    def events(self) -> list[dict]:
        """Every event as a dict keyed by EVENT_COLUMNS, sorted by time then body."""
        out = []
        for c in self.gauges.crossings:
            out.append({"t": c.t, "type": "gauge", "body": self.names[c.body], "name": c.gauge,
                        **dict(zip(("x", "y", "z"), c.position)),
                        **dict(zip(("vx", "vy", "vz"), c.velocity)),
                        **dict(zip(("wx", "wy", "wz"), c.angular_velocity)),
                        "speed": c.speed, "angular_speed": c.angular_speed,
                        "kinetic_energy": c.kinetic_energy, "passing_height": c.passing_height,
                        "direction": c.direction})
        for r in self.impacts:
            out.append({"t": r[1], "type": "impact", "body": self.names[int(r[0])], "t_end": r[2],
                        **dict(zip(("x", "y", "z"), r[3:6])),
                        **dict(zip(("vx", "vy", "vz"), r[6:9])),
                        **dict(zip(("vx_out", "vy_out", "vz_out"), r[9:12])),
                        **dict(zip(("wx", "wy", "wz"), r[12:15])),
                        **dict(zip(("wx_out", "wy_out", "wz_out"), r[15:18])),
                        "speed": float(np.linalg.norm(r[6:9])),
                        "angular_speed": float(np.linalg.norm(r[12:15]))})
        for e in self.fates.events:
            out.append({"t": e["t"], "type": e["type"], "body": self.names[e["body"]],
                        **dict(zip(("x", "y", "z"), e["position"]))})
        for source in getattr(self, "event_sources", ()):  # e.g. the drapery's wire ruptures
            out.extend(source())
        order = {"impact": 0, "gauge": 1, "rest": 2, "left_domain": 3}
        out.sort(key=lambda e: (e["t"], self.names.index(e["body"]) if e["body"] in self.names else -1,
                                order.get(e["type"], 9), str(e.get("name", ""))))
        return out

    def write_events(self, path: str | os.PathLike) -> Path:
        """Write events.csv (as NAME.part, renamed when complete)."""
        path = Path(path)
        part = path.with_name(path.name + ".part")
        with open(part, "w", newline="") as fh:
            fh.write(",".join(EVENT_COLUMNS) + "\n")
            for e in self.events():
                fh.write(",".join(_fmt(e.get(c)) for c in EVENT_COLUMNS) + "\n")
        os.replace(part, path)
        return path

    def per_block(self, final_position: np.ndarray | None = None) -> dict[str, dict]:
        """Per watched body: state ('at_rest', 'moving', 'left_domain'), rest_position (None if
        not at rest at the end), rest_time, impacts with the slope, gauge crossings. A body that
        left the domain (off the side of the slope, through it, past its end) has no run-out or
        drop height: where it ended is outside the model, so ``run_out`` and ``drop_height`` are
        None (they override tdem.app.output.BlockStatistics.per_block's, and run-out statistics leave
        it out) and ``left_domain_position`` says where it left [m]."""
        out = {}
        for b in self.bodies:
            at_rest = self.fates.state(b) == "at_rest"
            left = not np.isnan(self.fates.left_at[b])
            outside = {"run_out": None, "drop_height": None} if left else {}
            out[self.names[b]] = {
                **outside,
                "left_domain_position": self.fates.left_position[b].tolist() if left else None,
                "state": self.fates.state(b),
                "rest_position": self.fates.rest_position[b].tolist() if at_rest else None,
                "rest_time": float(self.fates.rest_since[b]) if at_rest else None,
                "left_domain_time": float(self.fates.left_at[b]) if left else None,
                "impacts": sum(1 for r in self.impacts if int(r[0]) == b),
                "gauge_crossings": [c.as_dict(self.names) for c in self.gauges.of_body(b)],
            }
        return out

    def gauge_summary(self) -> dict[str, dict]:
        """Per gauge: how many bodies crossed it, and the 95th percentiles / maxima of kinetic
        energy, speed and passing height over the first crossing of each body."""
        out = {}
        for g in self.gauges.gauges:
            first: dict[int, object] = {}
            for c in self.gauges.crossings:
                if c.gauge == g.name and c.body not in first:
                    first[c.body] = c
            cs = list(first.values())
            entry = {"kind": g.kind, "bodies_crossed": len(cs), "bodies": len(self.bodies)}
            for key in ("kinetic_energy", "speed", "passing_height"):
                vals = np.array([getattr(c, key) for c in cs], dtype=np.float64)
                vals = vals[np.isfinite(vals)]
                entry[f"max_{key}"] = float(vals.max()) if vals.size else None
                entry[f"p95_{key}"] = float(np.percentile(vals, 95)) if vals.size else None
            out[g.name] = entry
        return out

    def summarize(self, blocks: dict[str, dict], bodies: list[dict] | None = None) -> dict:
        """Add the rockfall results to the per-block summary entries (keyed by body name; from
        tdem.app.output.BlockStatistics.per_block) in place: state, rest_position, impacts,
        gauge_crossings, and from ``bodies`` (dicts with name, block, test, index) which block,
        test or Monte Carlo draw each body is. Returns ``blocks``."""
        info = {b["name"]: b for b in (bodies or [])}
        for name, extra in self.per_block().items():
            entry = blocks.setdefault(name, {})
            entry.update(extra)
            if name in info:
                entry.update({k: info[name].get(k) for k in ("block", "test", "index")})
        return blocks
