"""Shared helpers for the physics tests: one Taichi init per process, small model builders."""

import fcntl
import math
import os
import pickle
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

G = 9.81


# The modules that take the most time, longest first (per-module sums of `--durations=0`, a
# cold-cache run of the suite at b9ce1db, session 36, with test_drapery_on_rock.py then cut from
# 40 s to 13 s; a family below comes where its first member does, and counts as its members
# together): with parallel workers (pytest-xdist, `-n` in pyproject.toml, one module per worker at
# a time) they are handed out first, so that no long module starts last and runs alone at the end
# (test_kernel_reuse.py, 30 s, was not listed and came late). xdist itself would hand out the
# modules with the most tests first (its default reorder, switched off in pyproject.toml for this
# order). Only the order changes, never what runs.
LONGEST_FIRST = ["test_sweeps.py", "test_yade_corpus.py", "test_missing_physics.py", "test_drapery_contact.py",
                 "test_stepping.py", "test_drapery_mesh.py", "test_bad_input_fuzz.py", "test_benchmark_scripts.py",
                 "test_kernel_reuse.py", "test_drapery_on_rock.py", "test_broadphase.py", "test_bad_input_cli.py",
                 "test_wire_slope_contact.py", "test_rockfall_runs.py", "test_cli.py", "test_physics_hertz.py",
                 "test_dsl_scenarios.py", "test_mesh_test.py", "test_yade_net_tensile.py", "test_physics_energy.py",
                 "test_rockfall_dsl.py", "test_physics_flight.py", "test_physics_impact.py", "test_physics_slope.py",
                 "test_viz_cli.py", "test_drapery_wire.py"]
# Modules whose Worlds have one layout run on one worker, one after the other (one xdist work unit,
# FamilyScheduling below), so that the later ones take the first one's fields and compiled
# kernels (tdem.fieldpool) or its kept Worlds (tdem.app WorldCache) instead of compiling their
# own on the other worker, and read the small drapery's installation (conftest.small_drapery)
# rather than wait for the other worker to compute it. From `--world-log`: the small verification
# drapery's World (495 spheres) is built in all of the first family, the one-block valley of the
# missing-physics tutorial (1 sphere, 44 facets, its candidate effects) in the second.
FAMILIES = {"small-drapery": ["test_sweeps.py", "test_measure_drapery.py", "test_drapery_effect.py",
                              "test_drapery_scenario.py", "test_fieldpool.py", "test_state.py"],
            "one-block-valley": ["test_tutorial.py", "test_missing_physics.py", "test_one_path.py"]}
FAMILY_OF = {name: family for family, names in FAMILIES.items() for name in names}


def pytest_collection_modifyitems(config, items):
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        return
    rank = {name: k for k, name in enumerate(LONGEST_FIRST)}
    # a family comes where its longest member would, its members together in their own order
    first = {family: min(rank.get(n, len(rank)) for n in names) for family, names in FAMILIES.items()}
    member = {n: k for names in FAMILIES.values() for k, n in enumerate(names)}

    def key(item):
        name = item.path.name
        if name in FAMILY_OF:
            return first[FAMILY_OF[name]], member[name]
        return rank.get(name, len(rank)), 0

    items.sort(key=key)  # stable: file order kept otherwise


def pytest_xdist_make_scheduler(config, log):
    """--dist loadfile with the FAMILIES' modules as one work unit each (xdist hands out a work
    unit whole, to one worker)."""
    if config.getoption("dist") != "loadfile":
        return None
    from xdist.scheduler import LoadFileScheduling

    class FamilyScheduling(LoadFileScheduling):
        def _split_scope(self, nodeid: str) -> str:
            path = nodeid.split("::", 1)[0]
            return FAMILY_OF.get(Path(path).name, path)

    return FamilyScheduling(config, log)


def pytest_addoption(parser):
    parser.addoption("--arch", default=os.environ.get("TDEM_TEST_ARCH", "cpu"), choices=("cpu", "cuda"),
                     help="Taichi arch of the Worlds the tests build in their own process (default cpu, "
                          "or $TDEM_TEST_ARCH); the tdem commands the tests start run on the CPU")
    parser.addoption("--gpu-path", action="store_true",
                     help="every World the tests build takes the GPU's code path on the CPU: loops in "
                          "parallel, one launch per step, no team (a check of that path without a GPU)")
    parser.addoption("--world-log", default=None, metavar="FILE",
                     help="append a line per World the tests build (test, sizes, pooled fields, seconds) "
                          "to FILE and print the totals at the end (tests/world_log.py)")


def pytest_configure(config):
    log = config.getoption("world_log")
    if log:
        import world_log

        if not os.environ.get("PYTEST_XDIST_WORKER") and os.path.exists(log):
            os.remove(log)  # this session's Worlds only (the workers start after this)
        world_log.install(os.path.abspath(log))
    arch = config.getoption("arch")
    if arch != "cpu" and not os.environ.get("PYTEST_XDIST_WORKER"):
        # say it once, before the workers start, when the machine has no such device
        import tdem
        from tdem.backend import BackendUnavailable

        try:
            tdem.init(arch)
        except BackendUnavailable as exc:
            raise pytest.UsageError(str(exc)) from None


