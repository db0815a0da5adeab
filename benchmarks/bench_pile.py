"""Dense settling pile: tdem throughput in sphere-steps per second, against YADE when installed.

    python benchmarks/bench_pile.py                  # 1k, 10k and 100k spheres
    python benchmarks/bench_pile.py --quick          # 1k only
    python benchmarks/bench_pile.py --sizes 1000,10000 --steps 2000 --threads 2
    python benchmarks/bench_pile.py --engine yade    # YADE only (no Taichi needed)
    python benchmarks/bench_pile.py --sizes 100000 --yade-start tdem   # YADE from tdem's settled pile
    python benchmarks/bench_pile.py --sizes 10000 --yade-start tdem --bare   # and the bare kernel
    python benchmarks/bench_pile.py --sizes 10000 --engine tdem --bare --bare-features law,books+law
    python benchmarks/bench_pile.py --sizes 10000 --engine tdem --order random   # shuffled; sorted: then by cell

The case (benchmarks/pile_common.py) is the same for both codes: equal spheres r = 1 cm, 2650 kg/m^3,
from a loose jittered cubic lattice into an open box of 10 facets, linear k_n = 1e5 N/m,
k_t = 0.3 k_n, friction 30 deg, restitution 0.5 (normal dashpot), no local damping, the same fixed
dt. Each code first runs the warm-up (until the pile is dense; this also absorbs Taichi's JIT
compile), then runs `--steps` steps `--repeat` times; the fastest repeat is reported. With
`--yade-start tdem` YADE starts instead from tdem's pile as it is after tdem's warm-up (positions and
velocities) and runs `--yade-settle` steps before its timing, so both codes time the same dense pile
without YADE settling it itself (hours at 100k spheres).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))
import pile_common as pc  # noqa: E402


def build_model(case: dict):
    """The pile as a tdem Model: one body per sphere, groups 'grain' and 'wall'."""
    from tdem.model import ContactLaw, Model

    n, r, m = case["n"], case["radius"], case["mass"]
    law = ContactLaw(
        normal_stiffness=case["kn"],
        tangential_stiffness=case["kt"],
        friction_coefficient=math.tan(math.radians(case["friction_deg"])),
        damping_ratio=case["damping_ratio"],
    )
    idx = np.arange(n)
    return Model(
        group_names=["grain", "wall"],
        group_local_damping=[0.0, 0.0],
        contact_laws={(0, 0): law, (0, 1): law},
        body_names=[f"g{i}" for i in range(n)],
        body_mass=np.full(n, m),
        body_principal_inertia=np.full((n, 3), 0.4 * m * r * r),
        body_position=case["centres"],
        body_orientation=np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)),
        body_velocity=np.zeros((n, 3)),
        body_angular_velocity=np.zeros((n, 3)),
        body_group=np.zeros(n, np.int32),
        body_fixed=np.zeros(n, np.int32),
        body_sphere_start=idx,
        body_sphere_count=np.ones(n, np.int32),
        sphere_body=idx,
        sphere_offset=np.zeros((n, 3)),
        sphere_radius=np.full(n, r),
        vertices=case["box_vertices"],
        facets=case["box_triangles"],
        facet_group=np.ones(len(case["box_triangles"]), np.int32),
        gravity=case["gravity"],
    )


# Bytes of field entries one step reads or writes (an f64 counts 8 B, an i32 4 B, each access once;
# caches are not modelled), for one-sphere bodies, from the loops of tdem.world.World._advance:
TRAFFIC_PER_SPHERE = (
    220    # _pair_contacts: the sphere and its body (body, pos, radius, group, pose, velocities, mass,
           # row bounds), its books written (force, torque, elastic; works read and written)
    + 288  # _facet_contacts: the same sphere and body again, slot counts, books read and written
    + 408  # the body loop: sphere force and torque, load, impacts flag, the integration (pose,
           # velocity, quaternion, angular momentum and velocity, inverse inertia, mass, group,
           # damping), peaks
    + 132  # placing the sphere from the pose, its displacement since the last build
)
TRAFFIC_PER_LISTED_PAIR = 108 + 52  # partner, its position and radius, the record's spring, force
#                                     and point written; the partner's gather (index, force, point)
TRAFFIC_PER_PAIR_CONTACT = 160  # the partner's body (velocities, pose, mass, group, fixed), the
#                                 stored spring read, the law's coefficients
# A serial World (one thread) writes no contact point and has no gather: the owner adds each
# contact's force and torque to the partner's sums, which the partner reads and zeroes.
SERIAL_TRAFFIC_PER_LISTED_PAIR = 84  # partner, its position and radius, spring and force written
SERIAL_TRAFFIC_PER_PAIR_CONTACT = 160 + 96  # as above, and the partner's sums read and written
# It also takes each sphere's pairs and facets in one pass (World._sphere_contacts): the sphere and
# its body are read once (not 120 B again), and its books stay in registers between the two (the
# pair part writes only its count: 88 B of books not written there and 56 B not read back).
ONE_PASS_SAVING = 120 + 88 + 56 + 8  # (and the row bounds' 8 B read once)
SERIAL_TRAFFIC_PER_SPHERE = TRAFFIC_PER_SPHERE + 96 - ONE_PASS_SAVING  # its own sums read and zeroed
TRAFFIC_PER_LISTED_FACET = 88  # the facet index and its three vertices
TRAFFIC_PER_FACET_CONTACT = 200  # key, point, history slots, spring read and written, normal


def traffic_per_sphere_step(world) -> dict:
    """Bytes of field traffic per sphere-step of `world` now, by the counts above."""
    S = world.S
    listed_pairs = world.grid.stats()["pairs"] / S
    pair_contacts = float(world.pair_contact_count.to_numpy()[:S].sum()) / S
    listed_facets = float(world.grid.facet_neighbour_count.to_numpy()[:S].sum()) / S
    facet_contacts = float(world.contact_facet_count.to_numpy()[:S].sum()) / S
    if world.partner_sums:  # one thread (a team gathers, as a parallel World)
        per_sphere, per_pair, per_contact = (SERIAL_TRAFFIC_PER_SPHERE, SERIAL_TRAFFIC_PER_LISTED_PAIR,
                                             SERIAL_TRAFFIC_PER_PAIR_CONTACT)
    else:
        per_sphere, per_pair, per_contact = TRAFFIC_PER_SPHERE, TRAFFIC_PER_LISTED_PAIR, TRAFFIC_PER_PAIR_CONTACT
    total = (per_sphere + per_pair * listed_pairs + per_contact * pair_contacts
             + TRAFFIC_PER_LISTED_FACET * listed_facets + TRAFFIC_PER_FACET_CONTACT * facet_contacts)
    return dict(bytes=total, listed_pairs=listed_pairs, pair_contacts=pair_contacts,
                listed_facets=listed_facets, facet_contacts=facet_contacts)


def copy_bandwidth(mbytes: int = 256, repeat: int = 5) -> float:
    """Memory bandwidth of one core [B/s]: a numpy copy of `mbytes` MB, read + written, best of
    `repeat` (the bound a memory-bound step would meet)."""
    a = np.ones(mbytes * 2 ** 20 // 8)
    b = np.empty_like(a)
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        np.copyto(b, a)
        best = min(best, time.perf_counter() - t0)
    return 2.0 * a.nbytes / best


def run_tdem(case: dict, steps: int, warmup: int, repeat: int, arch: str, threads: int | None,
             save_state: Path | None = None, cell_sort: str | None = None, batches=(),
             gpu_path: bool = False) -> dict:
    """tdem's run; with `save_state`, the spheres' state after the warm-up is written there (.npz:
    position, velocity, angular_velocity), for YADE to start from (--yade-start tdem); with
    `cell_sort` (a curve of tdem.cell_order.CURVES), the Model's bodies renumbered in that order of
    their cells first (tdem.cell_order.sorted_by_cell; the sort's time is in setup_s); with
    `batches` and a World with parallel loops (one launch per step: a GPU), after the timed
    repeats `repeat` more of each of those most steps per batch (World.max_steps_per_batch, one
    read back per batch), alternating; with `gpu_path`, the World takes a GPU's code path on any
    arch (tdem.backend.take_gpu_path)."""
    import taichi as ti

    import tdem
    from tdem import backend

    # (called from a process that runs Taichi already, a test: its threads are kept)
    tdem.init(arch=arch, threads=None if backend.current_arch() else threads)
    t0 = time.perf_counter()
    model = build_model(case)
    if cell_sort is not None:
        from tdem.cell_order import sorted_by_cell

        model = sorted_by_cell(model, curve=cell_sort).model
    previous = backend.on_gpu_path()
    backend.take_gpu_path(gpu_path or previous)
    try:
        world = tdem.World(model, dt=case["dt"])
    finally:
        backend.take_gpu_path(previous)
    setup_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    world.step(warmup)
    ti.sync()
    warm_s = time.perf_counter() - t0
    world.check()
    if save_state is not None:
        state = world.body_state()
        np.savez(save_state, position=state["position"], velocity=state["velocity"],
                 angular_velocity=state["angular_velocity"])
    c0 = world.contact_count()
    walls = []
    rebuilds = world.grid.stats()["rebuilds"]
    for _ in range(repeat):
        t0 = time.perf_counter()
        world.step(steps)
        ti.sync()
        walls.append(time.perf_counter() - t0)
    world.check()
    c1 = world.contact_count()
    wall = min(walls)
    by_batch = {}
    if batches and not world.serial:
        default = world.max_steps_per_batch
        for _ in range(repeat):
            for k in batches:
                world.max_steps_per_batch = int(k)
                t0 = time.perf_counter()
                world.step(steps)
                ti.sync()
                by_batch.setdefault(str(k), []).append(time.perf_counter() - t0)
        world.max_steps_per_batch = default
        world.check()
    n = case["n"]
    traffic = traffic_per_sphere_step(world)
    return dict(
        engine="tdem",
        arch=arch,
        threads=threads,
        spheres=n,
        steps=steps,
        warmup_steps=warmup,
        dt=world.dt,
        critical_dt=getattr(world, "critical_dt", None) or getattr(getattr(world, "critical", None), "dt", None),
        setup_s=setup_s,
        warmup_wall_s=warm_s,
        wall_s=wall,
        wall_s_all=walls,
        sphere_steps_per_s=n * steps / wall,
        contacts_start=c0,
        contacts_end=c1,
        contacts_per_s=0.5 * (c0 + c1) * steps / wall,
        kinetic_energy=float(world.energy()["kinetic"]),
        serial=world.serial,
        team=world.team,  # threads sharing each many-steps launch (1: one thread; tdem.World cpu_team)
        rebuilds_per_step=(world.grid.stats()["rebuilds"] - rebuilds) / ((1 + len(by_batch)) * repeat * steps),
        # most steps per batch (a World with parallel loops) -> sphere-steps/s, the fastest repeat
        by_batch={k: n * steps / min(v) for k, v in by_batch.items()},
        traffic=traffic,
        bytes_per_sphere_step=traffic["bytes"],
    )


def run_yade(n: int, steps: int, warmup: int, repeat: int, law: str, timeout: float | None,
             threads: int = 1, start: Path | None = None) -> dict:
    """YADE on `threads` threads (yade -jN; OMP_WAIT_POLICY=PASSIVE, so that idle threads sleep);
    from the state in `start` (.npz, see run_tdem) instead of the lattice when given."""
    yade = shutil.which("yade")
    if yade is None:
        raise FileNotFoundError("yade is not on PATH")
    cmd = [yade, f"-j{threads}", "-n", "-x", str(HERE / "yade_pile.py"), str(n), str(steps), str(warmup), law,
           str(repeat)]
    env = dict(os.environ, OMP_NUM_THREADS=str(threads), OMP_WAIT_POLICY="PASSIVE")
    env.pop("YADE_PILE_START", None)
    if start is not None:
        env["YADE_PILE_START"] = str(start)
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env, stdin=subprocess.DEVNULL)
    for line in reversed(proc.stdout.splitlines()):
        if line.startswith("YADE_PILE "):
            return json.loads(line[len("YADE_PILE "):])
    raise RuntimeError(f"YADE failed (rc {proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")


def _fmt(x, spec):
    return "-" if x is None else format(x, spec)


def print_table(rows: list[dict]) -> None:
    head = ("spheres", "steps", "wall [s]", "sphere-steps/s", "contacts", "contacts/s", "B/sphere-step",
            "of bandwidth", "YADE sph-steps/s", "YADE contacts", "YADE start", "tdem/YADE")
    print(" | ".join(head))
    print(" | ".join("-" * len(h) for h in head))
    for r in rows:
        t, y = r.get("tdem"), r.get("yade")
        ratio = t["sphere_steps_per_s"] / y["sphere_steps_per_s"] if t and y else None
        src = t or y
        print(" | ".join([
            f"{r['spheres']}",
            f"{src['steps']}",
            _fmt(t and t["wall_s"], ".3f"),
            _fmt(t and t["sphere_steps_per_s"], ".3e"),
            _fmt(t and t["contacts_end"], "d"),
            _fmt(t and t["contacts_per_s"], ".3e"),
            _fmt(t and t["bytes_per_sphere_step"], ".0f"),
            _fmt(t and t.get("bandwidth_fraction"), ".1%"),
            _fmt(y and y["sphere_steps_per_s"], ".3e"),
            _fmt(y and y["contacts_end"], "d"),
            _fmt(y and y.get("start", "lattice"), "s"),
            _fmt(ratio, ".2f"),
        ]))


def print_bare_table(rows: list[dict]) -> None:
    """tdem against the bare kernel (pile_bare.py) on the same pile, and both against YADE."""
    head = ("spheres", "bare kernel with", "sphere-steps/s", "contacts", "listed pairs", "rebuilds/step",
            "tdem / it", "it / YADE", "tdem / YADE")
    print(" | ".join(head))
    print(" | ".join("-" * len(h) for h in head))
    for r in rows:
        t, y = r.get("tdem"), r.get("yade")
        for b in r.get("bare", []):
            print(" | ".join([
                f"{r['spheres']}",
                "+".join(b["features"]) or "(nothing)",
                f"{b['sphere_steps_per_s']:.3e}",
                f"{b['contacts_end']}",
                f"{b['listed_pairs_per_sphere']:.2f}",
                f"{b['rebuilds_per_step']:.4f}",
                f"{t['sphere_steps_per_s'] / b['sphere_steps_per_s']:.2f}",
                _fmt(y and b["sphere_steps_per_s"] / y["sphere_steps_per_s"], ".2f"),
                _fmt(y and t["sphere_steps_per_s"] / y["sphere_steps_per_s"], ".2f"),
            ]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="1000,10000,100000", help="comma-separated sphere counts")
    ap.add_argument("--quick", action="store_true", help="1k spheres only")
    ap.add_argument("--steps", type=int, default=1000, help="timed steps per repeat")
    ap.add_argument("--repeat", type=int, default=3, help="timed repeats; the fastest is reported")
    ap.add_argument("--warmup", type=int, default=None,
                    help="warm-up steps (default: until the pile is dense, pile_common.settle_time)")
    ap.add_argument("--engine", choices=("both", "tdem", "yade"), default="both")
    ap.add_argument("--arch", default="cpu", help="tdem arch: cpu or cuda")
    ap.add_argument("--threads", type=int, default=1,
                    help="CPU threads of tdem and YADE (-jN; default 1; 0 = all cores)")
    ap.add_argument("--yade-law", choices=("viscel", "cundall"), default="viscel")
    ap.add_argument("--yade-timeout", type=float, default=None, help="seconds per YADE run")
    ap.add_argument("--json", type=Path, default=None, help="also write the results here")
    ap.add_argument("--order", choices=("lattice", "random", "sorted", "sorted-z"), default="lattice",
                    help="tdem's sphere order: the lattice's (neighbours near in memory), a seeded "
                         "random permutation of it (what an unsorted pile costs; YADE keeps its own), "
                         "or that permutation renumbered by tdem.cell_order.sorted_by_cell (what the "
                         "sort gives back): its cells row by row (sorted) or along the Z curve (sorted-z)")
    ap.add_argument("--yade-start", choices=("lattice", "tdem"), default="lattice",
                    help="YADE's start: the loose lattice, settled by its own warm-up (default), or "
                         "tdem's pile after tdem's warm-up (needs --engine both), then --yade-settle "
                         "steps before the timing: the same dense pile without YADE's own settling, "
                         "which at 100k spheres takes hours")
    ap.add_argument("--yade-settle", type=int, default=300,
                    help="YADE's steps from tdem's state before the timing (--yade-start tdem), in "
                         "which its contacts and their tangential springs form")
    ap.add_argument("--batches", default="",
                    help="comma-separated most steps per batch (tdem.World.max_steps_per_batch) to time "
                         "as well, alternating, where tdem's World has parallel loops (a GPU): one read "
                         "back per batch of launches; 1 reads after every step")
    ap.add_argument("--gpu-path", action="store_true",
                    help="tdem's World takes a GPU's code path on any arch (loops in parallel, one "
                         "launch per step: tdem.backend.take_gpu_path), a rehearsal of --arch cuda on a CPU")
    ap.add_argument("--bare", action="store_true",
                    help="also time the pile's bare physics in one serial Taichi kernel (pile_bare.py: "
                         "not tdem, the floor of what one thread can give) on tdem's pile after its "
                         "warm-up (needs tdem, --threads 1, --arch cpu)")
    ap.add_argument("--bare-features", default=None,
                    help="with --bare, also the bare kernel with tdem's features added (pile_bare.FEATURES): "
                         "comma-separated sets, each a +-joined list, e.g. law,books,law+books+bodies+loops")
    args = ap.parse_args(argv)
    args.bare_features = [x for x in (args.bare_features or "").split(",") if x]
    try:
        args.batches = [int(x) for x in args.batches.split(",") if x.strip()]
    except ValueError:
        ap.error(f"--batches: comma-separated whole numbers, not {args.batches!r}")
    if any(k < 1 for k in args.batches):
        ap.error("--batches: each most steps per batch is at least 1")
    if args.bare_features and not args.bare:
        ap.error("--bare-features needs --bare")
    if args.bare and (args.engine == "yade" or args.threads != 1 or args.arch != "cpu"):
        ap.error("--bare needs tdem's run on one CPU thread (--engine both or tdem, --threads 1, --arch cpu)")
    if args.yade_start == "tdem" and args.engine != "both":
        ap.error("--yade-start tdem needs --engine both (YADE starts from tdem's pile)")

    sizes = [1000] if args.quick else [int(s) for s in args.sizes.split(",") if s.strip()]
    have_yade = shutil.which("yade") is not None
    rows = []
    for n in sizes:
        case = pc.pile(n)
        if args.order != "lattice":
            case["centres"] = case["centres"][np.random.default_rng(3).permutation(n)]
        warmup = args.warmup if args.warmup is not None else pc.warmup_steps(case)
        row: dict = {"spheres": n}
        with tempfile.TemporaryDirectory(prefix="tdem_pile_") as scratch:  # tdem's state for YADE
            saved = Path(scratch) / "tdem_state.npz"
            start = saved if args.yade_start == "tdem" and have_yade else None
            if args.engine in ("both", "tdem"):
                row["tdem"] = run_tdem(case, args.steps, warmup, args.repeat, args.arch, args.threads or None,
                                       save_state=saved if (start or args.bare) else None,
                                       cell_sort={"sorted": "rows", "sorted-z": "z"}.get(args.order),
                                       batches=args.batches, gpu_path=args.gpu_path)
                row["tdem"]["order"] = args.order
                print(f"# tdem {n}: {json.dumps(row['tdem'])}", flush=True)
                if args.bare:  # the bare kernel on the same pile, in this process (Taichi as tdem set it)
                    from pile_bare import run_bare

                    state = dict(np.load(saved))
                    row["bare"] = [run_bare(case, state, args.steps, args.repeat, f)
                                   for f in [()] + [tuple(x.split("+")) for x in args.bare_features]]
                    print(f"# bare {n}: {json.dumps(row['bare'])}", flush=True)
            if args.engine in ("both", "yade"):
                if have_yade:
                    row["yade"] = run_yade(n, args.steps, args.yade_settle if start else warmup, args.repeat,
                                           args.yade_law, args.yade_timeout, args.threads or os.cpu_count() or 1,
                                           start=start)
                    print(f"# yade {n}: {json.dumps(row['yade'])}", flush=True)
                elif args.engine == "yade":
                    print("yade is not on PATH", file=sys.stderr)
                    return 2
        rows.append(row)
    if any("tdem" in r for r in rows):
        bandwidth = copy_bandwidth()
        print(f"# copy bandwidth (numpy, one core, 256 MB): {bandwidth / 1e9:.1f} GB/s", flush=True)
        for r in rows:
            t = r.get("tdem")
            if t:
                t["copy_bandwidth"] = bandwidth
                t["bandwidth_limit_sphere_steps_per_s"] = bandwidth / t["bytes_per_sphere_step"]
                t["bandwidth_fraction"] = t["sphere_steps_per_s"] / t["bandwidth_limit_sphere_steps_per_s"]
    print()
    print_table(rows)
    for r in rows:
        for k, rate in (r.get("tdem") or {}).get("by_batch", {}).items():
            steps = "one step" if k == "1" else f"at most {k} steps"
            print(f"# tdem, {r['tdem']['spheres']} spheres, batches of {steps}, each read back once: "
                  f"{rate:.3g} sphere-steps/s")
    if any("bare" in r for r in rows):
        print()
        print_bare_table(rows)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
