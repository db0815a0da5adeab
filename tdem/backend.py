"""Taichi start-up: one `ti.init` per process, f64 by default."""

from __future__ import annotations

import os

import taichi as ti

from tdem import kernel_reuse

_ARCHS = {"cpu": "cpu", "cuda": "cuda", "gpu": "gpu", "vulkan": "vulkan"}
_current: str | None = None
_options: dict = {}
SNODE_TREE_LIMIT = 512
"""Taichi's most field trees (SNode trees) in one process; each World allocates about ten, and
they are freed only by a restart of Taichi (see restart)."""


class BackendUnavailable(RuntimeError):
    """The requested arch has no device here: Taichi would silently run on the CPU instead."""


class BackendInUse(BackendUnavailable):
    """Taichi already runs in this process with another arch or thread count (it starts once per
    process; restart() would invalidate every World and field made so far)."""


def init(arch: str = "cpu", threads: int | None = None, debug: bool = False) -> str:
    """Initialise Taichi once (later calls with the same arch are no-ops).

    arch: "cpu" or "cuda" (or "gpu"/"vulkan"); positions, velocities and all physics run in f64.
    threads: CPU worker threads (default None: all cores, which other processes may share). Given
    explicitly, the process owns them: Worlds from CPU_OWNED_THREADS_THRESHOLD spheres step as a
    team (parallel_threshold). A later call with threads None keeps the current count. Returns
    the arch in use. Raises BackendUnavailable when a GPU arch is asked for and Taichi finds no
    such device (it would fall back to the CPU without saying so in anything a run writes), and
    BackendInUse when Taichi already runs with another arch or thread count.
    """
    global _current
    if arch not in _ARCHS:
        raise ValueError(f"unknown arch {arch!r}; choose one of {sorted(_ARCHS)}")
    if threads is not None and int(threads) < 1:
        raise ValueError(f"threads must be 1 or more, got {threads}")
    if _current is not None:
        if _current != arch:
            raise BackendInUse(f"Taichi already runs on {_current!r} in this process (one arch per "
                               f"process); start a new process for --arch {arch}")
        if threads is not None and int(threads) != (_options.get("threads") or 0):
            running = (f"{cpu_threads()} chosen CPU thread(s)" if _options.get("threads") else
                       f"Taichi's default CPU threads (one per core, {cpu_threads()} here, not chosen)")
            raise BackendInUse(f"Taichi already runs in this process with {running}; --threads {threads} "
                               "needs a new process (Taichi starts once per process)")
        return _current
    chosen_log = os.environ.get("TDEM_TAICHI_LOG")
    # Taichi warns twice where a device arch has no driver (a library not found, "falling back to
    # CPU") before the one error below says so: quiet while it starts on a device, WARN once it did
    quiet_start = arch != "cpu" and not chosen_log
    kwargs = dict(
        arch=getattr(ti, _ARCHS[arch]),
        default_fp=ti.f64,
        default_ip=ti.i32,
        offline_cache=True,
        # No fast math: with it LLVM reassociates and contracts float operations differently in
        # each compiled World, so the same block in a bigger world (a sweep batch) drifted from
        # the same block alone by round-off, which the impacts amplify (0.8 m of run-out on the
        # highwall). Without it the results are bit for bit the same, and CPU steps no slower.
        fast_math=False,
        # Taichi's own IR optimisations (CFG store forwarding, dead-store elimination, whole-kernel
        # CSE) cost most of the compile time and grow faster than linearly with the kernel, and the
        # many-steps kernel holds a whole step and the Verlet rebuild in one loop body; LLVM -O3
        # still optimises the code. Without them a World compiles in half the time (5 s against 10 s
        # of CPU for the highwall block), steps as fast, and gives the same state bit for bit.
        advanced_optimization=False,
        debug=debug,
        log_level=chosen_log or (ti.ERROR if quiet_start else ti.WARN),
    )
    if threads:
        kwargs["cpu_max_num_threads"] = int(threads)
    _plain_source_positions()
    ti.init(**kwargs)
    kernel_reuse.install()  # a World built like a gone one takes its compiled kernels
    _options.update(arch=arch, threads=threads, debug=debug)
    used = actual_arch()
    if arch != "cpu" and used == "cpu":
        ti.reset()
        raise BackendUnavailable(f"--arch {arch}: Taichi found no {arch} device on this machine (it "
                                 "would run on the CPU instead); run with --arch cpu, or on a "
                                 f"machine with a working {arch} driver")
    if quiet_start:
        ti.set_logging_level(ti.WARN)
    _current = arch
    return arch


