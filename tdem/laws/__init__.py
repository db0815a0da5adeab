"""Contact laws as units, the way effects are (tdem.effects).

A law declares its parameters (:mod:`tdem.laws.params`: the scenario keys with unit, default and
bounds, from which the ``contacts:`` schema and the reference are generated; and the Model's
coefficients per pair of groups with the stiffness the automatic time step must resolve), its
force function (normal force, tangential force with history, dissipation and energy terms) and the
history it keeps per contact (:mod:`tdem.laws.base`). Two ship: ``linear`` (Thoeni et al. 2014,
:mod:`tdem.laws.linear`) and ``hertz_mindlin`` (:mod:`tdem.laws.hertz_mindlin`).

This ``__init__`` imports no Taichi (``dsl`` reads :mod:`tdem.laws.params`); the World builds its
law units through :func:`tdem.laws.base.ContactLaws`.
"""

from .params import LAWS, SPECS, HertzMindlinLaw, LawParam, LawSpec, LinearLaw

__all__ = ["LAWS", "SPECS", "HertzMindlinLaw", "LawParam", "LawSpec", "LinearLaw"]
