"""Make the YADE test corpus: measured-style tracks of a sphere down a benched highwall, computed
by YADE 2023.02 (an independent DEM code) with hidden effects the tdem scenario does not have.

    python tests/data/yade_corpus/make_corpus.py            # needs `yade` (Debian package yade)

The slope, sphere, releases and contact values are read from ``highwall.yaml`` (the matching tdem
scenario), so both codes see the same facets. YADE runs the contact law of Thoeni et al. (2014),
which tdem follows: FrictViscoMat / Law2_ScGeom_FrictViscoPhys_CundallStrackVisco, a linear normal
spring with a viscous normal dashpot that may pull (as tdem's), an incremental shear spring and
Coulomb friction, no local damping (NewtonIntegrator damping 0). Its stiffnesses come from
young and poisson: for a sphere of radius R on a facet YADE's Kn is 4/3 E R and Ks = nu Kn (the
harmonic mean of E R of the two bodies, the facet counted with 2 R; YADE reports kn 1.333e8 N/m
for E = 1e8 / R, `python benchmarks/yade_impact.py --young-factor 1`), so E = 3 kn / (4 R) and
nu = kt / kn give the scenario's kn and kt. Its damping ratio betan is the one whose
spring-dashpot rebounds at the scenario's restitution, zeta = -ln e / sqrt(pi^2 + ln^2 e), with
the sphere's mass. YADE runs at dt = 5e-5 s (86 steps per contact), where its rebound is that of
the closed form within 2 % whatever part of a step an impact begins in; at the scenario's 2.5e-4 s
(17 steps) YADE applies the full dashpot force from the first step in contact and rebounds at
0.36-0.41 for 0.4 depending on it (benchmarks/yade_impact.py), an error of YADE's own step that
measurements do not have.

The hidden effects are applied every step by a PyRunner between the contact loop and the
integrator (forces and torques added to YADE's force container):

- ``air_drag``: F = -1/2 rho cd pi R^2 |v| v, cd = 10 (a drag-like resistance far stronger than air);
- ``rolling_resistance``: at each slope contact a torque mu_r F_n R opposing the rolling angular
  velocity (w minus its part along the contact normal), F_n the whole normal force (spring and
  dashpot; none while it pulls), at most what stops the rolling in one step, whether the sphere
  rolls or slides (rolling_resistance_torque; tdem's rolling_resistance is the same);
- ``side_force``: a steady sideways acceleration a_y;
- ``velocity_restitution``: on each new contact the dashpot is set for e(v) = e0 (v / v_ref)^-p,
  v the sphere's normal approach speed when the contact appears;
- ``drag_rolling``: air drag and rolling resistance together;
- ``control``: none.

``run_case`` also takes what no corpus case uses and benchmarks/blind_corpus.py does: base values
other than the scenario's (``friction_deg``, ``restitution``: a parameter misfit, not an effect),
``local_damping``, YADE's NewtonIntegrator (Cundall) damping of every force and torque
component, ``wind`` (the air's velocity [m/s], which the drag of ``cd`` acts against) and
``facet_restitution`` (``{facets: [YADE ids], restitution: e}``: those facets' contacts rebound
at e, set as the exponent's are).

Each case writes ``<case>.csv`` (t,body,x,y,z: 50 Hz, 0-8 s of the measuring clock, 1 cm Gaussian
noise per coordinate) and the truth into ``corpus.json``: the hidden values and the clock offset
(model time = measured time + offset; the measuring clock starts before the release and each block
is at its release point until then). ``control_exact.csv`` is YADE's control on the model clock
without noise (tdem's own trajectories are compared with it in the README).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
SCENARIO = HERE / "highwall.yaml"
RATE = 50.0           # [Hz] measuring rate
T_MEASURED = 8.0      # [s] length of each measured track
NOISE = 0.01          # [m] Gaussian noise per coordinate
SEED = 2023
AIR_DENSITY = 1.225   # [kg/m^3]
YADE_DT = 5.0e-5      # [s] YADE's time step (86 steps per contact; the tdem scenario runs at it too)

CASES = {
    "control": {},
    "air_drag": {"cd": 10.0},
    "rolling_resistance": {"mu_r": 0.05},
    "side_force": {"a_side": 0.3},
    "velocity_restitution": {"exponent": 0.25, "reference_speed": 1.0},
    "drag_rolling": {"cd": 10.0, "mu_r": 0.05},
}


def damping_ratio(e: float) -> float:
    """Damping ratio of the linear spring-dashpot that rebounds at restitution e."""
    if e >= 1.0:
        return 0.0
    return -math.log(e) / math.sqrt(math.pi ** 2 + math.log(e) ** 2)


def read_scenario() -> dict:
    import yaml

    s = yaml.safe_load(SCENARIO.read_text())
    law = s["contacts"]["block-slope"]
    block = s["blocks"][0]
    radius = float(block["shape"]["radius"])
    density = float(s["materials"][block["material"]]["density"])
    return {
        "vertices": s["slope"]["facets"]["vertices"], "triangles": s["slope"]["facets"]["triangles"],
        "dt": YADE_DT, "kn": float(law["kn"]), "kt": float(law["kn"]) * float(law["kt_over_kn"]),
        "friction_deg": float(law["friction_deg"]), "restitution": float(law["damping"]["restitution"]),
        "radius": radius, "density": density, "mass": density * 4.0 / 3.0 * math.pi * radius ** 3,
        "releases": [{"name": f"{block['name']}.{t['name']}", "position": t["position"],
                      "velocity": t.get("velocity", [0, 0, 0]),
                      "angular_velocity": t.get("angular_velocity", [0, 0, 0])} for t in block["tests"]],
    }


# ------------------------------------------------------------------ inside YADE
def rolling_resistance_torque(interaction, body, mu_r: float, r: float, m: float, dt: float):
    """The hidden rolling resistance of one sphere-facet interaction [N m]: mu_r |F_n| r against
    the rolling angular velocity w_r = w - (w.n) n, at most what stops the rolling in one step
    (inertia 2/5 m r^2), none while the normal force pulls. F_n is FrictViscoPhys.normalForce,
    which in YADE 2023.02 is the whole normal force, spring and dashpot (it equals kn u_n minus
    normalViscous, and is what the sphere feels), as tdem's rolling_resistance takes it
    (benchmarks/yade_rolling.py checks both against the closed form on an incline)."""
    n = interaction.geom.normal  # from the facet (id1) to the sphere (id2)
    fn = interaction.phys.normalForce.dot(n)  # > 0 while it pushes the sphere off
    w = body.state.angVel
    w_roll = w - n * w.dot(n)
    speed = w_roll.norm()
    if speed > 0.0 and fn > 0.0:
        t = min(mu_r * fn * r, speed * 0.4 * m * r * r / dt)
        return -w_roll * (t / speed)
    return w_roll * 0.0


def yade_main(spec_path: str, out_path: str) -> None:
    """Run one case in YADE (called as `yade -n -x make_corpus.py --yade SPEC OUT`): record every
    body's position at the steps where the measuring clock reads a multiple of 1/RATE."""
    import builtins

    import numpy as np
    from yade import utils
    from yade.minieigenHP import Vector3
    from yade.wrapper import (Bo1_Facet_Aabb, Bo1_Sphere_Aabb, ForceResetter, FrictViscoMat, Ig2_Facet_Sphere_ScGeom,
                              InsertionSortCollider, InteractionLoop, Ip2_FrictViscoMat_FrictViscoMat_FrictViscoPhys,
                              Law2_ScGeom_FrictViscoPhys_CundallStrackVisco, NewtonIntegrator, Omega, PyRunner)

    O = Omega()

    spec = json.loads(Path(spec_path).read_text())
    geo, hidden = spec["geometry"], spec["hidden"]
    # a base value other than the scenario's (a parameter misfit, not a missing effect)
    geo = {**geo, **{k: float(hidden[k]) for k in ("friction_deg", "restitution") if k in hidden}}
    m, r, dt = geo["mass"], geo["radius"], geo["dt"]
    # Kn = 4/3 E R and Ks = nu Kn for a sphere of radius R on a facet (both materials alike)
    mat = FrictViscoMat(young=0.75 * geo["kn"] / r, poisson=geo["kt"] / geo["kn"], betan=damping_ratio(geo["restitution"]),
                        density=geo["density"], frictionAngle=math.radians(geo["friction_deg"]))
    O.materials.append(mat)
    V = geo["vertices"]
    facets = [utils.facet([Vector3(*V[a]), Vector3(*V[b]), Vector3(*V[c])], material=mat, mask=0b1110)
              for a, b, c in geo["triangles"]]
    O.bodies.append(facets)
    ids = []
    for k, rel in enumerate(geo["releases"]):
        # the spheres never meet: each has its own mask bit, the facets all of them
        s = utils.sphere(Vector3(*rel["position"]), r, material=mat, mask=0b0010 << k)
        ids.append(O.bodies.append(s))
        s.state.vel = Vector3(*rel["velocity"])
        s.state.angVel = Vector3(*rel["angular_velocity"])
    O.dt = dt
    seen = set()

    def hidden_effects():
        for b in ids:
            body = O.bodies[b]
            v = body.state.vel
            if "cd" in hidden:
                k = 0.5 * AIR_DENSITY * hidden["cd"] * math.pi * r * r
                rel = v - Vector3(*hidden.get("wind", (0.0, 0.0, 0.0)))  # against the air, which may move
                O.forces.addF(b, -k * rel.norm() * rel)
            if "a_side" in hidden:
                O.forces.addF(b, Vector3(0.0, m * hidden["a_side"], 0.0))
            for i in O.interactions.withBody(b):
                if not i.isReal:
                    continue
                n = i.geom.normal  # from the facet (id1) to the sphere (id2)
                if "exponent" in hidden and (i.id1, i.id2) not in seen:
                    seen.add((i.id1, i.id2))
                    speed = abs(v.dot(n))
                    e = geo["restitution"] * (max(speed, hidden["reference_speed"]) / hidden["reference_speed"]) \
                        ** (-hidden["exponent"])
                    i.phys.cn = 2.0 * damping_ratio(e) * math.sqrt(i.phys.kn * m)
                if "facet_restitution" in hidden and i.id1 in hidden["facet_restitution"]["facets"] \
                        and (i.id1, i.id2) not in seen:
                    # some facets (a soft toe floor) rebound otherwise than the rest
                    seen.add((i.id1, i.id2))
                    e = hidden["facet_restitution"]["restitution"]
                    i.phys.cn = 2.0 * damping_ratio(e) * math.sqrt(i.phys.kn * m)
                if "mu_r" in hidden:
                    O.forces.addT(b, rolling_resistance_torque(i, body, hidden["mu_r"], r, m, dt))
            for key in list(seen):
                if not O.interactions.has(*key) or not O.interactions[key[0], key[1]].isReal:
                    seen.discard(key)

    O.engines = [
        ForceResetter(),
        InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Facet_Aabb()]),
        InteractionLoop([Ig2_Facet_Sphere_ScGeom()], [Ip2_FrictViscoMat_FrictViscoMat_FrictViscoPhys()],
                        [Law2_ScGeom_FrictViscoPhys_CundallStrackVisco()]),
        PyRunner(command="hidden_effects()", iterPeriod=1),
        # Cundall's local damping, YADE's default habit, is an effect tdem's candidates do not have
        NewtonIntegrator(damping=float(hidden.get("local_damping", 0.0)), gravity=(0, 0, -9.81)),
    ]
    builtins.hidden_effects = hidden_effects  # PyRunner evaluates its command in yade's namespace

    per = int(round(1.0 / RATE / dt))
    lag = int(spec["offset_steps"]) % per
    samples = []

    def record():
        samples.append([O.iter * dt] + [c for b in ids for c in O.bodies[b].state.pos])

    if lag:
        O.run(per - lag, True)
    record()
    end = int(round(spec["t_end"] / dt))
    while O.iter + per <= end:
        O.run(per, True)
        record()
    np.save(out_path, np.array(samples))


