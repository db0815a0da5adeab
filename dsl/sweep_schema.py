"""The sweep file language (``tdem sweep SWEEP.yaml``), declared with the scenario schema's nodes.

A sweep names a base scenario, the keys to vary and how to sample them, the replicates (scenario
seeds), and the hazard outputs. It is validated by :func:`dsl.validate.validate` against
:data:`SWEEP` (file, line and key in every error) and documented in docs/sweep-reference.md,
generated from the same tree by ``python -m dsl``.
"""

from __future__ import annotations

from .schema import ListOf, Section, Tagged, Value

_DISTRIBUTION = Tagged(
    "A distribution to draw the key's value from (method random or latin_hypercube).",
    {
        "uniform": Section("Uniform on [min, max].", {
            "min": Value("number", "Lower bound.", required=True),
            "max": Value("number", "Upper bound.", required=True),
        }),
        "normal": Section("Normal (Gaussian), optionally truncated to [min, max] by clipping.", {
            "mean": Value("number", "Mean.", required=True),
            "std": Value("number", "Standard deviation.", required=True, minimum=0.0),
            "min": Value("number", "Clip draws below this value."),
            "max": Value("number", "Clip draws above this value."),
        }),
        "lognormal": Section("Log-normal: ln(x) is normal with mean ln(median) and standard "
                             "deviation sigma.", {
            "median": Value("number", "Median of x.", required=True, exclusive_minimum=0.0),
            "sigma": Value("number", "Standard deviation of ln(x).", required=True, minimum=0.0),
        }),
        "triangular": Section("Triangular on [min, max] with its mode.", {
            "min": Value("number", "Lower bound.", required=True),
            "mode": Value("number", "Most likely value.", required=True),
            "max": Value("number", "Upper bound.", required=True),
        }),
    },
)

_VARY = Section(
    "One varied scenario key. Exactly one of values or distribution. grid takes every value "
    "(the runs are the product of all keys' values); random and latin_hypercube draw `samples` "
    "points, picking from `values` with equal weights or from the distribution.",
    {
        "key": Value("string", "Dotted key path in the scenario, as for `--set` (e.g. "
                     "blocks.0.release.velocity, contacts.block-slope.friction_deg, "
                     "blocks.0.release.position.1 for one component).", required=True),
        "values": Value("number", "The values (any YAML value the key accepts: numbers, "
                        "vectors [1, 0, 0], names).", shape=(None,)),
        "distribution": _DISTRIBUTION,
        "integer": Value("boolean", "Round drawn values to the nearest integer.", default=False),
        "name": Value("string", "Column name of the key in the results table (default: the "
                      "key).", pattern=r"^[A-Za-z0-9_.\-\[\]]+$"),
    },
    one_of=[("values", "distribution")],
)

_POINT = Section(
    "A point of interest on the slope (a house, a road, a portal): the results say for each "
    "release how close its centre of mass came in plan, and whether it came within `radius`.",
    {
        "name": Value("string", "Point name (a column prefix in the results).", required=True,
                      pattern=r"^[A-Za-z0-9_]+$"),
        "position": Value("number", "Plan position [x, y].", unit="m", required=True, shape=(2,)),
        "radius": Value("number", "Reach radius in plan.", unit="m", default=1.0,
                        exclusive_minimum=0.0),
    },
)

