"""The contact laws' parameters and coefficients, declared once (numpy only, no Taichi: `dsl`
reads this).

Each law has two faces here:

- a :class:`LawSpec`: the keys a scenario's ``contacts:`` entry takes for it (unit, default, bounds,
  doc), from which ``dsl/schema.py`` builds the schema section and ``python -m dsl`` the reference;
- a frozen dataclass of the Model (:class:`LinearLaw`, :class:`HertzMindlinLaw`): the law's
  coefficients for one pair of groups, which the World copies into its Taichi fields, with the
  stiffness the automatic time step must resolve (:meth:`critical_stiffness`).

The force functions live in ``tdem/laws/linear.py`` and ``tdem/laws/hertz_mindlin.py``.
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass, field

REQUIRED = object()
"""Marker: a key without a default must be given."""


@dataclass(frozen=True)
class LawParam:
    """One scenario key of a law: unit, default (REQUIRED: must be given), bounds (None: none;
    exclusive_* for open bounds), doc; kind: 'number' or 'boolean'."""

    unit: str
    doc: str
    default: object = REQUIRED
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: float | None = None
    exclusive_maximum: float | None = None
    kind: str = "number"


@dataclass(frozen=True)
class LawSpec:
    """A law as the scenario language sees it: doc, keys, groups of mutually exclusive keys
    (one_of, with one_of_default naming the key used when none is written) and the doc of the
    ``damping:`` key (every law shipped has a viscous normal dashpot set from a restitution or a
    damping ratio zeta, which velocity_restitution changes per contact)."""

    doc: str
    params: dict[str, LawParam]
    damping_doc: str
    restitution_doc: str
    ratio_doc: str
    one_of: list[tuple[str, ...]] = field(default_factory=list)
    one_of_default: dict[int, str] = field(default_factory=dict)


FRICTION = LawParam("deg", "Friction angle phi (Coulomb coefficient tan phi).", minimum=0.0,
                    exclusive_maximum=90.0)

SPECS: dict[str, LawSpec] = {
    "linear": LawSpec(
        "Contact law between two groups: F_n = k_n u_n (compression only), incremental tangential "
        "spring k_t, Coulomb cap |F_t| <= |F_n| tan(friction).",
        {
            "kn": LawParam("N/m", "Normal stiffness k_n.", exclusive_minimum=0.0),
            "kt_over_kn": LawParam("-", "Tangential stiffness as a fraction of k_n.", default=0.3,
                                   minimum=0.0),
            "kt": LawParam("N/m", "Tangential stiffness k_t (instead of kt_over_kn).", default=None,
                           minimum=0.0),
            "friction_deg": FRICTION,
            "friction_while_pulling": LawParam(
                None, "Coulomb cap while the dashpot pulls (at the end of a damped impact the "
                "total normal force k_n u_n + c_n v_n turns negative): false, no friction without "
                "compression, |F_t| <= tan(friction) max(F_n, 0); true, |F_t| <= tan(friction) |F_n| "
                "as YADE's FrictViscoPM (Law2_ScGeom_FrictViscoPhys_CundallStrackVisco) has it. It "
                "changes the spin and tangential rebound of oblique damped impacts by ~5 %.",
                default=False, kind="boolean"),
        },
        damping_doc="Viscous normal dashpot, from a coefficient of restitution or a damping ratio "
                    "(exactly one). Omit for no viscous damping.",
        restitution_doc="Normal coefficient of restitution e of a linear spring-dashpot; "
                        "zeta = -ln e / sqrt(pi^2 + ln^2 e).",
        ratio_doc="Damping ratio zeta of the normal dashpot, c_n = 2 zeta sqrt(m k_n).",
        one_of=[("kt_over_kn", "kt")],
        one_of_default={0: "kt_over_kn"},
    ),
    "hertz_mindlin": LawSpec(
        "Hertz-Mindlin contact law between two groups of one material (Young's modulus E, "
        "Poisson's ratio nu): Hertz normal force F_n = 4/3 E* sqrt(R*) u_n^1.5 with "
        "E* = E / (2 (1 - nu^2)) and R* = r_1 r_2 / (r_1 + r_2) (a facet is flat: R* = r; a wire "
        "is taken as a sphere of its radius); Mindlin no-slip tangential stiffness "
        "k_t = 8 G* sqrt(R* u_n), G* = E / (4 (2 - nu) (1 + nu)), on an incremental tangential "
        "force with Coulomb cap |F_t| <= |F_n| tan(friction); viscous dashpot in the Tsuji / "
        "DEM-Engine form c_n = 2 sqrt(5/6) zeta sqrt(S_n m*), S_n = 2 E* sqrt(R* u_n).",
        {
            "youngs_modulus": LawParam("Pa", "Young's modulus E of the material of both surfaces.",
                                       exclusive_minimum=0.0),
            "poisson_ratio": LawParam("-", "Poisson's ratio nu of that material.", default=0.25,
                                      minimum=0.0, exclusive_maximum=0.5),
            "friction_deg": FRICTION,
            "impact_speed": LawParam(
                "m/s", "Largest impact speed expected: the automatic time step resolves the Hertz "
                "stiffness S_n = 2 E* sqrt(R* u) at the overlap u of a head-on impact of the "
                "lightest body at this speed, u = (15 m v^2 / (16 E* sqrt(R)))^(2/5) (m: the "
                "body's mass, R: its largest sphere radius).", default=20.0,
                exclusive_minimum=0.0),
        },
        damping_doc="Viscous normal dashpot, from a coefficient of restitution or a damping ratio "
                    "(exactly one). Omit for no viscous damping.",
        restitution_doc="Normal coefficient of restitution e: zeta = -beta = -ln e / "
                        "sqrt(pi^2 + ln^2 e) in the Tsuji / DEM-Engine dashpot (the restitution "
                        "it gives is independent of the impact speed and close to e, see the "
                        "README).",
        ratio_doc="Damping ratio zeta = -beta of the dashpot, c_n = 2 sqrt(5/6) zeta sqrt(S_n m*).",
    ),
}
"""Every law a scenario can name (``law:`` of a ``contacts:`` entry)."""


@dataclass(frozen=True)
class LinearLaw:
    """Linear spring / incremental tangential spring / Coulomb law for one pair of groups.

    normal_stiffness: k_n [N/m]; tangential_stiffness: k_t [N/m];
    friction_coefficient: tan(phi) [-]; damping_ratio: zeta of the normal dashpot [-],
    with c_n = 2 zeta sqrt(m_eff k_n) and m_eff the (reduced) body mass; friction_while_pulling:
    whether the Coulomb cap follows |F_n| also while the dashpot pulls (YADE's FrictViscoPM) or
    only the compression, max(F_n, 0).
    """

    normal_stiffness: float
    tangential_stiffness: float
    friction_coefficient: float
    damping_ratio: float = 0.0
    friction_while_pulling: bool = False

    name = "linear"

    def coefficients(self) -> dict[str, float]:
        """The values the World's law unit holds per pair (see tdem.laws.linear.Linear)."""
        return {"kn": self.normal_stiffness, "kt": self.tangential_stiffness,
                "mu": self.friction_coefficient, "zeta": self.damping_ratio,
                "pull_friction": 1.0 if self.friction_while_pulling else 0.0}

    def critical_stiffness(self, mass: float, radius: float) -> float:
        """Stiffest spring [N/m] a body of `mass` [kg] with spheres up to `radius` [m] meets."""
        return max(self.normal_stiffness, self.tangential_stiffness)

    def key(self) -> tuple:
        """What identifies this law's physics (installation cache keys)."""
        return astuple(self)

    def problem(self) -> str | None:
        """Why these coefficients are not physical (None: they are)."""
        if self.normal_stiffness <= 0 or self.tangential_stiffness < 0 or self.friction_coefficient < 0:
            return "has non-physical parameters"
        if not 0.0 <= self.damping_ratio < 1.0:
            return "damping ratio must be in [0, 1)"
        return None


@dataclass(frozen=True)
class HertzMindlinLaw:
    """Hertz-Mindlin law for one pair of groups of one material.

    youngs_modulus: E [Pa]; poisson_ratio: nu [-]; friction_coefficient: tan(phi) [-];
    damping_ratio: zeta = -beta of the Tsuji dashpot [-]; impact_speed: the largest impact
    speed [m/s] the automatic time step is made for.
    """

    youngs_modulus: float
    poisson_ratio: float
    friction_coefficient: float
    damping_ratio: float = 0.0
    impact_speed: float = 20.0

    name = "hertz_mindlin"

    @property
    def effective_modulus(self) -> float:
        """E* = 1 / ((1 - nu^2)/E + (1 - nu^2)/E) [Pa]."""
        return self.youngs_modulus / (2.0 * (1.0 - self.poisson_ratio ** 2))

    @property
    def effective_shear_modulus(self) -> float:
        """G* = 1 / ((2 - nu)/G + (2 - nu)/G), G = E / (2 (1 + nu)) [Pa]."""
        g = self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))
        return g / (2.0 * (2.0 - self.poisson_ratio))

    def coefficients(self) -> dict[str, float]:
        """The values the World's law unit holds per pair (see tdem.laws.hertz_mindlin)."""
        return {"e_star": self.effective_modulus, "g_star": self.effective_shear_modulus,
                "mu": self.friction_coefficient, "zeta": self.damping_ratio}

    def impact_overlap(self, mass: float, radius: float, speed: float) -> float:
        """Largest overlap [m] of an undamped head-on impact at `speed` [m/s] of mass m* [kg] with
        radius R* [m]: u = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5)."""
        return (15.0 * mass * speed ** 2 / (16.0 * self.effective_modulus * math.sqrt(radius))) ** 0.4

    def critical_stiffness(self, mass: float, radius: float) -> float:
        """Normal tangent stiffness S_n = 2 E* sqrt(R u) [N/m] at the overlap u of an impact at
        impact_speed of a body of `mass` [kg] whose largest sphere has `radius` [m] on a flat
        facet (R* = radius, m* = mass: the largest R* and m* it can meet, and S_n grows with both);
        the Mindlin k_t = 8 G* sqrt(R u) is smaller for every nu >= 0."""
        u = self.impact_overlap(mass, radius, self.impact_speed)
        return 2.0 * self.effective_modulus * math.sqrt(radius * u)

    def key(self) -> tuple:
        return (self.name,) + astuple(self)

    def problem(self) -> str | None:
        if self.youngs_modulus <= 0 or self.friction_coefficient < 0 or self.impact_speed <= 0:
            return "has non-physical parameters"
        if not 0.0 <= self.poisson_ratio < 0.5:
            return "Poisson's ratio must be in [0, 0.5)"
        if not 0.0 <= self.damping_ratio < 1.0:
            return "damping ratio must be in [0, 1)"
        return None


