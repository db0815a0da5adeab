"""The run loop: step a World for a duration, sample it every `output_every`, hand samples to
observers (writers, recorders, progress bars), and stop with a clear error when the run blows up.

Between two samples a serial World runs every step in one kernel launch, which packs the sample
at its end (World.step_and_snapshot, tdem.snapshot); without a stop rule, a serial World on one
thread without wires runs many intervals in one launch, a sample packed after each
(World.step_and_snapshots), and the observers see them one after the other. Observers see the
Sample only: the World may be ahead of it. What must not be missed between samples is kept on the device
every step: impacts and wire ruptures in their logs, the largest overlap, per-body peak speed and
kinetic energy. Stop rules and gauge crossings are evaluated on the samples.
"""

from __future__ import annotations

import math
import time
import weakref
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from tdem.impacts import IMPACT_COLUMNS
from tdem.wires import RUPTURE_COLUMNS


@dataclass
class Sample:
    """World state at one output time. Arrays are per body, SI units."""

    time: float
    step: int
    position: np.ndarray
    orientation: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray
    energy: dict[str, float]
    contacts: int
    impacts: np.ndarray = field(default_factory=lambda: np.zeros((0, 18)))
    """impacts with the slope that ended since the previous sample, rows as
    tdem.impacts.IMPACT_COLUMNS (body index, t_start, t_end, position, v_in, v_out, w_in, w_out)."""
    wires: dict | None = None
    """the drapery's state (World.wire_state): tension, broken, anchor_forces, ruptures."""
    peak_speed: np.ndarray | None = None
    """per body, the largest speed over every step so far [m/s] (None: not known)."""
    peak_speed_time: np.ndarray | None = None
    """per body, when that speed was reached [s]."""
    peak_kinetic: np.ndarray | None = None
    """per body, the largest kinetic energy (translation + rotation) over every step so far [J]."""
    pair_contact: np.ndarray | None = None
    """per body, touching another body (a block or the drapery) at the last step (None: not known)."""


class Observer(Protocol):
    """Called with every good sample, in order. It reads the Sample, not the World: where a run
    packs many samples in one launch, the World is already at the launch's last one. An
    observer may also have ``on_samples(SampleArrays)``: where every observer of a run without
    a stop rule has it, the samples of each such launch come to it together as arrays (the
    first sample still comes to on_sample)."""

    def on_sample(self, sample: Sample) -> None: ...


@dataclass
class SampleArrays:
    """Consecutive good samples as arrays over them (Observer.on_samples): the same numbers as
    their Samples, views of the launch's packed read-back (do not modify them)."""

    time: np.ndarray
    """(n,) [s]"""
    step: np.ndarray
    position: np.ndarray
    """(n, B, 3) [m], and so orientation (n, B, 4) wxyz, velocity (n, B, 3) [m/s],
    angular_velocity (n, B, 3) [rad/s]"""
    orientation: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray
    pair_contact: np.ndarray
    """(n, B) bool"""
    impacts: np.ndarray
    """the impact rows of every sample in turn, as each Sample's ``impacts``"""
    impact_end: np.ndarray
    """(n,) where each sample's rows end in ``impacts``"""

    @classmethod
    def of(cls, arrays: dict, time: np.ndarray, n: int) -> "SampleArrays":
        """The first n samples of World.step_and_sample_arrays' ``arrays``."""
        b = arrays["bodies"][:n]
        end = arrays["impact_end"][:n]
        return cls(time[:n], arrays["step"][:n], b[:, :, 0:3], b[:, :, 3:7], b[:, :, 7:10], b[:, :, 10:13],
                   arrays["pair_contact"][:n], arrays["impacts"][:int(end[-1]) if n else 0], end)


class Diverged(RuntimeError):
    """The integration became unstable: a non-finite state, a sphere sunk deeper than its radius, or
    energy created (more than ENERGY_GAIN_LIMIT of the energy released so far)."""

    def __init__(self, time: float, step: int, dt: float, critical_dt: float, reason: str):
        self.time, self.step, self.dt, self.critical_dt, self.reason = time, step, dt, critical_dt, reason
        super().__init__(
            f"the run became unstable at t = {time:.6g} s (step {step}): {reason}. The time step "
            f"dt = {dt:.4g} s is too large for this model, whose critical time step is "
            f"{critical_dt:.4g} s (sqrt(m/k) of the lightest body against the stiffest contact); "
            f"use timestep: {{safety: 0.2}} or a fixed dt well below the critical one. Output up to "
            f"the last good sample was kept.")


