"""Measured block tracks (video, photogrammetry) and their comparison with a model track.

A measurement file is a CSV with columns ``t,body,x,y,z`` (centre of each block, SI units) and
optionally ``vx,vy,vz``; a column may carry its unit in brackets (``t[ms]``, ``x[mm]``; s/ms and
m/cm/mm are understood). :func:`load` checks the header, numbers, NaNs, monotonic time per body,
bodies the scenario lacks and gaps, and raises :class:`MeasurementError` with the line at fault.
The model is always interpolated to the measured times, never the other way round.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

TIME_UNITS = {"s": 1.0, "ms": 1e-3}
LENGTH_UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}
SPEED_UNITS = {"m/s": 1.0, "cm/s": 1e-2, "mm/s": 1e-3}
REQUIRED = ("t", "body", "x", "y", "z")
OPTIONAL = ("vx", "vy", "vz")


class MeasurementError(ValueError):
    """A measurement file that cannot be used (the message names the file and line)."""


@dataclass
class Track:
    """One body's measured samples: t (M,) [s], position (M,3) [m], velocity (M,3) or None."""

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray | None = None


@dataclass
class Measurement:
    source: str
    tracks: dict[str, Track]
    warnings: list[str] = field(default_factory=list)
    crossings: dict[str, list[tuple[str, float, float | None]]] = field(default_factory=dict)
    """from a gauge-crossing table (:func:`load_crossings`): body -> [(gauge, t [s], speed [m/s]
    or None)]."""

    @property
    def t_max(self) -> float:
        return max(float(tr.t[-1]) for tr in self.tracks.values())


def _split_unit(name: str) -> tuple[str, str | None]:
    name = name.strip()
    if name.endswith("]") and "[" in name:
        base, unit = name[:-1].split("[", 1)
        return base.strip(), unit.strip()
    return name, None


def _read_rows(path, what: str, header: str) -> tuple[str, list[tuple[int, list[str]]]]:
    """(the file's name, its non-empty rows that are not # comments, each with its line number);
    a missing or empty file is a MeasurementError that names `what` it is and its `header`."""
    path = Path(path)
    where = str(path)
    if not path.is_file():
        raise MeasurementError(f"{where}: {what} not found")
    with open(path, newline="") as fh:
        rows = [(n + 1, r) for n, r in enumerate(csv.reader(fh)) if r and not r[0].lstrip().startswith("#")]
    if not rows:
        raise MeasurementError(f"{where}: the file is empty (expected a header {header})")
    return where, rows


def load(path, bodies: list[str] | None = None, release: dict[str, np.ndarray] | None = None,
         max_distance: float = 1000.0) -> Measurement:
    """Read and check a measurement CSV. bodies: the scenario's body names (others are an error);
    release: body -> release position [m], to catch positions in the wrong unit."""
    where, rows = _read_rows(path, "measurement file", "t,body,x,y,z")
    header_line, header = rows[0]
    cols, scale = {}, {}
    for k, raw in enumerate(header):
        name, unit = _split_unit(raw)
        if name in cols:
            raise MeasurementError(f"{where}:{header_line}: column '{name}' appears twice")
        cols[name] = k
        table = TIME_UNITS if name == "t" else LENGTH_UNITS if name in ("x", "y", "z") else \
            SPEED_UNITS if name in OPTIONAL else None
        if unit is not None:
            if table is None or unit not in table:
                allowed = ", ".join(table) if table else "none"
                raise MeasurementError(f"{where}:{header_line}: unknown unit '{unit}' for column '{name}' "
                                       f"(allowed: {allowed})")
            scale[name] = table[unit]
        else:
            scale[name] = 1.0
    missing = [c for c in REQUIRED if c not in cols]
    unknown = [c for c in cols if c not in REQUIRED + OPTIONAL]
    if missing or unknown:
        parts = []
        if missing:
            parts.append(f"missing column(s) {', '.join(missing)}")
        if unknown:
            parts.append(f"unknown column(s) {', '.join(unknown)}")
        raise MeasurementError(f"{where}:{header_line}: {'; '.join(parts)}: a measurement needs the columns "
                               f"t,body,x,y,z (SI units, optional [unit] suffix) and optionally vx,vy,vz; "
                               f"got {','.join(header)}")
    has_v = [c in cols for c in OPTIONAL]
    if any(has_v) and not all(has_v):
        raise MeasurementError(f"{where}:{header_line}: give all of vx,vy,vz or none")
    numeric = ["t", "x", "y", "z"] + (list(OPTIONAL) if all(has_v) else [])
    data: dict[str, list] = {}
    for line, r in rows[1:]:
        if len(r) != len(header):
            raise MeasurementError(f"{where}:{line}: {len(r)} fields, the header has {len(header)}")
        body = r[cols["body"]].strip()
        vals = []
        for c in numeric:
            text = r[cols[c]].strip()
            try:
                v = float(text)
            except ValueError:
                raise MeasurementError(f"{where}:{line}: column '{c}' is not a number: {text!r}") from None
            if not math.isfinite(v):
                raise MeasurementError(f"{where}:{line}: column '{c}' is {text!r} (NaN or infinite): "
                                       f"drop the row instead of leaving a hole")
            vals.append(v * scale[c])
        data.setdefault(body, []).append((line, vals))
    if not data:
        raise MeasurementError(f"{where}: no data rows after the header")
    if bodies is not None:
        unknown_b = [b for b in data if b not in bodies]
        if unknown_b:
            raise MeasurementError(f"{where}: body '{unknown_b[0]}' (line {data[unknown_b[0]][0][0]}) is not "
                                   f"in the scenario, whose bodies are {', '.join(bodies)}")
    tracks, warnings = {}, []
    for body, items in data.items():
        lines = [ln for ln, _ in items]
        arr = np.array([v for _, v in items], dtype=np.float64)
        t = arr[:, 0]
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:
            k = int(bad[0])
            raise MeasurementError(f"{where}:{lines[k + 1]}: time of body '{body}' does not increase "
                                   f"({t[k + 1]:g} s after {t[k]:g} s at line {lines[k]}); sort the file "
                                   f"by time and remove duplicate samples")
        if t.size < 4:
            raise MeasurementError(f"{where}: body '{body}' has {t.size} samples; at least 4 are needed")
        dt = np.diff(t)
        med = float(np.median(dt))
        for k in np.flatnonzero(dt > 5.0 * med):
            warnings.append(f"body '{body}': a gap of {dt[k]:.3g} s (the usual spacing is {med:.3g} s) "
                            f"between {t[k]:g} s and {t[k + 1]:g} s (line {lines[k + 1]})")
        pos = arr[:, 1:4]
        if release is not None and body in release:
            d = float(np.linalg.norm(pos[0] - release[body]))
            if d > max_distance:
                raise MeasurementError(f"{where}:{lines[0]}: body '{body}' starts {d:.4g} m from its release "
                                       f"point in the scenario: are the positions in mm or cm? Say so in "
                                       f"the header, e.g. x[mm],y[mm],z[mm]")
        tracks[body] = Track(t, pos, arr[:, 4:7] if all(has_v) else None)
    return Measurement(where, tracks, warnings)


