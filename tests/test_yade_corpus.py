"""Diagnose on tracks made by another code: YADE 2023.02 (tests/data/yade_corpus/make_corpus.py),
three releases of a sphere down a benched highwall, 8 s at 50 Hz, 1 cm noise, an unknown clock
offset, and one hidden effect (or two, or none) that the tdem scenario lacks. The scenario matches
YADE's law and time step; tdem still differs from YADE on the control by 0.07 m of position RMSE
over 8 s, the rebounds of YADE's dashpot at its step (it rebounds at 0.394-0.404 for 0.4, by
where in a step an impact begins; README), which a restitution of 0.393 takes up. Required: the
hidden effect ranks first with its parameter within 15 % of the truth and the RMSE cut by 80 % or
more; drag and rolling resistance together are both found, each within 15 %; on the control no
effect explains more than 30 % beyond what wrong parameters explain (the structural floor) and none
is claimed; no fit is worse than the base model. One World for the module; each case is diagnosed
once and its result shared by the tests that read it; the parameter-misfit rival is fitted where a
test reads it (the control, velocity-dependent restitution)."""

import dataclasses
import json
from pathlib import Path

import pytest

from tdem.app.diagnosis import diagnose, table
from tdem.app.measure.cli import misfit_parameters, prepare
from tdem.app.measurement import load

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT / "tests" / "data" / "yade_corpus"
META = json.loads((CORPUS / "corpus.json").read_text())
_DONE = {}


@pytest.fixture(scope="module")
def setup():
    s = prepare(CORPUS / "highwall.yaml", CORPUS / "control.csv", candidates=True)
    s.misfit = misfit_parameters(s)
    return s


RIVAL = {"control", "velocity_restitution"}


def _diagnosis(setup, case):
    if case not in _DONE:
        setup.meas = load(CORPUS / META["cases"][case]["file"], bodies=list(setup.compiled.block_names))
        params, use = setup.misfit
        _DONE[case] = diagnose(setup.trials, setup.candidates, setup.meas, setup.index, setup.masses,
                               setup.radii, setup.compiled.model.gravity, parameters=params, use_parameters=use,
                               rival=case in RIVAL)
    return _DONE[case]


def _value(row, label):
    if "[" in label:
        p, c = label[:-1].split("[")
        return row["fitted"][p][int(c)]
    return row["fitted"][label]


@pytest.mark.parametrize("case,effect,label,truth_key", [
    ("air_drag", "air_drag", "cd", "cd"),
    ("rolling_resistance", "rolling_resistance", "coefficient", "mu_r"),
    ("side_force", "body_force", "acceleration[1]", "a_side"),
    ("velocity_restitution", "velocity_restitution", "exponent", "exponent"),
])
def test_the_hidden_effect_ranks_first(setup, case, effect, label, truth_key):
    d = _diagnosis(setup, case)
    truth = META["cases"][case]["hidden"][truth_key]
    first = d["ranking"][0]
    print(table(d))
    assert first["effect"] == effect
    assert d["selected"] and d["selected"][0]["effect"] == effect
    assert abs(_value(first, label) - truth) <= 0.15 * abs(truth), first["fitted"]
    assert first["rmse_cut"] >= 0.8
    assert first["explains"] and first["residual_agrees"]
    assert abs(d["time_offset"] - META["cases"][case]["time_offset"]) < 0.005


def test_the_three_releases_share_a_world_without_sphere_pairs(setup):
    """The tracks' blocks are in one World, of one group without a law between them: it compiles
    without the sphere pairs (tdem.broadphase has_pairs) and refuses a Model in which they may
    touch (a sweep's or a trial's World.reset then needs a new World)."""
    w = setup.trials.world
    m = w.model
    assert w.B == 3 and not w.grid.has_pairs
    assert w.layout_mismatch(m) is None
    block = m.group_names.index("block")
    touching = dataclasses.replace(m, contact_laws={**m.contact_laws, (block, block): next(iter(m.contact_laws.values()))})
    assert "may touch" in w.layout_mismatch(touching)


