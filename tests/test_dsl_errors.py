"""Every user error is a ScenarioError carrying the right file, line and key (no Taichi)."""

import pytest

import dsl
from dsl import ScenarioError

BASE = """\
scenario: err-test
duration: 1.0
materials:
  rock: {density: 2650}
contacts:
  block-slope:
    kn: 1.0e6
    friction_deg: 30
slope:
  generate: {kind: incline, angle_deg: 10, length: 4, width: 2}
blocks:
  - name: b1
    shape:
      kind: sphere
      radius: 0.1
    material: rock
    release: {position: [0, 0, 1]}
"""
#  line numbers in BASE:  kn = 7, friction = 8, generate = 10, radius = 15, material = 16


def error_of(text, file="case.yaml", overrides=(), compile_too=True, **kw):
    with pytest.raises(ScenarioError) as info:
        s = dsl.loads(text, file=file, overrides=overrides, **kw)
        if compile_too:
            dsl.compile(s)
    return info.value


def test_base_is_valid():
    c = dsl.compile(dsl.loads(BASE, file="case.yaml"))
    assert c.model.body_count == 1


def test_unknown_key_with_did_you_mean():
    e = error_of(BASE.replace("    friction_deg: 30", "    frictoin_deg: 30"))
    assert (e.file, e.line, e.key) == ("case.yaml", 8, "contacts.block-slope.frictoin_deg")
    assert "did you mean 'friction_deg'?" in e.message
    assert str(e).startswith("case.yaml, line 8, key 'contacts.block-slope.frictoin_deg': ")
    assert "\n" not in str(e)


def test_unknown_top_level_key_and_block_key():
    e = error_of(BASE + "duraton: 3\n")
    assert (e.line, e.key) == (18, "duraton")
    e = error_of(BASE.replace("    material: rock", "    materal: rock"))
    assert (e.line, e.key) == (16, "blocks[0].materal") and "'material'" in e.message


def test_wrong_type_says_expected_and_got():
    e = error_of(BASE.replace("radius: 0.1", "radius: small"))
    assert (e.file, e.line, e.key) == ("case.yaml", 15, "blocks[0].shape.radius")
    assert "expected a number [m]" in e.message and "got string 'small'" in e.message
    e = error_of(BASE.replace("position: [0, 0, 1]", "position: [0, 1]"))
    assert (e.line, e.key) == (17, "blocks[0].release.position")
    assert "3 numbers" in e.message and "2 items" in e.message


def test_negative_stiffness_names_bound_and_unit():
    e = error_of(BASE.replace("kn: 1.0e6", "kn: -1.0e6"))
    assert (e.file, e.line, e.key) == ("case.yaml", 7, "contacts.block-slope.kn")
    assert "N/m" in e.message and "> 0" in e.message


@pytest.mark.parametrize("old,new,key,line,words", [
    ("density: 2650", "density: 0", "materials.rock.density", 4, "> 0"),
    ("friction_deg: 30", "friction_deg: 90", "contacts.block-slope.friction_deg", 8, "< 90"),
    ("friction_deg: 30", "friction_deg: -1", "contacts.block-slope.friction_deg", 8, ">= 0"),
    ("friction_deg: 30", "friction_deg: 30\n    damping: {restitution: 1.2}",
     "contacts.block-slope.damping.restitution", 9, "<= 1"),
    ("friction_deg: 30", "friction_deg: 30\n    damping: {restitution: 0}",
     "contacts.block-slope.damping.restitution", 9, "> 0"),
    ("radius: 0.1", "radius: 0", "blocks[0].shape.radius", 15, "> 0"),
    ("length: 4", "length: 0", "slope.generate.length", 10, "> 0"),
    ("duration: 1.0", "duration: -1", "duration", 2, "> 0"),
])
def test_impossible_values(old, new, key, line, words):
    e = error_of(BASE.replace(old, new))
    assert (e.key, e.line) == (key, line)
    assert words in e.message


def test_missing_required_key():
    e = error_of(BASE.replace("duration: 1.0\n", ""))
    assert e.key == "duration" and e.line == 1 and "missing required key" in e.message
    e = error_of(BASE.replace("      radius: 0.1\n", ""))
    assert e.key == "blocks[0].shape.radius" and e.line == 13  # the shape section's line


def test_missing_mesh_file_names_the_key_line(tmp_path):
    text = BASE.replace("  generate: {kind: incline, angle_deg: 10, length: 4, width: 2}",
                        "  mesh: meshes/nowhere.stl")
    path = tmp_path / "scn.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        dsl.compile(dsl.load(path))
    e = info.value
    assert (e.file, e.line, e.key) == (str(path), 10, "slope.mesh")
    assert "not found" in e.message and "nowhere.stl" in e.message


