"""Parameter sweeps and Monte Carlo hazard studies (the application layer: joins dsl and the
engine, like tdem.app.cli).

    import tdem
    table = tdem.sweep("sweeps/highwall_mc.yaml", "runs/mc", workers=0)   # a pandas DataFrame

Output folder (see docs/sweep-reference.md):

- ``plan.json``: the sweep's digest, every run (id, values, seed, overrides, world group) and the
  time step of each world group;
- ``runs/<run_id>.json``: one record per run, written atomically as the run ends (``status`` ok or
  failed with its ``error``). A restart skips every run that has a record, so none is lost or
  counted twice;
- ``results.parquet`` (and ``results.csv`` on request): one row per release, ``hazard.json`` and
  ``plots/*.png``.

Runs whose scenarios differ only in their releases, friction angles, dashpots and groups' local
damping share a world (``batch`` of them at a time; each run's blocks in groups of their own where
needed, tdem.batch);
every run of a world group is stepped with the same dt, safety × the smallest critical step over
the group (or the scenario's fixed dt), whatever the batch size, so a run gives the same results
batched or alone. Batches go to a Dask cluster (a LocalCluster of ``workers`` processes by
default, ``scheduler`` for a running one), or run in this process with ``workers=0``.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from tdem.app.output import write_json_atomic

__all__ = ["SweepError", "collect", "compare", "load_records", "plan", "run"]

PLAN_VERSION = 1


class SweepError(RuntimeError):
    """The output folder holds another sweep, or the plan cannot be made."""


def _log(quiet: bool, msg: str) -> None:
    if not quiet:
        sys.stderr.write(f"tdem sweep: {msg}\n")
        sys.stderr.flush()


def plan(sweep, quiet: bool = True) -> dict:
    """The plan of a loaded sweep (dsl.sweep.Sweep): every run with its world group, and each
    group's time step. Every run's scenario is validated here (a bad value raises ScenarioError);
    one run per distinct mass signature is compiled to find the critical time step."""
    import dsl
    from dsl.sweep import batchable, mass_signature, world_signature
    from tdem.simulation import RunTooLong, check_run_length
    from tdem.timestep import DEFAULT_SAFETY, critical_timestep, step_from
    from tdem.wires import node_wire_stiffness

    from dsl.sweep import check_runs

    groups: dict[str, dict] = {}
    masses: dict[str, float | None] = {}
    runs = []
    for r, sc in zip(sweep.runs, check_runs(sweep)):
        g = world_signature(sc)
        m = mass_signature(sc)
        step = sc.tree["timestep"]
        grp = groups.setdefault(g, {"fixed_dt": step.get("dt"), "safety": step.get("safety", DEFAULT_SAFETY),
                                    "batchable": batchable(sc), "mass_signatures": [],
                                    "critical_dt": None, "dt": None, "duration": 0.0,
                                    "output_every": sc.tree["output"]["every"]})
        grp["duration"] = max(grp["duration"], float(sc.tree["duration"]))
        if m not in masses:
            try:
                c = dsl.compile(sc)
                masses[m] = critical_timestep(c.model, node_wire_stiffness(c.model)).dt
            except Exception:  # noqa: BLE001 - this run fails later with its error; try the next
                pass
        if m in masses and m not in grp["mass_signatures"]:
            grp["mass_signatures"].append(m)
        runs.append({"run_id": r.run_id, "index": r.index, "point": r.point, "replicate": r.replicate,
                     "seed": r.seed, "values": r.values, "overrides": r.overrides, "group": g})
    for g, grp in groups.items():
        crit = [masses[m] for m in grp["mass_signatures"] if masses.get(m) is not None]
        grp["critical_dt"] = min(crit) if crit else None
        try:  # the group steps as its stiffest run would alone (tdem.timestep's rule)
            grp["dt"] = step_from(grp["critical_dt"] if crit else float("inf"), grp["fixed_dt"], grp["safety"])
        except ValueError:
            pass  # no automatic step: each run fails later with its own error
        if grp["dt"] is not None:  # a run that cannot end is refused here, not in a worker
            try:
                check_run_length(grp["duration"], grp["dt"], grp["output_every"], grp["critical_dt"],
                                 dt_fixed=grp["fixed_dt"] is not None)
            except RunTooLong as exc:
                first = next(r for r in runs if r["group"] == g)
                raise sweep.source.error(("vary",) if sweep.tree["vary"] else ("scenario",),
                                         f"run {first['run_id']} cannot be done: key "
                                         f"'{exc.key}': {exc}") from None
    return {"version": PLAN_VERSION, "sweep": sweep.name, "file": str(sweep.file),
            "scenario": str(sweep.scenario_path), "digest": sweep.digest(),
            "columns": sweep.columns, "points": sweep.tree["points"], "groups": groups, "runs": runs}


def load_records(out: str | Path) -> dict[str, dict]:
    """Every run record in ``out/runs`` by run id (half-written ``.part`` files are ignored)."""
    folder = Path(out) / "runs"
    recs = {}
    if folder.is_dir():
        for p in sorted(folder.glob("*.json")):
            try:
                rec = json.loads(p.read_text())
            except (OSError, json.JSONDecodeError):
                continue  # not a complete record: the run is done again
            recs[rec["run_id"]] = rec
    return recs


class _Store:
    def __init__(self, out: Path):
        self.folder = out / "runs"
        self.folder.mkdir(parents=True, exist_ok=True)

    def path(self, run_id: str) -> Path:
        return self.folder / f"{run_id}.json"

    def write(self, rec: dict) -> None:
        p = self.path(rec["run_id"])
        if not p.exists():
            write_json_atomic(p, rec)


class _Writer:
    """on_result callback that writes each record into the run folder (picklable for Dask)."""

    def __init__(self, out: str):
        self.out = out

    def __call__(self, rec: dict) -> None:
        _Store(Path(self.out)).write(rec)


def _batches(the_plan: dict, pending: list[dict], batch: int) -> list[dict]:
    out = []
    by_group: dict[str, list[dict]] = {}
    for r in pending:
        by_group.setdefault(r["group"], []).append(r)
    for g, runs in by_group.items():
        grp = the_plan["groups"][g]
        size = batch if grp["batchable"] else 1
        for k in range(0, len(runs), size):
            chunk = runs[k:k + size]
            out.append({"batch_id": f"{chunk[0]['run_id']}+{len(chunk)}", "dt": grp["dt"], "items": chunk})
    return out


def _batch_task(scenario: str, items: list[dict], dt, arch: str, points: list, out: str | None,
                batch_id: str, threads: int | None = None) -> list[dict]:
    from tdem.app.sweeps.runner import run_batch

    return run_batch(scenario, items, dt, arch=arch, points=points,
                     on_result=_Writer(out) if out else None, batch_id=batch_id, threads=threads)


def worker_threads(workers: int) -> int:
    """CPU threads of each of ``workers`` local worker processes: their share of this process's
    cores (at least one). Given so, and not Taichi's default of one per core in every worker, no
    worker's World steps as a team of threads that the other workers' need (a team's members spin
    at its barriers, and one whose partner lost its core waits a scheduler slice there)."""
    from tdem.backend import usable_cores

    return max(1, usable_cores() // max(1, workers))


def _check_effects(sweep) -> None:
    """The base scenario's effects load (plugins found, importable, registering an effect with
    these parameters) before any run starts, as for every command (tdem.app.assembly); each run's
    own values are checked again when it is compiled."""
    from tdem.app.assembly import effect_classes, load

    if sweep.runs:
        effect_classes(load(sweep.scenario_path, sweep.runs[0].overrides)[1])


def _removed_note(sweep) -> str:
    """What the sweep's `set:` removes from its base scenario (`drapery=null`: its runs have no
    drapery though the base file has one), for the plan's line; empty when it removes nothing."""
    from dsl.overrides import format_key, parse_override

    removed = [format_key(path) for path, value in map(parse_override, sweep.tree["set"]) if value is None]
    return f" without its {', '.join(removed)} (set: ...=null)" if removed else ""


