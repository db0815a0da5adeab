"""Block fates and stop conditions: at rest, past a gauge, out of the domain (numpy, no YAML).

A :class:`FateTracker` follows every watched body sample by sample:

- at rest: speed below ``rest_speed`` and rotational speed below ``rest_angular_speed`` at every
  sample for at least ``rest_time`` (a block at the top of a bounce is slow for one instant only);
  the rest position is where the block was when its last rest period began;
- past a gauge: it crossed the gauge named in the rule (see :class:`tdem.gauges.GaugeMonitor`);
- left the domain: its centre is outside the domain box (the slope's bounds grown by
  ``domain_margin``), or below its floor. A block that left the domain stays out.

The run stops early (``should_stop``) when every watched body satisfies one of the conditions the
:class:`StopRule` lists in ``when``; duration always ends the run.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

STOP_CONDITIONS = ("at_rest", "past_gauge", "left_domain")


@dataclass
class StopRule:
    """when: conditions ending a block's part in the run (subset of STOP_CONDITIONS; empty = run
    to the duration); rest_speed [m/s]; rest_angular_speed [rad/s]; rest_time [s]; gauge: name
    of the gauge for 'past_gauge'; domain_lo/domain_hi (3,) [m]: the domain box (None = no
    domain)."""

    when: tuple[str, ...] = ()
    rest_speed: float = 0.05
    rest_angular_speed: float = 0.5
    rest_time: float = 0.2
    gauge: str | None = None
    domain_lo: np.ndarray | None = None
    domain_hi: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.when = tuple(self.when)
        for w in self.when:
            if w not in STOP_CONDITIONS:
                raise ValueError(f"unknown stop condition {w!r}; expected one of {STOP_CONDITIONS}")
        if "past_gauge" in self.when and not self.gauge:
            raise ValueError("stop condition 'past_gauge' needs a gauge name")
        if "left_domain" in self.when and (self.domain_lo is None or self.domain_hi is None):
            raise ValueError("stop condition 'left_domain' needs a domain box")


@dataclass
class FateTracker:
    """Observer of samples; ``crossed`` is a callable gauge name -> (B,) bool (from the gauge
    monitor), called only for 'past_gauge'."""

    rule: StopRule
    bodies: list[int]
    body_count: int
    crossed: object = None
    rest_since: np.ndarray = field(init=False)
    rest_position: np.ndarray = field(init=False)
    left_at: np.ndarray = field(init=False)
    events: list[dict] = field(default_factory=list)

    def __post_init__(self) -> None:
        n = self.body_count
        self.rest_since = np.full(n, np.nan)  # start of the current slow period
        self.rest_position = np.full((n, 3), np.nan)
        self.at_rest = np.zeros(n, dtype=bool)
        self.left_at = np.full(n, np.nan)
        self.left_position = np.full((n, 3), np.nan)
        self._idx = np.asarray(self.bodies, dtype=np.int64)
        self.last_time = 0.0

    def on_sample(self, s) -> None:
        r = self.rule
        self.last_time = s.time
        idx = self._idx
        speed = np.linalg.norm(s.velocity[idx], axis=1)
        spin = np.linalg.norm(s.angular_velocity[idx], axis=1)
        slow = (speed < r.rest_speed) & (spin < r.rest_angular_speed)
        for k, b in enumerate(idx):
            if slow[k]:
                if np.isnan(self.rest_since[b]):
                    self.rest_since[b] = s.time
                    self.rest_position[b] = s.position[b]
                if not self.at_rest[b] and s.time - self.rest_since[b] >= r.rest_time - 1e-12:
                    self.at_rest[b] = True
                    self.events.append({"type": "rest", "body": int(b), "t": float(self.rest_since[b]),
                                        "position": self.rest_position[b].tolist()})
            else:
                self.rest_since[b] = np.nan
                self.at_rest[b] = False
        if r.domain_lo is not None and r.domain_hi is not None:
            pos = s.position[idx]
            out = np.any(pos < r.domain_lo, axis=1) | np.any(pos > r.domain_hi, axis=1)
            for k in np.nonzero(out)[0]:
                b = int(idx[k])
                if np.isnan(self.left_at[b]):
                    self.left_at[b] = s.time
                    self.left_position[b] = s.position[b]
                    self.events.append({"type": "left_domain", "body": b, "t": float(s.time),
                                        "position": s.position[b].tolist()})

    def done(self) -> np.ndarray:
        """(B,) bool: bodies whose part in the run is over under the rule."""
        d = np.zeros(self.body_count, dtype=bool)
        if "at_rest" in self.rule.when:
            d |= self.at_rest
        if "left_domain" in self.rule.when:
            d |= ~np.isnan(self.left_at)
        if "past_gauge" in self.rule.when and self.crossed is not None:
            d |= np.asarray(self.crossed(self.rule.gauge), dtype=bool)
        return d

    def should_stop(self, sample=None) -> bool:
        if not self.rule.when or self._idx.size == 0:
            return False
        return bool(np.all(self.done()[self._idx]))

    def state(self, b: int) -> str:
        """'left_domain', 'at_rest' or 'moving' at the last sample."""
        if not np.isnan(self.left_at[b]):
            return "left_domain"
        return "at_rest" if self.at_rest[b] else "moving"
