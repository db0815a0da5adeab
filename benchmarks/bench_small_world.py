"""The small world of the measurement loop: 3 spheres rolling in a valley of 100 facets, tdem
against YADE (when `yade` is on PATH) in the same invocation.

    python benchmarks/bench_small_world.py                 # 8 s simulated, 160 000 steps
    python benchmarks/bench_small_world.py --duration 2    # shorter
    python benchmarks/bench_small_world.py --engine tdem   # tdem only
    python benchmarks/bench_small_world.py --json out.json
    python benchmarks/bench_small_world.py --engine tdem --replicas 6   # 6 copies in one World

The case: a valley 20 m long and 6 m wide, a 30 deg face (x in [0, 10] m) and a 20 deg counter-slope
(x in [10, 20] m), tessellated into 10 x 5 quads = 100 triangles. Spheres of radius 0.3, 0.25 and
0.2 m (2650 kg/m^3) start at rest just above the 30 deg face, 1.8 m apart across it, and roll down
and to and fro across the valley for the whole run. Contact: linear k_n = 1e7 N/m, k_t = 0.3 k_n,
friction 30 deg, normal dashpot for a restitution of 0.5 (with the sphere's mass), no local damping,
gravity -9.81 m/s^2 along z, dt = 5e-5 s (0.017 of sqrt(m/k_n) of the lightest sphere).

Measured, each code in one process, compile and start-up excluded (tdem runs the case once first),
each figure the fastest of `--repeat` runs (default 3):
- steps only: `World.step` for the whole duration / YADE `O.run` with no Python engine;
- sampled as `tdem run` does: tdem's `simulation.run` every `--every` s (0.01 s) with the
  trajectory writer and the block statistics of `tdem run` as observers (CSV to a temporary
  folder); YADE with a PyRunner every `--every` s reading each sphere's position, velocity and
  angular velocity and writing the same CSV row.
Per-step cost = steps-only time / steps; per-sample cost = (sampled time - steps-only time) /
samples, each by the wall clock and by the process's CPU time (on a shared machine the CPU time
is the steadier figure; a quiet machine gives about the same for both). The last line compares the spheres' final positions of the two codes (the same world, so
they should roll alike; they are not expected to agree to round-off).

YADE: `yade -j1 -n -x` on a script this benchmark writes (ViscElMat, Ig2_Facet_Sphere_ScGeom,
Law2_ScGeom_ViscElPhys_Basic, NewtonIntegrator(damping=0)), OMP_WAIT_POLICY=PASSIVE and
OMP_NUM_THREADS=1. tdem runs on one CPU thread by default (`--threads 1`).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

RADII = (0.3, 0.25, 0.2)
DENSITY = 2650.0
KN = 1.0e7
KT_OVER_KN = 0.3
FRICTION_DEG = 30.0
RESTITUTION = 0.5
DT = 5.0e-5
GRAVITY = (0.0, 0.0, -9.81)
FACE_DEG, COUNTER_DEG = 30.0, 20.0
LENGTH, WIDTH, NX, NY = 20.0, 6.0, 10, 5


def valley_height(x: np.ndarray) -> np.ndarray:
    """Surface height z(x) [m]: 30 deg down to x = 10 m, 20 deg up after."""
    x = np.asarray(x, dtype=float)
    return np.where(x <= 10.0, (10.0 - x) * math.tan(math.radians(FACE_DEG)),
                    (x - 10.0) * math.tan(math.radians(COUNTER_DEG)))


def valley_facets() -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) vertices and (100, 3) triangles of the valley."""
    xs = np.linspace(0.0, LENGTH, NX + 1)
    ys = np.linspace(-0.5 * WIDTH, 0.5 * WIDTH, NY + 1)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    verts = np.column_stack([X.ravel(), Y.ravel(), valley_height(X.ravel())])
    tris = []
    for i in range(NX):
        for j in range(NY):
            a = i * (NY + 1) + j
            b, c, d = a + (NY + 1), a + (NY + 1) + 1, a + 1
            tris += [[a, b, c], [a, c, d]]
    return verts, np.array(tris, dtype=np.int64)


