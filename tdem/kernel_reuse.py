"""A compiled kernel instance handed on to a data-oriented object that would trace the same code.

Taichi 1.7 keys the compiled instances of a data-oriented object's kernel by the object itself (a
weak reference to it). A World built on a gone World's fields (tdem.fieldpool) finds Taichi's
compiled code in its cache, but first runs Taichi's Python front end over each of its kernels
again, to learn that the code is the same: 0.9-2.5 s of CPU for a small World (the highwall block,
the small drapery), most of what such a World costs to build.

What the front end reads from the object is what is reachable from its attributes: fields, and
Python values (sizes, flags, options, functions, other objects). Here an object's key for a
kernel is, instead, a fingerprint of all of that, taken at the kernel's first call for the
object: two objects with equal fingerprints would trace the same code on the same fields, so the
second takes the first one's compiled instance (Taichi still materialises new fields and checks
the launch's arguments; only the trace is skipped). Taichi itself freezes an object's attributes
at a kernel's first call (later changes are never traced), so nothing changes in what runs.

The fingerprint: a field by its SNode ids (a field handed on by the pool keeps them; a new field
never has a live field's), Python scalars and strings by value, numpy arrays by content,
containers item by item, functions by their code, closure and defaults, classes by identity
(held alive, so no other class takes their id) and the plain values they hold, other objects by
their class, attributes and slots (a partial by its function and arguments), each object once.
A class may name attributes its kernels never read in ``_host_state`` (a World's clock and its
pool bookkeeping); an object whose class sets ``_host_only`` counts by its class alone (a Model,
which a World reads on the host only; a launch cache). A value of a C type counts by its repr;
one whose repr shows an address (state the walk cannot see) leaves the object with Taichi's own
key, as do objects whose class does not set ``_kernel_reuse``. Module-level constants are taken
as constants.
"""

from __future__ import annotations

import functools
import hashlib
import types
import weakref

import numpy as np
import taichi as ti
from taichi.lang.field import Field

_ALIVE: set = set()
"""Classes and code objects whose ids a fingerprint holds: kept, so that no other takes an id."""
_HEAP_TYPE = 1 << 9  # Py_TPFLAGS_HEAPTYPE: a class defined in Python
_MAX_NODES = 200_000
"""A walk longer than this gives up (the object keeps Taichi's key)."""
_NONE = object()
enabled = True
"""False: every owner keeps Taichi's own key (each World traces its kernels), e.g. to compare."""
stats = {"reused": 0, "fingerprints": 0, "refused": 0}
"""Kernel first calls whose compiled instance came from another object; fingerprints taken;
objects left with Taichi's key (an attribute the walk cannot read)."""


class _Refused(Exception):
    pass


class Fingerprint:
    """An object's key for one kernel in Taichi's template mapper (hashable, equal by digest)."""

    __slots__ = ("digest",)

    def __init__(self, digest: bytes):
        self.digest = digest

    def __hash__(self):
        return hash(self.digest)

    def __eq__(self, other):
        return isinstance(other, Fingerprint) and other.digest == self.digest

    def __repr__(self):
        return f"Fingerprint({self.digest.hex()[:12]})"


def fingerprint(obj) -> Fingerprint | None:
    """The fingerprint of ``obj`` and all it reaches (see the module docstring), or None where
    the walk meets something it cannot read."""
    h = hashlib.blake2b(digest_size=20)
    h.update(repr(("program", _program)).encode())  # fields of another Taichi program are others
    try:
        _Walk(h).value(obj)
    except _Refused:
        return None
    return Fingerprint(h.digest())


def _keep(x) -> int:
    _ALIVE.add(x)
    return id(x)