SWEEP = Section(
    "A parameter sweep or Monte Carlo hazard study of one scenario.",
    {
        "sweep": Value("string", "Sweep name.", required=True, pattern=r"^[A-Za-z0-9_.\-]+$"),
        "description": Value("string", "Free text.", default=""),
        "scenario": Value("string", "Base scenario file, relative to the sweep file.",
                          required=True, example="scenarios/highwall_rockfall.yaml"),
        "set": Value("string", "Overrides applied to every run before the varied keys, as "
                     "`--set` strings 'key.path=value'.", default=[], shape=(None,)),
        "method": Value("string", "How the varied keys are sampled: grid (every combination of "
                        "`values`), random (independent draws), latin_hypercube (stratified: "
                        "each key's range cut into `samples` equal-probability strata, one draw "
                        "per stratum, strata paired at random).", default="grid",
                        choices=("grid", "random", "latin_hypercube")),
        "samples": Value("integer", "Number of points drawn by random or latin_hypercube.",
                         unit="-", minimum=1, maximum=1000000),
        "seed": Value("integer", "Seed of the sampling of points (not of the scenario).",
                      unit="-", default=0, minimum=0),
        "vary": ListOf("The varied keys (none: the runs are the replicates of the base "
                       "scenario).", _VARY),
        "replicates": Value("integer", "Runs per point, each with its own scenario `seed` "
                            "(Monte Carlo releases and random orientations draw from it).",
                            unit="-", default=1, minimum=1, maximum=1000000),
        "seeds": Value("integer", "Scenario seeds of the replicates (one per replicate); "
                       "default 0, 1, ... when replicates > 1, the scenario's own seed when 1.",
                       unit="-", shape=(None,), minimum=0),
        "batch": Value("integer", "Runs simulated together in one world (they share the slope "
                       "and cannot touch each other); 1 = one world per run. Scenarios with a "
                       "drapery always run one per world (each drapery run needs its own mesh), in "
                       "a world reused from run to run.",
                       unit="-", default=16, minimum=1, maximum=100000),
        "points": ListOf("Points of interest for the probability of reaching them.", _POINT),
        "outputs": Section("What the sweep writes besides results.parquet and hazard.json.", {
            "csv": Value("boolean", "Also write results.csv.", default=False),
            "plots": Value("boolean", "Write PNG plots in plots/.", default=True),
        }),
    },
)
"""The whole sweep language."""


