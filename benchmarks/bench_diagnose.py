"""Wall time of `tdem diagnose` on three 8 s tracks with four candidate effects: the YADE-made
case with drag and rolling resistance together (tests/data/yade_corpus/drag_rolling.csv), as the
command runs it (parameter-misfit rival, forward selection), in one process; and of
`tdem calibrate` of one parameter (air_drag.cd on the drag case), the command run whole.

    python benchmarks/bench_diagnose.py [--case drag_rolling|all] [--max-evaluations 6] [--no-calibrate]

Prints the time to prepare (load, compile the World), the diagnosis itself, the model runs it
made, the time per run and the verdict; `--case all` diagnoses every case of the corpus on the
same World and prints, per case, the truth beside what was selected, and how many of the runs
ran in populations; then five trials of a scan as one population (Trials.run_population, as
diagnose's scans run) against one by one: an effect's scan (copies of one Model) and a
restitution's (each copy on a Model of its own). Then runs
`tdem calibrate ... --params effects.air_drag.cd --no-recording` twice in a fresh process (the
first may compile the kernels, the second finds them in Taichi's cache) and prints both wall
times. Targets (issue 14): under 2 minutes on 2 cores for one diagnosis, under 20 s for one
calibration. `--cold-cache` gives both calibrate runs one empty Taichi kernel cache of their own
(the first then compiles, as on a fresh machine); `--json FILE` writes the figures printed
(benchmarks/scorecard.py reads them). The checkout this file belongs to is the one measured.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # measure this checkout, not an installed tdem
CORPUS = ROOT / "tests" / "data" / "yade_corpus"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="drag_rolling", help="a case of the YADE corpus")
    ap.add_argument("--max-evaluations", type=int, default=6)
    ap.add_argument("--no-calibrate", action="store_true", help="only the diagnosis")
    ap.add_argument("--no-diagnose", action="store_true", help="only the calibration")
    ap.add_argument("--cold-cache", action="store_true",
                    help="the calibrate runs with an empty Taichi kernel cache of their own (the first compiles)")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    a = ap.parse_args(argv)
    result = {}
    if not a.no_diagnose:
        result["diagnose"] = bench_diagnose(a)
    if not a.no_calibrate:
        result["calibrate"] = bench_calibrate(a.cold_cache)
    if a.json:
        import json

        a.json.write_text(json.dumps(result, indent=2))


def bench_calibrate(cold_cache: bool = False) -> list[dict]:
    """Two runs of `tdem calibrate` as a fresh command; their wall times and fits."""
    import json
    import os
    import subprocess
    import tempfile

    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    cache = tempfile.TemporaryDirectory(prefix="tdem-calibrate-cache-") if cold_cache else None
    if cache is not None:
        env["TI_OFFLINE_CACHE_FILE_PATH"] = cache.name
    print("\ntdem calibrate of one parameter (effects.air_drag.cd) on three 8 s tracks (air_drag.csv)"
          + (", an empty Taichi cache of its own:" if cold_cache else ":"))
    runs = []
    for attempt in ("first run", "second run"):
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            proc = subprocess.run([sys.executable, "-m", "tdem", "calibrate", str(CORPUS / "highwall.yaml"),
                                   str(CORPUS / "air_drag.csv"), "--params", "effects.air_drag.cd",
                                   "--out", out, "--no-recording"], capture_output=True, text=True, env=env)
            wall = time.perf_counter() - t0
            if proc.returncode != 0:
                sys.exit(f"tdem calibrate failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
            rep = json.loads((Path(out) / "calibration.json").read_text())
        print(f"  {attempt}: {wall:.1f} s wall (whole command: start, compile or cache, "
              f"{len(rep['iterations'])} runs), cd = {rep['fitted']['effects.air_drag.cd']:.3f}, RMSE "
              f"{rep['rmse_before']:.3f} -> {rep['rmse_after']:.3f} m")
        runs.append(dict(attempt=attempt, wall_s=wall, runs=len(rep["iterations"]),
                         cd=rep["fitted"]["effects.air_drag.cd"], rmse_before=rep["rmse_before"],
                         rmse_after=rep["rmse_after"], cold_cache=cold_cache and attempt == "first run"))
    if cache is not None:
        cache.cleanup()
    return runs


def bench_diagnose(a) -> list[dict]:
    """Each case's diagnosis timed on one prepared World; the figures printed, per case."""
    import json

    t0 = time.perf_counter()
    from tdem.app.diagnosis import diagnose
    from tdem.app.measure.cli import misfit_parameters, prepare
    from tdem.app.measurement import load

    meta = json.loads((CORPUS / "corpus.json").read_text())
    cases = list(meta["cases"]) if a.case == "all" else [a.case]
    setup = prepare(CORPUS / "highwall.yaml", CORPUS / f"{cases[0]}.csv", candidates=True)
    params, use = misfit_parameters(setup)
    setup.trials.run({c: None for c in setup.candidates})  # compiles the step kernel
    t1 = time.perf_counter()
    prepare_s = t1 - t0
    rows = []
    print(f"{len(setup.meas.tracks)} tracks of {setup.meas.t_max:.1f} s, {len(setup.candidates)} candidates "
          f"({', '.join(setup.candidates)}); prepare + compile {t1 - t0:.1f} s")
    for case in cases:
        setup.meas = load(CORPUS / f"{case}.csv", bodies=list(setup.compiled.block_names))
        count0, pop0 = setup.trials.count, setup.trials.population_runs
        t1 = time.perf_counter()
        d = diagnose(setup.trials, setup.candidates, setup.meas, setup.index, setup.masses, setup.radii,
                     setup.compiled.model.gravity, parameters=params, use_parameters=use,
                     max_evaluations=a.max_evaluations)
        t2 = time.perf_counter()
        runs = setup.trials.count - count0
        pops = setup.trials.population_runs - pop0
        truth = meta["cases"][case]
        print(f"\n{case}: hidden {truth['hidden'] or 'nothing'}, clock offset {truth['time_offset']:+.4f} s; "
              f"found {d['time_offset']:+.4f} s ({d['time_offset_source']})")
        print(f"  diagnose {t2 - t1:.1f} s ({runs} model runs, {(t2 - t1) / max(runs, 1):.2f} s per run; "
              f"{pops} of them in populations)")
        first = d["ranking"][0]
        print(f"  ranks first: {first['effect']} {first['fitted']} (RMSE cut {first['rmse_cut']:.0%}); "
              f"parameter misfit reaches {d['parameter_misfit']['rmse_cut']:.0%}")
        print("  verdict:", d["verdict"])
        rows.append(dict(case=case, tracks=len(setup.meas.tracks), track_s=setup.meas.t_max,
                         candidates=list(setup.candidates), prepare_s=prepare_s, diagnose_s=t2 - t1,
                         runs=runs, population_runs=pops, ranks_first=first["effect"],
                         hidden=truth["hidden"]))
    population(setup, use)
    return rows