class _Walk:
    def __init__(self, h):
        self.h = h
        self.seen: dict[int, int] = {}
        self.hold: list = []  # objects seen, alive until the walk ends (their ids stay theirs)

    def put(self, *parts) -> None:
        self.h.update(repr(parts).encode())

    def value(self, v) -> None:
        t = type(v)
        if v is None or t in (bool, int, float, str, bytes, complex):
            self.put(t.__name__, v)
            return
        if isinstance(v, np.generic):
            self.put("np", v.dtype.str, v.tobytes())
            return
        key = id(v)
        if key in self.seen:
            self.put("again", self.seen[key])
            return
        if len(self.seen) > _MAX_NODES:
            raise _Refused
        self.seen[key] = len(self.seen)
        self.hold.append(v)
        if isinstance(v, np.ndarray):
            if v.dtype.hasobject:
                raise _Refused
            self.put("nd", v.dtype.str, v.shape)
            self.h.update(np.ascontiguousarray(v).tobytes())
        elif isinstance(v, Field):
            self.put("field", t.__name__, tuple(m.ptr.snode().id for m in v._get_field_members()))
        elif t in (list, tuple):
            self.put(t.__name__, len(v))
            for x in v:
                self.value(x)
        elif t is dict:
            self.put("dict", len(v))
            for k, x in v.items():
                self.value(k)
                self.value(x)
        elif t in (set, frozenset):
            items = sorted(v, key=repr)
            if any(type(x) not in (bool, int, float, str) for x in items):
                raise _Refused
            self.put(t.__name__, items)
        elif t is type:
            self.put("class", _keep(v))
            self.class_data(v)
        elif t is types.FunctionType:
            primal = getattr(v, "_primal", None)  # a ti.func / ti.kernel wrapper: its own function
            inner = getattr(primal, "func", None)
            if isinstance(inner, types.FunctionType):
                self.put("taichi callable", type(primal).__name__)
                self.value(inner)
                return
            self.put("function", _keep(v.__code__))
            self.value(v.__defaults__)
            self.value(v.__kwdefaults__)
            self.value(tuple(c.cell_contents for c in v.__closure__ or ()))
        elif t is functools.partial:  # state of its own, outside its __dict__
            self.put("partial")
            self.value(v.func)
            self.value(v.args)
            self.value(v.keywords)
            self.value(object.__getattribute__(v, "__dict__"))
        elif t is types.MethodType:
            self.put("method")
            self.value(v.__func__)
            self.value(v.__self__)
        elif t in (types.BuiltinFunctionType, types.ModuleType):
            self.put(t.__name__, getattr(v, "__module__", None), getattr(v, "__qualname__", v.__name__))
        elif t is weakref.ref:
            self.put("weakref")
            self.value(v())
        elif getattr(t, "_host_only", False):
            self.put("host only", _keep(t))
        elif t.__flags__ & _HEAP_TYPE:  # an object of a Python class
            self.put("object", _keep(t))
            self.class_data(t)
            skip = getattr(t, "_host_state", ())
            attrs = object.__getattribute__(v, "__dict__") if hasattr(v, "__dict__") else {}
            for name, x in attrs.items():
                if name not in skip and name != "_kernel_tokens":
                    self.put(name)
                    self.value(x)
            for klass in t.__mro__:  # values in slots beside the dict
                for name in vars(klass).get("__slots__", ()):
                    if name not in ("__dict__", "__weakref__") and hasattr(v, name):
                        self.put("slot", name)
                        self.value(object.__getattribute__(v, name))
        else:
            # a value of a C type (a Taichi data type, a numpy dtype): its repr, unless it shows an
            # address or the object has a dict of its own (state the repr does not show)
            text = repr(v)
            if " at 0x" in text or "object at" in text or hasattr(v, "__dict__"):
                raise _Refused
            self.put("repr", t.__qualname__, text)

    def class_data(self, t) -> None:
        """The plain values a class and its bases hold (a kernel may read ``self.NAME`` of the
        class; one set anew between two objects then counts)."""
        for klass in t.__mro__[:-1]:
            for name, x in vars(klass).items():
                if not name.startswith("__") and (x is None or type(x) in (bool, int, float, str, tuple)):
                    self.put(name)
                    self.value(x)


def _lookup(self, args):
    """TaichiCallableTemplateMapper.lookup: an opted-in owner (args[0]) counts by its fingerprint
    for this kernel (self, the kernel's mapper), taken at the kernel's first call for it."""
    if enabled and args and getattr(type(args[0]), "_kernel_reuse", False):
        owner = args[0]
        tokens = object.__getattribute__(owner, "__dict__").setdefault("_kernel_tokens", {})
        token = tokens.get(id(self))
        if token is None:
            stats["fingerprints"] += 1
            token = fingerprint(owner)
            if token is None:
                stats["refused"] += 1
                token = _NONE
            elif any(k[:1] == (token,) for k in self.mapping):
                stats["reused"] += 1
            tokens[id(self)] = token
        if token is not _NONE:
            args = (token,) + tuple(args[1:])
    return _taichi_lookup(self, args)


_taichi_lookup = None
_program = 0
"""Taichi programs seen in this process (SNode ids start again in each)."""
_runtime = None  # (a weak reference to) the Taichi runtime of _program


def install() -> bool:
    """Key opted-in owners by fingerprint (Taichi 1.7; else Taichi's keys stay, and every World
    traces its kernels as before); called by tdem.backend.init after each ti.init (a Taichi
    restarted is another program: fingerprints differ from its predecessor's). Returns whether it
    is installed."""
    global _taichi_lookup, _program, _runtime
    from taichi.lang import impl, kernel_impl

    runtime = impl.get_runtime()
    if _runtime is None or _runtime() is not runtime:  # ti.reset made another
        _program += 1
        _runtime = weakref.ref(runtime)

    mapper = getattr(kernel_impl, "TaichiCallableTemplateMapper", None)
    if ti.__version__[:2] != (1, 7) or mapper is None or not hasattr(mapper, "lookup"):
        return False
    if mapper.lookup is not _lookup:
        _taichi_lookup = mapper.lookup
        mapper.lookup = _lookup
    return True
