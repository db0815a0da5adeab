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
                       "drapery or a block-block contact law always run one per world.",
                       unit="-", default=16, minimum=1, maximum=100000),
        "points": ListOf("Points of interest for the probability of reaching them.", _POINT),
        "outputs": Section("What the sweep writes besides results.parquet and hazard.json.", {
            "csv": Value("boolean", "Also write results.csv.", default=False),
            "plots": Value("boolean", "Write PNG plots in plots/.", default=True),
        }),
    },
)
"""The whole sweep language."""
