"""The measurement loop on synthetic data: a scenario run with a hidden effect, 1 cm noise, 50 Hz
positions; diagnose on the base scenario must rank the hidden effect first, fit it within 20 % and
cut the RMSE by >= 80 %; a control must not claim a large improvement; compare localises the error
and gives arrival time, speed and kinetic energy at the gauges; a plugin loaded from the scenario
reduces the error; calibrate recovers a contact parameter; bad input exits 2. One World for the
whole module (reset between trials, and given other scenario parameters without a rebuild)."""

import json
from pathlib import Path

import numpy as np
import pytest

from tdem.app.comparison import compare, synthetic
from tdem.app.diagnosis import diagnose
from tdem.app.measure.cli import prepare
from tdem.app.measurement import MeasurementError, Track, load, write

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
                 [0, 0, -9.81], max_evaluations=10)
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


def test_a_trial_reports_the_impacts_its_log_lost(setup, capsys):
    """A trial's impacts that ended while the impact log was full (ImpactLog.lost) are in its
    track and in the trials' count, which compare, diagnose and calibrate report; a reset World
    (the next trial) starts with none lost."""
    trials = setup.trials
    before, after_reset = trials.impacts_lost, trials.after_reset

    def lose(w):  # as the stepping kernel counts them when the log is full
        if after_reset is not None:
            after_reset(w)
        w.impacts.lost[None] = 5

    trials.after_reset = lose
    try:
        track = trials.run({"air_drag": {"cd": 0.123}})  # a setting no other test runs (not kept)
    finally:
        trials.after_reset = after_reset
    assert track.impacts_lost == 5 and trials.impacts_lost == before + 5
    from tdem.app.measure.cli import _impacts_lost  # what compare, diagnose and calibrate write

    report = {}
    _impacts_lost(setup, report)
    assert report["impacts_lost"] == before + 5
    assert f"{before + 5} impacts ended while the impact log was full" in capsys.readouterr().err
    assert trials.run({"air_drag": {"cd": 0.124}}).impacts_lost == 0
    trials.impacts_lost = before


def test_plugin_effect_reduces_the_error(setup):
    _data(setup, "linear_drag", {"k": 0.05}, seed=7)
    d = diagnose(setup.trials, ["linear_drag"], setup.meas, setup.index, setup.masses, setup.radii,
                 [0, 0, -9.81], max_evaluations=12)
    r = d["ranking"][0]
    assert r["rmse_cut"] >= 0.8 and abs(r["fitted"]["k"] - 0.05) < 0.01


def test_reset_run_equals_fresh_world():
    """A World reset (after other effect settings, and after running another Model's parameters)
    steps exactly as a fresh World does."""
    import dsl
    from tdem import effects as fx
    from tdem.reparam import load_parameters
    from tdem.world import World

    c = dsl.compile(dsl.load(SCENARIO, overrides=["duration=0.8", "contacts.block-slope.friction_deg=25"]))
    other = dsl.compile(dsl.load(SCENARIO, overrides=["materials.rock.density=2000", "gravity=[0.1, 0, -9.7]",
                                                      "contacts.block-slope.damping.ratio=0.1"]))
    w = World(c.model, dt=c.timestep, safety=c.safety, effects=[fx.builtin_class("air_drag")({"cd": 0.7})])
    w.step(1500)
    a = w.body_state()["position"].copy(), w.energy(), w.dt
    w.effect("air_drag").set(cd=3.0)
    load_parameters(w, other.model, other.timestep, other.safety)
    w.reset()
    w.step(700)
    assert w.dt != a[2]  # the lighter block has a shorter critical step
    w.effect("air_drag").set(cd=0.7)
    load_parameters(w, c.model, c.timestep, c.safety)
    w.reset()
    w.step(1500)
    b = w.body_state()["position"], w.energy(), w.dt
    assert np.array_equal(a[0], b[0]) and a[1] == b[1] and a[2] == b[2]
    assert a[1]["effect_work"] > 0  # drag work is booked
    bad = dsl.compile(dsl.load(SCENARIO, overrides=["blocks.0.shape.radius=0.3"]))
    with pytest.raises(ValueError, match="sphere_radius"):
        load_parameters(w, bad.model, bad.timestep, bad.safety)
    # but a sweep's next run may be a larger block: reset loads it, and the drag's area with it
    # (Effect.load), so that no World is compiled for it
    area = w.effect("air_drag").area
    assert area[0] == pytest.approx(np.pi * 0.2 ** 2)
    w.reset(bad.model)
    assert area[0] == pytest.approx(np.pi * 0.3 ** 2)
    w.reset(c.model)
    w.step(1500)
    assert np.array_equal(w.body_state()["position"], a[0]) and w.energy() == a[1]
    # an effect that fills per-body data in its setup and has no load keeps its World to Models
    # of the same bodies (its data would be the old Model's)
    import taichi as ti

    from tdem import fieldpool
    from tdem.effects.base import Effect
    from tdem.math3d import vec3

    @ti.data_oriented
    class FilledInSetup(Effect):
        name = "filled_in_setup"

        def setup(self, world):
            self.mark = fieldpool.field(ti.f64, shape=world.body_room)
            self.mark.fill(1.0)

        @ti.func
        def body_force(self, b, time):
            return vec3(0.0, 0.0, 0.0), vec3(0.0, 0.0, 0.0)

    assert w.effect("air_drag").reloads_bodies and not FilledInSetup().reloads_bodies


