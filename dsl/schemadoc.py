"""JSON Schema and Markdown reference generated from :data:`dsl.schema.SCENARIO`.

``python -m dsl`` rewrites docs/scenario-reference.md; ``--check`` only compares; ``--json``
prints the JSON Schema.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from .schema import MISSING, SCENARIO, ListOf, MapOf, Node, Section, Tagged, Value
from .validate import describe_expected

REFERENCE_PATH = Path(__file__).resolve().parent.parent / "docs" / "scenario-reference.md"


# --- JSON Schema (draft 2020-12) -------------------------------------------------------------

def _describe(doc: str, unit: str | None) -> str:
    return f"{doc} [{unit}]" if unit else doc


def _json_value(v: Value) -> dict:
    scalar: dict[str, Any] = {"type": v.kind}
    for name in ("minimum", "exclusive_minimum", "maximum", "exclusive_maximum"):
        bound = getattr(v, name)
        if bound is not None:
            scalar[{"exclusive_minimum": "exclusiveMinimum",
                    "exclusive_maximum": "exclusiveMaximum"}.get(name, name)] = bound
    if v.choices:
        scalar["enum"] = list(v.choices)
    if v.pattern:
        scalar["pattern"] = v.pattern
    out = scalar
    for n in reversed(v.shape or ()):
        out = {"type": "array", "items": out, "minItems": n if n is not None else 1}
        if n is not None:
            out["maxItems"] = n
    out = dict(out)
    out["description"] = _describe(v.doc, v.unit)
    if v.default is not MISSING:
        out["default"] = v.default
    return out


def _json_section(s: Section, extra: dict | None = None) -> dict:
    props = {k: _json(child) for k, child in s.keys.items()}
    if extra:
        props = {**extra, **props}
    out: dict[str, Any] = {"type": "object", "description": s.doc, "properties": props,
                           "additionalProperties": False}
    required = [k for k, c in s.keys.items()
                if getattr(c, "required", False) and not isinstance(c, MapOf)]
    if extra:
        required = list(extra) + required
    if required:
        out["required"] = required
    constraints = []
    for gi, group in enumerate(s.one_of):
        alternatives = [{"required": [k]} for k in group]
        if gi in s.one_of_default or gi in s.one_of_optional:
            alternatives.append({"not": {"anyOf": [{"required": [k]} for k in group]}})
        constraints.append({"oneOf": alternatives})
    if constraints:
        out["allOf"] = constraints
    if s.requires:
        out["dependentSchemas"] = {
            k: {"anyOf": [{"required": [n]} for n in ((v,) if isinstance(v, str) else v)]}
            for k, v in s.requires.items()}
    return out


def _json(node: Node) -> dict:
    if isinstance(node, Value):
        return _json_value(node)
    if isinstance(node, Section):
        return _json_section(node)
    if isinstance(node, Tagged):
        variants = []
        for name, variant in node.variants.items():
            tag = {node.tag: {"const": name, "description": f"{node.tag} = {name}"}}
            variants.append(_json_section(variant, extra=tag))
        if node.default is not None:  # the default variant also matches without its tag
            default = variants[list(node.variants).index(node.default)]
            default["required"] = [r for r in default["required"] if r != node.tag]
            return {"type": "object", "description": node.doc, "oneOf": variants}
        return {"type": "object", "description": node.doc, "required": [node.tag],
                "oneOf": variants}
    if isinstance(node, MapOf):
        out = {"type": "object", "description": node.doc, "additionalProperties": _json(node.item)}
        if node.name_pattern:
            out["propertyNames"] = {"pattern": node.name_pattern}
        return out
    if isinstance(node, ListOf):
        out = {"type": "array", "description": node.doc, "items": _json(node.item)}
        if node.min_items:
            out["minItems"] = node.min_items
        return out
    raise TypeError(node)


def json_schema() -> dict:
    """The scenario language as a JSON Schema (draft 2020-12) dict."""
    out = {"$schema": "https://json-schema.org/draft/2020-12/schema",
           "$id": "https://tdem.invalid/scenario.schema.json",
           "title": "tdem scenario"}
    out.update(_json(SCENARIO))
    return out


# --- Markdown reference ----------------------------------------------------------------------

def _fmt(x: Any) -> str:
    if isinstance(x, float):
        return f"{x:g}"
    if isinstance(x, list):
        return "[" + ", ".join(_fmt(i) for i in x) + "]"
    if isinstance(x, bool):
        return "true" if x else "false"
    return str(x)


def _constraints(v: Value) -> str:
    parts = []
    if v.minimum is not None:
        parts.append(f"≥ {_fmt(v.minimum)}")
    if v.exclusive_minimum is not None:
        parts.append(f"> {_fmt(v.exclusive_minimum)}")
    if v.maximum is not None:
        parts.append(f"≤ {_fmt(v.maximum)}")
    if v.exclusive_maximum is not None:
        parts.append(f"< {_fmt(v.exclusive_maximum)}")
    if v.choices:
        parts.append("one of " + ", ".join(f"`{c}`" for c in v.choices))
    if v.pattern:
        parts.append(f"matches `{v.pattern}`")
    return ", ".join(parts)


def _type_text(node: Node) -> str:
    if isinstance(node, Value):
        return describe_expected(Value(node.kind, "", shape=node.shape))
    if isinstance(node, Section):
        return "section"
    if isinstance(node, Tagged):
        return f"section selected by `{node.tag}`"
    if isinstance(node, MapOf):
        return f"map of {node.name_doc} → section"
    return "list of sections"


def _default_text(node: Node, key: str, section: Section | None) -> str:
    if section is not None:
        for gi, group in enumerate(section.one_of):
            if key in group:
                text = "one of " + " / ".join(f"`{k}`" for k in group)
                if section.one_of_default.get(gi) == key and isinstance(node, Value):
                    return f"{text}; default {_fmt(node.default)}"
                if gi in section.one_of_default:
                    return f"{text}; default `{section.one_of_default[gi]}`"
                if gi in section.one_of_optional:
                    return f"{text} (optional)"
                return f"{text} (required)"
    if getattr(node, "required", False):
        return "**required**"
    if isinstance(node, Value):
        return _fmt(node.default) if node.default is not MISSING else "optional"
    if isinstance(node, Section):
        return "defaults below" if node.fill_default else "optional"
    if isinstance(node, Tagged):
        return "optional"
    return "{}" if isinstance(node, MapOf) else "[]"


def _md_table(section: Section, prefix: str, tag: tuple[str, str, bool] | None = None) -> list[str]:
    rows = ["| key | type | unit | default | constraints | description |",
            "|---|---|---|---|---|---|"]
    if tag is not None:
        rows.append(f"| `{prefix}.{tag[0]}` | string | | {_fmt(tag[1]) if tag[2] else '**required**'} | "
                    f"`{tag[1]}` | selects this variant |")
    for key, child in section.keys.items():
        path = f"{prefix}.{key}" if prefix else key
        unit = child.unit if isinstance(child, Value) and child.unit else ""
        cons = _constraints(child) if isinstance(child, Value) else ""
        doc = child.doc.replace("|", "\\|")
        rows.append(f"| `{path}` | {_type_text(child)} | {unit} | "
                    f"{_default_text(child, key, section)} | {cons} | {doc} |")
    extra = []
    if section.requires:
        extra.append("Only together: " + "; ".join(
            f"`{k}` needs " + " or ".join(f"`{n}`" for n in ((v,) if isinstance(v, str) else v))
            for k, v in section.requires.items()) + ".")
    if section.closed_message:
        extra.append(f"No keys are accepted: {section.closed_message}.")
    return rows + ([""] + extra if extra else [])


def _md(node: Node, prefix: str, out: list[str], level: int) -> None:
    h = "#" * min(level, 6)
    if isinstance(node, Section):
        out += [f"{h} `{prefix or '(top level)'}`", "", node.doc, ""]
        out += _md_table(node, prefix) + [""]
        for key, child in node.keys.items():
            if not isinstance(child, Value):
                _md(child, f"{prefix}.{key}" if prefix else key, out, level + 1)
    elif isinstance(node, Tagged):
        default = f" (default `{node.default}`)" if node.default is not None else ""
        out += [f"{h} `{prefix}`", "", node.doc, "",
                f"`{node.tag}` selects the variant{default}: "
                + ", ".join(f"`{k}`" for k in node.variants) + ".", ""]
        for name, variant in node.variants.items():
            out += [f"{h}# `{prefix}` with `{node.tag}: {name}`", "", variant.doc, ""]
            out += _md_table(variant, prefix, tag=(node.tag, name, name == node.default)) + [""]
            for key, child in variant.keys.items():
                if not isinstance(child, Value):
                    _md(child, f"{prefix}.{key}", out, level + 2)
    elif isinstance(node, MapOf):
        name = f"{prefix}.<{node.name_doc}>"
        note = f" Names: {node.name_pattern_doc}." if node.name_pattern_doc else ""
        out += [f"{h} `{prefix}`", "", node.doc + note, ""]
        _md(node.item, name, out, level + 1)
    elif isinstance(node, ListOf):
        out += [f"{h} `{prefix}`", "", node.doc, ""]
        _md(node.item, f"{prefix}[]", out, level + 1)


_INTRO = """# Scenario reference

