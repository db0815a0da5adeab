"""Runs per hour of a Monte Carlo of scenarios/highwall_rockfall.yaml: batched in one world at
several batch sizes (one process, tdem.sweep with workers=0) against one run per process
(`tdem run --no-recording`, a fresh Python and Taichi each time).

    python benchmarks/bench_sweep.py [--runs 16] [--batches 1,4,16] [--per-process 3] [--duration 8] [--cold]
                                     [--size-scale 0.7,1.4] [--effect air_drag.cd=0.5 ...] [--contacts]
                                     [--effects-drawn]

Every release is drawn along the crest (y uniform in [-8, 8] m, push-off speed uniform in
[0.5, 2] m/s, Latin hypercube); the scenario is otherwise unchanged. Wall time includes planning,
world compilation and writing the results; runs per hour = runs / wall time * 3600. Every batch
size runs all --runs releases in one fresh process of its own, so a process compiles a world once
and then reuses it (tdem.app.sweeps.runner.world_for); --no-reuse builds a new world per batch, as
before worlds were reused; --cold gives every process an empty Taichi kernel cache (what a first
run on a fresh machine pays); --effect NAME.PARAM=VALUE switches an effect on in the scenario (a
calibrated scenario's, say); --contacts draws each run's friction angle and restitution too;
--effects-drawn switches air drag and rolling resistance on and draws each run's cd and mu_r.
The checkout this file belongs to is the one measured.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # measure this checkout, not an installed tdem
SCENARIO = ROOT / "scenarios" / "highwall_rockfall.yaml"


def sweep_file(folder: Path, runs: int, duration: float, size_scale: str | None = None,
               effects: list[str] = (), contacts: bool = False, effects_drawn: bool = False) -> Path:
    """The Monte Carlo sweep: a Latin hypercube of release y and speed, or with ``size_scale``
    ("MIN,MAX") each run a replicate of the scenario whose block is drawn by its own seed (a
    monte_carlo release of one body: y and speed from the same ranges, the block's size scaled
    by a factor uniform in [MIN, MAX]); ``effects`` ("NAME.PARAM=VALUE") switched on in the
    scenario by the sweep's overrides (``set:``, which every run, alone or batched, takes); with
    ``contacts`` the hypercube draws the block-slope friction angle and restitution of each run
    too (uniform in [25, 40] deg and [0.2, 0.6]); with ``effects_drawn`` air drag and rolling
    resistance are on and the hypercube draws each run's cd and mu_r (uniform in [0, 2] and
    [0, 0.1])."""
    import json

    import yaml

    f = folder / "highwall_mc.yaml"
    if effects_drawn:
        effects = list(effects) + ["air_drag.cd=0.5", "rolling_resistance.coefficient=0.05"]
    sets = json.dumps([f"duration={duration}"] + [f"effects.{e}" for e in effects])
    if size_scale is None:
        f.write_text(f"""sweep: highwall-mc
scenario: {SCENARIO}
set: {sets}
method: latin_hypercube
samples: {runs}
seed: 3
vary:
  - {{key: blocks.0.release.position.1, name: y0, distribution: {{kind: uniform, min: -8, max: 8}}}}
  - {{key: blocks.0.release.velocity.0, name: vx, distribution: {{kind: uniform, min: 0.5, max: 2.0}}}}
{CONTACTS if contacts else ""}{EFFECTS if effects_drawn else ""}outputs: {{plots: false}}
""")
        return f
    lo, hi = (float(x) for x in size_scale.split(","))
    scenario = yaml.safe_load(SCENARIO.read_text())
    block = scenario["blocks"][0]
    z = block["release"]["position"][2]
    block.pop("release")
    block["monte_carlo"] = {"count": 1, "line": [[0.3, -8.0, z], [0.3, 8.0, z]],
                            "velocity": {"min": [0.5, 0.0, 0.0], "max": [2.0, 0.0, 0.0]},
                            "orientation": "fixed", "size_scale": {"min": lo, "max": hi}}
    sized = folder / "highwall_sized.yaml"
    sized.write_text(yaml.safe_dump(scenario, sort_keys=False))
    f.write_text(f"""sweep: highwall-mc-sizes
