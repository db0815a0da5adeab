"""`tdem mesh-test`: the uniaxial tensile test of a scenario's drapery mesh.

- An equivalent square mesh (0.25 m opening) given the panel curve of a real 8x10 hexagonal mesh
  with curve_units: force_per_width gives that curve back when the tool pulls it: force per width
  within 10 % at the curve's points, peak within 5 %. This checks the unit conversion (each wire
  carries value x opening), the tool's width (n wires carry n openings) and the wire law following
  a stiffening curve, end to end.
- The command end to end: the table, the peak line, the equivalent curve, mesh_test.csv; bad input
  (no drapery section, force_per_width on a hexagonal mesh) exits 2 with one line.
"""

import csv

import numpy as np
import pytest

import dsl
from dsl.mesh_test import tensile_panel
from tdem.app.cli import main
from tdem.panel_test import equivalent_curve, pull

# The hexagonal 8x10 / 2.7 mm panel as tests/test_drapery_mesh.py pulls it, in N per metre of width
PANEL_CURVE = [[0.1, 3060], [0.15, 22350], [0.25, 35250], [0.387, 46800]]

SQUARE = f"""scenario: equivalent-square
duration: 1
drapery:
  pattern: square
  opening: 0.25
  wire: {{diameter: 5.3e-3, curve_units: force_per_width, curve: {PANEL_CURVE}}}
  cover: {{width: 1.0}}
"""


@pytest.fixture(scope="module")
def square_pull():
    panel = tensile_panel(dsl.loads(SQUARE, file="square.yaml"))
    return panel, pull(panel.model, panel.pulled, panel.length, panel.width, panel.direction,
                       speed=0.2)


def test_equivalent_square_mesh_gives_its_panel_curve_back(square_pull):
    panel, curve = square_pull
    assert panel.length == pytest.approx(0.5) and panel.width == pytest.approx(1.25)  # 5 wires
    strain, force = np.array(PANEL_CURVE, dtype=float).T
    measured = curve.force_at(strain)
    print("strain", strain, "kN/m given", force / 1e3, "measured", np.round(measured / 1e3, 2))
    assert np.all(np.abs(measured - force) < 0.10 * force)
    assert curve.peak == pytest.approx(force[-1], rel=0.05)
    assert curve.strain_at_peak == pytest.approx(strain[-1], rel=0.05)
    assert curve.broken[-1] > 0 and curve.stopped in ("torn", "spent")


def test_equivalent_curve_rises_to_the_peak(square_pull):
    _, curve = square_pull
    eq = equivalent_curve(curve)
    assert eq.shape == (5, 2) and np.all(np.diff(eq[:, 0]) > 0)
    assert eq[:-1, 1] == pytest.approx([0.1 * curve.peak, 0.5 * curve.peak, 0.75 * curve.peak,
                                        0.9 * curve.peak])
    assert eq[-1].tolist() == [curve.strain_at_peak, curve.peak]
    # on the measured curve, and so (here) on the given one
    assert curve.force_at(eq[:, 0]) == pytest.approx(eq[:, 1], rel=0.05)


def test_mesh_test_command_prints_the_curve_and_writes_the_csv(tmp_path, capsys):
    path = tmp_path / "square.yaml"
    path.write_text(SQUARE)
    out = tmp_path / "out"
    assert main(["mesh-test", str(path), "--out", str(out), "--speed", "0.2"]) == 0
    text = capsys.readouterr().out
    assert "kN/m" in text and "peak 4" in text and "wires broken" in text
    assert "curve_units: force_per_width" in text and "  curve: [[0.1" in text
    table = [line for line in text.splitlines() if line[:8].strip().replace(".", "").isdigit()]
    assert 10 <= len(table) <= 16
    with open(out / "mesh_test.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["strain", "displacement", "force_per_width", "broken"]
    data = np.array(rows[1:], dtype=float)
    assert len(data) > 100 and np.all(np.diff(data[:, 0]) > 0)
    assert data[:, 2].max() == pytest.approx(46800, rel=0.05)
    assert not list(out.glob("*.part"))


BAD = {
    "no drapery": ("scenario: x\nduration: 1\n", "'drapery'", "no drapery section"),
    "force_per_width on a hexagonal mesh": (
        SQUARE.replace("pattern: square", "pattern: hexagonal"), "'drapery.wire.curve_units'",
        "square mesh only"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_mesh_test_bad_input_exits_2(tmp_path, capsys, case):
    text, key, hint = BAD[case]
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    assert main(["mesh-test", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1
    assert str(path) in err and key in err and hint in err


def test_the_panel_test_leaves_out_a_top_rope():
    """A scenario's top support rope is not part of the mesh's panel test: pulled across, it would
    run along the pull and carry the load itself (it gave 24 kN/m at 2 % strain)."""
    roped = SQUARE.replace("  cover:", "  anchors: {top_rope: {diameter: 0.012, curve_units: force, "
                           "curve: [[0.01, 2.0e4], [0.02, 3.0e4]]}}\n  cover:")
    for direction in ("along", "across"):
        bare = tensile_panel(dsl.loads(SQUARE, file="square.yaml"), direction=direction)
        with_rope = tensile_panel(dsl.loads(roped, file="roped.yaml"), direction=direction)
        assert with_rope.spec.top_rope is None
        assert np.array_equal(with_rope.model.wire_nodes, bare.model.wire_nodes)
        assert np.array_equal(with_rope.model.curve_force, bare.model.curve_force)


def test_mesh_test_bad_speed_or_damping_exits_2(tmp_path, capsys):
    path = tmp_path / "square.yaml"
    path.write_text(SQUARE)
    for flags in (["--speed", "0"], ["--damping", "1.5"]):
        assert main(["mesh-test", str(path), *flags]) == 2
        err = capsys.readouterr().err.strip()
        assert "Traceback" not in err and "--speed" in err and "--damping" in err
