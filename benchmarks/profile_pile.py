"""Where a step of the dense pile (bench_pile.py) spends its time: each phase of World._advance
run as a kernel of its own over the spheres, from one stored state of the settled pile.

    python benchmarks/profile_pile.py                    # 10k spheres, one thread
    python benchmarks/profile_pile.py --spheres 1000 --repeat 50

Prints CPU nanoseconds per sphere (process time, so other jobs on the machine count less than in
wall time) of: the whole step (World.step(1): the World's own kernel, one step per launch), the
pair pass (World._pair_contacts), the facet contacts with the partner gather
(World._facet_contacts), placing the spheres from the body poses with the displacement watch, and
a rebuild of the lists (World._rebuild). Before each phase the stored
state is loaded again, so every phase sees the same pile. The phases are timed apart, so their
sum need not equal the step (which also integrates the bodies).
"""


import argparse
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))
import bench_pile as bp  # noqa: E402
import pile_common as pc  # noqa: E402
from phase_timing import cpu_seconds_per_launch, load_stored, phase_kernels  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spheres", type=int, default=10000)
    ap.add_argument("--repeat", type=int, default=30, help="launches of each phase per timing")
    ap.add_argument("--warmup", type=int, default=None, help="steps before (default: until dense)")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args(argv)

    import tdem
    from tdem import backend

    # (called from a process that runs Taichi already, a test: its threads are kept)
    tdem.init("cpu", threads=None if backend.current_arch() else args.threads)
    case = pc.pile(args.spheres)
    world = tdem.World(bp.build_model(case), dt=case["dt"])
    world.step(args.warmup if args.warmup is not None else pc.warmup_steps(case))
    world.check()
    stored = world.state()

    def step():
        world.step(1)  # the World's own many-steps kernel, one step per launch (~10 us of launch)

    kernels = phase_kernels(world)
    phases = {"step": step, "pair pass": kernels["sphere pairs"],
              "facets + gather": kernels["facets + partner sums"], "bodies": kernels["bodies"], "place spheres": kernels["place spheres"],
              "rebuild": world._rebuild}

    def per_sphere_ns(kernel) -> float:
        return cpu_seconds_per_launch(world, stored, kernel, args.repeat) / world.S * 1e9

    stats = world.grid.stats()
    print(f"{world.S} spheres, {stats['pairs'] / world.S:.2f} listed pairs and "
          f"{world.pair_contact_count.to_numpy()[:world.S].sum() / world.S:.2f} pair contacts per sphere")
    for name, kernel in phases.items():
        print(f"{name:16s} {per_sphere_ns(kernel):8.1f} ns per sphere", flush=True)
    load_stored(world, stored)
    return 0


if __name__ == "__main__":
    sys.exit(main())