def write(path, tracks: dict[str, Track]) -> None:
    """Write tracks as a measurement CSV (t,body,x,y,z[,vx,vy,vz])."""
    with_v = all(tr.velocity is not None for tr in tracks.values())
    rows = []
    for body, tr in tracks.items():
        for k in range(tr.t.size):
            row = [tr.t[k], body, *tr.position[k]] + (list(tr.velocity[k]) if with_v else [])
            rows.append(row)
    rows.sort(key=lambda r: (r[0], r[1]))
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(list(REQUIRED) + (list(OPTIONAL) if with_v else []))
        for r in rows:
            w.writerow([f"{r[0]:.6f}", r[1]] + [f"{v:.6f}" for v in r[2:]])


CROSSING_REQUIRED = ("gauge", "body", "t")


def load_crossings(path, bodies: list[str], gauges: list[str]) -> dict[str, list]:
    """Read a measured gauge-crossing table: a CSV with columns ``gauge,body,t`` and optionally
    ``speed`` (t[ms], speed[cm/s]... as in :func:`load`), one row per crossing, e.g. from light
    barriers or a radar at a barrier. Returns body -> [(gauge, t [s], speed [m/s] or None)]."""
    where, rows = _read_rows(path, "gauge-crossing file", "gauge,body,t[,speed]")
    line, header = rows[0]
    cols, scale = {}, {}
    for k, raw in enumerate(header):
        name, unit = _split_unit(raw)
        table = TIME_UNITS if name == "t" else SPEED_UNITS if name == "speed" else None
        if name not in CROSSING_REQUIRED + ("speed",):
            raise MeasurementError(f"{where}:{line}: unknown column '{name}': a gauge-crossing table "
                                   f"has the columns gauge,body,t and optionally speed")
        if unit is not None and (table is None or unit not in table):
            raise MeasurementError(f"{where}:{line}: unknown unit '{unit}' for column '{name}'")
        cols[name], scale[name] = k, (table[unit] if unit is not None else 1.0)
    missing = [c for c in CROSSING_REQUIRED if c not in cols]
    if missing:
        raise MeasurementError(f"{where}:{line}: missing column(s) {', '.join(missing)}: a gauge-crossing "
                               f"table has the columns gauge,body,t and optionally speed")
    out: dict[str, list] = {}
    for line, r in rows[1:]:
        if len(r) != len(header):
            raise MeasurementError(f"{where}:{line}: {len(r)} fields, the header has {len(header)}")
        gauge, body = r[cols["gauge"]].strip(), r[cols["body"]].strip()
        if gauge not in gauges:
            raise MeasurementError(f"{where}:{line}: gauge '{gauge}' is not in the scenario"
                                   + (f", whose gauges are {', '.join(gauges)}" if gauges else
                                      " (it has no gauges)"))
        if body not in bodies:
            raise MeasurementError(f"{where}:{line}: body '{body}' is not in the scenario, whose bodies "
                                   f"are {', '.join(bodies)}")
        vals = {}
        for c in ("t", "speed"):
            if c not in cols:
                continue
            text = r[cols[c]].strip()
            if c == "speed" and text == "":
                vals[c] = None
                continue
            try:
                v = float(text)
            except ValueError:
                raise MeasurementError(f"{where}:{line}: column '{c}' is not a number: {text!r}") from None
            if not math.isfinite(v):
                raise MeasurementError(f"{where}:{line}: column '{c}' is {text!r} (NaN or infinite)")
            vals[c] = v * scale[c]
        out.setdefault(body, []).append((gauge, vals["t"], vals.get("speed")))
    return out