scenario: {sized}
set: {sets}
method: grid
replicates: {runs}
outputs: {{plots: false}}
""")
    return f


CONTACTS = """  - {key: contacts.block-slope.friction_deg, name: phi, distribution: {kind: uniform, min: 25, max: 40}}
  - {key: contacts.block-slope.damping.restitution, name: e, distribution: {kind: uniform, min: 0.2, max: 0.6}}
"""
EFFECTS = """  - {key: effects.air_drag.cd, name: cd, distribution: {kind: uniform, min: 0.0, max: 2.0}}
  - {key: effects.rolling_resistance.coefficient, name: mu_r, distribution: {kind: uniform, min: 0.0, max: 0.1}}
"""


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=16)
    ap.add_argument("--batches", default="1,4,16")
    ap.add_argument("--per-process", type=int, default=3, help="runs timed one per process")
    ap.add_argument("--duration", type=float, default=8.0)
    ap.add_argument("--no-reuse", action="store_true", help="a new world for every batch")
    ap.add_argument("--cold", action="store_true",
                    help="every process with an empty Taichi kernel cache of its own (a first run)")
    ap.add_argument("--size-scale", metavar="MIN,MAX",
                    help="each release's block size scaled by a factor drawn in [MIN, MAX] (its own "
                         "seed per run: a monte_carlo release of one block), e.g. 0.7,1.4")
    ap.add_argument("--effect", action="append", default=[], metavar="NAME.PARAM=VALUE",
                    help="switch an effect on in the scenario, e.g. air_drag.cd=0.5 (repeatable)")
    ap.add_argument("--contacts", action="store_true",
                    help="each run's block-slope friction angle and restitution drawn too (uniform in "
                         "[25, 40] deg and [0.2, 0.6]; not with --size-scale)")
    ap.add_argument("--effects-drawn", action="store_true",
                    help="air drag and rolling resistance on, each run's cd and mu_r drawn (uniform in "
                         "[0, 2] and [0, 0.1]; not with --size-scale)")
    ap.add_argument("--json", type=Path, default=None,
                    help="also write the table's rows here (benchmarks/scorecard.py reads them)")
    ap.add_argument("--one", help=argparse.SUPPRESS)  # internal: "BATCH OUT" timed in this process
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="tdem-bench-sweep-"))
    if (args.contacts or args.effects_drawn) and args.size_scale:
        ap.error("--contacts and --effects-drawn draw within the Latin hypercube, --size-scale replicates: "
                 "not both")
    f = sweep_file(tmp, args.runs, args.duration, args.size_scale, args.effect, args.contacts, args.effects_drawn)
    if args.one:
        return _one_batch_size(f, args)
    import pandas as pd

    rows = []
    tables = {}
    for b in [int(x) for x in args.batches.split(",")]:
        out = tmp / f"batch{b}"
        # a fresh process per batch size: the worlds an earlier batch size built are not reused
        cmd = [sys.executable, __file__, "--runs", str(args.runs), "--duration", str(args.duration),
               "--one", f"{b} {out}"] + (["--no-reuse"] if args.no_reuse else []) + \
            (["--size-scale", args.size_scale] if args.size_scale else []) + \
            sum((["--effect", e] for e in args.effect), []) + (["--contacts"] if args.contacts else []) + \
            (["--effects-drawn"] if args.effects_drawn else [])
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, cwd=ROOT, env=_env(args, tmp, f"batch{b}"))
        wall = float((out / "bench_wall.txt").read_text())
        tables[b] = pd.read_parquet(out / "results.parquet")
        n = len(tables[b])
        rows.append((f"batched, batch {b}", n, wall))
        print(f"batch {b:4d}: {n} runs in {wall:7.1f} s -> {n / wall * 3600:8.0f} runs/hour "
              f"(process {time.perf_counter() - t0:.1f} s with imports)", flush=True)
    # one run per process: what a shell loop over `tdem run` costs
    import json

    from dsl.sweep import load_sweep

    sw = load_sweep(f)
    n = args.per_process
    t0 = time.perf_counter()
    scenario = sw.scenario_path  # (the sweep's scenario; its `set:` is in each run's overrides)
    for r in sw.runs[:n]:
        cmd = [sys.executable, "-m", "tdem.app.cli", "run", str(scenario), "--out", str(tmp / "proc" / r.run_id),
               "--no-recording"] + sum((["--set", o] for o in r.overrides), [])  # (a replicate's seed too)
        subprocess.run(cmd, check=True, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                       env=_env(args, tmp, r.run_id))
    wall = time.perf_counter() - t0
    rows.append(("one run per process", n, wall))
    print(f"one run per process: {n} runs in {wall:7.1f} s -> {n / wall * 3600:8.0f} runs/hour", flush=True)
    # every batch size gives the same results, bit for bit
    cols = ["final_x", "final_y", "final_z", "peak_speed", "simulated_time"]
    first = tables[min(tables)].set_index("run_id").sort_index()[cols]
    same = all(t.set_index("run_id").sort_index()[cols].equals(first) for t in tables.values())
    print(f"results of batch sizes {sorted(tables)} the same bit for bit ({', '.join(cols)}): "
          f"{'yes' if same else 'NO'}", flush=True)
    # the batched runs give what the single runs give (same dt in both: the group's)
    big = max(tables)
    ref = tables[big].set_index("run_id")
    for r in sw.runs[:min(n, len(ref))]:
        s = json.loads((tmp / "proc" / r.run_id / "summary.json").read_text())
        b = next(iter(s["blocks"].values()))  # (b1, or b1.0 drawn by a monte_carlo release)
        # the final position: a block that left the model has no run-out
        batched = float(ref.loc[r.run_id, "final_x"])
        alone = float(b["final_position"][0])
        print(f"  {r.run_id}: final x batched {batched:.3f} m ({ref.loc[r.run_id, 'state']}), alone "
              f"(tdem run, own dt {s['dt']:.4g} s) {alone:.3f} m ({b['state']}), difference "
              f"{abs(batched - alone):.3g} m")
    if args.json:
        args.json.write_text(json.dumps(dict(
            rows=[dict(mode=mode, runs=n, wall_s=wall, runs_per_hour=n / wall * 3600) for mode, n, wall in rows],
            same_bit_for_bit=same, duration_s=args.duration, cold=args.cold), indent=2))
    print("\n| mode | runs | wall [s] | runs/hour |\n|---|---|---|---|")
    for mode, n, wall in rows:
        print(f"| {mode} | {n} | {wall:.1f} | {n / wall * 3600:.0f} |")
    print(f"\n(scenario {scenario.name}, duration {args.duration:g} s, {os.cpu_count()} CPU cores; "
          f"outputs in {tmp})")
    return 0


def _env(args, tmp: Path, name: str) -> dict:
    """The environment of one timed process: with --cold an empty Taichi offline cache of its own,
    else the user's (warm after the first run of this checkout)."""
    env = dict(os.environ)
    if args.cold:
        env["TI_OFFLINE_CACHE_FILE_PATH"] = str(tmp / "ticache" / name)
    return env


def _one_batch_size(f: Path, args) -> int:
    """Time one batch size in this process (from the first tdem import to the results table)."""
    b, out = args.one.split(" ", 1)
    t0 = time.perf_counter()
    import tdem
    from tdem.app.assembly import process_worlds

    if args.no_reuse:
        process_worlds().keep = 0  # every batch compiles its World
    tdem.sweep(f, out, workers=0, batch=int(b), plots=False)
    (Path(out) / "bench_wall.txt").write_text(repr(time.perf_counter() - t0))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
