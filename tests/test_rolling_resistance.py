"""The rolling_resistance effect against closed forms (one shared World, mu_r 0.05 on every slope
contact):

- a sphere rolling from rest down a 10 deg incline accelerates at
  a = g (sin t - mu_r cos t) / (1 + I / (m R^2)), I / (m R^2) = 2/5 (1 %), and rolls without slip;
- a sphere rolling down a 2 deg incline (tan 2 deg < mu_r) decelerates at the same a, now
  negative (2 %), stops where v0^2 / (2 |a|) puts it (2 %), and stays at rest: the torque is capped
  so that it never reverses the rolling within a step.

benchmarks/yade_rolling.py runs the first in YADE too, with the corpus generator's torque.
"""

import math

import numpy as np
import pytest

from dsl.builder import ModelBuilder
from dsl.geometry.slopes import incline
from tdem import World
from tdem.effects import create

from conftest import G, fit_slope, sphere_mass

R = 0.1
RHO = 2650.0
KN = 1.0e6
MU_R = 0.05
STEEP, GENTLE = 10.0, 2.0
V0 = 0.2             # [m/s] down the gentle incline, rolling
T_END = 2.6          # [s]


def acceleration(angle_deg: float) -> float:
    t = math.radians(angle_deg)
    return G * (math.sin(t) - MU_R * math.cos(t)) / 1.4


def _down(angle_deg):
    t = math.radians(angle_deg)
    return np.array([math.cos(t), 0.0, -math.sin(t)]), np.array([math.sin(t), 0.0, math.cos(t)])


@pytest.fixture(scope="module")
def rolling():
    b = ModelBuilder()
    m = sphere_mass(R, RHO)
    for k, angle in enumerate((STEEP, GENTLE)):
        y = 4.0 * k
        v, t = incline(angle, length=12.0, width=2.0, facet_size=20.0, origin=(0, y, 0))
        b.add_facets(v, t, group=f"slope{k}")
        b.set_contact(f"ball{k}", f"slope{k}", kn=KN, friction_deg=30, restitution=0.3)
        down, n = _down(angle)
        x0 = np.array([-3.0, y, 3.0 * math.tan(math.radians(angle))]) + n * (R - m * G * n[2] / KN)
        speed = 0.0 if k == 0 else V0
        b.add_sphere(f"ball{k}", radius=R, density=RHO, position=x0, velocity=speed * down,
                     angular_velocity=[0.0, speed / R, 0.0], group=f"ball{k}")
    w = World(b.finalize(), safety=0.1,
              effects=create([{"name": "rolling_resistance", "params": {"coefficient": MU_R}}]))
    samples = []
    while w.time < T_END:
        w.step(10)
        s = w.body_state()
        samples.append((w.time, s["position"].copy(), s["velocity"].copy(), s["angular_velocity"].copy()))
    t = np.array([s[0] for s in samples])
    return {"t": t, "pos": np.array([s[1] for s in samples]), "vel": np.array([s[2] for s in samples]),
            "ang": np.array([s[3] for s in samples])}


def test_rolls_down_at_the_closed_form(rolling):
    down, _ = _down(STEEP)
    t = rolling["t"]
    keep = (t > 0.2) & (t < T_END)
    speed = rolling["vel"][keep, 0] @ down
    a = fit_slope(t[keep], speed)
    expected = acceleration(STEEP)
    assert abs(a / expected - 1) < 0.01, (a, expected)
    assert abs(fit_slope(t[keep], rolling["ang"][keep, 0, 1] * R) / a - 1) < 0.01  # no slip


def test_slows_to_rest_and_stays(rolling):
    down, _ = _down(GENTLE)
    a = acceleration(GENTLE)
    assert a < 0
    t_stop = V0 / -a
    t = rolling["t"]
    speed = rolling["vel"][:, 1] @ down
    rolling_part = (t > 0.1) & (t < 0.8 * t_stop)
    assert abs(fit_slope(t[rolling_part], speed[rolling_part]) / a - 1) < 0.02
    travel = (rolling["pos"][:, 1] - rolling["pos"][0, 1]) @ down
    rest = t > t_stop + 0.3
    assert rest.sum() > 10
    assert abs(travel[rest].mean() / (V0 ** 2 / (2 * -a)) - 1) < 0.02, travel[rest].mean()
    assert np.all(np.abs(speed[rest]) < 1e-3), np.abs(speed[rest]).max()
    assert np.all(np.abs(rolling["ang"][rest, 1, 1]) * R < 1e-3)
