"""The measurement loop on synthetic data: a scenario run with a hidden effect, 1 cm noise, 50 Hz
positions; diagnose on the base scenario must rank the hidden effect first, fit it within 20 % and
cut the RMSE by >= 80 %; a control must not claim a large improvement; compare localises the error;
a plugin loaded from the scenario reduces the error; bad measurement files exit 2. One World for
the whole module (reset between trials)."""

import json
from pathlib import Path

import numpy as np
import pytest

from tdem.comparison import compare, synthetic
from tdem.diagnosis import diagnose
from tdem.measure.cli import prepare
from tdem.measurement import MeasurementError, Track, load, write

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "measurement" / "throw_and_roll.yaml"
PLUGIN = ROOT / "tests" / "plugins" / "linear_drag.py"
T_END = 3.9


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    d = tmp_path_factory.mktemp("m")
    t = np.arange(0, T_END, 0.02)
    write(d / "placeholder.csv", {"ball": Track(t, np.tile([-19.0, 0.0, 6.6], (t.size, 1)))})
    # the model sampled at the measurement rate (50 Hz) keeps the many trial runs cheap
    return prepare(SCENARIO, d / "placeholder.csv", overrides=["output.every=0.02"], plugins=[PLUGIN],
                   candidates=True)


def _data(setup, hidden, params, seed):
    off = {c: None for c in setup.candidates}
    settings = dict(off)
    if hidden:
        settings[hidden] = params
    track = setup.trials.run(settings)
    setup.meas.tracks = synthetic(track, {"ball": 0}, rate=50.0, noise=0.01, seed=seed, t_end=T_END)
    return off


BUILTINS = ["air_drag", "rolling_resistance", "velocity_restitution", "body_force"]


@pytest.mark.parametrize("hidden,params,fit_key,truth", [
    ("air_drag", {"cd": 1.0}, "cd", 1.0),
    ("rolling_resistance", {"coefficient": 0.05}, "coefficient", 0.05),
    ("body_force", {"acceleration": (0.0, 0.1, 0.0)}, "acceleration", 0.1),
])
def test_diagnose_finds_the_hidden_effect(setup, hidden, params, fit_key, truth):
    _data(setup, hidden, params, seed=3)
    d = diagnose(setup.trials, BUILTINS, setup.meas, setup.index, setup.masses, setup.radii,
                 [0, 0, -9.81], max_evaluations=14)
    first = d["ranking"][0]
    print({r["effect"]: (r["fitted"], round(r["rmse_after"], 4), round(r["score"], 1)) for r in d["ranking"]},
          d["rmse_base"])
    assert first["effect"] == hidden
    value = first["fitted"][fit_key]
    value = value[1] if isinstance(value, tuple) else value
    assert abs(value - truth) <= 0.2 * truth
    assert first["rmse_cut"] >= 0.8
    assert first["explains"]


def test_control_claims_no_large_improvement(setup):
    _data(setup, None, None, seed=4)
    d = diagnose(setup.trials, BUILTINS, setup.meas, setup.index, setup.masses, setup.radii,
                 [0, 0, -9.81], max_evaluations=10)
    assert all(r["rmse_cut"] < 0.2 and not r["explains"] for r in d["ranking"]), d["ranking"]
    assert "no candidate effect explains" in d["verdict"]


def test_compare_localises_the_failure(setup):
    off = _data(setup, "air_drag", {"cd": 1.5}, seed=5)
    rep = compare(setup.trials.run(off), setup.meas, setup.index, 0.0, [0, 0, -9.81])["bodies"]["ball"]
    assert rep["fails_most_in"] == "free_flight", rep["by_phase"]
    off = _data(setup, "rolling_resistance", {"coefficient": 0.05}, seed=6)
    rep = compare(setup.trials.run(off), setup.meas, setup.index, 0.0, [0, 0, -9.81])["bodies"]["ball"]
    assert rep["fails_most_in"] == "rolling_sliding", rep["by_phase"]
    assert rep["where_it_fails"][0]["phase"] == "rolling_sliding"


