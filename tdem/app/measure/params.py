"""What `tdem calibrate --params` may fit: an effect parameter (``effects.<effect>.<parameter>``,
a vector component as ``.<0|1|2>`` or ``[0]``, set on the World without rebuilding it) or any
numeric value of the scenario, in the key syntax of ``--set`` (``contacts.block-slope.friction_deg``,
``contacts.block-slope.damping.restitution``, ``materials.rock.density``,
``blocks[0].release.velocity[0]``; a list item may also be named, ``blocks.ball.release...``),
which recompiles the scenario for each trial and gives its parameters to the same World.

Bounds come from the scenario schema (dsl/schema.py) or the effect's declaration, and
``--bounds KEY=LO:HI`` sets or narrows them; a key without bounds on both sides needs --bounds.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass


class KeyError_(ValueError):
    """A --params / --bounds key that cannot be fitted (the message says why)."""


@dataclass
class FitKey:
    text: str
    """the key as shown (normalised: list indices as .N)"""
    kind: str
    """'effect' or 'scenario'"""
    lower: float
    upper: float
    start: float
    effect: str | None = None
    param: str | None = None
    component: int | None = None
    path: tuple = ()
    """scenario keys: the path in the scenario tree (list items by index)"""

    @property
    def override(self) -> str:
        return ".".join(str(p) for p in self.path)


def normalise(key: str) -> list:
    key = re.sub(r"\[(\w+)\]", r".\1", key.strip())
    parts = [p.strip() for p in key.split(".")]
    if not key or any(not p for p in parts):
        raise KeyError_(f"'{key}' is not a key path (give e.g. contacts.block-slope.friction_deg)")
    return [int(p) if p.isdigit() else p for p in parts]


def parse_bounds(items) -> dict[str, tuple[float, float]]:
    """['KEY=LO:HI', ...] -> {normalised key: (lo, hi)}."""
    out = {}
    for item in items or ():
        for text in [t for t in item.split(",") if t.strip()]:
            if "=" not in text or ":" not in text.split("=", 1)[1]:
                raise KeyError_(f"--bounds: expected KEY=LO:HI, got '{text}'")
            key, rng = text.split("=", 1)
            try:
                lo, hi = (float(v) for v in rng.split(":"))
            except ValueError:
                raise KeyError_(f"--bounds: '{rng}' is not LO:HI with two numbers") from None
            if not lo < hi:
                raise KeyError_(f"--bounds: {key}: the lower bound {lo:g} is not below the upper {hi:g}")
            out[".".join(str(p) for p in normalise(key))] = (lo, hi)
    return out


def _schema_bounds(path, tree, schema):
    """(lo, hi, lo_exclusive, hi_exclusive) of the schema Value at path (None where unbounded), or
    None when the schema has no such key. schema: dsl.schema.SCENARIO (passed in: the engine
    package does not import dsl; its nodes are read by their attributes)."""
    def kind(n):
        return ("tagged" if hasattr(n, "variants") else "section" if hasattr(n, "one_of") else
                "map" if hasattr(n, "name_doc") else "list" if hasattr(n, "min_items") else
                "value" if hasattr(n, "exclusive_minimum") else None)

    node, cur = schema, tree
    for part in path:
        if kind(node) == "tagged":
            variant = cur.get(node.tag) if isinstance(cur, dict) else None
            node = node.variants.get(variant)
            if node is None:
                return None
        if kind(node) == "section":
            node = node.keys.get(part) if isinstance(part, str) else None
        elif kind(node) == "map":
            node = node.item
        elif kind(node) == "list":
            node = node.item if isinstance(part, int) else None
        elif kind(node) == "value":
            # a component of a vector: the schema bounds scalars only
            return (None, None, False, False) if node.shape and isinstance(part, int) else None
        else:
            return None
        if node is None:
            return None
        cur = cur[part] if isinstance(cur, (dict, list)) and _has(cur, part) else None
    if kind(node) != "value" or node.kind not in ("number", "integer"):
        return None
    if node.shape:
        return None
    lo = node.minimum if node.minimum is not None else node.exclusive_minimum
    hi = node.maximum if node.maximum is not None else node.exclusive_maximum
    return lo, hi, node.minimum is None and lo is not None, node.maximum is None and hi is not None


def _has(cur, part) -> bool:
    return (isinstance(cur, dict) and part in cur) or (isinstance(cur, list) and isinstance(part, int)
                                                       and 0 <= part < len(cur))


def resolve(text: str, scenario, world, bounds: dict, schema) -> FitKey:
    """The FitKey of one --params entry; KeyError_ with a one-line reason if it cannot be fitted."""
    parts = normalise(text)
    if parts[0] == "effects" and len(parts) in (3, 4) and parts[1] != "plugins":
        return _effect_key(parts, world, bounds)
    cur, path = scenario.tree, []
    for k, part in enumerate(parts):
        here = ".".join(str(p) for p in path) or "the top level"
        if isinstance(cur, list) and not isinstance(part, int):
            names = [item.get("name") for item in cur if isinstance(item, dict)]
            if part not in names:
                raise KeyError_(f"--params: '{text}': '{here}' has no item named '{part}' "
                                f"(items: {', '.join(str(n) for n in names)})")
            part = names.index(part)
        if not _has(cur, part):
            known = (", ".join(str(c) for c in cur) if isinstance(cur, dict) else
                     f"{len(cur)} items" if isinstance(cur, list) else "none: it is a single value")
            raise KeyError_(f"--params: '{text}' does not exist in {scenario.file}: '{here}' has no "
                            f"'{part}' (it has {known})")
        path.append(part)
        cur = cur[part]
    shown = ".".join(str(p) for p in path)
    if isinstance(cur, bool) or not isinstance(cur, (int, float)):
        what = "a list" if isinstance(cur, list) else "a section" if isinstance(cur, dict) else repr(cur)
        raise KeyError_(f"--params: '{text}' is not a number (it is {what}); name a numeric value"
                        + (f", e.g. {shown}.0" if isinstance(cur, list) and cur and
                           isinstance(cur[0], (int, float)) else ""))
    sb = _schema_bounds(tuple(path), scenario.tree, schema) or (None, None, False, False)
    lo, hi, lo_ex, hi_ex = sb
    if shown in bounds:
        ulo, uhi = bounds[shown]
        lo = ulo if lo is None else max(lo, ulo)
        hi = uhi if hi is None else min(hi, uhi)
        lo_ex = lo_ex and lo != ulo
        hi_ex = hi_ex and hi != uhi
    if lo is None or hi is None:
        side = "lower" if lo is None else "upper"
        raise KeyError_(f"--params: '{shown}' has no {side} bound in the scenario schema; give its "
                        f"range, e.g. --bounds {shown}={_guess(cur, lo, hi)}")
    span = hi - lo
    lo = lo + 1e-6 * span if lo_ex else lo
    hi = hi - 1e-6 * span if hi_ex else hi
    if not lo < hi:
        raise KeyError_(f"--params: '{shown}': empty range [{lo:g}, {hi:g}]")
    return FitKey(shown, "scenario", float(lo), float(hi), float(min(max(cur, lo), hi)), path=tuple(path))


def _guess(v, lo, hi) -> str:
    a = lo if lo is not None else (v - max(abs(v), 1.0))
    b = hi if hi is not None else (v + max(abs(v), 1.0))
    return f"{a:g}:{b:g}"


def _effect_key(parts, world, bounds) -> FitKey:
    text = ".".join(str(p) for p in parts)
    try:
        eff = world.effect(parts[1])
    except KeyError:
        raise KeyError_(f"--params: no effect '{parts[1]}'; effects: "
                        f"{', '.join(e.name for e in world.effects)}") from None
    if parts[2] not in eff.params:
        raise KeyError_(f"--params: effect {parts[1]} has no parameter '{parts[2]}' "
                        f"(it has {', '.join(eff.params)})")
    prm = eff.params[parts[2]]
    comp = None
    if prm.size:
        if len(parts) != 4 or parts[3] not in range(prm.size):
            raise KeyError_(f"--params: '{text}': {parts[2]} is a vector; name a component, e.g. {text}.0")
        comp = int(parts[3])
    elif len(parts) == 4:
        raise KeyError_(f"--params: '{text}': {parts[2]} is a scalar")
    lo, hi = prm.minimum, prm.maximum
    if text in bounds:
        lo, hi = max(lo, bounds[text][0]), min(hi, bounds[text][1])
    span = hi - lo
    start = 0.0 if lo < 0.0 < hi else lo + 0.05 * span
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise KeyError_(f"--params: '{text}': empty range [{lo:g}, {hi:g}]")
    return FitKey(text, "effect", float(lo), float(hi), float(start), effect=parts[1], param=parts[2],
                  component=comp)
