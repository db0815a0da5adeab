"""Writers of the output contract (DESIGN.md): trajectory.csv and summary.json (and the tables
of the other commands, e.g. mesh_test.csv).

Files are written beside their final name with a `.part` suffix and renamed when closed, so a
reader never sees a half-written file and a failed run never clobbers a good one with garbage; a run
that diverges still closes its trajectory, keeping every good sample.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from tdem.rotation import rotational_energy
from tdem.simulation import Sample

class OutputFolderError(ValueError):
    """An output folder (``--out``) that cannot hold the outputs: an existing file, a path that
    cannot be created, a folder that is not writable. The message names the folder."""


def _probe_writable(folder: Path) -> None:
    """OSError unless a file can be created in ``folder`` (and it is removed again)."""
    fd, name = tempfile.mkstemp(dir=folder, prefix=".tdem-", suffix=".probe")
    os.close(fd)
    os.unlink(name)


def prepare_output_folder(path: str | os.PathLike) -> Path:
    """Create the output folder ``path`` (and its parents) if missing and check that files can be
    written in it; OutputFolderError otherwise. Call it once the input is known to be good, so a
    refused run leaves no folder behind."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise OutputFolderError(f"'{out}' is an existing file, not a folder; give a folder (it is "
                                "created if missing)")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputFolderError(f"cannot create the output folder '{out}': "
                                f"{exc.strerror or exc}") from None
    try:
        _probe_writable(out)
    except OSError as exc:
        raise OutputFolderError(f"the output folder '{out}' is not writable: "
                                f"{exc.strerror or exc}") from None
    return out


def remove_stale(out: Path, written: list[str], names: tuple[str, ...]) -> None:
    """Remove the outputs ``names`` an earlier run left in ``out`` that this run did not write
    (a recording.rrd beside the outputs of a run without one), once this run's are complete."""
    for name in names:
        if name not in written:
            (out / name).unlink(missing_ok=True)


TRAJECTORY_COLUMNS = ["t", "body", "x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz"]


class TrajectoryWriter:
    """Streams one row per body per sample: t,body,x,y,z,vx,vy,vz,wx,wy,wz (SI units)."""

    def __init__(self, path: str | os.PathLike, body_names: list[str], bodies: list[int] | None = None):
        self.path = Path(path)
        self.part = self.path.with_name(self.path.name + ".part")
        self.names = body_names
        self.bodies = list(range(len(body_names))) if bodies is None else list(bodies)
        self._fh = open(self.part, "w", newline="")
        self._fh.write(",".join(TRAJECTORY_COLUMNS) + "\n")
        self._flushed = time.monotonic()

    ROW = "%.9g,%s," + ",".join(["%.9g"] * 9)
    FLUSH_EVERY = 1.0  # [s] of wall time: the .part file follows the run without a flush per sample

    def on_sample(self, s: Sample) -> None:
        rows = np.column_stack([s.position[self.bodies], s.velocity[self.bodies],
                                s.angular_velocity[self.bodies]]).tolist()
        t = float(s.time)
        lines = [self.ROW % (t, self.names[b], *row) for b, row in zip(self.bodies, rows)]
        self._fh.write("\n".join(lines) + "\n")
        now = time.monotonic()
        if now - self._flushed > self.FLUSH_EVERY:
            self._fh.flush()
            self._flushed = now

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()
            os.replace(self.part, self.path)


class BlockStatistics:
    """Per-body peaks over the run: speed [m/s], kinetic energy [J] (translation + rotation), over
    the samples and, when the samples carry them, over every step of the World."""

    def __init__(self, body_mass: np.ndarray, principal_inertia: np.ndarray, bodies: list[int]):
        self.mass = body_mass
        self.inertia = principal_inertia
        self.bodies = bodies
        self.first: Sample | None = None
        self.last: Sample | None = None
        n = len(body_mass)
        self.peak_speed = np.zeros(n)
        self.peak_kinetic = np.zeros(n)
        self.peak_speed_time = np.zeros(n)

    def kinetic_energy(self, s: Sample) -> np.ndarray:
        v2 = np.einsum("ij,ij->i", s.velocity, s.velocity)
        ke = 0.5 * self.mass * v2
        for b in self.bodies:
            ke[b] += rotational_energy(self.inertia[b], s.orientation[b], s.angular_velocity[b])
        return ke

    def on_sample(self, s: Sample) -> None:
        first = self.first is None
        if first:
            self.first = s
        self.last = s
        # A sample with the World's peaks (over every step, this sample's included) needs no own
        # reckoning, but the first sample comes before any step.
        if first or s.peak_speed is None:
            speed = np.linalg.norm(s.velocity, axis=1)
            better = speed > self.peak_speed
            self.peak_speed = np.where(better, speed, self.peak_speed)
            self.peak_speed_time = np.where(better, s.time, self.peak_speed_time)
            self.peak_kinetic = np.maximum(self.peak_kinetic, self.kinetic_energy(s))
        if s.peak_speed is not None:  # the World's peaks over every step, between samples too
            better = s.peak_speed > self.peak_speed
            self.peak_speed = np.where(better, s.peak_speed, self.peak_speed)
            self.peak_speed_time = np.where(better, s.peak_speed_time, self.peak_speed_time)
            self.peak_kinetic = np.maximum(self.peak_kinetic, s.peak_kinetic)

    def per_block(self, names: list[str]) -> dict[str, dict]:
        out = {}
        if self.last is None:
            return out
        ke_final = self.kinetic_energy(self.last)
        for b in self.bodies:
            start, end = self.first.position[b], self.last.position[b]
            out[names[b]] = {
                "release_position": [float(v) for v in start],
                "final_position": [float(v) for v in end],
                "run_out": float(np.hypot(*(end[:2] - start[:2]))),
                "drop_height": float(start[2] - end[2]),
                "peak_speed": float(self.peak_speed[b]),
                "peak_speed_time": float(self.peak_speed_time[b]),
                "peak_kinetic_energy": float(self.peak_kinetic[b]),
                "final_speed": float(np.linalg.norm(self.last.velocity[b])),
                "final_kinetic_energy": float(ke_final[b]),
                "gauge_crossings": [],
            }
        return out


def _json_safe(value):
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return _json_safe(value.tolist())
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def write_json_atomic(path: str | os.PathLike, data: dict) -> None:
    path = Path(path)
    part = path.with_name(path.name + ".part")
    with open(part, "w") as fh:
        json.dump(_json_safe(data), fh, indent=2)
        fh.write("\n")
    os.replace(part, path)


def write_csv_atomic(path: str | os.PathLike, columns: dict[str, np.ndarray]) -> None:
    """Write equal-length columns {name: values} as a CSV table with a header row (as NAME.part,
    renamed when complete)."""
    path = Path(path)
    part = path.with_name(path.name + ".part")
    names = list(columns)
    values = [np.asarray(columns[n]) for n in names]
    with open(part, "w", newline="") as fh:
        fh.write(",".join(names) + "\n")
        for row in zip(*values):
            fh.write(",".join(f"{v:.9g}" for v in row) + "\n")
    os.replace(part, path)
