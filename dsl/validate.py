"""Validation of a loaded YAML tree against :data:`dsl.schema.SCENARIO`.

Produces a normalised tree (floats for numbers, defaults filled) or raises a
:class:`~dsl.errors.ScenarioError` naming the file, line and key of the first problem.
"""

from __future__ import annotations

import copy
import math
import re
from typing import Any

from .errors import did_you_mean, format_key
from .limits import largest_magnitude, smallest_positive
from .overrides import OVERRIDE_FILE
from .schema import MISSING, SCENARIO, ListOf, MapOf, Node, Section, Tagged, Value
from .yamlsource import SourceMap


def validate(data: Any, source: SourceMap, schema: Node = SCENARIO) -> Any:
    """Validate ``data`` (the loaded tree) and return it normalised with defaults filled."""
    return _node(schema, data, (), source)


# --- descriptions used in messages -----------------------------------------------------------

def _unit(v: Value) -> str:
    return f" [{v.unit}]" if v.unit and v.unit != "-" else ""


def describe_expected(v: Value) -> str:
    """Human description of what a Value accepts, e.g. 'a list of 3 numbers [m]'."""
    base = {"number": "number", "integer": "integer", "string": "string",
            "boolean": "boolean (true/false)"}[v.kind]
    if v.shape is None:
        text = f"a {base}" if v.kind != "integer" else "an integer"
        if v.choices:
            text = "one of " + ", ".join(f"'{c}'" for c in v.choices)
        return text + _unit(v)
    plural = {"number": "numbers", "integer": "integers", "string": "strings",
              "boolean": "booleans"}[v.kind]

    def level(shape: tuple) -> str:
        n = shape[0]
        count = f"{n} " if n is not None else ""
        if len(shape) == 1:
            return f"a list of {count}{plural}"
        inner = level(shape[1:])
        return f"a list of {count}rows, each {inner}"

    return level(v.shape) + _unit(v)


def describe_got(x: Any) -> str:
    if x is None:
        return "nothing (null)"
    if isinstance(x, bool):
        return f"boolean {str(x).lower()}"
    if isinstance(x, int):
        return f"integer {x}"
    if isinstance(x, float):
        return f"number {x!r}"
    if isinstance(x, str):
        return f"string '{x}'"
    if isinstance(x, list):
        return f"a list of {len(x)} item{'s' if len(x) != 1 else ''}"
    if isinstance(x, dict):
        return "a mapping"
    return type(x).__name__


# --- nodes -----------------------------------------------------------------------------------

def _node(node: Node, data: Any, path: tuple, source: SourceMap) -> Any:
    if isinstance(node, Value):
        return _value(node, data, path, source)
    if isinstance(node, Section):
        return _section(node, data, path, source)
    if isinstance(node, Tagged):
        return _tagged(node, data, path, source)
    if isinstance(node, MapOf):
        return _map(node, data, path, source)
    if isinstance(node, ListOf):
        return _list(node, data, path, source)
    raise TypeError(f"unknown schema node {node!r}")


def _mapping(data: Any, path: tuple, source: SourceMap, what: str) -> dict:
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise source.error(path, f"expected a mapping ({what}), got {describe_got(data)}")
    return data


def _absent(child: Node, path: tuple, key: str, source: SourceMap) -> Any:
    """Value to use for a key that is not written, or MISSING to leave it out."""
    if isinstance(child, Value):
        if child.required:
            raise source.error(path + (key,), f"missing required key '{key}' ({child.doc.rstrip('.')}"
                               f"{_unit(child)})")
        return MISSING if child.default is MISSING else copy.deepcopy(child.default)
    if isinstance(child, (Section, Tagged)):
        if child.required:
            raise source.error(path + (key,), f"missing required section '{key}' "
                               f"({child.doc.rstrip('.')})")
        if isinstance(child, Section) and child.fill_default:
            return _section(child, {}, path + (key,), source)
        return MISSING
    if isinstance(child, ListOf):
        if child.required or child.min_items:
            raise source.error(path + (key,), f"missing required list '{key}'")
        return []
    if isinstance(child, MapOf):
        return {}
    raise TypeError(child)