def test_velocity_restitution_beats_its_rival(setup):
    """A constant restitution (the parameter-misfit rival) must not fit a speed-dependent one as
    well; the other effects stay far behind."""
    d = _diagnosis(setup, "velocity_restitution")
    first = d["ranking"][0]
    assert first["rmse_after"] < d["structural_floor"]
    assert all(r["rmse_cut"] < 0.5 for r in d["ranking"][1:])


def test_drag_and_rolling_resistance_together(setup):
    d = _diagnosis(setup, "drag_rolling")
    print(table(d))
    assert {s["effect"] for s in d["selected"]} == {"air_drag", "rolling_resistance"}
    assert d["rmse_final"] <= 0.2 * d["rmse_base"]
    hidden = META["cases"]["drag_rolling"]["hidden"]
    got = {s["effect"]: s["fitted"] for s in d["selected"]}
    assert abs(got["air_drag"]["cd"] - hidden["cd"]) <= 0.15 * hidden["cd"], got
    assert abs(got["rolling_resistance"]["coefficient"] - hidden["mu_r"]) <= 0.15 * hidden["mu_r"], got


def test_rolling_resistance_alone_in_the_final_verdict(setup):
    """The drop track of the rolling-resistance case grazes the bench edge in YADE and misses it by
    4 cm in tdem at the true coefficient (benchmarks/yade_rolling.py: both codes roll at the
    closed form on an incline), which leaves 0.6 m of RMSE on that track alone. A further effect
    that only absorbs it (a body force along the slope, 55 % of what is left, all of it from that
    track, no signature) is not taken: the verdict names rolling resistance alone, within 15 %."""
    d = _diagnosis(setup, "rolling_resistance")
    truth = META["cases"]["rolling_resistance"]["hidden"]["mu_r"]
    assert [s["effect"] for s in d["selected"]] == ["rolling_resistance"], d["verdict"]
    assert abs(d["selected"][0]["fitted"]["coefficient"] - truth) <= 0.15 * truth, d["selected"]
    assert d["verdict"].startswith("rolling_resistance (") and "body_force" not in d["verdict"]
    later = [r for rnd in d["rounds"][1:] for r in rnd["ranking"]]
    assert not any(r["explains"] for r in later), [(r["effect"], r["notes"]) for r in later]


BLIND = ROOT / "tests" / "data" / "yade_blind"
BLIND_META = json.loads((BLIND / "truth.json").read_text())


def _blind(setup, case, rival=True):
    """diagnose of a blind case's tracks, as `tdem diagnose` runs it (rival: with the rival)."""
    setup.meas = load(BLIND / f"{case}.csv", bodies=list(setup.compiled.block_names))
    params, use = setup.misfit
    d = diagnose(setup.trials, setup.candidates, setup.meas, setup.index, setup.masses, setup.radii,
                 setup.compiled.model.gravity, parameters=params, use_parameters=use, rival=rival)
    print(table(d))
    return d


