"""Many steps per kernel launch: the same run bit for bit however it is cut into launches, the
parallel (one launch per step) path included, and what a run must not miss between samples
(impacts, peaks) kept on the device every step."""

import math

import numpy as np
import pytest

from conftest import G, flat_square

from dsl import ModelBuilder
from tdem import backend


def _bouncing_clumps():
    """Two clumps and a sphere dropped onto a floor of 8 triangles, released spinning and sliding:
    impacts, rebuilds of the Verlet lists, facet edges and a block-block contact within 0.25 s."""
    mb = ModelBuilder()
    mb.add_group("block")
    mb.add_group("slope")
    mb.set_contact("block", "slope", kn=1e6, friction_deg=30, restitution=0.5)
    mb.set_contact("block", "block", kn=1e6, friction_deg=25, restitution=0.6)
    v, t = flat_square(half=1.0, n=2)
    mb.add_facets(v, t, group="slope")
    pair = [[0.0, 0.0, 0.0, 0.1], [0.12, 0.0, 0.0, 0.08]]
    mb.add_body("a", pair, density=2650, position=(-0.2, 0.0, 0.25), velocity=(1.0, 0.2, 0.0),
                angular_velocity=(0.0, 3.0, 1.0))
    mb.add_body("b", pair, density=2650, position=(0.15, 0.05, 0.4), velocity=(-0.5, 0.0, 0.0),
                orientation_deg=(0, 30, 60))
    mb.add_sphere("c", 0.09, density=2650, position=(0.0, 0.4, 0.2), velocity=(0.3, -1.5, 0.0))
    return mb.finalize()


def _state(world):
    s = world.body_state()
    e = world.energy()
    return np.concatenate([s["position"].ravel(), s["orientation"].ravel(), s["velocity"].ravel(),
                           s["angular_velocity"].ravel(), [e[k] for k in sorted(e)]])


@pytest.fixture(scope="module")
def serial_world():
    import tdem

    return tdem.World(_bouncing_clumps(), dt=5e-5)


STEPS = 5000


def test_launch_size_does_not_change_the_run(serial_world):
    """5000 steps as one launch-per-step-call loop of step(1), in uneven chunks, and in one call
    give the same state, energies, impact log and rebuild count, bit for bit."""
    w = serial_world
    results = []
    for cuts in ([1] * 600 + [STEPS - 600], [7, 333, 1, 2048, 4096], [STEPS]):
        w.reset()
        # many steps per launch on a CPU; one per step on a GPU (and with --gpu-path)
        assert w.serial == (w.S < backend.parallel_threshold())
        done = 0
        k = 0
        while done < STEPS:
            n = min(cuts[k % len(cuts)], STEPS - done)
            assert w.step(n) == n
            done += n
            k += 1
        results.append((_state(w), w.impacts.drain(), w.grid.stats()["rebuilds"], w.contact_count()))
    ref = results[0]
    assert ref[2] > 5 and len(ref[1]) >= 3  # the run rebuilt its lists and logged impacts
    for r in results[1:]:
        assert np.array_equal(r[0], ref[0])
        assert np.array_equal(r[1], ref[1])
        assert r[2] == ref[2] and r[3] == ref[3]


@pytest.mark.parametrize("cpu_team", [False, True], ids=["parallel loops", "team"])
def test_parallel_world_steps_like_the_serial_one(serial_world, cpu_team, request):
    """The same Model run with parallel loops (one launch per step, the lists rebuilt by the host,
    as on a GPU), or by a team of CPU threads sharing each many-steps launch (each thread steps
    its share of every loop, the threads meet at a barrier after each loop), gives the serial
    World's many-steps result bit for bit."""
    import tdem
    from tdem.backend import cpu_team_size

    w = serial_world
    w.reset()
    w.step(STEPS)
    if cpu_team:
        par = tdem.World(_bouncing_clumps(), dt=5e-5, parallel_threshold=0, cpu_team=True)
    else:
        par = request.getfixturevalue("parallel_world")
        par.reset()
    if cpu_team:
        if cpu_team_size() < 2:
            pytest.skip("no team to step with (one CPU core here, or the GPU's path)")
        assert par.serial and par.team == cpu_team_size() and not par.partner_sums
    else:
        assert not par.serial and par.team == 1
    par.step(STEPS)
    assert np.array_equal(_state(par), _state(w))
    assert np.array_equal(par.impacts.drain(), w.impacts.drain())
    assert par.energy() == w.energy()  # the energy sums run in blocks of a fixed order
    assert par.grid.stats()["rebuilds"] == w.grid.stats()["rebuilds"]