def _section(node: Section, data: Any, path: tuple, source: SourceMap,
             extra_keys: tuple = ()) -> dict:
    data = _mapping(data, path, source, node.doc.split(".")[0].lower())
    for key in data:
        if key in extra_keys:
            continue
        if key not in node.keys:
            if node.closed_message:
                raise source.error(path + (key,), f"'{key}' is not available: {node.closed_message}")
            raise source.error(path + (key,), f"unknown key '{key}'"
                               f"{did_you_mean(key, list(node.keys) + list(extra_keys))}; valid keys: "
                               + ", ".join(list(extra_keys) + list(node.keys)))
    for key, needed in node.requires.items():
        options = (needed,) if isinstance(needed, str) else tuple(needed)
        if key in data and not any(n in data for n in options):
            raise source.error(path + (key,), f"'{key}' is only valid together with "
                               + " or ".join(f"'{n}'" for n in options))
    out: dict = {}
    in_groups: set[str] = set()
    chosen: set[str] = set()
    for gi, group in enumerate(node.one_of):
        in_groups.update(group)
        present = [k for k in group if k in data]
        if len(present) > 1:
            raise source.error(path + (present[1],), "give only one of "
                               + " or ".join(f"'{k}'" for k in group)
                               + f", not both '{present[0]}' and '{present[1]}'"
                               + _set_beside_file(source, path, present))
        if present:
            chosen.add(present[0])
        elif gi in node.one_of_default:
            chosen.add(node.one_of_default[gi])
        elif gi not in node.one_of_optional:
            raise source.error(path, "one of " + ", ".join(f"'{k}'" for k in group)
                               + " is required")
    for key, child in node.keys.items():
        if key in data:
            out[key] = _node(child, data[key], path + (key,), source)
        elif key in in_groups:
            if key in chosen and isinstance(child, Value) and child.default is not MISSING:
                out[key] = copy.deepcopy(child.default)
        else:
            value = _absent(child, path, key, source)
            if value is not MISSING:
                out[key] = value
    return out


def _set_beside_file(source: SourceMap, path: tuple, present: list[str]) -> str:
    """The hint for two exclusive keys of which --set gave one and the file the other: a --set of
    one key adds it beside the file's keys, a --set of the section replaces them."""
    given = [source.where(path + (k,))[0] == OVERRIDE_FILE for k in present[:2]]
    if given[0] == given[1]:
        return ""
    mine, theirs = (present[1], present[0]) if given[1] else (present[0], present[1])
    section = format_key(path)
    return (f"; --set {section}.{mine}=... adds '{mine}' beside the file's '{theirs}': to replace it, set the "
            f"whole section, --set '{section}={{{mine}: ...}}'")


def _tagged(node: Tagged, data: Any, path: tuple, source: SourceMap) -> dict:
    data = _mapping(data, path, source, node.doc.split(".")[0].lower())
    kinds = list(node.variants)
    if node.tag not in data and node.default is None:
        raise source.error(path + (node.tag,), f"missing required key '{node.tag}' (one of "
                           + ", ".join(f"'{k}'" for k in kinds) + ")")
    tag = data.get(node.tag, node.default)
    if not isinstance(tag, str) or tag not in node.variants:
        hint = did_you_mean(tag, kinds) if isinstance(tag, str) else ""
        got = f"'{tag}'" if isinstance(tag, str) else describe_got(tag)
        raise source.error(path + (node.tag,), f"unknown {node.tag} {got}{hint}; "
                           "expected one of " + ", ".join(f"'{k}'" for k in kinds))
    out = {node.tag: tag}
    out.update(_section(node.variants[tag], data, path, source, extra_keys=(node.tag,)))
    return out


def _map(node: MapOf, data: Any, path: tuple, source: SourceMap) -> dict:
    data = _mapping(data, path, source, node.doc.split(".")[0].lower())
    out = {}
    for name, item in data.items():
        if node.name_pattern and not re.match(node.name_pattern, name):
            raise source.error(path + (name,), f"invalid {node.name_doc} '{name}': expected "
                               f"{node.name_pattern_doc}")
        out[name] = _node(node.item, item, path + (name,), source)
    return out


def _list(node: ListOf, data: Any, path: tuple, source: SourceMap) -> list:
    if data is None:
        data = []
    if not isinstance(data, list):
        raise source.error(path, f"expected a list, got {describe_got(data)}")
    if len(data) < node.min_items:
        raise source.error(path, f"expected at least {node.min_items} item(s), got {len(data)}")
    return [_node(node.item, item, path + (i,), source) for i, item in enumerate(data)]


