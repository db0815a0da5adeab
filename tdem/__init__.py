"""tdem engine: Taichi fields and kernels for rockfall DEM.

`tdem.model` is pure numpy and importable without Taichi; `World` and `init` load Taichi lazily so
that `dsl` (which must not import Taichi) can use the Model dataclass.
"""

from tdem.model import ContactLaw, Model

__all__ = ["ContactLaw", "Model", "World", "init", "sweep"]
__version__ = "0.1.0"


def __getattr__(name):
    if name == "World":
        from tdem.world import World

        return World
    if name == "init":
        from tdem.backend import init

        return init
    if name == "sweep":  # tdem.sweep(path, out, ...) -> results table (tdem.app.sweeps.run)
        from tdem.app.sweeps import run

        return run
    raise AttributeError(f"module 'tdem' has no attribute {name!r}")
