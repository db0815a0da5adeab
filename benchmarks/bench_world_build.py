"""Building World after World in one process: what a sweep script, a notebook or the test suite
pays each time, with tdem.fieldpool handing a gone World's fields (and Taichi's compiled
kernels) to the next World of the same layout, and tdem.kernel_reuse its compiled kernel instances
(no trace) where the new World would trace the same code.

    python benchmarks/bench_world_build.py                      # both scenarios below
    python benchmarks/bench_world_build.py --scenarios scenarios/highwall_rockfall.yaml
    python benchmarks/bench_world_build.py --json out.json
    python benchmarks/bench_world_build.py --no-kernel-reuse    # every World traces its kernels
    python benchmarks/bench_world_build.py --disk-cache --scenarios scenarios/highwall_rockfall.yaml \
        scenarios/verification/free_flight.yaml                 # what Taichi's disk cache gives a new process
    python benchmarks/bench_world_build.py --cold 3 --scenarios scenarios/highwall_rockfall.yaml pile:1000
                                                                # a first World's compile, and its size

For each scenario, in one process with an empty Taichi compile cache of its own (a temporary
folder, so the first World compiles everything, as on a fresh machine): World 1 is built; World 2
is built while World 1 is still alive (new fields: every kernel compiles again, as before the
pool); both are dropped; Worlds 3, 4 and 5 are then built one after the other, each after the
last was dropped (the pool's fields). Each row: the wall and CPU seconds of ``World(model)`` (the
kernels compile on construction), whether its fields came from the pool, and how many of its
kernels' first calls took another World's compiled instance instead of tracing
(tdem.kernel_reuse). Worlds 1 and 2 leave two sets of fields, which Worlds 3 and 4 take; each of
those also compiles, once per set, the kernels of the World's reset (tdem.World.reset, which a
World on a gone World's fields runs to start fresh, and a World on new fields does not); World 5
finds everything compiled. For a scenario without wires, World 6 holds the scenario's bodies
twice, the copy 2 m aside along y: a layout class of its own when the scenario has one body (a
room of one, tdem.rooms), so it compiles; World 7, built after it was dropped, holds them three
times, a Model of other counts in World 6's class (the fields have room for more bodies than
the Model has), and takes its fields and kernels. tdem only: YADE has no compile step.

``--cold N``: each scenario's first World in N fresh processes, each with an empty Taichi cache
of its own, as a fresh machine builds it: the CPU seconds of ``World(model)`` (the least and the
median of the N), and the size of what Taichi compiled, read from the cache the process left:
the largest module (the stepping kernel, which holds the whole step and, without wires, the
Verlet rebuild) and all of them. A module's size does not depend on the machine's pace, so two
checkouts compare by it where their seconds swing with the load. ``pile:N`` names the settling
pile of benchmarks/bench_pile.py with N spheres (no scenario has bodies that touch each other).
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ["scenarios/highwall_rockfall.yaml", "scenarios/verification/drapery_small.yaml"]


def measure(scenarios: list[str], kernel_reuse: bool = True, first_only: bool = False) -> list[dict]:
    import dsl
    from tdem import backend, fieldpool
    from tdem import kernel_reuse as handing_on
    from tdem.app.assembly import build_world

    backend.init("cpu")
    handing_on.enabled = kernel_reuse
    rows = []
    for name in scenarios:
        compiled = _compiled(name)

        def build(label, keep, model=None):
            gc.collect()
            reused, handed_on = fieldpool.stats["reused"], handing_on.stats["reused"]
            wall, cpu = time.perf_counter(), time.process_time()
            w = build_world(compiled, model=model)
            rows.append({"scenario": name, "world": label, "wall_s": time.perf_counter() - wall,
                         "cpu_s": time.process_time() - cpu, "pooled": fieldpool.stats["reused"] > reused,
                         "kernels_handed_on": handing_on.stats["reused"] - handed_on})
            keep.append(w)

        alive: list = []
        build("1 (first)", alive)
        if first_only:
            continue
        build("2 (1 alive)", alive)
        alive.clear()
        for label in ("3 (after 2)", "4 (after 3)", "5 (after 4)"):
            one: list = []
            build(label, one)
            one.clear()
        if compiled.model.wire_count == 0:
            one = []
            for label, n in (("6 (2x bodies)", 2), ("7 (3x, after 6)", 3)):
                one = []
                build(label, one, model=copies(compiled.model, n))
                one.clear()
    return rows


def _compiled(name: str):
    """The compiled scenario of path ``name``, or for ``pile:N`` the settling pile of N spheres
    (bench_pile.py) as a compiled scenario's stand-in: its Model and time step."""
    import types

    import dsl

    if name.startswith("pile:"):
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        import pile_common
        from bench_pile import build_model

        case = pile_common.pile(int(name.split(":", 1)[1]))
        return types.SimpleNamespace(model=build_model(case), timestep=pile_common.time_step(), safety=None)
    return dsl.compile(dsl.load(ROOT / name if not Path(name).is_absolute() else name))


def copies(model, n: int):
    """The Model's bodies n times, each copy 2 m aside along y from the last (tdem.batch.merge_models)."""
    import dataclasses

    import numpy as np
    from tdem.batch import merge_models

    aside = [dataclasses.replace(model, body_position=model.body_position + np.array([0.0, 2.0 * k, 0.0]))
             for k in range(n)]
    return merge_models(aside, [f"c{k}" for k in range(n)])[0]


