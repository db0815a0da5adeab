"""The Hertz-Mindlin contact law (tdem.laws.hertz_mindlin) against closed forms.

One shared world without gravity holds every impact (each sphere in a group of its own, so each
has its own law, and one sphere under the linear law: two laws in one World); a second world with
gravity holds the bouncing clump and the velocity-dependent restitution. Material: E = 1 GPa,
nu = 0.25, spheres of R = 0.1 m, 2650 kg/m^3, on a flat floor (R* = R, m* = m).

- contact duration of undamped normal impacts at 0.3 ... 10 m/s against
  t = 2.868 (m*^2 / (R* E*^2 v))^(1/5) (the constant is 2 (2/5) B(2/5, 1/2) (15/16)^(2/5)): 1 %;
- force against overlap during the undamped impact: F / u^1.5 = 4/3 E* sqrt(R*) within 1e-9;
- restitution against the set value for e = 0.1 ... 0.9 (the Tsuji dashpot's restitution is that
  value for any speed: integrated to 1e-9 it is): 1 %;
- oblique impact in the sliding regime (tan theta > 3.5 mu (1 + e)): e_t = 1 - mu (1 + e) v_n / v_t
  and w' = 5 mu (1 + e) v_n / (2 R): 2 %, at e = 0.9 and 0.5, with the friction impulse over the
  compressive part of the contact (the dashpot pulls at its end: 3.4 % less impulse at e = 0.5);
- oblique impact in the sticking regime: angular momentum about the floor is kept (2e-3),
  the friction impulse stays below the Coulomb limit mu (1 + e) m v_n, and the rebound matches the
  contact's equations of motion integrated with about 300 times finer steps (1 %);
- the linear-law sphere beside them keeps its exact restitution (1 %);
- an undamped clump bouncing under gravity with friction keeps its total energy within 1 % of its
  kinetic energy at the first impact;
- velocity_restitution works on the Hertz-Mindlin dashpot: e(v) = e0 (v / v_ref)^(-exponent) (2 %);
- the automatic time step resolves the Hertz stiffness at the law's impact speed.
"""

import math

import numpy as np
import pytest

from dsl.builder import ModelBuilder
from tdem import World
from tdem.laws.params import HertzMindlinLaw, damping_ratio_from_restitution
from tdem.timestep import critical_timestep

from conftest import flat_square, sphere_mass

E, NU = 1.0e9, 0.25
R, RHO = 0.1, 2650.0
E_STAR = E / (2 * (1 - NU ** 2))
K_HERTZ = 4.0 / 3.0 * E_STAR * math.sqrt(R)  # F = K u^1.5 [N/m^1.5]
SPEEDS = [0.3, 1.0, 3.0, 10.0]  # undamped normal impacts [m/s]
RESTITUTIONS = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]  # at 1 m/s
SLIDING = [(0.9, 0.3, 1.0, 4.0), (0.5, 0.3, 1.0, 4.0)]  # e, mu, v_n, v_t
STICKING = (0.5, 0.5, 1.0, 0.5)
KN_LINEAR = 1.0e6


def hertz_duration(m, v):
    constant = 2 * 0.4 * math.gamma(0.4) * math.gamma(0.5) / math.gamma(0.9) * (15 / 16) ** 0.4
    return constant * (m * m / (R * E_STAR ** 2 * v)) ** 0.2


@pytest.fixture(scope="module")
def impacts():
    return run_impacts()


