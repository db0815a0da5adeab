"""Physics beyond the base model: air drag, rolling resistance, velocity-dependent restitution, a
constant body force field, and user plugins.

Each effect is one module with a subclass of :class:`tdem.effects.base.Effect`. A World built with
effects compiles their Taichi functions into its step kernel (``ti.static`` over the enabled list);
their parameters are Taichi fields, so trials change them without recompiling. This package's
``__init__`` imports no Taichi (``dsl`` reads :mod:`tdem.effects.params`); use :func:`create`,
:func:`load_plugin` and :func:`builtin_class`, which import the kernels on demand.
"""

from __future__ import annotations

from .params import BUILTIN, EffectSpec, Param

__all__ = ["BUILTIN", "EffectSpec", "Param", "builtin_class", "create", "load_plugin", "register"]

_MODULES = {"air_drag": "AirDrag", "rolling_resistance": "RollingResistance",
            "velocity_restitution": "VelocityRestitution", "body_force": "BodyForce"}


def builtin_class(name: str):
    import importlib

    if name not in _MODULES:
        raise KeyError(f"unknown effect {name!r}; built-in effects: {', '.join(_MODULES)}")
    return getattr(importlib.import_module(f"tdem.effects.{name}"), _MODULES[name])


def register(cls):
    from .base import register as _register

    return _register(cls)


def load_plugin(path, name: str | None = None):
    from .base import load_plugin as _load

    return _load(path, name)


def create(specs) -> list:
    """Effect instances for compiled effect specs: dicts {name, params, file (plugins), active}."""
    out = []
    for s in specs:
        cls = load_plugin(s["file"], s.get("name")) if s.get("file") else builtin_class(s["name"])
        out.append(cls(s.get("params", {}), active=s.get("active", True)))
    return out