@pytest.mark.parametrize("case, expected", [
    ("restitution_weak", {"velocity_restitution": {"exponent": "exponent"}}),
    ("side_and_restitution", {"body_force": {"acceleration": "a_side"}, "velocity_restitution": {"exponent": "exponent"}}),
])
def test_tracks_made_with_other_values_than_the_corpus(setup, case, expected):
    """Two cases of benchmarks/blind_corpus.py (YADE, other values than the corpus's, which
    nothing was tuned on). The weak restitution exponent (0.12) was called a parameter misfit: the
    rebound evidence read the roll-off track's first contact, where the block leaves the crest
    edge faster than it came (a speed ratio of 5, against real rebounds of 0.3-0.7); it now reads
    rebounds only (tdem.app.evidence.is_rebound). Beside a side force the restitution (0.2) did
    not explain alone, so it was never fitted beside the force; every remaining candidate now is,
    and the rebound signature, which three tracks parting at their first rebound cannot form, no
    longer counts against it."""
    truth = BLIND_META["cases"][case]
    # the rival decided the weak exponent's case (it was preferred to it); beside the side force it
    # reaches 10 % and decides nothing, so that case runs without it (as the corpus's cases not in
    # RIVAL do), saving its ~120 runs
    d = _blind(setup, case, rival=case != "side_and_restitution")
    got = {s["effect"]: s["fitted"] for s in d["selected"]}
    assert set(got) == set(expected), d["verdict"]
    for effect, labels in expected.items():
        for label, key in labels.items():
            value = got[effect][label][1] if label == "acceleration" else got[effect][label]
            assert abs(value - truth["hidden"][key]) <= 0.15 * truth["hidden"][key], (effect, got[effect])
    assert d["rmse_final"] <= 0.1 * d["rmse_base"]
    assert abs(d["time_offset"] - truth["time_offset"]) < 0.005


def test_local_damping_in_yade_is_a_parameter_misfit(setup):
    """YADE's NewtonIntegrator damping of 0.2 (its scripts' habit; benchmarks/blind_corpus.py) is no
    candidate effect, and rolling resistance had been claimed for it ("explains the residual",
    2.48 m left, 160 noise floors). The blocks' local damping is now among the rival's base
    parameters: it finds YADE's value, and no effect is claimed."""
    truth = BLIND_META["cases"]["local_damping_02"]
    d = _blind(setup, "local_damping_02")
    assert not d["selected"], d["verdict"]
    damping = d["parameter_misfit"]["fitted"]["groups.block.local_damping"]
    assert abs(damping - truth["hidden"]["local_damping"]) <= 0.15 * truth["hidden"]["local_damping"], damping
    assert "wrong parameters explain it (groups.block.local_damping " in d["verdict"], d["verdict"]
    assert d["structural_floor"] <= 0.1 * d["rmse_base"]


def test_calibrate_finds_a_drag_against_a_wind(tmp_path):
    """Two parameters that act only together: YADE's drag of cd 5 against air moving at 4 m/s
    along y (benchmarks/blind_corpus.py), calibrated as air_drag's cd and wind[1]. Powell alone,
    from the scenario's values, stopped at 0.944 m (cd 5, no wind: a wind is nothing while the
    drag is off, so its line searches never left the first valley); sweeps of a scan and Brent
    over each parameter, then Powell, reach the two codes' own difference (cd 5.27, wind 3.71,
    0.068 m at a noise floor of 0.015 m)."""
    from tdem.app.cli import main

    truth = BLIND_META["cases"]["wind"]["hidden"]
    assert main(["calibrate", str(CORPUS / "highwall.yaml"), str(BLIND / "wind.csv"), "--params",
                 "effects.air_drag.cd,effects.air_drag.wind.1", "--bounds", "effects.air_drag.wind.1=-10:10",
                 "--out", str(tmp_path), "--no-recording"]) == 0
    cal = json.loads((tmp_path / "calibration.json").read_text())
    assert cal["rmse_after"] < 0.1 and cal["rmse_cut"] > 0.9, cal["fitted"]
    assert abs(cal["fitted"]["effects.air_drag.cd"] - truth["cd"]) <= 0.15 * truth["cd"], cal["fitted"]
    assert abs(cal["fitted"]["effects.air_drag.wind.1"] - truth["wind"][1]) <= 0.15 * truth["wind"][1], cal["fitted"]
    assert len(cal["iterations"]) <= 60  # its default budget, 30 runs per parameter


def test_the_control_claims_nothing(setup):
    d = _diagnosis(setup, "control")
    print(table(d))
    assert not d["selected"], d["verdict"]
    # beyond the floor: an effect that cuts more than 30 % of the base RMSE does no better than
    # wrong parameters (here the restitution that YADE's dashpot gives at its step)
    assert all(r["cut_beyond_floor"] < 0.3 and not r["explains"] for r in d["ranking"]), d["ranking"]
    assert "no candidate effect explains" in d["verdict"]
    assert d["parameter_misfit"]["rmse_after"] == d["structural_floor"] <= d["rmse_base"]


