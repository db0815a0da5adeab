"""Cost of the Rerun recording: run time with and without it, and its size.

    python benchmarks/bench_recording.py [SCENARIO.yaml] [--set key=value ...] [--repeat 2] [--wires 20000]

For the scenario (default: scenarios/highwall_rockfall.yaml) it runs `tdem run` in-process with and
without the recording (after one short warm-up run that pays Taichi's compile), alternating, and
reports per mode the best wall time of the run loop; the time spent inside the recording observer
itself (timed directly, less noisy than the difference); the overhead as a percentage of the run
without recording; and the recording's size in MB per simulated second.

`--wires N` also measures the drapery layer alone with a synthetic mesh of about N wires (the engine's
drapery scenario is not there yet): the cost of `Recording.log_drapery` per call and the size of a
10 s recording at the default drapery frame interval, so one can judge whether such a run stays
reviewable.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


class _Timed:
    """Wraps tdem.app.cli.RecordingObserver, adding up the wall time spent in it."""

    spent = 0.0

    def __init__(self, base):
        self.base = base

    def __call__(self, *args, **kwargs):
        t0 = time.perf_counter()
        obs = self.base(*args, **kwargs)
        _Timed.spent += time.perf_counter() - t0
        on_sample, close = obs.on_sample, obs.close

        def timed_sample(s):
            t = time.perf_counter()
            on_sample(s)
            _Timed.spent += time.perf_counter() - t

        def timed_close():
            t = time.perf_counter()
            close()
            _Timed.spent += time.perf_counter() - t

        obs.on_sample, obs.close = timed_sample, timed_close
        return obs


def bench_scenario(scenario: str, overrides: list[str], repeat: int) -> None:
    from tdem.app import cli
    import viz.observer

    cli.RecordingObserver = _Timed(cli.RecordingObserver)
    tmp = Path(tempfile.mkdtemp(prefix="bench_recording_"))
    cli.run_scenario(scenario, tmp / "warmup", [*overrides, "duration=0.05"], quiet=True)  # compile once
    best = {True: None, False: None}
    for k in range(repeat):
        for rec in (False, True):
            _Timed.spent = 0.0
            out = tmp / f"run{k}_{int(rec)}"
            o = cli.run_scenario(scenario, out, overrides, recording=rec, quiet=True)
            s = o.summary
            size = (out / "recording.rrd").stat().st_size if rec else 0
            row = dict(wall=s["wall_time"], spent=_Timed.spent, sim=s["simulated_time"], samples=s["samples"],
                       size=size, steps=s["steps"])
            if best[rec] is None or row["wall"] < best[rec]["wall"]:
                best[rec] = row
    off, on = best[False], best[True]
    print(f"scenario {scenario} {' '.join(overrides)}")
    print(f"  {on['steps']} steps, {on['sim']:.2f} s simulated, {on['samples']} samples "
          f"(best of {repeat} runs each)\n")
    print(f"  {'mode':<22}{'run loop [s]':>14}{'in recorder [s]':>17}{'size [MB]':>11}{'MB / sim s':>12}")
    print(f"  {'--no-recording':<22}{off['wall']:>14.3f}{'-':>17}{'-':>11}{'-':>12}")
    print(f"  {'recording':<22}{on['wall']:>14.3f}{on['spent']:>17.3f}{on['size'] / 1e6:>11.3f}"
          f"{on['size'] / 1e6 / on['sim']:>12.4f}")
    print(f"\n  overhead: {100 * on['spent'] / off['wall']:.1f} % (time in the recorder / run without it); "
          f"{100 * (on['wall'] - off['wall']) / off['wall']:+.1f} % (difference of the best wall times)")
    print(f"  a 10 s run: {10 * on['size'] / 1e6 / on['sim']:.2f} MB")


def bench_drapery(n_wires: int, duration: float = 10.0, output_every: float = 0.01, keep: str | None = None) -> None:
    """Synthetic drapery: a square grid of nodes (~2 wires per node), anchored along one edge. ``keep``:
    also copy the recording there (e.g. for benchmarks/viewer_check.py)."""
    from tdem.model import Model
    from viz.recording import Recording

    side = max(2, int(round(np.sqrt(n_wires / 2))))
    xs = np.arange(side) * 0.08
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    nodes0 = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    ids = np.arange(X.size).reshape(side, side)
    wires = np.vstack([np.column_stack([ids[:-1].ravel(), ids[1:].ravel()]),
                       np.column_stack([ids[:, :-1].ravel(), ids[:, 1:].ravel()])])
    anchors = ids[:, -1]
    model = Model(group_names=["block"], group_local_damping=[0.0], contact_laws={}, body_names=["b"],
                  body_mass=[1.0], body_principal_inertia=[[1, 1, 1]], body_position=[[0, 0, 1]],
                  body_orientation=[[1, 0, 0, 0]], body_velocity=[[0, 0, 0]], body_angular_velocity=[[0, 0, 0]],
                  body_group=[0], body_fixed=[0], body_sphere_start=[0], body_sphere_count=[1], sphere_body=[0],
                  sphere_offset=[[0, 0, 0]], sphere_radius=[0.1], vertices=np.zeros((0, 3)),
                  facets=np.zeros((0, 3)), facet_group=[])
    rng = np.random.default_rng(1)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "drapery.rrd"
        rec = Recording(path, model, drapery=True)
        rec.log_drapery_static(anchors, nodes0)
        n = int(round(duration / output_every))
        spent = 0.0
        broken = np.zeros(len(wires), bool)
        for k in range(n):
            t = k * output_every
            nodes = nodes0 + 0.01 * rng.standard_normal(nodes0.shape)
            ratio = rng.random(len(wires))
            if k % 100 == 99:
                broken[rng.integers(len(wires))] = True
            forces = rng.standard_normal((anchors.size, 3)) * 1e3
            t0 = time.perf_counter()
            rec.log_drapery(t, 100 * k, nodes, wires, ratio, broken, forces)
            spent += time.perf_counter() - t0
        t0 = time.perf_counter()
        rec.close()
        spent += time.perf_counter() - t0
        size = os.path.getsize(path)
        if keep:
            shutil.copyfile(path, keep)
    print(f"\nsynthetic drapery: {len(wires)} wires, {nodes0.shape[0]} nodes, {anchors.size} anchors, "
          f"{duration:g} s at output.every {output_every:g} s, geometry every {rec.drapery_interval(len(wires)):g} s")
    print(f"  recorder time {spent:.2f} s in all ({1e3 * spent / n:.2f} ms per sample), "
          f"recording {size / 1e6:.1f} MB ({size / 1e6 / duration:.2f} MB / sim s)")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("scenario", nargs="?", default=str(ROOT / "scenarios" / "highwall_rockfall.yaml"))
    p.add_argument("--set", action="append", default=[], metavar="KEY.PATH=VALUE")
    p.add_argument("--repeat", type=int, default=2)
    p.add_argument("--wires", type=int, default=0, help="also time a synthetic drapery of about N wires")
    p.add_argument("--keep", metavar="RRD", help="keep the synthetic drapery's recording at this path")
    p.add_argument("--no-scenario", action="store_true", help="skip the scenario runs (with --wires)")
    a = p.parse_args()
    import tdem

    tdem.init("cpu")
    if not a.no_scenario:
        bench_scenario(a.scenario, a.set, a.repeat)
    if a.wires:
        bench_drapery(a.wires, keep=a.keep)


if __name__ == "__main__":
    main()
