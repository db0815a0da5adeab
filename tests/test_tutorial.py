"""The tutorial's outputs (docs/tutorial-missing-physics.md: compare, diagnose, calibrate) are what
its commands print today: docs/make_tutorial.py runs every command of the tutorial and the test
fails, naming the block, where a block differs from the run (regenerate them with
`python docs/make_tutorial.py`)."""

import difflib
import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_tutorial_outputs_are_from_a_run():
    spec = importlib.util.spec_from_file_location("make_tutorial", ROOT / "docs" / "make_tutorial.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    text = mod.TUTORIAL.read_text()
    assert len(mod.commands(text)) >= 5  # compare, diagnose, calibrate (x2) and a refused key
    new, changed = mod.regenerate(text)
    diff = "".join(difflib.unified_diff(text.splitlines(True), new.splitlines(True), n=1))
    assert not changed, f"stale tutorial blocks {changed}; run python docs/make_tutorial.py\n{diff[:4000]}"
