"""Loading a scenario: YAML with source lines -> overrides -> schema validation -> cross-checks."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import ScenarioError, did_you_mean
from .overrides import apply_overrides
from .validate import validate
from .yamlsource import SourceMap, load_yaml_file, parse_yaml


@dataclass
class Scenario:
    """A validated scenario tree with defaults filled, and where each key came from.

    tree: plain dict/list/float/str data (see docs/scenario-reference.md);
    source: path tuple -> (file, line); file: the scenario file; base_dir: directory against which
    relative paths (mesh files) are resolved; overrides: the ``--set`` strings applied.
    """

    tree: dict
    source: SourceMap
    file: str
    base_dir: Path
    overrides: tuple[str, ...] = field(default_factory=tuple)

    @property
    def name(self) -> str:
        return self.tree["scenario"]

    def error(self, path: tuple, message: str) -> ScenarioError:
        """A ScenarioError located at the key ``path`` (a tuple such as ('blocks', 0, 'mass'))."""
        return self.source.error(path, message)

    def get(self, *path: Any, default: Any = None) -> Any:
        cur: Any = self.tree
        for p in path:
            try:
                cur = cur[p]
            except (KeyError, IndexError, TypeError):
                return default
        return cur


def load(path: str | Path, overrides: Iterable[str] = ()) -> Scenario:
    """Load, override (``--set`` strings ``"a.b.c=value"``) and validate a scenario file."""
    path = Path(path)
    data, source = load_yaml_file(path)
    return _finish(data, source, str(path), path.resolve().parent, tuple(overrides))


def loads(text: str, file: str = "<string>", overrides: Iterable[str] = (),
          base_dir: str | Path | None = None) -> Scenario:
    """Like :func:`load` for YAML text; ``file`` is the name used in errors, ``base_dir`` resolves
    relative mesh paths (default: the current directory)."""
    data, source = parse_yaml(text, file)
    return _finish(data, source, file, Path(base_dir or ".").resolve(), tuple(overrides))


def _finish(data: Any, source: SourceMap, file: str, base_dir: Path,
            overrides: tuple[str, ...]) -> Scenario:
    data = apply_overrides(data, source, overrides)
    if not isinstance(data, dict):
        raise ScenarioError("a scenario must be a mapping of keys (scenario, duration, blocks...)",
                            file=file, line=1)
    tree = validate(data, source)
    scenario = Scenario(tree=tree, source=source, file=file, base_dir=base_dir, overrides=overrides)
    check_references(scenario)
    return scenario


def declared_groups(scenario: Scenario) -> list[str]:
    """Group names in order of first appearance: groups, blocks, slope."""
    t = scenario.tree
    names = list(t.get("groups", {}))
    for block in t.get("blocks", []):
        names.append(block["group"])
    if "slope" in t:
        names.append(t["slope"]["group"])
        names += [r["group"] for r in t["slope"].get("regions", [])]
    if "drapery" in t:
        names.append(t["drapery"]["group"])
    return list(dict.fromkeys(names))


def check_references(scenario: Scenario) -> None:
    """Cross-checks the schema cannot express: unique block names, known materials, contact
    pairs naming known groups and given once, a fixed time step below the duration."""
    t = scenario.tree
    seen: dict[str, int] = {}
    materials = t.get("materials", {})
    for i, block in enumerate(t.get("blocks", [])):
        name = block["name"]
        if name in seen:
            raise scenario.error(("blocks", i, "name"), f"duplicate block name '{name}' (also "
                                 f"blocks[{seen[name]}], line "
                                 f"{scenario.source.line(('blocks', seen[name], 'name'))})")
        seen[name] = i
        for k, test in enumerate(block.get("tests", [])):
            first = next(j for j, o in enumerate(block["tests"]) if o["name"] == test["name"])
            if first != k:
                raise scenario.error(("blocks", i, "tests", k, "name"), f"duplicate test name "
                                     f"'{test['name']}' (also tests[{first}])")
        if not name.strip():
            raise scenario.error(("blocks", i, "name"), "block name must not be empty")
        if "material" in block and block["material"] not in materials:
            m = block["material"]
            known = ", ".join(f"'{k}'" for k in materials) or "none defined"
            raise scenario.error(("blocks", i, "material"), f"unknown material '{m}'"
                                 f"{did_you_mean(m, materials)}; materials: {known}")
    gauges: dict[str, int] = {}
    for k, g in enumerate(t.get("gauges", [])):
        if g["name"] in gauges:
            raise scenario.error(("gauges", k, "name"), f"duplicate gauge name '{g['name']}' "
                                 f"(also gauges[{gauges[g['name']]}])")
        gauges[g["name"]] = k
    stop = t["stop"]
    if "gauge" in stop and stop["gauge"] not in gauges:
        raise scenario.error(("stop", "gauge"), f"unknown gauge '{stop['gauge']}'"
                             f"{did_you_mean(stop['gauge'], gauges)}; gauges: "
                             + (", ".join(f"'{g}'" for g in gauges) or "none defined"))
    if "past_gauge" in stop["when"] and "gauge" not in stop:
        raise scenario.error(("stop", "when"), "'past_gauge' needs stop.gauge, the name of a gauge")
    if "left_domain" in stop["when"] and "slope" not in t:
        raise scenario.error(("stop", "when"), "'left_domain' needs a slope (the domain is the "
                             "slope's bounding box)")
    groups = declared_groups(scenario)
    pairs: dict[tuple[str, str], str] = {}
    for key in t.get("contacts", {}):
        a, b = key.split("-")
        for g in (a, b):
            if g not in groups:
                raise scenario.error(("contacts", key), f"contact '{key}' names unknown group "
                                     f"'{g}'{did_you_mean(g, groups)}; groups: "
                                     + (", ".join(f"'{x}'" for x in groups) or "none"))
        pair = (min(a, b), max(a, b))
        if pair in pairs:
            raise scenario.error(("contacts", key), f"contact '{key}' repeats the pair "
                                 f"'{pairs[pair]}' (one law per pair of groups)")
        pairs[pair] = key
    step = t["timestep"]
    if "dt" in step and step["dt"] >= t["duration"]:
        raise scenario.error(("timestep", "dt"), f"dt {step['dt']:g} s is not smaller than the "
                             f"duration {t['duration']:g} s")
