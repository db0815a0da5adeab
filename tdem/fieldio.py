"""Many fields filled, loaded from numpy or read back in one kernel launch.

Taichi compiles its `field.fill`, `from_numpy` and `to_numpy` once per field, and every compiled
kernel costs tens of milliseconds (LLVM optimises each one with Taichi's runtime). A World has
some sixty fields, so loading a Model and resetting compiled well over a hundred small kernels, more
than the stepping kernel itself. A FieldGroup does the same for a fixed list of fields with one
kernel per operation.

On a CPU the fields of one shape share one loop over their flat index, whose start the kernel
takes as an argument (always 0): LLVM then keeps the loops rolled. With loop bounds it can see, it unrolled
the short ones whole and vectorised the stores of every field together (the superword pass
grows faster than linearly with a block's stores): a World's two reset fills took 1.3 s of CPU to
compile against 0.6 s so, and run in microseconds either way.
"""

import math

import numpy as np
import taichi as ti

from tdem.backend import actual_arch


def _components(f) -> int:
    if hasattr(f, "n"):
        if getattr(f, "m", 1) != 1:
            raise TypeError("FieldGroup takes scalar and vector fields only")
        return int(f.n)
    return 1


def _runs(indices, most: int = 32) -> tuple:
    """``indices`` cut into consecutive tuples of at most ``most``."""
    indices = tuple(indices)
    return tuple(indices[a:a + most] for a in range(0, len(indices), most))


