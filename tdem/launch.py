"""A short path into Taichi's kernel launch, for the kernels the run loop calls thousands of times.

Calling a Taichi 1.7 kernel costs 50-70 µs of Python on this machine before the kernel runs:
the arguments are turned into a template key (every attribute read on a data-oriented object is
a Python function), type-checked, looked up among the compiled kernels, and the compiled kernel
is looked up again in the program's cache. A small World steps an output interval in less time
than that (bench_small_world.py), so the run loop of the measurement loop was mostly this.

QuickLaunch calls the kernel once the normal way (which compiles it, with every check), keeps
what that call resolved, and from then on only sets the arguments and launches: ints, floats and
C-contiguous numpy f64 arrays of the dimension of the first call. Anything else, another Taichi
version, or an internal that is not where it was, goes the normal way (QuickLaunch.enabled
False), so the result is the same either way; tests/test_stepping.py checks that bit for bit.
"""

from __future__ import annotations

import numpy as np
import taichi as ti

_INT, _FLOAT, _ARRAY = 0, 1, 2
_get_runtime = ti.lang.impl.get_runtime


class QuickLaunch:
    """``kernel`` (a bound kernel of a data-oriented object, e.g. ``world._steps``) behind a
    launch with the per-call Python cut to setting the arguments (see the module docstring).
    Call it as the kernel; it returns what the kernel returns (one int or float, or None)."""

    enabled = ti.__version__[:2] == (1, 7)
    """False: every call goes through Taichi's own path (other Taichi versions)."""
    _host_only = True  # a launch cache, never traced (tdem.kernel_reuse)

    def __init__(self, kernel):
        self.kernel = kernel
        self._ready = None  # (Taichi kernel, compiled data, argument kinds, array dims, return kind or None)
        self._runtime = None

    def __call__(self, *args):
        ready = self._ready
        if ready is None or _get_runtime() is not self._runtime or not self._fits(ready[2], ready[3], args):
            out = self.kernel(*args)
            if ready is None and self.enabled:
                self._ready = self._resolve(args)
                if self._ready is None:
                    self.enabled = False  # a kernel the short path cannot take: not tried again
            return out
        t_kernel, compiled, kinds, _, returns = ready
        ctx = t_kernel.make_launch_context()
        for i, (kind, v) in enumerate(zip(kinds, args)):
            if kind == _INT:
                ctx.set_arg_int((i,), int(v))
            elif kind == _FLOAT:
                ctx.set_arg_float((i,), float(v))
            else:
                ctx.set_arg_external_array_with_shape((i,), int(v.ctypes.data), v.nbytes, v.shape, 0)
        prog = self._prog
        try:
            prog.launch_kernel(compiled, ctx)
        except Exception as exc:  # Taichi's own error types, as its launch raises them
            from taichi.lang.exception import handle_exception_from_cpp

            raise handle_exception_from_cpp(exc) from None
        if returns is None:
            return None
        prog.synchronize()  # as Taichi does before reading a return value
        return ctx.get_struct_ret_int((0,)) if returns == _INT else ctx.get_struct_ret_float((0,))

    @staticmethod
    def _fits(kinds, dims, args) -> bool:
        if len(args) != len(kinds):
            return False
        for kind, dim, v in zip(kinds, dims, args):
            if kind == _ARRAY and not (type(v) is np.ndarray and v.dtype == np.float64 and v.ndim == dim
                                       and v.flags.c_contiguous):
                return False
            if kind == _INT and not isinstance(v, (int, np.integer)):
                return False
            if kind == _FLOAT and not isinstance(v, (float, int, np.floating, np.integer)):
                return False
        return True

    def _resolve(self, args):
        """What the first call resolved, or None (then every call goes the normal way)."""
        try:
            from taichi.lang import impl, kernel_impl
            from taichi.types import ndarray_type, primitive_types

            primal = self.kernel._primal
            owner = self.kernel._kernel_owner
            # debug mode (bounds checks, assertions) keeps Taichi's own path and its reports
            if (primal.autodiff_mode != kernel_impl.AutodiffMode.NONE or primal.has_print
                    or impl.current_cfg().debug):
                return None
            annotations = [a.annotation for a in primal.arguments]
            if not annotations or not isinstance(annotations[0], kernel_impl.template):
                return None
            kinds, dims = [], []
            for anno, v in zip(annotations[1:], args):
                if id(anno) in primitive_types.integer_type_ids and kernel_impl.is_signed(kernel_impl.cook_dtype(anno)):
                    kinds.append(_INT)
                elif id(anno) in primitive_types.real_type_ids:
                    kinds.append(_FLOAT)
                elif (isinstance(anno, ndarray_type.NdarrayType) and type(v) is np.ndarray
                      and v.dtype == np.float64 and anno.dtype == ti.f64):
                    kinds.append(_ARRAY)
                else:
                    return None
                dims.append(v.ndim if kinds[-1] == _ARRAY else 0)
            if len(kinds) != len(args):
                return None
            instance_id, _ = primal.mapper.lookup((owner, *args))
            t_kernel = primal.compiled_kernels[(primal.func, instance_id, primal.autodiff_mode)]
            prog = impl.get_runtime().prog
            compiled = prog.compile_kernel(prog.config(), prog.get_device_caps(), t_kernel)
            # valid until Taichi restarts (then every call goes Taichi's way, which reports the
            # stale kernel owner instead of launching into a freed program)
            self._prog, self._runtime = prog, impl.get_runtime()
            ret = primal.return_type
            if ret is None:
                returns = None
            elif len(ret) == 1 and ret[0] in primitive_types.integer_types and kernel_impl.is_signed(
                    kernel_impl.cook_dtype(ret[0])):
                returns = _INT
            elif len(ret) == 1 and ret[0] in primitive_types.real_types:
                returns = _FLOAT
            else:
                return None
            return t_kernel, compiled, kinds, dims, returns
        except (AttributeError, KeyError, TypeError, ImportError):
            return None
