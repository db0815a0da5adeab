"""Rerun recording of a tdem run (Rerun SDK 0.41).

The engine never imports this module; the application layer samples the World and hands the
samples here. One :class:`Recording` owns one ``rr.RecordingStream`` (never the global stream)
that streams into an ``.rrd`` file.

Entity layout (all paths are absolute, world frame unless noted)::

    world/slope                      Mesh3D, static: the slope facets
    world/bodies/<name>              Transform3D per sample: the body pose (principal frame -> world)
    world/bodies/<name>/spheres      Points3D, static: the body's spheres in its principal frame
    world/particles                  Points3D per sample: world sphere centres of the bodies that
                                     are not logged as poses (only for big particle counts)
    world/trails                     LineStrips3D per sample: one segment per posed body from the
                                     previous sample to this one; the default blueprint shows the
                                     whole history up to the time cursor
    plots/energy/<term>              Scalars per sample [J]: the terms of ``World.energy()``
    plots/speed/<name>               Scalars per sample [m/s]: |v| of the centre of mass
    plots/kinetic_energy/<name>      Scalars per sample [J]: translational + rotational
    plots/height/<name>              Scalars per sample [m]: centre of mass along -gravity

Rerun stores positions, translations and quaternions as float32 (about 7 significant digits):
for slopes in projected coordinates (e.g. UTM, 1e5-1e6 m) pass ``origin`` (a point near the site);
every world-frame position is then logged relative to it (recorded as the ``tdem`` recording
property ``world_origin``). Heights in ``plots/height`` stay absolute and in float64.

Timelines: ``sim_time`` (a duration, seconds of simulated time) and ``step`` (a sequence).

Samples are buffered in numpy and sent as columns (``rr.send_columns``) every ``flush_every``
samples and on :meth:`Recording.close`, so the cost per sample is a few array copies, not one
logging call per body and per quantity.

Bodies with more than one sphere (blocks) are always logged as poses. Single-sphere bodies are
logged as poses too while the model has at most ``max_posed_bodies`` bodies; beyond that they are
drawn as one ``world/particles`` point cloud and get no per-body plots or trails.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Mapping

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

if TYPE_CHECKING:  # the model is plain numpy; no import of the engine at run time
    from tdem.model import Model

__all__ = ["Recording", "default_blueprint", "body_entity", "quat_wxyz_to_xyzw"]

_PALETTE = np.array(
    [
        [230, 159, 0], [86, 180, 233], [0, 158, 115], [240, 228, 66], [0, 114, 178],
        [213, 94, 0], [204, 121, 167], [120, 120, 120], [170, 68, 153], [68, 170, 153],
    ],
    dtype=np.uint8,
)
_SLOPE_COLOR = np.array([150, 140, 125, 255], dtype=np.uint8)


def body_entity(name: str) -> str:
    """Entity path of a body's pose."""
    return f"world/bodies/{rr.escape_entity_path_part(name)}"


def quat_wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    """tdem stores quaternions (w, x, y, z); Rerun's ``Quaternion`` takes (x, y, z, w)."""
    q = np.asarray(q, dtype=np.float64)
    return q[..., [1, 2, 3, 0]]


