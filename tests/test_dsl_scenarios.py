"""Shipped scenarios, overrides, compilation and the ModelBuilder (no Taichi)."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

import dsl
from dsl.builder import ModelBuilder, damping_ratio_from_restitution, restitution_from_damping_ratio
from dsl.geometry.clumps import union_mass_properties
from dsl.geometry.rotations import matrix_from_euler_xyz_deg, matrix_from_quat

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = sorted((ROOT / "scenarios").rglob("*.yaml"))


def world_spheres(model, b):
    s0, n = model.body_sphere_start[b], model.body_sphere_count[b]
    rot = matrix_from_quat(model.body_orientation[b])
    return model.body_position[b] + model.sphere_offset[s0:s0 + n] @ rot.T, model.sphere_radius[s0:s0 + n]


def test_expected_scenarios_exist():
    names = {p.relative_to(ROOT / "scenarios").as_posix() for p in SCENARIOS}
    assert {"highwall_rockfall.yaml", "verification/free_flight.yaml",
            "verification/normal_impact.yaml", "verification/incline_box.yaml",
            "verification/rolling_sphere.yaml", "verification/tessellated_drop.yaml"} <= names


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.name)
def test_shipped_scenario_loads_and_compiles(path):
    compiled = dsl.compile(dsl.load(path))
    m = compiled.model
    assert compiled.source == str(path)
    assert compiled.duration > 0 and compiled.output_every > 0
    assert (compiled.timestep is None) != (compiled.safety is None)
    # blocks come first; drapery nodes (if any) follow and are not blocks
    drapery = 0 if compiled.drapery is None else len(compiled.drapery["nodes"])
    assert compiled.block_names == m.body_names[:m.body_count - drapery] and m.body_count >= 1
    json.dumps(compiled.effective)  # JSON-serialisable for summary.json
    assert compiled.effective["scenario"] == compiled.name
    # every block starts clear of the slope (no initial overlap beyond 1 mm)
    if m.facet_count:
        samples = cKDTree(_triangle_samples(m.vertices, m.facets))
        for b in range(m.body_count):
            centres, radii = world_spheres(m, b)
            distance, _ = samples.query(centres)
            assert np.all(distance >= radii - 1e-3), (m.body_names[b], distance - radii)


def _triangle_samples(v, f):
    """Dense samples of every triangle (231 barycentric points each), (F * 231, 3): a sphere's
    distance to the slope is, brute force, its distance to the nearest sample (test helper)."""
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    uv = np.array([(i / 20, j / 20) for i in range(21) for j in range(21 - i)])
    pts = a[:, None] + uv[None, :, :1] * (b - a)[:, None] + uv[None, :, 1:] * (c - a)[:, None]
    return pts.reshape(-1, 3)


def test_highwall_scenario_matches_the_brief():
    c = dsl.compile(dsl.load(ROOT / "scenarios/highwall_rockfall.yaml"))
    m = c.model
    assert 6 <= m.sphere_count <= 10 and m.body_count == 1
    d = c.effective["derived"]
    assert 0.4 <= 2 * d["blocks"]["b1"]["bounding_radius"] <= 0.6
    assert d["blocks"]["b1"]["density"] == 2650
    assert m.vertices[:, 2].max() == pytest.approx(24.0)
    law = m.law(m.group_names.index("block"), m.group_names.index("slope"))
    assert 30 <= math.degrees(math.atan(law.friction_coefficient)) <= 35
    e = restitution_from_damping_ratio(law.damping_ratio)
    assert 0.3 <= e <= 0.5
    dt = c.safety * math.sqrt(m.body_mass.min() / law.normal_stiffness)
    assert dt >= 1e-4
    assert 6 <= c.duration <= 8


def test_defaults_are_filled():
    s = dsl.loads("scenario: x\nduration: 1\nblocks: [{name: a, shape: {kind: sphere, radius: 1},"
                  " mass: 2, release: {position: [0, 0, 0]}}]\n")
    t = s.tree
    assert t["gravity"] == [0.0, 0.0, -9.81] and t["timestep"] == {"safety": 0.2}
    assert t["output"] == {"every": 0.01} and "slope" not in t
    assert {k: v for k, v in t["effects"].items() if v} == {}  # no effect is on by default
    blk = t["blocks"][0]
    assert blk["group"] == "block" and blk["fixed"] is False
    assert blk["release"]["velocity"] == [0.0, 0.0, 0.0]
    c = dsl.compile(s)
    assert c.model.facet_count == 0 and c.model.body_mass[0] == 2.0
    assert c.model.group_names == ["block"]


def test_contact_defaults_and_alternatives():
    base = ("scenario: x\nduration: 1\ncontacts:\n  block-slope: {kn: 1.0e6, friction_deg: 45%s}\n"
            "slope: {facets: {vertices: [[0, 0, 0], [1, 0, 0], [0, 1, 0]], triangles: [[0, 1, 2]]}}\n"
            "blocks: [{name: a, shape: {kind: sphere, radius: 0.1}, mass: 2, "
            "release: {position: [0.2, 0.2, 1]}}]\n")
    m = dsl.compile(dsl.loads(base % "")).model
    law = m.law(0, 1)
    assert law.tangential_stiffness == pytest.approx(3e5) and law.damping_ratio == 0.0
    assert law.friction_coefficient == pytest.approx(1.0)
    m = dsl.compile(dsl.loads(base % ", kt: 1.0e5, damping: {ratio: 0.1}")).model
    assert m.law(0, 1).tangential_stiffness == 1e5 and m.law(0, 1).damping_ratio == 0.1


def test_overrides():
    path = ROOT / "scenarios/verification/normal_impact.yaml"
    s = dsl.load(path, overrides=["blocks.0.release.position=[1,2,3]", "duration=2.5",
                                  "contacts.ball-floor.kn=2e6", "timestep={dt: 1e-5}",
                                  "blocks[0].release.velocity=[0, 0, -1]"])
    assert s.tree["blocks"][0]["release"]["position"] == [1.0, 2.0, 3.0]
    assert s.tree["duration"] == 2.5 and s.tree["timestep"] == {"dt": 1e-5}
    c = dsl.compile(s)
    assert np.allclose(c.model.body_position[0], [1, 2, 3])
    assert np.allclose(c.model.body_velocity[0], [0, 0, -1])
    assert c.model.contact_laws[(0, 1)].normal_stiffness == 2e6
    assert c.timestep == 1e-5 and c.safety is None
    assert c.effective["source"]["overrides"][1] == "duration=2.5"
    # a new key and a new list item can be added
    s = dsl.load(path, overrides=["description=hello", "groups.ball.local_damping=0.2"])
    assert s.tree["description"] == "hello" and s.tree["groups"]["ball"]["local_damping"] == 0.2


def test_restitution_to_damping_ratio():
    assert damping_ratio_from_restitution(1.0) == 0.0
    for e in (0.1, 0.4, 0.9):
        z = damping_ratio_from_restitution(e)
        assert z == pytest.approx(-math.log(e) / math.sqrt(math.pi ** 2 + math.log(e) ** 2))
        assert math.exp(-z * math.pi / math.sqrt(1 - z * z)) == pytest.approx(e)
    with pytest.raises(ValueError):
        damping_ratio_from_restitution(0.0)


def test_builder_places_spheres_where_the_user_put_them():
    spheres = np.array([[0, 0, 0, 0.3], [0.4, 0.1, 0, 0.25], [0.1, 0.3, 0.2, 0.2]])
    b = ModelBuilder()
    b.add_group("mesh", local_damping=0.2)
    b.set_contact("block", "slope", kn=1e8, friction_deg=30, restitution=0.4)
    i = b.add_body("c", spheres, density=2650, position=[1, 2, 3], orientation_deg=[10, 20, 30],
                   velocity=[1, 0, 0], angular_velocity=[0, 0, 2])
    j = b.add_sphere("s", 0.2, mass=5.0, position=[0, 0, 5], fixed=True, group="mesh")
    b.add_facets([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    b.add_facets([[0, 0, 1], [1, 0, 1], [0, 1, 1]], [[0, 2, 1]], group="roof")
    b.set_gravity([0, 0, -10])
    m = b.finalize()
    assert (i, j) == (0, 1) and m.body_names == ["c", "s"]
    props = union_mass_properties(spheres)
    want = np.array([1, 2, 3]) + (spheres[:, :3] - props.centre) @ matrix_from_euler_xyz_deg(
        [10, 20, 30]).T
    got, radii = world_spheres(m, 0)
    assert np.allclose(got, want, atol=1e-12) and np.allclose(radii, spheres[:, 3])
    assert np.isclose(np.linalg.norm(m.body_orientation[0]), 1)
    # principal inertia: eigenvalues of density x the union tensor
    assert np.allclose(np.sort(m.body_principal_inertia[0]),
                       np.sort(np.linalg.eigvalsh(2650 * props.inertia)))
    assert m.body_mass[0] == pytest.approx(2650 * props.volume)
    # the offsets are in the principal frame: their inertia is diagonal there
    assert m.body_fixed.tolist() == [0, 1] and m.body_mass[1] == 5.0
    assert m.group_names == ["mesh", "block", "slope", "roof"]
    assert m.group_local_damping.tolist() == [0.2, 0.0, 0.0, 0.0]
    assert m.facets.tolist() == [[0, 1, 2], [3, 5, 4]] and m.facet_group.tolist() == [2, 3]
    assert m.gravity.tolist() == [0, 0, -10]
    law = m.law(1, 2)
    assert law.tangential_stiffness == pytest.approx(3e7)
    assert law.damping_ratio == pytest.approx(damping_ratio_from_restitution(0.4))
    with pytest.raises(ValueError):
        b.add_body("c", spheres, density=1.0)  # duplicate name
    with pytest.raises(ValueError):
        b.add_body("d", spheres)  # neither density nor mass
    with pytest.raises(ValueError):
        b.set_contact("a", "b", kn=-1)


def test_box_block_orientation_on_incline():
    c = dsl.compile(dsl.load(ROOT / "scenarios/verification/incline_box.yaml"))
    centres, radii = world_spheres(c.model, 0)
    n = np.array([math.sin(math.radians(30)), 0, math.cos(math.radians(30))])
    height = centres @ n - radii  # distance of each sphere bottom above the plane through 0
    assert height.min() == pytest.approx(0.005, abs=1e-3)
    assert np.sum(np.isclose(height, height.min(), atol=1e-6)) == 9  # the bottom face, flat


def test_dsl_does_not_import_taichi():
    code = ("import sys, dsl, glob\n"
            "[dsl.compile(dsl.load(p)) for p in glob.glob('scenarios/**/*.yaml', recursive=True)]\n"
            "dsl.json_schema(); dsl.reference_markdown()\n"
            "assert 'taichi' not in sys.modules, 'dsl imported taichi'\n")
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True)
