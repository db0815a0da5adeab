"""One direction of flow: dsl (no Taichi) -> tdem engine (no YAML, no dsl, no viz) -> viz."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def test_engine_reads_no_yaml_and_knows_no_dsl_or_viz():
    for path in (ROOT / "tdem").rglob("*.py"):
        if path.name == "cli.py" or "sweeps" in path.relative_to(ROOT).parts:
            continue  # the application layer (the CLI, sweeps) joins the three
        bad = imported_modules(path) & {"yaml", "dsl", "viz", "rerun"}
        assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


def test_dsl_never_imports_taichi_or_viz():
    for path in (ROOT / "dsl").rglob("*.py"):
        bad = imported_modules(path) & {"taichi", "viz", "rerun"}
        assert not bad, f"{path.relative_to(ROOT)} imports {bad}"