@dataclass
class RunResult:
    steps: int
    simulated_time: float
    wall_time: float
    samples: int
    status: str  # "completed" or "diverged"
    energy_initial: dict[str, float] = field(default_factory=dict)
    energy_final: dict[str, float] = field(default_factory=dict)
    max_energy_drift: float = 0.0
    """max |total(t) - total(0)| over the samples [J]."""
    impacts_lost: int = 0
    """impacts that ended while the World's impact log was full (tdem.impacts: more than its
    capacity between two samples), so no sample carries them; 0 in a run that kept them all."""


def sample_world(world) -> Sample:
    """The World now as a Sample, read back in one packed launch (tdem.snapshot)."""
    return _take_sample(world)[0]


_NO_IMPACTS = np.zeros((0, len(IMPACT_COLUMNS)))
_NO_RUPTURES = np.zeros((0, len(RUPTURE_COLUMNS)))


def _take_sample(world, snap: dict | None = None) -> tuple[Sample, dict]:
    if snap is None:
        snap = world.take_snapshot()
    d = world.__dict__  # attribute reads on a data-oriented World cost a microsecond each
    bodies = snap["bodies"]
    impacts = snap.get("impacts")  # (World.step_and_snapshots drained them for its samples)
    if impacts is None:
        impacts = d["impacts"].drain(snap["impact_count"]) if snap["impact_count"] else _NO_IMPACTS.copy()
    wires = None
    if d["has_wires"]:
        w = snap["wires"]
        ruptures = d["wires"].drain_ruptures() if snap["rupture_count"] else _NO_RUPTURES.copy()
        wires = {"tension": w[:, 0], "strain": w[:, 1], "plastic_strain": w[:, 2], "broken": w[:, 3] != 0,
                 "peak_tension": w[:, 4], "anchor_forces": snap["anchor_forces"], "ruptures": ruptures}
    step = snap["step"]  # (the World's clock may be ahead: several samples packed in one launch)
    t = d["time"] if step == d["step_count"] else step * d["dt"]
    sample = Sample(t, step, bodies[:, 0:3], bodies[:, 3:7], bodies[:, 7:10], bodies[:, 10:13],
                    snap["energy"], snap["contacts"], impacts, wires,
                    peak_speed=bodies[:, 13], peak_speed_time=bodies[:, 14], peak_kinetic=bodies[:, 15],
                    pair_contact=snap["pair_contact"])
    return sample, snap


# A run may gain energy only by integration error; more than this fraction of the energy released
# so far (kinetic + elastic at the start plus the potential energy given up) is a blow-up.
ENERGY_GAIN_LIMIT = 0.25


def _check_sample(sample: Sample, ratio: float, first: Sample, lowest_potential: float,
                  finite: bool) -> str | None:
    """Why the run diverged at this sample (None: it did not); ratio: the largest overlap over
    radius since the previous sample; finite: whether the packed sample's bodies, which hold the
    sample's arrays, are all finite (Snapshot.unpack; each array is looked at only when not)."""
    if not finite:
        for name in ("position", "velocity", "angular_velocity"):
            if not np.all(np.isfinite(getattr(sample, name))):
                return f"body {name} is no longer finite"
    if not math.isfinite(ratio) or ratio > 1.0:
        return f"a sphere overlapped its partner by {ratio:.3g} times its radius"
    e0, e = first.energy, sample.energy
    released = e0["kinetic"] + e0["elastic"] + max(0.0, e0["potential"] - lowest_potential)
    gain = e["total"] - e0["total"]
    if not math.isfinite(gain) or gain > _energy_allowance(released):
        return (f"the total energy grew by {gain:.4g} J, more than {ENERGY_GAIN_LIMIT:.0%} of the "
                f"{released:.4g} J released so far")
    return None


def _energy_allowance(released):
    """The energy gain [J] a run may show for ``released`` [J] released so far (float or array)."""
    return ENERGY_GAIN_LIMIT * released + 1e-9


def _suspects(arrays: dict, total, first: Sample, lowest) -> np.ndarray:
    """(n,) bool: the samples of a launch's arrays (World.step_and_sample_arrays) that
    _check_sample may find bad (every one it finds bad is among them; lowest: the lowest
    potential up to each, total: each one's total energy)."""
    e0 = first.energy
    released = e0["kinetic"] + e0["elastic"] + np.maximum(0.0, e0["potential"] - lowest)
    gain = total - e0["total"]
    ratio = arrays["max_overlap_ratio"]
    with np.errstate(invalid="ignore"):
        return (~arrays["finite"] | ~np.isfinite(ratio) | (ratio > 1.0) | ~np.isfinite(gain)
                | (gain > _energy_allowance(released)))


MAX_STEPS = 1_000_000_000
"""Most time steps one run may take (duration / dt)."""

MAX_SAMPLES = 10_000_000
"""Most output samples one run may write (duration / output_every)."""


