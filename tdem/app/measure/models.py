"""The scenario compiled with other base-parameter values (a restitution, a friction angle, a
density, a release velocity), as the Models that diagnose's and calibrate's trials run on their
one World (tdem.app.comparison.TrialModel): each compiled once, so that a trial run ahead in a
population (Trials.run_population) and the same trial run later share its Model and its key."""

from __future__ import annotations

from collections import OrderedDict


class ScenarioModels:
    """TrialModels of ``setup``'s scenario with ``key=value`` overrides on top of ``overrides``
    (the command's --set); no extra override: the scenario's own compiled Model (tag 0, the one
    the trials start on). The last ``keep`` are kept."""

    keep = 16

    def __init__(self, setup, overrides=()):
        self.setup, self.overrides = setup, list(overrides)
        self._compiled: OrderedDict = OrderedDict()

    def model_for(self, extra: list[str]):
        """The TrialModel of the scenario with overrides ``extra`` (tag: their tuple);
        dsl.ScenarioError where the scenario refuses a value."""
        import dsl
        from tdem.app.comparison import TrialModel

        if not extra:
            c = self.setup.compiled
            return TrialModel(c.model, c.timestep, c.safety, 0)
        tag = tuple(extra)
        if tag not in self._compiled:
            c = dsl.compile(dsl.load(self.setup.scenario.file, overrides=self.overrides + list(extra)))
            self._compiled[tag] = TrialModel(c.model, c.timestep, c.safety, tag)
            while len(self._compiled) > self.keep:
                self._compiled.popitem(last=False)
        self._compiled.move_to_end(tag)
        return self._compiled[tag]

    def use(self, extra: list[str]) -> None:
        """Later trials run the Model of ``extra`` (Trials.use_model; ValueError where it alters
        the geometry)."""
        c = self.model_for(extra)
        self.setup.trials.use_model(c.model, c.timestep, c.safety, tag=c.tag)


class BaseParameters:
    """diagnose's ``use_parameters``: base-parameter values ({scenario key: value}, None or {}:
    the scenario's own) -> the trials' Model; ``model_for`` gives the TrialModel without loading
    it, for populations (tdem.app.diagnosis.Objective.prefetch)."""

    def __init__(self, models: ScenarioModels):
        self.models = models

    @staticmethod
    def overrides(values) -> list[str]:
        return [f"{k}={float(v)!r}" for k, v in sorted((values or {}).items())]

    def model_for(self, values):
        return self.models.model_for(self.overrides(values))

    def __call__(self, values) -> None:
        self.models.use(self.overrides(values))
