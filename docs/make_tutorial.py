"""Regenerate the outputs shown in docs/tutorial-missing-physics.md by running its commands.

    python docs/make_tutorial.py           # rewrite every output block from a real run
    python docs/make_tutorial.py --check   # exit 1 and name the blocks that differ (tests run this)

Every ```bash block of the tutorial that holds one `tdem ...` command (lines joined at a trailing
backslash) is followed by a plain ``` block with what the command printed (standard error, then
standard output, as a terminal shows a run of it; Taichi's own start-up lines left out). The commands run in this process
(tdem.app.cli.main), from a scratch folder that links the repository's scenarios/ and tests/, so their
relative paths and `--out runs/...` folders read as in the text and nothing is written into the
checkout. Runs are deterministic on the CPU, so the blocks are too.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import re
import shlex
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TUTORIAL = ROOT / "docs" / "tutorial-missing-physics.md"
BLOCK = re.compile(r"```bash\n(?P<cmd>.*?)\n```\n\n```\n(?P<out>.*?)```\n", re.S)


def commands(text: str) -> list[tuple[re.Match, list[str]]]:
    """(match, argv) of every bash block with one tdem command followed by an output block."""
    out = []
    for m in BLOCK.finditer(text):
        cmd = m.group("cmd").replace("\\\n", " ")
        if cmd.count("\n") or not cmd.strip().startswith("tdem "):
            continue
        out.append((m, shlex.split(cmd)[1:]))
    return out


def run(argv: list[str]) -> str:
    """What `tdem ARGV` prints (stderr, then stdout), run in this process."""
    from tdem.app.cli import main

    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        main(argv)
    text = err.getvalue() + out.getvalue()
    lines = [line.rstrip() for line in text.strip("\n").splitlines() if not line.startswith("[Taichi]")]
    return "\n".join(lines) + "\n"


def regenerate(text: str) -> tuple[str, list[str]]:
    """(the tutorial with every output block from a real run, the commands whose block changed)."""
    sys.path.insert(0, str(ROOT))
    import taichi  # noqa: F401  (its banner is printed on import, not by a command)

    changed, parts, last = [], [], 0
    here = os.getcwd()
    with tempfile.TemporaryDirectory() as tmp:
        for name in ("scenarios", "tests"):
            os.symlink(ROOT / name, Path(tmp) / name)
        os.chdir(tmp)
        try:
            for k, (m, argv) in enumerate(commands(text)):
                new = run(argv)
                if new != m.group("out"):
                    changed.append(f"tdem {argv[0]} ... (command {k + 1})")
                parts += [text[last:m.start("out")], new]
                last = m.end("out")
        finally:
            os.chdir(here)
    parts.append(text[last:])
    return "".join(parts), changed


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="only compare; exit 1 when a block differs")
    a = ap.parse_args()
    text = TUTORIAL.read_text()
    new, changed = regenerate(text)
    if a.check:
        for c in changed:
            print(f"{TUTORIAL.name}: the output of `{c}` differs from a run")
        return 1 if changed else 0
    TUTORIAL.write_text(new)
    print(f"{TUTORIAL}: {len(commands(text))} output blocks, {len(changed)} changed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
