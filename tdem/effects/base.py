"""The Effect base class, the plugin registry and the plugin loader.

An effect declares ``name``, ``doc``, ``params`` (name -> :class:`~tdem.effects.params.Param`) and
``fit`` (the parameters diagnose fits), and implements any of three Taichi hooks, which the World
compiles into its step kernel only when the effect is in the World's list:

``body_force(self, b, time) -> (force, torque)``
    added to body b's load before integration (world frame, [N], [N m] about the centre of mass);
    the World books their work so the energy balance closes.
``contact_damping(self, i, b, normal, velocity, zeta) -> zeta``
    the damping ratio of the normal dashpot of sphere i's contact with a slope facet, whichever
    contact law the pair has: every law shipped (tdem.laws) sets its dashpot from zeta and maps
    a restitution e to zeta = -ln e / sqrt(pi^2 + ln^2 e) (linear: c_n = 2 zeta sqrt(m k_n);
    hertz_mindlin: c_n = 2 sqrt(5/6) zeta sqrt(S_n m*)).
``contact_torque(self, i, b, normal, normal_force, radius, dt) -> torque``
    an extra torque on sphere i's body from a slope contact (e.g. rolling resistance).

Inside a hook, ``self.world`` is the World (its fields: ``body_pos``, ``body_vel``,
``body_angvel``, ``body_mass``, ``body_inv_inertia``, ``body_fixed``...), and each parameter is a
Taichi field over the bodies: ``self.cd[b]`` is its value for body b, the body the hook is called
for. Values are per body so that the runs of a batch in one World (a sweep's, tdem.batch) each
have their own: ``set`` gives every body a value, ``set_for(bodies, ...)`` some of them.
``self.active[b]`` is 1 while the effect is on for body b (the World checks it; a hook need not).
``setup(self, world)`` may allocate per-body fields (shape ``world.body_room``, tdem.rooms) and
``load(self, world)`` fill them from ``world.model``: the World calls load after setup and again
whenever ``World.reset(model)`` loads a Model of other bodies (a sweep's next batch, other block
sizes), so that it need not compile a World for them; the parameters then go back to the values
``set`` gave every body.
"""

from __future__ import annotations

import importlib.util
import inspect
import re
import sys
from pathlib import Path

import numpy as np
import taichi as ti

from tdem import fieldpool
from .params import Param

RESERVED = {"active", "world", "name", "params", "fit", "doc", "hint", "values", "acts_in"}
_REGISTRY: dict[str, type] = {}


