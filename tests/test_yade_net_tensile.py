"""tdem's model of YADE's net tensile example against YADE itself.

scenarios/verification/yade_net_tensile.yaml is the net of YADE's examples/WireMatPM/wiretensiltest.py
(hexagonal, D 0.08 m, H 0.16 m, 0.04 m twists, 2.7 mm wire, 3.4 mm straight edge wire, WirePM type 0
with lambda_eps 0.4, lambda_k 0.66); tests/data/yade_net_tensile.csv is YADE 2023.02a's curve of that
net pulled along the twists to rupture (benchmarks/yade_net_tensile.py, the example's engines).

- The panel `tdem mesh-test ... --width 0.96 --length 0.52 --direction along` pulls is YADE's net:
  178 nodes, 239 links (81 twists, 14 edge-wire links).
- Pulled to rupture (here at 10x the example's strain rate, 1 /s, to keep the suite fast; at the
  example's 0.1 /s the command gives the same to 0.3 %), its peak is within 5 % of YADE's, the
  displacement at the peak within 10 %, and the force before the peak within 10 % RMS (of YADE's
  RMS force), sampled at YADE's points; the pull runs on past the peak until the panel has parted
  (or only strands hold it).
- YADE's own check of the law (scripts/checks-and-tests/checks/checkWirePM.py): after 30000 steps
  of the example (clamp displacement 0.00343207 m, as YADE moved it) the clamp force is 6458.9 N
  within 1 %; tdem's force at that displacement, pulled at the example's rate, is within 1 % too.
"""

from pathlib import Path

import numpy as np
import pytest

import dsl
from dsl.geometry.mesh_patterns import SELVEDGE, TWIST
from dsl.mesh_test import tensile_panel
from tdem.panel_test import pull

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "verification" / "yade_net_tensile.yaml"
YADE_CURVE = ROOT / "tests" / "data" / "yade_net_tensile.csv"
CHECK_DISPLACEMENT, CHECK_FORCE = 0.00343207, 6458.9  # m, N: checkWirePM's state after 30000 steps


@pytest.fixture(scope="module")
def panel():
    return tensile_panel(dsl.load(SCENARIO), width=0.96, length=0.52, direction="along")


@pytest.fixture(scope="module")
def yade():
    return np.loadtxt(YADE_CURVE, delimiter=",", comments="#", skiprows=2)


def test_the_panel_is_yades_net(panel):
    from dsl.compile import drapery_spec
    from dsl.geometry.mesh_patterns import hexagonal

    spec = drapery_spec(dsl.load(SCENARIO))
    pattern = hexagonal(0.96, 0.52, spec.opening, spec.mesh_height, spec.twist_length)
    assert panel.model.body_count == 178 and panel.wire_count == 239
    assert np.sum(pattern.kind == TWIST) == 81 and np.sum(pattern.kind == SELVEDGE) == 14
    assert panel.length == pytest.approx(0.52) and len(panel.pulled) == len(panel.clamped) == 14


def test_pull_to_rupture_gives_yades_curve(panel, yade):
    curve = pull(panel.model, panel.pulled, panel.length, panel.width, panel.direction,
                 speed=1.0 * panel.length)
    force = curve.force_per_width * panel.width  # N on the clamp
    k = curve.peak_index
    y_peak = int(np.argmax(yade[:, 1]))
    print(f"peak tdem {force[k]:.0f} N at {curve.displacement[k]:.4f} m, YADE {yade[y_peak, 1]:.0f} N "
          f"at {yade[y_peak, 0]:.4f} m")
    assert force[k] == pytest.approx(yade[y_peak, 1], rel=0.05)
    assert curve.displacement[k] == pytest.approx(yade[y_peak, 0], rel=0.10)
    u = yade[1:y_peak, 0]
    mine = np.interp(u, curve.displacement[:k + 1], force[:k + 1])
    rms = np.sqrt(np.mean((mine - yade[1:y_peak, 1]) ** 2)) / np.sqrt(np.mean(yade[1:y_peak, 1] ** 2))
    print(f"RMS difference before the peak {100 * rms:.2f} %")
    assert rms < 0.10
    # on past the peak until no chain of unbroken wires joins the clamps
    after = force[k + 1:]
    print(f"after the peak: {len(after)} samples, up to {after.max():.0f} N (YADE up to "
          f"{yade[y_peak + 1:, 1].max():.0f} N), {curve.broken[-1]} wires broken")
    assert curve.stopped in ("torn", "spent") and len(after) > 0 and curve.broken[-1] > 0


def test_checkwirepm_force_at_the_stop_point(panel):
    curve = pull(panel.model, panel.pulled, panel.length, panel.width, panel.direction,
                 sample_strain=1e-4, max_strain=1.05 * CHECK_DISPLACEMENT / panel.length)
    force = np.interp(CHECK_DISPLACEMENT, curve.displacement, curve.force_per_width * panel.width)
    print(f"force at {CHECK_DISPLACEMENT} m: tdem {force:.1f} N, checkWirePM {CHECK_FORCE} N")
    assert force == pytest.approx(CHECK_FORCE, rel=0.01)
