"""One path from scenario to running world (tdem.app.assembly): every command applies a scenario's
`effects:` and refuses a broken plugin the same way.

Closed forms through `tdem run` (the command users run, not the World API): a body force gives the
parabola y = a t^2 / 2 (1e-3 m); air drag on a sphere thrown horizontally follows the integrated
ODE m dv/dt = m g - 1/2 rho cd A |v| v (1e-3 m); a sweep varying an effect parameter shows it in
results.parquet; `tdem run calibrated.yaml` and `tdem compare` reproduce calibrate's final RMSE
(1e-6 m).
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from tdem.app.assembly import WorldCache
from tdem.app.cli import main, run_scenario

ROOT = Path(__file__).resolve().parents[1]
FREE = ROOT / "scenarios" / "verification" / "free_flight.yaml"
PLUGIN = ROOT / "tests" / "plugins" / "linear_drag.py"
CACHE = WorldCache()  # compiled worlds shared by the runs of this module


def _final(out: Path, body: str = "ball") -> np.ndarray:
    rows = [line.split(",") for line in (out / "trajectory.csv").read_text().splitlines()[1:]]
    rows = [r for r in rows if r[1] == body]
    return np.array([float(v) for v in rows[-1][2:5]]), float(rows[-1][0])


def test_run_applies_a_body_force_the_parabola(tmp_path):
    """x(t) = v0 t + a t^2/2 along y for a = 2 m/s^2 over 1 s: y = 1.000 m; the summary lists the
    effect as applied (before the fix, tdem run ignored effects: y = 0.000 m)."""
    out = tmp_path / "bf"
    o = run_scenario(FREE, out, ["duration=1.0", "effects={body_force: {acceleration: [0, 2, 0]}}"],
                     recording=False, quiet=True, cache=CACHE)
    assert o.exit_code == 0
    pos, t = _final(out)
    assert t == pytest.approx(1.0)
    assert pos[1] == pytest.approx(0.5 * 2.0 * t * t, abs=1e-3)
    assert pos[0] == pytest.approx(5.0 * t, abs=1e-3)
    fx = json.loads((out / "summary.json").read_text())["effects"]
    assert fx == {"body_force": {"active": True, "acceleration": [0.0, 2.0, 0.0]}}


def test_run_applies_air_drag_against_the_ode(tmp_path):
    """A 0.1 m sphere of density 500 kg/m^3 thrown at 12 m/s horizontally with cd 2: position at
    1.2 s against solve_ivp of the drag ODE (the drag moves it by ~1 m; tolerance 1e-3 m)."""
    from scipy.integrate import solve_ivp

    cd, rho_air, r, rho = 2.0, 1.225, 0.1, 500.0
    out = tmp_path / "drag"
    o = run_scenario(FREE, out, ["duration=1.2", "materials.rock.density=500",
                                 "blocks.0.release.velocity=[12, 0, 0]", "blocks.0.release.angular_velocity=[0, 0, 0]",
                                 f"effects={{air_drag: {{cd: {cd}}}}}"], recording=False, quiet=True, cache=CACHE)
    assert o.exit_code == 0
    pos, t = _final(out)
    m = rho * 4.0 / 3.0 * math.pi * r ** 3
    k = 0.5 * rho_air * cd * math.pi * r * r / m

    def rhs(_, y):
        v = y[3:]
        return np.concatenate([v, np.array([0.0, 0.0, -9.81]) - k * np.linalg.norm(v) * v])

    ref = solve_ivp(rhs, (0.0, t), [0, 0, 10, 12, 0, 0], rtol=1e-10, atol=1e-12).y[:3, -1]
    free = np.array([12 * t, 0.0, 10 - 0.5 * 9.81 * t * t])
    assert np.linalg.norm(free - ref) > 0.5  # the drag matters
    assert np.abs(pos - ref).max() < 1e-3, (pos, ref)


@pytest.mark.parametrize("plugin,needle", [
    ("missing.py", "does not exist"),
    ("syntax.py", "SyntaxError"),
    ("nothing.py", "registers no effect"),
    ("raises.py", "RuntimeError: boom"),
])
def test_run_refuses_a_broken_plugin(tmp_path, capsys, plugin, needle):
    bodies = {"syntax.py": "def broken(:\n", "nothing.py": "x = 1\n", "raises.py": "raise RuntimeError('boom')\n"}
    if plugin in bodies:
        (tmp_path / plugin).write_text(bodies[plugin])
    scen = tmp_path / "s.yaml"
    scen.write_text(FREE.read_text() + f"effects:\n  plugins:\n    - {{file: {plugin}}}\n")
    out = tmp_path / "out"
    assert main(["run", str(scen), "--out", str(out), "--no-recording"]) == 2
    err = capsys.readouterr().err
    assert needle in err and "s.yaml" in err and "effects.plugins[0]" in err, err
    assert not out.exists()  # nothing written


@pytest.mark.parametrize("params,needle,key", [
    ("{k: 5.0}", "outside its bounds", "effects.plugins[0].params.k"),
    ("{q: 1.0}", "has no parameter 'q'", "effects.plugins[0].params"),
])
def test_run_refuses_bad_plugin_parameters(tmp_path, capsys, params, needle, key):
    scen = tmp_path / "s.yaml"
    text = FREE.read_text() + "effects:\n  plugins:\n    - file: " + str(PLUGIN) + "\n      params: " + params + "\n"
    scen.write_text(text)
    line = text.splitlines().index("      params: " + params) + 1
    assert main(["run", str(scen), "--out", str(tmp_path / "o"), "--no-recording"]) == 2
    err = capsys.readouterr().err
    assert needle in err and f"line {line}" in err and key in err, err
    assert not (tmp_path / "o").exists()


def test_run_applies_a_plugin(tmp_path):
    """The linear-drag plugin of the tests: v_x(t) = v0 exp(-k t) for k = 0.5 1/s."""
    scen = tmp_path / "s.yaml"
    scen.write_text(FREE.read_text().replace("duration: 2.0", "duration: 1.0")
                    + f"effects:\n  plugins:\n    - {{file: {PLUGIN}, params: {{k: 0.5}}}}\n")
    out = tmp_path / "o"
    assert run_scenario(scen, out, recording=False, quiet=True, cache=CACHE).exit_code == 0
    pos, t = _final(out)
    assert pos[0] == pytest.approx(5.0 / 0.5 * (1 - math.exp(-0.5 * t)), abs=2e-3)


def test_sweep_varying_an_effect_parameter(tmp_path):
    """Each run of a sweep over effects.air_drag.cd gets its own value, batched in one World:
    the run-outs differ and grow shorter with cd, and results.parquet carries the value. The
    runs of the larger ball reset the one World too (the drag's areas follow the block:
    Effect.load)."""
    import pandas as pd

    from tdem.app import sweeps

    scen = tmp_path / "base.yaml"
    scen.write_text(FREE.read_text().replace("duration: 2.0", "duration: 0.6")
                    + "effects:\n  air_drag: {cd: 0.5}\n")
    sweep = tmp_path / "sw.yaml"
    sweep.write_text(f"sweep: drag\nscenario: {scen}\nmethod: grid\n"
                     "vary:\n  - {key: effects.air_drag.cd, name: cd, values: [0.0, 2.5, 5.0]}\n"
                     "  - {key: materials.rock.density, name: rho, values: [300.0]}\n"
                     "  - {key: blocks.0.shape.radius, name: r, values: [0.1, 0.15]}\n")
    df = sweeps.run(sweep, tmp_path / "out", workers=0, plots=False, quiet=True)
    df = df.sort_values(["r", "cd"])
    assert list(df["cd"]) == [0.0, 2.5, 5.0] * 2
    records = [json.loads(p.read_text()) for p in sorted((tmp_path / "out" / "runs").glob("*.json"))]
    x = [r["bodies"][0]["final_position"][0] for r in records]
    assert len(set(np.round(x, 9))) == 5, x  # (without drag the ball's size does not matter)
    # each size's three runs in one batch, one World for both batches (the second resets it),
    # each run with its own cd (Effect.set_for)
    assert sorted((r["batch_size"], r["world_reused"]) for r in records) == [(3, False)] * 3 + [(3, True)] * 3
    table = pd.read_parquet(tmp_path / "out" / "results.parquet")
    assert sorted(table["cd"]) == [0.0, 0.0, 2.5, 2.5, 5.0, 5.0]


def test_calibrated_scenario_runs_with_its_effect(tmp_path, capsys):
    """calibrate writes calibrated.yaml with the fitted rolling resistance; `tdem compare` of it
    reports calibrate's final RMSE, and `tdem run` of it gives the same trajectory: its RMSE
    against the measurement, at compare's time offset, is calibrate's to 1e-6 m (before the fix,
    tdem run dropped the effect)."""
    from tdem.app.comparison import ModelTrack, estimate_offset, residuals, rmse
    from tdem.app.measurement import load

    scen = ROOT / "scenarios" / "measurement" / "throw_and_roll.yaml"
    meas = ROOT / "scenarios" / "measurement" / "throw_and_roll_measured.csv"
    fast = ["--set", "output.every=0.02"]
    cal_dir, cmp_dir, run_dir = tmp_path / "cal", tmp_path / "cmp", tmp_path / "run"
    assert main(["calibrate", str(scen), str(meas), "--params", "effects.rolling_resistance.coefficient",
                 "--out", str(cal_dir), "--max-evaluations", "12", "--no-recording", *fast]) == 0
    cal = json.loads((cal_dir / "calibration.json").read_text())
    assert cal["rmse_cut"] > 0.8
    calibrated = cal_dir / "calibrated.yaml"
    assert main(["compare", str(calibrated), str(meas), "--out", str(cmp_dir), "--no-recording"]) == 0
    rep = json.loads((cmp_dir / "compare.json").read_text())
    assert rep["position_rmse"] == pytest.approx(cal["rmse_after"], abs=1e-6)

    assert main(["run", str(calibrated), "--out", str(run_dir), "--no-recording"]) == 0
    summary = json.loads((run_dir / "summary.json").read_text())
    fitted = cal["fitted"]["effects.rolling_resistance.coefficient"]
    assert summary["effects"]["rolling_resistance"]["coefficient"] == pytest.approx(fitted, abs=1e-12)
    rows = np.genfromtxt(run_dir / "trajectory.csv", delimiter=",", skip_header=1, usecols=(0, 2, 3, 4, 5, 6, 7))
    n = len(rows)
    track = ModelTrack(rows[:, 0], rows[:, 1:4].reshape(n, 1, 3), rows[:, 4:7].reshape(n, 1, 3),
                       np.zeros((n, 1), bool), [[]], np.zeros((0, 18)))
    m = load(meas, bodies=["ball"])
    tau = estimate_offset(track, m, {"ball": 0})
    assert tau == pytest.approx(rep["time_offset"], abs=1e-6)
    assert rmse(residuals(track, m, {"ball": 0}, tau).reshape(-1, 3)) == pytest.approx(cal["rmse_after"], abs=1e-6)