LAWS = {"linear": LinearLaw, "hertz_mindlin": HertzMindlinLaw}
"""The Model's law classes by name."""

OUTSIDE_THE_STEP = ("friction_deg", "friction_while_pulling", "damping")
"""The keys of a scenario's ``contacts:`` entry that no law's critical_stiffness reads (the
Coulomb cap and the normal dashpot): runs that differ only in them step with the same automatic
time step, so a sweep puts them in one world group (dsl.sweep.world_signature; checked for every
law in tests/test_batch.py)."""


def damping_ratio_from_restitution(restitution: float) -> float:
    """Damping ratio zeta [-] for a normal restitution e in (0, 1]: zeta = -ln e / sqrt(pi^2 +
    ln^2 e) (exact for the linear spring-dashpot; -beta of the Tsuji form); e = 1 gives 0."""
    e = float(restitution)
    if not 0.0 < e <= 1.0:
        raise ValueError(f"restitution must be in (0, 1], got {e:g}")
    if e == 1.0:
        return 0.0
    ln_e = math.log(e)
    return -ln_e / math.sqrt(math.pi ** 2 + ln_e ** 2)


def restitution_from_damping_ratio(damping_ratio: float) -> float:
    """Inverse of :func:`damping_ratio_from_restitution`: e = exp(-zeta pi / sqrt(1 - zeta^2))."""
    z = float(damping_ratio)
    if not 0.0 <= z < 1.0:
        raise ValueError(f"damping ratio must be in [0, 1), got {z:g}")
    return math.exp(-z * math.pi / math.sqrt(1.0 - z * z))