def test_unreadable_mesh_file(tmp_path):
    (tmp_path / "bad.stl").write_text("this is not a mesh")
    text = BASE.replace("  generate: {kind: incline, angle_deg: 10, length: 4, width: 2}",
                        "  mesh: bad.stl")
    e = error_of(text, base_dir=tmp_path)
    assert (e.line, e.key) == (10, "slope.mesh")


def test_cross_references():
    e = error_of(BASE.replace("material: rock", "material: rocks"))
    assert (e.line, e.key) == (16, "blocks[0].material") and "did you mean 'rock'?" in e.message
    e = error_of(BASE.replace("block-slope:", "block-slop:"))
    assert (e.line, e.key) == (6, "contacts.block-slop") and "unknown group 'slop'" in e.message
    e = error_of(BASE + "  - {name: b1, shape: {kind: sphere, radius: 0.1}, mass: 1,"
                        " release: {position: [1, 0, 1]}}\n")
    assert (e.line, e.key) == (18, "blocks[1].name") and "duplicate" in e.message
    e = error_of(BASE.replace("contacts:\n", "contacts:\n  slope-block: {kn: 1, friction_deg: 1}\n"))
    assert e.key == "contacts.block-slope" and "one law per pair" in e.message
    e = error_of(BASE.replace("    material: rock", "    material: rock\n    mass: 3"))
    assert (e.line, e.key) == (17, "blocks[0].mass") and "only one of" in e.message
    e = error_of(BASE.replace("    material: rock\n", ""))
    assert e.key == "blocks[0]" and "'material'" in e.message and "'mass'" in e.message


def test_one_of_alternatives_and_kinds():
    e = error_of(BASE.replace("duration: 1.0", "duration: 1.0\ntimestep: {safety: 0.1, dt: 1e-4}"))
    assert e.key == "timestep.dt" and e.line == 3
    e = error_of(BASE.replace("kind: sphere", "kind: sphear"))
    assert (e.line, e.key) == (14, "blocks[0].shape.kind") and "did you mean 'sphere'?" in e.message
    e = error_of(BASE.replace("kind: incline", "kind: highwal"))
    assert e.key == "slope.generate.kind" and "'highwall'" in e.message
    # a key valid for another kind is unknown for this one
    e = error_of(BASE.replace("      radius: 0.1", "      radius: 0.1\n      size: [1, 1, 1]"))
    assert e.key == "blocks[0].shape.size"
    e = error_of(BASE.replace("\nslope:\n", "\nslope:\n  transform: {scale: 2}\n"))
    assert e.key == "slope.transform" and "mesh" in e.message


def test_unknown_effect_and_effect_parameter():
    e = error_of(BASE + "effects: {air_drg: {cd: 0.8}}\n")
    assert (e.line, e.key) == (18, "effects.air_drg") and "did you mean 'air_drag'" in e.message
    e = error_of(BASE + "effects: {air_drag: {cdd: 0.8}}\n")
    assert e.key == "effects.air_drag.cdd" and "did you mean 'cd'" in e.message


def test_geometry_errors():
    e = error_of(BASE.replace("  generate: {kind: incline, angle_deg: 10, length: 4, width: 2}",
                              "  generate: {kind: highwall, height: 10, face_angle_deg: 70, width: 4,"
                              "\n             benches: [{at: 12, width: 2}]}"))
    assert e.key == "slope.generate.benches[0].at" and e.line == 11
    e = error_of(BASE.replace("  generate: {kind: incline, angle_deg: 10, length: 4, width: 2}",
                              "  facets:\n    vertices: [[0, 0, 0], [1, 0, 0], [0, 1, 0]]\n"
                              "    triangles: [[0, 1, 2], [0, 1, 5]]"))
    assert e.key == "slope.facets.triangles[1]" and e.line == 12
    e = error_of(BASE.replace("      kind: sphere\n      radius: 0.1",
                              "      kind: clump\n      spheres: [[0, 0, 0, 0.1], [0.1, 0, 0, 0]]"))
    assert e.key == "blocks[0].shape.spheres[1]" and e.line == 15
    e = error_of(BASE.replace("      kind: sphere\n      radius: 0.1",
                              "      kind: box\n      size: [0.4, 0.4, 0]"))
    assert e.key == "blocks[0].shape.size[2]"
    e = error_of(BASE.replace("      kind: sphere\n      radius: 0.1",
                              "      kind: box\n      size: [0.4, 0.4, 0.4]\n      sphere_radius: 0.3"))
    assert e.key == "blocks[0].shape.sphere_radius" and e.line == 16


