"""Property-based fuzzing of every input a user writes (tests/fuzz_cases.py has the generators and
the property): for each generated scenario file, ``--set`` value, measurement CSV, sweep file and
plugin file the command exits 0, or exits 2 with one paragraph naming the file and a line or a
key - never a traceback, a hang or a half-written output folder.

Seeded (``derandomize``: the same inputs on every run) and sized for CI; validate-only paths, so
no case compiles a kernel. ``python benchmarks/fuzz_inputs.py`` runs many more.
"""

from __future__ import annotations

import itertools
import os

import pytest
from hypothesis import HealthCheck, given, settings

import fuzz_cases as fz

CI = settings(derandomize=True, deadline=None, database=None, print_blob=True,
              suppress_health_check=list(HealthCheck))
SCALE = float(os.environ.get("TDEM_FUZZ_SCALE", "1"))
"""Examples per test are SCALE times the CI numbers (benchmarks/fuzz_inputs.py raises it)."""


def examples(n: int) -> int:
    return max(1, int(round(n * SCALE)))
_counter = itertools.count()


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


def _case_dir(work):
    d = work / f"case{next(_counter)}"
    d.mkdir()
    return d


def scenario_case(work, text: str, kind: str, also_run: bool = True) -> int:
    d = _case_dir(work)
    path = d / "case.yaml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    fz.count(kind)
    code = fz.check_cli(["validate", str(path)], (str(path),), f"{kind}: {text!r}")
    if code == 2 and also_run:  # what validate refuses, run refuses before writing anything
        out = d / "out"
        run = fz.check_cli(["run", str(path), "--out", str(out), "--no-recording"], (str(path),),
                           f"run of {kind}: {text!r}", out_dir=out)
        assert run == 2, f"validate refused but run exited {run}: {kind}: {text!r}"
    return code


@settings(CI, max_examples=examples(80))
@given(fz.scenario_texts())
def test_scenario_files(work, case):
    kind, text = case
    scenario_case(work, text, kind)


@settings(CI, max_examples=examples(80))
@given(fz.set_overrides())
def test_set_values(work, case):
    kind, base, overrides = case
    d = _case_dir(work)
    path = d / f"{base}.yaml"
    path.write_text(fz.BASES[base])
    fz.count(kind)
    argv = ["validate", str(path)] + [a for o in overrides for a in ("--set", o)]
    fz.check_cli(argv, (str(path),), f"{kind}: {overrides!r}", overrides=tuple(overrides))


@settings(CI, max_examples=examples(60))
@given(fz.sweep_texts())
def test_sweep_files(work, case):
    kind, text = case
    d = _case_dir(work)
    (d / "base.yaml").write_text(fz.BASES["incline"])
    path = d / "sweep.yaml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    fz.count(kind)
    fz.check_cli(["validate", str(path)], (str(path), str(d / "base.yaml"), "base.yaml"),
                 f"{kind}: {text!r}")


@settings(CI, max_examples=examples(60))
@given(fz.measurement_csvs())
def test_measurement_csvs(work, case):
    kind, text = case
    d = _case_dir(work)
    path = d / "measured.csv"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    fz.count(kind)
    fz.check_measurement(path, f"{kind}: {text!r}")


@settings(CI, max_examples=examples(30))
@given(fz.plugin_files())
def test_plugin_files(work, case):
    kind, source, params = case
    d = _case_dir(work)
    (d / "plugin.py").write_text(source)
    scen = d / "scenario.yaml"
    scen.write_text(fz.BASES["incline"] + "effects:\n  plugins:\n    - {file: plugin.py, params: "
                    + fz.yaml.safe_dump(params, default_flow_style=True).strip() + "}\n")
    fz.count(kind)
    # through tdem validate, which loads plugins and checks their parameters as run does
    fz.check_cli(["validate", str(scen)], (str(scen),), f"{kind}: {params!r}: {source!r}")
