"""Runs with a stop rule on one World, many samples per launch against one launch per sample.

    python benchmarks/bench_stop_rule.py                       # the highwall block, 10 runs x 3
    python benchmarks/bench_stop_rule.py --scenario scenarios/highwall_rockfall.yaml --runs 20

A sweep, a Monte Carlo script or any loop of `assemble(...).run(...)` on one World runs it again
and again with the scenario's stop rule (every block at rest, past a gauge or out of the domain).
From a World's second such run on, `tdem.simulation.run` packs up to 64 samples in one launch
and, where the rule stops the run at a sample inside a launch, puts the World back to its state
before the launch and steps again to that sample (its first run keeps one launch per sample:
the going back needs World.state/load_state, whose kernels a fresh process compiles). This
benchmark builds the scenario's World once, runs it once (compile) and twice more, then
alternates `--repeat` times between `--runs` runs packed many per launch and `--runs` runs with
one launch per sample (`World.intervals_per_launch` forced to 1), each run from `World.reset`
with the monitors of `tdem run` (no files). Prints ms per run (wall clock) of each and whether
both end with the same steps and the same final body state, bit for bit. tdem only.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "highwall_rockfall.yaml"))
    ap.add_argument("--runs", type=int, default=10, help="runs per timing (default 10)")
    ap.add_argument("--repeat", type=int, default=3, help="alternations (default 3)")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args(argv)

    import tdem
    from tdem import backend
    from tdem.app import assemble

    backend.init("cpu", threads=args.threads)
    a = assemble(args.scenario)
    a.install()
    world = a.world

    def runs(n: int):
        t0 = time.perf_counter()
        for _ in range(n):
            world.reset()
            obs = a.monitors(None, recording=False)
            result = a.run(obs.all, stop=obs.stop)
        state = world.body_state()
        return (time.perf_counter() - t0) / n, result.steps, np.concatenate([state[k].ravel() for k in sorted(state)])

    runs(3)  # compile, the World's first run with a stop rule, and the state kernels
    packed_per_launch = world.intervals_per_launch
    print(f"{Path(args.scenario).name}: {world.B} bodies, {world.S} spheres; {args.runs} runs per timing, "
          f"{world.intervals_per_launch(max(1, int(round(a.compiled.output_every / world.dt))))} samples per launch")
    print("| repeat | many per launch [ms/run] | one per sample [ms/run] | ratio | steps | same end |")
    print("|---|---|---|---|---|---|")
    for k in range(args.repeat):
        tdem.World.intervals_per_launch = packed_per_launch.__func__
        many = runs(args.runs)
        tdem.World.intervals_per_launch = lambda self, n: 1
        one = runs(args.runs)
        tdem.World.intervals_per_launch = packed_per_launch.__func__
        same = many[1] == one[1] and np.array_equal(many[2], one[2])
        print(f"| {k + 1} | {many[0] * 1e3:.1f} | {one[0] * 1e3:.1f} | {one[0] / many[0]:.2f} | {many[1]} | "
              f"{'yes' if same else 'NO'} |")
        if not same:
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
