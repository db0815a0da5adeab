"""Sweeps: the sweep file, batched vs one-by-one runs, kill and restart, a local Dask cluster,
hazard statistics against numpy, failed runs, and the CLI's error handling."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import dsl
from dsl.sweep import load_sweep, loads_sweep
from tdem.app import sweeps
from tdem.app.cli import main

DATA = Path(__file__).resolve().parent / "data" / "sweep"
SWEEP = DATA / "incline_sweep.yaml"
DRAPERY_SWEEP = DATA / "drapery_sweep.yaml"
ROOT = Path(__file__).resolve().parents[1]

# outcomes compared between batched and one-by-one runs: the blocks cannot touch, the dt is the
# same and the kernels are compiled without fast math, so they are the same bit for bit
OUTCOMES = ["run_out", "final_x", "final_y", "final_z", "peak_speed", "peak_kinetic_energy",
            "toe.crossed", "toe.kinetic_energy", "toe.passing_height", "toe.speed", "toe.t",
            "toe_centre.min_distance", "toe_centre.reached", "impacts", "simulated_time", "dt"]


def _same(a: pd.DataFrame, b: pd.DataFrame) -> None:
    a = a.set_index("run_id").sort_index()
    b = b.set_index("run_id").sort_index()
    assert list(a.index) == list(b.index)
    for col in OUTCOMES:
        x, y = a[col].to_numpy(dtype=float), b[col].to_numpy(dtype=float)
        np.testing.assert_array_equal(x, y, err_msg=col)


@pytest.fixture(scope="module")
def batched(tmp_path_factory):
    out = tmp_path_factory.mktemp("batched")
    df = sweeps.run(SWEEP, out, workers=0, batch=3)
    return out, df


# --- the sweep file ---------------------------------------------------------------------------

def test_latin_hypercube_one_draw_per_stratum_and_grid_product(tmp_path):
    shutil.copy(DATA / "incline.yaml", tmp_path / "incline.yaml")
    s = loads_sweep("""
sweep: lhs
scenario: incline.yaml
method: latin_hypercube
samples: 20
vary:
  - {key: blocks.0.release.velocity.0, distribution: {kind: uniform, min: 0.0, max: 2.0}}
  - {key: contacts.block-slope.friction_deg, distribution: {kind: normal, mean: 30, std: 2}}
replicates: 2
""", base_dir=tmp_path)
    assert len(s.runs) == 40
    vx = np.array([r.values["blocks.0.release.velocity.0"] for r in s.runs[::2]])
    strata = np.floor(vx / 2.0 * 20).astype(int)
    assert sorted(strata.tolist()) == list(range(20))  # one draw in each of the 20 strata
    assert [r.seed for r in s.runs[:4]] == [0, 1, 0, 1]
    assert s.runs[0].overrides[-1] == "seed=0"
    g = loads_sweep("""
sweep: grid
scenario: incline.yaml
vary:
  - {key: blocks.0.release.velocity, values: [[1, 0, 0], [2, 0, 0]]}
  - {key: contacts.block-slope.friction_deg, values: [25, 30, 35]}