def test_plugin_effect_reduces_the_error(setup):
    _data(setup, "linear_drag", {"k": 0.05}, seed=7)
    d = diagnose(setup.trials, ["linear_drag"], setup.meas, setup.index, setup.masses, setup.radii,
                 [0, 0, -9.81], max_evaluations=12)
    r = d["ranking"][0]
    assert r["rmse_cut"] >= 0.8 and abs(r["fitted"]["k"] - 0.05) < 0.01


def test_reset_run_equals_fresh_world():
    import dsl
    from tdem import effects as fx
    from tdem.world import World

    c = dsl.compile(dsl.load(SCENARIO, overrides=["duration=0.8"]))
    w = World(c.model, dt=c.timestep, safety=c.safety, effects=[fx.builtin_class("air_drag")({"cd": 0.7})])
    w.step(1500)
    a = w.body_state()["position"].copy(), w.energy()
    w.effect("air_drag").set(cd=3.0)
    w.reset()
    w.step(700)
    w.effect("air_drag").set(cd=0.7)
    w.reset()
    w.step(1500)
    b = w.body_state()["position"], w.energy()
    assert np.array_equal(a[0], b[0]) and a[1] == b[1]
    assert a[1]["effect_work"] > 0  # drag work is booked


BAD = {
    "unknown_body.csv": ("t,body,x,y,z\n0,ball,0,0,0\n0.02,ball,0,0,0\n0.04,ball,0,0,0\n0.06,ball,0,0,0\n"
                         "0,rock,0,0,0\n", "body 'rock'"),
    "time.csv": ("t,body,x,y,z\n0,ball,0,0,0\n0.04,ball,0,0,0\n0.02,ball,0,0,0\n0.06,ball,0,0,0\n",
                 "does not increase"),
    "nan.csv": ("t,body,x,y,z\n0,ball,0,0,0\n0.02,ball,nan,0,0\n0.04,ball,0,0,0\n0.06,ball,0,0,0\n", "NaN"),
    "columns.csv": ("time,name,x,y\n0,ball,0,0\n", "missing column(s) t, body, z"),
    "units.csv": ("t,body,x[ft],y,z\n0,ball,0,0,0\n", "unknown unit 'ft'"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_measurements_exit_2(tmp_path, capsys, name):
    from tdem.cli import main

    text, needle = BAD[name]
    f = tmp_path / name
    f.write_text(text)
    with pytest.raises(MeasurementError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        load(f, bodies=["ball"])
    assert main(["compare", str(SCENARIO), str(f), "--out", str(tmp_path / "o"), "--no-recording"]) == 2
    assert needle in capsys.readouterr().err


def test_cli_compare_and_calibrate(setup, tmp_path, capsys):
    from tdem.cli import main

    _data(setup, "air_drag", {"cd": 1.0}, seed=8)
    f = tmp_path / "m.csv"
    write(f, setup.meas.tracks)
    assert main(["compare", str(SCENARIO), str(f), "--out", str(tmp_path / "c")]) == 0
    rep = json.loads((tmp_path / "c" / "compare.json").read_text())
    assert rep["bodies"]["ball"]["position_rmse"] > 0.05 and (tmp_path / "c" / "recording.rrd").is_file()
    from test_viz_layers import blueprint_views  # the comparison recording opens on its error plot

    views, _ = blueprint_views(tmp_path / "c" / "recording.rrd")
    assert views["error |measured - model| [m]"] == ("TimeSeries", "/plots/error")
    assert main(["calibrate", str(SCENARIO), str(f), "--params", "effects.air_drag.cd", "--out",
                 str(tmp_path / "k"), "--max-evaluations", "14", "--no-recording"]) == 0
    cal = json.loads((tmp_path / "k" / "calibration.json").read_text())
    assert abs(cal["fitted"]["effects.air_drag.cd"] - 1.0) < 0.2 and cal["rmse_cut"] > 0.8
    assert (tmp_path / "k" / "calibration.png").stat().st_size > 1000
    import dsl

    again = dsl.load(tmp_path / "k" / "calibrated.yaml")
    assert abs(again.tree["effects"]["air_drag"]["cd"] - cal["fitted"]["effects.air_drag.cd"]) < 1e-9
