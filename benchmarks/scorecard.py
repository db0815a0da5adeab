"""Issue 13's targets, measured on this machine in one invocation: each benchmark runs as a fresh
process of its own (`bench_small_world.py`, `bench_diagnose.py`, `bench_pile.py`, `bench_sweep.py`,
with `--json`), and one table says, per target, what it needs, what was measured and whether it
is met.

    python benchmarks/scorecard.py                 # ~6-10 min on 2 cores with YADE installed
    python benchmarks/scorecard.py --full          # and the 100k pile (~20 min more)
    python benchmarks/scorecard.py --quick         # smaller runs: a rehearsal, no verdict on the pile
    python benchmarks/scorecard.py --arch cuda     # tdem's pile and small world on a GPU
    python benchmarks/scorecard.py --json out.json --logs logs/   # the figures, and each part's output

The targets (issue 13, "Done means"):
- the small world (3 spheres on 100 facets, 160 000 steps, sampled every 0.01 s as `tdem run`
  does): YADE `-j1` / tdem, by wall clock, at least 10;
- `tdem diagnose` of three 8 s tracks with four candidates: under 120 s; `tdem calibrate` of one
  parameter: under 20 s, the whole command from a cold Taichi cache (the first of two runs; the
  warm second is printed beside it);
- the dense pile, YADE started from tdem's settled pile (`--yade-start tdem`, which makes YADE
  about 1.4x faster than its own settling, so the ratio is a conservative one): tdem / YADE `-j1`
  at least 10 at 10k and 100k spheres on one thread, and tdem on two threads / YADE `-j2` at least
  10 at 10k; 1k is reported, with every pile row's fraction of the bandwidth limit;
- Monte Carlo runs per hour of `scenarios/highwall_rockfall.yaml` against batch size (64 runs at
  batch sizes 1, 4, 16 and 64, and three runs one per process): reported.

A target whose reference is missing (no `yade` on PATH) or that was not run (`--quick`, the 100k
pile without `--full`) says so instead of a verdict. Every figure is this run's; nothing is read
from earlier runs. The checkout this file belongs to is the one measured.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

BENCH = Path(__file__).resolve().parent
ROOT = BENCH.parent


def parts(quick: bool, full: bool, arch: str) -> list[dict]:
    """The benchmark processes to run: a name, the arguments after the script, the environment
    added, and a time limit [s]. `{json}` in the arguments is the part's JSON file."""
    small = ["--repeat", "3"] + (["--duration", "2"] if quick else [])
    pile_sizes = "1000" if quick else "1000,10000"
    pile = ["--engine", "both", "--yade-start", "tdem", "--arch", arch] if shutil.which("yade") else \
        ["--engine", "tdem", "--arch", arch]
    def pile_part(name, sizes, threads, *more, limit=1800):
        return dict(name=name, script="bench_pile.py",
                    args=["--sizes", sizes, "--threads", str(threads), *more, *pile, "--json", "{json}"],
                    env={"OMP_WAIT_POLICY": "PASSIVE"}, limit=limit)

    out = [
        dict(name="small_world", script="bench_small_world.py",
             args=small + ["--arch", arch, "--json", "{json}"], env={}, limit=900),
        dict(name="diagnose", script="bench_diagnose.py", args=["--cold-cache", "--json", "{json}"],
             env={}, limit=1200),
        pile_part("pile_1_thread", pile_sizes, 1),
        pile_part("pile_2_threads", pile_sizes, 2),
        dict(name="sweep", script="bench_sweep.py",
             # 64 runs: the World's compile (3-5 s per batch size) no longer dominates the runs per hour
             args=(["--runs", "4", "--batches", "1,4", "--per-process", "1"] if quick else
                   ["--runs", "64", "--batches", "1,4,16,64"]) + ["--json", "{json}"], env={}, limit=1800),
    ]
    if full:
        out.append(pile_part("pile_100k", "100000", 1, "--steps", "500", "--repeat", "2", limit=5400))
    return out


def command_line(part: dict) -> str:
    """The part as a user would type it (without its JSON file)."""
    args = list(part["args"])
    if "--json" in args:
        k = args.index("--json")
        del args[k:k + 2]
    env = " ".join(f"{k}={v}" for k, v in part["env"].items())
    return " ".join(x for x in (env, "python", f"benchmarks/{part['script']}", *args) if x)


