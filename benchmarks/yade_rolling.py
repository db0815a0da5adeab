"""Rolling resistance in YADE 2023.02 (the corpus generator's, tests/data/yade_corpus/make_corpus.py)
and in tdem (tdem/effects/rolling_resistance.py), and why the corpus' rolling-resistance case
leaves 0.6 m of RMSE after the right effect is fitted.

1. A sphere of the corpus (0.25 m, 2650 kg/m^3, its contact law) rolls from rest down a plane
   inclined at ALPHA with rolling resistance mu_r, in both codes (YADE at its corpus step, 5e-5 s,
   the torque added by the generator's own rolling_resistance_torque): the acceleration along the
   slope against the closed form for rolling without slip,
   a = g (sin alpha - mu_r cos alpha) / (1 + I / (m r^2)), I / (m r^2) = 2/5.
2. The corpus' rolling-resistance case: tdem's scenario run with rolling resistance mu_r at
   several values, per track the position RMSE against the YADE data (at the corpus' clock
   offset), and for the drop track its closest approach to the bench edge (x 6.9118 m, z 8 m)
   between 2 and 3 s, in the data and in tdem (a sphere of radius 0.25 m touches the edge there).

    python benchmarks/yade_rolling.py              # needs `yade` for part 1; about a minute
    python benchmarks/yade_rolling.py --no-yade    # part 2 and tdem's part 1 only

Not a timed benchmark: the measurement behind the README's paragraph on the rolling-resistance case.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT / "tests" / "data" / "yade_corpus"
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(CORPUS))

ALPHA = 10.0                  # [deg] incline of part 1 (rolls without slip: tan 10 < 3.5 tan 30)
MU_R = (0.0, 0.05)            # rolling resistance coefficients of part 1
T_ROLL = 2.0                  # [s] rolling time of part 1 (the first 0.2 s left out of the fit)
SWEEP = (0.0, 0.04, 0.045, 0.048, 0.05, 0.055, 0.06)   # mu_r of part 2
BENCH_EDGE = (6.9118, 8.0)    # [m] (x, z) of the bench's outer edge (highwall.yaml)


def closed_form(mu_r: float) -> float:
    a = math.radians(ALPHA)
    return 9.81 * (math.sin(a) - mu_r * math.cos(a)) / 1.4


def incline_vertices(length: float = 200.0, half_width: float = 5.0):
    """Plane through the origin descending towards +x at ALPHA: 4 vertices, 2 triangles."""
    ca, sa = math.cos(math.radians(ALPHA)), math.sin(math.radians(ALPHA))

    def p(u, v):
        return [u * ca, v, -u * sa]

    return [p(-5, -half_width), p(length, -half_width), p(length, half_width), p(-5, half_width)], \
        [[0, 1, 2], [0, 2, 3]], np.array([sa, 0.0, ca])


def law():
    import make_corpus as mc

    return mc.read_scenario()


def along_slope_acceleration(t, vel) -> float:
    ca, sa = math.cos(math.radians(ALPHA)), math.sin(math.radians(ALPHA))
    v = vel[:, 0] * ca - vel[:, 2] * sa
    keep = t >= 0.2
    return float(np.polyfit(t[keep], v[keep], 1)[0])


# ------------------------------------------------------------------ inside YADE
def yade_main(spec_path: str, out_path: str) -> None:
    """Part 1 in YADE (`yade -n -j1 -x yade_rolling.py --yade SPEC OUT`): one sphere per mu_r, each
    on its own incline (masks keep them apart), velocity every 0.02 s."""
    import builtins

    spec = json.loads(Path(spec_path).read_text())
    sys.path.insert(0, spec["corpus"])  # yade runs this file with its own __file__
    import make_corpus as mc
    from yade import utils
    from yade.minieigenHP import Vector3
    from yade.wrapper import (Bo1_Facet_Aabb, Bo1_Sphere_Aabb, ForceResetter, FrictViscoMat, Ig2_Facet_Sphere_ScGeom,
                              InsertionSortCollider, InteractionLoop, Ip2_FrictViscoMat_FrictViscoMat_FrictViscoPhys,
                              Law2_ScGeom_FrictViscoPhys_CundallStrackVisco, NewtonIntegrator, Omega, PyRunner)

    O = Omega()
    g = spec["law"]
    r, m, dt = g["radius"], g["mass"], g["dt"]
    mat = FrictViscoMat(young=0.75 * g["kn"] / r, poisson=g["kt"] / g["kn"],
                        betan=mc.damping_ratio(g["restitution"]), density=g["density"],
                        frictionAngle=math.radians(g["friction_deg"]))
    O.materials.append(mat)
    V, T, n = incline_vertices()
    ids, mus = [], spec["mu_r"]
    for k, mu in enumerate(mus):
        shift = Vector3(0.0, 20.0 * k, 0.0)
        for a, b, c in T:
            O.bodies.append(utils.facet([Vector3(*V[a]) + shift, Vector3(*V[b]) + shift, Vector3(*V[c]) + shift],
                                        material=mat, mask=0b0010 << k))
        ids.append(O.bodies.append(utils.sphere(Vector3(*(n * (r - 1e-6))) + shift, r, material=mat,
                                                mask=0b0010 << k)))
    O.dt = dt

    def hidden():
        for b, mu in zip(ids, mus):
            for i in O.interactions.withBody(b):
                if i.isReal and mu > 0:
                    O.forces.addT(b, mc.rolling_resistance_torque(i, O.bodies[b], mu, r, m, dt))

    builtins.rolling_hidden = hidden
    O.engines = [
        ForceResetter(),
        InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Facet_Aabb()]),
        InteractionLoop([Ig2_Facet_Sphere_ScGeom()], [Ip2_FrictViscoMat_FrictViscoMat_FrictViscoPhys()],
                        [Law2_ScGeom_FrictViscoPhys_CundallStrackVisco()]),
        PyRunner(command="rolling_hidden()", iterPeriod=1),
        NewtonIntegrator(damping=0.0, gravity=(0, 0, -9.81)),
    ]
    per = int(round(0.02 / dt))
    rec = []
    for _ in range(int(round(T_ROLL / 0.02))):
        O.run(per, True)
        rec.append([O.iter * dt] + [c for b in ids for c in O.bodies[b].state.vel])
    np.save(out_path, np.array(rec))


def yade_incline(g) -> list[float]:
    with tempfile.TemporaryDirectory() as tmp:
        spec, out = Path(tmp) / "spec.json", Path(tmp) / "rec.npy"
        spec.write_text(json.dumps({"law": g, "mu_r": list(MU_R), "corpus": str(CORPUS)}))
        proc = subprocess.run(["yade", "-n", "-j1", "-x", str(Path(__file__).resolve()), "--yade", str(spec),
                               str(out)], capture_output=True, text=True)
        if proc.returncode != 0 or not out.is_file():
            sys.exit(f"yade failed ({proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
        rec = np.load(out)
    return [along_slope_acceleration(rec[:, 0], rec[:, 1 + 3 * k:4 + 3 * k]) for k in range(len(MU_R))]


# ------------------------------------------------------------------ tdem
def tdem_incline(g) -> list[float]:
    from dsl.builder import ModelBuilder
    from tdem import World, backend
    from tdem.effects import create

    backend.init("cpu")
    out = []
    for mu in MU_R:
        b = ModelBuilder()
        b.set_gravity([0, 0, -9.81])
        V, T, n = incline_vertices()
        b.add_facets(V, T, group="slope")
        b.set_contact("ball", "slope", kn=g["kn"], kt=g["kt"], friction_deg=g["friction_deg"],
                      restitution=g["restitution"], friction_while_pulling=True)
        b.add_sphere("ball", radius=g["radius"], density=g["density"], position=list(n * (g["radius"] - 1e-6)),
                     group="ball")
        w = World(b.finalize(), dt=g["dt"], effects=create([{"name": "rolling_resistance",
                                                             "params": {"coefficient": mu}, "active": mu > 0}]))
        per = int(round(0.02 / g["dt"]))
        t, v = [], []
        for _ in range(int(round(T_ROLL / 0.02))):
            w.step(per)
            t.append(w.time)
            v.append(w.body_state()["velocity"][0].copy())
        out.append(along_slope_acceleration(np.array(t), np.array(v)))
    return out


def corpus_sweep() -> None:
    from tdem.app.comparison import model_at
    from tdem.app.measure.cli import prepare
    from tdem.app.measurement import load

    meta = json.loads((CORPUS / "corpus.json").read_text())
    case = meta["cases"]["rolling_resistance"]
    s = prepare(CORPUS / "highwall.yaml", CORPUS / case["file"], candidates=True)
    meas = load(CORPUS / case["file"], bodies=list(s.compiled.block_names))
    tau = case["time_offset"]
    ex, ez = BENCH_EDGE
    drop = meas.tracks["ball.drop"]
    near = (drop.t + tau > 2.0) & (drop.t + tau < 3.0)
    d_data = np.hypot(drop.position[near, 0] - ex, drop.position[near, 2] - ez)
    print(f"\ncorpus case rolling_resistance (truth mu_r {case['hidden']['mu_r']}), clock offset {tau:+.4f} s; "
          f"drop track's closest approach to the bench edge in the data (1 cm noise): {d_data.min():.3f} m "
          f"at model time {drop.t[near][np.argmin(d_data)] + tau:.2f} s (radius 0.25 m)")
    print(f"{'mu_r':>6} | {'RMSE drop':>9} {'roll_off':>8} {'throw':>7} {'all':>7} | {'tdem closest':>12} "
          f"| tdem's drop touches the edge")
    for mu in SWEEP:
        tr = s.trials.run({c: ({"coefficient": mu} if c == "rolling_resistance" and mu > 0 else None)
                           for c in s.candidates})
        rm, sse, n = [], 0.0, 0
        for body, m in meas.tracks.items():
            e = m.position - model_at(tr, s.index[body], m.t + tau)
            rm.append(math.sqrt(float(np.mean(np.sum(e * e, axis=1)))))
            sse, n = sse + float(np.sum(e * e)), n + m.t.size
        b = s.index["ball.drop"]
        tt = np.arange(2.0, 3.0, 1e-3)
        p = model_at(tr, b, tt)
        d = np.hypot(p[:, 0] - ex, p[:, 2] - ez)
        touch = [(a, c) for a, c in tr.contacts[b] if 2.0 < a < 3.0]
        print(f"{mu:6.3f} | {rm[0]:9.3f} {rm[1]:8.3f} {rm[2]:7.3f} {math.sqrt(sse / n):7.3f} | {d.min():12.3f} | "
              + (f"yes, {touch[0][0]:.3f}-{touch[0][1]:.3f} s" if touch else "no"))


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-yade", action="store_true", help="skip YADE's part 1")
    a = ap.parse_args()
    g = law()
    td = tdem_incline(g)
    yd = None if a.no_yade else yade_incline(g)
    print(f"sphere rolling from rest down a {ALPHA:g} deg incline (dt {g['dt']:g} s), acceleration along the "
          f"slope [m/s^2], fitted over 0.2-{T_ROLL:g} s:")
    print(f"{'mu_r':>6} {'closed form':>11} {'tdem':>8} {'YADE':>8}")
    for k, mu in enumerate(MU_R):
        y = f"{yd[k]:8.4f}" if yd else f"{'-':>8}"
        print(f"{mu:6.3f} {closed_form(mu):11.4f} {td[k]:8.4f} {y}")
    corpus_sweep()


if __name__ == "__main__":
    if "--yade" in sys.argv:
        k = sys.argv.index("--yade")
        yade_main(sys.argv[k + 1], sys.argv[k + 2])
        sys.exit(0)
    main()
