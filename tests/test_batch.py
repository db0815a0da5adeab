"""Runs merged into one Model (tdem.batch, numpy only): each run's blocks keep their own contact
laws and group damping, and blocks of different runs have no law between them, so they never
touch; a sweep puts runs that differ in friction and dashpots in one world group, but not runs of
other stiffnesses (another time step). The bit-for-bit check of such a batch against its runs one
by one is tests/test_sweeps.py's (its sweep varies friction and restitution)."""

import numpy as np
import pytest

import dsl
from dsl.sweep import batchable, world_signature
from tdem.batch import merge_models, same_world
from tdem.laws.params import OUTSIDE_THE_STEP, SPECS


def _model(friction=30.0, restitution=0.5, damping=0.0, blocks_touch=False, balls=1):
    b = dsl.ModelBuilder()
    b.add_group("block", local_damping=damping)
    b.add_group("slope")
    b.set_contact("block", "slope", kn=1e6, kt_over_kn=0.3, friction_deg=friction, restitution=restitution)
    if blocks_touch:
        b.set_contact("block", "block", kn=2e6, kt_over_kn=0.3, friction_deg=friction, restitution=restitution)
    b.add_facets(np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]]), np.array([[0, 1, 2]]), "slope")
    for k in range(balls):
        b.add_sphere(f"ball{k}", 0.1, density=2650, position=[0.3 * k, 0, 0.5], group="block")
    return b.finalize()


def _law_between(m, ga, gb):
    return m.law(m.group_names.index(ga), m.group_names.index(gb))


def test_runs_with_the_same_laws_share_the_groups():
    merged, idx = merge_models([_model(), _model(), _model()], ["a", "b", "c"])
    assert merged.group_names == ["block", "slope"]
    assert merged.body_names == ["a/ball0", "b/ball0", "c/ball0"]
    assert [i.tolist() for i in idx] == [[0], [1], [2]]


def test_each_run_keeps_its_contact_laws_and_damping():
    runs = [_model(30, 0.5), _model(20, 0.3, damping=0.1), _model(30, 0.5), _model(40, 0.7)]
    assert all(same_world(runs[0], m) for m in runs)  # contact values may differ
    merged, idx = merge_models(runs)
    # one copy of the block group per distinct set of values after the first; the slope shared
    assert merged.group_names == ["block", "slope", "block~1", "block~2"]
    assert merged.body_group.tolist() == [0, 2, 0, 3]
    for k, m in enumerate(runs):
        g = merged.group_names[merged.body_group[idx[k][0]]]
        assert _law_between(merged, g, "slope") == m.law(0, 1)
        assert merged.group_local_damping[merged.body_group[idx[k][0]]] == m.group_local_damping[0]
    # no law between the copies: blocks of different runs never touch (nor did they before)
    assert set(merged.contact_laws) == {(0, 1), (1, 2), (1, 3)}


def test_blocks_that_touch_each_other_touch_only_their_own_run():
    runs = [_model(blocks_touch=True, balls=2) for _ in range(3)]
    merged, idx = merge_models(runs)
    assert merged.group_names == ["block", "slope", "block~1", "block~2"]
    assert merged.body_group.tolist() == [0, 0, 2, 2, 3, 3]
    laws = {(merged.group_names[a], merged.group_names[b]) for a, b in merged.contact_laws}
    assert laws == {("block", "slope"), ("block", "block"), ("slope", "block~1"), ("block~1", "block~1"),
                    ("slope", "block~2"), ("block~2", "block~2")}
    assert _law_between(merged, "block~2", "block~2") == runs[0].law(0, 0)
    # another slope or another set of pairs with a law is another world
    assert not same_world(runs[0], _model())
    with pytest.raises(ValueError, match="share"):
        merge_models([runs[0], _model()])


def test_no_law_reads_the_keys_a_sweep_batches_across():
    """OUTSIDE_THE_STEP (the keys dsl.sweep.world_signature drops) leave every law's critical
    stiffness, and so the automatic time step, as it is."""
    base = {"linear": {"kn": 1e7}, "hertz_mindlin": {"youngs_modulus": 1e9}}
    changed = {"friction_deg": [10.0, 45.0], "friction_while_pulling": [False, True],
               "damping": [{"restitution": 0.2}, {"ratio": 0.6}]}
    assert set(changed) == set(OUTSIDE_THE_STEP)
    for law in SPECS:
        stiffness = set()
        for key, values in changed.items():
            for v in values:
                tree = {"law": law, "friction_deg": 30.0, **base[law], key: v}
                if key == "friction_while_pulling" and key not in SPECS[law].params:
                    continue
                text = _scenario(tree)
                m = dsl.compile(dsl.loads(text)).model
                stiffness.add(m.law(0, 1).critical_stiffness(1.0, 0.1))
        assert len(stiffness) == 1, law


def _scenario(contact: dict) -> str:
    import json

    return f"""
scenario: batch-test
duration: 1.0
materials: {{rock: {{density: 2650}}}}
contacts:
  block-slope: {json.dumps(contact)}
slope:
  generate: {{kind: incline, angle_deg: 25, length: 8.0, width: 4.0, facet_size: 2.0}}
blocks:
  - name: ball
    shape: {{kind: sphere, radius: 0.2}}
    material: rock
    release: {{position: [-2.0, 0.0, 1.6]}}
"""


def test_a_sweep_batches_friction_and_dashpots_but_not_stiffness():
    def sig(*overrides):
        return world_signature(dsl.loads(_scenario({"kn": 1e7, "friction_deg": 30, "damping": {"restitution": 0.5}}),
                                         overrides=list(overrides)))

    s = sig()
    assert sig("contacts.block-slope.friction_deg=20") == s
    assert sig("contacts.block-slope.damping.restitution=0.3") == s
    assert sig("blocks.0.release.position=[-1.0, 0.0, 1.6]") == s
    assert sig("contacts.block-slope.kn=2.0e7") != s  # another time step
    two = dsl.loads(_scenario({"kn": 1e7, "friction_deg": 30}).replace(
        "block-slope:", "block-block: {kn: 1.0e7, friction_deg: 30}\n  block-slope:"))
    assert batchable(two)  # blocks that touch are batched too, each run's in its own groups
    m = dsl.compile(two).model
    block = m.group_names.index("block")
    assert m.law(block, block) is not None
