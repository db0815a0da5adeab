"""The scenario's ``effects:`` section as plain effect specs for the engine (no Taichi here).

A spec is a dict ``{name, params, file, key}``: the built-in effect name (or, for a plugin, the
name it registers, possibly None until loaded), its parameter values, the plugin file (absolute
path, None for built-ins) and the scenario key path, for error messages. Built-in parameters are
checked here against :mod:`tdem.effects.params`; a plugin's are checked when it is loaded
(``tdem.app.cli``), against the bounds the plugin declares.
"""

from __future__ import annotations

from pathlib import Path

from tdem.effects.params import BUILTIN

from .scenario import Scenario


def effect_specs(scenario: Scenario) -> list[dict]:
    effects = scenario.tree.get("effects") or {}
    out = []
    for name, spec in BUILTIN.items():
        if name not in effects:
            continue
        values = {}
        for p, prm in spec.params.items():
            v = effects[name].get(p, prm.default)
            try:
                values[p] = prm.check(p, v)
            except ValueError as exc:
                raise scenario.error(("effects", name, p), str(exc)) from None
        out.append({"name": name, "params": values, "file": None, "key": ("effects", name)})
    base = Path(scenario.base_dir)
    for i, plug in enumerate(effects.get("plugins", [])):
        path = Path(plug["file"])
        if not path.is_absolute():
            path = base / path
        if not path.is_file():
            raise scenario.error(("effects", "plugins", i, "file"), f"effect plugin file {path} does not exist")
        out.append({"name": plug.get("name"), "params": dict(plug.get("params", {})),
                    "file": str(path), "key": ("effects", "plugins", i)})
    return out
