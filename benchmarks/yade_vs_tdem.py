"""tdem's own trajectories against YADE's on the control of the YADE corpus (no hidden effect, no
noise, the model clock): position RMSE over the first 3 s and over 8 s, where each track first
parts from YADE's by 5 cm and in which phase, and the rebound at the first impacts of each code:
as the corpus scenario runs (YADE's time step, 5e-5 s, and YADE's Coulomb cap), with tdem's
default Coulomb cap instead (friction_while_pulling false), at coarser steps (1e-4 s, 2.5e-4 s),
and, when `yade` is installed, with the dashpot off in both codes (restitution 1).

    python benchmarks/yade_vs_tdem.py [--no-yade]      # about 2 minutes

The YADE tracks are tests/data/yade_corpus/control_exact.csv (make_corpus.py); the tdem scenario
is tests/data/yade_corpus/highwall.yaml. Not a timed benchmark: a measurement the README quotes.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "data" / "yade_corpus"))
CORPUS = ROOT / "tests" / "data" / "yade_corpus"


def tdem_track(overrides=()):
    import dsl
    from tdem.app.comparison import Trials
    from tdem.world import World

    c = dsl.compile(dsl.load(CORPUS / "highwall.yaml", overrides=list(overrides)))
    w = World(c.model, dt=c.timestep, safety=c.safety or 0.2)
    return Trials(w, 8.0, c.output_every).run(), list(c.model.body_names)


def report(label, track, names, yade) -> None:
    from tdem.app.comparison import PHASES, compare, model_at, phases_at

    print(f"\n{label}")
    print(f"  {'track':16s} {'RMSE 0-3 s':>10} {'RMSE 0-8 s':>10}  parts by 5 cm at")
    res_all = {3.0: [], 8.0: []}
    for body, tr in yade.tracks.items():
        b = names.index(body)
        r = tr.position - model_at(track, b, tr.t)
        err = np.linalg.norm(r, axis=1)
        row = []
        for T in (3.0, 8.0):
            sel = tr.t <= T + 1e-9
            res_all[T].append(r[sel])
            row.append(float(np.sqrt(np.mean(err[sel] ** 2))))
        k = int(np.argmax(err > 0.05))
        where = "never"
        if err[k] > 0.05:
            ph = phases_at(track, b, tr.t[max(k - 5, 0):k + 1], False)
            names_ph = sorted({PHASES[p] for p in ph})
            where = f"t = {tr.t[k]:.2f} s (tdem's phase over the 0.1 s before: {', '.join(names_ph)})"
        print(f"  {body:16s} {row[0]:10.3f} {row[1]:10.3f}  {where}")
    tot = [float(np.sqrt(np.mean(np.sum(np.concatenate(res_all[T]) ** 2, axis=1)))) for T in (3.0, 8.0)]
    print(f"  {'all':16s} {tot[0]:10.3f} {tot[1]:10.3f}")
    rep = compare(track, yade, {n: names.index(n) for n in yade.tracks}, 0.0, [0, 0, -9.81])
    print(f"  first impacts: {'track':16s} {'t [s]':>6} {'|v_in|':>7} {'e tdem':>7} {'e YADE':>7} "
          f"{'direction':>9}  (speed ratio out/in; YADE's from parabolas of its positions)")
    for body, b in rep["bodies"].items():
        for im in b["impacts"][:2]:
            if im.get("measured_ratio") is None:
                continue
            print(f"  {'':15s} {body:16s} {im['t_start']:6.2f} {np.linalg.norm(im['model_v_in']):7.2f} "
                  f"{im['model_ratio']:7.3f} {im['measured_ratio']:7.3f} {im['direction_error_deg']:8.1f}°")


def yade_tracks(restitution: float | None):
    import make_corpus as mc

    from tdem.app.measurement import Measurement, Track

    if restitution is None:
        from tdem.app.measurement import load

        return load(CORPUS / "control_exact.csv")
    geo = mc.read_scenario()
    geo["restitution"] = restitution
    raw = mc.run_case(geo, {}, 0, 8.0 + 1e-9)
    names = [r["name"] for r in geo["releases"]]
    pos = raw[:, 1:].reshape(raw.shape[0], len(names), 3)
    return Measurement("yade", {n: Track(raw[:, 0].copy(), pos[:, k].copy()) for k, n in enumerate(names)})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-yade", action="store_true", help="only the committed control (no YADE run)")
    a = ap.parse_args()
    import make_corpus as mc

    import tdem

    tdem.init("cpu")
    yade = yade_tracks(None)
    track, names = tdem_track()
    report(f"control, as the corpus scenario runs it (dt {mc.YADE_DT:g} s, as YADE; friction_while_pulling "
           "as YADE)", track, names, yade)
    track, names = tdem_track(["contacts.block-slope.friction_while_pulling=false"])
    report("control, tdem's default Coulomb cap (no friction while the dashpot pulls)", track, names, yade)
    for dt in ("1.0e-4", "2.5e-4"):
        track, names = tdem_track([f"timestep={{dt: {dt}}}"])
        report(f"control, tdem at dt {float(dt):g} s (YADE at {mc.YADE_DT:g} s)", track, names, yade)
    if a.no_yade or shutil.which("yade") is None:
        return
    track, names = tdem_track(["contacts.block-slope.damping={ratio: 0.0}"])
    report(f"dashpot off in both codes (restitution 1), dt {mc.YADE_DT:g} s", track, names, yade_tracks(1.0))


if __name__ == "__main__":
    main()
