"""The drapery's effect on a block released behind it (scenarios/verification/drapery_behind.yaml):
the same block, released at the same place against the face, run with the drapery and with its
twin (the same file without the `drapery` section).

Without the drapery the block reaches the toe gauge with most of the energy of its 7 m drop; with
it, the block must not reach the gauge with more than half of that kinetic energy (the field
campaign behind Thoeni et al. (2014) reported impact velocities about 50 % lower, i.e. energies
about 75 % lower). In this model the mesh takes the block into its wires just below the crest and
holds it there (it never reaches the gauge), which the test also checks: the wires are loaded and
the mesh's anchors carry the block.
"""

from pathlib import Path

import pytest
import yaml

from tdem.cli import run_scenario

SCEN = Path(__file__).resolve().parents[1] / "scenarios" / "verification" / "drapery_behind.yaml"


@pytest.fixture(scope="module")
def twin_runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("drapery_effect")
    tree = yaml.safe_load(SCEN.read_text())
    del tree["drapery"]
    tree["contacts"] = {"block-slope": tree["contacts"]["block-slope"]}
    tree["groups"] = {"block": tree["groups"]["block"]}
    bare = tmp / "no_drapery.yaml"
    bare.write_text(yaml.safe_dump(tree))
    with_mesh = run_scenario(SCEN, tmp / "with", recording=False, quiet=True)
    without = run_scenario(bare, tmp / "without", recording=False, quiet=True)
    return with_mesh.summary, without.summary


def test_block_behind_drapery_reaches_the_toe_with_far_less_energy(twin_runs):
    with_mesh, without = twin_runs
    free = without["gauges"]["toe"]
    assert free["bodies_crossed"] == 1
    assert free["max_kinetic_energy"] > 10e3  # ~18 kJ of the 7 m drop of a 300 kg block
    caught = with_mesh["gauges"]["toe"]
    energy_with = caught["max_kinetic_energy"] if caught["bodies_crossed"] else 0.0
    assert energy_with < 0.5 * free["max_kinetic_energy"], (energy_with, free["max_kinetic_energy"])


def test_the_mesh_carries_the_block(twin_runs):
    with_mesh, _ = twin_runs
    d = with_mesh["drapery"]
    assert with_mesh["gauges"]["toe"]["bodies_crossed"] == 0  # held in the mesh (see the docstring)
    assert d["broken_wires"] == 0
    assert d["max_tension"] > 1e3  # N: the wires around the block took its weight
    assert with_mesh["blocks"]["b1"]["state"] == "at_rest"
    assert max(d["peak_anchor_force"]) > 1e3