class RunTooLong(ValueError):
    """A run that cannot be done: ``key`` is the scenario key to change (``duration``,
    ``timestep``, ``output.every``)."""

    def __init__(self, message: str, key: str):
        self.key = key
        super().__init__(message)


def check_run_length(duration: float, dt: float, output_every: float, critical_dt: float | None = None,
                     dt_fixed: bool = False) -> int:
    """The number of steps of a run of ``duration`` [s] at ``dt`` [s] sampled every
    ``output_every`` [s]; RunTooLong when the step is not a usable positive number or the run has
    more than MAX_STEPS steps or MAX_SAMPLES samples. ``critical_dt`` [s] and ``dt_fixed`` (dt was
    given, not derived from the critical step) only shape the message."""
    where = "timestep.dt" if dt_fixed else "timestep"
    origin = "" if dt_fixed or critical_dt is None else \
        f" (the critical step of the stiffest contact on the lightest body is {critical_dt:.3g} s)"
    if not (math.isfinite(dt) and dt > 0):
        raise RunTooLong(f"the time step is {dt!r} s{origin}: it must be a positive finite number; "
                         "check the masses (density, sizes) and stiffnesses (kn, kt, wires)", where)
    if duration + dt == duration or not math.isfinite(duration / dt):
        raise RunTooLong(f"the time step {dt:.3g} s{origin} is too small to advance the clock "
                         f"over a duration of {duration:g} s", where)
    steps = duration / dt
    if steps > MAX_STEPS:
        what = ("lower the duration or give a larger timestep.dt" if dt_fixed else
                "lower the duration, or check the stiffnesses (kn, kt) and masses that set the "
                "critical step")
        raise RunTooLong(f"the run would take {steps:.3g} time steps of {dt:.3g} s{origin} over "
                         f"{duration:g} s, more than the {MAX_STEPS:.0e} a run may take; {what}",
                         "duration" if dt_fixed or critical_dt is None else where)
    samples = duration / max(output_every, dt)
    if samples > MAX_SAMPLES:
        raise RunTooLong(f"output every {output_every:.3g} s over {duration:g} s gives {samples:.3g} "
                         f"samples, more than the {MAX_SAMPLES:.0e} a run may write; sample less "
                         "often", "output.every")
    return max(0, int(round(steps)))


_RAN_WITH_STOP: weakref.WeakSet = weakref.WeakSet()
"""The Worlds that ran with a stop rule before (their next runs with one pack many samples per
launch: see run)."""


def _back_to(world, before, per_sample: int, j: int, packed: int) -> None:
    """Put the World at sample j of the launch that packed ``packed`` samples from the state
    ``before`` it (World.state(); None: the launch had one sample or no stop rule): the same
    steps taken again, so it is where one launch per sample would have stopped, bit for bit."""
    if before is not None and j < packed - 1:
        world.load_state(before)
        world.step_and_snapshots(per_sample, j + 1)


