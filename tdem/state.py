"""The evolving state of a World, as numpy arrays (Warp's State, MuJoCo's mjData).

A World is its Model (read-only: sizes, geometry, parameters) plus its State: everything a step
changes. Each part of the World owns its share and declares it (``state_fields()``: name ->
Taichi field): the World its bodies, spheres, slope-contact histories and energy books; the
broad phase its Verlet lists and the sphere-pair springs kept in them; the impact log; the wires
(plastic strains, broken flags, peaks, ruptures); the block-wire contacts. ``World.state()`` reads
them all into one :class:`State` with the clock; ``World.load_state()`` puts one back, after which
the World steps on exactly as the one it was taken from (bit for bit). ``World.reset()`` clears
every declared field the same way (one tdem.fieldio.FieldGroup, one kernel launch each), so nothing
can be forgotten in a list kept by hand.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

STATE_VERSION = 5
"""2: the broad phase keeps one record per sphere pair (grid.pair_*), not per-sphere neighbour rows.
3: the wire rupture log has one row per wire (was 65 536 rows whatever the mesh).
4: a pair's last force is the broad phase's (grid.pair_force, carried over by a rebuild).
5: per-body and per-sphere arrays have the World's rooms (tdem.rooms); ``world.counts`` holds the
Model's bodies, spheres, facets, groups and wires."""


@dataclass
class State:
    """A World's evolving state.

    arrays: ``"<part>.<field>"`` -> array (e.g. ``world.body_pos`` (rooms for B, 3) [m], the first B
    rows the bodies', tdem.rooms; ``wires.plastic_strain``
    (W,) [-], ``grid.pair_shear`` (P,3) [N]); time [s], step_count and parity (the slot of
    the double-buffered contact histories that holds the current step) are the clock; dt [s] the
    time step it was taken at (a State loads into a World of the same layout and dt)."""

    arrays: dict[str, np.ndarray]
    time: float
    step_count: int
    parity: int
    dt: float
    meta: dict = field(default_factory=dict)

    def copy(self) -> "State":
        return State({k: v.copy() for k, v in self.arrays.items()}, self.time, self.step_count, self.parity,
                     self.dt, dict(self.meta))

    def nbytes(self) -> int:
        return int(sum(a.nbytes for a in self.arrays.values()))

    def save(self, path: str | os.PathLike) -> Path:
        """Write to ``path`` (.npz) through a temporary file renamed into place."""
        path = Path(path)
        part = path.with_name(path.name + ".part.npz")
        clock = np.array([self.time, self.step_count, self.parity, self.dt, STATE_VERSION], dtype=np.float64)
        np.savez(part, __clock__=clock, **{f"a:{k}": v for k, v in self.arrays.items()})
        os.replace(part, path)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> "State":
        with np.load(path) as data:
            clock = data["__clock__"]
            if int(clock[4]) != STATE_VERSION:
                raise ValueError(f"{path}: state version {int(clock[4])}, this tdem reads {STATE_VERSION}")
            arrays = {k[2:]: data[k] for k in data.files if k.startswith("a:")}
        return cls(arrays, float(clock[0]), int(clock[1]), int(clock[2]), float(clock[3]))
