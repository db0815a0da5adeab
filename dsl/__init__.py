"""tdem's scenario language: YAML -> validated Scenario -> compiled numpy Model.

Never imports Taichi. Public API::

    scenario = dsl.load("scenarios/highwall_rockfall.yaml", overrides=["duration=2"])
    compiled = dsl.compile(scenario)      # CompiledScenario(name, model, duration, ...)
    dsl.json_schema(); dsl.reference_markdown()
    dsl.ModelBuilder()                    # Python API for sweeps and tests
    dsl.effect_specs(scenario)            # the effects: section as engine specs
"""

from .builder import ModelBuilder, damping_ratio_from_restitution, restitution_from_damping_ratio
from .compile import CompiledScenario, compile
from .effects import effect_specs
from .errors import ScenarioError
from .scenario import Scenario, load, loads
from .schemadoc import json_schema, reference_markdown, write_reference

__all__ = [
    "CompiledScenario", "ModelBuilder", "Scenario", "ScenarioError", "compile",
    "damping_ratio_from_restitution", "effect_specs", "json_schema", "load", "loads", "reference_markdown",
    "restitution_from_damping_ratio", "write_reference",
]
