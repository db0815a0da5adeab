"""Documentation drift, the results: what the README's "What the drapery does to a block behind
it" quotes of the main job and its twin without the drapery. The twin is run here (one block, 5.6
s simulated, ~10k steps); the main job takes minutes, so its figures are checked against the
reductions the README draws from them, which a stale headline beside new figures fails."""

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text(encoding="utf-8")
SECTION = README[README.index("### What the drapery does to a block behind it"):]
SECTION = SECTION[:SECTION.index("\n### ", 1)]

NUMBER = r"([\d.]+)"
MAIN = re.compile(r"`scenarios/highwall_drapery\.yaml` \(24 m.*?crosses the toe gauge at " + NUMBER
                  + r" s with \*\*" + NUMBER + r" m/s and\s+" + NUMBER + r" kJ\*\*", re.S)
TWIN = re.compile(r"`scenarios/highwall_no_drapery\.yaml`.*?crosses the toe gauge at " + NUMBER
                  + r" s with \*\*" + NUMBER + r" m/s and\s+" + NUMBER + r" kJ\*\*", re.S)
REDUCTION = re.compile(r"the drapery takes \*\*(\d+) %\*\* off the toe speed and \*\*(\d+) %\*\* off the\s+energy")
FIELD = re.compile(r"the main job (\d+) %\s+\((\d+) % less energy\)")


def quoted(pattern) -> list[str]:
    match = pattern.search(SECTION)
    assert match, f"the README no longer quotes {pattern.pattern[:60]}... as this test reads it"
    return list(match.groups())


def half_unit(text: str) -> float:
    """Half the last digit written: the rounding interval of a quoted figure."""
    return 0.5 * 10.0 ** -(len(text.split(".")[1]) if "." in text else 0)


def rounds_to(value: float, text: str) -> bool:
    return abs(value - float(text)) <= half_unit(text) * (1 + 1e-9)


def reduction_interval(main: str, twin: float) -> tuple[float, float]:
    """[%] off the twin's value that a main job figure quoted as ``main`` can be."""
    lo, hi = float(main) - half_unit(main), float(main) + half_unit(main)
    return 100.0 * (1.0 - hi / twin), 100.0 * (1.0 - lo / twin)


@pytest.fixture(scope="module")
def twin(tmp_path_factory):
    from tdem.app.cli import run_scenario

    out = tmp_path_factory.mktemp("twin") / "highwall_no_drapery"
    outcome = run_scenario(ROOT / "scenarios" / "highwall_no_drapery.yaml", out, recording=False, quiet=True)
    assert outcome.exit_code == 0, outcome.message
    crossings = json.loads((out / "summary.json").read_text())["blocks"]["b1"]["gauge_crossings"]
    return next(c for c in crossings if c["gauge"] == "toe")  # (the first: they are in time order)


def test_the_twins_toe_crossing_is_the_one_quoted(twin):
    t, speed, energy_kj = quoted(TWIN)
    assert rounds_to(twin["t"], t), (twin["t"], t)
    assert rounds_to(twin["speed"], speed), (twin["speed"], speed)
    assert rounds_to(twin["kinetic_energy"] / 1e3, energy_kj), (twin["kinetic_energy"], energy_kj)


def test_the_drapery_reductions_follow_from_the_quoted_runs(twin):
    """The percentages are 1 - main job / twin of the toe speed and energy: the main job's figures
    as quoted (to their rounding), the twin's as run."""
    _, speed, energy_kj = quoted(MAIN)
    by_speed = reduction_interval(speed, twin["speed"])
    by_energy = reduction_interval(energy_kj, twin["kinetic_energy"] / 1e3)
    for said in (quoted(REDUCTION), quoted(FIELD)):
        off_speed, off_energy = (float(x) for x in said)
        # a whole percent written: the true reduction within half a percent of it
        assert by_speed[0] - 0.5 <= off_speed <= by_speed[1] + 0.5, (said, by_speed)
        assert by_energy[0] - 0.5 <= off_energy <= by_energy[1] + 0.5, (said, by_energy)
