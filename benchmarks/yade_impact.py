"""One impact of a sphere on a flat facet in YADE 2023.02 and in tdem, with the contact law of the
YADE corpus (tests/data/yade_corpus/highwall.yaml: kn 1e8 N/m, kt 0.3 kn, friction 30 deg,
restitution 0.4, a 0.25 m rock sphere), no gravity: normal and oblique impacts at
5, 12.9 and 19 m/s. Prints per impact the normal and tangential restitution, the spin after
(omega R / v_t), the speed ratio out/in and the number of steps in contact, for both codes, and
the closed form of the normal restitution, at three time steps (2.5e-4 s, the tdem scenario's;
1e-4 s; 5e-5 s, YADE's in the corpus) and with tdem's law as it is and with
friction_while_pulling (YADE's Coulomb cap, |F_t| <= tan(phi) |F_n| also while the dashpot pulls).

    python benchmarks/yade_impact.py            # needs `yade`; about a minute
    python benchmarks/yade_impact.py --young-factor 1 --dt 2.5e-4   # YADE's Kn with E = kn / R

Not a timed benchmark: the measurement behind the README's paragraph on tdem against YADE.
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
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "data" / "yade_corpus"))

SPEEDS = (5.0, 12.9, 19.0)            # [m/s] impact speeds
ANGLES = (90.0, 45.0, 20.0)           # [deg] impact direction above the facet plane
GAP = 2.0e-3                          # [m] initial gap between sphere and facet
SPACING = 3.0                         # [m] between the spheres of one run (they never meet)


def cases():
    out = []
    for s in SPEEDS:
        for a in ANGLES:
            vn, vt = s * math.sin(math.radians(a)), s * math.cos(math.radians(a))
            out.append({"speed": s, "angle": a, "vn": vn, "vt": vt})
    return out


def law():
    import make_corpus as mc

    g = mc.read_scenario()
    out = {k: g[k] for k in ("kn", "kt", "friction_deg", "restitution", "radius", "density", "mass", "dt")}
    out["damping_ratio"] = mc.damping_ratio(g["restitution"])
    return out


def steps_needed(g) -> int:
    contact = math.pi * math.sqrt(g["mass"] / g["kn"])
    slowest = min(c["vn"] for c in cases())
    return int((GAP / slowest + 2.0 * contact) / g["dt"]) + 5


# ------------------------------------------------------------------ inside YADE
def yade_main(spec_path: str, out_path: str) -> None:
    """Run all impacts in one YADE scene (`yade -n -j1 -x yade_impact.py --yade SPEC OUT`); save
    each sphere's velocity, angular velocity and height at every step."""
    from yade import utils
    from yade.minieigenHP import Vector3
    from yade.wrapper import (Bo1_Facet_Aabb, Bo1_Sphere_Aabb, ForceResetter, FrictViscoMat, Ig2_Facet_Sphere_ScGeom,
                              InsertionSortCollider, InteractionLoop, Ip2_FrictViscoMat_FrictViscoMat_FrictViscoPhys,
                              Law2_ScGeom_FrictViscoPhys_CundallStrackVisco, NewtonIntegrator, Omega)

    O = Omega()
    spec = json.loads(Path(spec_path).read_text())
    g, cs = spec["law"], spec["cases"]
    r = g["radius"]
    mat = FrictViscoMat(young=g["young_factor"] * g["kn"] / r, poisson=g["kt"] / g["kn"], betan=g["damping_ratio"],
                        density=g["density"], frictionAngle=math.radians(g["friction_deg"]))
    O.materials.append(mat)
    L = SPACING * (len(cs) + 2)
    O.bodies.append([utils.facet([Vector3(-L, -L, 0), Vector3(L, -L, 0), Vector3(L, L, 0)], material=mat),
                     utils.facet([Vector3(-L, -L, 0), Vector3(L, L, 0), Vector3(-L, L, 0)], material=mat)])
    ids = []
    for k, c in enumerate(cs):
        s = utils.sphere(Vector3(SPACING * k - L / 2, 0.0, r + GAP), r, material=mat)
        ids.append(O.bodies.append(s))
        s.state.vel = Vector3(c["vt"], 0.0, -c["vn"])
    O.dt = g["dt"]
    O.engines = [
        ForceResetter(),
        InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Facet_Aabb()]),
        InteractionLoop([Ig2_Facet_Sphere_ScGeom()], [Ip2_FrictViscoMat_FrictViscoMat_FrictViscoPhys()],
                        [Law2_ScGeom_FrictViscoPhys_CundallStrackVisco()]),
        NewtonIntegrator(damping=0.0, gravity=(0, 0, 0)),
    ]
    rec = []
    kn_seen = []
    for _ in range(spec["steps"]):
        O.run(1, True)
        rec.append([[*O.bodies[b].state.vel, *O.bodies[b].state.angVel, O.bodies[b].state.pos[2]] for b in ids])
        for i in O.interactions:
            if i.isReal and not kn_seen:
                kn_seen.append([i.phys.kn, i.phys.ks, i.phys.cn, i.phys.cn_crit])
    np.save(out_path, np.array(rec))
    Path(out_path + ".json").write_text(json.dumps({"kn, ks, cn, cn_crit": kn_seen[0] if kn_seen else None}))