@ti.data_oriented
class Effect:
    name: str = ""
    doc: str = ""
    params: dict[str, Param] = {}
    fit: tuple[str, ...] = ()
    hint: str = ""
    acts_in: tuple[str, ...] = ("free_flight", "impact", "rolling_sliding")
    """the phases (tdem.app.comparison.PHASES) in which the effect acts (diagnose checks the residual
    there)."""

    def __init_subclass__(cls, builtin: str | None = None, **kwargs):
        """``class AirDrag(Effect, builtin="air_drag")``: a built-in takes its name, doc,
        parameters, fitted keys, hint and phases from its spec (tdem.effects.params.BUILTIN), the
        one place the schema and the reference read them too."""
        super().__init_subclass__(**kwargs)
        if builtin is not None:
            from .params import BUILTIN

            spec = BUILTIN[builtin]
            cls.name = builtin
            cls.doc, cls.params, cls.fit, cls.hint, cls.acts_in = (spec.doc, spec.params, spec.fit,
                                                                 spec.hint, spec.acts_in)

    def __init__(self, values: dict | None = None, active: bool = True):
        for p in self.params:
            if p in RESERVED or not p.isidentifier():
                raise ValueError(f"effect {self.name!r}: parameter name {p!r} is not allowed")
        self.world = None
        self._fields = None  # (the parameter fields come with the World's, bind)
        self.values: dict = {}
        """the values ``set`` gave every body (``set_for`` may have changed some since)"""
        self._on = bool(active)
        self.set(**{p: spec.default for p, spec in self.params.items()})
        self.set(**(values or {}))
        self.enable(active)

    # flags the World reads (a hook is compiled in only when the class defines it)
    @property
    def has_body_force(self) -> bool:
        return type(self).body_force is not Effect.body_force

    @property
    def has_contact_damping(self) -> bool:
        return type(self).contact_damping is not Effect.contact_damping

    @property
    def has_contact_torque(self) -> bool:
        return type(self).contact_torque is not Effect.contact_torque

    def bind(self, world) -> None:
        """Allocate the per-body parameter fields (among the World's, in its field scope), fill
        them with every body's value, then setup and load."""
        from tdem.fieldio import FieldGroup

        self.world = world
        n = world.body_room
        self.active = fieldpool.field(ti.i32, shape=n)
        for p, spec in self.params.items():
            setattr(self, p, fieldpool.field(ti.f64, shape=n) if spec.size is None
                    else fieldpool.vector_field(spec.size, ti.f64, shape=n))
        self._fields = FieldGroup([self.active] + [getattr(self, p) for p in self.params])
        self.reset_bodies()
        self.setup(world)
        self.load(world)

    def reset_bodies(self) -> None:
        """Every body back to the values of ``set`` and ``enable`` (a World of new bodies)."""
        n = self.world.body_room
        self._body_values = {p: np.broadcast_to(np.asarray(v, np.float64), (n,) + np.shape(v)).copy()
                             for p, v in self.values.items()}
        self._body_on = np.full(n, int(self._on), np.int32)
        self._upload()

    def _upload(self) -> None:
        self._fields.load([self._body_on] + [self._body_values[p] for p in self.params])

    def _bodies(self, bodies) -> np.ndarray:
        if self._fields is None:
            raise ValueError(f"effect {self.name!r} has no bodies yet: per-body values need the "
                             f"effect bound to a World (tdem.World(..., effects=[...]))")
        idx = np.asarray(bodies, dtype=np.int64).reshape(-1)
        if idx.size and (idx.min() < 0 or idx.max() >= self.world.B):
            raise ValueError(f"effect {self.name!r}: body index out of range [0, {self.world.B})")
        return idx

    def setup(self, world) -> None:
        """Allocate per-body fields (called once by the World; fill them in load)."""

    def load(self, world) -> None:
        """Fill per-body fields from ``world.model`` (after setup, and whenever World.reset loads
        another Model)."""

    @property
    def reloads_bodies(self) -> bool:
        """Whether a World with this effect may reset to a Model of other bodies: its class fills
        its per-body data in load, or has no setup of its own (a setup that fills fields from
        the Model without a load would keep the old Model's values)."""
        cls = type(self)
        return cls.setup is Effect.setup or cls.load is not Effect.load

    def state_fields(self) -> dict:
        """Fields this effect changes while the World steps (name -> Taichi field; tdem.state):
        none for the built-ins, whose per-body fields are parameters. A plugin that keeps
        history (a per-contact memory, say) declares it here, so reset, checkpoints and trial
        reloads carry it."""
        return {}

    def checked(self, values: dict) -> dict:
        """``values`` checked against the parameters' bounds, as ``set`` keeps them (floats, tuples
        of floats); ValueError naming the parameter otherwise."""
        out = {}
        for p, v in values.items():
            if p not in self.params:
                raise ValueError(f"effect {self.name!r} has no parameter {p!r}; it has "
                                 f"{', '.join(self.params) or 'none'}")
            out[p] = self.params[p].check(p, v)
        return out

    def set(self, **values) -> None:
        """Set parameters for every body (checked against their bounds); takes effect at the
        next step."""
        values = self.checked(values)
        self.values.update(values)
        if self._fields is not None and values:
            for p, v in values.items():
                self._body_values[p][:] = v
            self._upload()

    def set_for(self, bodies, **values) -> None:
        """Set parameters for the bodies of index ``bodies`` only (one run of a batch); the
        others keep theirs, and ``values`` still says what ``set`` gave every body."""
        idx = self._bodies(bodies)
        values = self.checked(values)
        for p, v in values.items():
            self._body_values[p][idx] = v
        self._upload()

    def enable(self, on: bool = True) -> None:
        """Switch the effect on or off for every body."""
        self._on = bool(on)
        if self._fields is not None:
            self._body_on[:] = int(self._on)
            self._upload()

    def enable_for(self, bodies, on: bool = True) -> None:
        """Switch the effect on or off for the bodies of index ``bodies`` only."""
        self._body_on[self._bodies(bodies)] = int(bool(on))
        self._upload()

    @property
    def enabled(self) -> bool:
        """On for every body (``enable``), or for some of a World's bodies (``enable_for``)."""
        if self._fields is None:
            return self._on
        return bool(self._body_on[:self.world.B].any()) if self.world.B else self._on

    def body_values(self, body: int) -> dict:
        """The parameter values body ``body`` has (tuples for vectors) and whether the effect
        is on for it."""
        b = int(self._bodies([body])[0])
        out = {p: (tuple(float(x) for x in a[b]) if a.ndim > 1 else float(a[b]))
               for p, a in self._body_values.items()}
        return {"active": bool(self._body_on[b]), **out}

    def body_force(self, b, time):  # pragma: no cover - placeholder, never compiled
        raise NotImplementedError

    def contact_damping(self, i, b, normal, velocity, zeta):  # pragma: no cover
        raise NotImplementedError

    def contact_torque(self, i, b, normal, normal_force, radius, dt):  # pragma: no cover
        raise NotImplementedError