def _first_worlds(names: list[str], cache: str) -> list[dict]:
    """The rows of the first World of each of ``names``, built in that order in one fresh process
    of this script whose Taichi offline cache is the folder ``cache``."""
    env = dict(os.environ, TI_OFFLINE_CACHE_FILE_PATH=cache)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    with tempfile.TemporaryDirectory() as scratch:
        out = Path(scratch) / "rows.json"
        subprocess.run([sys.executable, __file__, "--scenarios", *names, "--first-only", "--json", str(out)],
                       check=True, env=env, capture_output=True, text=True)
        return json.loads(out.read_text())


def disk_cache(first: str, other: str) -> list[dict]:
    """`first`'s World built in three fresh processes that share one empty Taichi offline cache:
    (a) alone, compiling; (b) alone again, the same fields in the same order as (a); (c) after a
    World of `other`. Taichi keys a compiled kernel by its fields' SNode and tree ids among the
    rest, so (b) finds (a)'s kernels on disk and (c), whose fields got other ids, compiles again."""
    rows = []
    with tempfile.TemporaryDirectory() as cache:
        for label, names in (("a: cold cache", [first]), ("b: the same again", [first]),
                             (f"c: after {Path(other).name}", [other, first])):
            row = [r for r in _first_worlds(names, cache) if r["scenario"] == first][-1]
            rows.append(dict(row, world=label))
    return rows


def cold_builds(scenarios: list[str], repeat: int) -> list[dict]:
    """Each scenario's first World in ``repeat`` fresh processes, each with an empty Taichi cache:
    the CPU seconds of World() (least, median) and the compiled modules' sizes left in the cache
    (the largest, all; the same in every process, so read from the first)."""
    rows = []
    for name in scenarios:
        cpu, sizes = [], None
        for _ in range(repeat):
            with tempfile.TemporaryDirectory() as cache:
                cpu.append(_first_worlds([name], cache)[0]["cpu_s"])
                if sizes is None:  # (Taichi writes its cache as the process ends)
                    sizes = sorted(p.stat().st_size for p in Path(cache).glob("*.tic"))
        cpu.sort()
        rows.append({"scenario": name, "processes": repeat, "cpu_s_least": cpu[0], "cpu_s_median": cpu[len(cpu) // 2],
                     "cpu_s": cpu, "largest_module_bytes": sizes[-1] if sizes else 0,
                     "modules_bytes": sum(sizes), "modules": len(sizes)})
    return rows


def cold_table(rows: list[dict]) -> str:
    lines = [f"{'scenario':<44} {'processes':>9} {'CPU s least':>11} {'median':>7} {'largest module KB':>18} "
             f"{'all KB':>7} {'modules':>7}", "-" * 110]
    for r in rows:
        lines.append(f"{r['scenario']:<44} {r['processes']:>9} {r['cpu_s_least']:11.2f} {r['cpu_s_median']:7.2f} "
                     f"{r['largest_module_bytes'] / 1000:18.1f} {r['modules_bytes'] / 1000:7.1f} {r['modules']:>7}")
    return "\n".join(lines)


def table(rows: list[dict]) -> str:
    width = max([15] + [len(r["world"]) for r in rows])
    lines = [f"{'scenario':<44} {'World':<{width}} {'wall s':>7} {'CPU s':>7}  pool  kernels handed on",
             "-" * (84 + width)]
    for r in rows:
        lines.append(f"{r['scenario']:<44} {r['world']:<{width}} {r['wall_s']:7.2f} {r['cpu_s']:7.2f}  "
                     f"{'yes' if r['pooled'] else 'no ':<4}  {r['kernels_handed_on']}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", nargs="+", default=DEFAULT)
    ap.add_argument("--json", help="write the rows here")
    ap.add_argument("--no-kernel-reuse", action="store_true",
                    help="every World traces its kernels (tdem.kernel_reuse off), as before it")
    ap.add_argument("--disk-cache", action="store_true",
                    help="the first scenario's World in three fresh processes sharing one Taichi cache: "
                         "alone, alone again, after the second scenario's World")
    ap.add_argument("--first-only", action="store_true", help=argparse.SUPPRESS)  # (_first_worlds' processes)
    ap.add_argument("--cold", type=int, metavar="N",
                    help="each scenario's first World in N fresh processes with empty caches: CPU seconds "
                         "and the size of the compiled modules")
    args = ap.parse_args(argv)
    shown = table
    if args.cold:
        rows, shown = cold_builds(args.scenarios, args.cold), cold_table
    elif args.disk_cache:
        if len(args.scenarios) != 2:
            ap.error("--disk-cache takes two scenarios: the one measured, and the one built before it in (c)")
        rows = disk_cache(*args.scenarios)
    else:
        with tempfile.TemporaryDirectory() as cache:
            if "TI_OFFLINE_CACHE_FILE_PATH" not in os.environ:  # cold, unless the caller chose a cache
                os.environ["TI_OFFLINE_CACHE_FILE_PATH"] = cache
            rows = measure(args.scenarios, kernel_reuse=not args.no_kernel_reuse, first_only=args.first_only)
    print(shown(rows))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    sys.exit(main())
