"""Wall time of `tdem diagnose` on three 8 s tracks with four candidate effects: the YADE-made
case with drag and rolling resistance together (tests/data/yade_corpus/drag_rolling.csv), as the
command runs it (parameter-misfit rival, forward selection), in one process.

    python benchmarks/bench_diagnose.py [--case drag_rolling] [--max-evaluations 6]

Prints the time to prepare (load, compile the World), the diagnosis itself, the model runs it
made, the time per run and the verdict. Target (issue 14): under 2 minutes on 2 cores. The
checkout this file belongs to is the one measured.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # measure this checkout, not an installed tdem
CORPUS = ROOT / "tests" / "data" / "yade_corpus"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="drag_rolling", help="a case of the YADE corpus")
    ap.add_argument("--max-evaluations", type=int, default=6)
    a = ap.parse_args()
    t0 = time.perf_counter()
    from tdem.diagnosis import diagnose
    from tdem.measure.cli import misfit_parameters, prepare

    setup = prepare(CORPUS / "highwall.yaml", CORPUS / f"{a.case}.csv", candidates=True)
    params, use = misfit_parameters(setup)
    setup.trials.run({c: None for c in setup.candidates})  # compiles the step kernel
    t1 = time.perf_counter()
    count0 = setup.trials.count
    d = diagnose(setup.trials, setup.candidates, setup.meas, setup.index, setup.masses, setup.radii,
                 setup.compiled.model.gravity, parameters=params, use_parameters=use,
                 max_evaluations=a.max_evaluations)
    t2 = time.perf_counter()
    runs = setup.trials.count - count0
    print(f"case {a.case}: {len(setup.meas.tracks)} tracks of {setup.meas.t_max:.1f} s, "
          f"{len(setup.candidates)} candidates ({', '.join(setup.candidates)})")
    print(f"{'prepare + compile':24s} {t1 - t0:8.1f} s")
    print(f"{'diagnose':24s} {t2 - t1:8.1f} s   ({runs} model runs, {(t2 - t1) / max(runs, 1):.2f} s per run)")
    print(f"{'total':24s} {t2 - t0:8.1f} s")
    print("verdict:", d["verdict"])


if __name__ == "__main__":
    main()