def _plain_source_positions() -> None:
    """Make Taichi's reading of kernel sources cheap (Taichi 1.7 only; others are left alone).

    Taichi turns every kernel of every World into IR, also when its offline cache then holds
    the compiled kernel, and on the way (1) formats for every statement and expression a source
    excerpt with a caret line, run through textwrap, for error messages, and (2) reads each
    @ti.func's source from its file again at every call site (and finds the file through
    inspect.getmodule, a scan of sys.modules). Both were ~0.4 s of the 1.4 s a highwall World
    takes to start with a warm cache. Kept: file, line, function and the source line (what an
    error needs to say where); each function's source and file are looked up once per process.
    """
    from taichi.lang import kernel_impl
    from taichi.lang.ast import ast_transformer_utils as utils

    context = getattr(utils, "ASTTransformerContext", None)
    read = getattr(kernel_impl, "getsourcelines", None)
    if (not ti.__version__[:2] == (1, 7) or context is None or read is None
            or getattr(context, "_tdem_plain", False)):
        return
    sources: dict = {}

    def getsourcelines(obj):
        if obj not in sources:
            lines, first = read(obj)
            sources[obj] = (tuple(lines), first)
        lines, first = sources[obj]
        return list(lines), first

    kernel_impl.getsourcelines = getsourcelines
    find_file = getattr(kernel_impl, "getsourcefile", None)
    if find_file is not None:
        files: dict = {}

        def getsourcefile(obj):
            if obj not in files:
                files[obj] = find_file(obj)
            return files[obj]

        kernel_impl.getsourcefile = getsourcefile

    def get_pos_info(self, node):
        line = node.lineno + self.lineno_offset
        return (f'File "{self.file}", line {line}, in {self.func.func.__name__}:\n'
                f"{self.src[node.lineno - 1]}\n")

    context.get_pos_info = get_pos_info
    _cheap_declaration_sites(kernel_impl)
    context._tdem_plain = True


def _cheap_declaration_sites(kernel_impl) -> None:
    """Two more of Taichi 1.7's Python costs that grow with the caller, not with the work.

    Every field and every dense SNode records where it was declared, as the whole Python stack
    formatted with its source lines (0.8 ms a field at a test's depth of ~60 frames, 0.3 ms from
    a script; a World declares a few hundred): it is cut to the innermost frames, those an error
    about the field names. And every parse of a kernel or @ti.func source (one per call site)
    runs each of its lines through textwrap.fill (17 us a line): the same lines give the same
    text, so each distinct line is filled once per process."""
    import textwrap
    import traceback

    from taichi.lang import impl, snode

    def get_traceback(stacklevel=1):
        frames = traceback.extract_stack(limit=stacklevel + 1 + DECLARATION_FRAMES)[: -1 - stacklevel]
        return "".join(traceback.format_list(frames))

    for module in (impl, snode):
        if getattr(module, "get_traceback", None) is not None:
            module.get_traceback = get_traceback

    filled: dict = {}

    class _FilledOnce:
        """kernel_impl's textwrap, with fill(line, tabsize=4, width=9999) kept per line."""

        dedent = staticmethod(textwrap.dedent)

        @staticmethod
        def fill(text, **kwargs):
            key = (text, tuple(sorted(kwargs.items())))
            out = filled.get(key)
            if out is None:
                out = filled[key] = textwrap.fill(text, **kwargs)
            return out

        def __getattr__(self, name):
            return getattr(textwrap, name)

    if getattr(kernel_impl, "textwrap", None) is textwrap:
        kernel_impl.textwrap = _FilledOnce()


DECLARATION_FRAMES = 8
"""Frames of the stack a Taichi field keeps as the place it was declared (its error messages)."""


def actual_arch() -> str:
    """The arch Taichi runs on now: 'cpu' (x64, arm64), 'cuda', 'vulkan', 'metal'..."""
    name = ti.lang.impl.current_cfg().arch.name
    return "cpu" if name in ("x64", "arm64") else name


