"""Mesh-level checks of the drapery model.

- A hanging strip between two anchors at one height sags like the catenary of its length
  (inextensible catenary; the strip is made heavy so that w L / EA = 1e-3; tolerance 1 %).
- A double-twisted hexagonal panel (0.08 m opening, 8x10 type, 2.7 mm wire, 1 m wide x 0.5 m) pulled
  in uniaxial tension along the twists, with tdem's own wire model (twists of two wire sections,
  wire_model: two_sections), reaches a peak force of the order of the nominal tensile strength of
  this mesh, 50 kN/m (EN 10223-3, mesh type 8x10 with 2.7 mm wire); we require 25-100 kN/m. The
  panel's wires follow the wire curve used by Thoeni et al. (2014). (The default model, WirePM's
  double twist, is checked against YADE itself in tests/test_yade_net_tensile.py.)
"""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from dsl.builder import ModelBuilder
from dsl.drapery import DraperySpec, WireSpec, add_mesh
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
    """Pulled by the mesh test (dsl.mesh_test, tdem.panel_test): clamps along the top and bottom
    rows, the bottom one speeding up from rest to 1 m/s along the twists (strain rate 2 /s; YADE's
    net pulled at 1 /s gives YADE's 0.1 /s curve to 0.3 %, tests/test_yade_net_tensile.py), no
    gravity."""
    import dsl
    from dsl.mesh_test import tensile_panel
    from tdem.panel_test import pull

    scenario = dsl.loads(f"""scenario: hexagonal-8x10
duration: 1
drapery:
  pattern: hexagonal
  opening: 0.08
  mesh_height: 0.10
  twist_length: 0.03
  wire: {{diameter: 2.7e-3, curve: {WIRE_CURVE}}}
  wire_model: {{type: two_sections}}
  cover: {{width: 1.0}}
""")
    panel = tensile_panel(scenario, width=1.0, length=0.5, direction="along")
    curve = pull(panel.model, panel.pulled, panel.length, panel.width, panel.direction, speed=1.0)
    peak = curve.peak
    print(f"hexagonal 8x10 panel: peak {peak / 1e3:.1f} kN/m at {curve.displacement_at_peak:.3f} m "
          f"(strain {curve.strain_at_peak:.3f}), {curve.broken[-1]} wires broken")
    assert 25e3 < peak < 100e3
    assert curve.broken[-1] > 0  # it was pulled to failure
    assert curve.force_per_width[-1] < 0.8 * peak  # and the force fell after the peak


def test_taut_lay_spans_the_bench_and_clears_the_block():
    """The shipped drapery scenario, compiled (no run): laid taut, the panel's profile is the upper
    convex hull of the slope's — it runs straight from the crest edge (0, 24) to the bench edge
    (6.9, 12) over the bench's inner corner (within 5 cm: the profile is sampled every 2 cm and the
    hull's corner falls on a sample, not on the edge) and is nowhere
    below the slope, and the compiled panel's nodes over the corner hang more than 1 m above it; lifted over the block behind it, no node and no point of any wire is inside a
    block sphere grown by the node radius (checked at 20 points per wire)."""
    import dsl
    from dsl.drapery import _taut, surface_profile

    c = dsl.compile(dsl.load(Path(__file__).resolve().parents[1] / "scenarios" / "highwall_drapery.yaml"))
    m = c.model
    x, z = surface_profile(m.vertices, m.facets, 0.0)
    toe = int(np.argmax(z <= z.min() + 0.01))  # the panel hangs from top_x = -1.5 down to the toe
    keep = (x >= -1.5) & (np.arange(len(x)) <= toe)
    hx, hz = _taut(x[keep], z[keep])
    bench_edge = x[np.flatnonzero((z > 12 - 1e-9) & (z < 12 + 1e-9)).max()]
    chord = 24.0 + (12.0 - 24.0) * hx / bench_edge
    span = (hx > 0.05) & (hx < bench_edge - 0.05)
    assert np.max(np.abs(hz[span] - chord[span])) < 0.05
    assert np.all(hz >= np.interp(hx, x, z) - 1e-9)
    nodes = c.drapery["nodes"]
    pos = m.body_position[nodes]
    over_corner = (np.abs(pos[:, 1]) < 0.3) & (pos[:, 0] > 3.0) & (pos[:, 0] < 4.0)
    assert over_corner.any() and np.all(pos[over_corner, 2] - np.interp(pos[over_corner, 0], x, z) > 1.0)
    r_node = m.sphere_radius[m.body_sphere_start[nodes]].max()
    blocks = [b for b in range(m.body_count) if m.body_names[b] in set(c.block_names)]
    from tdem.rotation import quat_to_matrix

    spheres = np.concatenate([[m.body_position[b] + quat_to_matrix(m.body_orientation[b]) @ o
                               for o in m.sphere_offset[m.sphere_body == b]] for b in blocks])
    radii = np.concatenate([m.sphere_radius[m.sphere_body == b] for b in blocks])
    ends = pos[c.drapery["wire_nodes_local"]]
    t = np.linspace(0.0, 1.0, 20)[None, :, None]
    pts = (ends[:, :1] + t * (ends[:, 1:] - ends[:, :1])).reshape(-1, 3)
    for centre, r in zip(spheres, radii):
        assert np.linalg.norm(pts - centre, axis=1).min() >= r + r_node