def test_effect_values_per_body_in_one_world():
    """Effect parameters are per body (each run of a batch has its own, tdem.app.sweeps): a
    body's value set with set_for steps as the same value set for all with set, bit for bit, and
    enable_for(False) as the effect off; set gives every body its value again, and so does a
    reset to another Model. (The runs of a batch with values of their own give what each run
    gives alone: tests/test_sweeps.py, tests/test_one_path.py.) A plugin hook that reads a
    parameter as a 0-d field is refused by name."""
    import dsl
    import taichi as ti

    import tdem.effects as fx
    from tdem.effects.base import Effect
    from tdem.math3d import vec3
    from tdem.world import World

    c = dsl.compile(dsl.load(SCENARIO, overrides=["duration=0.8", "contacts.block-slope.friction_deg=25"]))
    drag = fx.builtin_class("air_drag")({"cd": 0.7})
    w = World(c.model, dt=c.timestep, safety=c.safety, effects=[drag])  # (test_reset_run_...'s layout)

    def run() -> np.ndarray:
        w.reset()
        w.step(1500)
        return w.body_state()["position"][0].copy()

    alone = {}
    for cd in (0.7, 3.0, 0.0):
        drag.set(cd=cd)
        alone[cd] = run()
    assert len({tuple(x) for x in alone.values()}) == 3  # the drag matters over these steps
    drag.set(cd=0.7)
    drag.set_for([0], cd=3.0)
    assert np.array_equal(run(), alone[3.0])
    assert drag.values["cd"] == 0.7 and drag.body_values(0) == {
        "active": True, "cd": 3.0, "air_density": 1.225, "wind": (0.0, 0.0, 0.0)}
    drag.set(cd=0.7)
    drag.enable_for([0], False)
    assert not drag.enabled and not drag.body_values(0)["active"]
    assert np.array_equal(run(), alone[0.0])
    drag.set(cd=3.0)  # every body; the on/off stays as enable_for left it
    assert not drag.body_values(0)["active"]
    drag.enable(True)
    drag.set_for([0], cd=0.0)
    bad = dsl.compile(dsl.load(SCENARIO, overrides=["blocks.0.shape.radius=0.3"]))
    w.reset(bad.model)  # another Model: every body as set and enable left them
    assert drag.body_values(0) == {"active": True, "cd": 3.0, "air_density": 1.225, "wind": (0.0, 0.0, 0.0)}
    w.reset(c.model)
    assert np.array_equal(run(), alone[3.0])
    with pytest.raises(ValueError, match="outside its bounds"):
        drag.set_for([0], cd=-1.0)
    with pytest.raises(ValueError, match="out of range"):
        drag.set_for([5], cd=1.0)
    with pytest.raises(ValueError, match="bound to a World"):
        fx.builtin_class("air_drag")().set_for([0], cd=1.0)

    @ti.data_oriented
    class OldStyle(Effect):
        name = "old_style"
        params = {"k": fx.Param("1/s", 0.0, 0.0, 2.0, "Resistance per unit mass.")}

        @ti.func
        def body_force(self, b, time):
            return -self.k[None] * self.world.body_vel[b], vec3(0.0, 0.0, 0.0)

    with pytest.raises(ValueError, match=r"body_force reads self.k\[None\].*read self.k\[b\]"):
        fx.register(OldStyle)


