"""Print the Hertz-Mindlin law's measured impacts against their closed forms (the numbers the
README quotes). It runs the worlds of tests/test_physics_hertz.py (the tests assert the same
values within their tolerances) and prints, per case, the measured value, the closed form and
their relative difference:

    python benchmarks/hertz_mindlin_table.py
"""

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))

import tdem  # noqa: E402

tdem.init("cpu")

import test_physics_hertz as t  # noqa: E402


def row(what, measured, expected):
    print(f"{what:<44} {measured:>12.6g} {expected:>12.6g} {100 * (measured / expected - 1):>+8.3f} %")


def main():
    print(f"{'case':<44} {'measured':>12} {'closed form':>12} {'diff':>10}")
    r = t.run_impacts()
    m, idx, state = r["mass"], r["idx"], r["state"]
    print(f"(dt = {r['dt']:.3g} s: {t.hertz_duration(m, max(t.SPEEDS)) / r['dt']:.0f} steps in the "
          f"shortest contact)")
    for j, v in enumerate(t.SPEEDS):
        row(f"contact time [s], undamped, {v} m/s", r["contact_time"][idx[("speed", j)]], t.hertz_duration(m, v))
    u, f = r["force_law"].T
    dev = max(abs(f / u ** 1.5 / t.K_HERTZ - 1))
    print(f"{'F / u^1.5 over ' + str(len(u)) + ' steps: largest deviation':<44} {dev:>12.3g}")
    for j, e in enumerate(t.RESTITUTIONS):
        row(f"restitution, set e = {e}", state["velocity"][idx[("e", j)], 2], e)
    for j, (e, mu, vn, vt) in enumerate(t.SLIDING):
        k = idx[f"sliding{j}"]
        plain = mu * (1 + e) * vn
        friction = plain * t.compressive_impulse(e)
        row(f"sliding e={e} mu={mu}: e_t", state["velocity"][k, 0] / vt, 1 - friction / vt)
        row(f"sliding e={e} mu={mu}: w' [rad/s]", state["angular_velocity"][k, 1], 5 * friction / (2 * t.R))
        row("  w' against 5 mu (1+e) v_n / 2R (rigid)", state["angular_velocity"][k, 1], 5 * plain / (2 * t.R))
    e, mu, vn, vt = t.STICKING
    k = idx["sticking"]
    vx, wy = t.contact_reference(e, mu, vn, vt, m)
    row(f"sticking e={e} mu={mu} v_t/v_n={vt / vn}: v_x'", state["velocity"][k, 0], vx)
    row("sticking: w' [rad/s] (reference: fine ODE)", state["angular_velocity"][k, 1], wy)
    row("linear law beside them, e = 0.5", state["velocity"][idx["linear"], 2], 0.5)
    drift, ke, impacts, friction = t.bounce_clump(t.make_gravity_world())
    print(f"undamped clump, {impacts} impacts in 1.2 s: energy drift {drift:.4g} J = "
          f"{100 * drift / ke:.3f} % of {ke:.4g} J (friction work {friction:.3g} J)")
    print(f"Tsuji dashpot: compressive impulse / (1+e) m v_n = "
          + ", ".join(f"{x:.4f} (e={x_e})" for x_e, x in ((e_, t.compressive_impulse(e_)) for e_ in (0.1, 0.5, 0.9))))


if __name__ == "__main__":
    main()
