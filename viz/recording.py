"""Rerun recording of a tdem run (Rerun SDK 0.41).

The engine never imports this module; the application layer samples the World and hands the
samples here. One :class:`Recording` owns one ``rr.RecordingStream`` (never the global stream)
that streams into an ``.rrd`` file.

Entity layout (all paths are absolute, world frame unless noted)::

    world/slope/<group>              Mesh3D, static: the slope facets of one group (region / contact
                                     parameter set), one colour per group
    world/bodies/<name>              Transform3D per sample: the body pose (principal frame -> world)
    world/bodies/<name>/spheres      Points3D, static: the body's spheres in its principal frame
    world/particles                  Points3D per sample: world sphere centres of the bodies that
                                     are not logged as poses (only for big particle counts)
    world/trails                     LineStrips3D per sample: one segment per posed body from the
                                     previous sample to this one (history shown up to the cursor)
    world/impacts                    Points3D at each impact with the slope (at its start time), labelled
                                     "body: v_in -> v_out m/s"; history shown up to the cursor
    world/impacts/incoming|outgoing  Arrows3D: the velocity before / after the impact, `arrow_seconds` long
    world/drapery/wires              LineStrips3D per drapery frame: every intact wire, coloured by
                                     tension / rupture force (one batch for all wires)
    world/drapery/broken             LineStrips3D per drapery frame: the broken wires, red
    world/drapery/anchors            Points3D: the anchored nodes
    world/drapery/anchor_forces      Arrows3D per drapery frame: anchor reactions, `anchor_arrow_scale` m/N
    world/gauges/<name>              LineStrips3D (+ translucent Mesh3D for planes), static
    world/gauges/crossings           Points3D at each gauge crossing (history up to the cursor)
    world/measured/<body>            Points3D per measured sample; .../path: the whole measured path
    world/residuals/<body>           Arrows3D per measured sample: simulated -> measured position
    events/impacts|drapery|gauges    TextLog: one line per impact, wire rupture, gauge crossing
    plots/energy/<term>              Scalars per sample [J]: the terms of ``World.energy()``
    plots/energy_drift/drift         Scalars per sample [J]: total(t) - total(first sample)
    plots/speed/<name>               Scalars per sample [m/s]: |v| of the centre of mass
    plots/kinetic_energy/<name>/{translational,rotational,total}   Scalars per sample [J]
    plots/height/<name>              Scalars per sample [m]: centre of mass along -gravity
    plots/impacts/<name>/{speed_in,speed_out}  Scalars (markers) per impact [m/s]
    plots/drapery/{max_tension_ratio,broken_wires}  Scalars per drapery call [-]
    plots/anchor_forces/{max,anchors}             Scalars per drapery call [N] (|F|; one series per anchor)
    plots/gauges/<gauge>/<body>      Scalars (markers) per crossing [m/s]: speed at the crossing
    plots/error/<body>               Scalars per measured sample [m]: |measured - simulated|

Rerun stores positions, translations and quaternions as float32 (about 7 significant digits):
for slopes in projected coordinates (e.g. UTM, 1e5-1e6 m) pass ``origin`` (a point near the site);
every world-frame position is then logged relative to it (recorded as the ``tdem`` recording
property ``world_origin``). Heights in ``plots/height`` stay absolute and in float64.

Timelines: ``sim_time`` (a duration, seconds of simulated time) and ``step`` (a sequence). Events
(impacts, gauge crossings) are logged at the time they happened; their step is derived from the
time step (``dt``, or estimated from the first two samples).

Samples are buffered in numpy and sent as columns (``rr.send_columns``) every ``flush_every``
samples and on :meth:`Recording.close`, so the cost per sample is a few array copies, not one
logging call per body and per quantity. Drapery geometry is one archetype per frame and is logged at
most every ``drapery_every`` simulated seconds (plus a frame whenever a wire breaks), and less often
for a mesh so big that its geometry would exceed ``drapery_mb_per_s``; its plots get every call.

Bodies with more than one sphere (blocks) are always logged as poses. Single-sphere bodies are
logged as poses too while the model has at most ``max_posed_bodies`` bodies; beyond that they are
drawn as one ``world/particles`` point cloud and get no per-body plots or trails.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable, Mapping, Sequence

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

if TYPE_CHECKING:  # the model is plain numpy; no import of the engine at run time
    from tdem.model import Model

__all__ = ["Recording", "application_id", "default_blueprint", "default_camera", "body_entity", "quat_wxyz_to_xyzw", "tension_colors",
           "gauge_drawing", "HISTORY_ENTITIES"]

_PALETTE = np.array(
    [
        [230, 159, 0], [86, 180, 233], [0, 158, 115], [240, 228, 66], [0, 114, 178],
        [213, 94, 0], [204, 121, 167], [120, 120, 120], [170, 68, 153], [68, 170, 153],
    ],
    dtype=np.uint8,
)
# Slope regions: muted earth tones, one per facet group.
_SLOPE_PALETTE = np.array(
    [[150, 140, 125], [120, 150, 110], [175, 155, 110], [130, 130, 150], [165, 120, 100], [110, 140, 150]],
    dtype=np.uint8,
)
_WIRE_FRAME_BYTES = 28  # one wire in one drapery frame: two float32 points and an RGBA colour
_TRAIL_RADIUS = rr.Radius.ui_points(1.5)  # negative: a width in UI points, whatever the zoom
_BROKEN_COLOR = np.array([255, 0, 40, 255], dtype=np.uint8)
_UNKNOWN_COLOR = np.array([160, 160, 160, 255], dtype=np.uint8)
_ANCHOR_COLOR = np.array([225, 225, 225, 255], dtype=np.uint8)  # light: the background is dark
_MEASURED_COLOR = np.array([255, 255, 255, 255], dtype=np.uint8)
_RESIDUAL_COLOR = np.array([255, 60, 200, 255], dtype=np.uint8)
_GAUGE_COLOR = np.array([0, 200, 255, 255], dtype=np.uint8)
# Tension ratio colour ramp (0 = slack ... 1 = rupture): blue, cyan, green, amber, red. Slack wires
# stay a light blue so that the mesh reads against the viewer's dark background and the grey rock.
_RAMP_X = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
_RAMP_RGB = np.array([[80, 130, 255], [40, 200, 240], [60, 225, 110], [250, 190, 40], [210, 25, 20]], dtype=float)
# Energy balance terms: one distinct colour each (the viewer's automatic ones are all blue-violet);
# the total, which must stay flat, is the thick white line. Other terms get the body palette.
_ENERGY_STYLE = {
    "total": ([235, 235, 235], 3.0), "kinetic": ([230, 159, 0], 2.0), "translational": ([240, 228, 66], 1.0),
    "rotational": ([213, 94, 0], 1.0), "potential": ([86, 180, 233], 2.0), "elastic": ([0, 158, 115], 1.5),
    "friction_work": ([204, 121, 167], 1.5), "damping_work": ([170, 68, 153], 1.5),
    "plastic_work": ([120, 120, 120], 1.5), "effect_work": ([68, 170, 153], 1.5),
}

# Entities whose whole history up to the time cursor is drawn in the 3-D view (not just the latest).
HISTORY_ENTITIES = ("/world/trails", "/world/impacts", "/world/impacts/incoming", "/world/impacts/outgoing",
                    "/world/gauges/crossings")


def application_id(*parts: str) -> str:
    """``tdem-<part>-...``: a Rerun application id for a scene (e.g. the scenario name), with the
    characters Rerun would rewrite (it allows letters, digits, '-' and '_') replaced by '-'."""
    return "-".join(["tdem"] + [re.sub(r"[^A-Za-z0-9_-]+", "-", str(p)).strip("-") or "_" for p in parts])


def body_entity(name: str) -> str:
    """Entity path of a body's pose."""
    return f"world/bodies/{rr.escape_entity_path_part(name)}"


