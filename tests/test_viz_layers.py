"""The recording's event, drapery, gauge and comparison layers and its blueprint, with synthetic data
read back from the .rrd."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pyarrow as pa
import pytest

from test_viz_recording import _column, _read, tiny_model
from viz.recording import Recording, tension_colors

rr_chunk = pytest.importorskip("rerun.chunk")

DT = 1e-3  # time step of the synthetic samples: 10 steps per 0.01 s sample


def _rows(batches, name):
    """[(sim_time_ns, step, value)] of one column over all chunks, in time order."""
    out = []
    for _, b in batches:
        if name not in b.schema.names:
            continue
        vals = b.column(name).to_pylist()
        if "step" in b.schema.names:  # static rows have no time
            steps = b.column("step").to_pylist()
            ns = b.column("sim_time").cast(pa.int64()).to_pylist()
        else:
            steps = ns = [-1] * len(vals)
        out += list(zip(ns, steps, vals))
    return sorted(out, key=lambda r: (r[0], r[1]))


def _linear_samples(rec, n=6, v=(1.0, 0.0, -2.0)):
    """Both bodies move at constant velocity v from their model positions; one sample per 0.01 s."""
    model = rec.model
    q = np.tile([1.0, 0, 0, 0], (2, 1))
    for k in range(n):
        t = 0.01 * k
        pos = model.body_position + np.asarray(v) * t
        rec.log_sample(t, 10 * k, pos, q, np.tile(v, (2, 1)), np.zeros((2, 3)), {"total": 1.0})


def blueprint_views(path):
    """{display name: (class identifier, space origin)} and the container kinds of the blueprint."""
    reader = rr_chunk.RrdReader(path)
    (bp,) = reader.blueprints()
    views: dict[str, dict] = {}
    kinds = []
    for chunk in reader.stream(store=bp):
        b = chunk.to_record_batch()
        ent = chunk.entity_path
        for name in b.schema.names:
            if name.startswith("ViewBlueprint:"):
                views.setdefault(ent, {})[name.split(":")[1]] = b.column(name).to_pylist()[0][0]
            if name == "ContainerBlueprint:container_kind":
                kinds.append(b.column(name).to_pylist()[0][0])
    return {v["display_name"]: (v["class_identifier"], v["space_origin"]) for v in views.values()}, kinds


def test_impacts_are_events_at_their_start_time(tmp_path):
    path = tmp_path / "impacts.rrd"
    with Recording(path, tiny_model(), dt=DT) as rec:
        rec.log_static()
        _linear_samples(rec, n=3)
        impacts = np.zeros((2, 18))
        impacts[0, :12] = [0, 0.0123, 0.0151, 0.5, 0.2, 1.0, 0, 0, -6, 1.5, 0, 2.0]
        impacts[1, :12] = [1, 0.0170, 0.0190, 2.0, 0.0, 1.5, 3, 0, -4, 0, 0, 0]
        rec.log_impacts(impacts)
        rec.log_impacts(np.zeros((0, 18)))  # nothing ended since the last sample: nothing logged
    ents, _ = _read(path)
    pts = _rows(ents["/world/impacts"], "Points3D:positions")
    assert [(ns, step) for ns, step, _ in pts] == [(12_300_000, 12), (17_000_000, 17)]
    np.testing.assert_allclose([p[2][0] for p in pts], [[0.5, 0.2, 1.0], [2.0, 0.0, 1.5]], atol=1e-6)
    labels = [r[2][0] for r in _rows(ents["/world/impacts"], "Points3D:labels")]
    assert labels == ["ball: 6.00 -> 2.50 m/s", "rock 1: 5.00 -> 0.00 m/s"]
    inc = _rows(ents["/world/impacts/incoming"], "Arrows3D:vectors")
    out = _rows(ents["/world/impacts/outgoing"], "Arrows3D:vectors")
    org = _rows(ents["/world/impacts/incoming"], "Arrows3D:origins")
    np.testing.assert_allclose(inc[0][2][0], [0, 0, -0.6], atol=1e-6)  # 0.1 s of the incoming velocity
    np.testing.assert_allclose(org[0][2][0], [0.5, 0.2, 1.6], atol=1e-6)  # ... ending at the impact point
    np.testing.assert_allclose(out[0][2][0], [0.15, 0, 0.2], atol=1e-6)
    text = [r[2][0] for r in _rows(ents["/events/impacts"], "TextLog:text")]
    assert len(text) == 2 and "ball" in text[0] and "6.00 -> 2.50 m/s" in text[0]
    s_in = _rows(ents["/plots/impacts/rock\\ 1/speed_in"], "Scalars:scalars")
    s_out = _rows(ents["/plots/impacts/ball/speed_out"], "Scalars:scalars")
    assert [r[2][0] for r in s_in] == [pytest.approx(5.0)] and s_in[0][:2] == (17_000_000, 17)
    assert [r[2][0] for r in s_out] == [pytest.approx(2.5)]


def test_slow_impacts_get_no_label_in_the_3d_view(tmp_path):
    """A block rolling out makes many slow impacts: they keep their marker, event line and plot point
    but carry an empty label, so the labels of the real impacts are not buried under them."""
    path = tmp_path / "slow.rrd"
    with Recording(path, tiny_model(), dt=DT, impact_label_speed=2.0) as rec:
        rec.log_static()
        _linear_samples(rec, n=3)
        impacts = np.zeros((2, 18))
        impacts[0, :12] = [0, 0.011, 0.012, 0.5, 0.2, 1.0, 0, 0, -1.9, 0, 0, 1.0]  # 1.9 m/s: no label
        impacts[1, :12] = [0, 0.015, 0.016, 0.6, 0.2, 1.0, 0, 0, -2.1, 0, 0, 1.0]  # 2.1 m/s: labelled
        rec.log_impacts(impacts)
    ents, _ = _read(path)
    labels = [r[2][0] for r in _rows(ents["/world/impacts"], "Points3D:labels")]
    assert labels == ["", "ball: 2.10 -> 1.00 m/s"]
    assert len(_rows(ents["/events/impacts"], "TextLog:text")) == 2
    assert len(_rows(ents["/plots/impacts/ball/speed_in"], "Scalars:scalars")) == 2


def _drapery_grid():
    """A 3 x 2 node grid (x = 0, 1, 2; y = 0, 1) with 7 wires; nodes 0 and 1 are the anchors."""
    nodes = np.array([[x, y, 5.0] for x in (0.0, 1.0, 2.0) for y in (0.0, 1.0)])
    wires = np.array([[0, 1], [2, 3], [4, 5], [0, 2], [2, 4], [1, 3], [3, 5]])
    return nodes, wires


def test_drapery_wires_coloured_by_tension_with_breaks_and_anchor_forces(tmp_path):
    path = tmp_path / "drapery.rrd"
    nodes0, wires = _drapery_grid()
    W = len(wires)
    frames = []
    with Recording(path, tiny_model(), drapery=True, drapery_every=0.02, anchor_arrow_scale=1e-3) as rec:
        rec.log_static()
        rec.log_drapery_static([0, 1], nodes0)
        for k in range(5):  # t = 0, 0.01, ..., 0.04; wire 4 breaks at t = 0.03
            t = 0.01 * k
            nodes = nodes0 + np.array([0.0, 0.0, -0.1 * k])
            ratio = np.linspace(0.0, 1.2, W) * (k + 1) / 5
            broken = np.zeros(W, bool)
            broken[4] = k >= 3
            forces = np.array([[0.0, 0.0, 100.0 * k], [10.0 * k, 0.0, 0.0]])
            rec.log_drapery(t, 10 * k, nodes, wires, ratio, broken, forces)
            frames.append((t, nodes, ratio, broken, forces))
    ents, _ = _read(path)
    for e in ("/world/drapery/wires", "/world/drapery/broken", "/world/drapery/anchors",
              "/world/drapery/anchor_forces", "/plots/drapery/max_tension_ratio", "/plots/drapery/broken_wires",
              "/plots/anchor_forces/max", "/plots/anchor_forces/anchors", "/events/drapery"):
        assert e in ents, e
    # geometry: frames at t = 0, 0.02 (drapery_every) and 0.03 (a wire broke; t = 0.04 is only 0.01
    # after that frame): one batch of all intact wires per frame
    strips = _rows(ents["/world/drapery/wires"], "LineStrips3D:strips")
    colors = _rows(ents["/world/drapery/wires"], "LineStrips3D:colors")
    assert [r[1] for r in strips] == [0, 20, 30]
    for (ns, step, segs), (_, _, cols) in zip(strips, colors):
        t, nodes, ratio, broken, _ = frames[step // 10]
        intact = np.flatnonzero(~broken)
        assert len(segs) == intact.size
        np.testing.assert_allclose(np.array(segs), nodes[wires[intact]], atol=1e-6)
        rgba = [int.from_bytes(bytes(c), "big") for c in tension_colors(ratio[intact])]
        assert [int(c) for c in cols] == rgba
    brk = _rows(ents["/world/drapery/broken"], "LineStrips3D:strips")
    assert [len(r[2]) for r in brk] == [0, 0, 1]
    np.testing.assert_allclose(np.array(brk[2][2][0]), frames[3][1][wires[4]], atol=1e-6)
    # the tension colour ramp runs from blue (slack) to red (rupture), clipped beyond
    c = tension_colors([0.0, 0.5, 1.0, 2.0])
    assert c[0, 2] > c[0, 0] and c[2, 0] > c[2, 2] and np.array_equal(c[2], c[3])
    # anchors and their force arrows (1 mm per N)
    anchors = _rows(ents["/world/drapery/anchors"], "Points3D:positions")
    np.testing.assert_allclose(anchors[0][2], nodes0[:2], atol=1e-6)
    arrows = _rows(ents["/world/drapery/anchor_forces"], "Arrows3D:vectors")
    np.testing.assert_allclose(arrows[1][2], frames[2][4] * 1e-3, atol=1e-6)
    origins = _rows(ents["/world/drapery/anchor_forces"], "Arrows3D:origins")
    np.testing.assert_allclose(origins[1][2], frames[2][1][:2], atol=1e-6)
    # plots get every call: the largest ratio of the intact wires, the number broken, anchor forces
    mx = _rows(ents["/plots/drapery/max_tension_ratio"], "Scalars:scalars")
    assert [r[1] for r in mx] == [0, 10, 20, 30, 40]
    for (_, step, v), (t, _, ratio, broken, forces) in zip(mx, frames):
        assert v[0] == pytest.approx(ratio[~broken].max())
    assert [r[2][0] for r in _rows(ents["/plots/drapery/broken_wires"], "Scalars:scalars")] == [0, 0, 0, 1, 1]
    fa = _rows(ents["/plots/anchor_forces/anchors"], "Scalars:scalars")
    np.testing.assert_allclose(fa[4][2], [400.0, 40.0])
    fmax = _rows(ents["/plots/anchor_forces/max"], "Scalars:scalars")
    assert [r[2][0] for r in fmax] == [0.0, 100.0, 200.0, 300.0, 400.0]
    # the rupture is an event at the time it was seen
    ev = _rows(ents["/events/drapery"], "TextLog:text")
    assert len(ev) == 1 and ev[0][1] == 30 and "1 wire(s) broke" in ev[0][2][0] and "4 (2-4)" in ev[0][2][0]


def test_big_meshes_get_fewer_geometry_frames(tmp_path):
    """The drapery geometry keeps to its size budget: 7 wires at 28 bytes each and a budget of
    7 * 28 bytes per 0.03 s put the frames 0.03 s apart (drapery_every is 0.01); plots get every call."""
    nodes, wires = _drapery_grid()
    path = tmp_path / "budget.rrd"
    budget = 7 * 28 / 0.03 / 1e6  # MB per simulated second
    with Recording(path, tiny_model(), drapery=True, drapery_every=0.01, drapery_mb_per_s=budget) as rec:
        assert rec.drapery_interval(7) == pytest.approx(0.03) and rec.drapery_interval(1) == 0.01
        rec.log_drapery_static([0, 1], nodes)
        for k in range(10):
            rec.log_drapery(0.01 * k, 10 * k, nodes, wires, np.full(7, 0.5))
    ents, _ = _read(path)
    assert [r[1] for r in _rows(ents["/world/drapery/wires"], "LineStrips3D:strips")] == [0, 30, 60, 90]
    assert len(_rows(ents["/plots/drapery/max_tension_ratio"], "Scalars:scalars")) == 10


def test_drapery_input_errors(tmp_path):
    nodes, wires = _drapery_grid()
    with Recording(tmp_path / "x.rrd", tiny_model(), blueprint=False) as rec:
        with pytest.raises(ValueError, match="one entry per wire"):
            rec.log_drapery(0.0, 0, nodes, wires, np.zeros(3), np.zeros(7, bool))
        with pytest.raises(ValueError, match="one row per anchor"):
            rec.log_drapery(0.0, 0, nodes, wires, np.zeros(7), np.zeros(7, bool), np.zeros((2, 3)))
        rec.log_drapery(0.0, 0, nodes, wires, None)  # tension not known yet: grey wires, no maximum
    ents, _ = _read(tmp_path / "x.rrd")
    cols = _rows(ents["/world/drapery/wires"], "LineStrips3D:colors")[0][2]
    assert len(set(cols)) == 1


def test_gauges_and_crossings(tmp_path):
    path = tmp_path / "gauges.rrd"
    model = tiny_model()  # slope bounds: x, y in [-2, 2], z = 0
    plane = SimpleNamespace(name="toe", kind="plane", point=np.array([1.0, 0, 0]), normal=np.array([1.0, 0, 0]))
    curtain = SimpleNamespace(name="barrier", kind="polyline", points=np.array([[-1.0, 1.0], [1.0, 1.0]]))
    with Recording(path, model, gauges=True, dt=DT) as rec:
        rec.log_static()
        _linear_samples(rec, n=3)
        rec.log_gauges([
            {"name": "portal", "kind": "plane", "points": [[0, -1, 0], [0, 1, 0], [0, 1, 2], [0, -1, 2]]},
            {"name": "ditch", "kind": "polyline", "points": [[-2, 1.5, 0], [2, 1.5, 0]]},
            plane, curtain,
        ])
        rec.log_gauge_crossings([
            {"gauge": "portal", "body": "rock 1", "t": 0.0155, "position": [0, 0, 1.2], "velocity": [3, 0, -4],
             "kinetic_energy": 500.0},
            SimpleNamespace(as_dict=lambda: {"gauge": "toe", "body": 0, "t": 0.018, "position": [1, 0, 0.3],
                                             "velocity": [1, 0, 0]}),
        ])
        with pytest.raises(ValueError, match="kind must be"):
            rec.log_gauges([{"name": "x", "kind": "circle", "points": [[0, 0, 0]] * 3}])
    ents, _ = _read(path)
    for e in ("/world/gauges/portal", "/world/gauges/portal/surface", "/world/gauges/ditch", "/world/gauges/toe",
              "/world/gauges/barrier", "/world/gauges/barrier/surface", "/world/gauges/crossings",
              "/events/gauges", "/plots/gauges/portal/rock\\ 1", "/plots/gauges/toe/ball"):
        assert e in ents, e
    portal = np.array(_rows(ents["/world/gauges/portal"], "LineStrips3D:strips")[0][2][0])
    assert portal.shape == (5, 3) and np.allclose(portal[0], portal[-1])  # a closed outline
    ditch = np.array(_rows(ents["/world/gauges/ditch"], "LineStrips3D:strips")[0][2][0])
    np.testing.assert_allclose(ditch, [[-2, 1.5, 0], [2, 1.5, 0]])
    # a tdem Gauge plane becomes its polygon inside the slope's (padded) bounds
    toe = np.array(_rows(ents["/world/gauges/toe/surface"], "Mesh3D:vertex_positions")[0][2])
    assert toe.shape[0] == 4 and np.allclose(toe[:, 0], 1.0, atol=1e-6)
    assert toe[:, 1].min() < -2 and toe[:, 1].max() > 2 and toe[:, 2].min() < 0 < toe[:, 2].max()
    curtain_v = np.array(_rows(ents["/world/gauges/barrier/surface"], "Mesh3D:vertex_positions")[0][2])
    assert curtain_v.shape == (4, 3) and np.allclose(curtain_v[:, 1], 1.0)
    cross = _rows(ents["/world/gauges/crossings"], "Points3D:positions")
    assert [(r[0], r[1]) for r in cross] == [(15_500_000, 16), (18_000_000, 18)]
    np.testing.assert_allclose(cross[0][2][0], [0, 0, 1.2], atol=1e-6)
    text = [r[2][0] for r in _rows(ents["/events/gauges"], "TextLog:text")]
    assert "rock 1 crossed gauge portal" in text[0] and "5.00 m/s" in text[0] and "0.50 kJ" in text[0]
    assert _rows(ents["/plots/gauges/portal/rock\\ 1"], "Scalars:scalars")[0][2][0] == pytest.approx(5.0)


def test_measured_beside_model_with_residuals_and_error(tmp_path):
    path = tmp_path / "compare.rrd"
    v = np.array([1.0, 0.0, -2.0])
    offset = np.array([0.03, -0.04, 0.0])  # |offset| = 5 cm
    with Recording(path, tiny_model(), comparison=True, dt=DT) as rec:
        rec.log_static()
        _linear_samples(rec, n=6, v=v)  # samples at 0 ... 0.05 s
        t = np.array([0.025, 0.005, 0.0375, 0.2])  # unsorted; the last is past the run
        truth = rec.model.body_position[1] + v * t[:, None]
        res = rec.log_measured("rock 1", t, truth + offset)
        sim = rec.simulated_positions(1, [0.0125])
    np.testing.assert_allclose(sim[0], rec.model.body_position[1] + v * 0.0125, atol=1e-12)
    np.testing.assert_allclose(res[:3], np.tile(offset, (3, 1)), atol=1e-12)  # linear motion: exact
    assert np.all(np.isnan(res[3]))
    ents, _ = _read(path)
    for e in ("/world/measured/rock\\ 1", "/world/measured/rock\\ 1/path", "/world/residuals/rock\\ 1",
              "/plots/error/rock\\ 1"):
        assert e in ents, e
    meas = _rows(ents["/world/measured/rock\\ 1"], "Points3D:positions")
    assert [r[1] for r in meas] == [5, 25, 38, 200]  # steps from dt, in time order
    arrows = _rows(ents["/world/residuals/rock\\ 1"], "Arrows3D:vectors")
    origins = _rows(ents["/world/residuals/rock\\ 1"], "Arrows3D:origins")
    assert len(arrows) == 3  # none where there is no simulated position
    for (ns, step, vec), (_, _, org) in zip(arrows, origins):
        tt = ns * 1e-9
        np.testing.assert_allclose(vec[0], offset, atol=1e-6)
        np.testing.assert_allclose(org[0], rec.model.body_position[1] + v * tt, atol=1e-5)
    err = _rows(ents["/plots/error/rock\\ 1"], "Scalars:scalars")
    assert [r[2][0] for r in err] == [pytest.approx(0.05)] * 3
    path_pts = np.array(_rows(ents["/world/measured/rock\\ 1/path"], "LineStrips3D:strips")[0][2][0])
    assert path_pts.shape == (4, 3)
    with pytest.raises(ValueError, match="no body named"):
        Recording(tmp_path / "y.rrd", tiny_model(), blueprint=False).log_measured("nope", [0.0], [[0, 0, 0]])


def test_blueprint_opens_on_the_3d_view_beside_the_plots(tmp_path):
    plain, full = tmp_path / "plain.rrd", tmp_path / "full.rrd"
    for path, flags in ((plain, {}), (full, dict(drapery=True, gauges=True, comparison=True))):
        with Recording(path, tiny_model(), **flags) as rec:
            rec.log_static()
    views, kinds = blueprint_views(plain)
    assert views["world"] == ("3D", "/world")
    assert views["events"] == ("TextLog", "/events")
    for name, origin in (("energy balance [J]", "/plots/energy"), ("energy drift [J]", "/plots/energy_drift"),
                         ("speed [m/s]", "/plots/speed"), ("kinetic energy [J]", "/plots/kinetic_energy"),
                         ("height [m]", "/plots/height"), ("impacts [m/s]", "/plots/impacts")):
        assert views[name] == ("TimeSeries", origin)
    assert not any("anchor" in v or "error" in v for v in views)
    assert sorted(set(kinds)) == [1, 2, 3]  # tabs, horizontal (3-D | plots), vertical (plots / events)
    views, _ = blueprint_views(full)
    assert views["anchor forces [N]"] == ("TimeSeries", "/plots/anchor_forces")
    assert views["wire tension / rupture [-]"] == ("TimeSeries", "/plots/drapery")
    assert views["gauge crossings [m/s]"] == ("TimeSeries", "/plots/gauges")
    assert views["error |measured - model| [m]"] == ("TimeSeries", "/plots/error")


def blueprint_parts(path):
    """{entity path: {component column: first value}} of the blueprint store, and a nested
    (kind, [children]) layout tree whose leaves are view display names."""
    reader = rr_chunk.RrdReader(path)
    (bp,) = reader.blueprints()
    parts: dict[str, dict] = {}
    for chunk in reader.stream(store=bp):
        b = chunk.to_record_batch()
        for name in b.schema.names:
            value = b.column(name).to_pylist()[0]
            if ":" in name and value is not None:
                parts.setdefault(chunk.entity_path, {})[name] = value

    def tree(ent):
        p = parts[ent]
        if "ViewBlueprint:display_name" in p:
            return p["ViewBlueprint:display_name"][0]
        kind = {1: "tabs", 2: "horizontal", 3: "vertical"}[p["ContainerBlueprint:container_kind"][0]]
        return kind, [tree("/" + c) for c in p["ContainerBlueprint:contents"]]

    roots = [e for e, p in parts.items() if "ContainerBlueprint:contents" in p
             and not any(e[1:] in q.get("ContainerBlueprint:contents", []) for q in parts.values())]
    assert len(roots) == 1
    return parts, tree(roots[0])


def test_blueprint_panels_time_and_camera(tmp_path):
    """The layout the viewer opens on: the 3-D view beside two tab groups (per-block plots, then
    whole-run plots, the drapery's first when there is one) over the event log; the time panel on
    sim_time at real-time speed; the side panels collapsed; the camera on the scene's centre."""
    model = tiny_model()
    far = np.array([500_000.0, 6_000_000.0, 300.0])
    plain, drapery, shifted = tmp_path / "plain.rrd", tmp_path / "drapery.rrd", tmp_path / "shifted.rrd"
    for path, flags in ((plain, {}), (drapery, dict(drapery=True, comparison=True)), (shifted, {})):
        if path == shifted:
            model = tiny_model()
            model.body_position = model.body_position + far
            model.vertices = model.vertices + far
            flags = dict(origin=far)
        with Recording(path, model, **flags) as rec:
            rec.log_static()
    parts, layout = blueprint_parts(plain)
    assert layout == ("horizontal", [
        "world",
        ("vertical", [("tabs", ["speed [m/s]", "height [m]", "kinetic energy [J]", "impacts [m/s]"]),
                      ("tabs", ["energy balance [J]", "energy drift [J]"]),
                      "events"])])
    collapsed = 2  # rerun.blueprint.components.PanelState: 1 hidden, 2 collapsed, 3 expanded
    assert parts["/time_panel"]["TimePanelBlueprint:timeline"] == ["sim_time"]
    assert parts["/time_panel"]["TimePanelBlueprint:playback_speed"] == [1.0]
    assert parts["/time_panel"]["TimePanelBlueprint:state"] == [collapsed]
    assert parts["/blueprint_panel"]["PanelBlueprint:state"] == [collapsed]
    assert parts["/selection_panel"]["PanelBlueprint:state"] == [collapsed]
    parts, layout = blueprint_parts(drapery)
    whole_run = layout[1][1][1][1]
    assert whole_run == ("tabs", ["error |measured - model| [m]", "wire tension / rupture [-]",
                                  "anchor forces [N]", "broken wires", "energy balance [J]", "energy drift [J]"])
    # the tension ratio alone (not the count of broken wires) on a fixed 0..1.05 axis
    (tension,) = [e for e, p in parts.items() if p.get("ViewBlueprint:display_name") == ["wire tension / rupture [-]"]]
    assert parts[tension + "/ViewContents"]["ViewContents:query"] == ["$origin/max_tension_ratio"]
    assert parts[tension + "/ScalarAxis"]["ScalarAxis:range"] == [[0.0, 1.05]]
    # camera: aimed at the centre of the slope and the bodies, from outside them, downslope (+x),
    # on the -y flank and above; in the logged frame (relative to ``origin``) when it is shifted
    pts = np.vstack([tiny_model().vertices, tiny_model().body_position])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    for path in (plain, shifted):
        parts, _ = blueprint_parts(path)
        (eye,) = [p for e, p in parts.items() if e.endswith("/EyeControls3D")]
        target = np.array(eye["EyeControls3D:look_target"][0])
        position = np.array(eye["EyeControls3D:position"][0])
        np.testing.assert_allclose(target, 0.5 * (lo + hi), atol=1e-3)
        offset = position - target
        assert np.linalg.norm(offset) > 0.5 * np.linalg.norm(hi - lo)
        assert offset[0] > 0 and offset[1] < 0 and offset[2] > 0
        assert eye["EyeControls3D:eye_up"][0] == pytest.approx([0.0, 0.0, 1.0])


def test_plot_colours_follow_the_bodies_and_energy_terms_differ(tmp_path):
    path = tmp_path / "styles.rrd"
    with Recording(path, tiny_model(), dt=DT) as rec:
        rec.log_static()
        model = rec.model
        q = np.tile([1.0, 0, 0, 0], (2, 1))
        energy = {"kinetic": 1.0, "potential": 2.0, "elastic": 0.0, "friction_work": 0.1,
                  "damping_work": 0.2, "total": 3.3, "mystery_term": 0.0}
        rec.log_sample(0.0, 0, model.body_position, q, np.zeros((2, 3)), np.zeros((2, 3)), energy)
    ents, _ = _read(path)
    sphere_color = {body: _rows(ents[f"/world/bodies/{body}/spheres"], "Points3D:colors")[0][2][0]
                    for body in ("ball", "rock\\ 1")}
    assert sphere_color["ball"] != sphere_color["rock\\ 1"]
    for body, color in sphere_color.items():
        for plot in ("speed", "height"):
            (row,) = _rows(ents[f"/plots/{plot}/{body}"], "SeriesLines:colors")
            assert row[2] == [color]
        (total,) = _rows(ents[f"/plots/kinetic_energy/{body}/total"], "SeriesLines:colors")
        assert total[2] == [color]
    colors = {term: _rows(ents[f"/plots/energy/{term}"], "SeriesLines:colors")[0][2][0] for term in energy}
    assert len(set(colors.values())) == len(energy)  # one colour per term, unknown terms included
    (width,) = _rows(ents["/plots/energy/total"], "SeriesLines:widths")
    assert width[2][0] == max(_rows(ents[f"/plots/energy/{t}"], "SeriesLines:widths")[0][2][0] for t in energy)
    # the world is z-up (gravity along -z): the 3-D view orbits about z
    assert "ViewCoordinates:xyz" in ents["/world"][0][1].schema.names


def test_recording_observer_draws_wire_nodes_as_drapery(tmp_path):
    """The application layer's observer: wire-node bodies become the drapery (not posed bodies), the
    tension ratio is tension / the force at the curve's last point, the impacts become events."""
    from viz.observer import RecordingObserver
    from tdem.model import Model
    from tdem.simulation import Sample

    base = tiny_model()
    nodes, wires = _drapery_grid()
    B0, N = base.body_count, len(nodes)
    model = Model(
        group_names=base.group_names + ["drapery"], group_local_damping=[0.0, 0.0, 0.0, 0.2],
        contact_laws=base.contact_laws, body_names=base.body_names + [f"n{i}" for i in range(N)],
        body_mass=np.r_[base.body_mass, np.full(N, 0.1)],
        body_principal_inertia=np.r_[base.body_principal_inertia, np.full((N, 3), 1e-5)],
        body_position=np.r_[base.body_position, nodes], body_orientation=np.tile([1.0, 0, 0, 0], (B0 + N, 1)),
        body_velocity=np.zeros((B0 + N, 3)), body_angular_velocity=np.zeros((B0 + N, 3)),
        body_group=np.r_[base.body_group, np.full(N, 3)], body_fixed=np.r_[[0, 0], [1, 1], np.zeros(N - 2)],
        body_sphere_start=np.r_[base.body_sphere_start, 3 + np.arange(N)], body_sphere_count=np.r_[[1, 2], np.ones(N)],
        sphere_body=np.r_[base.sphere_body, B0 + np.arange(N)], sphere_offset=np.r_[base.sphere_offset, np.zeros((N, 3))],
        sphere_radius=np.r_[base.sphere_radius, np.full(N, 0.01)], vertices=base.vertices, facets=base.facets,
        facet_group=base.facet_group, wire_nodes=wires + B0, wire_rest_length=np.ones(len(wires)),
        wire_curve=np.r_[np.zeros(4), np.ones(3)].astype(int),
        curve_strain=[[0.01, 0.05], [0.02, 0.02]], curve_force=[[1000.0, 2000.0], [500.0, 500.0]],
        curve_points=[2, 1],
    )
    path = tmp_path / "recording.rrd"
    obs = RecordingObserver(path, model)
    q = model.body_orientation
    tension = np.array([0, 500, 1000, 2000, 0, 250, 500.0])
    for k in range(2):
        impacts = np.zeros((2 * (1 - k), 18))
        if k == 0:  # the block's impact, and a mesh node touching the slope (not an impact to show)
            impacts[0, :12] = [1, 0.001, 0.004, 1, 0, 2, 0, 0, -3, 0, 0, 1]
            impacts[1, :12] = [B0 + 3, 0.002, 0.003, 1, 1, 5, 0, 0, -1, 0, 0, 0]
        obs.on_sample(Sample(0.01 * k, 10 * k, model.body_position, q, model.body_velocity,
                             model.body_angular_velocity, {"total": 0.0}, 0, impacts))
    s = Sample(0.05, 50, model.body_position, q, model.body_velocity, model.body_angular_velocity, {"total": 0.0}, 0)
    s.wires = {"tension": tension, "broken": np.array([0, 0, 0, 0, 1, 0, 0], bool),
               "anchor_forces": np.array([[0, 0, 10.0], [0, 0, 20.0]])}
    obs.on_sample(s)
    obs.close()
    ents, _ = _read(path)
    assert "/world/bodies/ball" in ents and "/world/bodies/rock\\ 1" in ents
    assert not any(e.startswith("/world/bodies/n") for e in ents) and "/world/particles" not in ents
    anchors = _rows(ents["/world/drapery/anchors"], "Points3D:positions")[0][2]
    np.testing.assert_allclose(anchors, nodes[:2], atol=1e-6)
    mx = _rows(ents["/plots/drapery/max_tension_ratio"], "Scalars:scalars")
    assert np.isnan(mx[0][2][0]) and mx[-1][1] == 50 and mx[-1][2][0] == pytest.approx(1.0)
    last = _rows(ents["/world/drapery/wires"], "LineStrips3D:colors")[-1]
    ratio = tension / np.array([2000.0] * 4 + [500.0] * 3)
    expected = [int.from_bytes(bytes(c), "big") for c in tension_colors(np.delete(ratio, 4))]
    assert last[1] == 50 and [int(c) for c in last[2]] == expected
    assert len(_rows(ents["/world/impacts"], "Points3D:positions")) == 1
    assert len(_rows(ents["/events/drapery"], "TextLog:text")) == 1
    assert path.is_file() and not path.with_name("recording.rrd.part").exists()
