"""Bad input at the command line: output folders, numbers no run can do, options, backends, the
validate/sweep agreement, mesh files, and what a run reports when its input is odd but valid
(samples sparser than the physics, a block leaving the model sideways). In-process through
``main`` where the exit code is all that matters; a subprocess where a fresh process is needed.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tdem.app.cli import main

ROOT = Path(__file__).resolve().parent.parent
SCEN = ROOT / "scenarios"
NORMAL_IMPACT = SCEN / "verification" / "normal_impact.yaml"  # a ball dropped 0.4 m onto a floor
FREE_FLIGHT = SCEN / "verification" / "free_flight.yaml"


def error_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.startswith("tdem: error:")]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


# --- output folders ----------------------------------------------------------------------------

def sweep_file(tmp_path: Path, values="[0.0, 0.5]") -> Path:
    (tmp_path / "base.yaml").write_text(NORMAL_IMPACT.read_text())
    path = tmp_path / "sweep.yaml"
    path.write_text(f"sweep: s\nscenario: base.yaml\nvary:\n  - {{key: blocks.0.release.velocity.0, "
                    f"values: {values}}}\n")
    return path


@pytest.mark.parametrize("command", ["run", "sweep"])
def test_out_naming_an_existing_file(tmp_path, capsys, command):
    out = tmp_path / "taken"
    out.write_text("keep me")
    target = NORMAL_IMPACT if command == "run" else sweep_file(tmp_path)
    assert main([command, str(target), "--out", str(out)]) == 2
    msg = error_line(capsys)
    assert "--out" in msg and str(out) in msg and "not a folder" in msg
    assert out.read_text() == "keep me"


@pytest.mark.parametrize("command", ["run", "sweep"])
def test_out_that_cannot_be_created(tmp_path, capsys, command):
    (tmp_path / "file").write_text("")
    out = tmp_path / "file" / "sub"
    target = NORMAL_IMPACT if command == "run" else sweep_file(tmp_path)
    assert main([command, str(target), "--out", str(out)]) == 2
    msg = error_line(capsys)
    assert "--out" in msg and "cannot create" in msg


@pytest.mark.parametrize("command", ["run", "sweep"])
def test_out_that_is_not_writable(tmp_path, capsys, command, monkeypatch):
    out = tmp_path / "locked"
    out.mkdir()
    if os.geteuid() == 0:  # root writes anywhere: make the folder's write probe fail instead
        import tdem.app.output as output

        def refuse(folder):
            raise PermissionError(13, "Permission denied", str(folder))

        monkeypatch.setattr(output, "_probe_writable", refuse)
    else:
        out.chmod(0o500)
    target = NORMAL_IMPACT if command == "run" else sweep_file(tmp_path)
    try:
        assert main([command, str(target), "--out", str(out)]) == 2
    finally:
        out.chmod(0o700)
    msg = error_line(capsys)
    assert "--out" in msg and "not writable" in msg
    assert list(out.iterdir()) == []


def test_no_recording_run_leaves_no_stale_recording(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "recording.rrd").write_bytes(b"an earlier run's recording")
    (out / "summary.json").write_text("{}")
    assert main(["run", str(FREE_FLIGHT), "--out", str(out), "--no-recording",
                 "--set", "duration=0.05"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == ["events.csv", "summary.json", "trajectory.csv"], names
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outputs"] == ["trajectory.csv", "events.csv", "summary.json"]


# --- numbers no run can do ---------------------------------------------------------------------

@pytest.mark.parametrize("override, key", [
    ("contacts.ball-floor.kn=1e308", "contacts.ball-floor.kn"),
    ("materials.rock.density=1e308", "materials.rock.density"),
    ("duration=1e308", "duration"),
    ("blocks.0.release.position=[0.3, 0.3, 1e308]", "blocks[0].release.position[2]"),
    ("blocks.0.release.velocity=[1e308, 0, 0]", "blocks[0].release.velocity[0]"),
    ("blocks.0.shape.radius=1e308", "blocks[0].shape.radius"),
])
def test_extreme_numbers_are_refused_before_anything_is_written(tmp_path, capsys, override, key):
    out = tmp_path / "out"
    assert main(["run", str(NORMAL_IMPACT), "--out", str(out), "--set", override]) == 2
    assert f"key '{key}'" in error_line(capsys)
    assert not out.exists()


@pytest.mark.parametrize("overrides, key, what", [
    # a 10 um ball against a stiff floor: the critical step is 5e-14 s, 2e13 steps
    (["blocks.0.shape.radius=1e-5", "contacts.ball-floor.kn=1e13",
      "blocks.0.release.position=[0.3, 0.3, 0.01]"], "timestep", "time steps"),
    (["timestep={dt: 1.0e-9}", "duration=10"], "duration", "time steps"),
    (["timestep={dt: 0.1}", "duration=2e6", "output.every=1e-9"], "output.every", "samples"),
])
def test_runs_that_cannot_end_are_refused_by_run_and_validate(tmp_path, capsys, overrides, key, what):
    sets = [a for o in overrides for a in ("--set", o)]
    out = tmp_path / "out"
    assert main(["run", str(NORMAL_IMPACT), "--out", str(out)] + sets) == 2
    msg = error_line(capsys)
    assert f"key '{key}'" in msg and what in msg and (str(NORMAL_IMPACT) in msg or "--set" in msg)
    assert not out.exists()
    assert main(["validate", str(NORMAL_IMPACT)] + sets) == 2
    assert error_line(capsys) == msg


# --- options, backends -------------------------------------------------------------------------

@pytest.mark.parametrize("option", [["--workers", "-1"], ["--batch", "0"], ["--max-runs", "-2"]])
def test_sweep_counts_must_be_sensible(tmp_path, capsys, option):
    with pytest.raises(SystemExit) as info:
        main(["sweep", str(sweep_file(tmp_path)), "--out", str(tmp_path / "o")] + option)
    assert info.value.code == 2
    assert option[0] in error_line(capsys)
    assert not (tmp_path / "o").exists()


def test_arch_cuda_without_a_gpu_exits_2(tmp_path):
    """A fresh process (Taichi starts once per process): without a CUDA device the run is
    refused, not silently run on the CPU under a summary that says cuda."""
    import taichi as ti

    probe = subprocess.run([sys.executable, "-c", "import taichi as ti; ti.init(arch=ti.cuda, "
                            "log_level=ti.ERROR); print(ti.lang.impl.current_cfg().arch.name)"],
                           capture_output=True, text=True, timeout=300)
    if probe.stdout.strip() == "cuda":
        pytest.skip("this machine has a CUDA device")
    assert ti is not None
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "tdem", "run", str(FREE_FLIGHT), "--out", str(out),
                           "--arch", "cuda"], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "--arch cuda" in proc.stderr and "no cuda device" in proc.stderr
    # and only that: not Taichi's own warnings first, one of which reads as if it ran on the CPU
    assert "falling back" not in proc.stdout + proc.stderr and "[W " not in proc.stdout + proc.stderr
    assert not out.exists()


def test_output_into_a_closed_pipe_ends_quietly():
    """`tdem schema | head`: the reader goes away before the output is written. The command
    stops without a traceback, with 141 (128 + SIGPIPE) as a shell reports a tool SIGPIPE
    stopped, not with the BrokenPipeError twice (once more while its error was handled)."""
    proc = subprocess.Popen([sys.executable, "-m", "tdem", "schema"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env={**os.environ, "PYTHONPATH": str(ROOT)})
    proc.stdout.close()  # (before the command writes: the write fails whatever the output's size)
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141, err
    assert "Traceback" not in err and "Error" not in err, err


# --- validate and sweep agree ------------------------------------------------------------------

def test_validate_sweep_refuses_what_sweep_refuses(tmp_path, capsys):
    path = sweep_file(tmp_path, values="[0.0, 1e308]")
    assert main(["validate", str(path)]) == 2
    msg = error_line(capsys)
    assert str(path) in msg and "line 4" in msg and "r000001" in msg and "largest magnitude" in msg
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--workers", "0"]) == 2
    assert error_line(capsys) == msg
    assert not (tmp_path / "o").exists()


# --- mesh files --------------------------------------------------------------------------------

def test_a_mesh_file_that_is_not_utf8_text_is_located(tmp_path, capsys, monkeypatch):
    bad = tmp_path / "slope.obj"
    bad.write_bytes(b"o caf\xe9\nv 0 0 0\nv 1 0 0\x00\xff\nf 1 2 3\n" + bytes(range(256)) * 4)
    monkeypatch.setitem(sys.modules, "charset_normalizer", None)  # as on a machine without it
    monkeypatch.setitem(sys.modules, "chardet", None)
    scen = SCEN / "rockfall" / "mesh_slope_tests.yaml"
    assert main(["validate", str(scen), "--set", f"slope.mesh={bad}"]) == 2
    msg = error_line(capsys)
    assert "key 'slope.mesh'" in msg and str(bad) in msg and "UTF-8" in msg
    assert "No module named" not in msg


# --- odd but valid input, reported right -------------------------------------------------------

def test_peaks_and_impacts_come_from_every_step_not_the_samples(tmp_path):
    """output.every longer than the duration: two samples (start, end), yet the ball's impact on
    the floor at sqrt(2 g 0.4) = 2.80 m/s is its peak speed, and the impact is in events.csv."""
    out = tmp_path / "out"
    assert main(["run", str(NORMAL_IMPACT), "--out", str(out), "--no-recording",
                 "--set", "output.every=5", "--set", "duration=0.5"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["samples"] == 2
    assert s["blocks"]["ball"]["peak_speed"] == pytest.approx(2.80, abs=0.02)
    assert s["blocks"]["ball"]["impacts"] >= 1
    assert "impact" in (out / "events.csv").read_text()


SIDEWAYS = """\
scenario: sideways
duration: 1.5
materials: {rock: {density: 2650}}
contacts:
  ball-floor: {kn: 1.0e6, friction_deg: 30}