# ------------------------------------------------------------------ driver
def run_case(geo: dict, hidden: dict, offset_steps: int, t_end: float) -> "np.ndarray":
    import numpy as np

    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "spec.json"
        out = Path(tmp) / "samples.npy"
        spec.write_text(json.dumps({"geometry": geo, "hidden": hidden, "offset_steps": offset_steps,
                                    "t_end": t_end}))
        proc = subprocess.run(["yade", "-n", "-j1", "-x", str(Path(__file__).resolve()), "--yade", str(spec),
                               str(out)], capture_output=True, text=True)
        if proc.returncode != 0 or not out.is_file():
            sys.exit(f"yade failed ({proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
        return np.load(out)


def write_csv(path: Path, names, t, positions) -> None:
    """positions: (M, B, 3) at times t (M,)."""
    lines = ["t,body,x,y,z"]
    for k in range(t.size):
        for b, name in enumerate(names):
            x, y, z = positions[k, b]
            lines.append(f"{t[k]:.2f},{name},{x:.4f},{y:.4f},{z:.4f}")
    path.write_text("\n".join(lines) + "\n")


def main() -> None:
    import numpy as np

    geo = read_scenario()
    names = [r["name"] for r in geo["releases"]]
    rng = np.random.default_rng(SEED)
    per = int(round(1.0 / RATE / geo["dt"]))
    meta = {"generator": "tests/data/yade_corpus/make_corpus.py", "yade": "2023.02", "rate_hz": RATE,
            "noise_m": NOISE, "seed": SEED, "damping_ratio": damping_ratio(geo["restitution"]),
            "restitution": geo["restitution"], "cases": {}}
    for case, hidden in CASES.items():
        # the measuring clock starts 0.05-0.35 s before the release, on a whole time step
        offset_steps = int(rng.integers(int(0.05 / geo["dt"]), int(0.35 / geo["dt"])))
        c = offset_steps * geo["dt"]
        raw = run_case(geo, hidden, offset_steps, T_MEASURED - c + 1e-9)
        t_model = raw[:, 0]
        pos = raw[:, 1:].reshape(t_model.size, len(names), 3)
        t_meas = np.round((t_model + c) * RATE) / RATE
        assert np.allclose(t_meas, t_model + c, atol=1e-9)
        # before the release the blocks sit at their release points
        t_before = np.arange(0.0, t_meas[0] - 0.5 / RATE, 1.0 / RATE)
        t_all = np.concatenate([t_before, t_meas])
        release = np.array([r["position"] for r in geo["releases"]], float)
        p_all = np.concatenate([np.repeat(release[None], t_before.size, axis=0), pos])
        p_all = p_all + rng.normal(0.0, NOISE, p_all.shape)
        write_csv(HERE / f"{case}.csv", names, t_all, p_all)
        meta["cases"][case] = {"hidden": hidden, "time_offset": -c, "file": f"{case}.csv"}
        print(f"{case}: {t_all.size} samples per track, clock offset {-c:+.4f} s")
    raw = run_case(geo, {}, 0, T_MEASURED + 1e-9)
    write_csv(HERE / "control_exact.csv", names, raw[:, 0],
              raw[:, 1:].reshape(raw.shape[0], len(names), 3))
    (HERE / "corpus.json").write_text(json.dumps(meta, indent=1) + "\n")


if __name__ == "__main__":
    if "--yade" in sys.argv:
        k = sys.argv.index("--yade")
        yade_main(sys.argv[k + 1], sys.argv[k + 2])
        sys.exit(0)
    main()