def run_impacts():
    """Build the impact world, run every impact to its end (also used by
    benchmarks/hertz_mindlin_table.py)."""
    b = ModelBuilder()
    b.set_gravity([0, 0, 0])
    verts, tris = flat_square(half=10.0, n=4)
    b.add_facets(verts, tris, group="floor")
    spheres = []  # (group, initial velocity)

    def sphere(group, velocity):
        k = len(spheres)
        b.add_sphere(f"s{k}", radius=R, density=RHO, position=[-9.0 + 1.3 * (k % 14), -6.0 + 2.0 * (k // 14), R + 1e-7],
                     velocity=velocity, group=group)
        spheres.append((group, np.array(velocity, float)))
        return k

    idx = {}
    for j, v in enumerate(SPEEDS):
        b.set_hertz_mindlin(f"v{j}", "floor", youngs_modulus=E, poisson_ratio=NU, friction_deg=30)
        idx[("speed", j)] = sphere(f"v{j}", [0, 0, -v])
    for j, e in enumerate(RESTITUTIONS):
        b.set_hertz_mindlin(f"e{j}", "floor", youngs_modulus=E, poisson_ratio=NU, friction_deg=30, restitution=e)
        idx[("e", j)] = sphere(f"e{j}", [0, 0, -1.0])
    for name, (e, mu, vn, vt) in [(f"sliding{j}", c) for j, c in enumerate(SLIDING)] + [("sticking", STICKING)]:
        b.set_hertz_mindlin(name, "floor", youngs_modulus=E, poisson_ratio=NU,
                            friction_deg=math.degrees(math.atan(mu)), restitution=e)
        idx[name] = sphere(name, [vt, 0, -vn])
    b.set_contact("linear", "floor", kn=KN_LINEAR, friction_deg=30, restitution=0.5)
    idx["linear"] = sphere("linear", [0, 0, -1.0])
    m = sphere_mass(R, RHO)
    t_short = hertz_duration(m, max(SPEEDS))
    dt = t_short / 400
    w = World(b.finalize(), dt=dt)
    n = len(spheres)
    t_in = np.full(n, np.nan)
    t_out = np.full(n, np.nan)
    force_law = []  # (overlap before the step, contact force of the step) of the 1 m/s impact
    k1 = idx[("speed", SPEEDS.index(1.0))]
    z = w.body_pos.to_numpy()[:n, 2]
    t_linear = math.pi * math.sqrt(m / KN_LINEAR)
    steps = int(1.3 * max(hertz_duration(m, min(SPEEDS)), t_linear) / dt)
    for _ in range(steps):
        w.step(1)
        load = w.body_loads()[k1, 2]
        if R - z[k1] > 0:
            force_law.append((R - z[k1], load))
        z = w.body_pos.to_numpy()[:n, 2]
        inside = z < R
        t_in = np.where(np.isnan(t_in) & inside, w.time, t_in)
        t_out = np.where(~np.isnan(t_in) & np.isnan(t_out) & ~inside, w.time, t_out)
    assert not np.any(np.isnan(t_out)), "some sphere never left the floor"
    return dict(world=w, mass=m, dt=dt, idx=idx, contact_time=t_out - t_in, state=w.body_state(),
                force_law=np.array(force_law), energy=w.energy())


@pytest.mark.parametrize("j", range(len(SPEEDS)))
def test_hertz_contact_duration(impacts, j):
    k = impacts["idx"][("speed", j)]
    expected = hertz_duration(impacts["mass"], SPEEDS[j])
    assert impacts["contact_time"][k] == pytest.approx(expected, rel=0.01)
    assert impacts["state"]["velocity"][k, 2] == pytest.approx(SPEEDS[j], rel=0.005)  # undamped: e = 1


def test_hertz_force_grows_with_overlap_to_the_power_one_and_a_half(impacts):
    u, f = impacts["force_law"].T
    assert len(u) > 100 and u.max() / u.min() > 100
    np.testing.assert_allclose(f / u ** 1.5, K_HERTZ, rtol=1e-9)


@pytest.mark.parametrize("j", range(len(RESTITUTIONS)))
def test_hertz_restitution(impacts, j):
    k = impacts["idx"][("e", j)]
    assert impacts["state"]["velocity"][k, 2] / 1.0 == pytest.approx(RESTITUTIONS[j], rel=0.01)


def compressive_impulse(e):
    """The normal impulse of the Tsuji dashpot's impact while F_n > 0, over (1 + e) m v_n: the
    dashpot is not clipped, so it pulls the bodies in the last part of the contact (that keeps
    e exact), and the Coulomb cap mu max(F_n, 0) sees only the compressive part. Integrated in
    the dimensionless form (m = v = E* = R* = 1), the same for every speed."""
    from scipy.integrate import solve_ivp

    zeta = damping_ratio_from_restitution(e)

    def force(u, speed):
        return 4 / 3 * max(u, 0) ** 1.5 + 2 * math.sqrt(5 / 6) * zeta * math.sqrt(2 * math.sqrt(max(u, 0))) * speed

    def rhs(t, y):
        f = force(y[0], y[1])
        return [y[1], -f, max(f, 0.0)]

    def leaves(t, y):
        return y[0]
    leaves.terminal, leaves.direction = True, -1
    sol = solve_ivp(rhs, [0, 100], [1e-12, 1.0, 0.0], events=leaves, rtol=1e-11, atol=1e-14, max_step=0.01)
    return sol.y_events[0][0][2] / (1 + e)


@pytest.mark.parametrize("j", range(len(SLIDING)))
def test_oblique_impact_sliding_regime(impacts, j):
    """e_t = 1 - mu (1 + e) v_n / v_t and w' = 5 mu (1 + e) v_n / (2 R), with the friction impulse
    mu (1 + e) m v_n taken over the compressive part of the contact (a factor 1.001 at e = 0.9,
    1.034 at e = 0.5; see compressive_impulse)."""
    e, mu, vn, vt = SLIDING[j]
    assert vt / vn > 3.5 * mu * (1 + e)
    k = impacts["idx"][f"sliding{j}"]
    v, w = impacts["state"]["velocity"][k], impacts["state"]["angular_velocity"][k]
    friction = mu * (1 + e) * compressive_impulse(e) * vn  # impulse / m
    assert v[2] / vn == pytest.approx(e, rel=0.01)
    assert v[0] / vt == pytest.approx(1 - friction / vt, rel=0.02)
    assert w[1] == pytest.approx(5 * friction / (2 * R), rel=0.02)
    assert abs(w[0]) < 1e-9 and abs(w[2]) < 1e-9


def contact_reference(e, mu, vn, vt, m, steps=200_000):
    """The sphere's rebound (v_x, w_y) from the contact's equations of motion: Hertz normal force
    with the Tsuji dashpot, an incremental Mindlin tangential force F' = -k_t(u) v_c kept within
    mu F_n acting at mid-overlap (lever R - u/2, as the World puts the contact point), the ball's x
    and spin driven by it (symplectic Euler, fine steps)."""
    g_star = E / (4 * (2 - NU) * (1 + NU))
    zeta = damping_ratio_from_restitution(e)
    inertia = 0.4 * m * R * R
    h = hertz_duration(m, vn) / steps
    u, un, vx, wy, ft = 0.0, vn, vt, 0.0, 0.0
    started = False
    while not started or u > 0:
        u += un * h
        started = True
        if u <= 0:
            break
        a = math.sqrt(R * u)
        fn = K_HERTZ * u ** 1.5 + 2 * math.sqrt(5 / 6) * zeta * math.sqrt(2 * E_STAR * a * m) * un
        lever = R - 0.5 * u
        vc = vx - wy * lever  # the contact point's slip velocity (the floor is at rest)
        ft -= 8 * g_star * a * vc * h
        cap = mu * max(fn, 0.0)
        ft = max(-cap, min(cap, ft))
        un -= fn / m * h
        vx += ft / m * h
        wy -= ft * lever / inertia * h  # the force at the bottom turns the ball about -y
    return vx, wy


def test_oblique_impact_sticking_regime(impacts):
    e, mu, vn, vt = STICKING
    assert vt / vn < 3.5 * mu * (1 + e)
    m = impacts["mass"]
    k = impacts["idx"]["sticking"]
    v, w = impacts["state"]["velocity"][k], impacts["state"]["angular_velocity"][k]
    assert v[2] / vn == pytest.approx(e, rel=0.01)
    # angular momentum about a point of the floor, m v_x R + I w_y (w_y > 0 rolls it towards +x):
    # kept up to the friction's lever, which acts at mid-overlap, u/2 below the floor
    # (u_max / R = 1.3 % here)
    inertia = 0.4 * m * R * R
    assert m * v[0] * R + inertia * w[1] == pytest.approx(m * vt * R, rel=2e-3)
    assert abs(v[0] - vt) < 0.9 * mu * (1 + e) * vn  # friction never reached its Coulomb limit
    vx, wy = contact_reference(e, mu, vn, vt, m)
    assert v[0] == pytest.approx(vx, rel=0.01)
    assert w[1] == pytest.approx(wy, rel=0.01)


def test_linear_law_beside_hertz(impacts):
    k = impacts["idx"]["linear"]
    assert impacts["state"]["velocity"][k, 2] == pytest.approx(0.5, rel=0.01)


def test_critical_step_resolves_the_hertz_stiffness():
    law = HertzMindlinLaw(youngs_modulus=E, poisson_ratio=NU, friction_coefficient=0.5, impact_speed=12.0)
    m = sphere_mass(R, RHO)
    u_max = (15 * m * 12.0 ** 2 / (16 * E_STAR * math.sqrt(R))) ** 0.4
    # energy balance of the undamped impact: 1/2 m v^2 = 2/5 K u_max^2.5
    assert 0.5 * m * 12.0 ** 2 == pytest.approx(0.4 * K_HERTZ * u_max ** 2.5, rel=1e-12)
    assert law.critical_stiffness(m, R) == pytest.approx(2 * E_STAR * math.sqrt(R * u_max), rel=1e-12)
    b = ModelBuilder()
    verts, tris = flat_square()
    b.add_facets(verts, tris, group="floor")
    b.set_hertz_mindlin("ball", "floor", youngs_modulus=E, poisson_ratio=NU, friction_deg=30, impact_speed=12.0)
    b.add_sphere("s", radius=R, density=RHO, position=[0, 0, 1], group="ball")
    crit = critical_timestep(b.finalize())
    assert crit.stiffness == pytest.approx(law.critical_stiffness(m, R), rel=1e-12)
    # the impact at that speed lasts many critical steps
    assert hertz_duration(m, 12.0) / crit.dt > 5


CLUMP = [[0.0, 0.0, 0.0, 0.1], [0.12, 0.0, 0.03, 0.08], [-0.05, 0.09, 0.0, 0.07]]
VR = dict(e0=0.6, exponent=0.3, reference_speed=0.5, speeds=[0.5, 1.0, 4.0])


@pytest.fixture(scope="module")
def gravity_world():
    return make_gravity_world()


def make_gravity_world():
    """A clump bouncing undamped with friction (group clump), and three spheres for the
    velocity-dependent restitution, far from each other, on one floor."""
    from tdem.effects import builtin_class

    b = ModelBuilder()
    verts, tris = flat_square(half=10.0, n=2)
    b.add_facets(verts, tris, group="floor")
    b.set_hertz_mindlin("clump", "floor", youngs_modulus=E, poisson_ratio=NU, friction_deg=35)
    clump = b.add_body("clump", CLUMP, density=RHO, position=[0, 0, 0.5], group="clump",
                       velocity=[1.5, 0.5, 0], angular_velocity=[3.0, -2.0, 5.0])
    b.set_hertz_mindlin("ball", "floor", youngs_modulus=E, poisson_ratio=NU, friction_deg=30, restitution=VR["e0"])
    balls = [b.add_sphere(f"b{k}", radius=R, density=RHO, position=[-6 + 3 * k, 5, R + 1e-7],
                          velocity=[0, 0, -v], group="ball") for k, v in enumerate(VR["speeds"])]
    effect = builtin_class("velocity_restitution")({"exponent": VR["exponent"],
                                                    "reference_speed": VR["reference_speed"]})
    model = b.finalize()
    w = World(model, dt=2e-5, effects=[effect])
    return w, model, clump, balls, effect


def bounce_clump(gravity_world, duration=1.2):
    """Run the clump for `duration` [s] undamped; returns (largest |total energy - initial| [J],
    its kinetic energy at the first impact (at least) [J], its impacts, friction work [J])."""
    w, model, clump, balls, effect = gravity_world
    effect.enable(False)
    w.reset()
    e0 = w.energy()["total"]
    m = model.body_mass[clump]
    inertia = model.body_principal_inertia[clump]
    # its kinetic energy when it first lands (at least): as released plus 0.25 m of fall
    ke_impact = (0.5 * m * np.sum(model.body_velocity[clump] ** 2) + m * 9.81 * 0.25
                 + 0.5 * np.sum(inertia * model.body_angular_velocity[clump] ** 2))
    drift, friction = 0.0, 0.0
    while w.time < duration:
        w.step(250)
        en = w.energy()
        drift = max(drift, abs(en["total"] - e0))
        friction = en["friction_work"]
    rows = w.impacts.drain()
    return drift, ke_impact, int(np.sum(rows[:, 0] == clump)), friction


def test_undamped_bouncing_clump_keeps_its_energy(gravity_world):
    drift, ke_impact, impacts, friction = bounce_clump(gravity_world)
    assert impacts >= 2, "the clump should bounce more than once"
    assert friction != 0.0  # its spin and slip loaded the tangential springs
    assert drift < 0.01 * ke_impact, f"energy drift {drift:.3g} J of {ke_impact:.3g} J"


def test_velocity_restitution_on_the_hertz_dashpot(gravity_world):
    w, model, clump, balls, effect = gravity_world
    effect.enable(True)
    w.reset()
    w.gravity[None] = [0.0, 0.0, 0.0]  # the impacts alone (the clump flies off, touching nothing)
    w.step(int(0.012 / w.dt))
    w.gravity[None] = model.gravity.tolist()
    v = w.body_state()["velocity"][balls, 2]
    for k, speed in enumerate(VR["speeds"]):
        e = VR["e0"] * (max(speed, VR["reference_speed"]) / VR["reference_speed"]) ** (-VR["exponent"])
        assert v[k] / speed == pytest.approx(e, rel=0.02), f"impact at {speed} m/s"


HERTZ_SCENARIO = """\
scenario: hertz
duration: 0.1
materials:
  rock: {density: 2650}
contacts:
  block-slope:
    law: hertz_mindlin
    youngs_modulus: 1.0e9
    poisson_ratio: 0.25
    friction_deg: 30
    damping: {restitution: 0.5}
  block-block: {kn: 1.0e6, friction_deg: 30}
slope:
  generate: {kind: incline, angle_deg: 10, length: 4, width: 2}
blocks:
  - name: b1
    shape: {kind: sphere, radius: 0.1}
    material: rock
    release: {position: [0, 0, 1]}
"""


def test_scenario_names_the_law_per_pair():
    import dsl

    c = dsl.compile(dsl.loads(HERTZ_SCENARIO, file="hertz.yaml"))
    m = c.model
    g = m.group_names.index
    hertz, linear = m.law(g("block"), g("slope")), m.law(g("block"), g("block"))
    assert hertz.name == "hertz_mindlin" and linear.name == "linear"  # law: linear is the default
    assert hertz.effective_modulus == pytest.approx(E_STAR, rel=1e-12)
    assert hertz.damping_ratio == pytest.approx(damping_ratio_from_restitution(0.5), rel=1e-12)
    assert hertz.impact_speed == 20.0  # the default


POISSON = "    poisson_ratio: 0.25\n"  # line 9 of HERTZ_SCENARIO


@pytest.mark.parametrize("text, line, key, words", [
    (HERTZ_SCENARIO.replace(POISSON, POISSON + "    kn: 1.0e6\n"), 10, "contacts.block-slope.kn",
     "unknown key 'kn'"),
    (HERTZ_SCENARIO.replace(POISSON, "    poisson_ratio: 0.5\n"), 9, "contacts.block-slope.poisson_ratio",
     "< 0.5"),
    (HERTZ_SCENARIO.replace("    youngs_modulus: 1.0e9\n", ""), 6, "contacts.block-slope.youngs_modulus",
     "missing required key"),
])
def test_scenario_errors_name_the_key(text, line, key, words):
    import dsl
    from dsl import ScenarioError

    with pytest.raises(ScenarioError) as info:
        dsl.compile(dsl.loads(text, file="hertz.yaml"))
    e = info.value
    assert (e.line, e.key) == (line, key) and words in e.message, str(e)
