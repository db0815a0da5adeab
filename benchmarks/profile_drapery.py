"""Where a step of a drapery World spends its time: each phase of World._advance run as a kernel
of its own, from one stored state of the installed mesh (the main job's by default).

    python benchmarks/profile_drapery.py                                   # the main job's mesh
    python benchmarks/profile_drapery.py --scenario scenarios/verification/drapery_small.yaml
    python benchmarks/profile_drapery.py --no-install --warmup 200         # the mesh as laid

The mesh is installed as `tdem run` installs it (settled under gravity, the blocks held; from the
installation cache when it holds this mesh), or with --no-install stepped --warmup steps from
where it was laid. Prints CPU microseconds per launch (process time) of: the whole step
(World.step(1), one step per launch), 100 steps in one launch (World.step(100), per step), and
the phases as World._advance runs them: the sphere-pair pass, the facet contacts with the
partner sums, the block-wire contacts, the wires' tensions, the wire-slope (edge) contacts,
placing the spheres with the displacement watch, and a rebuild of the lists; then the rebuilds
in --steps steps. Before each phase the stored state is loaded again, so every phase sees the
same mesh; the phases are timed apart, so their sum need not equal the step (which also sums
the loads on the bodies and integrates them). Not run by the test suite: its own phase kernels
and a drapery World take ~20 s of CPU to compile (the suite runs profile_pile.py).
"""

import argparse
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(ROOT))
from phase_timing import cpu_seconds_per_launch, load_stored, phase_kernels  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "highwall_drapery.yaml"))
    ap.add_argument("--repeat", type=int, default=200, help="launches of each phase per timing")
    ap.add_argument("--steps", type=int, default=2000, help="steps of the rebuild count")
    ap.add_argument("--no-install", action="store_true", help="step the mesh as laid instead")
    ap.add_argument("--warmup", type=int, default=0, help="steps before the timing")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args(argv)

    import tdem
    from tdem.app.assembly import assemble

    tdem.init("cpu", threads=args.threads)
    t0 = time.process_time()
    a = assemble(Path(args.scenario), arch=None)  # the one path every command takes: World, effects
    built = time.process_time() - t0
    w = a.world
    if not a.has_drapery:
        print(f"{args.scenario}: no drapery", file=sys.stderr)
        return 2
    if not args.no_install:
        r = a.install()  # as `tdem run` installs it (from the installation cache when it holds it)
        print("installed from the cache" if r.from_cache else f"installed: {r.steps} steps, {r.wall_time:.1f} s")
    w.step(args.warmup)
    w.check()
    stored = w.state()

    phases = {"step": (lambda: w.step(1), 1), "100 steps, per step": (lambda: w.step(100), 100)}
    phases.update({name: (kernel, 1) for name, kernel in phase_kernels(w).items()})
    phases["rebuild"] = (w._rebuild, 1)
    print(f"{args.scenario}: {w.B} bodies, {w.S} spheres, {w.W} wires, dt {w.dt:.3g} s, "
          f"assembled (World built) in {built:.1f} s of CPU; {args.threads} thread(s), serial={w.serial}")
    for name, (kernel, per) in phases.items():
        seconds = cpu_seconds_per_launch(w, stored, kernel, max(1, args.repeat // per))
        print(f"{name:24s} {seconds / per * 1e6:9.1f} us", flush=True)
    load_stored(w, stored)
    before = w.grid.stats()["rebuilds"]
    t = time.process_time()
    w.step(args.steps)
    spent = time.process_time() - t
    print(f"{args.steps} steps from the stored state: {spent / args.steps * 1e6:.1f} us per step, "
          f"{w.grid.stats()['rebuilds'] - before} rebuilds")
    return 0


if __name__ == "__main__":
    sys.exit(main())
