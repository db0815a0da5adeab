"""WirePM's wire models (tdem.wire_models) against YADE and the law's closed forms.

- Double twist (WirePM type 0): the twist of YADE's net tensile example (l0 = 0.04 m, 2.7 mm wire,
  lambda_eps 0.4, lambda_k 0.66, nu 0.3) gets YADE 2023.02a's link: unloading stiffness
  13748424.0 N/m and force-displacement points as YADE's Ip2_WireMat_WireMat_WirePhys made them
  (read from the YADE run of benchmarks/yade_net_tensile.py), to 1e-9.
- Distorted wire (WirePM type 2): one link between two clamps with shift 0.1 and lambda_F 0.5 carries
  force from zero on the ramp to lambda_F F_1 at shift + lambda_F eps_1 (1 + shift), then the curve
  shifted; it unloads along F_1 / (eps_1 (1 + shift)) from where it was, and breaks past the last
  shifted point (1e-9).
- A scenario's wire_model: type double_twist gives every twist one curve scaled by k_DT/k, distorted
  gives every mesh link its own seeded shift (mean lambda_u / 2, the same for the same seed), and
  slack with a WirePM model exits as bad input naming the key.
"""

import math

import numpy as np
import pytest

import dsl
from dsl.builder import ModelBuilder
from dsl.errors import ScenarioError
from dsl.geometry.mesh_patterns import TWIST
from tdem import World
from tdem.wire_models import (distorted_curve, distortion_shift, double_twist_curve,
                              double_twist_ratio)

D = 2.7e-3
AREA = math.pi * D * D / 4
CURVE = np.array([(0.0019230769, 2.5e8), (0.0192, 3.2195e8), (0.05, 3.8292e8), (0.15, 5.1219e8),
                  (0.25, 5.5854e8), (0.3, 5.6585e8), (0.35, 5.6585e8)])
# YADE 2023.02a, the twist links of examples/WireMatPM/wiretensiltest.py: kn [N/m] and the
# (displacement [m], force [N]) points after (0, 0)
YADE_TWIST_KN = 13748424.003011242
YADE_TWIST_POINTS = [(7.692307600000007e-05, 1057.5710644638589), (0.00030720000000000026, 1361.9400168165575),
                     (0.0008000000000000008, 1619.8604480180034), (0.0024000000000000024, 2166.709294030976),
                     (0.0040000000000000036, 2362.782969382575), (0.004800000000000005, 2393.706347307498),
                     (0.005600000000000004, 2393.706347307498)]


def test_double_twist_is_yades_link():
    l0 = 0.04
    ratio = double_twist_ratio(D, l0, lambda_k=0.66, poisson=0.3)
    e, f, unload = double_twist_curve(CURVE[:, 0], CURVE[:, 1] * AREA, ratio, lambda_eps=0.4)
    assert unload / l0 == pytest.approx(YADE_TWIST_KN, rel=1e-9)
    points = np.array(YADE_TWIST_POINTS)
    assert e * l0 == pytest.approx(points[:, 0], rel=1e-9)
    assert f == pytest.approx(points[:, 1], rel=1e-9)


def test_double_twist_rejects_strains_that_do_not_increase():
    with pytest.raises(ValueError, match="do not increase"):
        double_twist_curve([0.01, 0.02], [100.0, 150.0], 0.7, lambda_eps=0.4)