def _rotate(q_wxyz: np.ndarray, v: np.ndarray, inverse: bool = False) -> np.ndarray:
    """Rotate vectors ``v`` (...,3) by unit quaternions ``q`` (...,4 wxyz), or by their inverse."""
    w = q_wxyz[..., :1]
    u = q_wxyz[..., 1:]
    if inverse:
        u = -u
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def _vertex_normals(vertices: np.ndarray, facets: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (float32), for shading the slope."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(facets, dtype=np.int64)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])  # |fn| = 2 area
    vn = np.zeros_like(v)
    for k in range(3):
        np.add.at(vn, f[:, k], fn)
    norm = np.linalg.norm(vn, axis=1, keepdims=True)
    vn = np.divide(vn, norm, out=np.zeros_like(vn), where=norm > 0)
    return vn.astype(np.float32)


def default_blueprint(application_id: str | None = None) -> rrb.Blueprint:
    """3-D view of ``world`` beside tabs of time-series plots (energy first)."""
    trail_range = rrb.VisibleTimeRanges(
        [
            rrb.VisibleTimeRange(
                "sim_time",
                start=rrb.TimeRangeBoundary.infinite(),
                end=rrb.TimeRangeBoundary.cursor_relative(),
            ),
            rrb.VisibleTimeRange(
                "step",
                start=rrb.TimeRangeBoundary.infinite(),
                end=rrb.TimeRangeBoundary.cursor_relative(),
            ),
        ]
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="world", origin="/world", overrides={"/world/trails": trail_range}),
            rrb.Tabs(
                rrb.TimeSeriesView(name="energy [J]", origin="/plots/energy"),
                rrb.TimeSeriesView(name="speed [m/s]", origin="/plots/speed"),
                rrb.TimeSeriesView(name="kinetic energy [J]", origin="/plots/kinetic_energy"),
                rrb.TimeSeriesView(name="height [m]", origin="/plots/height"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=False,
    )


class Recording:
    """A Rerun ``.rrd`` recording of one run.

    Parameters
    ----------
    path: the ``.rrd`` file to write (parent folders are created).
    model: the :class:`tdem.model.Model` being simulated (read for names, masses, geometry).
    application_id: Rerun application id (the viewer keys blueprints on it).
    recording_id: optional fixed recording id (e.g. for a sweep: one id per release).
    flush_every: samples buffered before they are sent as columns.
    max_posed_bodies: see the module docstring.
    trails: log ``world/trails``.
    blueprint: send :func:`default_blueprint` as the file's default blueprint.
    origin: (3,) point subtracted from every world-frame position before logging (float32 range).
    """

    def __init__(
        self,
        path: str | Path,
        model: "Model",
        application_id: str = "tdem",
        *,
        recording_id: str | None = None,
        flush_every: int = 128,
        max_posed_bodies: int = 256,
        trails: bool = True,
        blueprint: bool = True,
        origin: np.ndarray | None = None,
    ) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.model = model
        self.flush_every = max(1, int(flush_every))
        self.trails = bool(trails)
        self._closed = False

        self.stream = rr.RecordingStream(application_id, recording_id=recording_id)
        # Only the simulation's own timelines; wall-clock log_time would be noise here.
        self.stream.set_log_time_enabled(False)
        self.stream.save(str(self.path), default_blueprint=default_blueprint(application_id) if blueprint else None)

        self.origin = np.zeros(3) if origin is None else np.asarray(origin, dtype=np.float64).reshape(3)
        if origin is not None:
            self.stream.send_property("tdem", rr.AnyValues(world_origin=self.origin.tolist()))

        B = model.body_count
        counts = np.asarray(model.body_sphere_count)
        posed = (counts > 1) | (B <= max_posed_bodies)
        self._posed = np.flatnonzero(posed)
        self._unposed = np.flatnonzero(~posed)
        self._names = [str(n) for n in model.body_names]
        self._entities = [body_entity(self._names[b]) for b in range(B)]
        self._colors = _PALETTE[np.arange(B) % len(_PALETTE)]
        # Spheres of the bodies drawn as a point cloud.
        if self._unposed.size:
            mask = np.isin(np.asarray(model.sphere_body), self._unposed)
            self._particle_spheres = np.flatnonzero(mask)
        else:
            self._particle_spheres = np.zeros(0, dtype=np.int64)

        g = np.asarray(model.gravity, dtype=np.float64)
        gn = float(np.linalg.norm(g))
        self._up = -g / gn if gn > 0 else np.array([0.0, 0.0, 1.0])

        self._prev_position: np.ndarray | None = None
        self._reset_buffers()

    # ------------------------------------------------------------------ context manager
    def __enter__(self) -> "Recording":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ static data
    def log_static(self) -> None:
        """Log the slope mesh and each posed body's spheres (in its body frame), once."""
        m = self.model
        rec = self.stream
        if m.facet_count:
            rec.log(
                "world/slope",
                rr.Mesh3D(
                    vertex_positions=(np.asarray(m.vertices) - self.origin).astype(np.float32),
                    triangle_indices=np.asarray(m.facets, dtype=np.uint32),
                    vertex_normals=_vertex_normals(m.vertices, m.facets),
                    albedo_factor=_SLOPE_COLOR,
                ),
                static=True,
            )
        starts = np.asarray(m.body_sphere_start)
        counts = np.asarray(m.body_sphere_count)
        for b in self._posed:
            s0, n = int(starts[b]), int(counts[b])
            rec.log(
                self._entities[b] + "/spheres",
                rr.Points3D(
                    np.asarray(m.sphere_offset[s0:s0 + n], dtype=np.float32),
                    radii=np.asarray(m.sphere_radius[s0:s0 + n], dtype=np.float32),
                    colors=self._colors[b],
                ),
                static=True,
            )
        if self._particle_spheres.size:
            sb = np.asarray(m.sphere_body)[self._particle_spheres]
            rec.log(
                "world/particles",
                rr.Points3D.from_fields(
                    radii=np.asarray(m.sphere_radius[self._particle_spheres], dtype=np.float32),
                    colors=self._colors[sb],
                ),
                static=True,
            )

    # ------------------------------------------------------------------ per sample
    def log_sample(
        self,
        t: float,
        step: int,
        body_position: np.ndarray,
        body_orientation: np.ndarray,
        body_velocity: np.ndarray,
        body_angular_velocity: np.ndarray,
        energy: Mapping[str, float] | None = None,
    ) -> None:
        """Buffer one sample (all bodies); sent to the file every ``flush_every`` samples.

        Arrays are the World's body state: position (B,3), orientation (B,4, w x y z), velocity (B,3),
        angular velocity (B,3, world frame). ``energy`` maps term names to joules.
        """
        if self._closed:
            raise RuntimeError("Recording is closed")
        m = self.model
        pos = np.asarray(body_position, dtype=np.float64).reshape(-1, 3)
        quat = np.asarray(body_orientation, dtype=np.float64).reshape(-1, 4)
        vel = np.asarray(body_velocity, dtype=np.float64).reshape(-1, 3)
        omega = np.asarray(body_angular_velocity, dtype=np.float64).reshape(-1, 3)
        B = m.body_count
        if not (pos.shape[0] == quat.shape[0] == vel.shape[0] == omega.shape[0] == B):
            raise ValueError(f"body state arrays must have {B} rows")

        # Keep the stream's clock on this sample so that anything the caller logs through
        # ``self.stream`` right after (events, annotations) lands at the same time.
        self.stream.set_time("sim_time", duration=float(t))
        self.stream.set_time("step", sequence=int(step))

        P = self._posed
        self._t.append(float(t))
        self._step.append(int(step))
        self._pos.append(pos[P] - self.origin)
        self._quat.append(quat_wxyz_to_xyzw(quat[P]))
        if P.size:
            v = vel[P]
            speed = np.linalg.norm(v, axis=1)
            w_body = _rotate(quat[P], omega[P], inverse=True)  # world -> principal frame
            ke = 0.5 * m.body_mass[P] * np.einsum("ij,ij->i", v, v) + 0.5 * np.einsum(
                "ij,ij->i", m.body_principal_inertia[P] * w_body, w_body
            )
            self._speed.append(speed)
            self._ke.append(ke)
            self._height.append(pos[P] @ self._up)
        if self._particle_spheres.size:
            s = self._particle_spheres
            sb = np.asarray(m.sphere_body)[s]
            world = (pos[sb] - self.origin) + _rotate(quat[sb], m.sphere_offset[s])
            self._particles.append(world.astype(np.float32))
        if self.trails and P.size:
            prev = self._prev_position
            cur = pos[P] - self.origin
            self._trail.append(None if prev is None else np.stack([prev, cur], axis=1))
            self._prev_position = cur
        row = len(self._t) - 1
        for name, value in (energy or {}).items():
            rows, vals = self._energy.setdefault(str(name), ([], []))
            rows.append(row)
            vals.append(float(value))

        if len(self._t) >= self.flush_every:
            self.flush()

    # ------------------------------------------------------------------ output
    def _reset_buffers(self) -> None:
        self._t: list[float] = []
        self._step: list[int] = []
        self._pos: list[np.ndarray] = []
        self._quat: list[np.ndarray] = []
        self._speed: list[np.ndarray] = []
        self._ke: list[np.ndarray] = []
        self._height: list[np.ndarray] = []
        self._particles: list[np.ndarray] = []
        self._trail: list[np.ndarray | None] = []
        self._energy: dict[str, tuple[list[int], list[float]]] = {}

    def _indexes(self, rows: np.ndarray | slice = slice(None)) -> list[rr.TimeColumn]:
        t = np.asarray(self._t, dtype=np.float64)[rows]
        step = np.asarray(self._step, dtype=np.int64)[rows]
        return [rr.TimeColumn("sim_time", duration=t), rr.TimeColumn("step", sequence=step)]

    def flush(self) -> None:
        """Send the buffered samples to the file."""
        n = len(self._t)
        if n == 0:
            return
        rec = self.stream
        idx = self._indexes()
        P = self._posed
        if P.size:
            pos = np.stack(self._pos)  # (n, P, 3)
            quat = np.stack(self._quat)  # (n, P, 4) xyzw
            speed, ke, height = np.stack(self._speed), np.stack(self._ke), np.stack(self._height)
            for j, b in enumerate(P):
                name = rr.escape_entity_path_part(self._names[b])
                rec.send_columns(
                    self._entities[b],
                    indexes=idx,
                    columns=rr.Transform3D.columns(translation=pos[:, j], quaternion=quat[:, j]),
                )
                rec.send_columns(f"plots/speed/{name}", indexes=idx, columns=rr.Scalars.columns(scalars=speed[:, j]))
                rec.send_columns(
                    f"plots/kinetic_energy/{name}", indexes=idx, columns=rr.Scalars.columns(scalars=ke[:, j])
                )
                rec.send_columns(
                    f"plots/height/{name}", indexes=idx, columns=rr.Scalars.columns(scalars=height[:, j])
                )
        if self._particles:
            cloud = np.stack(self._particles)  # (n, S', 3)
            rec.send_columns(
                "world/particles",
                indexes=idx,
                columns=rr.Points3D.columns(positions=cloud.reshape(-1, 3)).partition([cloud.shape[1]] * n),
            )
        if self._trail:
            rows = np.array([i for i, seg in enumerate(self._trail) if seg is not None], dtype=np.int64)
            if rows.size:
                segs = np.concatenate([self._trail[i] for i in rows])  # (rows*P, 2, 3)
                colors = np.tile(self._colors[P], (rows.size, 1))
                rec.send_columns(
                    "world/trails",
                    indexes=self._indexes(rows),
                    columns=rr.LineStrips3D.columns(strips=list(segs.astype(np.float32)), colors=colors).partition(
                        [P.size] * rows.size
                    ),
                )
        for term, (rows, vals) in self._energy.items():
            rec.send_columns(
                f"plots/energy/{rr.escape_entity_path_part(term)}",
                indexes=self._indexes(np.asarray(rows, dtype=np.int64)),
                columns=rr.Scalars.columns(scalars=np.asarray(vals, dtype=np.float64)),
            )
        self._reset_buffers()

    def close(self) -> None:
        """Send what is buffered, flush and finish the ``.rrd`` file (footer included). Idempotent."""
        if self._closed:
            return
        self.flush()
        self.stream.flush()
        self.stream.disconnect()
        self._closed = True
