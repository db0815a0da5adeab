"""Tensile test of a double-twisted hexagonal net in YADE's WirePM (YADE 2023.02a, Debian package):
the net, wires and edge wire of YADE's examples/WireMatPM/wiretensiltest.py, pulled along the twists
to rupture. Writes the reference curve that tests/test_yade_net_tensile.py compares tdem against.

Run (no GUI, exits when done; a few minutes on one core):

    yade -j1 -n -x benchmarks/yade_net_tensile.py OUT.csv [NET.json]

OUT.csv: rows displacement [m] of the pulled edge, force [N] on it, every RECORD_EVERY steps, from
rest to rupture (the pull stops once the force is below 1 % of the peak, or at 0.1 m).
NET.json (optional): the linked net as YADE built it (node positions, and per link its two nodes,
kind and force-displacement points), to compare tdem's net with.
The line ``CHECK_WIREPM un=... Fn=...`` is the state after 30000 steps that YADE's own check
(scripts/checks-and-tests/checks/checkWirePM.py) compares with 0.0034 m and 6458.9 N.
"""

import json
import math
import sys

from yade import O
from yade.pack import hexaNet
from yade.utils import createInteraction, uniaxialTestFeatures
from yade.wrapper import (Bo1_Sphere_Aabb, ForceResetter, Ig2_Sphere_Sphere_ScGeom, InsertionSortCollider,
                          InteractionLoop, Ip2_WireMat_WireMat_WirePhys, Law2_ScGeom_WirePhys_WirePM,
                          NewtonIntegrator, UniaxialStrainer, WireMat)

RECORD_EVERY = 500
CHECK_STEP = 30000

# the example's wire: 2.7 mm, stress-strain points (strain, Pa); edge wire 3.4 mm of the same steel
WIRE_D, EDGE_D = 2.7e-3, 3.4e-3
CURVE = [(0.0019230769, 2.5e8), (0.0192, 3.2195e8), (0.05, 3.8292e8), (0.15, 5.1219e8),
         (0.25, 5.5854e8), (0.3, 5.6585e8), (0.35, 5.6585e8)]
NODE_R = 4 * WIRE_D
NODE_MASS = 3.9e-3  # kg
E = CURVE[0][1] / CURVE[0][0]


def material(diameter, twisted):
    rho = NODE_MASS / (4.0 / 3.0 * math.pi * NODE_R ** 3)
    extra = dict(lambdaEps=0.4, lambdak=0.66) if twisted else {}
    return O.materials.append(WireMat(young=E, poisson=0.3, frictionAngle=math.radians(30), density=rho,
                                      isDoubleTwist=twisted, diameter=diameter,
                                      strainStressValues=CURVE, **extra))


def build():
    net_mat = material(WIRE_D, True)
    edge_mat = material(EDGE_D, False)
    bodies, lx, ly = hexaNet(radius=NODE_R, cornerCoord=[0, 0, 0], xLength=1.0, yLength=0.55, mos=0.08,
                             a=0.04, b=0.04, startAtCorner=False, isSymmetric=True, wire=True,
                             highlight=False, fixed=False, material=net_mat, color=[1, 1, 0])
    O.bodies.append(bodies)
    print("net", lx, ly)
    edges = uniaxialTestFeatures(axis=0)
    for i in list(edges["negIds"]) + list(edges["posIds"]):
        O.bodies[i].material = O.materials[edge_mat]
    factor = 2.8  # links are made between nodes closer than 2.8 (R1 + R2), in the first step
    bound = Bo1_Sphere_Aabb(aabbEnlargeFactor=factor)
    geom = Ig2_Sphere_Sphere_ScGeom(interactionDetectionFactor=factor)
    O.engines = [ForceResetter(),
                 InsertionSortCollider([bound]),
                 InteractionLoop([geom],
                                 [Ip2_WireMat_WireMat_WirePhys(linkThresholdIteration=1)],
                                 [Law2_ScGeom_WirePhys_WirePM(linkThresholdIteration=1)]),
                 NewtonIntegrator(damping=0.0)]
    # the straight edge wire: corner nodes along each side joined as in the example
    for side in ("negIds", "posIds"):
        ids = edges[side]
        for a, b in ((0, 2), (3, 4), (5, 6), (7, 1)):
            createInteraction(ids[a], ids[b])
    O.step()
    for a, b in ((0, 4), (0, 5), (1, 154), (1, 155), (2, 26), (2, 27), (3, 176), (3, 177)):
        O.interactions.erase(a, b)
    O.step()
    bound.aabbEnlargeFactor = -1.0  # no new links from here on
    geom.interactionDetectionFactor = -1.0
    return net_mat, edge_mat


def dump_net(path, net_mat, edge_mat):
    nodes = [[b.id, *b.state.pos, b.material.id == edge_mat] for b in O.bodies]
    links = []
    for i in O.interactions:
        if not i.isReal:
            continue
        p = i.phys
        links.append({"ids": [i.id1, i.id2], "twist": bool(p.isDoubleTwist), "kn": p.kn,
                      "shifted": bool(p.isShifted),
                      "displ_force": [[-v[0], -v[1]] for v in p.displForceValues]})
    with open(path, "w") as f:
        json.dump({"nodes": nodes, "links": links}, f)


def main():
    out = sys.argv[1]
    net_path = sys.argv[2] if len(sys.argv) > 2 else None
    net_mat, edge_mat = build()
    if net_path:
        dump_net(net_path, net_mat, edge_mat)
    ends = uniaxialTestFeatures(axis=1)
    neg, pos = ends["negIds"], ends["posIds"]
    O.engines = O.engines[:3] + [
        UniaxialStrainer(strainRate=0.1, axis=ends["axis"], asymmetry=1, posIds=pos, negIds=neg,
                         crossSectionArea=ends["area"], blockDisplacements=True, blockRotations=False,
                         setSpeeds=True),
        NewtonIntegrator(damping=0.5)]
    kn = 16115042.0  # the example's single-wire stiffness, for its time step
    O.dt = 0.2 * math.sqrt(NODE_MASS / (2.0 * kn))
    ref = O.bodies[pos[0]].state

    def sample():
        force = 0.0
        for i in pos:
            links = O.interactions.withBody(i)
            if links:
                force += abs(links[0].phys.normalForce[1])
        return ref.pos[1] - ref.refPos[1], force

    rows, peak = [(0.0, 0.0)], 0.0
    while True:
        O.run(RECORD_EVERY, True)
        u, f = sample()
        rows.append((u, f))
        if O.iter == CHECK_STEP + 2:  # two set-up steps, then the check's 30000
            print(f"CHECK_WIREPM un={u:.6g} Fn={f:.6g}", flush=True)
        peak = max(peak, f)
        if (peak > 0 and f < 0.01 * peak) or u > 0.1:
            break
        if len(rows) % 20 == 0:
            print(O.iter, u, f, flush=True)
    with open(out, "w") as fh:
        fh.write(f"# YADE {O.iter} steps, dt {O.dt:.6g} s: benchmarks/yade_net_tensile.py\n")
        fh.write("displacement_m,force_N\n")
        for u, f in rows:
            fh.write(f"{u:.6e},{f:.6e}\n")
    print("done", O.iter, "peak", peak, flush=True)


main()
