"""Bad input refused by the scenario language itself (no Taichi): YAML that is not plain YAML,
documents too large or that expand without bound, and numbers no run can use. Each is a
ScenarioError naming the file, line and key, raised quickly."""

import tracemalloc

import pytest

import dsl
from dsl import ScenarioError
from dsl.limits import LARGEST_MAGNITUDE, smallest_positive
from dsl.sweep import loads_sweep
from dsl.yamlsource import MAX_ALIAS_VALUES, MAX_DEPTH, MAX_DOCUMENT_BYTES, load_yaml_file, parse_yaml

BASE = """\
scenario: bad-input
duration: 1.0
materials:
  rock: {density: 2650}
contacts:
  ball-floor: {kn: 1.0e6, friction_deg: 30}
slope:
  group: floor
  generate: {kind: incline, angle_deg: 0, length: 2.0, width: 2.0, facet_size: 2.0}
blocks:
  - name: ball
    shape: {kind: sphere, radius: 0.1}
    material: rock
    group: ball
    release: {position: [0.3, 0.3, 0.5], velocity: [0, 0, 0]}
"""
# lines: duration 2, density 4, kn 6, generate 9, radius 12, release 15


def error_of(text=BASE, overrides=(), compile_too=True) -> ScenarioError:
    with pytest.raises(ScenarioError) as info:
        s = dsl.loads(text, file="case.yaml", overrides=overrides)
        if compile_too:
            dsl.compile(s)
    return info.value


def test_base_scenario_is_valid():
    assert dsl.compile(dsl.loads(BASE, file="case.yaml")).model.body_count == 1


