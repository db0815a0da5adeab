"""Effect plugins under `tdem run` and `tdem sweep`: a missing plugin, a syntax error, one that
registers nothing or raises on import, a hook that reads a parameter as a 0-d field, an unknown or
out-of-bounds parameter - each is bad input
(exit 2, one paragraph naming the scenario file, line and key), refused before anything is
written; a good plugin runs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tdem.app.cli import main

ROOT = Path(__file__).resolve().parent.parent
NORMAL_IMPACT = ROOT / "scenarios" / "verification" / "normal_impact.yaml"
GOOD = (ROOT / "tests" / "plugins" / "linear_drag.py").read_text()
PLUGIN_LINE = len(NORMAL_IMPACT.read_text().splitlines()) + 3  # the plugins entry, appended

BROKEN = {
    "missing": (None, "does not exist"),
    "syntax": (GOOD.replace("def body_force(self, b, time):", "def body_force(self, b, time)"),
               "SyntaxError"),
    "nothing": (GOOD.replace("@fx.register\n", ""), "registers no effect"),
    "raises": (GOOD + "\nraise RuntimeError('no licence server')\n", "no licence server"),
    # a hook written for one value per World: parameters are per body now
    "zero_d": (GOOD.replace("self.k[b]", "self.k[None]"), "reads self.k[None]"),
}


def scenario(tmp_path: Path, source: str | None, params: str = "{k: 0.5}", name: str = "drag") -> Path:
    plugin = tmp_path / f"{name}.py"
    if source is not None:
        plugin.write_text(source.replace("linear_drag", f"linear_drag_{tmp_path.name[-12:]}"
                                         .replace("-", "_")))
    text = NORMAL_IMPACT.read_text() + f"effects:\n  plugins:\n    - {{file: {name}.py, params: {params}}}\n"
    path = tmp_path / "scenario.yaml"
    path.write_text(text)
    return path


def error_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.startswith("tdem: error:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def sweep_of(path: Path) -> Path:
    sweep = path.parent / "sweep.yaml"
    sweep.write_text(f"sweep: plug\nscenario: {path.name}\nvary:\n"
                     "  - {key: blocks.0.release.velocity.0, values: [0.0, 0.5]}\n")
    return sweep


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_a_broken_plugin_is_refused_by_run_and_sweep(tmp_path, capsys, case):
    source, needle = BROKEN[case]
    path = scenario(tmp_path, source)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--no-recording"]) == 2
    msg = error_line(capsys)
    assert str(path) in msg and f"line {PLUGIN_LINE}" in msg and "key 'effects.plugins[0]" in msg, msg
    assert needle in msg
    assert not out.exists()
    assert main(["sweep", str(sweep_of(path)), "--out", str(tmp_path / "sw"), "--workers", "0"]) == 2
    assert needle in error_line(capsys)
    assert not (tmp_path / "sw").exists()


@pytest.mark.parametrize("params, needle", [("{q: 1.0}", "'q'"), ("{k: 2.5}", "bounds")])
def test_a_plugin_parameter_it_does_not_have_or_out_of_bounds(tmp_path, capsys, params, needle):
    path = scenario(tmp_path, GOOD, params=params)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--no-recording"]) == 2
    msg = error_line(capsys)
    assert str(path) in msg and "key 'effects.plugins[0]" in msg and needle in msg, msg
    assert not out.exists()
    assert main(["sweep", str(sweep_of(path)), "--out", str(tmp_path / "sw"), "--workers", "0"]) == 2
    assert needle in error_line(capsys)


def test_a_good_plugin_runs_and_acts(tmp_path):
    path = scenario(tmp_path, GOOD, params="{k: 2.0}")
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--no-recording", "--set", "duration=0.25"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    # free fall for 0.25 s with a drag of 2 /s: v = g (1 - e^{-k t}) / k = 1.93 m/s, not g t = 2.45
    assert summary["blocks"]["ball"]["peak_speed"] < 2.1
