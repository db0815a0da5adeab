"""Where a team of CPU threads pays: one thread against a team stepping the same World, on the
settled pile (bench_pile.py's case) and on scenarios run as a user runs them. What sets
tdem.backend.CPU_OWNED_THREADS_THRESHOLD (the spheres from which a World on threads the process
was given steps as a team).

    python benchmarks/bench_team.py                                  # piles of 100 ... 2000, the scenarios below
    python benchmarks/bench_team.py --sizes 300,1000 --scenarios     # piles only
    python benchmarks/bench_team.py --sizes --scenarios scenarios/verification/drapery_small.yaml
    python benchmarks/bench_team.py --threads 4 --json out.json
    python benchmarks/bench_team.py --sizes --meshes 2000            # the scenarios' meshes in one process

Piles: one process started with ``--threads`` threads builds two Worlds of the pile, one that
steps on one thread (parallel_threshold above its size) and one whose threads step it as a team
(parallel_threshold 0); both settle, and then, ``--repeat`` times alternating, each steps
``--steps`` steps from its settled state (loaded again before each). Printed: the fastest of each
in sphere-steps/s, their ratio, and whether the two end states are the same bit for bit (sha256
of positions and velocities: they must be).

Scenarios: ``tdem run SCENARIO --no-recording --set duration=D`` in a fresh process with
``--threads 1`` and with ``--threads N``, alternating, ``--repeat`` times each (a drapery is
installed once, from the installation cache after the first run); the stepping time is the
``wall_time`` of summary.json (the run after the drapery's installation, compile excluded), and
the blocks' final positions must be the same in both. tdem only (YADE has no team; bench_pile.py
--threads 2 runs YADE -j2 beside).

Meshes (``--meshes N``, instead of the scenarios' runs): in one process with ``--threads`` threads, each
scenario's drapery installed as `tdem run` installs it (tdem.app.assembly), then, ``--repeat``
times alternating from that state, N steps on one thread, by the team with its wires in index
order, and by the team with its wires in the order of their nodes (tdem.wires team_order, what a
team World takes). Both orders are the same compiled kernels (the order is a field); printed: the
fastest and the median of each in microseconds per step, and whether the three end states are
the same bit for bit.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(ROOT))
DEFAULT_SCENARIOS = ["scenarios/verification/drapery_small.yaml", "scenarios/highwall_drapery.yaml"]


def _digest(world) -> str:
    s = world.body_state()
    return hashlib.sha256(s["position"].tobytes() + s["velocity"].tobytes()).hexdigest()[:16]


def piles(sizes: list[int], threads: int, steps: int, repeat: int, warmup: int | None = None) -> list[dict]:
    import taichi as ti

    import bench_pile as bp
    import pile_common as pc
    import tdem
    from tdem import backend

    # (called from a process that runs Taichi already, a test: its threads are kept)
    tdem.init("cpu", threads=None if backend.current_arch() else threads)
    threads = backend.cpu_threads()
    rows = []
    for n in sizes:
        case = pc.pile(n)
        model = bp.build_model(case)
        # (a pile under the running threshold steps on one thread as it is: the World of the
        # default options, which a gone World of bench_pile.py may have compiled already)
        single = None if n < backend.parallel_threshold() else 2 ** 31 - 1
        worlds = {"one thread": tdem.World(model, dt=case["dt"], parallel_threshold=single),
                  "team": tdem.World(model, dt=case["dt"], parallel_threshold=0)}
        settled = {}
        for name, w in worlds.items():
            w.step(pc.warmup_steps(case) if warmup is None else warmup)
            w.check()
            settled[name] = w.state()
        walls = {name: [] for name in worlds}
        ends = {}
        for _ in range(repeat):
            for name, w in worlds.items():
                w.load_state(settled[name])
                t0 = time.perf_counter()
                w.step(steps)
                ti.sync()
                walls[name].append(time.perf_counter() - t0)
                ends[name] = _digest(w)
        one, team = (n * steps / min(walls[k]) for k in ("one thread", "team"))
        rows.append(dict(spheres=n, steps=steps, threads=threads, team=worlds["team"].team,
                         one_thread_sphere_steps_per_s=one, team_sphere_steps_per_s=team, ratio=team / one,
                         walls=walls, same_state=ends["one thread"] == ends["team"]))
        del worlds, settled
    return rows


def scenarios(paths: list[str], threads: int, duration: float, repeat: int) -> list[dict]:
    rows = []
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    for path in paths:
        walls = {1: [], threads: []}
        finals, teams = {}, {}
        for _ in range(repeat):
            for t in (1, threads):
                with tempfile.TemporaryDirectory() as out:
                    cmd = [sys.executable, "-m", "tdem", "run", path, "--out", out, "--no-recording",
                           "--set", f"duration={duration}", "--threads", str(t)]
                    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=env)
                    if proc.returncode != 0:
                        raise RuntimeError(f"{' '.join(cmd)} failed:\n{proc.stderr[-2000:]}")
                    s = json.loads(Path(out, "summary.json").read_text())
                walls[t].append(s["wall_time"])
                finals[t] = {k: b["final_position"] for k, b in s["blocks"].items()}
                teams[t] = s["team"]
        rows.append(dict(scenario=path, duration=duration, threads=threads, team=teams[threads],
                         one_thread_wall_s=min(walls[1]), threads_wall_s=min(walls[threads]),
                         ratio=min(walls[1]) / min(walls[threads]), walls={str(k): v for k, v in walls.items()},
                         same_end=finals[1] == finals[threads]))
    return rows


def meshes(paths: list[str], threads: int, steps: int, repeat: int) -> list[dict]:
    import numpy as np
    import taichi as ti

    import tdem
    from tdem import backend
    from tdem.app.assembly import assemble

    tdem.init("cpu", threads=None if backend.current_arch() else threads)
    rows = []
    for path in paths:
        a = assemble(ROOT / path, arch=None)
        if not a.has_drapery or a.world.effects:
            print(f"{path}: no drapery or with effects, skipped", file=sys.stderr)
            continue
        a.install()  # (from the installation cache when it holds this mesh)
        team = a.world
        one = tdem.World(a.compiled.model, dt=team.dt, parallel_threshold=2 ** 31 - 1)
        start = team.state()
        one.load_state(start)
        by_nodes = team.wires.team_order.to_numpy()
        runs = {"one thread": (one, None), "team, wires by index": (team, np.arange(team.W, dtype=np.int32)),
                "team, wires by node": (team, by_nodes)}
        walls = {name: [] for name in runs}
        ends = {}
        for _ in range(repeat):
            for name, (w, order) in runs.items():
                if order is not None:
                    w.wires.team_order.from_numpy(order)
                w.load_state(start)
                t0 = time.perf_counter()
                w.step(steps)
                ti.sync()
                walls[name].append((time.perf_counter() - t0) / steps * 1e6)
                ends[name] = _digest(w)
        team.wires.team_order.from_numpy(by_nodes)
        rows.append(dict(scenario=path, steps=steps, team=team.team, walls_us_per_step=walls,
                         fastest={k: min(v) for k, v in walls.items()},
                         median={k: float(np.median(v)) for k, v in walls.items()},
                         same_state=len(set(ends.values())) == 1))
        del a, team, one, runs
    return rows


def _sizes(text: str) -> list[int]:
    return [int(x) for x in text.split(",") if x.strip()]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=_sizes, default=_sizes("100,200,300,600,1000,2000"),
                    help="pile sizes, comma-separated (empty: none)")
    ap.add_argument("--scenarios", nargs="*", default=DEFAULT_SCENARIOS)
    ap.add_argument("--threads", type=int, default=2, help="the team's threads (default 2)")
    ap.add_argument("--steps", type=int, default=3000, help="pile steps per timing")
    ap.add_argument("--warmup", type=int, default=None, help="pile steps before (default: until dense)")
    ap.add_argument("--duration", type=float, default=2.0, help="simulated seconds of each scenario run")
    ap.add_argument("--meshes", type=int, default=0, metavar="N",
                    help="time N steps of the scenarios' installed meshes in one process instead of "
                         "their runs (0: the runs)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args(argv)
    if args.threads < 2:
        ap.error("--threads must be 2 or more (a team against one thread)")
    pile_rows = piles(args.sizes, args.threads, args.steps, args.repeat, args.warmup) if args.sizes else []
    runs = args.scenarios and not args.meshes
    scen_rows = scenarios(args.scenarios, args.threads, args.duration, args.repeat) if runs else []
    mesh_rows = meshes(args.scenarios, args.threads, args.meshes, args.repeat) if args.meshes else []
    if pile_rows:
        print(f"\npile, {args.threads} threads: one thread against a team, fastest of {args.repeat}")
        print("spheres | steps | one thread sph-steps/s | team sph-steps/s | team / one | same state")
        print("------- | ----- | ---------------------- | ---------------- | ---------- | ----------")
        for r in pile_rows:
            print(f"{r['spheres']} | {r['steps']} | {r['one_thread_sphere_steps_per_s']:.3e} | "
                  f"{r['team_sphere_steps_per_s']:.3e} | {r['ratio']:.2f} | {'yes' if r['same_state'] else 'NO'}")
    if scen_rows:
        print(f"\ntdem run --threads 1 against --threads {args.threads}: wall_time of summary.json, "
              f"fastest of {args.repeat}")
        print("scenario | duration s | team | --threads 1 s | team s | speed-up | same end")
        print("-------- | ---------- | ---- | ------------- | ------ | -------- | --------")
        for r in scen_rows:
            print(f"{r['scenario']} | {r['duration']:g} | {r['team']} | {r['one_thread_wall_s']:.2f} | "
                  f"{r['threads_wall_s']:.2f} | {r['ratio']:.2f} | {'yes' if r['same_end'] else 'NO'}")
    if mesh_rows:
        print(f"\ninstalled meshes, {args.threads} threads, {args.meshes} steps: us per step, fastest / median "
              f"of {args.repeat}")
        names = list(mesh_rows[0]["fastest"])
        print("scenario | " + " | ".join(names) + " | same state")
        print("-------- | " + " | ".join("-" * len(n) for n in names) + " | ----------")
        for r in mesh_rows:
            cells = " | ".join(f"{r['fastest'][n]:.1f} / {r['median'][n]:.1f}" for n in names)
            print(f"{r['scenario']} | {cells} | {'yes' if r['same_state'] else 'NO'}")
    if args.json:
        Path(args.json).write_text(json.dumps({"piles": pile_rows, "scenarios": scen_rows, "meshes": mesh_rows},
                                              indent=1))
    bad = ([r for r in pile_rows if not r["same_state"]] + [r for r in scen_rows if not r["same_end"]]
           + [r for r in mesh_rows if not r["same_state"]])
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
