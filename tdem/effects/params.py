"""The built-in effects' parameters, declared once (no Taichi here, so `dsl` can read it).

Each entry names the effect's scenario key under ``effects:``, what it does, its parameters (unit,
default, bounds) and which of them ``tdem diagnose`` fits. The physics of each effect lives in its
own module (``tdem/effects/<name>.py``); the scenario schema (``dsl/schema.py``) and the reference
are generated from this table, so they cannot drift apart.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Param:
    """One effect parameter: unit, default, closed bounds [minimum, maximum], doc; ``size`` 3 for
    a vector (bounds apply to each component)."""

    unit: str
    default: float | tuple
    minimum: float
    maximum: float
    doc: str
    size: int | None = None

    def check(self, name: str, value) -> float | tuple:
        """The value as float (or tuple of floats); ValueError naming the bounds when it is out."""
        if self.size is None:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{name} must be a number [{self.unit}], got {value!r}")
            v = float(value)
            vals = (v,)
        else:
            if not isinstance(value, (list, tuple)) or len(value) != self.size or any(
                    isinstance(x, bool) or not isinstance(x, (int, float)) for x in value):
                raise ValueError(f"{name} must be a list of {self.size} numbers [{self.unit}], got {value!r}")
            v = tuple(float(x) for x in value)
            vals = v
        for x in vals:
            if not (self.minimum <= x <= self.maximum):
                raise ValueError(f"{name} = {value!r} is outside its bounds [{self.minimum:g}, "
                                 f"{self.maximum:g}] {self.unit}")
        return v


@dataclass(frozen=True)
class EffectSpec:
    doc: str
    params: dict[str, Param]
    fit: tuple[str, ...]
    """the parameters `tdem diagnose` fits (the others keep their values)."""
    hint: str = ""
    """what a residual that this effect explains looks like (printed by diagnose)."""
    extra: dict = field(default_factory=dict)


BUILTIN: dict[str, EffectSpec] = {
    "air_drag": EffectSpec(
        "Quadratic air drag on every free body: F = -1/2 rho_air cd A |v - wind| (v - wind), with A = "
        "pi R^2 and R the body's bounding radius about its centre of mass.",
        {
            "cd": Param("-", 0.5, 0.0, 5.0, "Drag coefficient (a sphere about 0.47, a rough rock 0.6-1.2)."),
            "air_density": Param("kg/m^3", 1.225, 0.0, 2.0, "Air density rho_air."),
            "wind": Param("m/s", (0.0, 0.0, 0.0), -50.0, 50.0, "Wind velocity.", size=3),
        },
        fit=("cd",),
        hint="in-flight deceleration growing with speed squared"),
    "rolling_resistance": EffectSpec(
        "Rolling resistance at slope contacts: a torque -coefficient F_n r w_r/|w_r| opposing the "
        "sphere's rolling angular velocity w_r (the part of w in the contact plane), with F_n the "
        "normal force and r the sphere radius; it never reverses the rolling within a step.",
        {
            "coefficient": Param("-", 0.05, 0.0, 1.0, "Rolling resistance coefficient mu_r "
                                 "(lever arm of the normal force over the radius)."),
        },
        fit=("coefficient",),
        hint="rolling blocks that run out too far / stop too late"),
    "velocity_restitution": EffectSpec(
        "Velocity-dependent restitution of slope impacts: the normal dashpot is set per contact "
        "for e(v) = e0 (max(v, v_ref) / v_ref)^(-exponent), v the normal impact speed of the body "
        "and e0 the contact law's restitution. Works with both contact laws (linear and "
        "hertz_mindlin): each sets its dashpot from a damping ratio zeta that maps to e the same "
        "way, zeta = -ln e / sqrt(pi^2 + ln^2 e).",
        {
            "exponent": Param("-", 0.2, 0.0, 2.0, "How fast the restitution falls with impact speed."),
            "reference_speed": Param("m/s", 1.0, 1e-3, 100.0, "Impact speed below which e = e0."),
        },
        fit=("exponent",),
        hint="rebound ratios off at every impact, more so at fast impacts"),
    "body_force": EffectSpec(
        "A constant body force field on every free body: F = m a (a steady wind load per unit mass, "
        "a tilted gravity, a slope that is not level in the survey frame).",
        {
            "acceleration": Param("m/s^2", (0.0, 0.0, 0.0), -20.0, 20.0, "Acceleration a of the field.",
                                  size=3),
        },
        fit=("acceleration",),
        hint="a steady drift (e.g. sideways) growing with time squared"),
}
