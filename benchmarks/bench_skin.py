"""What the Verlet skin costs: the dense pile of bench_pile.py stepped at several skins, falling and
settled, in one World, the skins alternating round after round.

    python benchmarks/bench_skin.py                              # 10k spheres; skins 0.4, 0.2, 0.1, 0.05, 0.03 r
    python benchmarks/bench_skin.py --spheres 1000 --rounds 3 --skins 0.2,0.05
    python benchmarks/bench_skin.py --json skin.json

A wider skin lists more pairs that do not touch (each read and tested every step) and trips the
displacement watch later (fewer rebuilds). The World is built once with the widest skin of
``--skins`` (its cells and the facets' bins are made for it; where the widest is the default,
tdem.world.DEFAULT_SKIN, the World of ``tdem.World(model)``); each narrower skin is loaded into
the same fields (Broadphase.load_geometry) and the run started again from the same state, so the
skins share the compiled kernels. Per skin and round: the fall from the loose lattice (pile_common's
warm-up, less 10 steps) and ``--steps`` steps of the settled pile from the state the widest
skin's first fall left, in nanoseconds of wall time per sphere-step; the rebuilds of each, the
pairs listed per sphere at the end, and whether the final state (positions, velocities, angular
velocities, energies) is bit for bit the widest skin's: a listed pair apart adds nothing and each
touching pair is listed at every skin, so it should be. The table keeps each skin's fastest round.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))
import bench_pile as bp  # noqa: E402
import pile_common as pc  # noqa: E402


def _state(world) -> np.ndarray:
    s = world.body_state()
    e = world.energy()
    return np.concatenate([s["position"].ravel(), s["velocity"].ravel(), s["angular_velocity"].ravel(),
                           [e[k] for k in sorted(e)]])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spheres", type=int, default=10000)
    ap.add_argument("--skins", default="0.4,0.2,0.1,0.05,0.03",
                    help="comma-separated skins over the sphere radius")
    ap.add_argument("--steps", type=int, default=2000, help="timed steps of the settled pile")
    ap.add_argument("--fall", type=int, default=None,
                    help="steps of the fall (default: pile_common's warm-up, until the pile is dense)")
    ap.add_argument("--rounds", type=int, default=2, help="rounds over the skins; the fastest is kept")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = ap.parse_args(argv)
    skins = [float(x) for x in args.skins.split(",") if x.strip()]
    if not skins or min(skins) <= 0:
        ap.error("--skins: positive numbers, e.g. 0.2,0.05")

    import taichi as ti

    import tdem
    from tdem import backend
    from tdem.world import DEFAULT_SKIN

    # (called from a process that runs Taichi already, a test: its threads are kept)
    tdem.init("cpu", threads=None if backend.current_arch() else args.threads)
    case = pc.pile(args.spheres)
    r = case["radius"]
    widest = max(skins)
    model = bp.build_model(case)
    world = tdem.World(model, dt=case["dt"], skin=None if widest == DEFAULT_SKIN else widest * r)
    grid = world.grid
    fall = args.fall if args.fall is not None else pc.warmup_steps(case)
    world.step(10)  # (the compile)
    ti.sync()
    fall -= 10

    def use_skin(s: float) -> None:
        grid.load_geometry(model, grid.cell_size, s * r)
        world.reset()
        world.step(10)

    settled = reference = None
    rows = {s: dict(skin_over_radius=s, fall_ns=[], settled_ns=[], same_state=True) for s in skins}
    order = sorted(skins, reverse=True)  # the widest first: its first fall gives the settled start
    for rnd in range(args.rounds):
        for s in order:
            row = rows[s]
            use_skin(s)
            r0 = grid.stats()["rebuilds"]
            t0 = time.perf_counter()
            world.step(fall)
            ti.sync()
            row["fall_ns"].append((time.perf_counter() - t0) / fall / world.S * 1e9)
            row["fall_rebuilds"] = grid.stats()["rebuilds"] - r0
            fell = _state(world)
            if settled is None:
                settled = world.state()
            world.load_state(settled)
            world.place_spheres_and_rebuild()
            r0 = grid.stats()["rebuilds"]
            t0 = time.perf_counter()
            world.step(args.steps)
            ti.sync()
            row["settled_ns"].append((time.perf_counter() - t0) / args.steps / world.S * 1e9)
            row["settled_rebuilds"] = grid.stats()["rebuilds"] - r0
            row["listed_pairs"] = grid.stats()["pairs"] / world.S
            done = np.concatenate([fell, _state(world)])
            if reference is None:
                reference = done
            row["same_state"] = row["same_state"] and bool(np.array_equal(done, reference))
            print(f"# round {rnd + 1} skin {s:g} r: fall {row['fall_ns'][-1]:.1f} ns ({row['fall_rebuilds']} "
                  f"rebuilds), settled {row['settled_ns'][-1]:.1f} ns ({row['settled_rebuilds']} rebuilds)",
                  flush=True)
    world.check()

    print(f"{world.S} spheres, {fall + 10} steps of the fall, {args.steps} of the settled pile, "
          f"{args.rounds} rounds, one World built with skin {widest:g} r (cells {grid.cell_size / r:.2f} r)")
    print("skin / r | fall ns/sphere-step | fall: steps per rebuild | settled ns/sphere-step | "
          "settled: steps per rebuild | listed pairs / sphere | same state bit for bit")
    print("-------- | ------------------- | ----------------------- | ---------------------- | "
          "-------------------------- | --------------------- | ----------------------")
    out = []
    for s in order:
        row = rows[s]
        row["fall_ns_best"] = min(row["fall_ns"])
        row["settled_ns_best"] = min(row["settled_ns"])
        per_fall = fall / row["fall_rebuilds"] if row["fall_rebuilds"] else float("inf")
        per_settled = args.steps / row["settled_rebuilds"] if row["settled_rebuilds"] else float("inf")
        print(f"{s:g} | {row['fall_ns_best']:.1f} | {per_fall:.1f} | {row['settled_ns_best']:.1f} | "
              f"{per_settled:.1f} | {row['listed_pairs']:.3f} | {'yes' if row['same_state'] else 'NO'}")
        out.append(row)
    if args.json is not None:
        args.json.write_text(json.dumps({"spheres": world.S, "fall_steps": fall + 10, "steps": args.steps,
                                         "rounds": args.rounds, "skins": out}, indent=1))
    return 0 if all(row["same_state"] for row in out) else 1


if __name__ == "__main__":
    sys.exit(main())