def test_compare_gauges_arrival_speed_energy(setup):
    """At the gauges the measured crossing time and speed come from the noisy 50 Hz positions
    (smoothing fits) and must match the hidden model's own crossings: time within 3 ms, speed
    within 1.5 %, kinetic energy within 3 %; the model side is the base model's crossing."""
    _data(setup, "air_drag", {"cd": 1.0}, seed=9)
    truth = setup.trials.run({**{c: None for c in setup.candidates}, "air_drag": {"cd": 1.0}}).crossings
    base = setup.trials.run({c: None for c in setup.candidates})
    gauges = setup.compiled.gauges
    rep = compare(base, setup.meas, setup.index, 0.0, [0, 0, -9.81], masses=setup.masses,
                  gauges=gauges)["bodies"]["ball"]["gauges"]
    assert [g["gauge"] for g in rep] == ["flight", "runout"] and len(truth) == 2
    m = setup.masses["ball"]
    for g, true, model in zip(rep, truth, base.crossings):
        assert g["source"] == "smoothed positions"
        assert abs(g["t_measured"] - true.t) < 3e-3, (g, true)
        assert abs(g["speed_measured"] - true.speed) < 0.015 * true.speed, (g, true)
        assert abs(g["kinetic_energy_measured"] - 0.5 * m * true.speed ** 2) < 0.03 * 0.5 * m * true.speed ** 2
        assert g["t_model"] == model.t and g["speed_model"] == model.speed
        assert g["arrival_error"] == pytest.approx(model.t - g["t_measured"])
    # without the drag the model arrives early; its errors are those of the base against the truth
    assert rep[1]["arrival_error"] < -0.02
    for g, true, model in zip(rep, truth, base.crossings):
        assert abs(g["speed_error"] - (model.speed - true.speed)) < 0.015 * true.speed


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
    from tdem.app.cli import main

    text, needle = BAD[name]
    f = tmp_path / name
    f.write_text(text)
    with pytest.raises(MeasurementError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        load(f, bodies=["ball"])
    assert main(["compare", str(SCENARIO), str(f), "--out", str(tmp_path / "o"), "--no-recording"]) == 2
    assert needle in capsys.readouterr().err


@pytest.mark.parametrize("params, needle", [
    ("contacts.block-slope.damping.restitution", "does not exist"),
    ("materials.rock", "is not a number"),
    ("blocks.ball.release.velocity.0", "--bounds blocks.0.release.velocity.0="),
    ("effects.air_drag.cdx", "has no parameter 'cdx'"),
])
def test_calibrate_bad_keys_exit_2(setup, tmp_path, capsys, params, needle):
    from tdem.app.cli import main

    f = tmp_path / "m.csv"
    write(f, setup.meas.tracks)
    assert main(["calibrate", str(SCENARIO), str(f), "--params", params, "--out", str(tmp_path), "--no-recording"]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


def test_calibrate_resolves_scenario_keys(setup):
    from tdem.app.measure.cli import parse_params

    keys = parse_params("contacts.block-slope.friction_deg,blocks.ball.release.velocity[0],effects.body_force"
                        ".acceleration[1]", setup, ["blocks[0].release.velocity[0]=5:9"])
    assert [(k.text, k.kind, k.lower, k.upper, k.start) for k in keys] == [
        ("contacts.block-slope.friction_deg", "scenario", 0.0, pytest.approx(90 - 9e-5), 35.0),
        ("blocks.0.release.velocity.0", "scenario", 5.0, 9.0, 7.0),
        ("effects.body_force.acceleration.1", "effect", -20.0, 20.0, 0.0)]


def test_cli_compare_and_calibrate(setup, tmp_path, capsys):
    """compare from the command line (with a measured gauge-crossing table); calibrate a contact
    parameter: data made with damping ratio 0.2, the scenario says 0.3; the fit must come within
    5 % of 0.2 and cut the RMSE by 80 %, writing the plot and a calibrated scenario."""
    import dsl
    from tdem.app.cli import main

    _data(setup, "air_drag", {"cd": 1.0}, seed=8)
    f = tmp_path / "m.csv"
    write(f, setup.meas.tracks)
    table = tmp_path / "gates.csv"
    table.write_text("gauge,body,t[ms],speed\nflight,ball,1100,9.2\nrunout,ball,3600,\n")
    fast = ["--set", "output.every=0.02"]
    assert main(["compare", str(SCENARIO), str(f), "--out", str(tmp_path / "c"), "--crossings", str(table), *fast]) == 0
    rep = json.loads((tmp_path / "c" / "compare.json").read_text())
    assert rep["impacts_lost"] == 0
    assert rep["bodies"]["ball"]["position_rmse"] > 0.05 and (tmp_path / "c" / "recording.rrd").is_file()
    g = rep["bodies"]["ball"]["gauges"]
    assert g[0]["t_measured"] == pytest.approx(1.1) and g[0]["speed_measured"] == 9.2
    assert g[0]["source"] == "crossing table" and g[1]["source"].startswith("crossing table (speed from")
    printed = capsys.readouterr()
    assert "runout" in printed.out and "impact log was full" not in printed.err
    bad = tmp_path / "bad_gates.csv"
    bad.write_text("gauge,body,t\nbarrier,ball,1.0\n")
    assert main(["compare", str(SCENARIO), str(f), "--out", str(tmp_path / "c"), "--crossings", str(bad)]) == 2
    assert "gauge 'barrier' is not in the scenario" in capsys.readouterr().err
    from test_viz_layers import blueprint_views  # the comparison recording opens on its error plot

    views, _ = blueprint_views(tmp_path / "c" / "recording.rrd")
    assert views["error |measured - model| [m]"] == ("TimeSeries", "/plots/error")

    truth = dsl.compile(dsl.load(SCENARIO, overrides=["output.every=0.02", "contacts.block-slope.damping.ratio=0.2"]))
    setup.trials.use_model(truth.model, truth.timestep, truth.safety)
    track = setup.trials.run({c: None for c in setup.candidates})
    setup.trials.use_model(setup.compiled.model, setup.compiled.timestep, setup.compiled.safety, tag=0)
    write(f, synthetic(track, {"ball": 0}, rate=50.0, noise=0.01, seed=10, t_end=T_END))
    assert main(["calibrate", str(SCENARIO), str(f), "--params", "contacts.block-slope.damping.ratio", "--out",
                 str(tmp_path / "k"), "--max-evaluations", "10", "--no-recording", *fast]) == 0
    log = capsys.readouterr().err
    assert log.count("  iteration ") >= 5 and "RMSE" in log  # the error per trial, as it falls
    cal = json.loads((tmp_path / "k" / "calibration.json").read_text())
    fitted = cal["fitted"]["contacts.block-slope.damping.ratio"]
    assert abs(fitted - 0.2) < 0.01 and cal["rmse_cut"] > 0.8, cal
    assert (tmp_path / "k" / "calibration.png").stat().st_size > 1000
    again = dsl.load(tmp_path / "k" / "calibrated.yaml")
    assert again.tree["contacts"]["block-slope"]["damping"]["ratio"] == pytest.approx(fitted, abs=1e-12)