Generated from `dsl/schema.py` by `python -m dsl`; do not edit by hand.

A scenario is a YAML file. All quantities are SI (m, kg, s, N, rad/s) except angles, which are in
degrees where the key ends in `_deg`. Numbers may be written `1e8`, `1.0e8` or `1.0e+8`.
Any value can be overridden from the command line with `--set path.to.key=value`
(list items by index: `--set blocks.0.release.position=[1,2,3]`; the value is YAML;
`null` removes the key, so `--set drapery=null` runs the scenario without its drapery).

Key paths: `a.b` is key `b` inside section `a`; `a[]` is every item of list `a`;
`a.<name>` is every entry of map `a`. "one of `x` / `y`" means exactly one of the keys may be given.

Example:

```yaml
scenario: highwall-rockfall
duration: 8.0
timestep: {safety: 0.2}
materials:
  rock: {density: 2650}
contacts:
  block-slope: {kn: 1.0e8, kt_over_kn: 0.3, friction_deg: 30, damping: {restitution: 0.4}}
slope:
  generate: {kind: highwall, height: 24, face_angle_deg: 72, width: 20, benches: [{at: 12, width: 3}]}
blocks:
  - name: b1
    shape: {kind: sphere, radius: 0.3}
    material: rock
    release: {position: [-1.0, 0, 24.4], velocity: [1.0, 0, 0]}
output: {every: 0.01}
```
"""


def _limits_text() -> str:
    """The magnitudes every number is held to (dsl/limits.py), as a paragraph."""
    from .limits import (DEFAULT_LARGEST_MAGNITUDE, DEFAULT_SMALLEST_POSITIVE, LARGEST_MAGNITUDE,
                         SMALLEST_POSITIVE)
    from .yamlsource import MAX_ALIAS_VALUES, MAX_DEPTH, MAX_DOCUMENT_BYTES, MAX_VALUES

    largest = ", ".join(f"{v:g} {u}" if u != "-" else f"{v:g} (dimensionless)"
                        for u, v in LARGEST_MAGNITUDE.items())
    smallest = ", ".join(f"{v:g} {u}" for u, v in SMALLEST_POSITIVE.items())
    return ("Beyond the bounds listed per key, no number may exceed the largest magnitude of its "
            f"unit ({largest}; {DEFAULT_LARGEST_MAGNITUDE:g} for other units), and a number that "
            f"must be above zero may not be below {smallest} for lengths or "
            f"{DEFAULT_SMALLEST_POSITIVE:g} in other units: what a run derives from such values "
            "(masses, time steps) overflows or underflows. A scenario file may be at most "
            f"{MAX_DOCUMENT_BYTES / 1e6:g} MB and hold at most {MAX_VALUES} values, nested at most "
            f"{MAX_DEPTH} deep; aliases (`*name`) may repeat at most {MAX_ALIAS_VALUES} values; tags "
            "(`!!python/...`, `!!set`, `!custom`) are refused.\n")


def reference_markdown() -> str:
    """The Markdown reference of every scenario key (the text of docs/scenario-reference.md)."""
    out = [_INTRO, _limits_text()]
    _md(SCENARIO, "", out, 2)
    text = "\n".join(out).rstrip() + "\n"
    return text


def write_reference(path: Path | str = REFERENCE_PATH) -> Path:
    """Write :func:`reference_markdown` to ``path`` (default docs/scenario-reference.md)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(reference_markdown(), encoding="utf-8")
    return path


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if "--json" in argv:
        print(json.dumps(json_schema(), indent=2))
        return 0
    if "--check" in argv:
        same = REFERENCE_PATH.is_file() and REFERENCE_PATH.read_text(encoding="utf-8") == \
            reference_markdown()
        print("up to date" if same else f"{REFERENCE_PATH} is stale: run python -m dsl")
        return 0 if same else 1
    print(write_reference())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
