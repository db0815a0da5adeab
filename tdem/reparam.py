"""Give an existing World the parameters of another Model of the same geometry, so trials that
change a scenario value (a friction angle, a restitution, a density, a release velocity, gravity)
run on the World already compiled instead of compiling a new one.

The loading itself is ``World.reset(model, dt)`` (which sweeps use too); this module adds the
stricter check trials need: a Model that differs in anything but material, contact, damping,
gravity and release values (bodies, spheres, facets, wires, groups) is refused with a message
naming what changed.
"""

from __future__ import annotations

from tdem.model import fields_with, first_difference
from tdem.timestep import chosen_step

# what a trial may not change: the World's layout and what its bodies are made of (tdem.model roles)
GEOMETRY = fields_with("layout", "geometry")


def geometry_difference(a, b) -> str | None:
    """The first geometry array in which Models a and b differ (None: same geometry)."""
    if a.body_count != b.body_count:
        return "the bodies or groups"
    what = first_difference(a, b, GEOMETRY)
    if what is not None:
        return {"group_names": "the bodies or groups", "body_fixed": "which bodies are fixed"}.get(what, what)
    if sorted(a.contact_laws) != sorted(b.contact_laws):
        return "the set of contact pairs"
    return None


def load_parameters(world, model, timestep: float | None = None, safety: float | None = None) -> None:
    """Make `world` run `model` (same geometry as world.model, ValueError otherwise) exactly as a
    fresh ``World(model, dt=timestep, safety=safety)`` would; the world is reset."""
    what = geometry_difference(world.model, model)
    if what is not None:
        raise ValueError(f"the change alters {what}: it needs a new World (only material, contact, "
                         f"damping, gravity and release values can be changed between trials)")
    dt, _ = chosen_step(model, timestep, safety)
    world.reset(model, dt)
