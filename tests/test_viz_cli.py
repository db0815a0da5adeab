"""`tdem run` writes a recording whose block poses are the trajectory.csv rows, with the impacts as
events and the blueprint; `tdem view` opens it. One in-process run (one Taichi compile)."""

from __future__ import annotations

import subprocess

import numpy as np
import pyarrow as pa
import pytest

from test_cli import SCEN, read_trajectory
from test_viz_layers import _rows, blueprint_views
from test_viz_recording import _read
from tdem.app.cli import main

rr_chunk = pytest.importorskip("rerun.chunk")


@pytest.fixture(scope="module")
def highwall_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("viz") / "highwall"
    # 3 s: the block leaves the crest, hits the face or the bench and bounces on
    assert main(["run", str(SCEN / "highwall_rockfall.yaml"), "--out", str(out), "--set", "duration=3.0"]) == 0
    return out


def test_recording_positions_equal_the_trajectory(highwall_run):
    out = highwall_run
    t, bodies, data = read_trajectory(out / "trajectory.csv")
    ents, reader = _read(out / "recording.rrd")
    assert len(reader.blueprints()) == 1
    for e in ("/world/slope/slope", "/world/bodies/b1", "/world/bodies/b1/spheres", "/world/trails",
              "/plots/speed/b1", "/plots/kinetic_energy/b1/rotational", "/plots/height/b1",
              "/plots/energy/total", "/plots/energy/friction_work", "/plots/energy/damping_work",
              "/plots/energy/elastic", "/plots/energy/potential", "/plots/energy_drift/drift"):
        assert e in ents, e
    tr = _rows(ents["/world/bodies/b1"], "Transform3D:translation")
    assert len(tr) == len(t) > 250  # one per output.every (0.01 s, rounded to whole steps)
    for (ns, step, v), ti, row in zip(tr, t, data):
        assert abs(ns * 1e-9 - ti) < 1e-8
        np.testing.assert_allclose(v[0], row[:3], rtol=0, atol=5e-6)  # float32 in the recording
    speed = _rows(ents["/plots/speed/b1"], "Scalars:scalars")
    np.testing.assert_allclose([s[2][0] for s in speed], np.linalg.norm(data[:, 3:6], axis=1), rtol=1e-7)
    # the recording is loadable by the viewer's own loader
    exe = subprocess.run(["tdem", "view", str(out), "--print-command"], capture_output=True, text=True).stdout.split()[0]
    proc = subprocess.run([exe, "rrd", "verify", str(out / "recording.rrd")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_impacts_reach_the_recording(highwall_run):
    out = highwall_run
    t, _, data = read_trajectory(out / "trajectory.csv")
    ents, _ = _read(out / "recording.rrd")
    pts = _rows(ents["/world/impacts"], "Points3D:positions")
    s_in = _rows(ents["/plots/impacts/b1/speed_in"], "Scalars:scalars")
    assert len(pts) >= 1 and len(s_in) == len(pts)
    assert len(_rows(ents["/events/impacts"], "TextLog:text")) == len(pts)
    g = np.array([0.0, 0.0, -9.81])
    for (ns, step, p), (_, _, v) in zip(pts, s_in):
        ti = ns * 1e-9
        k = int(np.searchsorted(t, ti)) - 1  # the last sample before first touch: in flight since
        h = ti - t[k]
        assert 0 <= h <= 0.0101
        # at first touch the block is where its flight from that sample takes it, at that speed
        x = data[k, :3] + data[k, 3:6] * h + 0.5 * g * h * h
        u = data[k, 3:6] + g * h
        assert np.linalg.norm(np.asarray(p[0]) - x) < 0.02
        assert v[0] == pytest.approx(np.linalg.norm(u), abs=0.05)


def test_blueprint_in_the_run_recording(highwall_run):
    views, _ = blueprint_views(highwall_run / "recording.rrd")
    assert views["world"] == ("3D", "/world") and views["energy balance [J]"][1] == "/plots/energy"
    # one application id per scenario: the viewer keys its layout (and camera) on it
    reader = rr_chunk.RrdReader(highwall_run / "recording.rrd")
    assert [s.application_id for s in reader.recordings() + reader.blueprints()] == ["tdem-highwall-rockfall"] * 2


def test_view_runs_the_rerun_viewer_on_the_recording(highwall_run, monkeypatch, capsys):
    import viz.viewer

    out = highwall_run
    assert main(["view", str(out), "--print-command"]) == 0
    printed = capsys.readouterr().out.split()
    assert printed[1] == str(out / "recording.rrd")
    assert printed[0].endswith("rerun") and "rerun_cli" in printed[0]
    calls = []
    monkeypatch.setattr(viz.viewer.subprocess, "call", lambda cmd: calls.append(cmd) or 0)
    assert main(["view", str(out)]) == 0
    assert calls == [printed]


def test_view_without_a_recording_is_bad_input(tmp_path, capsys):
    assert main(["view", str(tmp_path / "missing")]) == 2
    assert "no such output folder" in capsys.readouterr().err
    (tmp_path / "trajectory.csv").write_text("t\n")
    assert main(["view", str(tmp_path)]) == 2
    assert "--no-recording" in capsys.readouterr().err