def sphere_starts() -> np.ndarray:
    """(3, 4) x, y, z, r of the spheres at release: 1 m down the face, touching it plus 1 cm."""
    out = []
    for k, r in enumerate(RADII):
        x, y = 1.0, 1.8 * (k - 1)
        z = float(valley_height(x)) + r / math.cos(math.radians(FACE_DEG)) + 0.01
        out.append([x, y, z, r])
    return np.array(out)


def damping_ratio(e: float) -> float:
    return -math.log(e) / math.sqrt(math.pi ** 2 + math.log(e) ** 2)


# ---------------------------------------------------------------------------------------- tdem
def build_model():
    from dsl import ModelBuilder

    mb = ModelBuilder()
    mb.set_contact("block", "slope", kn=KN, kt_over_kn=KT_OVER_KN, friction_deg=FRICTION_DEG,
                   restitution=RESTITUTION)
    v, t = valley_facets()
    mb.add_facets(v, t, group="slope")
    mb.set_gravity(GRAVITY)
    for k, (x, y, z, r) in enumerate(sphere_starts()):
        mb.add_sphere(f"s{k}", r, density=DENSITY, position=(x, y, z))
    return mb.finalize()


def run_tdem(duration: float, every: float, threads: int | None, arch: str, repeat: int,
             replicas: int = 1) -> dict:
    import tdem
    from tdem.app.output import BlockStatistics, TrajectoryWriter
    from tdem.batch import merge_models
    from tdem.simulation import run

    tdem.init(arch, threads=threads)
    model = build_model()
    if replicas > 1:  # copies of the case side by side in one World (they never touch)
        model, _ = merge_models([model] * replicas, [f"r{k}" for k in range(replicas)])
    t0 = time.perf_counter()
    world = tdem.World(model, dt=DT)
    world.step(1)
    world.take_snapshot()
    compile_s = time.perf_counter() - t0
    steps = int(round(duration / DT))

    def sampled(folder: Path) -> tuple[float, int]:
        world.reset()
        writer = TrajectoryWriter(folder / "trajectory.csv", model.body_names)
        stats = BlockStatistics(model.body_mass, model.body_principal_inertia, list(range(model.body_count)))
        t0, c0 = time.perf_counter(), time.process_time()
        result = run(world, duration, every, [writer, stats])
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        writer.close()
        return wall, cpu, result.samples

    steps_wall = steps_cpu = sampled_wall = sampled_cpu = math.inf
    with tempfile.TemporaryDirectory() as tmp:
        sampled(Path(tmp))  # warm: every kernel compiled, files cached
        for _ in range(repeat):
            world.reset()
            t0, c0 = time.perf_counter(), time.process_time()
            world.step(steps)
            world.body_state()
            steps_wall = min(steps_wall, time.perf_counter() - t0)
            steps_cpu = min(steps_cpu, time.process_time() - c0)
            wall, cpu, samples = sampled(Path(tmp))
            sampled_wall, sampled_cpu = min(sampled_wall, wall), min(sampled_cpu, cpu)
    final = world.body_state()["position"][:3]
    return dict(engine="tdem", replicas=replicas, steps=steps, samples=samples, compile_s=compile_s, steps_wall_s=steps_wall,
                sampled_wall_s=sampled_wall, steps_cpu_s=steps_cpu, sampled_cpu_s=sampled_cpu,
                rebuilds=world.grid.stats()["rebuilds"],
                final_positions=final.tolist())


