"""The drapery's effect on a block released behind it (scenarios/verification/drapery_behind.yaml):
the same block, toppling off the crest at the same place, run three ways — with the drapery (a
coarse square mesh whose wires follow the 8x10 panel's tensile test), with its twin without the
drapery (the same file without the `drapery` section), and with the same mesh made of straight
steel wire (the wire's own curve: the mesh's strength, but none of its compliance).

- Without the drapery the block reaches the toe gauge with most of the energy of its 7 m drop.
- With the drapery it comes down *behind* the mesh (the mesh stays in front of it, no wire breaks)
  and reaches the gauge with clearly less kinetic energy: we require less than 80 % of the free
  block's; this model gives ~68 % (the field campaign behind Thoeni et al. (2014) reported impact
  velocities about 50 % lower, i.e. energies about 75 % lower — see the README for what we do not
  reproduce).
- The stiff steel-wire mesh traps the block in a pocket just below the crest (it never reaches the
  gauge): the compliance of the mesh decides whether a block comes down behind it.
"""

from pathlib import Path

import numpy as np
import pytest
import yaml

from tdem.app import WorldCache
from tdem.app.cli import run_scenario

SCEN = Path(__file__).resolve().parents[1] / "scenarios" / "verification" / "drapery_behind.yaml"
STEEL_WIRE = ["drapery.wire.curve_units=stress",
              "drapery.wire.curve=[[0.0019,2.5e8],[0.0192,3.22e8],[0.05,3.83e8],[0.35,5.66e8]]"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("drapery_effect")
    tree = yaml.safe_load(SCEN.read_text())
    del tree["drapery"]
    tree["contacts"] = {"block-slope": tree["contacts"]["block-slope"]}
    tree["groups"] = {"block": tree["groups"]["block"]}
    bare = tmp / "no_drapery.yaml"
    bare.write_text(yaml.safe_dump(tree))
    cache = WorldCache()  # the steel-wire run steps the World of the first run, reset to its model
    out = {"with": run_scenario(SCEN, tmp / "with", recording=False, quiet=True, cache=cache),
           "without": run_scenario(bare, tmp / "without", recording=False, quiet=True, cache=cache),
           # the trap is set within 0.5 s; the stiff wires need a 4x finer step, so this run is
           # kept short (0.8 s, a 0.3 s installation)
           "steel": run_scenario(SCEN, tmp / "steel", recording=False, quiet=True, cache=cache,
                                 overrides=STEEL_WIRE + ["duration=0.8",
                                                         "drapery.install.max_time=0.3"])}
    assert len(cache) == 2  # (another wire curve is not another layout: World.reset loads it)
    return {k: v.summary for k, v in out.items()}, tmp


def _toe_energy(summary):
    g = summary["gauges"]["toe"]
    return g["max_kinetic_energy"] if g["bodies_crossed"] else 0.0


def test_block_behind_drapery_reaches_the_toe_with_clearly_less_energy(runs):
    s, _ = runs
    free = s["without"]["gauges"]["toe"]
    assert free["bodies_crossed"] == 1
    assert free["max_kinetic_energy"] > 10e3  # ~18 kJ of the 7 m drop of a 300 kg block
    assert s["with"]["gauges"]["toe"]["bodies_crossed"] == 1  # it comes down, not held
    ratio = _toe_energy(s["with"]) / free["max_kinetic_energy"]
    assert 0.2 < ratio < 0.8, ratio


def test_the_block_comes_down_behind_the_mesh(runs):
    s, tmp = runs
    d = s["with"]["drapery"]
    assert d["broken_wires"] == 0
    assert d["max_tension"] > 1e3  # N: the mesh worked on the block
    # It stayed behind the mesh: an intact mesh (no broken wire, wire contacts) lets no block of
    # 0.6 m through its 0.25 m openings, and the block never reached the 3 m panel's side edges.
    t = np.genfromtxt(tmp / "with" / "trajectory.csv", delimiter=",", names=True)
    assert np.max(np.abs(t["y"])) < 1.5 - 0.3


def test_a_stiff_steel_wire_mesh_traps_the_block_below_the_crest(runs):
    s, _ = runs
    steel = s["steel"]
    assert steel["gauges"]["toe"]["bodies_crossed"] == 0
    assert steel["blocks"]["b1"]["final_position"][2] > 6.8  # within 1.2 m of the crest
    assert steel["blocks"]["b1"]["final_speed"] < 0.3  # m/s: held, not sliding on
    assert steel["drapery"]["broken_wires"] == 0
    assert max(steel["drapery"]["peak_anchor_force"]) > 1e3  # the anchors carry the block