def _hang_panel(top_rope):
    """A 4 m x 1 m square panel (0.25 m) hanging in the vertical plane x = 0 from anchors every
    2 m along its top edge; returns (positions of the top row ordered by u, the world, model)."""
    from dsl.geometry.mesh_patterns import ROPE, square

    pattern = square(4.0, 1.0, opening=0.25)
    u, v = pattern.nodes[:, 0], pattern.nodes[:, 1]
    pos = np.column_stack([np.zeros(len(u)), u, -v])
    fixed = np.zeros(len(u), bool)
    fixed[pattern.top[np.isin(np.round(u[pattern.top], 6), [0.0, 2.0, 4.0])]] = True
    b = ModelBuilder()
    b.add_group("drapery", local_damping=0.3)
    mesh_curve = np.array([[0.1073, 4445], [0.1698, 22224], [0.3948, 44447]]) * [1.0, 0.25]
    spec = DraperySpec(pattern="square", opening=0.25, width=4.0, top_rope=top_rope,
                       wire=WireSpec(5.3e-3, mesh_curve, curve_is_force=True))
    drapery = add_mesh(b, spec, pattern, pos, fixed)
    model = b.finalize()
    w = World(model, safety=0.3)
    while w.time < 1.5:
        w.step(2000)
    top = drapery.nodes[pattern.top]
    return w.body_state()["position"][top], w, model, drapery, (drapery.kind == ROPE)


def test_top_rope_carries_the_panel_between_anchors_as_a_loaded_cable():
    """With a top support rope the top edge hangs between anchors (2 m apart) as a cable under the
    uniform load of the mesh's columns: the rope's horizontal force at mid-span H = M / f, with M
    the mid-span moment of the column loads (P s for point loads P every s/8 over a span s) and f
    the measured sag (tolerance 5 %). Without the rope the mesh's own soft top wires sag far more."""
    rope = WireSpec(0.012, np.array([[0.01, 2.0e4], [0.02, 3.0e4]]), curve_is_force=True)
    top_with, w, model, drapery, is_rope = _hang_panel(rope)
    top_without, *_ = _hang_panel(None)
    assert is_rope.sum() == 16 and np.all(drapery.rupture_force[is_rope] == 3.0e4)
    sag_with = top_with[0, 2] - top_with[4, 2]  # anchor at u = 0, mid-span at u = 1 m
    sag_without = top_without[0, 2] - top_without[4, 2]
    assert w.energy()["kinetic"] < 1e-6
    assert 0 < sag_with < 0.25 * sag_without, (sag_with, sag_without)
    # mid-span rope tension (horizontal there) against the column loads
    tension = w.wires.state()["tension"]
    rope_wires = drapery.wires[is_rope]
    ends = model.wire_nodes[rope_wires]
    y_mid = 0.5 * (w.body_state()["position"][ends[:, 0], 1] + w.body_state()["position"][ends[:, 1], 1])
    h = tension[rope_wires][np.argsort(np.abs(y_mid - 1.0))[:2]].mean()  # the two links at u = 1 m
    # column weight: everything at one interior u (its nodes' masses), e.g. u = 0.25 .. 1.75
    u0 = drapery.node_positions[:, 1]
    mass = model.body_mass[drapery.nodes]
    columns = [mass[np.isclose(u0, uc)].sum() * 9.81 for uc in np.arange(0.25, 1.76, 0.25)]
    p = float(np.mean(columns))
    assert np.ptp(columns) < 0.01 * p  # a uniform load
    expected = p * 2.0 / sag_with
    assert abs(h - expected) < 0.05 * expected, (h, expected)


def test_top_rope_from_the_scenario():
    """`drapery.anchors.top_rope` in YAML: one rope link between each pair of consecutive top-row
    nodes (in place of the mesh's own), breaking at the rope's last point, carrying its mass."""
    import dsl

    scen = Path(__file__).resolve().parents[1] / "scenarios" / "verification" / "drapery_behind.yaml"
    rope = ("drapery.anchors.top_rope={diameter: 0.012, curve_units: force, "
            "curve: [[0.01, 2.0e4], [0.02, 3.0e4]]}")
    bare, roped = (dsl.compile(dsl.load(scen, overrides=o)) for o in ([], [rope]))
    assert roped.model.wire_count == bare.model.wire_count  # the top links are replaced, not doubled
    ruptures = roped.drapery["rupture_force"]
    assert np.sum(ruptures == 3.0e4) == 12  # 3 m panel at 0.25 m: 13 top nodes, 12 rope links
    extra = roped.drapery["mass"] - bare.drapery["mass"]
    rope_mass = 7850 * math.pi * 0.006 ** 2 * 3.0
    wire_mass = 7850 * math.pi * 0.00265 ** 2 * 3.0
    assert abs(extra - (rope_mass - wire_mass)) < 0.02 * rope_mass, extra