@pytest.fixture(scope="module")
def parallel_world():
    """The bouncing clumps with parallel loops, one launch per step (a GPU's path)."""
    import tdem

    return tdem.World(_bouncing_clumps(), dt=5e-5, parallel_threshold=0, cpu_team=False)


def test_parallel_world_reads_back_once_per_batch_and_not_one_bit_changes(parallel_world):
    """A World with parallel loops launches its steps in batches and reads back once after each
    (on a GPU the launches queue, and the host does not wait for every step): the run with
    batches of up to MAX_STEPS_PER_BATCH steps gives the run of one step per read bit for bit, rebuilds included
    (the steps after one that asks for a rebuild, within its batch, do nothing), with fewer
    reads than steps; the batches grow with the lists' lifetime."""
    from tdem.world import MAX_STEPS_PER_BATCH

    par = parallel_world
    runs = []
    for most in (1, MAX_STEPS_PER_BATCH):
        par.reset()
        par.max_steps_per_batch = most
        reads = []
        read = par._launch_batch_result
        par._launch_batch_result = lambda: reads.append(1) or read()
        try:
            assert par.step(STEPS) == STEPS and par.step_count == STEPS
        finally:
            par._launch_batch_result = read
            par.max_steps_per_batch = MAX_STEPS_PER_BATCH
        runs.append((_state(par), par.impacts.drain(), par.grid.stats()["rebuilds"], par.contact_count(), len(reads)))
    one, batched = runs
    assert one[4] == STEPS  # one read per step
    assert one[2] > 5  # the run rebuilt its lists (inside batches, in the batched run)
    assert np.array_equal(batched[0], one[0]) and np.array_equal(batched[1], one[1])
    assert batched[2:4] == one[2:4]
    assert batched[4] < STEPS / 4  # (the lists last tens of steps here: batches of ten and more)


def test_quick_launch_gives_taichis_launch(serial_world):
    """The run loop's stepping kernel launched by tdem.launch.QuickLaunch (arguments set, then
    launched, without Taichi's per-call Python) gives what Taichi's own call gives, bit for bit:
    the samples of a 5000-step run every 100 steps (state, energies, contacts, impacts) and the
    World after it; and on Taichi 1.7 the short path is the one taken."""
    from tdem.launch import QuickLaunch
    from tdem.simulation import run

    w = serial_world
    if not w.serial:
        pytest.skip("this World steps one launch per step (a GPU's path, --gpu-path): no many-steps kernel")
    kept = w.__dict__["_launch_steps"]
    runs = []
    for quick in (True, False):
        launch = QuickLaunch(w._steps)
        launch.enabled = quick
        samples = []

        class Keep:
            def on_sample(self, s):
                samples.append((s.time, s.step, s.position.copy(), s.velocity.copy(),
                                s.angular_velocity.copy(), dict(s.energy), s.contacts, s.impacts.copy()))

        w.__dict__["_launch_steps"] = launch
        try:
            w.reset()
            run(w, STEPS * w.dt, 100 * w.dt, [Keep()])
            runs.append((samples, _state(w)))
        finally:
            w.__dict__["_launch_steps"] = kept
        assert (launch._ready is not None) == (quick and QuickLaunch.enabled)
    (fast, fast_end), (plain, plain_end) = runs
    assert len(fast) == len(plain) == STEPS // 100 + 1
    assert sum(len(s[7]) for s in plain) >= 3  # impacts were logged and drained
    for a, b in zip(fast, plain):
        assert a[0] == b[0] and a[1] == b[1] and a[5] == b[5] and a[6] == b[6]
        for x, y in zip(a[2:5] + (a[7],), b[2:5] + (b[7],)):
            assert np.array_equal(x, y)
    assert np.array_equal(fast_end, plain_end)