def population(setup, use, size: int = 5, repeat: int = 3) -> None:
    """A scan's trials as one population (Trials.run_population, what diagnose's scans use) and
    one by one, alternating, fastest of `repeat`, the tracks compared bit for bit: air drag at
    `size` values no diagnosis tries (copies of one Model), then the restitution of the
    block-slope law (each copy on its own Model: use.model_for, as the parameter-misfit rival's
    scans)."""
    import numpy as np

    trials = setup.trials
    off = {c: None for c in setup.candidates}
    key = "contacts.block-slope.damping.restitution"
    scans = {"air drag": lambda k: [({**off, "air_drag": {"cd": 0.1 + 0.37 * j + 0.01 * k}}, None)
                                    for j in range(size)],
             "restitution": lambda k: [(off, {key: 0.2 + 0.07 * j + 0.003 * k}) for j in range(size)]}
    for what, scan in scans.items():
        walls = {"population": [], "one by one": []}
        same = True
        for k in range(repeat):
            runs = scan(k)
            models = [use.model_for(p) if p else None for _, p in runs]  # (compiled before the clock)
            t0 = time.perf_counter()
            trials.run_population([s for s, _ in runs], models)
            walls["population"].append(time.perf_counter() - t0)
            keys = [trials._resolve(s, None if m is None else m.tag)[1] for (s, _), m in zip(runs, models)]
            together = [trials._kept.pop(key) for key in keys]
            t0 = time.perf_counter()
            alone = []
            for s, p in runs:
                if p:
                    use(p)
                alone.append(trials.run(s))
            use(None)
            walls["one by one"].append(time.perf_counter() - t0)
            same = same and all(np.array_equal(a.position, b.position) and np.array_equal(a.impacts, b.impacts)
                                for a, b in zip(together, alone))
        print(f"\n{size} trials of a scan of {what}: as one population {min(walls['population']):.3f} s, one by "
              f"one {min(walls['one by one']):.3f} s (fastest of {repeat}); the same tracks bit for bit: "
              f"{'yes' if same else 'NO'}")


if __name__ == "__main__":
    main()
