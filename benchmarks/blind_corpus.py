"""Diagnose on YADE tracks that the test corpus does not hold: the same slope, sphere and releases
(tests/data/yade_corpus/highwall.yaml) with other hidden values, most of them weaker, two
effects at once where one hides the other, base values other than the scenario's (which the
parameter-misfit rival should claim), YADE's own local damping, which is no candidate effect
(it is a base parameter of the model: the rival should find it), and two effects that neither a
candidate nor a base parameter holds (a wind, a softer toe floor), where the verdict should say
that what is left is not among them. Nothing in tdem was tuned on the first six; the damping was
added to the rival after a drag had been claimed for it.

    python benchmarks/blind_corpus.py               # needs `yade` (Debian package yade); ~10 min
    python benchmarks/blind_corpus.py --keep DIR    # and keep the tracks (DIR/<case>.csv, truth.json)
    python benchmarks/blind_corpus.py --tracks DIR  # diagnose the kept tracks again (no YADE)
    python benchmarks/blind_corpus.py --tracks DIR --degrade 25:0.05   # at 25 Hz, 5 cm more noise

The tracks are made as tests/data/yade_corpus/make_corpus.py makes the corpus (its YADE script,
its 50 Hz, 1 cm noise, a clock started 0.05-0.35 s before the release), from seed 77. Each case is
diagnosed as `tdem diagnose` does (four candidates, the parameter-misfit rival, forward selection),
all on one World, and the table gives the truth beside what was selected and the verdict.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT / "tests" / "data" / "yade_corpus"
sys.path.insert(0, str(ROOT))  # measure this checkout, not an installed tdem
sys.path.insert(0, str(CORPUS))

SEED = 77
CASES = {
    "drag_weak": {"cd": 3.0},
    "rolling_weak": {"mu_r": 0.02},
    "side_weak": {"a_side": 0.1},
    "restitution_weak": {"exponent": 0.12, "reference_speed": 1.0},
    "side_and_restitution": {"a_side": 0.2, "exponent": 0.2, "reference_speed": 1.0},
    "control": {},
    # (after the control, so that the cases above keep their clock offsets and noise from the seed)
    "friction_36": {"friction_deg": 36.0},
    "restitution_03": {"restitution": 0.3},
    "local_damping_005": {"local_damping": 0.05},
    "local_damping_02": {"local_damping": 0.2},
    # effects outside both the candidates and the base parameters, which the verdict should say so
    "wind": {"cd": 5.0, "wind": [0.0, 4.0, 0.0]},
    "soft_toe_floor": {"facet_restitution": {"facets": [8, 9], "restitution": 0.2}},
}
"""case -> the hidden values (make_corpus.py's names: cd, mu_r, a_side, exponent; friction_deg and
restitution: YADE's base values other than the scenario's, a parameter misfit; local_damping:
YADE's NewtonIntegrator damping, which no candidate effect holds; wind: the air moving at that
velocity [m/s], which the drag of cd acts against and no candidate fits; facet_restitution: the toe
floor's two facets (YADE ids 8, 9) rebounding at 0.2 where the rest does at 0.4, which neither a
candidate nor the one block-slope restitution can be)"""


def make_tracks(folder: Path) -> dict:
    """Each case's tracks as <case>.csv in folder; returns the truth (hidden values, clock offset)."""
    import numpy as np

    import make_corpus as mc

    geo = mc.read_scenario()
    names = [r["name"] for r in geo["releases"]]
    rng = np.random.default_rng(SEED)
    release = np.array([r["position"] for r in geo["releases"]], float)
    truth = {}
    for case, hidden in CASES.items():
        offset_steps = int(rng.integers(int(0.05 / geo["dt"]), int(0.35 / geo["dt"])))
        c = offset_steps * geo["dt"]
        raw = mc.run_case(geo, hidden, offset_steps, mc.T_MEASURED - c + 1e-9)
        t_model = raw[:, 0]
        pos = raw[:, 1:].reshape(t_model.size, len(names), 3)
        t_meas = np.round((t_model + c) * mc.RATE) / mc.RATE
        t_before = np.arange(0.0, t_meas[0] - 0.5 / mc.RATE, 1.0 / mc.RATE)  # at rest at the release
        t_all = np.concatenate([t_before, t_meas])
        p_all = np.concatenate([np.repeat(release[None], t_before.size, axis=0), pos])
        p_all = p_all + rng.normal(0.0, mc.NOISE, p_all.shape)
        mc.write_csv(folder / f"{case}.csv", names, t_all, p_all)
        truth[case] = {"hidden": hidden, "time_offset": -c}
        print(f"made {case}: hidden {hidden or 'nothing'}, clock offset {-c:+.4f} s", flush=True)
    (folder / "truth.json").write_text(json.dumps(truth, indent=1) + "\n")
    return truth