def body_bounding_radius(model) -> np.ndarray:
    """(B,) largest distance from each body's centre of mass to its spheres' surfaces [m]."""
    reach = np.linalg.norm(model.sphere_offset, axis=1) + model.sphere_radius
    out = np.zeros(model.body_count)
    np.maximum.at(out, model.sphere_body, reach)
    return out


def register(cls):
    """Class decorator: make an Effect subclass available by its ``name``."""
    if not (isinstance(cls, type) and issubclass(cls, Effect)):
        raise TypeError("register() takes a subclass of tdem.effects.base.Effect")
    if not cls.name or not str(cls.name).isidentifier():
        raise ValueError(f"effect class {cls.__name__} needs a name (an identifier)")
    for p, spec in cls.params.items():
        if not isinstance(spec, Param):
            raise TypeError(f"effect {cls.name!r}: parameter {p!r} must be a tdem.effects.Param")
    if not any(getattr(cls, h) is not getattr(Effect, h)
               for h in ("body_force", "contact_damping", "contact_torque")):
        raise ValueError(f"effect {cls.name!r} defines none of body_force, contact_damping, contact_torque")
    _check_per_body_reads(cls)
    _REGISTRY[cls.name] = cls
    return cls


def _check_per_body_reads(cls) -> None:
    """A hook that reads a parameter or ``active`` as a 0-d field (``self.k[None]``, as effects
    did before parameters were per body) would fail deep in Taichi's compiler: say so here."""
    names = set(cls.params) | {"active"}
    for h in ("body_force", "contact_damping", "contact_torque"):
        fn = getattr(cls, h)
        if fn is getattr(Effect, h):
            continue
        try:
            src = inspect.getsource(getattr(fn, "__wrapped__", fn))
        except (OSError, TypeError):  # no source to read (built at run time): Taichi will say
            continue
        for m in re.finditer(r"self\.(\w+)\s*\[\s*None\s*\]", src):
            if m.group(1) in names:
                raise ValueError(
                    f"effect {cls.name!r}: {h} reads self.{m.group(1)}[None], but effect parameters "
                    f"are fields over the bodies (each run of a batch has its own values): read "
                    f"self.{m.group(1)}[b], b the body the hook is called for")


_LOADED: dict[str, dict[str, type]] = {}


def load_plugin(path, name: str | None = None) -> type:
    """Execute a user's effect file (once per process) and return the effect class it registers
    (the one called ``name`` when it registers several). Raises ValueError with a clear message."""
    path = Path(path).resolve()
    if not path.is_file():
        raise ValueError(f"effect plugin file {path} does not exist")
    key = str(path)
    if key not in _LOADED:
        before = dict(_REGISTRY)
        mod_name = f"tdem_plugin_{abs(hash(key)):x}"
        spec = importlib.util.spec_from_file_location(mod_name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[mod_name] = module
        try:
            spec.loader.exec_module(module)
        except Exception as exc:  # a user's file: report what went wrong, where
            raise ValueError(f"effect plugin {path} failed to load: {type(exc).__name__}: {exc}") from None
        _LOADED[key] = {n: c for n, c in _REGISTRY.items() if before.get(n) is not c}
    found = _LOADED[key]
    if not found:
        raise ValueError(f"effect plugin {path} registers no effect (decorate an Effect subclass "
                         f"with @tdem.effects.register)")
    if name is None:
        if len(found) > 1:
            raise ValueError(f"effect plugin {path} registers {', '.join(found)}: say which with name:")
        return next(iter(found.values()))
    if name not in found:
        raise ValueError(f"effect plugin {path} registers {', '.join(found)}, not {name!r}")
    return found[name]