""", base_dir=tmp_path)
    assert len(g.runs) == 6
    assert g.runs[5].values == {"blocks.0.release.velocity": [2, 0, 0],
                                "contacts.block-slope.friction_deg": 35}
    assert "blocks.0.release.velocity=[2, 0, 0]" in g.runs[5].overrides


def test_sweep_file_errors_name_file_line_and_key(tmp_path):
    shutil.copy(DATA / "incline.yaml", tmp_path / "incline.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("sweep: b\nscenario: incline.yaml\nvary:\n  - key: duration\n    valuse: [1, 2]\n")
    with pytest.raises(dsl.ScenarioError) as e:
        load_sweep(bad)
    assert e.value.line == 5 and e.value.key == "vary[0].valuse" and "values" in str(e.value)
    bad.write_text("sweep: b\nscenario: incline.yaml\nvary:\n  - key: duration\n    values: [1, -2]\n")
    s = load_sweep(bad)
    with pytest.raises(dsl.ScenarioError) as e:  # the bad value is blamed on the vary entry
        sweeps.plan(s)
    assert e.value.file == str(bad) and e.value.line == 4 and "r000001" in str(e.value)
    assert main(["sweep", str(bad), "--out", str(tmp_path / "o"), "--workers", "0"]) == 2
    bad.write_text("sweep: b\nscenario: incline.yaml\nmethod: random\nvary:\n"
                   "  - {key: duration, distribution: {kind: uniform, min: 1, max: 2}}\n")
    with pytest.raises(dsl.ScenarioError, match="needs `samples`"):
        load_sweep(bad)


# --- runs -------------------------------------------------------------------------------------

def test_batched_runs_give_the_same_results_as_one_by_one(batched, tmp_path):
    out, df = batched
    assert (df["status"] == "ok").all() and len(df) == 3
    # the runs differ in friction and restitution too: one world group, each run's block in a
    # group of its own with its own contact law (tdem.batch)
    assert len(json.loads((out / "plan.json").read_text())["groups"]) == 1
    assert df["phi"].nunique() == 3 and df["e"].nunique() == 3
    assert set(df["batch_size"]) == {3}
    single = sweeps.run(SWEEP, tmp_path / "single", workers=0, batch=1)
    assert set(single["batch_size"]) == {1}
    assert single["toe.crossed"].any() and not single["toe.crossed"].all()  # the gauge matters
    _same(df, single)
    # a batch of two resets the world of the batch of three (one layout class, tdem.rooms: no
    # compile for a sweep's smaller last batch) and gives the runs' results all the same
    pairs = sweeps.run(SWEEP, tmp_path / "pairs", workers=0, batch=2)
    recs = sweeps.load_records(tmp_path / "pairs")
    assert sorted((r["batch_size"], r["world_reused"]) for r in recs.values()) == [(1, True), (2, True), (2, True)]
    _same(pairs, single)
    for name in ("results.parquet", "results.csv", "hazard.json", "plots/gauge_toe.png",
                 "plots/run_out.png", "plots/final_positions.png"):
        assert (out / name).is_file(), name


def test_runs_with_effect_values_of_their_own_are_batched_bit_for_bit(tmp_path):
    """A sweep over the values of three effects, one per hook (air drag's body force, rolling
    resistance's contact torque, velocity-dependent restitution's contact damping): one world
    group, the three runs in one World, each run's block with its own values (effect
    parameters are per body, tdem.effects.base.Effect.set_for), the same results bit for bit as
    one by one."""
    sweep = DATA / "incline_effects_sweep.yaml"
    df = sweeps.run(sweep, tmp_path / "batched", workers=0, batch=3)
    assert len(json.loads((tmp_path / "batched" / "plan.json").read_text())["groups"]) == 1
    assert df["cd"].nunique() == 3 and df["mu_r"].nunique() == 3 and df["ev"].nunique() == 3
    single = sweeps.run(sweep, tmp_path / "single", workers=0, batch=1)
    assert set(df["batch_size"]) == {3} and set(single["batch_size"]) == {1}
    assert (df["status"] == "ok").all() and df["final_x"].nunique() == 3
    _same(df, single)


def test_blocks_that_touch_each_other_are_batched_each_run_apart(tmp_path):
    """Two balls with a block-block contact law, the back one rolling into the front one: three
    runs in one world, each run's balls in groups of their own (tdem.batch), give what each run
    gives alone (the runs start from the same place: in shared groups they would overlap)."""
    sweep = DATA / "two_balls_sweep.yaml"
    df = sweeps.run(sweep, tmp_path / "batched", workers=0, batch=3)
    single = sweeps.run(sweep, tmp_path / "single", workers=0, batch=1)
    assert set(df["batch_size"]) == {3} and set(single["batch_size"]) == {1}
    recs = sweeps.load_records(tmp_path / "single")
    assert all(r["world_reused"] for r in recs.values())  # the batch's World, reset to one run
    a, b = df.sort_values(["run_id", "body"]), single.sort_values(["run_id", "body"])
    assert a["body"].tolist() == ["back", "front"] * 3
    for col in ("run_out", "final_x", "final_y", "final_z", "peak_speed", "peak_kinetic_energy", "impacts"):
        np.testing.assert_array_equal(a[col].to_numpy(dtype=float), b[col].to_numpy(dtype=float), err_msg=col)
    # the back ball hits the front one: it ends up further down the faster the back one comes
    assert a.loc[a["body"] == "front", "final_x"].nunique() == 3


def test_statistics_match_numpy_on_the_results_table(batched):
    out, _ = batched
    df = pd.read_parquet(out / "results.parquet")
    hz = json.loads((out / "hazard.json").read_text())
    crossed = df["toe.crossed"].to_numpy(dtype=bool)
    assert hz["gauges"]["toe"]["probability"] == pytest.approx(crossed.mean())
    for key in ("kinetic_energy", "passing_height", "speed"):
        v = df.loc[crossed, f"toe.{key}"].to_numpy(dtype=float)
        for p in (50, 95, 99):
            assert hz["gauges"]["toe"][key][f"p{p}"] == pytest.approx(np.percentile(v, p), rel=1e-12)
    ro = df["run_out"].to_numpy(dtype=float)
    for p in (50, 95, 99):
        assert hz["run_out"][f"p{p}"] == pytest.approx(np.percentile(ro, p), rel=1e-12)
    assert hz["points"]["toe_centre"]["probability"] == pytest.approx(df["toe_centre.reached"].mean())
    # the impact zone: where the releases crossed the gauge and where those came to a stop
    zone = hz["gauges"]["toe"]["crossing_zone"]
    y = df.loc[crossed, "toe.y"].to_numpy(dtype=float)
    assert zone["y_range_p5_p95"] == pytest.approx([np.percentile(y, 5), np.percentile(y, 95)], rel=1e-12)
    np.testing.assert_allclose(df.loc[crossed, "toe.x"], 0.0, atol=1e-9)  # on the plane x = 0
    fx = df.loc[crossed, "final_x"].to_numpy(dtype=float)
    assert hz["impact_zone"]["past_toe"]["x_extent"] == pytest.approx(np.percentile(fx, 95) - np.percentile(fx, 5))
    assert hz["gauges"]["toe"]["speed"]["p90"] == pytest.approx(np.percentile(df.loc[crossed, "toe.speed"], 90))
    # the table's own outcomes are physical: a ball that crossed the toe gauge passed x = 0
    assert np.all(df.loc[crossed, "final_x"] > -0.5)
    assert np.all(df.loc[crossed, "toe.kinetic_energy"] > 0)


def test_killed_sweep_restarts_with_exactly_one_result_per_run(batched, tmp_path):
    out = tmp_path / "killed"
    # a Taichi cache of its own: killed while it holds the cache's lock file (loading or writing
    # it), the process would leave that file behind, and every later Taichi process using the
    # cache would skip it
    env = dict(os.environ, PYTHONUNBUFFERED="1", TI_OFFLINE_CACHE_FILE_PATH=str(tmp_path / "ticache"))
    proc = subprocess.Popen([sys.executable, "-m", "tdem.app.cli", "sweep", str(SWEEP), "--out", str(out),
                             "--workers", "0", "--batch", "1"], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    runs = out / "runs"
    deadline = time.time() + 240
    while time.time() < deadline and proc.poll() is None:
        if runs.is_dir() and len(list(runs.glob("*.json"))) >= 1:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    first = {p.name: p.read_bytes() for p in runs.glob("*.json")}
    assert 1 <= len(first) < 3, "the sweep was to be killed mid-way"
    df = sweeps.run(SWEEP, out, workers=0, batch=3)
    records = sorted(p.name for p in runs.glob("*.json"))
    assert records == ["r000000.json", "r000001.json", "r000002.json"]
    assert not list(runs.glob("*.part"))
    for name, data in first.items():  # finished runs were not run again
        assert (runs / name).read_bytes() == data
    assert sorted(df["run_id"]) == ["r000000", "r000001", "r000002"]
    _same(df, batched[1])


def test_local_dask_cluster_runs_a_sweep(batched, tmp_path):
    df = sweeps.run(SWEEP, tmp_path / "dask", workers=1, batch=2)
    assert len(df) == 3 and (df["status"] == "ok").all()
    assert sorted(df["batch_size"].tolist()) == [1, 2, 2]
    recs = sweeps.load_records(tmp_path / "dask")
    assert {r["pid"] for r in recs.values()} != {os.getpid()}  # ran in a worker process
    # the one worker was given this process's cores (Taichi's default in every worker would give
    # each worker all of them: the teams of several workers would share cores)
    assert {r["cpu_threads"] for r in recs.values()} == {sweeps.worker_threads(1)}
    assert sweeps.worker_threads(10 ** 6) == 1
    _same(df, batched[1])


def _physics(rec: dict) -> str:
    """What a run computed (not where, when or how fast), for bit-for-bit comparisons."""
    rec = json.loads(json.dumps(rec))  # as written to its record file
    return json.dumps({k: rec.get(k) for k in ("status", "error", "dt", "steps", "simulated_time",
                                                "bodies", "drapery")}, sort_keys=True)


def _one(the_plan: dict, item: dict, dt: float) -> dict:
    from tdem.app.sweeps.runner import run_batch

    return run_batch(the_plan["scenario"], [item], dt)[0]


def test_a_reused_world_gives_the_records_of_a_fresh_world():
    from tdem.app.sweeps import runner
    from tdem.timestep import critical_timestep

    pl = sweeps.plan(load_sweep(SWEEP))
    a, b = pl["runs"][:2]
    dt = pl["groups"][a["group"]]["dt"]
    # another world group (other contact law, so another dt) of the same layout
    c = dict(b, run_id="c", overrides=b["overrides"] + ["contacts.block-slope.friction_deg=20",
                                                         "contacts.block-slope.kn=2.0e7"])
    dt_c = 0.2 * critical_timestep(dsl.compile(dsl.load(pl["scenario"], overrides=c["overrides"])).model).dt
    assert dt_c != dt
    # and a larger ball (the grid's cell and skin follow it: no new world for another block size)
    d = dict(b, run_id="d", overrides=b["overrides"] + ["blocks.0.shape.radius=0.3"])
    runner._worlds.clear()
    ra, rb, rc, rd = _one(pl, a, dt), _one(pl, b, dt), _one(pl, c, dt_c), _one(pl, d, dt)
    assert [r["world_reused"] for r in (ra, rb, rc, rd)] == [False, True, True, True]
    assert len({_physics(r) for r in (ra, rb, rc, rd)}) == 4
    for item, step, rec in ((b, dt, rb), (c, dt_c, rc), (d, dt, rd)):
        runner._worlds.clear()
        fresh = _one(pl, item, step)
        assert not fresh["world_reused"] and fresh["dt"] == step
        assert _physics(fresh) == _physics(rec), item["run_id"]
    again = _one(pl, a, dt)  # in the world that ran c
    assert again["world_reused"] and _physics(again) == _physics(ra)
    w = runner._worlds[0]
    from tdem.batch import merge_models

    two, _ = merge_models([w.model, w.model])
    assert "body count" in w.layout_mismatch(two)
    with pytest.raises(ValueError, match="body count"):
        w.reset(two)


@pytest.fixture(scope="module")
def drapery_sweep(tmp_path_factory):
    """The two-run drapery sweep through the CLI, each run in a world of its own (a fresh process
    of worlds, so the first run builds one and settles the mesh)."""
    from tdem.app.sweeps import runner

    runner._worlds.clear()
    out = tmp_path_factory.mktemp("drapery")
    assert main(["sweep", str(DRAPERY_SWEEP), "--out", str(out), "--workers", "0", "--batch", "4"]) == 0
    return out


def test_drapery_runs_reuse_one_world_and_the_settled_mesh(drapery_sweep):
    from tdem.app.sweeps import runner

    out = drapery_sweep
    df = pd.read_parquet(out / "results.parquet")
    assert (df["status"] == "ok").all() and set(df["batch_size"]) == {1}  # one world per run
    recs = sweeps.load_records(out)
    r0, r1 = recs["r000000"], recs["r000001"]
    assert [r0["world_reused"], r1["world_reused"]] == [False, True]
    assert r0["installation"]["from_cache"] is False and r0["installation"]["settled"]
    assert r1["installation"]["from_cache"] is True
    assert r0["drapery"]["max_tension"] != r1["drapery"]["max_tension"]  # the blocks load the mesh
    pl = json.loads((out / "plan.json").read_text())
    dt = pl["groups"][pl["runs"][0]["group"]]["dt"]
    runner._worlds.clear()
    fresh = _one(pl, pl["runs"][1], dt)  # a new world, the mesh from the cache
    assert not fresh["world_reused"] and fresh["installation"]["from_cache"]
    assert _physics(fresh) == _physics(r1)
    again = _one(pl, pl["runs"][0], dt)  # reused, from the cache: as the run that settled the mesh
    assert again["world_reused"] and _physics(again) == _physics(r0)


def test_drapery_efficiency_from_the_cli_end_to_end(drapery_sweep, tmp_path, capsys):
    bare = tmp_path / "bare"
    assert main(["sweep", str(DATA / "drapery_sweep_bare.yaml"), "--out", str(bare), "--workers", "0"]) == 0
    # its plan names the base file, which has a drapery, and that its set removes it
    assert "drapery_small.yaml without its drapery (set: ...=null)" in capsys.readouterr().err
    assert (pd.read_parquet(bare / "results.parquet")["broken_wires"] == -1).all()  # no drapery
    out = tmp_path / "eff"
    assert main(["sweep-compare", str(drapery_sweep), str(bare), "--out", str(out)]) == 0
    eff = json.loads((out / "efficiency.json").read_text())
    hw = json.loads((drapery_sweep / "hazard.json").read_text())
    ho = json.loads((bare / "hazard.json").read_text())
    ke = eff["gauges"]["drop"]["kinetic_energy"]["p95"]
    assert ke["with"] == hw["gauges"]["drop"]["kinetic_energy"]["p95"]
    assert ke["without"] == ho["gauges"]["drop"]["kinetic_energy"]["p95"]
    assert ke["reduction"] == pytest.approx(1 - ke["with"] / ke["without"])
    assert ke["with"] < ke["without"]  # the mesh laid over the block holds it back
    assert eff["run_out"]["p50"]["reduction"] is not None
    assert sorted(p.name for p in (out / "plots").glob("*.png"))
    assert main(["sweep-compare", str(drapery_sweep), str(tmp_path / "nothing")]) == 2


def test_a_failed_run_is_recorded_and_the_sweep_goes_on(tmp_path):
    shutil.copy(DATA / "incline.yaml", tmp_path / "incline.yaml")
    f = tmp_path / "s.yaml"
    # z = 0.2 m at x = -2 m is inside the incline (its surface is at z = 0.93 m there)
    f.write_text("sweep: f\nscenario: incline.yaml\nvary:\n"
                 "  - {key: blocks.0.release.position.2, values: [1.6, 0.2]}\n"
                 "set: ['duration=0.3']\noutputs: {plots: false}\n")
    df = sweeps.run(f, tmp_path / "o", workers=0)
    assert df["status"].tolist() == ["ok", "failed"]
    assert "r000001" in df["run_id"].tolist()
    err = df.loc[df["status"] == "failed", "error"].iloc[0]
    assert "slope" in err
    hz = json.loads((tmp_path / "o" / "hazard.json").read_text())
    assert hz["runs_failed"] == 1 and hz["runs_ok"] == 1
    # a different sweep cannot write into this folder
    f.write_text(f.read_text().replace("0.2]", "0.3]"))
    with pytest.raises(sweeps.SweepError):
        sweeps.run(f, tmp_path / "o", workers=0)


def test_sweep_reference_is_generated_from_the_schema():
    from dsl.sweep_schema import sweep_reference_markdown

    text = (ROOT / "docs" / "sweep-reference.md").read_text(encoding="utf-8")
    assert text == sweep_reference_markdown(), "run python -m dsl.sweep_schema"


def test_plots_of_a_gauge_quantity_without_spread(batched, tmp_path):
    """A horizontal gauge over a flat floor gives every release the same passing height (1 m)."""
    from tdem.app.sweeps.plots import write_plots
    from tdem.app.sweeps.table import hazard

    out, _ = batched
    df = pd.read_parquet(out / "results.parquet")
    crossed = df["toe.crossed"].astype(bool)
    # as measured on the highwall: 0.9999999999999999, 1.0, 1.0000000000000002 (numpy cannot cut
    # a range of two ulps into bins)
    df.loc[crossed, "toe.passing_height"] = (1.0 + np.array([-1.1e-16, 0.0, 2.2e-16] * 9))[:crossed.sum()]
    write_plots(df, hazard(df), tmp_path, title="flat")
    assert (tmp_path / "gauge_toe.png").is_file()


def test_drapery_efficiency_is_the_relative_reduction():
    from tdem.app.sweeps.table import efficiency

    def hz(p95, prob, ro):
        return {"gauges": {"toe": {"probability": prob,
                                   "kinetic_energy": {"p50": p95 / 2, "p95": p95, "p99": p95 * 1.1},
                                   "passing_height": {"p50": 1.0, "p95": 2.0, "p99": 2.5}}},
                "points": {}, "run_out": {"p50": ro / 2, "p95": ro, "p99": ro},
                "impact_zone": {"x_range_p5_p95": [0.0, ro]}}

    e = efficiency(hz(25e3, 0.2, 10.0), hz(100e3, 0.8, 40.0))
    assert e["gauges"]["toe"]["kinetic_energy"]["p95"]["reduction"] == pytest.approx(0.75)
    assert e["gauges"]["toe"]["probability"]["reduction"] == pytest.approx(0.75)
    assert e["gauges"]["toe"]["passing_height"]["p95"]["reduction"] == pytest.approx(0.0)
    assert e["run_out"]["p95"]["reduction"] == pytest.approx(0.75)
    assert e["impact_zone_x_extent"]["reduction"] == pytest.approx(0.75)
    # speeds, and the extent of where the releases crossed the gauge and stopped past it
    w, o = hz(25e3, 0.2, 10.0), hz(100e3, 0.8, 40.0)
    for h, v, dy in ((w, 5.0, 1.0), (o, 10.0, 4.0)):
        h["gauges"]["toe"]["speed"] = {"mean": v, "p50": v, "p90": v, "p95": v, "p99": v}
        h["gauges"]["toe"]["crossing_zone"] = {"x_extent": 0.5, "y_extent": dy}
        h["impact_zone"].update({"y_range_p5_p95": [-dy, dy], "past_toe": {"x_extent": dy, "y_extent": dy}})
    e = efficiency(w, o)
    assert e["gauges"]["toe"]["speed"]["mean"]["reduction"] == pytest.approx(0.5)
    assert e["gauges"]["toe"]["crossing_zone"]["y_extent"]["reduction"] == pytest.approx(0.75)
    assert e["gauges"]["toe"]["crossing_zone"]["x_extent"]["reduction"] == pytest.approx(0.0)
    assert e["gauges"]["toe"]["stop_zone"]["x_extent"]["reduction"] == pytest.approx(0.75)
    assert e["impact_zone_y_extent"]["reduction"] == pytest.approx(0.75)


@pytest.mark.parametrize("path", sorted((ROOT / "sweeps").glob("*.yaml")), ids=lambda p: p.name)
def test_shipped_sweep_files_load_and_expand(path):
    """Every sweep file in sweeps/ validates (sweep keys and its base scenario) and expands into
    its runs."""
    from dsl.sweep import load_sweep

    sweep = load_sweep(path)
    assert len(sweep.runs) == sweep.tree["samples"]


def test_tdem_validate_checks_a_sweep_file_as_a_sweep(tmp_path, capsys):
    from tdem.app.cli import main

    assert main(["validate", str(ROOT / "sweeps" / "highwall_no_drapery_mc.yaml")]) == 0
    assert "ok — sweep 'highwall-no-drapery-mc', 24 runs" in capsys.readouterr().out
    bad = tmp_path / "bad_sweep.yaml"
    bad.write_text("sweep: x\nscenario: missing.yaml\nvary: []\n")
    assert main(["validate", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "line 2" in err and "'scenario'" in err and "not found" in err