def degrade(src: Path, dst: Path, truth: dict, rate: float, noise: float) -> None:
    """The tracks of src at `rate` [Hz] (every k-th sample of the 50 Hz ones) with Gaussian noise of
    `noise` [m] per coordinate added to their own 1 cm, written to dst (the rates and scatter of
    field data: video at 25 Hz, a drone at 10 Hz)."""
    import numpy as np

    import make_corpus as mc

    every = max(1, int(round(mc.RATE / rate)))
    dst.mkdir(parents=True, exist_ok=True)
    for case in truth:
        # each case's noise from a seed of its own, so that --cases gives the same tracks as a whole run
        rng = np.random.default_rng([SEED + 1, list(CASES).index(case)])
        lines = (src / f"{case}.csv").read_text().splitlines()
        times = sorted({line.split(",", 1)[0] for line in lines[1:]}, key=float)[::every]
        keep = set(times)
        out = [lines[0]]
        for line in lines[1:]:
            t, body, *xyz = line.split(",")
            if t in keep:
                x, y, z = (float(v) + rng.normal(0.0, noise) for v in xyz)
                out.append(f"{t},{body},{x:.4f},{y:.4f},{z:.4f}")
        (dst / f"{case}.csv").write_text("\n".join(out) + "\n")


def diagnose_all(folder: Path, truth: dict) -> list[dict]:
    from tdem.app.diagnosis import diagnose
    from tdem.app.measure.cli import misfit_parameters, prepare
    from tdem.app.measurement import load

    setup = prepare(CORPUS / "highwall.yaml", folder / f"{next(iter(truth))}.csv", candidates=True)
    params, use = misfit_parameters(setup)
    rows = []
    for case, t in truth.items():
        setup.meas = load(folder / f"{case}.csv", bodies=list(setup.compiled.block_names))
        t0 = time.perf_counter()
        d = diagnose(setup.trials, setup.candidates, setup.meas, setup.index, setup.masses, setup.radii,
                     setup.compiled.model.gravity, parameters=params, use_parameters=use)
        wall = time.perf_counter() - t0
        selected = "; ".join(f"{s['effect']} " + ", ".join(f"{k} {_fmt(v)}" for k, v in s["fitted"].items())
                             for s in d["selected"]) or "none"
        if not d["selected"] and "wrong parameters explain it" in d["verdict"]:
            # which base values the rival moved (the last part of each key: its name)
            selected += " (wrong parameters: " + ", ".join(
                f"{k.rsplit('.', 1)[-1]} {_fmt(v)}" for k, v in d["parameter_misfit"]["fitted"].items()) + ")"
        rows.append(dict(case=case, hidden=t["hidden"], selected=selected, verdict=d["verdict"], seconds=wall,
                         offset_true=t["time_offset"], offset_found=d["time_offset"]))
        print(f"\n{case}: hidden {t['hidden'] or 'nothing'}; selected: {selected} ({wall:.1f} s)\n  verdict: "
              f"{d['verdict']}", flush=True)
    return rows


def _fmt(v) -> str:
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(f"{x:.3g}" for x in v) + "]"
    return f"{v:.3g}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--keep", metavar="DIR", default=None, help="write the tracks to DIR and keep them")
    ap.add_argument("--tracks", metavar="DIR", default=None,
                    help="diagnose the tracks an earlier --keep DIR wrote (no YADE run)")
    ap.add_argument("--degrade", metavar="RATE:NOISE", default=None,
                    help="diagnose the tracks at RATE Hz with NOISE m more noise per coordinate (e.g. 25:0.05)")
    ap.add_argument("--cases", default=None, help="comma-separated cases to diagnose (default all)")
    ap.add_argument("--json", default=None, help="also write the rows to this file")
    a = ap.parse_args(argv)

    def run(folder: Path, truth: dict) -> list[dict]:
        truth = {c: truth[c] for c in (a.cases.split(",") if a.cases else CASES) if c in truth}
        if not a.degrade:
            return diagnose_all(folder, truth)
        rate, noise = (float(v) for v in a.degrade.split(":"))
        with tempfile.TemporaryDirectory(prefix="tdem-blind-degraded-") as tmp:
            degrade(folder, Path(tmp), truth, rate, noise)
            return diagnose_all(Path(tmp), truth)

    if a.tracks:
        folder = Path(a.tracks)
        rows = run(folder, json.loads((folder / "truth.json").read_text()))
    elif shutil.which("yade") is None:
        print("blind_corpus.py needs YADE (apt-get install -y yade)", file=sys.stderr)
        return 2
    else:
        with tempfile.TemporaryDirectory(prefix="tdem-blind-") as tmp:
            folder = Path(a.keep) if a.keep else Path(tmp)
            folder.mkdir(parents=True, exist_ok=True)
            rows = run(folder, make_tracks(folder))
    print("\n| case | hidden in YADE | selected by tdem diagnose | diagnose [s] |\n|---|---|---|---|")
    for r in rows:
        hidden = ", ".join(f"{k} {_fmt(v) if not isinstance(v, dict) else v}" for k, v in r["hidden"].items()
                           if k != "reference_speed") or "none"
        print(f"| {r['case']} | {hidden} | {r['selected']} | {r['seconds']:.1f} |")
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