def current_arch() -> str | None:
    return _current


def snode_trees() -> int:
    """Field trees allocated in this Taichi process (never more than SNODE_TREE_LIMIT)."""
    return int(ti.lang.impl.get_runtime().prog.get_snode_tree_size())


CPU_PARALLEL_THRESHOLD = 4096
"""Spheres from which a World on several CPU threads of Taichi's default count (one per core, which
other processes may share: the test suite's workers, a sweep's) steps as a team: a member spins at
every barrier, and one whose partner lost its core waits a scheduler slice there."""

CPU_OWNED_THREADS_THRESHOLD = 256
"""The same where the threads were chosen (tdem.init(threads=N), `tdem run --threads N`): the
process owns them. Measured with two threads, a team against one thread, the same states bit for
bit, 2 cores otherwise idle (`python benchmarks/bench_team.py`, benchmarks/README.md): the settled
pile 1.22-1.67x from 100 to 2000 spheres, `tdem run` of the small verification drapery (495
spheres, 937 wires) 1.27x and of the main job (2177 spheres, 4239 wires) 1.14x; a scratch run
before it had 100 spheres at 1.0x and 200 at 1.35x, so below ~200 the gain is within the
machine's swings."""


def cpu_threads() -> int:
    """Taichi's CPU threads in this process: the count chosen at init, else one per core."""
    return int(_options.get("threads") or os.cpu_count() or 1)


def recorded_cpu_threads() -> int | None:
    """The CPU threads a run's output names (summary.json, a sweep's run records): cpu_threads()
    on the CPU, None on a GPU."""
    return cpu_threads() if actual_arch() == "cpu" else None


_gpu_path = False


def take_gpu_path(on: bool = True) -> None:
    """Make the Worlds built from now on take a GPU's code path on any arch: loops in parallel,
    one launch per step, no CPU team (parallel_threshold 0, cpu_team_size 1). A check of that
    path where no GPU is at hand (the test suite's ``--gpu-path``); slow on a CPU."""
    global _gpu_path
    _gpu_path = bool(on)


def on_gpu_path() -> bool:
    """Whether the Worlds built now take a GPU's code path on any arch (take_gpu_path)."""
    return _gpu_path


def parallel_threshold() -> int:
    """Spheres from which a World shares its loops among threads on the current arch (below it,
    one thread runs many steps per launch): on a GPU always, one launch per step (a serial loop
    there runs on one GPU thread); on a CPU with one thread never (the same loops, fewer
    launches: the dense pile of benchmarks/bench_pile.py at 10k spheres ran 4.35e6
    sphere-steps/s serial, 4.15e6 parallel on one thread); on several CPU threads from
    CPU_OWNED_THREADS_THRESHOLD where they were chosen, else from CPU_PARALLEL_THRESHOLD, as a
    team sharing many-steps launches (tdem.World ``cpu_team``)."""
    if _gpu_path or actual_arch() != "cpu":
        return 0
    if cpu_threads() == 1:
        return 2 ** 31 - 1
    return CPU_OWNED_THREADS_THRESHOLD if _options.get("threads") else CPU_PARALLEL_THRESHOLD


def cpu_team_size() -> int:
    """Threads that step a World above the parallel threshold together in one launch on this CPU
    (World ``team``): Taichi's threads, at most the cores this process may run on; 1 on a GPU."""
    if _gpu_path or actual_arch() != "cpu":
        return 1
    cores = usable_cores()
    return max(1, min(int(_options.get("threads") or cores), cores))


def usable_cores() -> int:
    """The CPU cores this process may run on (its affinity mask; the CPU count where it has none)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def restart() -> None:
    """Restart Taichi with the same options, freeing every field (a long-lived process that builds
    many Worlds, e.g. the test suite, does this before it nears SNODE_TREE_LIMIT). Every World
    and field made before is invalid afterwards; kernels compile again (from the offline cache)."""
    global _current
    if _current is None:
        return
    from tdem import fieldpool

    fieldpool.clear()  # the pool's fields die with this Taichi
    ti.reset()
    _current = None
    init(**_options)
