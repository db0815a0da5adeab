"""What tdem refuses as beyond what a run can do, declared once.

- Magnitudes: every number in a scenario or sweep file has a unit, and no rockfall quantity comes
  near the largest magnitude listed here for its unit (a block of 10^8 m, a contact of 10^13 N/m, a
  rock of 10^5 kg/m^3). Larger values overflow or underflow what the run derives from them (a
  mass of inf, a time step of 1e-155 s) long before they mean anything, so the validator refuses
  them with the key named. A number that must be above zero is refused below the smallest
  positive value for its unit, for the same reason.
- Run length (steps, samples, a time step that underflows) is the engine's to check, once the
  time step is known: :func:`tdem.simulation.check_run_length`.

The README's "Reliability" section and docs/scenario-reference.md quote these numbers.
"""

from __future__ import annotations

LARGEST_MAGNITUDE: dict[str, float] = {
    "m": 1e8,          # 100 000 km: projected coordinates (UTM northings ~1e7 m) fit
    "m/s": 1e5,
    "m/s^2": 1e4,
    "rad/s": 1e5,
    "s": 1e7,
    "kg": 1e12,
    "kg/m^3": 1e5,
    "N/m": 1e13,
    "J": 1e15,
    "deg": 1e6,
    "-": 1e12,
}
"""Largest |value| accepted for a number in each unit."""

DEFAULT_LARGEST_MAGNITUDE = 1e15
"""Largest |value| for a unit not listed above (stresses in Pa, plugin parameters)."""


SMALLEST_POSITIVE: dict[str, float] = {"m": 1e-6}
"""Smallest value accepted for a number that must be above zero (a radius, a size, a density, a
stiffness, a time step), per unit: 1 micrometre for lengths, :data:`DEFAULT_SMALLEST_POSITIVE`
for the rest. Smaller ones underflow the volumes, masses and inertias derived from them."""

DEFAULT_SMALLEST_POSITIVE = 1e-12


def largest_magnitude(unit: str | None) -> float:
    """Largest |value| accepted for a number in ``unit``."""
    return LARGEST_MAGNITUDE.get(unit or "", DEFAULT_LARGEST_MAGNITUDE)


def smallest_positive(unit: str | None) -> float:
    """Smallest value accepted for a number in ``unit`` that must be above zero."""
    return SMALLEST_POSITIVE.get(unit or "", DEFAULT_SMALLEST_POSITIVE)
