"""The drapery from a scenario file: it installs (settles at rest on the slope, anchors holding),
and bad drapery input is refused with file, line and key (exit 2)."""

from pathlib import Path

import numpy as np
import pytest

from tdem.app.cli import main

SCEN = Path(__file__).resolve().parents[1] / "scenarios" / "verification" / "drapery_small.yaml"


def test_installed_mesh_is_at_rest_on_the_slope(small_drapery):
    """The mesh as installed (conftest.small_drapery: World(model, safety=0.2), kinetic threshold
    1e-3 J, at most 3 s, no cache), the World right after its installation."""
    c, w, result = small_drapery.compiled, small_drapery.world, small_drapery.result
    d = c.drapery
    w.load_state(small_drapery.installed)
    z0 = small_drapery.laid[d["nodes"], 2]
    assert result.settled and result.kinetic_energy < 1e-3 and not result.from_cache
    pos = w.body_state()["position"][d["nodes"]]
    free = c.model.body_fixed[d["nodes"]] == 0
    # it moved (settled under its weight) but stayed on the slope: most free nodes touch a facet
    assert np.max(np.abs(pos[free, 2] - z0[free])) > 1e-3
    touching = w.contact_facet_count.to_numpy()[c.model.body_sphere_start[d["nodes"]]] > 0
    assert touching[free].mean() > 0.5
    # nothing fell through: every node is above the slope's lowest point and no wire broke
    assert pos[:, 2].min() > -0.05 and not w.wires.state()["broken"].any()
    # the anchors carry the mesh: their vertical forces add up to its weight minus what the slope holds
    anchors_z = w.body_loads()[w.anchor_bodies, 2].sum()
    assert anchors_z < 0  # the mesh hangs from them
    assert -anchors_z < d["mass"] * 9.81


@pytest.mark.parametrize("override, key, hint", [
    ("drapery.cover.width=30", "drapery.cover.width", "does not fit on the slope"),
    ("drapery.wire.curve=[[0.01, 1.0e8], [0.005, 2.0e8]]", "drapery.wire.curve[1]", "must increase"),
    ("drapery.anchors.spacing=5", "drapery.anchors.spacing", "larger than the panel"),
])
def test_bad_drapery_input_exits_2(capsys, override, key, hint):
    assert main(["validate", str(SCEN), "--set", override]) == 2
    err = capsys.readouterr().err
    assert f"'{key}'" in err and hint in err and "Traceback" not in err