def _value(v: Value, data: Any, path: tuple, source: SourceMap) -> Any:
    if v.shape is None:
        return _scalar(v, data, path, source, path)
    return _array(v, v.shape, data, path, source, path)


def _array(v: Value, shape: tuple, data: Any, path: tuple, source: SourceMap, top: tuple) -> list:
    n = shape[0]
    if not isinstance(data, list) or (n is not None and len(data) != n) or (n is None and not data):
        raise source.error(top if not isinstance(data, list) else path,
                           f"expected {describe_expected(v)}, got {describe_got(data)}")
    if len(shape) == 1:
        return [_scalar(v, x, path + (i,), source, top, element=True) for i, x in enumerate(data)]
    return [_array(v, shape[1:], x, path + (i,), source, top) for i, x in enumerate(data)]


def _scalar(v: Value, x: Any, path: tuple, source: SourceMap, top: tuple,
            element: bool = False) -> Any:
    expected = describe_expected(v)

    def wrong() -> Exception:
        what = f"expected {expected}" if not element else f"expected {expected} (each item a {v.kind})"
        return source.error(path, f"{what}, got {describe_got(x)}")

    if v.kind == "number":
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise wrong()
        x = float(x)
        if not math.isfinite(x):
            raise source.error(path, f"must be a finite number, got {x!r}")
    elif v.kind == "integer":
        if isinstance(x, bool) or not isinstance(x, int):
            if isinstance(x, float) and x.is_integer():
                x = int(x)
            else:
                raise wrong()
    elif v.kind == "string":
        if not isinstance(x, str):
            raise wrong()
    elif v.kind == "boolean":
        if not isinstance(x, bool):
            raise wrong()
    if v.kind in ("number", "integer"):
        u = f" {v.unit}" if v.unit and v.unit != "-" else ""
        largest = largest_magnitude(v.unit)
        if abs(x) > largest:
            shown = f"{x:g}" if isinstance(x, float) or abs(x) < 10 ** 300 else f"an integer of {len(str(abs(x)))} digits"
            what = f"a quantity in {v.unit}" if v.unit and v.unit != "-" else "a dimensionless number"
            raise source.error(path, f"{shown}{u} is beyond the largest magnitude tdem accepts for "
                               f"{what} ({largest:g}{u}); no rockfall model needs it, and what a run "
                               "derives from it (masses, time steps) would overflow")
        if v.exclusive_minimum == 0.0 and 0 < x < smallest_positive(v.unit):
            raise source.error(path, f"{x:g}{u} is below the smallest positive value tdem accepts "
                               f"here ({smallest_positive(v.unit):g}{u}); the volumes, masses and "
                               "time steps derived from it would underflow")
        if v.minimum is not None and x < v.minimum:
            raise source.error(path, f"{x:g}{u} is below the minimum {v.minimum:g}{u} (must be >= "
                               f"{v.minimum:g}{u})")
        if v.exclusive_minimum is not None and x <= v.exclusive_minimum:
            raise source.error(path, f"{x:g}{u} is not above the exclusive minimum "
                               f"{v.exclusive_minimum:g}{u} (must be > {v.exclusive_minimum:g}{u})")
        if v.maximum is not None and x > v.maximum:
            raise source.error(path, f"{x:g}{u} is above the maximum {v.maximum:g}{u} (must be <= "
                               f"{v.maximum:g}{u})")
        if v.exclusive_maximum is not None and x >= v.exclusive_maximum:
            raise source.error(path, f"{x:g}{u} is not below the exclusive maximum "
                               f"{v.exclusive_maximum:g}{u} (must be < {v.exclusive_maximum:g}{u})")
    if v.choices is not None and x not in v.choices:
        raise source.error(path, f"unknown value '{x}'{did_you_mean(x, v.choices)}; "
                           "expected one of " + ", ".join(f"'{c}'" for c in v.choices))
    if v.pattern is not None and not re.match(v.pattern, x):
        from .schema import GROUP_NAME, GROUP_NAME_DOC
        what = GROUP_NAME_DOC if v.pattern == GROUP_NAME else f"a string matching {v.pattern}"
        raise source.error(path, f"invalid name '{x}': expected {what}")
    return x
