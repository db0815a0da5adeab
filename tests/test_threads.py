"""CPU threads: chosen ones (tdem.init(threads=N), `tdem run --threads N`) are the process's own,
and Worlds from a few hundred spheres step as a team of them; Taichi's default (one per core,
which the suite's workers or a sweep's share) keeps the team for large Worlds. A team steps as
one thread does, bit for bit (tests/test_stepping.py)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tdem import backend
from tdem.app import cli
from tdem.app.cli import main

ROOT = Path(__file__).resolve().parent.parent
FREE_FLIGHT = ROOT / "scenarios" / "verification" / "free_flight.yaml"


@pytest.fixture
def on_cpu():
    if backend.actual_arch() != "cpu" or backend._gpu_path:
        pytest.skip("the CPU's thresholds (this session's Worlds take another path)")


def test_the_team_starts_lower_where_the_threads_were_chosen(monkeypatch, on_cpu):
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    monkeypatch.setitem(backend._options, "threads", None)  # Taichi's default: one per core, shared
    assert backend.cpu_threads() == 2
    assert backend.parallel_threshold() == backend.CPU_PARALLEL_THRESHOLD
    monkeypatch.setitem(backend._options, "threads", 2)  # chosen: owned
    assert backend.parallel_threshold() == backend.CPU_OWNED_THREADS_THRESHOLD
    assert backend.CPU_OWNED_THREADS_THRESHOLD < backend.CPU_PARALLEL_THRESHOLD
    monkeypatch.setitem(backend._options, "threads", 1)  # one thread: never in parallel
    assert backend.parallel_threshold() == 2 ** 31 - 1
    # the command line's help says the same number
    assert f"from {backend.CPU_OWNED_THREADS_THRESHOLD} spheres" in cli.THREADS_HELP


def test_another_thread_count_in_a_running_process_is_refused(tmp_path, capsys, on_cpu):
    """Taichi starts once per process: a chosen count that is not the running one is refused
    (exit 2, before the output folder is made), never silently ignored; none keeps it."""
    running = backend._options.get("threads")
    other = (running or backend.cpu_threads()) + 1
    with pytest.raises(backend.BackendInUse, match=f"--threads {other}"):
        backend.init("cpu", threads=other)
    assert backend.init("cpu") == "cpu"
    out = tmp_path / "out"
    assert main(["run", str(FREE_FLIGHT), "--out", str(out), "--threads", str(other)]) == 2
    err = capsys.readouterr().err
    assert f"--threads {other} needs a new process" in err and "Traceback" not in err
    assert not out.exists()
    for command in (["run", str(FREE_FLIGHT)], ["mesh-test", str(FREE_FLIGHT)],
                    ["compare", str(FREE_FLIGHT), "m.csv"], ["diagnose", str(FREE_FLIGHT), "m.csv"],
                    ["calibrate", str(FREE_FLIGHT), "m.csv", "--params", "duration"]):
        with pytest.raises(SystemExit) as info:
            main([*command, "--out", str(out), "--threads", "0"])
        assert info.value.code == 2
        assert "argument --threads: must be 1 or more" in capsys.readouterr().err
    assert not out.exists()


def test_run_with_chosen_threads_says_so_and_gives_the_same_run(tmp_path):
    """A fresh process (threads are chosen when Taichi starts): summary.json names the threads and
    the team; the block's flight is the same as the run in this process (default threads)."""
    fresh = tmp_path / "two"
    proc = subprocess.run([sys.executable, "-m", "tdem", "run", str(FREE_FLIGHT), "--out", str(fresh),
                           "--threads", "2", "--no-recording"], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.returncode == 0, proc.stderr
    two = json.loads((fresh / "summary.json").read_text())
    assert two["cpu_threads"] == 2 and two["team"] == 1  # (one sphere: under any team's threshold)
    here = tmp_path / "here"
    assert main(["run", str(FREE_FLIGHT), "--out", str(here), "--no-recording"]) == 0
    one = json.loads((here / "summary.json").read_text())
    assert one["cpu_threads"] == backend.cpu_threads()
    for name, block in one["blocks"].items():
        assert two["blocks"][name]["final_position"] == block["final_position"]
        assert two["blocks"][name]["peak_speed"] == block["peak_speed"]
    assert two["steps"] == one["steps"]