@pytest.fixture(scope="module")
def ball_world():
    """A ball (r = 0.1 m) 0.4 m above a floor of 2 triangles."""
    import tdem

    mb = ModelBuilder()
    mb.set_contact("block", "slope", kn=1e6, friction_deg=30, restitution=0.5)
    v, t = flat_square(half=1.0)
    mb.add_facets(v, t, group="slope")
    mb.add_sphere("ball", 0.1, density=2650, position=(0.3, 0.3, 0.5))
    return tdem.World(mb.finalize(), dt=5e-5)


def test_peak_speed_from_every_step_with_one_sample(ball_world):
    """The ball dropped 0.4 m, run 0.5 s with output.every = 1 s (one sample at the end, after the
    bounce): the peak speed is the impact speed sqrt(2 g h) (0.5 %), reached at sqrt(2 h / g),
    and the impact is in the log, not lost between samples."""
    from tdem.app.output import BlockStatistics
    from tdem.simulation import run

    w = ball_world
    w.reset()
    model = w.model
    stats = BlockStatistics(model.body_mass, model.body_principal_inertia, [0])
    impacts = []

    class Impacts:
        def on_sample(self, s):
            impacts.extend(s.impacts)

    result = run(w, 0.5, 1.0, [stats, Impacts()])
    assert result.samples == 2
    v_impact = math.sqrt(2 * G * 0.4)
    assert stats.peak_speed[0] == pytest.approx(v_impact, rel=5e-3)
    assert stats.peak_speed_time[0] == pytest.approx(math.sqrt(2 * 0.4 / G), abs=2e-3)
    assert stats.peak_kinetic[0] == pytest.approx(0.5 * model.body_mass[0] * v_impact ** 2, rel=1e-2)
    assert len(impacts) == 1 and impacts[0][8] == pytest.approx(-v_impact, rel=5e-3)


def test_non_finite_state_stops_the_launch(ball_world):
    """A body whose state turns non-finite (here a NaN velocity set from outside after 100 good
    steps): step(n) stops after the first step that shows it and says so (blew_up), instead of
    running the rest of the launch on NaNs; a good World reports nothing."""
    w = ball_world
    w.reset()
    assert w.step(100) == 100 and not w.blew_up
    w.set_body_velocity(0, [math.nan, 0.0, 0.0])
    assert w.step(4000) == 1 and w.blew_up and w.step_count == 101
    assert not np.all(np.isfinite(w.body_state()["position"]))
    w.reset()
    assert not w.blew_up and w.step(10) == 10 and np.all(np.isfinite(w.body_state()["position"]))


def _sampled_run(world, duration=0.25, every=0.002, stop=None):
    from tdem import simulation

    class Keep:
        def __init__(self):
            self.samples = []

        def on_sample(self, s):
            self.samples.append(s)

    keep = Keep()
    world.reset()
    simulation.run(world, duration, every, [keep], stop=stop)
    return keep.samples, _state(world), world.grid.stats()["rebuilds"]