def test_no_fit_is_worse_than_the_base_model(setup):
    for case in _DONE or ["control"]:
        d = _diagnosis(setup, case)
        for rnd in d["rounds"]:
            for r in rnd["ranking"]:
                assert r["rmse_after"] <= r["rmse_before"] * (1 + 1e-12), (case, r["effect"])
        if d["parameter_misfit"]:
            assert d["parameter_misfit"]["rmse_after"] <= d["rmse_base"] * (1 + 1e-12)
        assert d["rmse_final"] <= d["rmse_base"] * (1 + 1e-12)


def test_report_names_range_phase_and_rival(setup, tmp_path):
    """diagnosis.json and the text table carry per candidate the value ± uncertainty, in or beyond
    its physical range, RMSE before/after, the phase it acts in and whether the residual agrees,
    and the parameter-misfit line; a drag far stronger than air is said to be so."""
    from tdem.app.output import write_json_atomic

    d = _diagnosis(setup, "air_drag")
    write_json_atomic(tmp_path / "diagnosis.json", d)
    back = json.loads((tmp_path / "diagnosis.json").read_text())
    for r in back["ranking"]:
        assert {"fitted", "uncertainty", "physical_range", "rmse_before", "rmse_after", "rmse_cut",
                "cut_beyond_floor", "acts_in", "residual_agrees", "per_track", "tracks_agree"} <= set(r)
    drag = next(r for r in back["ranking"] if r["effect"] == "air_drag")
    assert drag["physical_range"]["cd"]["inside"] is False and drag["acts_in"] == ["free_flight"]
    assert drag["uncertainty"]["cd"] > 0
    text = table(d)
    assert "beyond the range of air drag on a rock (0.5–1.2): a drag-like resistance stronger than air" in text
    assert "±" in text and "beyond floor" in text and "RMSE before → after" in text
    row = next(ln for ln in text.splitlines() if ln.lstrip().startswith("1  air_drag"))
    assert f"{drag['rmse_before']:.4f} → {drag['rmse_after']:8.4f}" in row
    assert "flight" in text and "agrees" in text
    # the rival's line (fitted on the control, where the tests read it): its values ± uncertainty
    # and the nominal ones, its RMSE before and after, the structural floor
    control = _diagnosis(setup, "control")
    write_json_atomic(tmp_path / "control.json", control)
    rival = json.loads((tmp_path / "control.json").read_text())["parameter_misfit"]
    assert {"fitted", "nominal", "uncertainty", "rmse_before", "rmse_after", "rmse_cut"} <= set(rival)
    text = table(control)
    line = next(ln for ln in text.splitlines() if "parameter misfit" in ln)
    assert "±" in line and "(was " in line
    assert "structural floor" in text


