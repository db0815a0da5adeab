"""The settling-pile benchmark in YADE (tested with the Debian package, YADE 2023.02a).

Run (single thread, no GUI, exits when done):

    yade -j1 -n -x benchmarks/yade_pile.py N STEPS [WARMUP] [LAW] [REPEAT]

or with the environment variables YADE_PILE_N, YADE_PILE_STEPS, YADE_PILE_WARMUP, YADE_PILE_LAW,
YADE_PILE_REPEAT. N spheres; WARMUP steps are run first (default: ``pile_common.settle_time``,
until the pile is dense), then STEPS steps are timed REPEAT times (default 3) and the fastest
repeat is reported (the others are listed too). LAW is ``viscel`` (default: linear spring + tangential spring + Coulomb + normal dashpot for
restitution 0.5, the same law as the tdem bench: ViscElMat / Ip2_ViscElMat_ViscElMat_ViscElPhys /
Law2_ScGeom_ViscElPhys_Basic) or ``cundall`` (FrictMat / Ip2_FrictMat_FrictMat_FrictPhys /
Law2_ScGeom_FrictPhys_CundallStrack: the same springs and friction, no dashpot, so e = 1).
NewtonIntegrator(damping=0) either way.

With YADE_PILE_START set to an ``.npz`` file (arrays ``position``, ``velocity``,
``angular_velocity``, one row per sphere, as ``bench_pile.py --yade-start tdem`` writes from tdem's
pile after its warm-up), the spheres start from that state instead of the loose lattice, and WARMUP
(then a few hundred steps) only lets YADE's contacts and their tangential springs form: the timed
steps run on the same dense pile without YADE's own settling, which at 100k spheres takes hours.

The last line printed is ``YADE_PILE {json}`` with the timing.
"""

import json
import math
import os
import sys
import time

# yade -x runs this file with sys.argv[0] = its path (and __file__ = the yade launcher).
sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))
import pile_common as pc  # noqa: E402

from yade import O, utils  # noqa: E402  (also injected as builtins by the yade launcher)
from yade.wrapper import (  # noqa: E402
    Bo1_Facet_Aabb,
    Bo1_Sphere_Aabb,
    ForceResetter,
    FrictMat,
    Ig2_Facet_Sphere_ScGeom,
    Ig2_Sphere_Sphere_ScGeom,
    InsertionSortCollider,
    InteractionLoop,
    Ip2_FrictMat_FrictMat_FrictPhys,
    Ip2_ViscElMat_ViscElMat_ViscElPhys,
    Law2_ScGeom_FrictPhys_CundallStrack,
    Law2_ScGeom_ViscElPhys_Basic,
    NewtonIntegrator,
    ViscElMat,
)


def _arg(i, env, default):
    if len(sys.argv) > i:
        return sys.argv[i]
    return os.environ.get(env, default)


def main():
    n = int(_arg(1, "YADE_PILE_N", "1000"))
    steps = int(_arg(2, "YADE_PILE_STEPS", "1000"))
    case = pc.pile(n)
    dt = case["dt"]
    warmup = int(_arg(3, "YADE_PILE_WARMUP", str(pc.warmup_steps(case))))
    law = _arg(4, "YADE_PILE_LAW", "viscel")
    repeat = max(1, int(_arg(5, "YADE_PILE_REPEAT", "3")))

    r, m, kn, kt = case["radius"], case["mass"], case["kn"], case["kt"]
    phi = math.radians(case["friction_deg"])
    zeta = case["damping_ratio"]
    if law == "viscel":
        # ViscEl combines two materials' kn, ks, cn, cs in series (1/k = 1/k1 + 1/k2), so each side
        # carries twice the pair value. Sphere-sphere dashpot uses the reduced mass m/2, sphere-wall m.
        cn_gg = pc.dashpot(kn, 0.5 * m, zeta)
        cn_gw = pc.dashpot(kn, m, zeta)
        cn_grain = 2.0 * cn_gg
        cn_wall = 1.0 / (1.0 / cn_gw - 1.0 / cn_grain)
        grain = ViscElMat(kn=2 * kn, ks=2 * kt, cn=cn_grain, cs=0.0, frictionAngle=phi, density=case["density"])
        wall = ViscElMat(kn=2 * kn, ks=2 * kt, cn=cn_wall, cs=0.0, frictionAngle=phi, density=case["density"])
        ip2, law2 = Ip2_ViscElMat_ViscElMat_ViscElPhys(), Law2_ScGeom_ViscElPhys_Basic()
    elif law == "cundall":
        # FrictPhys: kn = 2 E1 R1 E2 R2 / (E1 R1 + E2 R2) = E r for two equal spheres; ks = poisson * kn.
        grain = FrictMat(young=kn / r, poisson=kt / kn, frictionAngle=phi, density=case["density"])
        wall = FrictMat(young=kn / r, poisson=kt / kn, frictionAngle=phi, density=case["density"])
        ip2, law2 = Ip2_FrictMat_FrictMat_FrictPhys(), Law2_ScGeom_FrictPhys_CundallStrack()
    else:
        raise SystemExit(f"unknown LAW {law!r} (viscel or cundall)")
    O.materials.append(grain)
    O.materials.append(wall)

    v = case["box_vertices"]
    facets = [utils.facet([tuple(v[k]) for k in tri], material=wall, fixed=True) for tri in case["box_triangles"]]
    O.bodies.append(facets)
    start = os.environ.get("YADE_PILE_START")
    state = None
    if start:
        import numpy as np

        state = np.load(start)
        if state["position"].shape != case["centres"].shape:
            raise SystemExit(f"YADE_PILE_START {start}: {state['position'].shape[0]} spheres, not {n}")
    centres = case["centres"] if state is None else state["position"]
    ids = O.bodies.append([utils.sphere(tuple(c), r, material=grain) for c in centres])
    if state is not None:
        for i, v, w in zip(ids, state["velocity"], state["angular_velocity"]):
            O.bodies[i].state.vel = tuple(float(x) for x in v)
            O.bodies[i].state.angVel = tuple(float(x) for x in w)

    O.engines = [
        ForceResetter(),
        InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Facet_Aabb()]),
        InteractionLoop([Ig2_Sphere_Sphere_ScGeom(), Ig2_Facet_Sphere_ScGeom()], [ip2], [law2]),
        NewtonIntegrator(damping=0.0, gravity=tuple(case["gravity"])),
    ]
    O.dt = dt

    t0 = time.perf_counter()
    O.run(warmup, True)
    warm_wall = time.perf_counter() - t0
    walls = []
    c0 = O.interactions.countReal()
    for _ in range(repeat):
        t0 = time.perf_counter()
        O.run(steps, True)
        walls.append(time.perf_counter() - t0)
    c1 = O.interactions.countReal()
    wall_s = min(walls)
    contacts = 0.5 * (c0 + c1)
    out = dict(
        engine="yade",
        law=law,
        spheres=n,
        steps=steps,
        warmup_steps=warmup,
        dt=dt,
        repeat=repeat,
        wall_s=wall_s,
        wall_s_all=walls,
        warmup_wall_s=warm_wall,
        sphere_steps_per_s=n * steps / wall_s,
        contacts_start=c0,
        contacts_end=c1,
        contacts_per_s=contacts * steps / wall_s,
        kinetic_energy=utils.kineticEnergy(),
        threads=O.numThreads,
        start="tdem" if start else "lattice",
    )
    print("YADE_PILE " + json.dumps(out), flush=True)


main()
