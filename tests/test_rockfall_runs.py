"""Rockfall runs end to end: a mesh-file slope against the same slope generated, gauge crossings
against the trajectory and against free flight, Monte Carlo bodies in one world, stop conditions,
events.csv. Worlds are shared in module-scoped fixtures (each costs a Taichi compile)."""

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from tdem.app.cli import run_scenario
from tdem.app.events import EVENT_COLUMNS
from tdem.gauges import Gauge, GaugeMonitor
from tdem.simulation import Sample

ROOT = Path(__file__).resolve().parents[1]
SCEN = ROOT / "scenarios"
MESH = SCEN / "rockfall" / "data" / "highwall_24m.obj"
G = 9.81


def trajectory(out):
    with open(out / "trajectory.csv") as fh:
        rows = list(csv.DictReader(fh))
    names = list(dict.fromkeys(r["body"] for r in rows))
    data = {n: np.array([[float(r[c]) for c in ("t", "x", "y", "z", "vx", "vy", "vz")]
                         for r in rows if r["body"] == n]) for n in names}
    return data


def events(out):
    with open(out / "events.csv") as fh:
        reader = csv.DictReader(fh)
        assert reader.fieldnames == EVENT_COLUMNS
        return list(reader)


# --- numpy: interpolation between samples -----------------------------------------------------

def _flight_samples(times, p0, v0, w=(0.0, 0.0, 0.0)):
    out = []
    g = np.array([0.0, 0.0, -G])
    for t in times:
        p = np.asarray(p0) + np.asarray(v0) * t + 0.5 * g * t * t
        v = np.asarray(v0) + g * t
        out.append(Sample(float(t), 0, p[None], np.array([[1.0, 0, 0, 0]]), v[None],
                          np.array([w]), {}, 0))
    return out


def test_gauge_crossing_is_interpolated_on_the_flight_path():
    """Samples 0.1 s apart on a parabola: crossing time, point, speed and energy exact (1e-9)."""
    gauges = [Gauge("wall", "plane", point=[3.0, 0, 0], normal=[1, 0, 0]),
              Gauge("floor", "plane", point=[0, 0, 2.0], normal=[0, 0, 1]),
              Gauge("fence", "polyline", points=[[2.0, -1.0], [2.0, 1.0], [2.5, 5.0]])]
    mon = GaugeMonitor(gauges, np.array([10.0]), np.array([[0.4, 0.4, 0.4]]), [0])
    v0 = np.array([4.0, 0.5, 3.0])
    p0 = np.array([0.0, 0.0, 5.0])
    for s in _flight_samples(np.arange(0, 1.51, 0.1), p0, v0, w=(0, 2.0, 0)):
        mon.on_sample(s)
    by = {c.gauge: c for c in mon.crossings}
    assert sorted(by) == ["fence", "floor", "wall"] and len(mon.crossings) == 3
    for name, t_exact in (("wall", 3.0 / 4.0), ("fence", 2.0 / 4.0),
                          ("floor", (3.0 + math.sqrt(9.0 + 2 * G * 3.0)) / G)):
        c = by[name]
        v = v0 + np.array([0, 0, -G]) * t_exact
        assert c.t == pytest.approx(t_exact, abs=1e-9), name
        assert np.allclose(c.position, p0 + v0 * t_exact + [0, 0, -0.5 * G * t_exact ** 2], atol=1e-9)
        assert c.speed == pytest.approx(np.linalg.norm(v), abs=1e-9)
        assert c.angular_speed == pytest.approx(2.0)
        assert c.kinetic_energy == pytest.approx(0.5 * 10 * v @ v + 0.5 * 0.4 * 4.0, rel=1e-9)
    assert by["floor"].direction == -1 and by["wall"].direction == 1
    # a fence segment missed in plan is not crossed; a path out of the polyline's span neither
    mon2 = GaugeMonitor([Gauge("short", "polyline", points=[[2.0, 1.0], [2.0, 3.0]])],
                        np.array([10.0]), np.ones((1, 3)), [0])
    for s in _flight_samples(np.arange(0, 1.01, 0.1), p0, v0):
        mon2.on_sample(s)
    assert mon2.crossings == []


# --- a mesh-file slope and the same slope generated -------------------------------------------

GAUGES = ("gauges=[{name: g06, plane: {point: [0.6, 0, 0], normal: [1, 0, 0]}}, "
          "{name: toe, polyline: [[2.0, -10], [2.0, 10]]}]")