slope:
  group: floor
  generate: {kind: incline, angle_deg: 0, length: 2.0, width: 2.0, facet_size: 2.0}
blocks:
  - name: ball
    shape: {kind: sphere, radius: 0.1}
    material: rock
    group: ball
    release: {position: [-0.5, 0.5, 0.11], velocity: [0, 4, 0]}
  - name: stays
    shape: {kind: sphere, radius: 0.1}
    material: rock
    group: ball
    release: {position: [0.5, -0.5, 0.11]}
stop: {when: [at_rest, left_domain], domain_margin: 0.5}
output: {every: 0.01}
"""


def test_a_block_that_leaves_sideways_has_no_run_out(tmp_path):
    scen = tmp_path / "sideways.yaml"
    scen.write_text(SIDEWAYS)
    out = tmp_path / "out"
    assert main(["run", str(scen), "--out", str(out), "--no-recording"]) == 0
    blocks = json.loads((out / "summary.json").read_text())["blocks"]
    gone, stays = blocks["ball"], blocks["stays"]
    assert gone["state"] == "left_domain"
    assert gone["run_out"] is None and gone["drop_height"] is None
    assert gone["left_domain_position"][1] > 1.0 + 0.5  # out through the y side of the box
    assert stays["run_out"] == pytest.approx(0.0, abs=1e-3)


def test_run_out_statistics_leave_out_blocks_that_left_the_model():
    from tdem.app.sweeps.table import hazard

    import pandas as pd

    rows = [{"run_id": f"r{k}", "status": "ok", "state": s, "run_out": r, "drop_height": 1.0,
             "final_x": 1.0, "final_y": 0.0, "broken_wires": -1}
            for k, (s, r) in enumerate([("at_rest", 2.0), ("at_rest", 4.0), ("left_domain", None)])]
    hz = hazard(pd.DataFrame(rows))
    assert hz["run_out"]["exceedance"]["distance"] == [2.0, 4.0]
    assert hz["states"] == {"at_rest": 2, "left_domain": 1}
    assert hz["run_out"]["left_domain"] == 1


def test_compare_and_mesh_test_check_their_out_folder(tmp_path, capsys):
    taken = tmp_path / "taken"
    taken.write_text("keep me")
    measured = SCEN / "measurement" / "throw_and_roll_measured.csv"
    assert main(["compare", str(SCEN / "measurement" / "throw_and_roll.yaml"), str(measured),
                 "--out", str(taken), "--no-recording"]) == 2
    assert "--out" in error_line(capsys)
    assert main(["mesh-test", str(SCEN / "verification" / "drapery_small.yaml"), "--out", str(taken)]) == 2
    assert "--out" in error_line(capsys)
    assert taken.read_text() == "keep me"


def test_a_sweep_whose_runs_cannot_end_is_refused_by_validate_and_sweep(tmp_path, capsys):
    path = sweep_file(tmp_path)
    path.write_text(path.read_text() + "set: ['timestep={dt: 1.0e-9}', 'duration=100']\n")
    assert main(["validate", str(path)]) == 2
    msg = error_line(capsys)
    assert str(path) in msg and "key 'duration'" in msg and "time steps" in msg
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--workers", "0"]) == 2
    assert error_line(capsys) == msg
    assert not (tmp_path / "o").exists()


def test_progress_bars_show_rate_and_time_left_only_on_a_terminal(capsys):
    from tdem.app.progress import Count, SimulatedTime

    with SimulatedTime("run", 2.0) as quiet:  # stderr is captured here, not a terminal
        quiet(1.0, 2.0)
    with Count("sweep", 4, "run") as off:
        off.step(2)
    assert capsys.readouterr().err == ""
    with SimulatedTime("run", 2.0, enabled=True) as bar:
        bar(0.5, 2.0)
        bar(2.0, 2.0)
    with Count("sweep", 4, "run", enabled=True) as runs:
        runs.step(4)
    err = capsys.readouterr().err
    assert "run: 100%" in err and "2.00/2.00 sim s" in err
    assert ("sim s/s" in err or "s/sim s" in err) and ("run/s" in err or "s/run" in err)  # rates
    assert "4/4" in err
    assert "<" in err  # elapsed<remaining


def test_a_sweep_folder_with_an_unreadable_plan(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "plan.json").write_text("{not json")
    assert main(["sweep", str(sweep_file(tmp_path)), "--out", str(out), "--workers", "0"]) == 2
    msg = error_line(capsys)
    assert "--out" in msg and "plan.json" in msg
