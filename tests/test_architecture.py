"""One direction of flow, checked per package and transitively:

    dsl (YAML, units, geometry; no Taichi) -> tdem engine (fields, kernels; no YAML) -> viz (Rerun)
    and tdem.app (CLI, measurement loop, sweeps, observers) on top of all three.

Every import in the repository's own modules counts, those inside functions too (a lazy import is
still a dependency), and a module is charged with everything it reaches through other modules of
the repository. Two edges are the package's front door, not a dependency of the engine:
``tdem/__main__.py`` (``python -m tdem`` runs the CLI) and the lazy ``tdem.sweep`` attribute of
``tdem/__init__.py`` (the Python API of sweeps).
"""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("dsl", "tdem", "viz")
FRONT_DOOR = {("tdem", "tdem.app.sweeps"), ("tdem.__main__", "tdem.app.cli")}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            out[_module_name(path)] = path
    return out


def _imports(name: str, path: Path, known: dict[str, Path]) -> tuple[set[str], set[str]]:
    """(modules of the repository, top-level outside packages) that module ``name`` imports."""
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    inner, outer = set(), set()
    for node in ast.walk(tree):
        targets = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")
                up = up[:len(up) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            targets = [base] + [f"{base}.{a.name}" for a in node.names]
        for t in targets:
            if t.split(".")[0] in PACKAGES:
                # the longest prefix that is one of our modules
                parts = t.split(".")
                while parts and ".".join(parts) not in known:
                    parts.pop()
                if parts:
                    inner.add(".".join(parts))
            elif t:
                outer.add(t.split(".")[0])
    inner.discard(name)
    return inner, outer


def _graph():
    known = _modules()
    edges, outside = {}, {}
    for name, path in known.items():
        inner, outer = _imports(name, path, known)
        edges[name] = {m for m in inner if (name, m) not in FRONT_DOOR}
        outside[name] = outer
    return edges, outside


def _reach(start: str, edges) -> set[str]:
    seen, todo = set(), [start]
    while todo:
        m = todo.pop()
        for n in edges.get(m, ()):
            if n not in seen:
                seen.add(n)
                todo.append(n)
    return seen


def _layer(module: str) -> str:
    if module == "tdem.app" or module.startswith("tdem.app."):
        return "app"
    return module.split(".")[0]


RULES = {
    # layer: (repository layers it may reach, outside packages it may never reach)
    "dsl": ({"dsl", "tdem"}, {"taichi", "rerun"}),
    "tdem": ({"tdem"}, {"yaml", "rerun"}),
    "viz": ({"viz", "tdem"}, {"yaml"}),
}


def test_each_layer_reaches_only_the_layers_below_it():
    edges, outside = _graph()
    problems = []
    for module in edges:
        layer = _layer(module)
        if layer not in RULES:
            continue
        allowed, banned = RULES[layer]
        reach = _reach(module, edges)
        for m in sorted(reach):
            if _layer(m) not in allowed:
                problems.append(f"{module} reaches {m} ({_layer(m)} layer)")
        for m in sorted(reach | {module}):
            if outside[m] & banned:
                problems.append(f"{module} reaches {m}, which imports {sorted(outside[m] & banned)}")
    assert not problems, "\n".join(sorted(set(problems)))


def test_dsl_never_reaches_taichi_through_the_engine():
    """dsl may use the engine's numpy modules (the Model, effect parameters, gauges), never one that
    imports Taichi."""
    edges, outside = _graph()
    for module in edges:
        if _layer(module) != "dsl":
            continue
        for m in _reach(module, edges) | {module}:
            assert "taichi" not in outside[m], f"{module} reaches {m}, which imports taichi"


def test_no_import_cycle_between_modules_at_import_time():
    """Module-level imports only (what runs when a module is imported) form no cycle."""
    known = _modules()
    top = {}
    for name, path in known.items():
        tree = ast.parse(path.read_text())
        body = ast.Module(body=[n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))],
                          type_ignores=[])
        inner = set()
        for node in body.body:
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if not node.level else [])
            if isinstance(node, ast.ImportFrom) and node.level:
                package = name if path.name == "__init__.py" else name.rpartition(".")[0]
                up = package.split(".")[:len(package.split(".")) - node.level + 1]
                names = [".".join(up + ([node.module] if node.module else []))]
            for t in names:
                parts = t.split(".")
                while parts and ".".join(parts) not in known:
                    parts.pop()
                if parts and ".".join(parts) != name:
                    inner.add(".".join(parts))
        top[name] = inner
    # a package's __init__ importing its own submodules is not a cycle through its children
    for name in top:
        for m in _reach(name, top):
            if name in _reach(m, top) and not (m.startswith(name + ".") or name.startswith(m + ".")):
                raise AssertionError(f"import cycle: {name} <-> {m}")


def test_the_engine_never_imports_the_application():
    edges, _ = _graph()
    for module in edges:
        if _layer(module) == "tdem":
            bad = [m for m in _reach(module, edges) if _layer(m) == "app"]
            assert not bad, f"{module} reaches {bad}"
