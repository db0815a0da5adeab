"""The application layer: the `tdem` command line, the measurement loop (compare, diagnose,
calibrate), sweeps, and the observers and writers of a run.

It sits on top of the three other layers: `dsl` (scenario files -> numpy Model), the engine
(`tdem` minus this package: Taichi fields and kernels) and `viz` (Rerun recordings). Every command
builds its running world through one path, :func:`tdem.app.assembly.assemble`.
"""

from tdem.app.assembly import Assembly, WorldCache, assemble

__all__ = ["Assembly", "WorldCache", "assemble", "sweep"]


def __getattr__(name):
    if name == "sweep":  # tdem.app.sweep(path, out, ...) -> results table
        from tdem.app.sweeps import run

        return run
    raise AttributeError(f"module 'tdem.app' has no attribute {name!r}")