def test_distorted_link_ramps_shifts_unloads_and_breaks():
    shift, lam_f, l0 = 0.1, 0.5, 0.1
    force = CURVE[:, 1] * AREA
    e, f, unload = distorted_curve(CURVE[:, 0], force, shift, lam_f)
    b = ModelBuilder()
    b.set_gravity([0, 0, 0])
    nodes = b.add_nodes("n", [[0, 0, 0], [l0, 0, 0]], radius=0.005, masses=1e-3, fixed=[True, True])
    b.add_wires([nodes], curve=b.add_curve(e, f, unload))
    w = World(b.finalize(), dt=1e-6)

    def pull(strain):
        w.set_body_position(1, [l0 * (1 + strain), 0, 0])
        w.step(1)
        return float(w.wires.state()["tension"][0])

    e1 = CURVE[0, 0] * (1 + shift) + shift  # the first point, shifted
    ramp_end = shift + lam_f * CURVE[0, 0] * (1 + shift)
    assert pull(0.5 * ramp_end) == pytest.approx(0.5 * lam_f * force[0], rel=1e-9)
    assert pull(ramp_end) == pytest.approx(lam_f * force[0], rel=1e-9)
    k = force[0] / (CURVE[0, 0] * (1 + shift))  # undistorted stiffness, per unit strain of l0
    assert pull(0.5 * (ramp_end + e1)) == pytest.approx(lam_f * force[0] + k * 0.5 * (e1 - ramp_end),
                                                        rel=1e-9)
    eps = 0.05 * (1 + shift) + shift  # the curve's third point, shifted
    assert pull(eps) == pytest.approx(force[2], rel=1e-9)
    assert pull(eps - 0.001) == pytest.approx(force[2] - k * 0.001, rel=1e-9)  # unloads along k
    assert pull(0.2) == pytest.approx(np.interp((0.2 - shift) / (1 + shift), CURVE[:, 0], force), rel=1e-9)
    last = CURVE[-1, 0] * (1 + shift) + shift
    assert pull(last - 1e-6) > 0 and not w.wires.state()["broken"][0]
    assert pull(last + 1e-6) == 0.0 and w.wires.state()["broken"][0]


PANEL = """scenario: wire-models
duration: 1
slope:
  generate: {kind: highwall, height: 3, face_angle_deg: 72, width: 2, crest_length: 1, toe_length: 1, facet_size: 1.0}
drapery:
  pattern: hexagonal
  opening: 0.08
  wire: {diameter: 2.7e-3, curve: [[0.0019, 2.5e8], [0.0192, 3.22e8], [0.05, 3.83e8], [0.35, 5.66e8]]}
  cover: {width: 0.8}
  anchors: {spacing: 0.4}
"""


def _compiled(extra=""):
    return dsl.compile(dsl.loads(PANEL + extra, file="panel.yaml"))


def test_scenario_wire_models():
    from dsl.compile import drapery_spec

    c = _compiled()  # the default: double_twist
    m, dr = c.model, c.drapery
    twists = dr["wires"][dr["kind"] == TWIST]
    assert len(np.unique(m.wire_curve[twists])) == 1
    spec = drapery_spec(dsl.loads(PANEL, file="panel.yaml"))
    ratio = double_twist_ratio(D, 0.5 * 0.08, 0.66, 0.3)  # the default twist: D / 2
    assert spec.wire_model.type == "double_twist"
    assert m.curve_force[m.wire_curve[twists[0]], 3] == pytest.approx(5.66e8 * AREA * ratio, rel=1e-12)

    text = "  wire_model: {type: distorted, lambda_u: 0.2, seed: 7}\n"
    a, b = _compiled(text).model, _compiled(text).model
    assert np.array_equal(a.curve_strain, b.curve_strain)
    first = a.curve_strain[a.wire_curve, 0]
    shift = (first - 0.0019) / (1 + 0.0019)  # lambda_F = 1: the first point is the shifted one
    mesh = np.isin(np.arange(a.wire_count), dr["wires"][dr["kind"] <= TWIST])
    assert shift[mesh].mean() == pytest.approx(0.1, abs=0.01) and shift[mesh].max() < 0.2
    assert np.all(shift[~mesh] == pytest.approx(0.0, abs=1e-15))  # the selvedge is straight
    assert distortion_shift(5, 0.2, 7) == pytest.approx(distortion_shift(5, 0.2, 7))


def test_slack_belongs_to_two_sections():
    with pytest.raises(ScenarioError) as err:
        _compiled("  slack: {lambda: 0.1}\n")
    assert "drapery.slack.lambda" in str(err.value) and "two_sections" in str(err.value)
    _compiled("  slack: {lambda: 0.1}\n  wire_model: {type: two_sections}\n")