def pytest_terminal_summary(terminalreporter, config):
    log = config.getoption("world_log")
    if log:
        import world_log

        terminalreporter.write_line(world_log.summary(os.path.abspath(log)))


@pytest.fixture(scope="session", autouse=True)
def taichi_arch(request):
    import tdem
    from tdem import backend

    # every CPU worker keeps Taichi's default of one thread per core (a race in a parallel loop
    # shows only with several threads); most test Worlds are small and step serially anyway
    # (a missing device was reported by pytest_configure before the workers started)
    tdem.init(request.config.getoption("arch"))
    backend.take_gpu_path(request.config.getoption("gpu_path"))
    yield
    backend.take_gpu_path(False)


@pytest.fixture(scope="session", autouse=True)
def installation_cache(tmp_path_factory):
    """Every drapery installed by the tests goes to one folder of this test session ($TDEM_CACHE,
    shared by the parallel workers and by the commands the tests start), never to the user's
    ~/.cache/tdem: a run starts from the same installation on every machine, and a mesh installed
    once (the same key) is loaded by the next test that installs it."""
    folder = session_folder(tmp_path_factory) / "tdem_cache"
    folder.mkdir(exist_ok=True)
    before = os.environ.get("TDEM_CACHE")
    os.environ["TDEM_CACHE"] = str(folder)
    yield folder
    if before is None:
        os.environ.pop("TDEM_CACHE", None)
    else:
        os.environ["TDEM_CACHE"] = before


def session_folder(tmp_path_factory) -> Path:
    """A folder of this test session that every parallel worker sees (its own base folder when
    the tests run in one process)."""
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent  # the workers' base folders are siblings in this session's folder
    return root


def computed_once(tmp_path_factory, name: str, compute):
    """compute() (a picklable result) once per test session, whichever worker asks first; the
    others wait for it and read it back."""
    folder = session_folder(tmp_path_factory)
    path = folder / f"{name}.pickle"
    with open(folder / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if path.exists():
            return pickle.loads(path.read_bytes())
        value = compute()
        path.write_bytes(pickle.dumps(value))
        return value


@dataclass
class InstalledDrapery:
    """scenarios/verification/drapery_small.yaml compiled, its World, and the World's State right
    after its mesh was installed (settled from the mesh as laid, without the installation cache)."""

    compiled: object
    world: object
    result: object
    """tdem.installation.InstallResult of the installation."""
    installed: object
    """tdem.state.State after it; World.load_state(installed) brings the World back there."""
    laid: np.ndarray
    """(B, 3) [m] body positions as laid, before the installation."""


@pytest.fixture(scope="module")
def small_drapery(tmp_path_factory, taichi_arch):
    """The small verification drapery installed once per session (it settles for ~1.2 s of
    simulated time, ~150 000 steps): a World of the module's own (Taichi may restart between
    modules, see taichi_field_trees), its installation computed once, by whichever module or
    worker needs it first, and loaded into the others."""
    import dsl
    from tdem import World
    from tdem.installation import install

    c = dsl.compile(dsl.load(os.path.join(ROOT, "scenarios", "verification", "drapery_small.yaml")))
    w = World(c.model, safety=0.2)
    blocks = np.array([c.model.body_names.index(n) for n in c.block_names])
    laid = w.body_state()["position"].copy()

    def settle():
        result = install(w, c.drapery["nodes"], blocks, kinetic_threshold=1e-3, max_time=3.0, use_cache=False)
        return result, w.state()

    result, installed = computed_once(tmp_path_factory, "drapery_small_installed", settle)
    w.load_state(installed)
    return InstalledDrapery(c, w, result, installed, laid)


@pytest.fixture(scope="module", autouse=True)
def taichi_field_trees():
    """Taichi frees fields only when it restarts, and one process holds at most 512 field trees
    (a World takes about ten): after a module whose Worlds brought the count past three quarters
    of that, restart Taichi, once that module's Worlds are gone (the process's own world caches
    emptied too), so the whole suite runs in one process. A restart costs the pool (tdem.fieldpool)
    its fields, so a later World of a layout seen before compiles again: at half (256) each worker
    restarted once and rebuilt the small drapery's World (~9 s of CPU) in test_state. The most a
    module added in `--world-log` was 58 trees (test_one_path; test_sweeps 55), well within the
    128 left above three quarters."""
    yield
    from tdem import backend

    if backend.current_arch() is not None and backend.snode_trees() > backend.SNODE_TREE_LIMIT * 3 // 4:
        import gc

        from tdem.app.assembly import process_worlds

        process_worlds().clear()
        gc.collect()
        backend.restart()


def flat_square(half: float = 2.0, z: float = 0.0, n: int = 1):
    """A square floor [-half, half]^2 at height z split into 2 n^2 triangles (vertices, triangles)."""
    xs = np.linspace(-half, half, n + 1)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    verts = np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, z)])
    tris = []
    for i in range(n):
        for j in range(n):
            a = i * (n + 1) + j
            b, c, d = a + (n + 1), a + (n + 1) + 1, a + 1
            tris += [[a, b, c], [a, c, d]]
    return verts, np.array(tris)


def fit_slope(t, y):
    """Least-squares slope dy/dt."""
    return float(np.polyfit(np.asarray(t), np.asarray(y), 1)[0])


def sphere_mass(radius, density):
    return density * 4.0 / 3.0 * math.pi * radius ** 3
