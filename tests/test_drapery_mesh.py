"""Mesh-level checks of the drapery model.

- A hanging strip between two anchors at one height sags like the catenary of its length
  (inextensible catenary; the strip is made heavy so that w L / EA = 1e-3; tolerance 1 %).
- A double-twisted hexagonal panel (0.08 m opening, 8x10 type, 2.7 mm wire, 1 m wide x 0.5 m) pulled
  in uniaxial tension along the twists reaches a peak force of the order of the nominal tensile
  strength of this mesh, 50 kN/m (EN 10223-3, mesh type 8x10 with 2.7 mm wire); we require
  25-100 kN/m. The panel's wires follow the wire curve used by Thoeni et al. (2014).
"""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from dsl.builder import ModelBuilder
from dsl.drapery import DraperySpec, WireSpec, add_mesh
from dsl.geometry.mesh_patterns import hexagonal
from tdem import World

WIRE_CURVE = [[0.0019, 2.5e8], [0.0192, 3.22e8], [0.05, 3.83e8], [0.35, 5.66e8]]  # strain, stress [Pa]


def test_hanging_strip_matches_catenary():
    span, length, n = 2.0, 2.4, 48
    seg = length / n
    w_per_m = 50.0  # N/m: a heavy strip
    ea = w_per_m * span / 1e-3  # extensibility w L / EA = 1e-3
    b = ModelBuilder()
    b.add_group("drapery", local_damping=0.3)
    x = np.linspace(0.0, span, n + 1)  # start straight and slack: the wires are longer than the gaps
    fixed = np.zeros(n + 1, bool)
    fixed[[0, -1]] = True
    nodes = b.add_nodes("n", np.column_stack([x, np.zeros(n + 1), np.zeros(n + 1)]), radius=0.005,
                        masses=w_per_m * seg / 9.81, fixed=fixed)
    c = b.add_curve([1.0], [ea])  # linear elastic (to 100 % strain)
    b.add_wires(np.column_stack([nodes[:-1], nodes[1:]]), c, rest_length=seg)
    w = World(b.finalize(), safety=0.2)
    while w.time < 4.0:
        w.step(2000)
    z = w.body_state()["position"][:, 2]
    ke = w.energy()["kinetic"]
    assert ke < 1e-6 * w_per_m * length * 0.5
    a = brentq(lambda a: 2 * a * math.sinh(span / (2 * a)) - length, 0.05, 100.0)
    sag = a * (math.cosh(span / (2 * a)) - 1)
    measured = -z[n // 2]
    assert abs(measured - sag) / sag < 0.01, f"sag {measured:.4f} m vs catenary {sag:.4f} m"
    # the whole shape, not only the middle: z(x) = a cosh((x - L/2)/a) - a cosh(L/2a)
    xs = w.body_state()["position"][:, 0]
    shape = a * np.cosh((xs - span / 2) / a) - a * math.cosh(span / (2 * a))
    assert np.max(np.abs(z - shape)) < 0.01 * sag


def test_hexagonal_panel_tensile_peak():
    width, height = 1.0, 0.5
    pattern = hexagonal(width, height, opening=0.08, mesh_height=0.10, twist_length=0.03)
    u, v = pattern.nodes[:, 0], pattern.nodes[:, 1]
    pos = np.column_stack([u, np.zeros(len(u)), -v])
    top = v < 1e-9
    bottom = v > v.max() - 1e-9
    b = ModelBuilder()
    b.set_gravity([0, 0, 0])
    b.add_group("drapery", local_damping=0.2)
    # quasi-static test: wire density scaled x100 for a larger time step (wave speed stays >> pull)
    spec = DraperySpec(pattern="hexagonal", opening=0.08,
                       wire=WireSpec(2.7e-3, np.array(WIRE_CURVE), density=7850.0 * 100), width=width)
    drapery = add_mesh(b, spec, pattern, pos, top | bottom)
    w = World(b.finalize(), safety=0.3)
    clamp = drapery.nodes[bottom]
    speed = 0.2  # m/s
    for body in clamp:
        w.set_body_kinematic(int(body), [0, 0, -speed])
    force, disp = [], []
    broken = 0
    while w.time < 1.0:
        w.step(200)
        d = speed * w.time
        force.append(w.body_loads()[clamp, 2].sum())
        disp.append(d)
        broken = int(w.wires.state()["broken"].sum())
        if broken > len(drapery.wires) // 4:
            break
    force = np.array(force)
    peak = force.max() / width
    print(f"hexagonal 8x10 panel: peak {peak / 1e3:.1f} kN/m at {disp[int(force.argmax())]:.3f} m, "
          f"{broken} wires broken")
    assert 25e3 < peak < 100e3
    assert broken > 0  # it was pulled to failure
    assert force[-1] < 0.8 * force.max()  # and the force fell after the peak