def run_part(part: dict, folder: Path, logs: Path | None) -> dict:
    """Run one part in a fresh process; its JSON (None where it failed), wall time and output tail."""
    target = folder / f"{part['name']}.json"
    args = [a.replace("{json}", str(target)) for a in part["args"]]
    env = dict(os.environ, **part["env"])
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    t0 = time.perf_counter()
    print(f"[scorecard] {command_line(part)}", flush=True)
    try:
        proc = subprocess.run([sys.executable, str(BENCH / part["script"]), *args], cwd=ROOT, env=env,
                              capture_output=True, text=True, timeout=part["limit"],
                              stdin=subprocess.DEVNULL)
        rc, output = proc.returncode, proc.stdout + proc.stderr
    except subprocess.TimeoutExpired as e:
        rc = "timeout"
        output = (e.stdout or b"").decode(errors="replace") if isinstance(e.stdout, bytes) else (e.stdout or "")
    wall = time.perf_counter() - t0
    if logs is not None:
        logs.mkdir(parents=True, exist_ok=True)
        (logs / f"{part['name']}.log").write_text(output)
    data = json.loads(target.read_text()) if rc == 0 and target.exists() else None
    print(f"[scorecard]   {part['name']}: {wall:.0f} s" + ("" if data is not None else f", FAILED ({rc})"),
          flush=True)
    return dict(name=part["name"], command=command_line(part), rc=rc, wall_s=wall, data=data,
                output_tail=None if data is not None else output[-3000:])


# ------------------------------------------------------------------------------------ verdicts
def _verdict(value: float | None, need: float, above: bool = True) -> str:
    if value is None:
        return "no verdict"
    return "met" if (value >= need if above else value <= need) else "NOT MET"


def _pile_rows(result: dict | None) -> dict[int, dict]:
    return {} if not result or result["data"] is None else {r["spheres"]: r for r in result["data"]}


def _pile_ratio(row: dict | None) -> float | None:
    if not row or "tdem" not in row or "yade" not in row:
        return None
    return row["tdem"]["sphere_steps_per_s"] / row["yade"]["sphere_steps_per_s"]


def score(results: dict[str, dict], quick: bool = False) -> list[dict]:
    """One row per target: what it needs, what was measured, and the verdict ('met', 'NOT MET',
    'no verdict' where its reference is missing or it was not run, 'reported' where the issue asks
    only for the figure)."""
    rows = []

    def missing(part: str) -> str:
        """Why a part gave no figures: not run (not asked for), or its process failed."""
        if part not in results:
            return "not run" + (" (--full runs it)" if part == "pile_100k" else "")
        return f"not measured: the run failed ({results[part]['rc']})"

    def add(target, need, measured, verdict, part):
        rows.append(dict(target=target, needs=need, measured=measured, verdict=verdict,
                         command=results[part]["command"] if part in results else "-"))

    sw = results.get("small_world", {}).get("data")
    if sw and sw.get("tdem") and sw.get("yade"):
        from bench_small_world import costs  # (per step and per sample, as that benchmark prints them)

        t, y = sw["tdem"], sw["yade"]
        ratio = y["sampled_wall_s"] / t["sampled_wall_s"]
        c = costs(t, "wall")
        text = (f"{ratio:.1f}x (tdem {t['sampled_wall_s']:.3f} s, YADE {y['sampled_wall_s']:.2f} s; "
                f"tdem {c['per_step_us']:.2f} us/step, {c['per_sample_us']:.0f} us/sample; {t['steps']} steps)")
        add("small world, sampled: YADE -j1 / tdem", ">= 10", text,
            _verdict(ratio, 10) if t["steps"] == 160000 else "no verdict (not 160 000 steps)", "small_world")
    else:
        add("small world, sampled: YADE -j1 / tdem", ">= 10",
            missing("small_world") if not sw else "not measured: no yade on PATH", "no verdict", "small_world")

    dg = results.get("diagnose", {}).get("data")
    if dg and dg.get("diagnose"):
        d = dg["diagnose"][0]
        add("tdem diagnose, three 8 s tracks, four candidates", "<= 120 s",
            f"{d['diagnose_s']:.1f} s ({d['runs']} model runs, {len(d['candidates'])} candidates, "
            f"{d['tracks']} tracks of {d['track_s']:.1f} s, case {d['case']}; ranks {d['ranks_first']} first; "
            f"preparing and compiling {d['prepare_s']:.1f} s before)",
            _verdict(d["diagnose_s"], 120, above=False), "diagnose")
    else:
        add("tdem diagnose, three 8 s tracks, four candidates", "<= 120 s", missing("diagnose"), "no verdict",
            "diagnose")
    if dg and dg.get("calibrate"):
        first, second = dg["calibrate"][0], dg["calibrate"][-1]
        add("tdem calibrate of one parameter, cold Taichi cache", "<= 20 s",
            f"{first['wall_s']:.1f} s cold ({first['runs']} runs, cd {first['cd']:.3f}); warm "
            f"{second['wall_s']:.1f} s", _verdict(first["wall_s"], 20, above=False), "diagnose")
    else:
        add("tdem calibrate of one parameter, cold Taichi cache", "<= 20 s", missing("diagnose"), "no verdict",
            "diagnose")

    one, two = _pile_rows(results.get("pile_1_thread")), _pile_rows(results.get("pile_2_threads"))
    hundred = _pile_rows(results.get("pile_100k"))

    def pile_text(row):
        if not row or "tdem" not in row:
            return "not measured"
        t = row["tdem"]
        text = (f"tdem {t['sphere_steps_per_s']:.3g} sphere-steps/s ({t.get('bandwidth_fraction', 0):.0%} of "
                f"the bandwidth limit, {t['bytes_per_sphere_step']:.0f} B/sphere-step, team {t.get('team')})")
        if "yade" in row:
            text = f"{_pile_ratio(row):.2f}x: " + text + f", YADE {row['yade']['sphere_steps_per_s']:.3g}"
        else:
            text += ", no YADE"
        return text

    for n, label, rowset, part, judged in [
            (10000, "pile 10k, one thread: tdem / YADE -j1", one, "pile_1_thread", True),
            (100000, "pile 100k, one thread: tdem / YADE -j1", hundred, "pile_100k", True),
            (10000, "pile 10k, two threads: tdem / YADE -j2", two, "pile_2_threads", True),
            (1000, "pile 1k, one thread: tdem / YADE -j1", one, "pile_1_thread", False),
            (1000, "pile 1k, two threads: tdem / YADE -j2", two, "pile_2_threads", False)]:
        row = rowset.get(n)
        if row is None:
            why = ("not run (--quick)" if quick and n != 1000 and part in results else
                   missing(part) if part not in results or results[part]["data"] is None else
                   f"not run ({n} spheres not among the sizes)")
            add(label, ">= 10" if judged else "reported", why, "no verdict" if judged else "-", part)
            continue
        ratio = _pile_ratio(row)
        add(label, ">= 10" if judged else "reported", pile_text(row),
            _verdict(ratio, 10) if judged else "reported", part)

    sweep = results.get("sweep", {}).get("data")
    if sweep:
        text = "; ".join(f"{r['mode']}: {r['runs_per_hour']:.0f}/h" for r in sweep["rows"])
        text += f" (the batch sizes' results the same bit for bit: {'yes' if sweep['same_bit_for_bit'] else 'NO'})"
        add("Monte Carlo runs per hour of highwall_rockfall.yaml against batch size", "reported", text,
            "reported" if sweep["same_bit_for_bit"] else "NOT MET (results differ)", "sweep")
    else:
        add("Monte Carlo runs per hour of highwall_rockfall.yaml against batch size", "reported",
            missing("sweep"), "no verdict", "sweep")
    return rows