def test_malformed_yaml_and_missing_file(tmp_path):
    e = error_of(BASE.replace("release: {position: [0, 0, 1]}", "release: {position: [0, 0, 1]"))
    assert e.file == "case.yaml" and e.line is not None and "malformed YAML" in e.message
    e = error_of("a: 1\n  b: 2\n")
    assert e.line == 2
    # a tab that breaks the indentation: its line and column
    e = error_of("scenario: x\nduration: 1\n\tmaterials: {}\n")
    assert e.line == 3 and e.message.startswith("malformed YAML at column 1:") and "tab" in e.message, e.message
    e = error_of("scenario: x\nduration: 1\nmaterials: {a: 1}}\n")
    assert e.line == 3 and e.message.startswith("malformed YAML at column 18:"), e.message
    e = error_of(BASE.replace("  rock: {density: 2650}", "  rock: {density: 2650}\n  rock: {density: 1}"))
    assert e.key == "materials.rock" and e.line == 5 and "duplicate" in e.message
    with pytest.raises(ScenarioError) as info:
        dsl.load(tmp_path / "absent.yaml")
    assert info.value.file == str(tmp_path / "absent.yaml") and "not found" in info.value.message


def test_override_errors_name_set():
    e = error_of(BASE, overrides=["contacts.block-slope.kn=-5"])
    assert (e.file, e.line, e.key) == ("--set", None, "contacts.block-slope.kn")
    assert str(e).startswith("--set, key 'contacts.block-slope.kn': ")
    e = error_of(BASE, overrides=["blocks.4.name=x"])
    assert e.file == "--set" and "out of range" in e.message
    e = error_of(BASE, overrides=["no_equals_sign"])
    assert e.file == "--set"
    e = error_of(BASE, overrides=["blocks.0.shape.radius.x=1"])
    assert e.file == "--set"
    # an error elsewhere still points at the file
    e = error_of(BASE.replace("radius: 0.1", "radius: -1"), overrides=["duration=2"])
    assert (e.file, e.line) == ("case.yaml", 15)


def test_a_section_that_set_made_is_sets_not_the_files():
    """A misspelt key on the way to a --set value makes a section the file does not have: its
    error is the command line's, not the line of the nearest section the file does have."""
    for path in ("blocks.0.relase.velocity", "blocks[0].relase.velocity"):
        e = error_of(BASE, overrides=[f"{path}=[2, 0, 0]"])
        assert (e.file, e.line, e.key) == ("--set", None, "blocks[0].relase"), str(e)
        assert "did you mean 'release'" in e.message
    # the file's own sections keep their lines when --set adds a key inside them
    e = error_of(BASE, overrides=["blocks.0.shape.radus=0.2"])
    assert (e.file, e.key) == ("--set", "blocks[0].shape.radus")
    e = error_of(BASE.replace("radius: 0.1", "radius: -1"), overrides=["blocks.0.release.velocity=[1, 0, 0]"])
    assert (e.file, e.line) == ("case.yaml", 15)


def test_set_of_one_exclusive_key_beside_the_files_other_says_how_to_replace_it():
    """timestep.safety in the file and --set timestep.dt: the section has both, and the error
    says that a --set of the whole section replaces it."""
    text = BASE + "timestep: {safety: 0.2}\n"
    e = error_of(text, overrides=["timestep.dt=-1e-4"])
    assert (e.file, e.key) == ("--set", "timestep.dt")
    assert "not both 'safety' and 'dt'" in e.message and "--set 'timestep={dt: ...}'" in e.message
    # both in the file: no hint about --set
    e = error_of(BASE + "timestep: {safety: 0.2, dt: 1.0e-4}\n")
    assert e.file == "case.yaml" and "--set" not in e.message
    # the section replaced from the command line: its own value is checked
    e = error_of(text, overrides=["timestep={dt: -1e-4}"])
    assert (e.file, e.key) == ("--set", "timestep.dt") and "minimum" in e.message


def test_error_pickles():
    import pickle
    e = ScenarioError("bad", file="f.yaml", line=3, key="a.b")
    e2 = pickle.loads(pickle.dumps(e))
    assert (e2.file, e2.line, e2.key, e2.message) == ("f.yaml", 3, "a.b", "bad")
    assert str(e2) == "f.yaml, line 3, key 'a.b': bad"