@pytest.fixture(scope="module")
def highwall_runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("hw")
    common = ["duration=3.0", GAUGES]
    gen = run_scenario(SCEN / "highwall_rockfall.yaml", base / "gen", common, recording=False,
                       quiet=True)
    mesh = run_scenario(SCEN / "highwall_rockfall.yaml", base / "mesh",
                        common + [f"slope={{mesh: {MESH}}}"], recording=False, quiet=True)
    return gen, mesh


def test_mesh_file_slope_gives_the_generated_slopes_trajectory(highwall_runs):
    gen, mesh = highwall_runs
    assert gen.exit_code == 0 and mesh.exit_code == 0
    assert mesh.summary["parameters"]["derived"]["slope"]["facet_count"] == 540
    a, b = trajectory(gen.out_dir)["b1"], trajectory(mesh.out_dir)["b1"]
    assert a.shape == b.shape and abs(a[-1, 0] - 3.0) < 0.02
    diff = np.abs(a[:, 1:4] - b[:, 1:4]).max()
    print(f"mesh vs generated: max position difference {diff:.3g} m over {a.shape[0]} samples")
    # same vertices, triangles in another order: identical up to summation order
    assert diff < 1e-6, diff
    assert a[-1, 3] < 13.0  # it did fall past the bench: the comparison covers impacts
    assert mesh.summary["blocks"]["b1"]["impacts"] >= 2
    assert gen.summary["blocks"]["b1"]["impacts"] == mesh.summary["blocks"]["b1"]["impacts"]


def test_gauge_crossings_match_the_trajectory(highwall_runs):
    gen, _ = highwall_runs
    b = gen.summary["blocks"]["b1"]
    cross = {c["gauge"]: c for c in b["gauge_crossings"]}
    assert set(cross) == {"g06", "toe"}
    # in free flight from (0.3, 0, 24.5) at 1 m/s: x = 0.6 at t = 0.3 s exactly
    c = cross["g06"]
    t = 0.3
    assert c["t"] == pytest.approx(t, abs=1e-9)
    # against the sampled trajectory: its free-flight samples (t < 0.5 s, before the first
    # impact) lie on a parabola; the crossing lies on it too, with its velocity (to the 9
    # significant digits trajectory.csv keeps)
    traj = trajectory(gen.out_dir)["b1"]
    flight = traj[traj[:, 0] < 0.5]
    z_fit = np.polyfit(flight[:, 0], flight[:, 3], 2)
    vz_fit = np.polyfit(flight[:, 0], flight[:, 6], 1)
    assert z_fit[0] == pytest.approx(-G / 2, rel=1e-6)
    assert c["position"] == pytest.approx([0.6, 0.0, np.polyval(z_fit, t)], abs=1e-6)
    speed = math.hypot(1.0, np.polyval(vz_fit, t))
    assert c["speed"] == pytest.approx(speed, abs=1e-6)
    mass = gen.summary["parameters"]["derived"]["blocks"]["b1"]["mass"]
    assert c["kinetic_energy"] == pytest.approx(0.5 * mass * speed ** 2, rel=1e-6)
    # and against the closed form, within the integrator's own error (g dt t)
    dt = gen.summary["dt"]
    assert c["position"][2] == pytest.approx(24.5 - 0.5 * G * t * t, abs=G * dt * t)
    assert c["speed"] == pytest.approx(math.hypot(1.0, G * t), abs=G * dt)
    face_z = 24.0 - 0.6 * math.tan(math.radians(72))
    assert c["passing_height"] == pytest.approx(c["position"][2] - face_z, abs=1e-9)
    # the toe crossing lies between the two samples that bracket it in trajectory.csv
    c = cross["toe"]
    k = int(np.searchsorted(traj[:, 0], c["t"]))
    before, after = traj[k - 1], traj[k]
    assert before[1] < 2.0 <= after[1]
    assert c["position"][0] == pytest.approx(2.0, abs=1e-9)
    lo, hi = sorted((before[3], after[3]))
    assert lo - 0.05 <= c["position"][2] <= hi + 0.05
    sp = np.linalg.norm([before[4:7], after[4:7]], axis=1)
    assert min(sp) - 0.5 <= c["speed"] <= max(sp) + 0.5
    # and events.csv carries the same crossings and the impacts
    ev = events(gen.out_dir)
    rows = [e for e in ev if e["type"] == "gauge"]
    assert [(e["name"], float(e["t"])) for e in rows] == \
        [(g["gauge"], pytest.approx(g["t"], rel=1e-8)) for g in b["gauge_crossings"]]
    impacts = [e for e in ev if e["type"] == "impact"]
    assert len(impacts) == b["impacts"] and all(float(e["t_end"]) > float(e["t"]) for e in impacts)
    assert [float(e["t"]) for e in ev] == sorted(float(e["t"]) for e in ev)
    g = gen.summary["gauges"]["toe"]
    assert g["bodies_crossed"] == 1 and g["max_kinetic_energy"] == pytest.approx(
        cross["toe"]["kinetic_energy"])