def machine() -> dict:
    model = next((line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                  if line.startswith("model name")), platform.processor()) if Path("/proc/cpuinfo").exists() \
        else platform.processor()
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                                text=True).stdout.strip() or "?"
    except OSError:  # (no git: a copy of the tree, not a clone)
        commit = "?"
    return dict(cpu=model, cores=os.cpu_count(), commit=commit, python=platform.python_version(),
                yade=shutil.which("yade"), utc=datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M"),
                load=os.getloadavg())


def print_table(rows: list[dict], info: dict) -> None:
    print(f"\nissue 13's targets at {info['commit']}, {info['utc']} UTC, {info['cpu']}, {info['cores']} cores, "
          f"load {info['load'][0]:.2f} at the start and {info['load_end'][0]:.2f} at the end, YADE "
          f"{'installed' if info['yade'] else 'not installed'}:\n")
    print("| target | needs | measured | verdict |\n|---|---|---|---|")
    for r in rows:
        print(f"| {r['target']} | {r['needs']} | {r['measured']} | **{r['verdict']}** |")
    print("\ncommands (each part a fresh process):")
    for cmd in dict.fromkeys(r["command"] for r in rows if r["command"] != "-"):
        print(f"  {cmd}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="smaller runs (a rehearsal): no verdict on the pile")
    ap.add_argument("--full", action="store_true", help="also the 100k pile on one thread (~20 min more)")
    ap.add_argument("--arch", default="cpu", help="tdem's arch for the pile and the small world")
    ap.add_argument("--only", default=None, help="comma-separated parts to run (small_world, diagnose, "
                                                 "pile_1_thread, pile_2_threads, sweep, pile_100k)")
    ap.add_argument("--json", type=Path, default=None, help="write the verdicts and every part's figures")
    ap.add_argument("--logs", type=Path, default=None, help="write each part's output to a file here")
    args = ap.parse_args(argv)
    if args.quick and args.full:
        ap.error("--quick and --full: choose one")
    names = [x for x in (args.only or "").split(",") if x]
    every = {p["name"] for p in parts(False, True, args.arch)}
    if sorted(set(names) - every):
        ap.error(f"--only: no part {', '.join(sorted(set(names) - every))}; the parts: {', '.join(sorted(every))}")
    todo = parts(args.quick, args.full or "pile_100k" in names, args.arch)
    if names:
        todo = [p for p in todo if p["name"] in names]
    info = machine()
    results = {}
    with tempfile.TemporaryDirectory(prefix="tdem-scorecard-") as folder:
        for part in todo:
            results[part["name"]] = run_part(part, Path(folder), args.logs)
    info["load_end"] = os.getloadavg()
    rows = score(results, quick=args.quick)
    print_table(rows, info)
    if args.json:
        args.json.write_text(json.dumps(dict(machine=info, targets=rows, parts=results), indent=2, default=str))
    return 0 if all(r["data"] is not None for r in results.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
