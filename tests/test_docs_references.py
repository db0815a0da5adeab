"""Documentation drift, the cheap part (no kernel compiled): every repository path the README and the docs
name exists, and every concrete `tdem` command in their code blocks parses with the CLI's own
parser and names a scenario (with its --set overrides) or a sweep that loads, and every name the
scripts of benchmarks/ and docs/ import from tdem, dsl or viz exists. A renamed file, a removed
option, a moved module or a scenario key that changed fails here until the docs follow."""

import re
import shlex
from pathlib import Path

import pytest

import dsl
from dsl.sweep import is_sweep_file, load_sweep
from tdem.app.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", ROOT / "benchmarks" / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
PATH = re.compile(r"(?<![\w./-])((?:scenarios|benchmarks|tests|tdem|dsl|viz|docs|sweeps)/[\w./*-]*[\w*])")


def _paths():
    for doc in DOCS:
        for m in PATH.finditer(doc.read_text(encoding="utf-8")):
            yield doc.name, m.group(1)


def _commands():
    """(doc, argv) of each `tdem ...` line in a code block, continuation lines joined; synopses
    (with [optional] parts, a|b alternatives or UPPERCASE placeholders) are left out."""
    for doc in DOCS:
        in_block, pending = False, ""
        for line in doc.read_text(encoding="utf-8").splitlines():
            if line.startswith("```"):
                in_block, pending = not in_block, ""
                continue
            if not in_block:
                continue
            line = pending + line
            if line.rstrip().endswith("\\"):
                pending = line.rstrip()[:-1] + " "
                continue
            pending = ""
            for part in line.split("&&"):
                words = shlex.split(part, comments=True)
                if words[:1] != ["tdem"]:
                    continue
                if any(w.startswith("[") or "|" in w or re.fullmatch(r"[A-Z_]+(\.\w+)?", w) for w in words):
                    continue
                yield doc.name, words[1:]


def test_the_docs_name_commands_and_files():
    assert len(list(_paths())) > 50 and len(list(_commands())) > 10  # the scan itself still finds them


@pytest.mark.parametrize("doc,path", sorted(set(_paths())))
def test_every_path_the_docs_name_exists(doc, path):
    found = list(ROOT.glob(path)) if "*" in path else [ROOT / path] if (ROOT / path).exists() else []
    assert found, f"{doc} names {path}, which is not in the repository"


@pytest.mark.parametrize("doc,argv", list(_commands()), ids=lambda v: " ".join(v) if isinstance(v, list) else v)
def test_every_command_in_the_docs_parses_and_its_input_loads(doc, argv):
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:
        if argv == ["--version"] and exc.code == 0:
            return  # it prints the versions and exits, as it should
        pytest.fail(f"{doc}: `tdem {' '.join(argv)}` does not parse")
    target = getattr(args, "scenario", None) or getattr(args, "sweep", None)
    if target is None or not PATH.fullmatch(target):
        return  # no input, or a user's own file of an example (`tdem sweep mc.yaml`)
    assert (ROOT / target).exists(), f"{doc}: `tdem {' '.join(argv)}` names {target}, which does not exist"
    if is_sweep_file(ROOT / target):
        load_sweep(ROOT / target)
    else:  # the keys and values the command sets must be ones the scenario takes
        dsl.load(ROOT / target, overrides=list(getattr(args, "set", None) or ()))


def _project_imports():
    """(script, module, name) of every `from tdem|dsl|viz... import name` in the scripts of
    benchmarks/ and docs/ (not run by the suite, so a moved module breaks them silently)."""
    import ast

    for script in sorted([*(ROOT / "benchmarks").glob("*.py"), *(ROOT / "docs").glob("*.py")]):
        for node in ast.walk(ast.parse(script.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0 \
                    and node.module.split(".")[0] in ("tdem", "dsl", "viz"):
                for alias in node.names:
                    yield script.relative_to(ROOT).as_posix(), node.module, alias.name


@pytest.mark.parametrize("script,module,name", sorted(set(_project_imports())))
def test_scripts_import_what_exists(script, module, name):
    import importlib
    import importlib.util

    mod = importlib.import_module(module)
    assert hasattr(mod, name) or importlib.util.find_spec(f"{module}.{name}") is not None, \
        f"{script}: from {module} import {name}"
