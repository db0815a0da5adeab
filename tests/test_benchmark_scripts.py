"""The pile benchmarks run (a script that imports fine can still fail inside a kernel: the team's
new argument of World._advance broke profile_pile.py unnoticed). A 64-sphere pile, settled for
600 steps, through bench_pile.py (with the bare kernel beside, pile_bare.py) and profile_pile.py as
a user runs them; what they print and write is checked for sense, not for speed. (bench_team.py
is not run here: its team World would compile for ~7 s of the suite, and the team's steps are
tests/test_stepping.py's.)"""

import json
import math
import shutil
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


def _import(name):
    if str(BENCH) not in sys.path:
        sys.path.insert(0, str(BENCH))
    return __import__(name)


def test_bench_pile_and_profile_pile_run_on_a_small_pile(tmp_path, capsys):
    out = tmp_path / "pile.json"
    # where YADE is installed, it runs beside, from tdem's pile once settled (6000 steps; --yade-start tdem)
    yade = ["--engine", "both", "--yade-start", "tdem", "--yade-settle", "50"] if shutil.which("yade") else [
        "--engine", "tdem"]
    assert _import("bench_pile").main(["--sizes", "64", *yade, "--steps", "50", "--repeat", "1",
                                       "--warmup", "6000", "--bare", "--bare-features",
                                       "law+books+bodies+loops+orientation+watch", "--json", str(out)]) == 0
    result = json.loads(out.read_text())[0]
    row = result["tdem"]
    if shutil.which("yade"):
        # the same dense pile in both codes: YADE's contact count within a tenth of tdem's
        assert result["yade"]["start"] == "tdem" and result["yade"]["warmup_steps"] == 50
        assert abs(result["yade"]["contacts_end"] - row["contacts_end"]) <= 0.1 * row["contacts_end"]
    assert row["spheres"] == 64 and row["steps"] == 50 and row["contacts_end"] > 0
    assert math.isfinite(row["sphere_steps_per_s"]) and row["sphere_steps_per_s"] > 0
    assert 0 < row["bandwidth_fraction"] and row["bytes_per_sphere_step"] > 100
    # the bare kernel (pile_bare.py, a code of its own) on tdem's settled pile: about as many
    # contacts (its walls are planes, its law leaner), a finite rate; and so with tdem's features
    assert [b["features"] for b in result["bare"]] == [[], ["law", "books", "bodies", "loops", "orientation", "watch"]]
    for bare in result["bare"]:
        assert abs(bare["contacts_end"] - row["contacts_end"]) <= 0.1 * row["contacts_end"], (bare, row)
        assert math.isfinite(bare["sphere_steps_per_s"]) and bare["sphere_steps_per_s"] > 0
    capsys.readouterr()
    assert _import("profile_pile").main(["--spheres", "64", "--warmup", "600", "--repeat", "2"]) == 0
    printed = capsys.readouterr().out
    for phase in ("step", "pair pass", "facets + gather", "place spheres", "rebuild"):
        line = next(l for l in printed.splitlines() if l.startswith(phase + " "))
        assert float(line.split()[-4]) > 0, line