def _part(name: object) -> str:
    return rr.escape_entity_path_part(str(name))


def quat_wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    """tdem stores quaternions (w, x, y, z); Rerun's ``Quaternion`` takes (x, y, z, w)."""
    q = np.asarray(q, dtype=np.float64)
    return q[..., [1, 2, 3, 0]]


def tension_colors(ratio: np.ndarray) -> np.ndarray:
    """RGBA (W,4) uint8 for tension / rupture force ratios, clipped to [0, 1]."""
    r = np.clip(np.nan_to_num(np.asarray(ratio, dtype=np.float64).reshape(-1)), 0.0, 1.0)
    rgb = np.stack([np.interp(r, _RAMP_X, _RAMP_RGB[:, c]) for c in range(3)], axis=1)
    out = np.full((r.size, 4), 255, dtype=np.uint8)
    out[:, :3] = np.round(rgb).astype(np.uint8)
    return out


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


def default_camera(lo: np.ndarray, hi: np.ndarray, up: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Eye position and look target [m] (logged frame) that show the box [lo, hi] whole: from the
    downslope side (+x, where a highwall's face and its drapery face), a little to its -y flank and
    above, so the face, the run-out and the profile of the trajectories are all in sight."""
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    up = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, dtype=np.float64)
    target = 0.5 * (lo + hi)
    size = float(np.linalg.norm(hi - lo))
    d = np.array([0.75, -1.0, 0.0]) + 0.5 * up  # horizontal part, then raised along up
    d /= np.linalg.norm(d)
    return target + 0.85 * max(size, 1.0) * d, target


def default_blueprint(application_id: str | None = None, *, drapery: bool = False, gauges: bool = False,
                      comparison: bool = False, bounds: tuple[np.ndarray, np.ndarray] | None = None,
                      up: np.ndarray | None = None) -> rrb.Blueprint:
    """The 3-D view of ``world`` beside the plots: above, the per-block tabs (speed first, height,
    kinetic energy, impacts); below, the whole-run tabs (the drapery's wire tension and anchor
    forces first when there is a drapery, the measured-vs-model error first when comparing, then
    the energy balance and its drift); the event log at the bottom. The time panel opens on
    ``sim_time`` (played back in real time), collapsed to its timeline bar; the blueprint and
    selection panels start collapsed so the views get the window. ``bounds`` (lo, hi) [m, logged
    frame] aims the 3-D camera (:func:`default_camera`); ``up`` is the world's up direction."""

    def history() -> rrb.VisibleTimeRanges:
        return rrb.VisibleTimeRanges(
            [
                rrb.VisibleTimeRange(tl, start=rrb.TimeRangeBoundary.infinite(),
                                     end=rrb.TimeRangeBoundary.cursor_relative())
                for tl in ("sim_time", "step")
            ]
        )

    per_block = [
        rrb.TimeSeriesView(name="speed [m/s]", origin="/plots/speed"),
        rrb.TimeSeriesView(name="height [m]", origin="/plots/height"),
        rrb.TimeSeriesView(name="kinetic energy [J]", origin="/plots/kinetic_energy"),
        rrb.TimeSeriesView(name="impacts [m/s]", origin="/plots/impacts"),
    ]
    if gauges:
        per_block.append(rrb.TimeSeriesView(name="gauge crossings [m/s]", origin="/plots/gauges"))
    whole_run = []
    if comparison:
        whole_run.append(rrb.TimeSeriesView(name="error |measured - model| [m]", origin="/plots/error"))
    if drapery:  # the tension ratio on a fixed 0..1 axis: how far from rupture at a glance
        whole_run += [
            rrb.TimeSeriesView(name="wire tension / rupture [-]", origin="/plots/drapery",
                               contents="$origin/max_tension_ratio", axis_y=rrb.ScalarAxis(range=(0.0, 1.05))),
            rrb.TimeSeriesView(name="anchor forces [N]", origin="/plots/anchor_forces"),
            rrb.TimeSeriesView(name="broken wires", origin="/plots/drapery", contents="$origin/broken_wires"),
        ]
    whole_run += [
        # legend bottom right: there the terms are flat (settled), at the left they change fastest
        rrb.TimeSeriesView(name="energy balance [J]", origin="/plots/energy", plot_legend=rrb.Corner2D.RightBottom),
        rrb.TimeSeriesView(name="energy drift [J]", origin="/plots/energy_drift"),
    ]
    eye = None
    if bounds is not None:
        position, target = default_camera(bounds[0], bounds[1], up)
        eye = rrb.EyeControls3D(position=position.tolist(), look_target=target.tolist(),
                                eye_up=(np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up)).tolist())
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="world", origin="/world", eye_controls=eye,
                              overrides={e: history() for e in HISTORY_ENTITIES}),
            rrb.Vertical(
                rrb.Tabs(*per_block),
                rrb.Tabs(*whole_run),
                rrb.TextLogView(name="events", origin="/events"),
                row_shares=[2, 2, 1],
            ),
            column_shares=[3, 2],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline="sim_time", playback_speed=1.0),
    )


