"""Command-line overrides: ``--set path.to.key=value`` applied to the loaded tree before
validation.

A path is dotted; list items are addressed by index (``blocks.0.release.position`` or
``blocks[0].release.position``); an index equal to the list length appends. The value is parsed as
YAML (``[1, 2, 3]``, ``1e8``, ``true``, ``rock``); ``null`` (or nothing after ``=``) removes the key,
so ``drapery=null`` runs a scenario without its drapery. Errors, and later validation errors on an
overridden value, name ``--set`` as the file.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from typing import Any

from .errors import ScenarioError, format_key
from .yamlsource import SourceMap, parse_value

OVERRIDE_FILE = "--set"


def parse_override(text: str) -> tuple[tuple, Any]:
    """Split ``"a.b.0.c=value"`` into the path tuple ``('a', 'b', 0, 'c')`` and the parsed value."""
    if "=" not in text:
        raise ScenarioError(f"expected PATH=VALUE, got '{text}'", file=OVERRIDE_FILE)
    raw_path, raw_value = text.split("=", 1)
    raw_path = re.sub(r"\[(\d+)\]", r".\1", raw_path.strip())
    parts = [p.strip() for p in raw_path.split(".")]
    if not raw_path or any(not p for p in parts):
        raise ScenarioError(f"invalid key path '{raw_path}' in '{text}'", file=OVERRIDE_FILE)
    path = tuple(int(p) if p.isdigit() else p for p in parts)
    try:
        value = parse_value(raw_value, OVERRIDE_FILE) if raw_value.strip() else None
    except ScenarioError as exc:
        raise ScenarioError(f"cannot parse the value '{raw_value}': {exc.message}",
                            file=OVERRIDE_FILE, key=format_key(path)) from None
    return path, value


def apply_overrides(data: Any, source: SourceMap, overrides: Iterable[str]) -> Any:
    """Apply each override in order to ``data`` (modified in place; returned, a new mapping if
    ``data`` was empty) and mark the overridden paths in ``source`` as coming from ``--set``."""
    if data is None:
        data = {}
    for text in overrides:
        path, value = parse_override(text)
        key = format_key(path)
        if not isinstance(data, dict):
            raise ScenarioError("the scenario is not a mapping", file=OVERRIDE_FILE, key=key)
        cur: Any = data
        created = None  # the shortest part of the path this override adds (its keys are --set's)
        for depth, part in enumerate(path):
            last = depth == len(path) - 1
            here = format_key(path[:depth]) or "the top level"
            if isinstance(cur, list):
                if not isinstance(part, int):
                    raise ScenarioError(f"'{here}' is a list: expected an item index, got '{part}'",
                                        file=OVERRIDE_FILE, key=key)
                if part > len(cur) or (part == len(cur) and not last):
                    raise ScenarioError(f"index {part} is out of range: '{here}' has {len(cur)} "
                                        "item(s)", file=OVERRIDE_FILE, key=key)
                if last:
                    if part == len(cur):
                        cur.append(value)
                    else:
                        cur[part] = value
                else:
                    cur = cur[part]
            elif isinstance(cur, dict):
                name = str(part)
                if last and value is None:  # key=null: as if the key were not written
                    cur.pop(name, None)
                elif last:
                    cur[name] = value
                else:
                    if cur.get(name) is None:
                        cur[name] = {}
                        if created is None:
                            created = path[:depth + 1]
                    cur = cur[name]
            else:
                raise ScenarioError(f"'{here}' is a single value, it has no key '{part}'",
                                    file=OVERRIDE_FILE, key=key)
        # a section the override made is --set's too: a misspelt key on the way (blocks.0.relase.
        # velocity) is the command line's, not the line of the file's nearest section
        source.replace(tuple(str(p) if not isinstance(p, int) else p for p in (created or path)),
                       OVERRIDE_FILE, None)
    return data
