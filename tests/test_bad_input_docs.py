"""Documentation drift: the block masses the README quotes are read from the compiled scenarios,
so a change to a shipped scenario that changes its block fails here until the README follows."""

import re
from pathlib import Path

import pytest

import dsl

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text(encoding="utf-8")


def block_mass(scenario: str, block: str = "b1") -> float:
    compiled = dsl.compile(dsl.load(ROOT / scenario))
    return compiled.effective["derived"]["blocks"][block]["mass"]  # [kg]


@pytest.mark.parametrize("scenario, pattern, unit", [
    ("scenarios/highwall_drapery.yaml", r"`scenarios/highwall_drapery\.yaml` \([^)]*?([\d.]+) t block\)", 1e3),
    ("scenarios/verification/drapery_behind.yaml",
     r"`scenarios/verification/drapery_behind\.yaml` \([^)]*?sphere of ([\d.]+) kg", 1.0),
])
def test_readme_block_mass_is_the_compiled_one(scenario, pattern, unit):
    match = re.search(pattern, README)
    assert match, f"the README no longer quotes the block of {scenario} as the test expects"
    quoted = match.group(1)
    decimals = len(quoted.split(".")[1]) if "." in quoted else 0
    mass = block_mass(scenario) / unit
    # the quoted figure is the compiled mass rounded to the decimals written (1.42 t, 300 kg)
    assert abs(float(quoted) - mass) <= 0.5 * 10 ** -decimals, \
        f"README says {quoted}, the scenario's block is {mass:.4g}"