def _same_samples(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert (x.time, x.step, x.contacts, x.energy) == (y.time, y.step, y.contacts, y.energy)
        for name in ("position", "orientation", "velocity", "angular_velocity", "impacts", "peak_speed",
                     "peak_speed_time", "peak_kinetic", "pair_contact"):
            assert np.array_equal(getattr(x, name), getattr(y, name)), name


@pytest.mark.parametrize("stop_at", [None, 0.1], ids=["to the end", "stopped mid-launch"])
def test_samples_packed_many_per_launch_are_those_of_one_launch_each(serial_world, monkeypatch, stop_at):
    """A run packs many samples in one launch (World.step_and_snapshots): its samples (clock,
    state, energies, contacts, pair contacts, impacts, peaks) and the World after it are the same
    bit for bit as with one launch per sample; where a stop rule ends it at a sample inside a
    launch (the 51st of a launch of 64), the World is put back to that sample. A World's first
    run with a stop rule takes one launch per sample (the going back costs a fresh process the
    compile of World.state/load_state), its later ones pack many."""
    import tdem
    from tdem import simulation

    w = serial_world
    if not w.serial:
        pytest.skip("one launch per step (a GPU's path, --gpu-path): one sample per launch")
    assert w.intervals_per_launch(40) > 1
    stop = None if stop_at is None else (lambda s: s.time >= stop_at - 1e-12)
    launches, loads = [], []
    steps, load_state = w._launch_steps, w.load_state
    monkeypatch.setattr(w, "_launch_steps", lambda *args: launches.append(args[2] >> 5) or steps(*args))
    monkeypatch.setattr(w, "load_state", lambda state: loads.append(1) or load_state(state))
    if stop is not None:
        simulation._RAN_WITH_STOP.discard(w)  # this World's first run with a stop rule
        first = _sampled_run(w, stop=stop)
        assert max(launches) <= 1 and not loads  # (0 reads as 1: one interval)
        launches.clear()
    chunked = _sampled_run(w, stop=stop)
    assert max(launches) == 64 and len(loads) == (0 if stop is None else 1)
    if stop is not None:
        _same_samples(chunked[0], first[0])
        assert np.array_equal(chunked[1], first[1])
    monkeypatch.setattr(tdem.World, "intervals_per_launch", lambda self, n: 1)
    single = _sampled_run(w, stop=stop)
    _same_samples(chunked[0], single[0])
    assert np.array_equal(chunked[1], single[1]) and chunked[2] == single[2]
    samples = chunked[0]
    assert len(samples) == (126 if stop_at is None else 51)
    assert not samples[0].pair_contact.any()
    if stop_at is None:  # impacts and the blocks' meeting come later
        assert sum(len(s.impacts) for s in samples) >= 3 and any(s.pair_contact.any() for s in samples)


class _Together:
    """An observer that takes a launch's samples as arrays (Observer.on_samples), kept as the
    Samples they stand for."""

    def __init__(self):
        self.samples, self.launches = [], 0

    def on_sample(self, s):
        self.samples.append(s)

    def on_samples(self, a):
        from tdem.simulation import Sample

        self.launches += 1
        start = 0
        for j in range(len(a.time)):
            end = int(a.impact_end[j])
            self.samples.append(Sample(float(a.time[j]), int(a.step[j]), a.position[j], a.orientation[j],
                                       a.velocity[j], a.angular_velocity[j], {}, 0, a.impacts[start:end],
                                       pair_contact=a.pair_contact[j]))
            start = end


def _same_arrays(together, samples):
    assert len(together) == len(samples)
    for x, y in zip(together, samples):
        assert (x.time, x.step) == (y.time, y.step)
        for name in ("position", "orientation", "velocity", "angular_velocity", "impacts", "pair_contact"):
            assert np.array_equal(getattr(x, name), getattr(y, name)), name


def test_samples_taken_as_arrays_are_the_samples_bit_for_bit(serial_world):
    """Where every observer takes a launch's samples as arrays (on_samples: a diagnosis's
    trials), they are the numbers of the Samples one by one, bit for bit (clock, state, pair
    contacts, each sample's impacts), the run's result is the same (samples, final energy,
    drift), and so is the World after it; a run that diverges gives the arrays observer the
    good samples the others get and the same Diverged."""
    from tdem import simulation

    w = serial_world
    if not w.serial:
        pytest.skip("one launch per step (a GPU's path, --gpu-path): one sample per launch")
    together = _Together()
    runs = {}
    for name, obs in (("one by one", _Keep()), ("together", together)):
        w.reset()
        runs[name] = (simulation.run(w, 0.25, 0.002, [obs]), obs, _state(w))
    (r1, keep, s1), (r2, _, s2) = runs["one by one"], runs["together"]
    assert together.launches >= 2
    _same_arrays(together.samples, keep.samples)
    assert (r1.samples, r1.steps, r1.energy_final, r1.max_energy_drift) == \
        (r2.samples, r2.steps, r2.energy_final, r2.max_energy_drift)
    assert np.array_equal(s1, s2) and sum(len(s.impacts) for s in keep.samples) >= 3
    # twice the critical time step: the same good samples (20 or so, inside the first launch),
    # the same verdict
    dt = w.dt
    errors = {}
    try:
        for name, obs in (("one by one", _Keep()), ("together", _Together())):
            w.reset(None, 2.0 * w.critical.dt)
            with pytest.raises(simulation.Diverged) as info:
                simulation.run(w, 1.0, 0.01, [obs])
            errors[name] = (str(info.value), obs.samples)
    finally:
        w.reset(None, dt)
    assert errors["one by one"][0] == errors["together"][0]
    _same_arrays(errors["together"][1], errors["one by one"][1])
    assert len(errors["one by one"][1]) >= 2


def test_a_list_that_overflowed_stops_samples_taken_as_arrays_where_it_stops_the_others(serial_world,
                                                                                        monkeypatch):
    """A launch whose 11th sample says a contact list overflowed (its packed overflow bits, set
    here in the read-back): the arrays observer gets the samples before it that the others get
    (the run's first and the launch's 10), and the run raises CapacityError as for them."""
    from tdem import simulation
    from tdem.snapshot import OVERFLOW_CONTACTS
    from tdem.world import CapacityError

    w = serial_world
    if not w.serial:
        pytest.skip("one launch per step (a GPU's path, --gpu-path): one sample per launch")
    launches = w._packed_launches

    def overflowing(n, intervals):
        for rows, impacts in launches(n, intervals):
            rows[10:, w._snapshot.o_scalars + 4] = OVERFLOW_CONTACTS
            yield rows, impacts

    monkeypatch.setattr(w, "_packed_launches", overflowing)
    seen = {}
    for name, obs in (("one by one", _Keep()), ("together", _Together())):
        w.reset()
        with pytest.raises(CapacityError):
            simulation.run(w, 0.25, 0.002, [obs])
        seen[name] = obs.samples
    _same_arrays(seen["together"], seen["one by one"])
    assert len(seen["one by one"]) == 11


class _Keep:
    def __init__(self):
        self.samples = []

    def on_sample(self, s):
        self.samples.append(s)


def test_a_launch_ends_at_a_half_full_impact_log(serial_world, monkeypatch):
    """A launch of many samples stops at the sample where the impact log holds half its room
    (ImpactLog.drain_at; here one impact, so that a launch stops at each), the host drains the
    log, and the samples are those of one launch each."""
    import tdem

    w = serial_world
    if not w.serial:
        pytest.skip("one launch per step (a GPU's path, --gpu-path): one sample per launch")
    assert w.impacts.drain_at[None] == w.impacts.capacity // 2
    launches = []
    steps = w._launch_steps

    def counted(*args):
        launches.append(args[2] >> 5)
        return steps(*args)

    monkeypatch.setattr(w, "_launch_steps", counted)
    w.impacts.drain_at[None] = 1
    try:
        chunked = _sampled_run(w)
    finally:
        w.impacts.drain_at[None] = w.impacts.capacity // 2
    monkeypatch.setattr(tdem.World, "intervals_per_launch", lambda self, n: 1)
    single = _sampled_run(w)
    _same_samples(chunked[0], single[0])
    assert np.array_equal(chunked[1], single[1])
    impacts = sum(len(s.impacts) for s in chunked[0])
    assert impacts >= 3
    # 125 samples of 40 steps: two launches, of 64 and 61, without the log's stops
    many = [k for k in launches if k > 1]  # launches of several samples
    assert many[:1] == [64] and len(many) >= 2 + impacts - 1


def test_a_run_reports_the_impacts_its_log_lost(serial_world):
    """Impacts that ended while the log was full (ImpactLog.lost: more than its 4096 rows between
    two samples) are reported by the run (RunResult.impacts_lost, `tdem run`'s summary and a
    warning), and a reset World starts with none lost."""
    from tdem import simulation

    w = serial_world
    w.reset()
    assert simulation.run(w, 0.01, 0.002).impacts_lost == 0
    w.impacts.lost[None] = 7  # as the stepping kernel counts them when the log is full
    assert simulation.run(w, 0.01, 0.002).impacts_lost == 7
    w.reset()
    assert int(w.impacts.lost[None]) == 0
