"""The `tdem` command end to end: the output contract, physics through scenario files, bad input.

Runs go in-process through tdem.app.cli.main (one Taichi process for the suite) except the Quick start
command, which runs as a subprocess exactly as the README writes it.
"""

import csv
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from tdem.app.cli import main

ROOT = Path(__file__).resolve().parents[1]
SCEN = ROOT / "scenarios"
COLUMNS = ["t", "body", "x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz"]


def read_trajectory(path):
    with open(path) as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == COLUMNS
    t = np.array([float(r[0]) for r in rows[1:]])
    data = np.array([[float(v) for v in r[2:]] for r in rows[1:]])
    return t, [r[1] for r in rows[1:]], data


def test_quick_start_rockfall_writes_the_output_contract(tmp_path):
    out = tmp_path / "rockfall"
    proc = subprocess.run([shutil.which("tdem") or "tdem", "run", str(SCEN / "highwall_rockfall.yaml"),
                           "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ["events.csv", "recording.rrd", "summary.json",
                                                    "trajectory.csv"]
    # and it says so: every file it wrote
    assert f"wrote {out}/trajectory.csv, events.csv, recording.rrd, summary.json" in proc.stderr, proc.stderr
    assert "[Taichi] version" not in proc.stdout + proc.stderr  # Taichi's banner is not tdem's to print
    t, bodies, data = read_trajectory(out / "trajectory.csv")
    assert set(bodies) == {"b1"} and t[0] == 0.0 and abs(t[-1] - 8.0) < 0.011
    assert np.all(np.diff(t) > 0)
    s = json.loads((out / "summary.json").read_text())
    for key in ("scenario", "parameters", "dt", "critical_dt", "steps", "simulated_time", "wall_time",
                "blocks", "energy", "status"):
        assert key in s
    assert s["status"] == "completed" and s["scenario"] == "highwall-rockfall"
    assert s["impacts_lost"] == 0 and "impact log was full" not in proc.stderr
    b = s["blocks"]["b1"]
    for key in ("final_position", "run_out", "peak_speed", "peak_kinetic_energy", "gauge_crossings"):
        assert key in b
    assert np.allclose(b["final_position"], data[-1, :3], atol=1e-6)
    # the block fell the 24 m wall and came to the toe ground
    assert b["final_position"][0] > 4.0 and b["final_position"][2] < 1.0
    # the peak is taken over every step: at least the sampled one, and at most what gravity adds
    # in one output interval (0.01 s) of free fall before the impact that ends it
    sampled = np.max(np.linalg.norm(data[:, 3:6], axis=1))
    assert sampled <= b["peak_speed"] <= sampled + 9.81 * 0.01
    assert (out / "recording.rrd").stat().st_size > 1000


def test_validate_prints_its_verdict_alone_and_version_names_taichi():
    """stdout carries only tdem's own line, so that a script can read it (Taichi prints a banner
    at its import unless told not to); `tdem --version` names the Taichi it runs on instead."""
    proc = subprocess.run([shutil.which("tdem") or "tdem", "validate", str(SCEN / "highwall_rockfall.yaml")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{SCEN / 'highwall_rockfall.yaml'}: ok — "), proc.stdout
    version = subprocess.run([shutil.which("tdem") or "tdem", "--version"], capture_output=True, text=True,
                             timeout=60)
    assert version.returncode == 0 and version.stdout.startswith("tdem ") and "taichi 1." in version.stdout


def test_normal_impact_scenario_restitution(tmp_path):
    """The normal-impact scenario without gravity: the sphere leaves the floor at e = 0.5 times its
    impact speed (1 %), at the scenario's own time step."""
    assert main(["run", str(SCEN / "verification" / "normal_impact.yaml"), "--out", str(tmp_path),
                 "--no-recording", "--set", "gravity=[0, 0, 0]", "--set", "duration=0.3",
                 "--set", "blocks.0.release.velocity=[0, 0, -2.0]"]) == 0
    t, _, data = read_trajectory(tmp_path / "trajectory.csv")
    assert data[-1, 5] == pytest.approx(0.5 * 2.0, rel=0.01)
    assert data[-1, 2] > 0.1 and not (tmp_path / "recording.rrd").exists()


def test_free_flight_scenario_is_a_parabola(tmp_path):
    assert main(["run", str(SCEN / "verification" / "free_flight.yaml"), "--out", str(tmp_path)]) == 0
    t, _, data = read_trajectory(tmp_path / "trajectory.csv")
    exact_z = 10 + 5 * t - 0.5 * 9.81 * t * t
    assert np.max(np.abs(data[:, 2] - exact_z)) < 0.5 * 9.81 * 2.0 * 1e-4 * 1.01
    assert np.allclose(data[:, 0], 5 * t, atol=1e-9)
    assert np.allclose(data[:, 7], 3.0)  # spin is kept in flight


def _keep_old_output(out):
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text('{"old": true}')
    return out


BAD_INPUT = {
    "unknown key": ("scenario: x\nduration: 1\nblocks:\n  - name: a\n    shape: {kind: sphere, radius: 0.1}\n"
                    "    materail: rock\n", 6, "blocks[0].materail", "did you mean 'material'"),
    "wrong type": ("scenario: x\nduration: fast\n", 2, "duration", "expected a number"),
    "negative stiffness": ("scenario: x\nduration: 1\ncontacts:\n  block-slope: {kn: -1.0e6, friction_deg: 30}\n",
                           4, "contacts.block-slope.kn", "> 0"),
    "missing mesh file": ("scenario: x\nduration: 1\nslope:\n  mesh: no/such/slope.stl\n", 4, "slope.mesh",
                          "not found"),
}


@pytest.mark.parametrize("case", sorted(BAD_INPUT))
def test_bad_input_exits_2_with_file_line_and_key(tmp_path, capsys, case):
    text, line, key, hint = BAD_INPUT[case]
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    out = _keep_old_output(tmp_path / "out")
    assert main(["run", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1
    assert str(path) in err and f"line {line}" in err and f"'{key}'" in err and hint in err
    assert (out / "summary.json").read_text() == '{"old": true}'  # nothing already written is lost
    assert main(["validate", str(path)]) == 2


def test_unstable_time_step_stops_with_dt_and_critical_dt(tmp_path, capsys):
    import dsl
    from tdem.timestep import critical_timestep

    scen = SCEN / "verification" / "normal_impact.yaml"
    critical = critical_timestep(dsl.compile(dsl.load(scen)).model).dt
    dt = 5 * critical
    out = tmp_path / "out"
    code = main(["run", str(scen), "--out", str(out), "--set", f"timestep={{dt: {dt}}}"])
    err = capsys.readouterr().err
    assert code == 2
    assert "unstable" in err and f"dt = {dt:.4g} s" in err and f"{critical:.4g} s" in err
    assert "Traceback" not in err
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "diverged"
    t, _, data = read_trajectory(out / "trajectory.csv")
    assert len(t) > 10 and np.all(np.isfinite(data))  # the good samples before the blow-up are kept
    assert not list(out.glob("*.part"))


def test_validate_and_schema(capsys):
    assert main(["validate", str(SCEN / "highwall_rockfall.yaml")]) == 0
    assert "ok" in capsys.readouterr().out
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert "blocks" in schema["properties"]


def test_usage_error_exits_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["run"])
    assert exc.value.code == 2
