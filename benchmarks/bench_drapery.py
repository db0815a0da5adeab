"""Drapery speed: wire-node-steps per second, and what 10 s of simulated time costs.

Cases:
- `default`: scenarios/highwall_drapery.yaml as shipped (coarse equivalent square mesh);
- `real-20x20`: a 20 m x 20 m panel of real 8x10 double-twisted hexagonal mesh (D = 0.08 m,
  H = 0.10 m, 2.7 mm wire) over a 20 m, 72 deg highwall.

For each: node and wire counts, dt, the measured node-steps/s over `--steps` steps (after Taichi's
compile and a warm-up), and the wall time that 10 s of simulated time would take at that rate.
The mesh is not installed first (installation is the same stepping).

    python benchmarks/bench_drapery.py [--cases default,real-20x20] [--steps 200] [--arch cpu]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import dsl  # noqa: E402
import tdem  # noqa: E402

SCENARIO = ROOT / "scenarios" / "highwall_drapery.yaml"
REAL = [
    "slope.generate.height=20", "slope.generate.width=24", "slope.generate.benches=[]",
    "slope.generate.facet_size=2.0", "drapery.pattern=hexagonal", "drapery.opening=0.08",
    "drapery.mesh_height=0.10", "drapery.twist_length=0.03", "drapery.wire.diameter=2.7e-3",
    "drapery.cover.width=20", "drapery.cover.top_x=-1.0", "drapery.node_radius=0.01",
    "drapery.offset=0.02", "blocks.0.release.position=[0.845, 0, 19.35]",
    # the real mesh's own wires (the shipped scenario's wires follow the whole panel's curve)
    "drapery.wire.curve_units=stress",
    "drapery.wire.curve=[[0.0019,2.5e8],[0.0192,3.22e8],[0.05,3.83e8],[0.35,5.66e8]]",
]
CASES = {"default": [], "real-20x20": REAL}


def run_case(name: str, overrides: list[str], steps: int) -> dict:
    t0 = time.perf_counter()
    compiled = dsl.compile(dsl.load(SCENARIO, overrides=overrides))
    t_compile = time.perf_counter() - t0
    model = compiled.model
    nodes = len(compiled.drapery["nodes"])
    t0 = time.perf_counter()
    world = tdem.World(model, safety=compiled.safety or 0.2)
    world.step(10)  # Taichi compile + first steps
    t_setup = time.perf_counter() - t0
    world.step(max(10, steps // 10))  # warm-up
    t0 = time.perf_counter()
    world.step(steps)
    wall = time.perf_counter() - t0
    rate = nodes * steps / wall
    return dict(case=name, nodes=nodes, wires=model.wire_count, dt=world.dt, steps=steps, wall=wall,
                node_steps_per_s=rate, wire_steps_per_s=model.wire_count * steps / wall,
                wall_for_10s=wall / steps * (10.0 / world.dt), compile_s=t_compile, setup_s=t_setup,
                parallel=not world.serial)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", default="default,real-20x20")
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--arch", default="cpu")
    args = p.parse_args(argv)
    tdem.init(args.arch)
    rows = [run_case(c, CASES[c], args.steps) for c in args.cases.split(",")]
    print()
    print("case | nodes | wires | dt [s] | node-steps/s | wire-steps/s | 10 s simulated takes | parallel")
    print("---- | ----- | ----- | ------ | ------------ | ------------ | -------------------- | --------")
    for r in rows:
        hours = r["wall_for_10s"] / 3600
        print(f"{r['case']} | {r['nodes']} | {r['wires']} | {r['dt']:.3g} | {r['node_steps_per_s']:.3g} | "
              f"{r['wire_steps_per_s']:.3g} | {hours:.2f} h ({r['wall_for_10s']:.0f} s) | {r['parallel']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