SWEEP_REFERENCE_INTRO = """# Sweep reference

Generated from `dsl/sweep_schema.py` by `python -m dsl.sweep_schema`; do not edit by hand.

A sweep file runs one base scenario many times: `tdem sweep SWEEP.yaml --out DIR` (or
`tdem.sweep("SWEEP.yaml", "DIR")` from Python, which returns the results table). Each run is the
base scenario with the `set` overrides, then one value per varied key, then (with replicates)
`seed=<seed>`, exactly as `tdem run --set` would apply them. Key paths are those of
[the scenario reference](scenario-reference.md); a vector component is addressed by its index
(`blocks.0.release.position.1`).

`vary[].values` holds any YAML values the key accepts (numbers, vectors such as `[1, 0, 0]`,
names); the type column below says "numbers" only because the schema table has one type per key.

Example (a Monte Carlo of the default scenario, 200 releases along the crest):

```yaml
sweep: highwall-mc
scenario: ../scenarios/highwall_rockfall.yaml
method: latin_hypercube
samples: 200
seed: 1
vary:
  - {key: blocks.0.release.position.1, name: y0, distribution: {kind: uniform, min: -8, max: 8}}
  - {key: blocks.0.release.velocity.0, name: vx, distribution: {kind: triangular, min: 0.2, mode: 1, max: 3}}
  - {key: contacts.block-slope.friction_deg, values: [28, 32, 36]}
points:
  - {name: road, position: [20, 0], radius: 2}
batch: 16
outputs: {csv: true}
```

What the output folder holds:

How runs are simulated: runs whose scenarios differ only in their releases, their contacts'
friction angles and dashpots (`friction_deg`, `friction_while_pulling`, `damping`), their
groups' `local_damping` and the parameters of their `effects` (the same effects listed; each
run's bodies get its own values, an effect's parameters being per body) are put `batch` at a
time into one world (each ends on its own stop rule, and its blocks are then held still). The
blocks of different runs never touch: where the runs'
contact values differ, or where a run's blocks may touch each other (a block-block contact law),
each run's blocks get copies of their groups, with that run's laws against the slope and against
each other and none towards another run's blocks (`tdem/batch.py`). Runs of other stiffnesses
(`kn`, `kt`, a Young's modulus: another time step) are other world groups. Each process (this one, or each Dask worker) keeps the
worlds it compiled and resets one to the next batch when the layout matches (the same slope,
wire count, groups that the world's per-group fields have room for, and bodies and spheres of
the same size class, `tdem/rooms.py`: a batch of
2 to 64 one-sphere blocks resets the world of a batch of any other such size, a single block has
a class of its own; masses, poses, sphere radii, block sizes, contact laws, dt and wire rest
lengths may differ: the contact grid's cell size and skin follow the spheres), so the
Taichi compilation (some 3–5 s) is paid once per process and layout, not once per batch or per
block size; a reset world gives the records of a new one bit for bit.
Drapery runs are never merged into one world (each needs its own mesh over its own blocks), but
they reuse one: the world is reset and the settled mesh is loaded from the installation cache
(`drapery.install.cache`; when the scenario says `cache: false` the sweep keeps the settled mesh
in a temporary folder of the process, removed at exit), so only the first run of a process
settles it; the run that settles it starts from the saved state, as the later ones do. The
kernels are compiled without fast math, so a run gives the same results bit for bit batched,
alone, in a reused world or in a new one (with fast math, LLVM contracted the floating-point
operations differently in each compiled world, and a chaotic highwall release drifted by up to
0.8 m of run-out between batched and alone).

- `plan.json`: the sweep's digest, every run (id, values, seed, overrides, world group) and the
  time step of each world group (safety × the smallest critical step over the group's runs, or the
  scenario's fixed dt; the same whatever the batch size, so batched and single runs agree);
- `runs/<run_id>.json`: one record per run, written atomically (`.part`, then renamed) as the run
  ends, with `status` ok or failed (and its `error`). Starting the same sweep again with the same
  `--out` skips every run that has a record: no run is lost or counted twice. A folder holding a
  different sweep (another digest) is refused;
- `results.parquet` (and `results.csv`): one row per release (run × block body): `run_id`,
  `index`, `point`, `replicate`, `seed`, `status`, `error`, the varied values (a column per key,
  named by `name` or the key; vectors as JSON text), `body`, `block`, `mc_index`, `mass`, `state`
  (at_rest / moving / left_domain), `release_x/y/z`, `final_x/y/z`, `rest_x/y/z`, `run_out`,
  `drop_height`, `peak_speed`, `peak_kinetic_energy`, `impacts`, per gauge `<gauge>.crossed`,
  `<gauge>.t`, `<gauge>.x`, `<gauge>.y`, `<gauge>.speed`, `<gauge>.kinetic_energy`,
  `<gauge>.passing_height` (first crossing),
  per point `<point>.reached`, `<point>.min_distance`, `<point>.kinetic_energy` (at the closest
  sample), `broken_wires` and `max_tension_ratio` (-1 / NaN without a drapery), `dt`, `batch_size`,
  `simulated_time`, `wall_time` (the run records also say `world_reused` and, for a drapery, the
  `installation`: settled, from_cache, simulated_time, wall_time);
- `hazard.json`: per gauge the crossing probability and P50/P90/P95/P99, mean and max of kinetic
  energy, passing height and speed over the releases that crossed, and their `crossing_zone`
  (P5-P95 range and extent in x and y of where they crossed it); per point the probability of
  reaching it; the run-out distribution and its exceedance curve; the impact zone (percentiles of
  the final positions, and `past_<gauge>`: the P5-P95 extent of where the releases that crossed a
  gauge stopped); broken wires; failed and pending run counts;
- `plots/`: `gauge_<name>.png`, `run_out.png`, `final_positions.png`.

`tdem sweep-compare WITH_DIR WITHOUT_DIR` writes `efficiency.json` (the reduction 1 − with/without
of each gauge's energy, passing-height and speed percentiles (and mean), crossing probability and
the x and y extent of its crossing zone and of where the releases that crossed it stopped, of the
run-out percentiles, of the impact zone's x and y extent and of the points' reach probability) and
comparison plots.
The sweep without the drapery is the same sweep file with `drapery=null` as the last `set` entry
(`null` removes a key), or one whose base scenario has none:

```yaml
sweep: highwall-mc-bare
scenario: ../scenarios/highwall_drapery.yaml
set: [drapery=null]
# ...the same method, samples, seed, vary and points as the sweep with the drapery
```

```
tdem sweep mc.yaml --out runs/with && tdem sweep mc_bare.yaml --out runs/without
tdem sweep-compare runs/with runs/without --out runs/efficiency
```
"""


def sweep_reference_markdown() -> str:
    """The Markdown reference of every sweep key (docs/sweep-reference.md)."""
    from .schemadoc import _md

    out = [SWEEP_REFERENCE_INTRO]
    _md(SWEEP, "", out, 2)
    return "\n".join(out).rstrip() + "\n"


if __name__ == "__main__":
    import sys
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "docs" / "sweep-reference.md"
    text = sweep_reference_markdown()
    if "--check" in sys.argv[1:]:
        ok = path.is_file() and path.read_text(encoding="utf-8") == text
        print("up to date" if ok else f"{path} is stale: run python -m dsl.sweep_schema")
        raise SystemExit(0 if ok else 1)
    path.write_text(text, encoding="utf-8")
    print(path)