# ---------------------------------------------------------------------------------------- YADE
YADE_SCRIPT = '''
import json, math, time
from yade import O, utils
from yade.wrapper import (Bo1_Facet_Aabb, Bo1_Sphere_Aabb, ForceResetter, Ig2_Facet_Sphere_ScGeom,
    Ig2_Sphere_Sphere_ScGeom, InsertionSortCollider, InteractionLoop, Ip2_ViscElMat_ViscElMat_ViscElPhys,
    Law2_ScGeom_ViscElPhys_Basic, NewtonIntegrator, PyRunner, ViscElMat)

case = json.loads({case!r})
phi = math.radians(case["friction_deg"])
kn, kt, zeta = case["kn"], case["kt"], case["zeta"]
# ViscEl puts the two materials in series (1/k = 1/k1 + 1/k2): both carry twice the pair's k_n and
# k_t; the facets' dashpot is made stiff and each sphere's own gives its pair 2 zeta sqrt(k_n m).
CN_WALL = 1.0e15
wall = O.materials.append(ViscElMat(kn=2 * kn, ks=2 * kt, cn=CN_WALL, cs=0.0, frictionAngle=phi,
                                    density=case["density"]))
v = case["vertices"]
O.bodies.append([utils.facet([tuple(v[k]) for k in tri], material=wall, fixed=True)
                 for tri in case["triangles"]])
ids = []
for x, y, z, r in case["spheres"]:
    m = case["density"] * 4.0 / 3.0 * math.pi * r ** 3
    cn = 1.0 / (1.0 / (2.0 * zeta * math.sqrt(kn * m)) - 1.0 / CN_WALL)
    mat = O.materials.append(ViscElMat(kn=2 * kn, ks=2 * kt, cn=cn, cs=0.0, frictionAngle=phi,
                                       density=case["density"]))
    ids.append(O.bodies.append(utils.sphere((x, y, z), r, material=mat)))
rows = []


def sample():
    for i in ids:
        b = O.bodies[i].state
        rows.append("%.9g,s%d," % (O.time, i - ids[0]) + ",".join("%.9g" % c for c in
                    (*b.pos, *b.vel, *b.angVel)))


def engines(with_sampling):
    e = [ForceResetter(), InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Facet_Aabb()]),
         InteractionLoop([Ig2_Sphere_Sphere_ScGeom(), Ig2_Facet_Sphere_ScGeom()],
                         [Ip2_ViscElMat_ViscElMat_ViscElPhys()], [Law2_ScGeom_ViscElPhys_Basic()]),
         NewtonIntegrator(damping=0.0, gravity=tuple(case["gravity"]))]
    if with_sampling:
        e.append(PyRunner(command="sample()", iterPeriod=case["per_sample"]))
    return e


O.dt = case["dt"]
O.saveTmp()
out = {{"engine": "yade", "threads": O.numThreads, "steps": case["steps"]}}
for label, with_sampling in [("steps", False), ("sampled", True)] * case["repeat"]:
    O.loadTmp()
    O.engines = engines(with_sampling)
    O.dt = case["dt"]
    del rows[:]
    t0, c0 = time.perf_counter(), time.process_time()
    O.run(case["steps"], True)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    out[label + "_wall_s"] = min(out.get(label + "_wall_s", wall), wall)
    out[label + "_cpu_s"] = min(out.get(label + "_cpu_s", cpu), cpu)
    if with_sampling:
        with open(case["csv"], "w") as fh:
            fh.write("\\n".join(rows) + "\\n")
        out["samples"] = len(rows) // len(ids)
out["final_positions"] = [list(O.bodies[i].state.pos) for i in ids]
print("YADE_SMALL " + json.dumps(out), flush=True)
'''


def run_yade(duration: float, every: float, timeout: float | None, repeat: int) -> dict:
    yade = shutil.which("yade")
    if yade is None:
        raise FileNotFoundError("yade is not on PATH")
    v, t = valley_facets()
    with tempfile.TemporaryDirectory() as tmp:
        case = dict(vertices=v.tolist(), triangles=t.tolist(), spheres=sphere_starts().tolist(),
                    kn=KN, kt=KT_OVER_KN * KN, zeta=damping_ratio(RESTITUTION), friction_deg=FRICTION_DEG,
                    density=DENSITY, gravity=list(GRAVITY), dt=DT, steps=int(round(duration / DT)),
                    per_sample=max(1, int(round(every / DT))), csv=str(Path(tmp) / "trajectory.csv"),
                    repeat=repeat)
        script = Path(tmp) / "small_world.py"
        script.write_text(YADE_SCRIPT.format(case=json.dumps(case)))
        env = dict(os.environ, OMP_NUM_THREADS="1", OMP_WAIT_POLICY="PASSIVE")
        proc = subprocess.run([yade, "-j1", "-n", "-x", str(script)], capture_output=True, text=True,
                              timeout=timeout, env=env, stdin=subprocess.DEVNULL)
    for line in reversed(proc.stdout.splitlines()):
        if line.startswith("YADE_SMALL "):
            return json.loads(line[len("YADE_SMALL "):])
    raise RuntimeError(f"YADE failed (rc {proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")


