"""Loading a sweep file: validation against :data:`dsl.sweep_schema.SWEEP`, the sampled points
and the runs (each a list of ``--set`` overrides of the base scenario), and the signatures that
say which runs may share one world. No Taichi.

    sweep = dsl.sweep.load_sweep("sweeps/highwall_mc.yaml")
    sweep.runs[0].overrides   # ['blocks.0.release.velocity.0=1.37', 'seed=0']
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path
from statistics import NormalDist
from typing import Any

import numpy as np

from tdem.laws.params import OUTSIDE_THE_STEP

from .errors import ScenarioError
from .scenario import Scenario, load
from .sweep_schema import SWEEP
from .validate import validate
from .yamlsource import SourceMap, load_yaml_file, parse_yaml


@dataclass
class RunSpec:
    """One run of a sweep: ``run_id`` (r000000...), its ``index`` in the plan, the sampled
    ``point`` and ``replicate``, the scenario ``seed`` (None: the scenario's own), the varied
    ``values`` by column name, and the ``overrides`` that make its scenario."""

    run_id: str
    index: int
    point: int
    replicate: int
    seed: int | None
    values: dict[str, Any]
    overrides: list[str]


@dataclass
class Sweep:
    tree: dict
    source: SourceMap
    file: str
    base_dir: Path
    runs: list[RunSpec] = field(default_factory=list)

    @property
    def name(self) -> str:
        return self.tree["sweep"]

    @property
    def scenario_path(self) -> Path:
        p = Path(self.tree["scenario"])
        return p if p.is_absolute() else self.base_dir / p

    @property
    def columns(self) -> list[str]:
        return [v.get("name", v["key"]) for v in self.tree["vary"]]

    def digest(self) -> str:
        """Hash of what decides the runs (the validated tree and the base scenario's text)."""
        h = hashlib.sha256(json.dumps(self.tree, sort_keys=True).encode())
        h.update(self.scenario_path.read_bytes())
        return h.hexdigest()[:16]

    def load_run(self, run: RunSpec) -> Scenario:
        """The run's validated scenario (a bad varied value is a ScenarioError at the sweep
        file's vary entry)."""
        try:
            return load(self.scenario_path, overrides=run.overrides)
        except ScenarioError as exc:
            if exc.file != "--set":
                raise
            where = self._blame(exc.key)
            vals = ", ".join(f"{k} = {json.dumps(v)}" for k, v in run.values.items())
            raise self.source.error(where, f"run {run.run_id} ({vals or 'base scenario'}"
                                    f"{'' if run.seed is None else f', seed {run.seed}'}) makes an "
                                    f"invalid scenario: key '{exc.key}': {exc.message}") from None

    def _blame(self, key: str | None) -> tuple:
        if key:
            norm = key.replace("[", ".").replace("]", "")
            for i, v in enumerate(self.tree["vary"]):
                if norm.startswith(v["key"].replace("[", ".").replace("]", "")) or \
                        v["key"].replace("[", ".").replace("]", "").startswith(norm):
                    return ("vary", i, "key")
            for i, s in enumerate(self.tree["set"]):
                if s.split("=", 1)[0].strip().replace("[", ".").replace("]", "") == norm:
                    return ("set", i)
            if norm == "seed":
                return ("seeds",) if "seeds" in self.tree else ("replicates",)
        return ("vary",)


def load_sweep(path: str | Path) -> Sweep:
    """Load and validate a sweep file and expand its runs; a ScenarioError names the file, line
    and key of the first problem (the sweep's or, for a bad base scenario, the scenario's)."""
    path = Path(path)
    data, source = load_yaml_file(path)
    return _finish(data, source, str(path), path.resolve().parent)


def is_sweep_file(path: str | Path) -> bool:
    """Whether the YAML file at `path` is a sweep file (a mapping with a top-level `sweep` key),
    not a scenario; False for a file that cannot be read or parsed (the scenario loader then
    reports that)."""
    try:
        data, _ = load_yaml_file(path)
    except ScenarioError:
        return False
    return isinstance(data, dict) and "sweep" in data


def loads_sweep(text: str, file: str = "<string>", base_dir: str | Path | None = None) -> Sweep:
    data, source = parse_yaml(text, file)
    return _finish(data, source, file, Path(base_dir or ".").resolve())


def _finish(data: Any, source: SourceMap, file: str, base_dir: Path) -> Sweep:
    if not isinstance(data, dict):
        raise ScenarioError("a sweep file must be a mapping (sweep, scenario, vary...)", file=file,
                            line=1)
    # `values` may hold any YAML value: check it is a non-empty list here, validate the rest
    values: dict[int, list] = {}
    vary = data.get("vary")
    if isinstance(vary, list):
        for i, item in enumerate(vary):
            if isinstance(item, dict) and "values" in item:
                v = item["values"]
                if not isinstance(v, list) or not v:
                    raise source.error(("vary", i, "values"), "expected a non-empty list of values")
                values[i] = v
                item = dict(item)
                item["values"] = [0.0]
                vary[i] = item
    tree = validate(data, source, SWEEP)
    for i, v in values.items():
        tree["vary"][i]["values"] = copy.deepcopy(v)
    sweep = Sweep(tree=tree, source=source, file=file, base_dir=base_dir)
    _check(sweep)
    sweep.runs = _expand(sweep)
    return sweep


MAX_RUNS = 100_000
"""Most runs one sweep file may plan (points x replicates); each is a scenario checked up front."""


def check_runs(sweep: Sweep) -> list[Scenario]:
    """Every run's validated scenario, in plan order: what ``tdem sweep`` checks before it writes
    anything and ``tdem validate SWEEP`` reports. The first bad run is a ScenarioError at the
    sweep file's key that makes it (see :meth:`Sweep.load_run`)."""
    return [sweep.load_run(r) for r in sweep.runs]


def _run_count(sweep: Sweep) -> int:
    t = sweep.tree
    if not t["vary"]:
        points = 1
    elif t["method"] == "grid":
        points = 1
        for v in t["vary"]:
            points *= len(v.get("values", [None]))
    else:
        points = int(t.get("samples", 1))
    return points * int(t["replicates"])


def _check(sweep: Sweep) -> None:
    t, src = sweep.tree, sweep.source
    if not sweep.scenario_path.is_file():
        raise src.error(("scenario",), f"base scenario file not found: {sweep.scenario_path}")
    for i, s in enumerate(t["set"]):
        if "=" not in s:
            raise src.error(("set", i), f"expected 'key.path=value', got '{s}'")
    names: dict[str, int] = {}
    for i, v in enumerate(t["vary"]):
        name = v.get("name", v["key"])
        if name in names:
            raise src.error(("vary", i, "name" if "name" in v else "key"), f"column '{name}' is "
                            f"also vary[{names[name]}]; give each varied key its own name")
        names[name] = i
        d = v.get("distribution")
        if d is not None:
            if d["kind"] in ("uniform", "triangular") and d["min"] > d["max"]:
                raise src.error(("vary", i, "distribution", "min"), "min exceeds max")
            if d["kind"] == "triangular" and not d["min"] <= d["mode"] <= d["max"]:
                raise src.error(("vary", i, "distribution", "mode"), "mode must lie in [min, max]")
            if t["method"] == "grid":
                raise src.error(("vary", i, "distribution"), "method grid takes `values`; use "
                                "method random or latin_hypercube to draw from a distribution")
    if t["method"] != "grid" and t["vary"] and "samples" not in t:
        raise src.error(("samples",), f"method {t['method']} needs `samples`, the number of points")
    if "seeds" in t:
        if ("replicates",) in src.locations and t["replicates"] != len(t["seeds"]):
            raise src.error(("seeds",), f"{len(t['seeds'])} seeds for {t['replicates']} "
                            "replicates: give one seed per replicate")
        t["replicates"] = len(t["seeds"])
    n = _run_count(sweep)
    if n > MAX_RUNS:
        key = ("replicates",) if t["replicates"] > 1 and ("replicates",) in src.locations else \
            ("samples",) if t["method"] != "grid" else ("vary",)
        raise src.error(key, f"the sweep makes {n:.3g} runs, more than the {MAX_RUNS} one sweep "
                        "file may plan; split it into several sweeps")


def _inverse_cdf(d: dict, u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 1e-12, 1.0 - 1e-12)
    kind = d["kind"]
    if kind == "uniform":
        return d["min"] + u * (d["max"] - d["min"])
    if kind == "normal":
        z = np.array([NormalDist().inv_cdf(float(x)) for x in u])
        x = d["mean"] + d["std"] * z
        return np.clip(x, d.get("min", -np.inf), d.get("max", np.inf))
    if kind == "lognormal":
        z = np.array([NormalDist().inv_cdf(float(x)) for x in u])
        return d["median"] * np.exp(d["sigma"] * z)
    a, c, b = d["min"], d["mode"], d["max"]  # triangular
    if b == a:
        return np.full_like(u, a)
    fc = (c - a) / (b - a)
    return np.where(u < fc, a + np.sqrt(u * (b - a) * (c - a)), b - np.sqrt((1 - u) * (b - a) * (b - c)))


def _points(sweep: Sweep) -> list[dict[str, Any]]:
    t = sweep.tree
    vary = t["vary"]
    cols = sweep.columns
    if not vary:
        return [{}]
    if t["method"] == "grid":
        return [dict(zip(cols, combo)) for combo in itertools.product(*(v["values"] for v in vary))]
    n = int(t["samples"])
    rng = np.random.default_rng(int(t["seed"]))
    out: list[dict[str, Any]] = [{} for _ in range(n)]
    for j, v in enumerate(vary):
        if t["method"] == "latin_hypercube":
            u = (rng.permutation(n) + rng.random(n)) / n
        else:
            u = rng.random(n)
        if "values" in v:
            picks = np.minimum((u * len(v["values"])).astype(int), len(v["values"]) - 1)
            column = [copy.deepcopy(v["values"][k]) for k in picks]
        else:
            x = _inverse_cdf(v["distribution"], u)
            column = [int(round(float(a))) if v["integer"] else float(a) for a in x]
        for k in range(n):
            out[k][cols[j]] = column[k]
    return out


def _expand(sweep: Sweep) -> list[RunSpec]:
    t = sweep.tree
    points = _points(sweep)
    reps = int(t["replicates"])
    seeds: list[int | None]
    if "seeds" in t:
        seeds = [int(s) for s in t["seeds"]]
    elif reps > 1:
        seeds = list(range(reps))
    else:
        seeds = [None]
    keys = {v.get("name", v["key"]): v["key"] for v in t["vary"]}
    total = len(points) * reps
    width = max(6, len(str(total - 1)))
    runs = []
    for p, values in enumerate(points):
        for r in range(reps):
            k = p * reps + r
            ov = list(t["set"]) + [f"{keys[c]}={json.dumps(val)}" for c, val in values.items()]
            if seeds[r] is not None:
                ov.append(f"seed={seeds[r]}")
            runs.append(RunSpec(f"r{k:0{width}d}", k, p, r, seeds[r], dict(values), ov))
    return runs


# --- which runs may share a world ------------------------------------------------------------

def _digest(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:16]


def world_signature(scenario: Scenario) -> str:
    """Runs with the same signature differ only in their releases (positions, velocities,
    orientations, Monte Carlo draws and seed), gauges, stop rules, friction angles, dashpots,
    groups' local damping and effect parameters: their blocks can be put in one world over the
    same slope, time step and sampling (each run's blocks with groups and contact laws of their
    own where these differ, tdem.batch.merge_models, and with their own effect values, per body:
    tdem.effects.base.Effect.set_for). The contacts' stiffnesses, which set the time step, and
    the effects listed are part of it."""
    t = copy.deepcopy(scenario.tree)
    for key in ("scenario", "description", "seed", "gauges", "stop"):
        t.pop(key, None)
    for law in (t.get("contacts") or {}).values():
        for key in OUTSIDE_THE_STEP:
            law.pop(key, None)
    for group in (t.get("groups") or {}).values():
        if isinstance(group, dict):
            group.pop("local_damping", None)
    effects = t.get("effects") or {}
    for name, spec in effects.items():  # effect values are per body: which effects, not their values
        if name == "plugins":
            for plug in spec or []:
                if isinstance(plug, dict):
                    plug.pop("params", None)
        else:
            effects[name] = {}
    for b in t.get("blocks", []):
        for key in ("release", "tests"):
            b.pop(key, None)
        mc = b.get("monte_carlo")
        if mc is not None:
            b["monte_carlo"] = {"size_scale": mc.get("size_scale")}
    return _digest(t)


def mass_signature(scenario: Scenario) -> str:
    """Runs with the same signature have the same body masses and inertias (so the same
    critical time step): the world signature, plus the seed when Monte Carlo sizes vary."""
    t = scenario.tree
    sizes = any(b.get("monte_carlo", {}).get("size_scale", {"min": 1.0, "max": 1.0})["min"] !=
                b.get("monte_carlo", {}).get("size_scale", {"min": 1.0, "max": 1.0})["max"]
                for b in t.get("blocks", []))
    return world_signature(scenario) + (f"-seed{t.get('seed')}" if sizes else "")


def batchable(scenario: Scenario) -> bool:
    """Whether runs of this scenario may share a world: no drapery (its mesh would be loaded by
    every run's blocks). Blocks that may touch each other (a contact law between block groups)
    are batched too, each run's in groups of its own (tdem.batch.merge_models)."""
    return "drapery" not in scenario.tree