# --- Monte Carlo in one world ----------------------------------------------------------------

@pytest.fixture(scope="module")
def monte_carlo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("mc")
    return run_scenario(SCEN / "rockfall" / "raster_gully_monte_carlo.yaml", out,
                        ["duration=2.0"], recording=False, quiet=True)


def test_monte_carlo_bodies_share_one_world(monte_carlo_run):
    r = monte_carlo_run
    assert r.exit_code == 0
    traj = trajectory(r.out_dir)
    names = [f"s.{k:02d}" for k in range(12)]
    assert list(traj) == names
    assert len({v.shape[0] for v in traj.values()}) == 1
    blocks = r.summary["blocks"]
    assert [blocks[n]["index"] for n in names] == list(range(12))
    assert all(blocks[n]["block"] == "s" for n in names)
    # every body moved downslope and hit the slope
    assert all(traj[n][-1, 1] > traj[n][0, 1] + 1.0 for n in names)
    assert sum(blocks[n]["impacts"] for n in names) >= 12
    ev = events(r.out_dir)
    assert {e["body"] for e in ev if e["type"] == "impact"} == set(names)


# --- stop conditions -------------------------------------------------------------------------

STOP = """\
scenario: stop-test
duration: 10.0
timestep: {safety: 0.2}
materials:
  rock: {density: 2650}
contacts:
  block-slope: {kn: 1.0e6, friction_deg: 35, damping: {restitution: 0.1}}
slope:
  generate: {kind: incline, angle_deg: 0, length: 4, width: 4, facet_size: 2}
blocks:
  - name: b
    shape: {kind: sphere, radius: 0.1}
    material: rock
    tests:
      - {name: A, position: [0, 0, 0.4]}
      - {name: B, position: [0, 0, 0.4]}
      - {name: C, position: [0, 1, 0.4], velocity: [3, 0, 0]}
gauges:
  - {name: edge, polyline: [[1.5, -2], [1.5, 2]]}
stop: {when: [at_rest, left_domain], rest_time: 0.1, domain_margin: 0.5}
output: {every: 0.01}
"""


@pytest.fixture(scope="module")
def stop_run(tmp_path_factory):
    base = tmp_path_factory.mktemp("stop")
    (base / "stop.yaml").write_text(STOP)
    return run_scenario(base / "stop.yaml", base / "out", recording=False, quiet=True)


def test_run_stops_when_every_block_rests_or_left(stop_run):
    s = stop_run.summary
    assert stop_run.exit_code == 0 and s["stop"]["stopped_early"] is True
    assert 0.5 < s["simulated_time"] < 3.0
    a, c = s["blocks"]["b.A"], s["blocks"]["b.C"]
    assert a["state"] == "at_rest" and c["state"] == "left_domain"
    assert a["rest_position"] == pytest.approx(a["final_position"], abs=2e-3)
    assert a["rest_position"][2] == pytest.approx(0.1, abs=0.01)
    assert c["left_domain_time"] <= s["simulated_time"] + 1e-9
    # C left the 4 m floor grown by 0.5 m: beyond x = 2.5 m or below z = -0.5 m
    assert c["final_position"][0] > 2.5 or c["final_position"][2] < -0.5
    traj = trajectory(stop_run.out_dir)
    # A and B start in the same place: without a block-block law they pass through each other
    assert np.array_equal(traj["b.A"], traj["b.B"])
    ev = events(stop_run.out_dir)
    types = {(e["type"], e["body"]) for e in ev}
    assert {("rest", "b.A"), ("rest", "b.B"), ("left_domain", "b.C"), ("impact", "b.A"),
            ("gauge", "b.C")} <= types
    cross = c["gauge_crossings"][0]
    k = int(np.searchsorted(traj["b.C"][:, 0], cross["t"]))
    assert traj["b.C"][k - 1, 1] < 1.5 <= traj["b.C"][k, 1]
    assert cross["passing_height"] == pytest.approx(cross["position"][2], abs=1e-9)


def test_summary_json_is_written(stop_run):
    s = json.loads((stop_run.out_dir / "summary.json").read_text())
    assert set(s["blocks"]) == {"b.A", "b.B", "b.C"} and "gauges" in s and "stop" in s
