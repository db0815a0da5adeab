"""compare/diagnose/calibrate on a drapery scenario: every trial resets the World and installs the
settled mesh again (from a private cache), so a trial after other trials reproduces, bit for bit,
a fresh World installed from the same cache. Kept short: the mesh settles for 0.05 s only
(settled or not does not matter here) and the runs last 0.05 s."""

import gc
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCEN = ROOT / "scenarios" / "verification" / "drapery_small.yaml"
SHORT = ["duration=0.05", "drapery.install.max_time=0.05", "output.every=0.01"]


def test_drapery_trials_reproduce_a_fresh_run(tmp_path):
    import dsl
    from tdem.app.comparison import compare, synthetic
    from tdem.installation import install
    from tdem.app.measure.cli import prepare
    from tdem.app.measurement import Track, write
    from tdem.simulation import run
    from tdem.world import World

    t = np.arange(0.0, 0.05, 0.01)
    write(tmp_path / "p.csv", {"b1": Track(t, np.tile([0.4, 2.5, 8.4], (t.size, 1)))})
    setup = prepare(SCEN, tmp_path / "p.csv", overrides=SHORT)  # refused before the reinstallation
    trials = setup.trials
    trials.keep = 0  # every trial below really runs
    a = trials.run()
    # a trial in between with another contact law (the mesh settles again for it)
    other = dsl.compile(dsl.load(SCEN, overrides=SHORT + ["contacts.drapery-slope.friction_deg=20"]))
    trials.use_model(other.model, other.timestep, other.safety)
    between = trials.run()
    trials.use_model(setup.compiled.model, setup.compiled.timestep, setup.compiled.safety)
    b = trials.run()
    assert setup.installer.calls == 3
    assert np.array_equal(a.position, b.position) and not np.array_equal(a.position, between.position)
    # a fresh World installed from the same cache runs the same trajectory; the trials' World is
    # dropped first, so that this one takes its fields and compiled kernels (tdem.fieldpool: a
    # World on a gone World's fields starts as a new one, test_fieldpool) instead of compiling
    meas, index, installer = setup.meas, setup.index, setup.installer  # (its cache folder lives with it)
    del setup, trials
    gc.collect()
    c = dsl.compile(dsl.load(SCEN, overrides=SHORT))
    w = World(c.model, dt=c.timestep, safety=c.safety or 0.2)
    blocks = [c.model.body_names.index(n) for n in c.block_names]
    res = install(w, c.drapery["nodes"], blocks, kinetic_threshold=c.drapery["install"]["kinetic_threshold"],
                  max_time=c.drapery["install"]["max_time"], cache_dir=installer.cache_dir)
    assert res.from_cache
    seen = []
    run(w, c.duration, c.output_every, [type("O", (), {"on_sample": lambda self, s: seen.append(s.position.copy())})()])
    assert np.array_equal(np.array(seen), a.position)
    # the comparison runs on it (drapery contact is a phase of its own)
    meas.tracks = synthetic(a, {"b1": index["b1"]}, rate=100.0, noise=0.001, t_end=0.05)
    rep = compare(a, meas, index, 0.0, c.model.gravity, has_drapery=True)
    assert 0 < rep["position_rmse"] < 0.003 and "drapery_contact" in rep["bodies"]["b1"]["by_phase"]