# ---------------------------------------------------------------------------------------- table
def costs(r: dict, clock: str) -> dict:
    steps, samples = r["steps"], r["samples"]
    per_step = r[f"steps_{clock}_s"] / steps
    per_sample = (r[f"sampled_{clock}_s"] - r[f"steps_{clock}_s"]) / samples
    return dict(per_step_us=per_step * 1e6, per_sample_us=per_sample * 1e6)


def print_table(t: dict | None, y: dict | None) -> None:
    head = ("engine", "clock", "steps", "samples", "steps only [s]", "sampled [s]", "per step [us]",
            "per sample [us]")
    print(" | ".join(head))
    print(" | ".join("-" * len(h) for h in head))
    for clock in ("wall", "cpu"):
        for r in (t, y):
            if r is None:
                continue
            c = costs(r, clock)
            print(" | ".join([r["engine"], clock, str(r["steps"]), str(r["samples"]),
                              f"{r[f'steps_{clock}_s']:.3f}", f"{r[f'sampled_{clock}_s']:.3f}",
                              f"{c['per_step_us']:.2f}", f"{c['per_sample_us']:.1f}"]))
    if t and t.get("replicas", 1) > 1:
        n = t["replicas"]
        print(f"\ntdem, {n} copies in one World, per copy: steps only {t['steps_cpu_s'] / n:.3f} s, "
              f"sampled {t['sampled_cpu_s'] / n:.3f} s of CPU (YADE below: one copy)")
    if t and y:
        print()
        for clock in ("wall", "cpu"):
            print(f"YADE / tdem ({clock}): steps only {y[f'steps_{clock}_s'] / t[f'steps_{clock}_s']:.1f}x, "
                  f"sampled {y[f'sampled_{clock}_s'] / t[f'sampled_{clock}_s']:.1f}x")
        print(f"(tdem compile {t['compile_s']:.1f} s, not counted; cpu = the process's CPU time, "
              "which a loaded machine inflates less than the wall)")
        pt, py = np.array(t["final_positions"]), np.array(y["final_positions"])
        print("final x [m] tdem " + " ".join(f"{v:.3f}" for v in pt[:, 0]) + " | YADE "
              + " ".join(f"{v:.3f}" for v in py[:, 0]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=8.0, help="simulated time [s] (default 8: 160 000 steps)")
    ap.add_argument("--every", type=float, default=0.01, help="output interval [s] (default 0.01)")
    ap.add_argument("--engine", choices=("both", "tdem", "yade"), default="both")
    ap.add_argument("--threads", type=int, default=1, help="tdem CPU threads (default 1; 0 = all cores)")
    ap.add_argument("--arch", default="cpu")
    ap.add_argument("--repeat", type=int, default=3, help="timed repeats per figure; the fastest is kept")
    ap.add_argument("--yade-timeout", type=float, default=None)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--replicas", type=int, default=1,
                    help="tdem: this many copies of the case in one World (a population of trials "
                         "stepped together); the table then also gives the cost per copy")
    args = ap.parse_args(argv)
    t = y = None
    if args.engine in ("both", "tdem"):
        t = run_tdem(args.duration, args.every, args.threads or None, args.arch, max(1, args.repeat),
                     max(1, args.replicas))
        print(f"# tdem: {json.dumps(t)}", flush=True)
    if args.engine in ("both", "yade"):
        if shutil.which("yade"):
            y = run_yade(args.duration, args.every, args.yade_timeout, max(1, args.repeat))
            print(f"# yade: {json.dumps(y)}", flush=True)
        elif args.engine == "yade":
            print("yade is not on PATH", file=sys.stderr)
            return 2
    print()
    print_table(t, y)
    if args.json:
        args.json.write_text(json.dumps({"tdem": t, "yade": y}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