@ti.data_oriented
class FieldGroup:
    """A fixed list of scalar or vector fields; fill values per field (default 0)."""

    _kernel_reuse = True  # a group of the same fields takes a gone group's kernels (tdem.kernel_reuse)

    def __init__(self, fields, fill=None, parallel: bool | None = None):
        """parallel: each field's entries in a parallel loop of its own (default: on a GPU, where
        one serial task runs on one GPU thread and a 100k-sphere World's state would take
        seconds); else all fields in one serial task (on a CPU: fewer tasks to compile, and as
        fast for a World's sizes)."""
        if parallel is None:
            parallel = actual_arch() != "cpu"
        self.parallel = bool(parallel)
        self.fields = list(fields)
        self.fill_values = [0] * len(self.fields) if fill is None else list(fill)
        if len(self.fill_values) != len(self.fields):
            raise ValueError("one fill value per field")
        self.shapes = [tuple(f.shape) for f in self.fields]
        self.comps = [_components(f) for f in self.fields]
        self.strides = []
        self.offsets = []
        offset = 0
        for shape, comps in zip(self.shapes, self.comps):
            strides = [1] * len(shape)
            for d in range(len(shape) - 2, -1, -1):
                strides[d] = strides[d + 1] * shape[d + 1]
            self.strides.append(tuple(strides))
            self.offsets.append(offset)
            offset += math.prod(shape) * comps
        self.size = offset
        # the fields in runs of at most 32 (Taichi warns when one static loop unrolls more)
        self.runs = _runs(range(len(self.fields)))
        # the serial form's loops: one per shape, over the entries of all its fields (in runs
        # of 32), each field's entry written inline (see _shape_entries); the (shape, run) pairs
        # in chunks of 32 too (a group of every field of a World has more than 32 of them)
        by_shape: dict = {}
        for k, shape in enumerate(self.shapes):
            by_shape.setdefault(shape, []).append(k)
        self.shape_runs = tuple((shape, run) for shape, ks in by_shape.items() for run in _runs(ks))
        self._shape_run_chunks = _runs(self.shape_runs)

    @ti.func
    def _index(self, e, k: ti.template()):
        """The index of field k's entry number e (row-major)."""
        I = ti.Vector([0] * ti.static(len(self.shapes[k])))
        rest = e
        for d in ti.static(range(len(self.shapes[k]))):
            I[d] = rest // ti.static(self.strides[k][d])
            rest = rest % ti.static(self.strides[k][d])
        return I

    @ti.func
    def _entry(self, f: ti.template(), I: ti.template(), buf: ti.template(), o, k: ti.template(),
               op: ti.template()):
        """Entry I of field k (I None for a 0-d field): op "fill" sets its fill value, "load"
        takes it from buf[o:o + comps], "read" puts it there."""
        if ti.static(op == "fill"):
            f[I] = ti.zero(f[I]) + ti.static(self.fill_values[k])
        elif ti.static(hasattr(f, "n")):
            for c in ti.static(range(self.comps[k])):
                if ti.static(op == "load"):
                    f[I][c] = ti.cast(buf[o + c], f.dtype)
                else:
                    buf[o + c] = ti.cast(f[I][c], ti.f64)
        else:
            if ti.static(op == "load"):
                f[I] = ti.cast(buf[o], f.dtype)
            else:
                buf[o] = ti.cast(f[I], ti.f64)

    # On a CPU each kernel is one serial task: dozens of small parallel loops would each be an
    # offloaded task of its own, which compiles slower and runs no faster for the sizes of a World.
    @ti.func
    def _each_entry(self, buf: ti.template(), op: ti.template(), first):
        if ti.static(self.parallel):
            for run in ti.static(self.runs):
                for k in ti.static(run):
                    self._field_entries(k, buf, op, first)
        else:
            ti.loop_config(serialize=True)
            for _ in range(1):
                for chunk in ti.static(self._shape_run_chunks):
                    for shape, run in ti.static(chunk):
                        self._shape_entries(shape, run, buf, op, first)

    @ti.func
    def _shape_entries(self, shape: ti.template(), run: ti.template(), buf: ti.template(), op: ti.template(),
                       first):
        """The entries of the fields ``run`` (all of shape ``shape``) in one loop over their flat
        index from ``first``: one loop per shape instead of one per field, and a 1-d field's index
        is the flat one (no index vector), so a group compiles in less time; the same values go
        where they went."""
        if ti.static(len(shape) == 0):
            for k in ti.static(run):
                self._entry(ti.static(self.fields[k]), None, buf, ti.static(self.offsets[k]), k, op)
        elif ti.static(len(shape) == 1):  # a 1-d field's index is the flat one
            for e in range(first, ti.static(shape[0])):
                self._entries_at(e, e, run, buf, op)
        else:
            for e in range(first, ti.static(math.prod(shape))):
                self._entries_at(self._index(e, run[0]), e, run, buf, op)

    @ti.func
    def _entries_at(self, I, e, run: ti.template(), buf: ti.template(), op: ti.template()):
        """Entry I (flat number e) of each field of ``run``."""
        for k in ti.static(run):
            self._entry(ti.static(self.fields[k]), I, buf, ti.static(self.offsets[k]) + e * ti.static(self.comps[k]),
                        k, op)

    @ti.func
    def _field_entries(self, k: ti.template(), buf: ti.template(), op: ti.template(), first):
        """Every entry of field k in a parallel loop over its flat index from ``first`` (0, a
        value LLVM cannot see: the loop stays a loop, see the module's docstring); the parallel
        form's, at the top level of its kernel (the serial form goes by shape: _shape_entries)."""
        f = ti.static(self.fields[k])
        if ti.static(len(self.shapes[k]) == 0):
            self._entry(f, None, buf, ti.static(self.offsets[k]), k, op)
        else:
            for e in range(first, ti.static(math.prod(self.shapes[k]))):
                self._entry(f, self._index(e, k), buf, ti.static(self.offsets[k]) + e * ti.static(self.comps[k]),
                            k, op)

    @ti.kernel
    def _fill(self, first: ti.i32):
        self._each_entry(None, "fill", first)

    @ti.kernel
    def _load(self, buf: ti.types.ndarray(dtype=ti.f64, ndim=1), first: ti.i32):
        self._each_entry(buf, "load", first)

    @ti.kernel
    def _read(self, buf: ti.types.ndarray(dtype=ti.f64, ndim=1), first: ti.i32):
        self._each_entry(buf, "read", first)

    def fill(self) -> None:
        """Every field to its fill value, in one launch."""
        if self.fields:
            self._fill(0)

    def load(self, arrays) -> None:
        """Each field from the array at its place in ``arrays`` (numpy, the field's shape, plus
        the vector's length), in one launch. Integers travel as f64 (exact below 2^53)."""
        if len(arrays) != len(self.fields):
            raise ValueError(f"{len(arrays)} arrays for {len(self.fields)} fields")
        buf = np.empty(self.size)
        for a, shape, comps, o in zip(arrays, self.shapes, self.comps, self.offsets):
            a = np.asarray(a)
            want = shape + ((comps,) if comps > 1 or a.ndim > len(shape) else ())
            if a.shape != want:
                raise ValueError(f"array of shape {a.shape} for a field of shape {want}")
            buf[o:o + a.size] = a.reshape(-1)
        if self.fields:
            self._load(buf, 0)

    def read(self) -> list[np.ndarray]:
        """Every field as a numpy array (f64 values; vectors with a last axis), in one launch."""
        buf = np.empty(self.size)
        if self.fields:
            self._read(buf, 0)
        out = []
        for shape, comps, o in zip(self.shapes, self.comps, self.offsets):
            n = math.prod(shape) * comps
            out.append(buf[o:o + n].reshape(shape + ((comps,) if comps > 1 else ())))
        return out


def load_pairs(pairs, group: "FieldGroup | None" = None) -> "FieldGroup":
    """Load (field, numpy array) pairs in one launch; returns the FieldGroup, which loads the
    same fields again when passed back as ``group`` (the pairs' fields must then be its fields,
    in its order)."""
    if group is None:
        group = FieldGroup([f for f, _ in pairs])
    group.load([a for _, a in pairs])
    return group

