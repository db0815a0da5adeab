"""A digest (sha256) of the state of eight worlds after a fixed number of steps: body poses and
velocities, the energy books and the wire tensions. Run it on two checkouts to see that a change
to the contact code leaves the results bit for bit the same (the contact laws' move into
tdem/laws/ was checked so: contact_digest_d91993b.json holds the digests of d91993b, before it):

    PYTHONPATH=. python benchmarks/contact_digest.py digest.json [case ...]

Cases: sphere-facet (highwall_rockfall, normal_impact with and without velocity_restitution,
incline_box, tessellated_drop), a drapery (drapery_small, not installed), sphere pairs (a pile of
24 spheres and a clump) and block-wire contacts (a 0.3 m sphere at 8 m/s into a square mesh).
"""
import hashlib
import json
import os
import sys
from pathlib import Path

import numpy as np
import dsl
import tdem
from tdem import World
from dsl.builder import ModelBuilder

ROOT = Path(__file__).resolve().parents[1]  # scenarios are named from the repository root
if len(sys.argv) < 2 or sys.argv[1].startswith("-"):
    print(__doc__.strip(), file=sys.stderr)
    sys.exit(2)
tdem.init("cpu")


def digest(w):
    s = w.body_state()
    parts = [s[k] for k in ("position", "orientation", "velocity", "angular_velocity")]
    e = w.energy()
    parts.append(np.array([e[k] for k in sorted(e)]))
    if w.has_wires:
        parts.append(w.wires.tension.to_numpy())
    h = hashlib.sha256(b"".join(np.ascontiguousarray(p, np.float64).tobytes() for p in parts)).hexdigest()
    return h, {k: e[k] for k in ("total", "kinetic", "elastic", "friction_work", "damping_work")}, w.contact_count()

def scenario(path, steps, overrides=(), with_effects=False):
    sc = dsl.load(ROOT / path, overrides=list(overrides))
    c = dsl.compile(sc)
    effects = []
    if with_effects:
        import tdem.effects
        effects = tdem.effects.create(dsl.effect_specs(sc))
    w = World(c.model, dt=c.timestep, safety=c.safety or 0.2, effects=effects)
    w.step(steps)
    return w

def pile():
    b = ModelBuilder()
    b.set_contact("rock", "rock", kn=1e6, friction_deg=30, restitution=0.5)
    b.set_contact("rock", "floor", kn=1e6, friction_deg=30, restitution=0.5)
    rng = np.random.default_rng(3)
    for k in range(24):
        x, y = (k % 4) * 0.21, (k // 4 % 3) * 0.21
        z = 0.12 + (k // 12) * 0.22 + 0.01 * rng.random()
        b.add_body(f"s{k}", [[0, 0, 0, 0.1]], density=2650, position=[x + 0.01 * rng.random(), y, z], group="rock")
    b.add_body("c", [[0, 0, 0, 0.1], [0.12, 0, 0, 0.08]], density=2650, position=[0.3, 0.2, 0.8], group="rock")
    v = np.array([[-2, -2, 0], [3, -2, 0], [3, 3, 0], [-2, 3, 0]], float)
    b.add_facets(v, np.array([[0, 1, 2], [0, 2, 3]]), group="floor")
    w = World(b.finalize())
    w.step(3000)
    return w

def wires():
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))
    import test_drapery_contact as t
    b, centre = t._square_mesh()
    blk = b.add_body("rock", [[0.0, 0.0, 0.0, 0.3]], density=2650, group="block")
    b.set_contact("block", "drapery", kn=t.KN, friction_deg=30, restitution=0.3)
    m = b.finalize()
    m.body_position[blk] = [centre - 0.1, centre + 0.05, 0.4]
    m.body_velocity[blk] = [1.0, 0.3, -8.0]
    w = World(m)
    w.step(4000)
    return w

cases = {
    "highwall_rockfall": lambda: scenario("scenarios/highwall_rockfall.yaml", 30000),
    "normal_impact": lambda: scenario("scenarios/verification/normal_impact.yaml", 3000),
    "normal_impact_vr": lambda: scenario("scenarios/verification/normal_impact.yaml", 3000,
                                          ["effects={velocity_restitution: {exponent: 0.3, reference_speed: 0.5}}"], True),
    "incline_box": lambda: scenario("scenarios/verification/incline_box.yaml", 3000),
    "tessellated_drop": lambda: scenario("scenarios/verification/tessellated_drop.yaml", 3000),
    "drapery_small": lambda: scenario("scenarios/verification/drapery_small.yaml", 3000),
    "pile": pile,
    "wires": wires,
}
out = {}
for name in sys.argv[2:] or cases:
    w = cases[name]()
    out[name] = digest(w)
    print(name, out[name], flush=True)
json.dump(out, open(sys.argv[1], "w"), indent=1)