def _as3(a: Any, name: str) -> np.ndarray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim == 1 and arr.size == 3:
        arr = arr.reshape(1, 3)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must be an (n, 3) array, got shape {arr.shape}")
    return arr


def _plane_in_box(point: np.ndarray, normal: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The convex polygon (k,3), in order, where the plane (point, normal) cuts the box [lo, hi];
    empty (0,3) when it misses the box."""
    n = np.asarray(normal, dtype=np.float64) / np.linalg.norm(normal)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    d = (corners - point) @ n
    pts = []
    for i in range(8):
        for j in range(i + 1, 8):
            if np.count_nonzero(corners[i] != corners[j]) != 1:
                continue  # not a box edge
            if d[i] == 0:
                pts.append(corners[i])
            if (d[i] < 0 < d[j]) or (d[j] < 0 < d[i]):
                pts.append(corners[i] + (corners[j] - corners[i]) * d[i] / (d[i] - d[j]))
    if len(pts) < 3:
        return np.zeros((0, 3))
    pts = np.unique(np.round(np.array(pts), 12), axis=0)
    c = pts.mean(axis=0)
    u = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    ang = np.arctan2((pts - c) @ v, (pts - c) @ u)
    return pts[np.argsort(ang)]


def gauge_drawing(gauge: Any, lo: np.ndarray, hi: np.ndarray) -> dict:
    """A drawable ``{name, kind, points}`` from a gauge: a mapping with ``points`` is returned as it is;
    a ``tdem.gauges.Gauge``-like object (kind 'plane' with point and normal, or 'polyline' with plan
    points (P,2)) becomes the plane's polygon inside the box [lo, hi] (the slope's bounds), or a
    vertical curtain over the polyline from lo[2] to hi[2]."""
    if isinstance(gauge, Mapping):
        return dict(gauge)
    name, kind = str(gauge.name), str(gauge.kind)
    if kind == "plane":
        return {"name": name, "kind": "plane", "points": _plane_in_box(gauge.point, gauge.normal, lo, hi)}
    pts = np.asarray(gauge.points, dtype=np.float64).reshape(-1, 2)
    return {"name": name, "kind": "curtain", "points": pts, "bottom": float(lo[2]), "top": float(hi[2])}


class Recording:
    """A Rerun ``.rrd`` recording of one run.

    Parameters
    ----------
    path: the ``.rrd`` file to write (parent folders are created).
    model: the :class:`tdem.model.Model` being simulated (read for names, masses, geometry).
    application_id: Rerun application id. The viewer keys layouts on it: the first recording of an id
        opened in a viewer sets the layout (and camera) of all later ones of that id, so give
        recordings of different scenes different ids (``tdem run`` uses
        :func:`application_id` of the scenario name).
    recording_id: optional fixed recording id (e.g. for a sweep: one id per release).
    flush_every: samples buffered before they are sent as columns.
    max_posed_bodies: see the module docstring.
    trails: log ``world/trails``.
    blueprint: send :func:`default_blueprint` as the file's default blueprint.
    origin: (3,) point subtracted from every world-frame position before logging (float32 range).
    dt: the time step [s], used to put events on the ``step`` timeline (estimated from the samples
        when not given).
    drapery, gauges, comparison: add those plot tabs to the blueprint (the data can be logged anyway).
    drapery_every: least simulated time [s] between two drapery geometry frames (0: every call).
    drapery_mb_per_s: most drapery geometry [MB per simulated second, uncompressed: 28 bytes per wire
        and frame] before frames are spaced further apart than ``drapery_every``: the 1 862-wire default
        mesh stays at 0.05 s (1 MB/s), a real 8x10 mesh of 250 000 wires gets a frame every 0.7 s, so
        that a 10 s recording stays near 120 MB instead of 1.4 GB (benchmarks/README.md: it opens in the
        viewer in about 7 s).
    anchor_arrow_scale: length of the anchor force arrows [m per N] (default 1 m per 10 kN).
    arrow_seconds: the impact velocity arrows are the velocity times this [s].
    impact_label_speed: impacts slower than this [m/s] (a block rolling out at the toe makes dozens)
        get a marker, arrows, a line in the event log and their plot points, but no label in the 3-D
        view, where their labels would pile up on top of each other.
    bodies: indices of the bodies drawn and plotted per sample (default: all); leave out the drapery's
        node bodies, which :meth:`log_drapery` draws as wires.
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
        dt: float | None = None,
        drapery: bool = False,
        gauges: bool = False,
        comparison: bool = False,
        drapery_every: float = 0.05,
        drapery_mb_per_s: float = 10.0,
        anchor_arrow_scale: float = 1e-4,
        arrow_seconds: float = 0.1,
        impact_label_speed: float = 2.0,
        bodies: Sequence[int] | None = None,
    ) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.model = model
        self.flush_every = max(1, int(flush_every))
        self.trails = bool(trails)
        self.dt = float(dt) if dt else None
        self.drapery_every = max(0.0, float(drapery_every))
        self.drapery_mb_per_s = float(drapery_mb_per_s)
        self.anchor_arrow_scale = float(anchor_arrow_scale)
        self.arrow_seconds = float(arrow_seconds)
        self.impact_label_speed = float(impact_label_speed)
        self._closed = False

        self.stream = rr.RecordingStream(application_id, recording_id=recording_id)
        # Only the simulation's own timelines; wall-clock log_time would be noise here.
        self.stream.set_log_time_enabled(False)
        self.origin = np.zeros(3) if origin is None else np.asarray(origin, dtype=np.float64).reshape(3)
        g = np.asarray(model.gravity, dtype=np.float64)
        gn = float(np.linalg.norm(g))
        self._up = -g / gn if gn > 0 else np.array([0.0, 0.0, 1.0])
        bp = default_blueprint(application_id, drapery=drapery, gauges=gauges, comparison=comparison,
                               bounds=self._scene_bounds(), up=self._up)
        # The viewer keeps one layout per application id (the first file opened sets it): recordings
        # that need different layouts (a drapery run after a plain one) need different ids.
        self.stream.save(str(self.path), default_blueprint=bp if blueprint else None)
        if origin is not None:
            self.stream.send_property("tdem", rr.AnyValues(world_origin=self.origin.tolist()))

        B = model.body_count
        counts = np.asarray(model.body_sphere_count)
        shown = np.ones(B, dtype=bool)
        if bodies is not None:
            shown[:] = False
            shown[np.asarray(list(bodies), dtype=np.int64)] = True
        posed = (counts > 1) | (int(shown.sum()) <= max_posed_bodies)
        self._posed = np.flatnonzero(posed & shown)
        self._unposed = np.flatnonzero(~posed & shown)
        self._names = [str(n) for n in model.body_names]
        self._entities = [body_entity(self._names[b]) for b in range(B)]
        self._colors = _PALETTE[np.arange(B) % len(_PALETTE)]
        self._trail_colors = np.column_stack([self._colors, np.full(B, 170, np.uint8)])
        # Spheres of the bodies drawn as a point cloud.
        if self._unposed.size:
            mask = np.isin(np.asarray(model.sphere_body), self._unposed)
            self._particle_spheres = np.flatnonzero(mask)
        else:
            self._particle_spheres = np.zeros(0, dtype=np.int64)

        self._prev_position: np.ndarray | None = None
        self._first_sample: tuple[float, int] | None = None
        self._last_sample: tuple[float, int] | None = None
        self._total0: float | None = None
        # Posed-body positions of every sample (float64, world frame), for the comparison layer.
        self._hist_t: list[float] = []
        self._hist_pos: list[np.ndarray] = []
        # Drapery state.
        self._anchor_nodes = np.zeros(0, dtype=np.int64)
        self._drapery_last_frame: float | None = None
        self._prev_broken: np.ndarray | None = None
        self._drapery_plot: dict[str, list] = {"t": [], "step": [], "max": [], "broken": [], "fmax": [], "f": []}
        self._anchor_names_sent = False
        self._energy_styled: set[str] = set()
        self._reset_buffers()

    # ------------------------------------------------------------------ context manager
    def __enter__(self) -> "Recording":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ static data
    def log_static(self) -> None:
        """Log the slope (one mesh per facet group) and each posed body's spheres (body frame), once."""
        m = self.model
        rec = self.stream
        if abs(float(self._up[2]) - 1.0) < 1e-9:  # z up (gravity along -z): the 3-D view's grid and orbit
            rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        if m.facet_count:
            verts = np.asarray(m.vertices, dtype=np.float64)
            facets = np.asarray(m.facets, dtype=np.int64)
            normals = _vertex_normals(verts, facets)  # of the welded mesh: no seams between regions
            groups = np.asarray(m.facet_group)
            for k, g in enumerate(np.unique(groups)):
                f = facets[groups == g]
                used, inverse = np.unique(f, return_inverse=True)
                name = m.group_names[g] if 0 <= g < len(m.group_names) else f"group{g}"
                color = np.append(_SLOPE_PALETTE[k % len(_SLOPE_PALETTE)], 255).astype(np.uint8)
                rec.log(
                    f"world/slope/{_part(name)}",
                    rr.Mesh3D(
                        vertex_positions=(verts[used] - self.origin).astype(np.float32),
                        triangle_indices=inverse.reshape(-1, 3).astype(np.uint32),
                        vertex_normals=normals[used],
                        albedo_factor=color,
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
        for b in self._posed:  # plots in the body's colour; impact markers: one shape per direction
            name = _part(self._names[b])
            color, label = self._colors[b], self._names[b]
            rec.log(f"plots/speed/{name}", rr.SeriesLines(colors=color, widths=1.5, names=label), static=True)
            rec.log(f"plots/height/{name}", rr.SeriesLines(colors=color, widths=1.5, names=label), static=True)
            for term, width, shade in (("total", 2.0, 1.0), ("translational", 1.0, 0.8), ("rotational", 1.0, 0.55)):
                rec.log(f"plots/kinetic_energy/{name}/{term}",
                        rr.SeriesLines(colors=np.round(color * shade).astype(np.uint8), widths=width,
                                       names=f"{label} {term}"), static=True)
            for which, shape in (("speed_in", "down"), ("speed_out", "up")):
                rec.log(f"plots/impacts/{name}/{which}",
                        rr.SeriesPoints(colors=self._colors[b], markers=shape, marker_sizes=6.0,
                                        names=f"{self._names[b]} {which.replace('_', ' ')}"),
                        static=True)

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
        if self._first_sample is None:
            self._first_sample = (float(t), int(step))
        elif self.dt is None and int(step) > self._first_sample[1]:
            self.dt = (float(t) - self._first_sample[0]) / (int(step) - self._first_sample[1])
        self._last_sample = (float(t), int(step))

        P = self._posed
        self._t.append(float(t))
        self._step.append(int(step))
        self._pos.append(pos[P] - self.origin)
        self._quat.append(quat_wxyz_to_xyzw(quat[P]))
        self._hist_t.append(float(t))
        self._hist_pos.append(pos[P].copy())
        if P.size:
            v = vel[P]
            speed = np.linalg.norm(v, axis=1)
            w_body = _rotate(quat[P], omega[P], inverse=True)  # world -> principal frame
            ke_tr = 0.5 * m.body_mass[P] * np.einsum("ij,ij->i", v, v)
            ke_rot = 0.5 * np.einsum("ij,ij->i", m.body_principal_inertia[P] * w_body, w_body)
            self._speed.append(speed)
            self._ke_tr.append(ke_tr)
            self._ke_rot.append(ke_rot)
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
        energy = dict(energy or {})
        if "total" in energy:
            if self._total0 is None:
                self._total0 = float(energy["total"])
            energy_drift = float(energy["total"]) - self._total0
            self._drift.append((row, energy_drift))
        for name, value in energy.items():
            rows, vals = self._energy.setdefault(str(name), ([], []))
            rows.append(row)
            vals.append(float(value))

        if len(self._t) >= self.flush_every:
            self.flush()

    # ------------------------------------------------------------------ events
    def _step_at(self, t: np.ndarray) -> np.ndarray:
        """Step numbers of times t (from dt and the last sample; the last sample's step if unknown)."""
        t = np.asarray(t, dtype=np.float64)
        if self._last_sample is None:
            return np.zeros(t.shape, dtype=np.int64)
        t1, s1 = self._last_sample
        if not self.dt:
            return np.full(t.shape, s1, dtype=np.int64)
        return np.maximum(0, np.round(s1 + (t - t1) / self.dt)).astype(np.int64)

    def _event_indexes(self, t: np.ndarray, step: np.ndarray | None = None) -> list[rr.TimeColumn]:
        t = np.asarray(t, dtype=np.float64).reshape(-1)
        step = self._step_at(t) if step is None else np.asarray(step, dtype=np.int64).reshape(-1)
        return [rr.TimeColumn("sim_time", duration=t), rr.TimeColumn("step", sequence=step)]

    def _body_index(self, body: int | str) -> int:
        if isinstance(body, (int, np.integer)):
            b = int(body)
            if not 0 <= b < len(self._names):
                raise ValueError(f"no body {b}")
            return b
        try:
            return self._names.index(str(body))
        except ValueError:
            raise ValueError(f"no body named {body!r}; bodies are {self._names}") from None

    def log_impacts(self, impacts: np.ndarray) -> None:
        """Log finished impacts with the slope: rows as ``tdem.impacts.IMPACT_COLUMNS`` (body, t_start,
        t_end, x, y, z, v_in(3), v_out(3), w_in(3), w_out(3)). Each is drawn at its start time where the
        centre of mass was at first touch, with arrows for the incoming and outgoing velocity."""
        rows = np.asarray(impacts, dtype=np.float64)
        if rows.size == 0:
            return
        rows = rows.reshape(-1, 18)
        body = rows[:, 0].astype(np.int64)
        t0, t1 = rows[:, 1], rows[:, 2]
        p = rows[:, 3:6] - self.origin
        v_in, v_out = rows[:, 6:9], rows[:, 9:12]
        s_in, s_out = np.linalg.norm(v_in, axis=1), np.linalg.norm(v_out, axis=1)
        names = [self._names[b] if 0 <= b < len(self._names) else str(b) for b in body]
        labels = [f"{n}: {a:.2f} -> {c:.2f} m/s" if a >= self.impact_label_speed else ""
                  for n, a, c in zip(names, s_in, s_out)]
        colors = self._colors[np.clip(body, 0, len(self._colors) - 1)] if len(self._colors) else None
        idx = self._event_indexes(t0)
        rec = self.stream
        rec.send_columns("world/impacts", indexes=idx, columns=rr.Points3D.columns(
            positions=p.astype(np.float32), colors=colors, labels=labels, radii=np.full(len(p), 0.08, np.float32)))
        k = self.arrow_seconds
        rec.send_columns("world/impacts/incoming", indexes=idx, columns=rr.Arrows3D.columns(
            origins=(p - v_in * k).astype(np.float32), vectors=(v_in * k).astype(np.float32), colors=colors))
        rec.send_columns("world/impacts/outgoing", indexes=idx, columns=rr.Arrows3D.columns(
            origins=p.astype(np.float32), vectors=(v_out * k).astype(np.float32), colors=colors))
        text = [f"impact {n} at t = {a:.4f}-{c:.4f} s, ({x:.2f}, {y:.2f}, {z:.2f}) m: speed {si:.2f} -> {so:.2f} m/s"
                f" (ratio {so / si if si > 0 else float('nan'):.2f})"
                for n, a, c, (x, y, z), si, so in zip(names, t0, t1, rows[:, 3:6], s_in, s_out)]
        rec.send_columns("events/impacts", indexes=idx, columns=rr.TextLog.columns(text=text, level=["INFO"] * len(text)))
        for b in np.unique(body):
            sel = body == b
            name = _part(self._names[b] if 0 <= b < len(self._names) else b)
            bidx = self._event_indexes(t0[sel])
            rec.send_columns(f"plots/impacts/{name}/speed_in", indexes=bidx,
                             columns=rr.Scalars.columns(scalars=s_in[sel]))
            rec.send_columns(f"plots/impacts/{name}/speed_out", indexes=bidx,
                             columns=rr.Scalars.columns(scalars=s_out[sel]))

    # ------------------------------------------------------------------ drapery
    def log_drapery_static(self, anchor_nodes: np.ndarray, node_positions: np.ndarray) -> None:
        """The anchored nodes (indices into the node array) and the initial node positions (N,3)."""
        self._anchor_nodes = np.asarray(anchor_nodes, dtype=np.int64).reshape(-1)
        nodes = _as3(node_positions, "node_positions")
        if self._anchor_nodes.size:
            self.stream.log("world/drapery/anchors", rr.Points3D(
                (nodes[self._anchor_nodes] - self.origin).astype(np.float32), colors=_ANCHOR_COLOR,
                radii=rr.Radius.ui_points(5.0)), static=True)
            names = [f"anchor {a}" for a in range(self._anchor_nodes.size)]
            self.stream.log("plots/anchor_forces/anchors", rr.SeriesLines(names=names, widths=1.0), static=True)
            self._anchor_names_sent = True
        self.stream.log("plots/anchor_forces/max", rr.SeriesLines(colors=[235, 235, 235], widths=2.5,
                                                                  names="max"), static=True)
        self.stream.log("plots/drapery/max_tension_ratio", rr.SeriesLines(
            colors=_RAMP_RGB[3].astype(np.uint8), widths=2.0, names="max tension / rupture"), static=True)
        self.stream.log("plots/drapery/broken_wires", rr.SeriesLines(
            colors=_BROKEN_COLOR[:3], widths=2.0, names="broken wires"), static=True)

    def log_drapery(
        self,
        t: float,
        step: int,
        node_positions: np.ndarray,
        wire_nodes: np.ndarray,
        tension_ratio: np.ndarray | None,
        broken: np.ndarray | None = None,
        anchor_forces: np.ndarray | None = None,
    ) -> None:
        """One drapery state: node positions (N,3) [m], wires as node pairs (W,2), tension / rupture
        force (W,) (None: not known, wires drawn grey), broken flags (W,) (None: none broken), anchor
        reaction forces (A,3) [N] in the order of
        :meth:`log_drapery_static`'s anchors. Plots get every call; the 3-D geometry at most every
        ``drapery_every`` seconds and whenever a wire breaks."""
        if self._closed:
            raise RuntimeError("Recording is closed")
        nodes = _as3(node_positions, "node_positions")
        wires = np.asarray(wire_nodes, dtype=np.int64).reshape(-1, 2)
        W = wires.shape[0]
        known = tension_ratio is not None
        ratio = np.asarray(tension_ratio, dtype=np.float64).reshape(-1) if known else np.zeros(W)
        brk = np.asarray(broken, dtype=bool).reshape(-1) if broken is not None else np.zeros(W, dtype=bool)
        if ratio.shape[0] != W or brk.shape[0] != W:
            raise ValueError(f"tension_ratio and broken must have one entry per wire ({W})")
        forces = None if anchor_forces is None else _as3(anchor_forces, "anchor_forces")
        if forces is not None and forces.shape[0] != self._anchor_nodes.size:
            raise ValueError(f"anchor_forces must have one row per anchor ({self._anchor_nodes.size}); "
                             "call log_drapery_static first")
        t, step = float(t), int(step)
        idx = [rr.TimeColumn("sim_time", duration=[t]), rr.TimeColumn("step", sequence=[step])]
        rec = self.stream

        newly = brk & ~self._prev_broken if self._prev_broken is not None and self._prev_broken.shape == brk.shape \
            else brk.copy()
        if newly.any():
            ids = np.flatnonzero(newly)
            shown = ", ".join(f"{w} ({wires[w, 0]}-{wires[w, 1]})" for w in ids[:10])
            more = f" and {ids.size - 10} more" if ids.size > 10 else ""
            rec.send_columns("events/drapery", indexes=idx, columns=rr.TextLog.columns(
                text=[f"{ids.size} wire(s) broke at t = {t:.4f} s: {shown}{more}; {int(brk.sum())} broken in all"],
                level=["WARN"]))
        self._prev_broken = brk.copy()

        intact = ~brk
        dp = self._drapery_plot
        dp["t"].append(t)
        dp["step"].append(step)
        dp["max"].append(float(ratio[intact].max()) if (intact.any() and known) else np.nan)
        dp["broken"].append(float(brk.sum()))
        if forces is not None and forces.shape[0]:
            mag = np.linalg.norm(forces, axis=1)
            dp["fmax"].append(float(mag.max()))
            dp["f"].append(mag)

        due = (self._drapery_last_frame is None or newly.any()
               or t - self._drapery_last_frame >= self.drapery_interval(W) * (1 - 1e-9))
        if due:
            self._drapery_last_frame = t
            p = (nodes - self.origin).astype(np.float32)
            seg = p[wires]  # (W, 2, 3)
            colors = tension_colors(ratio[intact]) if known else np.tile(_UNKNOWN_COLOR, (int(intact.sum()), 1))
            rec.send_columns("world/drapery/wires", indexes=idx, columns=rr.LineStrips3D.columns(
                strips=seg[intact], colors=colors).partition([int(intact.sum())]))
            rec.send_columns("world/drapery/broken", indexes=idx, columns=rr.LineStrips3D.columns(
                strips=seg[brk], colors=np.tile(_BROKEN_COLOR, (int(brk.sum()), 1)),
                radii=np.full(int(brk.sum()), rr.Radius.ui_points(2.5), np.float32)).partition([int(brk.sum())]))
            if forces is not None and forces.shape[0]:
                a = p[self._anchor_nodes]
                rec.send_columns("world/drapery/anchor_forces", indexes=idx, columns=rr.Arrows3D.columns(
                    origins=a, vectors=(forces * self.anchor_arrow_scale).astype(np.float32),
                    colors=np.tile(_ANCHOR_COLOR, (a.shape[0], 1))).partition([a.shape[0]]))
        if len(dp["t"]) >= self.flush_every:
            self._flush_drapery()

    def drapery_interval(self, wire_count: int) -> float:
        """Least simulated time [s] between two drapery geometry frames of a mesh of this many wires:
        ``drapery_every``, or longer where the geometry would exceed ``drapery_mb_per_s``."""
        budget = self.drapery_mb_per_s * 1e6 / _WIRE_FRAME_BYTES  # wire-frames per simulated second
        return max(self.drapery_every, wire_count / budget if budget > 0 else 0.0)

    def _flush_drapery(self) -> None:
        dp = self._drapery_plot
        if not dp["t"]:
            return
        rec = self.stream
        idx = [rr.TimeColumn("sim_time", duration=np.asarray(dp["t"])),
               rr.TimeColumn("step", sequence=np.asarray(dp["step"], dtype=np.int64))]
        rec.send_columns("plots/drapery/max_tension_ratio", indexes=idx,
                         columns=rr.Scalars.columns(scalars=np.asarray(dp["max"])))
        rec.send_columns("plots/drapery/broken_wires", indexes=idx,
                         columns=rr.Scalars.columns(scalars=np.asarray(dp["broken"])))
        if dp["f"] and len(dp["f"]) == len(dp["t"]):
            f = np.stack(dp["f"])  # (n, A)
            rec.send_columns("plots/anchor_forces/max", indexes=idx,
                             columns=rr.Scalars.columns(scalars=np.asarray(dp["fmax"])))
            rec.send_columns("plots/anchor_forces/anchors", indexes=idx,
                             columns=rr.Scalars.columns(scalars=f.reshape(-1)).partition([f.shape[1]] * f.shape[0]))
        for key in dp:
            dp[key] = []

    # ------------------------------------------------------------------ gauges
    def _scene_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) [m, logged frame] of the slope's vertices and the bodies' initial positions."""
        m = self.model
        pts = [np.asarray(m.body_position, dtype=np.float64).reshape(-1, 3)]
        if m.facet_count:
            pts.append(np.asarray(m.vertices, dtype=np.float64).reshape(-1, 3))
        pts = np.vstack(pts) - self.origin
        if pts.size == 0:
            return -np.ones(3), np.ones(3)
        return pts.min(axis=0), pts.max(axis=0)

    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        m = self.model
        pts = np.asarray(m.vertices) if m.facet_count else np.asarray(m.body_position).reshape(-1, 3)
        if pts.size == 0:
            return -np.ones(3), np.ones(3)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        pad = 0.02 * float(np.max(hi - lo)) + 0.5
        return lo - pad, hi + pad

    def log_gauges(self, gauges: Iterable[Any]) -> None:
        """Draw gauges, once: each ``{name, kind: 'plane' | 'polyline', points: (n,3)}`` (a plane is the
        polygon through its points, 3 or more in order; a polyline is drawn through its points), or
        ``{name, kind: 'curtain', points: (n,2), bottom, top}`` (a vertical curtain over a plan
        polyline), or a ``tdem.gauges.Gauge`` (see :func:`gauge_drawing`)."""
        lo, hi = self._bounds()
        for gauge in gauges:
            gauge = gauge_drawing(gauge, lo, hi)
            name = str(gauge["name"])
            kind = str(gauge.get("kind", "polyline"))
            ent = f"world/gauges/{_part(name)}"
            if kind == "curtain":
                plan = np.asarray(gauge["points"], dtype=np.float64)
                plan = plan.reshape(-1, plan.shape[-1])[:, :2]
                if plan.shape[0] < 2:
                    raise ValueError(f"gauge {name!r}: a polyline needs at least 2 points")
                z0, z1 = float(gauge.get("bottom", lo[2])), float(gauge.get("top", hi[2]))
                n = plan.shape[0]
                bottom = np.column_stack([plan, np.full(n, z0)]) - self.origin
                top = np.column_stack([plan, np.full(n, z1)]) - self.origin
                tri = np.array([[k, k + 1, n + k] for k in range(n - 1)]
                               + [[k + 1, n + k + 1, n + k] for k in range(n - 1)], dtype=np.uint32)
                self.stream.log(ent + "/surface", rr.Mesh3D(
                    vertex_positions=np.vstack([bottom, top]).astype(np.float32), triangle_indices=tri,
                    albedo_factor=np.array([0, 200, 255, 60], np.uint8)), static=True)
                self.stream.log(ent, rr.LineStrips3D([bottom.astype(np.float32), top.astype(np.float32)],
                                                     colors=_GAUGE_COLOR, radii=rr.Radius.ui_points(2.0),
                                                     labels=[name, name], show_labels=True), static=True)
                continue
            pts = _as3(gauge["points"], f"gauge {name!r} points") - self.origin
            if kind == "plane":
                if pts.shape[0] < 3:
                    raise ValueError(f"gauge {name!r}: a plane needs at least 3 points")
                n = pts.shape[0]
                tri = np.array([[0, k, k + 1] for k in range(1, n - 1)], dtype=np.uint32)
                self.stream.log(ent + "/surface", rr.Mesh3D(
                    vertex_positions=pts.astype(np.float32), triangle_indices=tri,
                    albedo_factor=np.array([0, 200, 255, 60], np.uint8)), static=True)
                outline = np.vstack([pts, pts[:1]])
            elif kind == "polyline":
                if pts.shape[0] < 2:
                    raise ValueError(f"gauge {name!r}: a polyline needs at least 2 points")
                outline = pts
            else:
                raise ValueError(f"gauge {name!r}: kind must be 'plane' or 'polyline', not {kind!r}")
            self.stream.log(ent, rr.LineStrips3D([outline.astype(np.float32)], colors=_GAUGE_COLOR,
                                                 radii=rr.Radius.ui_points(2.0), labels=[name], show_labels=True),
                            static=True)

    def log_gauge_crossings(self, crossings: Iterable[Any]) -> None:
        """Gauge crossings, each ``{gauge, body (name or index), t, position (3,), velocity (3,)}`` with
        optional ``step`` and ``kinetic_energy`` [J] (or a ``tdem.gauges.Crossing``): a marker at the
        crossing, a line in the event log and the crossing speed in ``plots/gauges/<gauge>/<body>``."""
        rows = [c if isinstance(c, Mapping) else c.as_dict() for c in crossings]
        if not rows:
            return
        t = np.array([float(c["t"]) for c in rows])
        step = np.array([int(c["step"]) if c.get("step") is not None else int(self._step_at(t[i]))
                         for i, c in enumerate(rows)], dtype=np.int64)
        body = [self._body_index(c["body"]) for c in rows]
        pos = np.array([np.asarray(c["position"], dtype=np.float64).reshape(3) for c in rows])
        vel = np.array([np.asarray(c.get("velocity", (np.nan,) * 3), dtype=np.float64).reshape(3) for c in rows])
        speed = np.linalg.norm(vel, axis=1)
        gauge = [str(c["gauge"]) for c in rows]
        ke = [c.get("kinetic_energy") for c in rows]
        labels = [f"{self._names[b]} @ {g}: {s:.2f} m/s" for b, g, s in zip(body, gauge, speed)]
        idx = self._event_indexes(t, step)
        rec = self.stream
        rec.send_columns("world/gauges/crossings", indexes=idx, columns=rr.Points3D.columns(
            positions=(pos - self.origin).astype(np.float32), colors=self._colors[body], labels=labels,
            radii=np.full(len(rows), 0.1, np.float32)))
        text = [f"{self._names[b]} crossed gauge {g} at t = {ti:.4f} s, ({x:.2f}, {y:.2f}, {z:.2f}) m, "
                f"speed {s:.2f} m/s" + (f", kinetic energy {float(e) / 1e3:.2f} kJ" if e is not None else "")
                for b, g, ti, (x, y, z), s, e in zip(body, gauge, t, pos, speed, ke)]
        rec.send_columns("events/gauges", indexes=idx, columns=rr.TextLog.columns(text=text, level=["INFO"] * len(text)))
        keys = sorted(set(zip(gauge, body)))
        for g, b in keys:
            sel = np.array([gg == g and bb == b for gg, bb in zip(gauge, body)])
            rec.send_columns(f"plots/gauges/{_part(g)}/{_part(self._names[b])}",
                             indexes=self._event_indexes(t[sel], step[sel]),
                             columns=rr.Scalars.columns(scalars=speed[sel]))

    # ------------------------------------------------------------------ comparison layer
    def simulated_positions(self, body: int | str, t: np.ndarray) -> np.ndarray:
        """The recorded (sampled) centre of mass of a posed body at times t, linearly interpolated
        between samples; NaN outside the sampled time span. (n,3) float64, world frame."""
        b = self._body_index(body)
        j = np.flatnonzero(self._posed == b)
        t = np.asarray(t, dtype=np.float64).reshape(-1)
        out = np.full((t.size, 3), np.nan)
        if j.size == 0 or not self._hist_t:
            return out
        ts = np.asarray(self._hist_t)
        ps = np.stack(self._hist_pos)[:, j[0]]  # (n_samples, 3)
        inside = (t >= ts[0] - 1e-12) & (t <= ts[-1] + 1e-12)
        for c in range(3):
            out[inside, c] = np.interp(t[inside], ts, ps[:, c])
        return out

    def log_measured(self, body: int | str, t: np.ndarray, positions: np.ndarray,
                     simulated: np.ndarray | None = None, label: str = "measured") -> np.ndarray:
        """Measured positions of one body at times t (M,) beside the simulated ones: the measured
        points (and whole path), residual vectors simulated -> measured at each measured sample, and the
        error series |measured - simulated| [m]. ``simulated`` (M,3) defaults to the recorded samples
        interpolated at t (so call this after the run's samples). Returns the residuals (M,3), NaN
        where there is no simulated position."""
        b = self._body_index(body)
        name = _part(self._names[b])
        t = np.asarray(t, dtype=np.float64).reshape(-1)
        meas = _as3(positions, "positions")
        if meas.shape[0] != t.size:
            raise ValueError("positions must have one row per time")
        order = np.argsort(t, kind="stable")
        t, meas = t[order], meas[order]
        sim = self.simulated_positions(b, t) if simulated is None else _as3(simulated, "simulated")[order]
        residual = meas - sim
        idx = self._event_indexes(t)
        rec = self.stream
        rec.log(f"world/measured/{name}/path", rr.LineStrips3D(
            [(meas - self.origin).astype(np.float32)], colors=_MEASURED_COLOR, radii=rr.Radius.ui_points(1.0),
            labels=[f"{self._names[b]} {label}"]), static=True)
        rec.send_columns(f"world/measured/{name}", indexes=idx, columns=rr.Points3D.columns(
            positions=(meas - self.origin).astype(np.float32), colors=np.tile(_MEASURED_COLOR, (t.size, 1)),
            radii=np.full(t.size, 0.06, np.float32)))
        ok = np.all(np.isfinite(residual), axis=1)
        if ok.any():
            okidx = self._event_indexes(t[ok])
            rec.send_columns(f"world/residuals/{name}", indexes=okidx, columns=rr.Arrows3D.columns(
                origins=(sim[ok] - self.origin).astype(np.float32), vectors=residual[ok].astype(np.float32),
                colors=np.tile(_RESIDUAL_COLOR, (int(ok.sum()), 1))))
            rec.send_columns(f"plots/error/{name}", indexes=okidx,
                             columns=rr.Scalars.columns(scalars=np.linalg.norm(residual[ok], axis=1)))
        out = np.empty_like(residual)
        out[order] = residual
        return out

    # ------------------------------------------------------------------ output
    def _reset_buffers(self) -> None:
        self._t: list[float] = []
        self._step: list[int] = []
        self._pos: list[np.ndarray] = []
        self._quat: list[np.ndarray] = []
        self._speed: list[np.ndarray] = []
        self._ke_tr: list[np.ndarray] = []
        self._ke_rot: list[np.ndarray] = []
        self._height: list[np.ndarray] = []
        self._particles: list[np.ndarray] = []
        self._trail: list[np.ndarray | None] = []
        self._energy: dict[str, tuple[list[int], list[float]]] = {}
        self._drift: list[tuple[int, float]] = []

    def _indexes(self, rows: np.ndarray | slice = slice(None)) -> list[rr.TimeColumn]:
        t = np.asarray(self._t, dtype=np.float64)[rows]
        step = np.asarray(self._step, dtype=np.int64)[rows]
        return [rr.TimeColumn("sim_time", duration=t), rr.TimeColumn("step", sequence=step)]

    def flush(self) -> None:
        """Send the buffered samples to the file."""
        self._flush_drapery()
        n = len(self._t)
        if n == 0:
            return
        rec = self.stream
        idx = self._indexes()
        P = self._posed
        if P.size:
            pos = np.stack(self._pos)  # (n, P, 3)
            quat = np.stack(self._quat)  # (n, P, 4) xyzw
            speed, height = np.stack(self._speed), np.stack(self._height)
            ke_tr, ke_rot = np.stack(self._ke_tr), np.stack(self._ke_rot)
            for j, b in enumerate(P):
                name = _part(self._names[b])
                rec.send_columns(
                    self._entities[b],
                    indexes=idx,
                    columns=rr.Transform3D.columns(translation=pos[:, j], quaternion=quat[:, j]),
                )
                rec.send_columns(f"plots/speed/{name}", indexes=idx, columns=rr.Scalars.columns(scalars=speed[:, j]))
                for term, vals in (("translational", ke_tr[:, j]), ("rotational", ke_rot[:, j]),
                                   ("total", ke_tr[:, j] + ke_rot[:, j])):
                    rec.send_columns(f"plots/kinetic_energy/{name}/{term}", indexes=idx,
                                     columns=rr.Scalars.columns(scalars=vals))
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
                colors = np.tile(self._trail_colors[P], (rows.size, 1))
                rec.send_columns(
                    "world/trails",
                    indexes=self._indexes(rows),
                    columns=rr.LineStrips3D.columns(strips=segs.astype(np.float32), colors=colors,
                                                    radii=np.full(len(segs), _TRAIL_RADIUS, np.float32)).partition(
                        [P.size] * rows.size
                    ),
                )
        for term, (rows, vals) in self._energy.items():
            if term not in self._energy_styled:
                self._energy_styled.add(term)
                color, width = _ENERGY_STYLE.get(term, (_PALETTE[len(self._energy_styled) % len(_PALETTE)], 1.5))
                rec.log(f"plots/energy/{_part(term)}", rr.SeriesLines(colors=[color], widths=width, names=term),
                        static=True)
            rec.send_columns(
                f"plots/energy/{_part(term)}",
                indexes=self._indexes(np.asarray(rows, dtype=np.int64)),
                columns=rr.Scalars.columns(scalars=np.asarray(vals, dtype=np.float64)),
            )
        if self._drift:
            rows_d = np.array([r for r, _ in self._drift], dtype=np.int64)
            rec.send_columns("plots/energy_drift/drift", indexes=self._indexes(rows_d),
                             columns=rr.Scalars.columns(scalars=np.array([d for _, d in self._drift])))
        self._reset_buffers()

    def close(self) -> None:
        """Send what is buffered, flush and finish the ``.rrd`` file (footer included). Idempotent."""
        if self._closed:
            return
        self.flush()
        self.stream.flush()
        self.stream.disconnect()
        self._closed = True