def test_a_population_of_trials_gives_each_trials_run(setup):
    """Trials.run_population steps the trials of a scan as copies of the World's Model in one
    World, each copy's bodies with its own effect values; each copy's track is what run gives
    for its settings alone, bit for bit (samples, pair contacts, slope contacts, impacts), and
    run of those settings then costs no run. (diagnose's scans use it: Objective.prefetch.)"""
    import numpy as np

    trials = setup.trials
    off = {c: None for c in setup.candidates}
    # values no diagnosis here tries, so that the kept runs do not answer for them
    sets = [{**off, "air_drag": {"cd": cd}, "rolling_resistance": {"coefficient": mu}}
            for cd, mu in ((0.13, 0.011), (1.7, 0.0), (3.1, 0.047))] + [{**off, "air_drag": {"cd": 0.13}}]
    count = trials.count
    assert trials.run_population(sets) == 4 and trials.count == count + 4
    assert trials.world.B == setup.compiled.model.body_count  # back to one trial's Model
    together = [trials._kept[trials._resolve(s)[1]] for s in sets]
    assert trials.run_population(sets) == 0  # all kept
    for s in sets:
        trials._kept.pop(trials._resolve(s)[1])
    for s, a in zip(sets, together):
        b = trials.run(s)
        assert a is not b
        for name in ("t", "position", "velocity", "pair_contact", "impacts"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        assert a.contacts == b.contacts and a.status == b.status == "completed"
    assert len({a.position[-1].tobytes() for a in together}) == 4  # the values matter


def test_a_population_of_trials_on_their_own_models_gives_each_trials_run(setup):
    """Trials whose base parameters differ (diagnose's parameter-misfit scans, calibrate of a
    scenario key) run as one population too: each copy brings its own Model's contact laws
    (copies of the body groups, tdem.batch.merge_models). Each copy's track is what run gives
    on that Model alone, bit for bit, and the World is back on the Model in use afterwards."""
    import numpy as np

    trials = setup.trials
    _, use = setup.misfit
    off = {c: None for c in setup.candidates}
    key = "contacts.block-slope."
    # values no diagnosis here tries; one trial on the Model in use (None), one with an effect on
    runs = [({**off}, {key + "damping.restitution": 0.23}), ({**off}, {key + "friction_deg": 37.5}),
            ({**off, "air_drag": {"cd": 2.9}}, {key + "damping.restitution": 0.61, key + "kn": 3.1e8}),
            ({**off, "rolling_resistance": {"coefficient": 0.021}}, None)]
    model, dt, count = trials.world.model, trials.world.dt, trials.count
    choices = [use.model_for(p) if p else None for _, p in runs]
    assert trials.run_population([s for s, _ in runs], choices) == 4 and trials.count == count + 4
    assert trials.world.model is model and trials.world.dt == dt
    together = [trials._kept[trials._resolve(s, None if c is None else c.tag)[1]] for (s, _), c in zip(runs, choices)]
    for (s, p), c, a in zip(runs, choices, together):
        trials._kept.pop(trials._resolve(s, None if c is None else c.tag)[1])
        if p:
            use(p)
        b = trials.run(s)
        use(None)
        for name in ("t", "position", "velocity", "pair_contact", "impacts"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        assert a.contacts == b.contacts and a.status == b.status == "completed"
    assert len({a.position[-1].tobytes() for a in together}) == 4  # the values matter
    # a Model of another time step does not share the World: one by one
    from tdem.app.comparison import TrialModel

    half = TrialModel(model, 0.5 * dt, None, "half the step")
    assert trials.run_population([off, {**off, "air_drag": {"cd": 2.9}}], [half, None]) == 0
    assert trials.count == count + 8 and trials.world.model is model and trials.world.dt == dt  # (+4 one by one)


def test_a_scan_of_a_scenario_key_run_ahead_is_what_calibrate_and_diagnose_then_run(setup):
    """calibrate's scan of a scenario key and the rival's scans run ahead as a population under
    the keys their trials are later asked for (the Models' tags), so that those trials cost no
    run: a mismatch would only cost time, silently."""
    from tdem.app.measure.cli import Calibration, parse_params

    trials = setup.trials
    _, use = setup.misfit
    cal = Calibration(setup, parse_params("contacts.block-slope.friction_deg", setup))
    grid = [21.5, 24.5, 27.5]
    count, reused = trials.count, trials.reused
    assert trials.run_population([cal.settings([v]) for v in grid], [cal.model_for([v]) for v in grid]) == 3
    try:
        for v in grid:
            cal.run([v])
        assert trials.count == count + 3 and trials.reused == reused + 3  # no run of their own
        p = {"contacts.block-slope.friction_deg": 21.5}
        use(p)
        assert trials._model_version == use.model_for(p).tag == cal.model_for([21.5]).tag
    finally:
        use(None)
    assert trials._model_version == use.model_for(None).tag == 0