def run(sweep_path, out, workers: int | None = None, scheduler: str | None = None,
        batch: int | None = None, arch: str = "cpu", csv: bool | None = None,
        plots: bool | None = None, quiet: bool = True, max_runs: int | None = None):
    """Run (or continue) the sweep file ``sweep_path`` into folder ``out`` and return its results
    table (a pandas DataFrame, also written as results.parquet).

    workers: Dask LocalCluster worker processes (default: the CPU count); 0 runs every batch in
    this process, without Dask. scheduler: address of a running Dask scheduler (then workers is
    ignored). batch: runs per world (default: the sweep file's ``batch``). max_runs: stop after
    starting this many runs (for tests and trials; the rest run on the next call).
    """
    import dsl
    from dsl.sweep import load_sweep
    from tdem.app.output import OutputFolderError, prepare_output_folder

    out = Path(out)
    sweep = load_sweep(sweep_path)
    _check_effects(sweep)
    plan_path = out / "plan.json"
    digest = sweep.digest()
    the_plan = None
    if not plan_path.is_file():  # a new sweep: every run checked before anything is written
        the_plan = plan(sweep)
    if arch != "cpu":  # a GPU arch without its device is refused here, not in every worker
        import tdem

        tdem.init(arch)
    try:
        prepare_output_folder(out)
    except OutputFolderError as exc:
        raise dsl.ScenarioError(str(exc), file="--out") from None
    if the_plan is None:
        try:
            the_plan = json.loads(plan_path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise dsl.ScenarioError(f"{plan_path} (the plan of the sweep in this folder) cannot be "
                                    f"read ({exc}); use a new --out folder", file="--out") from None
        if the_plan.get("digest") != digest:
            raise SweepError(f"{out} holds the results of another sweep (or of an earlier version of "
                             f"this one: plan digest {the_plan.get('digest')} ≠ {digest}); use a new "
                             "--out folder")
        _log(quiet, f"continuing {the_plan['sweep']} in {out}")
    else:
        _log(quiet, f"planned {len(sweep.runs)} runs of {sweep.scenario_path.resolve()}{_removed_note(sweep)}")
        write_json_atomic(plan_path, the_plan)
    store = _Store(out)
    done = load_records(out)
    pending = [r for r in the_plan["runs"] if r["run_id"] not in done]
    if max_runs is not None:
        pending = pending[:max_runs]
    size = int(batch if batch is not None else sweep.tree["batch"])
    batches = _batches(the_plan, pending, max(1, size))
    _log(quiet, f"{len(done)} of {len(the_plan['runs'])} runs already done; {len(pending)} to run "
                f"in {len(batches)} batch(es) of up to {size}")
    scenario = the_plan["scenario"]
    points = the_plan["points"]
    if batches:
        from tdem.app.progress import Count

        with Count(f"sweep {the_plan['sweep']}", len(pending), "run",
                   enabled=False if quiet else None) as bar:
            if scheduler is None and workers == 0:
                for b in batches:
                    _batch_task(scenario, b["items"], b["dt"], arch, points, str(out), b["batch_id"])
                    bar.step(len(b["items"]))
                    if bar.bar.disable:
                        _log(quiet, f"batch {b['batch_id']} done")
            else:
                _run_dask(batches, scenario, arch, points, out, store, workers, scheduler, quiet, bar)
    return collect(out, csv=sweep.tree["outputs"]["csv"] if csv is None else csv,
                   plots=sweep.tree["outputs"]["plots"] if plots is None else plots)


def _run_dask(batches, scenario, arch, points, out: Path, store: _Store, workers, scheduler, quiet,
              bar=None):
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    threads = None  # a running scheduler's workers: Taichi's default on their machines
    if scheduler is not None:
        client = Client(scheduler)
        shared = None  # the workers may not see this folder: the client writes the records
    else:
        n = workers if workers else (os.cpu_count() or 1)
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
        shared = str(out)
        threads = worker_threads(n) if arch == "cpu" else None
    try:
        futures = [client.submit(_batch_task, scenario, b["items"], b["dt"], arch, points, shared,
                                 b["batch_id"], threads, key=f"tdem-batch-{b['batch_id']}-{os.getpid()}",
                                 pure=False) for b in batches]
        for fut in as_completed(futures):
            try:
                recs = fut.result()
                for rec in recs:
                    store.write(rec)
            except Exception as exc:  # noqa: BLE001 - a lost worker: those runs are redone on restart
                _log(quiet, f"a batch failed in the cluster ({type(exc).__name__}: {exc}); its runs "
                            "stay pending for the next start")
                continue
            if bar is not None and not bar.bar.disable:
                bar.step(len(recs))
            else:
                _log(quiet, f"batch {fut.key} done")
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def collect(out, csv: bool = False, plots: bool = True):
    """Build results.parquet (+ results.csv), hazard.json and plots/ from the run records in
    ``out``; returns the table."""
    from tdem.app.sweeps.table import frame, hazard

    out = Path(out)
    the_plan = json.loads((out / "plan.json").read_text())
    recs = load_records(out)
    records = [recs[r["run_id"]] for r in the_plan["runs"] if r["run_id"] in recs]
    df = frame(records, the_plan["columns"])
    part = out / "results.parquet.part"
    df.to_parquet(part, index=False)
    os.replace(part, out / "results.parquet")
    if csv:
        part = out / "results.csv.part"
        df.to_csv(part, index=False)
        os.replace(part, out / "results.csv")
    hz = hazard(df)
    hz["sweep"] = the_plan["sweep"]
    hz["runs_planned"] = len(the_plan["runs"])
    hz["runs_pending"] = len(the_plan["runs"]) - len(records)
    write_json_atomic(out / "hazard.json", hz)
    if plots and len(df):
        from tdem.app.sweeps.plots import write_plots

        write_plots(df, hz, out / "plots", title=the_plan["sweep"])
    return df


def compare(with_dir, without_dir, out=None) -> dict:
    """Drapery efficiency from two finished sweeps (with and without the drapery): writes
    ``efficiency.json`` and comparison plots into ``out`` (default: ``with_dir``)."""
    import pandas as pd

    from tdem.app.sweeps.plots import write_comparison_plots
    from tdem.app.sweeps.table import efficiency

    with_dir, without_dir = Path(with_dir), Path(without_dir)
    out = Path(out) if out is not None else with_dir
    out.mkdir(parents=True, exist_ok=True)
    hw = json.loads((with_dir / "hazard.json").read_text())
    ho = json.loads((without_dir / "hazard.json").read_text())
    eff = efficiency(hw, ho)
    eff["with"], eff["without"] = str(with_dir), str(without_dir)
    write_json_atomic(out / "efficiency.json", eff)
    write_comparison_plots(pd.read_parquet(with_dir / "results.parquet"),
                           pd.read_parquet(without_dir / "results.parquet"), out / "plots")
    return eff
