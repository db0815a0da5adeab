"""JSON Schema and the Markdown reference, both generated from dsl/schema.py (no Taichi)."""

import json
from pathlib import Path

import pytest
import yaml

import dsl
from dsl.schema import SCENARIO, iter_key_paths
from dsl.schemadoc import REFERENCE_PATH

ROOT = Path(__file__).resolve().parent.parent


def _property_names(schema, out=None):
    out = set() if out is None else out
    if isinstance(schema, dict):
        for k, v in schema.get("properties", {}).items():
            out.add(k)
            _property_names(v, out)
        for k, v in schema.items():
            if k != "properties":
                _property_names(v, out)
    elif isinstance(schema, list):
        for v in schema:
            _property_names(v, out)
    return out


def test_json_schema_is_json_and_lists_every_key():
    schema = dsl.json_schema()
    text = json.dumps(schema)
    assert json.loads(text) == schema
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    names = _property_names(schema)
    for path in iter_key_paths(SCENARIO):
        assert path.split(".")[-1].removesuffix("[]") in names, path


def test_json_schema_validates_shipped_scenarios_and_rejects_bad_ones():
    jsonschema = pytest.importorskip("jsonschema")
    schema = dsl.json_schema()
    validator = jsonschema.Draft202012Validator(schema)
    validator.check_schema(schema)
    for path in sorted((ROOT / "scenarios").rglob("*.yaml")):
        data = yaml.load(path.read_text(), Loader=dsl.yamlsource.ScenarioLoader)
        errors = list(validator.iter_errors(data))
        assert not errors, (path, errors[0].message)
    data = yaml.load((ROOT / "scenarios/verification/normal_impact.yaml").read_text(),
                     Loader=dsl.yamlsource.ScenarioLoader)
    data["timestep"] = {"safety": 0.2, "dt": 1e-4}
    assert list(validator.iter_errors(data))
    data["timestep"] = {}
    assert not list(validator.iter_errors(data))
    data["blocks"][0]["shape"] = {"kind": "sphere", "size": [1, 1, 1]}
    assert list(validator.iter_errors(data))


def test_committed_reference_is_up_to_date():
    assert REFERENCE_PATH == ROOT / "docs" / "scenario-reference.md"
    assert REFERENCE_PATH.read_text(encoding="utf-8") == dsl.reference_markdown(), \
        "docs/scenario-reference.md is stale: run python -m dsl"


def test_reference_mentions_every_key():
    text = dsl.reference_markdown()
    for path in iter_key_paths(SCENARIO):
        assert f"`{path}`" in text, path
    assert "kg/m^3" in text and "N/m" in text


def test_every_key_has_a_doc_and_numbers_have_units():
    from dsl.schema import ListOf, MapOf, Section, Tagged, Value

    def walk(node, path):
        if isinstance(node, Value):
            assert node.doc, path
            if node.kind == "number":
                assert node.unit, path
        elif isinstance(node, Section):
            for k, v in node.keys.items():
                walk(v, f"{path}.{k}")
        elif isinstance(node, Tagged):
            for name, v in node.variants.items():
                walk(v, f"{path}{{{name}}}")
        elif isinstance(node, (MapOf, ListOf)):
            walk(node.item, path + "[]")

    walk(SCENARIO, "")


def test_reference_example_compiles():
    text = dsl.reference_markdown()
    example = text.split("```yaml\n", 1)[1].split("```", 1)[0]
    compiled = dsl.compile(dsl.loads(example, file="reference-example"))
    assert compiled.model.facet_count > 0 and compiled.model.body_count == 1