def run_yade(g, cs, steps):
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "spec.json"
        out = Path(tmp) / "rec.npy"
        spec.write_text(json.dumps({"law": g, "cases": cs, "steps": steps}))
        proc = subprocess.run(["yade", "-n", "-j1", "-x", str(Path(__file__).resolve()), "--yade", str(spec),
                               str(out)], capture_output=True, text=True)
        if proc.returncode != 0 or not out.is_file():
            sys.exit(f"yade failed ({proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
        return np.load(out), json.loads(Path(str(out) + ".json").read_text())


# ------------------------------------------------------------------ tdem
def run_tdem(g, cs, steps, friction_while_pulling=False):
    from dsl.builder import ModelBuilder
    from tdem import World

    b = ModelBuilder()
    b.set_gravity([0, 0, 0])
    L = SPACING * (len(cs) + 2)
    b.add_facets([[-L, -L, 0], [L, -L, 0], [L, L, 0], [-L, L, 0]], [[0, 1, 2], [0, 2, 3]], group="floor")
    b.set_contact("ball", "floor", kn=g["kn"], kt=g["kt"], friction_deg=g["friction_deg"],
                  restitution=g["restitution"], friction_while_pulling=friction_while_pulling)
    r = g["radius"]
    for k, c in enumerate(cs):
        b.add_sphere(f"s{k}", radius=r, density=g["density"], position=[SPACING * k - L / 2, 0.0, r + GAP],
                     velocity=[c["vt"], 0, -c["vn"]], group="ball")
    w = World(b.finalize(), dt=g["dt"])
    n = len(cs)
    rec = []
    for _ in range(steps):
        w.step(1)
        st = w.body_state()
        rec.append(np.column_stack([st["velocity"][:n], st["angular_velocity"][:n], st["position"][:n, 2]]))
    return np.array(rec)


def summarise(rec, cs, g):
    """Per case: (e_n, e_t, omega R / v_t, speed ratio, steps in contact)."""
    r = g["radius"]
    rows = []
    for k, c in enumerate(cs):
        v = rec[-1, k]
        inside = rec[:, k, 6] < r
        e_n = v[2] / c["vn"]
        e_t = v[0] / c["vt"] if c["vt"] > 1e-9 else float("nan")
        spin = v[4] * r / c["vt"] if c["vt"] > 1e-9 else float("nan")
        ratio = math.hypot(v[0], v[2]) / c["speed"]
        rows.append((e_n, e_t, spin, ratio, int(inside.sum())))
    return rows


def table(g, cs, steps) -> None:
    td = summarise(run_tdem(g, cs, steps), cs, g)
    tp = summarise(run_tdem(g, cs, steps, friction_while_pulling=True), cs, g)
    yd_rec, info = run_yade(g, cs, steps)
    yd = summarise(yd_rec, cs, g)
    mu = math.tan(math.radians(g["friction_deg"]))
    e = g["restitution"]
    zeta = g["damping_ratio"]
    kn, ks, cn, _ = info["kn, ks, cn, cn_crit"]
    print(f"\ndt = {g['dt']:.3g} s: {math.pi * math.sqrt(g['mass'] / g['kn']) / math.sqrt(1 - zeta ** 2) / g['dt']:.1f} "
          f"steps per contact; YADE's contact: kn {kn:.4g} N/m, ks {ks:.4g} N/m, c_n {cn:.4g} N s/m "
          f"(tdem: kn {g['kn']:.4g}, kt {g['kt']:.4g}, c_n = 2 zeta sqrt(m kn) = {2 * zeta * math.sqrt(g['mass'] * g['kn']):.4g})")
    print("tdem: its default law (no friction while the dashpot pulls); +pull: friction_while_pulling: true")
    print(f"{'speed':>5} {'angle':>5} | {'e_n tdem':>8} {'YADE':>6} | {'e_t tdem':>8} {'+pull':>6} {'YADE':>6} | "
          f"{'wR/vt tdem':>10} {'+pull':>6} {'YADE':>6} | {'|v|out/in tdem':>14} {'+pull':>6} {'YADE':>6} | "
          f"steps tdem YADE")
    for c, a, p, b in zip(cs, td, tp, yd):
        print(f"{c['speed']:5.1f} {c['angle']:5.0f} | {a[0]:8.4f} {b[0]:6.4f} | {a[1]:8.4f} {p[1]:6.4f} {b[1]:6.4f} | "
              f"{a[2]:10.4f} {p[2]:6.4f} {b[2]:6.4f} | {a[3]:14.4f} {p[3]:6.4f} {b[3]:6.4f} | {a[4]:10d} {b[4]:4d}")
    en_t = [a[0] for a in td]
    en_y = [b[0] for b in yd]
    print(f"normal restitution over all impacts (closed form {e}): tdem {min(en_t):.3f}-{max(en_t):.3f}, "
          f"YADE {min(en_y):.3f}-{max(en_y):.3f}")
    for name, t in (("tdem", td), ("tdem +pull", tp)):
        obl = [(x, y) for c, x, y in zip(cs, t, yd) if c["vt"] > 1e-9]
        et = max(abs(x[1] / y[1] - 1) for x, y in obl)
        wr = max(abs(x[2] / y[2] - 1) for x, y in obl)
        print(f"oblique impacts, {name} against YADE: e_t within {et:.1%}, spin within {wr:.1%}")


def main() -> None:
    import argparse

    import tdem

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dt", type=float, action="append", default=None,
                    help="time step of both codes [s]; repeatable (default: 2.5e-4, the tdem scenario's, "
                         "1e-4 and 5e-5, YADE's in the corpus)")
    ap.add_argument("--young-factor", type=float, default=0.75,
                    help="YADE's Young modulus as this multiple of kn / R (default 0.75, which gives YADE's "
                         "Kn = kn on a facet, as make_corpus.py sets it; 1 shows YADE's Kn = 4/3 E R)")
    a = ap.parse_args()
    g = law()
    g["young_factor"] = a.young_factor
    cs = cases()
    tdem.init("cpu")
    for dt in a.dt or (2.5e-4, 1e-4, 5e-5):
        g["dt"] = dt
        table(g, cs, steps_needed(g))


if __name__ == "__main__":
    if "--yade" in sys.argv:
        k = sys.argv.index("--yade")
        yade_main(sys.argv[k + 1], sys.argv[k + 2])
        sys.exit(0)
    main()