def run(world, duration: float, output_every: float, observers: list[Observer] = (),
        progress: Callable[[float, float], None] | None = None,
        stop: Callable[[Sample], bool] | None = None) -> RunResult:
    """Advance `world` until `duration` [s], sampling every `output_every` [s].

    Observers get every good sample (the first at the start). Raises Diverged (after observers saw
    the last good sample) when the state blows up; observers are not closed here. Raises
    RunTooLong (before the first sample) for a run that cannot be done (check_run_length).
    """
    steps_total = check_run_length(duration, world.dt, output_every, world.critical.dt)
    per_sample = max(1, int(round(output_every / world.dt)))
    wall0 = time.perf_counter()
    first, _ = _take_sample(world)
    for obs in observers:
        obs.on_sample(first)
    e0 = first.energy
    lowest_potential = e0["potential"]
    drift = 0.0
    last_energy = first.energy
    samples = 1
    status = "completed"
    d = world.__dict__  # attribute reads on a data-oriented World cost a microsecond each
    step_and_snapshot, raise_overflow = world.step_and_snapshot, world.raise_overflow
    # a small World packs many samples per launch (World.step_and_snapshots: the same samples,
    # and the observers see each in turn; none reads the World itself). When the stop rule ends
    # the run at a sample before the launch's last, the World goes back to its state before the
    # launch and takes the same steps again up to that sample: it ends where one launch per
    # sample would have left it, bit for bit. That needs World.state/load_state, whose kernels
    # take a fresh process ~2 s to compile: a World's first run with a stop rule (a `tdem run`)
    # keeps one launch per sample, its later ones (a sweep's) pack many.
    per_launch = world.intervals_per_launch(per_sample)
    if stop is not None:
        if world not in _RAN_WITH_STOP:
            per_launch = 1
        _RAN_WITH_STOP.add(world)
    # observers that take a launch's samples as arrays get them so (no Sample per sample)
    together = (stop is None and per_launch > 1 and bool(observers)
                and all(hasattr(obs, "on_samples") for obs in observers))
    while d["step_count"] < steps_total:
        # a serial world runs the whole interval in one launch; it stops early only at a
        # non-finite state, which the check below then reports
        left = steps_total - d["step_count"]
        if together and left >= 2 * per_sample:
            for arrays in world.step_and_sample_arrays(per_sample, min(left // per_sample, per_launch)):
                n, lowest_potential, drift, energy = _take_arrays(world, arrays, observers, first, lowest_potential,
                                                                  drift)
                samples += n
                last_energy = energy
                if progress is not None:
                    progress(float(arrays["step"][-1] * d["dt"]), duration)
            continue
        before = None
        if per_launch > 1 and left >= 2 * per_sample:  # (one launch's samples at a time)
            if stop is not None:
                before = world.state()
            snaps = world.step_and_snapshots(per_sample, min(left // per_sample, per_launch))
        else:
            snaps = [step_and_snapshot(min(per_sample, left))[1]]
        stopped = False
        for j, snap in enumerate(snaps):
            sample, snap = _take_sample(world, snap)
            raise_overflow(snap["overflow"])
            lowest_potential = min(lowest_potential, sample.energy["potential"])
            problem = _check_sample(sample, snap["max_overlap_ratio"], first, lowest_potential, snap["finite"])
            if problem is not None:
                _back_to(world, before, per_sample, j, len(snaps))
                raise Diverged(sample.time, sample.step, world.dt, world.critical.dt, problem)
            drift = max(drift, abs(sample.energy["total"] - e0["total"]))
            for obs in observers:
                obs.on_sample(sample)
            samples += 1
            last_energy = sample.energy
            if progress is not None:
                progress(sample.time, duration)
            if stop is not None and stop(sample):
                stopped = True
                _back_to(world, before, per_sample, j, len(snaps))
                break
        if stopped:
            break
    return RunResult(world.step_count, world.time, time.perf_counter() - wall0, samples, status,
                     e0, last_energy, drift, int(world.impacts.lost[None]))


def _take_arrays(world, arrays: dict, observers, first: Sample, lowest_potential: float, drift: float):
    """A launch's samples (World.step_and_sample_arrays) checked as the run loop checks each
    and given to the observers' on_samples: the good ones before the first that overflowed a
    list (CapacityError) or is bad (Diverged, raised after the observers had them). Returns
    (samples, lowest potential, energy drift, the last one's energy dict)."""
    d = world.__dict__
    n = len(arrays["step"])
    times = arrays["step"] * d["dt"]
    energy = world.energy_from_terms(arrays["energy_terms"].T)  # (each entry an array over the samples)
    lowest = np.fmin.accumulate(np.fmin(energy["potential"], lowest_potential))  # (min() of each in turn)
    good, problem = n, None  # the samples before the first that overflowed or is bad
    overflow = np.flatnonzero(arrays["overflow"])
    if len(overflow):
        good = int(overflow[0])
    for j in np.flatnonzero(_suspects(arrays, energy["total"], first, lowest)[:good]):
        j = int(j)
        problem = _check_sample(_sample_at(arrays, times, energy, j), float(arrays["max_overlap_ratio"][j]), first,
                                float(lowest[j]), bool(arrays["finite"][j]))
        if problem is not None:
            good = j
            break
    if good:
        batch = SampleArrays.of(arrays, times, good)
        for obs in observers:
            obs.on_samples(batch)
    if problem is not None:
        raise Diverged(float(times[good]), int(arrays["step"][good]), world.dt, world.critical.dt, problem)
    if good < n:
        world.raise_overflow(int(arrays["overflow"][good]))
    drift = float(np.fmax.reduce(np.abs(energy["total"] - first.energy["total"]), initial=drift))
    last = {k: float(v[-1]) for k, v in energy.items()}
    return n, float(lowest[-1]), drift, last


def _sample_at(arrays: dict, times, energy: dict, j: int) -> Sample:
    """Sample j of a launch's arrays (for _check_sample's verdict)."""
    b = arrays["bodies"][j]
    end = arrays["impact_end"]
    impacts = arrays["impacts"][int(end[j - 1]) if j else 0:int(end[j])]
    return Sample(float(times[j]), int(arrays["step"][j]), b[:, 0:3], b[:, 3:7], b[:, 7:10], b[:, 10:13],
                  {k: float(v[j]) for k, v in energy.items()}, int(arrays["contacts"][j]), impacts,
                  peak_speed=b[:, 13], peak_speed_time=b[:, 14], peak_kinetic=b[:, 15],
                  pair_contact=arrays["pair_contact"][j])