BILLION_LAUGHS = "\n".join(
    ['lol: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    + [f"l{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 9) + "]" for k in range(1, 9)]) + "\n"


def test_billion_laughs_is_refused_with_bounded_memory():
    assert len(BILLION_LAUGHS) < 600  # the 0.5 kB bomb: 9^9 = 387 million strings expanded
    tracemalloc.start()
    with pytest.raises(ScenarioError) as info:
        parse_yaml(BASE + BILLION_LAUGHS, "bomb.yaml")
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    e = info.value
    assert e.file == "bomb.yaml" and e.line is not None and e.key.startswith("l")
    assert f"repeat more than {MAX_ALIAS_VALUES} values" in e.message
    # the work is bounded by the values built, not by a clock (without the bound it never ends)
    assert peak < 50e6, f"{peak / 1e6:.0f} MB to refuse a 0.5 kB file"


def test_a_few_aliases_and_merge_keys_still_work():
    text = BASE.replace("contacts:\n  ball-floor: {kn: 1.0e6, friction_deg: 30}",
                        "law: &law {kn: 1.0e6, friction_deg: 30}\ncontacts:\n  ball-floor: {<<: *law}")
    data, _ = parse_yaml(text)
    assert data["contacts"]["ball-floor"] == {"kn": 1.0e6, "friction_deg": 30}


def test_a_document_over_the_size_limit_is_refused_before_parsing(tmp_path, monkeypatch):
    line = "  - {name: g%d, plane: {point: [0, 0, 1.0], normal: [0, 0, -1]}}\n"
    big = tmp_path / "gauges.yaml"
    with open(big, "w") as fh:
        fh.write(BASE + "gauges:\n")
        k = 0
        while fh.tell() <= MAX_DOCUMENT_BYTES:
            fh.write("".join(line % (k + i) for i in range(1000)))
            k += 1000
    text = big.read_text()
    import dsl.yamlsource as ys

    def never(*args, **kwargs):
        raise AssertionError("the file was read or parsed")

    with monkeypatch.context() as m:  # a stat, not a read or a parse
        m.setattr(ys, "parse_yaml", never)
        m.setattr(type(big), "read_text", never)
        with pytest.raises(ScenarioError) as info:
            load_yaml_file(big)
    assert info.value.file == str(big) and "MB" in info.value.message and "mesh" in info.value.message
    with monkeypatch.context() as m:  # the same text given as a string: refused before YAML parses it
        m.setattr(ys, "ScenarioLoader", never)
        with pytest.raises(ScenarioError):
            parse_yaml(text, "big.yaml")


@pytest.mark.parametrize("value, what", [
    ("!!python/object/apply:os.system ['true']", "a list"),
    ("!!python/tuple [0.3, 0.3, 0.5]", "a list"),
    ("!!python/object:dsl.Scenario {x: 1}", "a mapping"),
    ("!!python/name:os.system", "a scalar value"),
    ("!!binary aGVsbG8=", "a scalar value"),
    ("!!set {a, b}", "a mapping"),
    ("!!omap [{a: 1}]", "a list"),
    ("!custom 3", "a scalar value"),
])
def test_every_tag_that_is_not_plain_yaml_is_refused(value, what):
    text = BASE.replace("position: [0.3, 0.3, 0.5]", f"position: {value}")
    e = error_of(text, compile_too=False)
    assert (e.file, e.line, e.key) == ("case.yaml", 15, "blocks[0].release.position")
    assert "is not allowed" in e.message and f"on {what}" in e.message


def test_a_tag_in_a_set_value_or_on_a_key_is_refused():
    e = error_of(overrides=["blocks.0.release.position=!!python/tuple [0.3, 0.3, 0.5]"],
                 compile_too=False)
    assert e.file == "--set" and e.key == "blocks[0].release.position" and "not allowed" in e.message
    e = error_of(BASE + "? !!python/tuple [1, 2]\n: 3\n", compile_too=False)
    assert e.line == 16 and "not allowed" in e.message


def test_plain_tags_and_dates_are_plain_values():
    data, _ = parse_yaml("a: !!str 12\nb: !!float 1\nc: 2024-05-01\nd: !!int '3'\n")
    assert data == {"a": "12", "b": 1.0, "c": "2024-05-01", "d": 3}


def test_deep_nesting_is_refused_not_a_crash():
    for text in ("a: " + "[" * 50000 + "]" * 50000, "a: " + "[" * (MAX_DEPTH + 5) + "]" * (MAX_DEPTH + 5),
                 "a: " + "{a: " * 3000 + "1" + "}" * 3000):
        with pytest.raises(ScenarioError) as info:
            parse_yaml(text, "deep.yaml")
        assert info.value.file == "deep.yaml" and f"more than {MAX_DEPTH} levels" in info.value.message


def test_an_integer_too_long_to_read_is_located():
    e = error_of(BASE.replace("seed", "x") + "seed: " + "9" * 5000 + "\n", compile_too=False)
    assert e.line == 16 and e.key == "seed" and "cannot read the value" in e.message


@pytest.mark.parametrize("override, key, line", [
    ("contacts.ball-floor.kn=1e308", "contacts.ball-floor.kn", None),
    ("materials.rock.density=1e308", "materials.rock.density", None),
    ("duration=1e308", "duration", None),
    ("blocks.0.release.position=[0.3, 0.3, 1e308]", "blocks[0].release.position[2]", None),
    ("blocks.0.release.velocity=[-1e308, 0, 0]", "blocks[0].release.velocity[0]", None),
    ("blocks.0.shape.radius=1e308", "blocks[0].shape.radius", None),
    ("seed=1e300", "seed", None),
])
def test_absurd_magnitudes_are_refused_with_the_key(override, key, line):
    e = error_of(overrides=[override], compile_too=False)
    assert e.file == "--set" and e.key == key and "largest magnitude" in e.message


def test_absurd_magnitudes_in_the_file_name_the_line():
    e = error_of(BASE.replace("kn: 1.0e6", "kn: 1.0e+300"), compile_too=False)
    assert (e.line, e.key) == (6, "contacts.ball-floor.kn")
    assert f"({LARGEST_MAGNITUDE['N/m']:g} N/m)" in e.message


@pytest.mark.parametrize("override, key", [
    ("blocks.0.shape.radius=1e-300", "blocks[0].shape.radius"),
    ("materials.rock.density=1e-300", "materials.rock.density"),
    ("contacts.ball-floor.kn=1e-300", "contacts.ball-floor.kn"),
])
def test_positive_values_that_underflow_are_refused(override, key):
    e = error_of(overrides=[override], compile_too=False)
    assert e.key == key and "smallest positive value" in e.message


def test_the_largest_accepted_values_are_accepted():
    s = dsl.loads(BASE, file="case.yaml", overrides=[
        f"materials.rock.density={LARGEST_MAGNITUDE['kg/m^3']}",
        f"contacts.ball-floor.kn={LARGEST_MAGNITUDE['N/m']}",
        f"blocks.0.shape.radius={smallest_positive('m') * 1000}",
        "blocks.0.release.position=[0.3, 0.3, 0.5]"])
    assert s.tree["contacts"]["ball-floor"]["kn"] == LARGEST_MAGNITUDE["N/m"]


def test_a_generated_slope_of_too_many_facets_is_refused_before_it_is_made(monkeypatch):
    from dsl.geometry import slopes

    def never(*args, **kwargs):
        raise AssertionError("the slope's arrays were being made")

    monkeypatch.setattr(slopes, "_subdivide_profile", never)  # the first array after the count
    e = error_of(overrides=["slope.generate.facet_size=1e-5"])
    assert e.key == "slope.generate.facet_size" and "facets" in e.message
    e = error_of(overrides=["slope.generate.length=1e7"])
    assert e.key == "slope.generate.facet_size" and e.line == 9


def test_a_drapery_of_too_many_nodes_is_refused_before_it_is_made():
    from pathlib import Path
    path = Path(__file__).parent.parent / "scenarios" / "verification" / "drapery_small.yaml"
    with pytest.raises(ScenarioError) as info:
        dsl.compile(dsl.load(path, overrides=["drapery.opening=1e-4"]))
    assert info.value.key == "drapery.opening" and "nodes" in info.value.message


def test_sweep_files_follow_the_same_yaml_rules(tmp_path):
    (tmp_path / "base.yaml").write_text(BASE)
    with pytest.raises(ScenarioError) as info:
        loads_sweep("sweep: s\nscenario: base.yaml\nvary: !!python/tuple []\n", "s.yaml",
                    base_dir=tmp_path)
    assert info.value.line == 3 and "not allowed" in info.value.message
    with pytest.raises(ScenarioError) as info:
        loads_sweep("sweep: s\nscenario: base.yaml\n" + BILLION_LAUGHS, "s.yaml", base_dir=tmp_path)
    assert "aliases" in info.value.message
