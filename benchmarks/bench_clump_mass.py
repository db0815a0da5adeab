"""Cost of the mass properties of a clump (dsl.geometry.clumps.union_mass_properties: volume,
centre of mass and inertia tensor of a union of overlapping spheres), which `dsl.compile` pays for
every clump block. Was a wall-clock assertion in the tests (20 spheres under 1 s).

    python benchmarks/bench_clump_mass.py                 # 5, 20, 50 random spheres
    python benchmarks/bench_clump_mass.py --sizes 20 --repeat 5

Spheres: centres uniform in [-0.3, 0.3]^3 m, radii uniform in [0.08, 0.15] m, seed 3; the fastest of
--repeat runs is printed.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from dsl.geometry.clumps import union_mass_properties  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="5,20,50")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    print("spheres | time [s] | volume [m^3]")
    print("------- | -------- | ------------")
    for n in (int(v) for v in args.sizes.split(",")):
        rng = np.random.default_rng(3)
        spheres = np.column_stack([rng.uniform(-0.3, 0.3, (n, 3)), rng.uniform(0.08, 0.15, n)])
        best = float("inf")
        for _ in range(max(1, args.repeat)):
            t0 = time.perf_counter()
            props = union_mass_properties(spheres)
            best = min(best, time.perf_counter() - t0)
        print(f"{n} | {best:.3f} | {props.volume:.5f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
