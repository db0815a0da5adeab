"""Many independent runs in one world (numpy, no Taichi): the bodies of several Models over the same
slope, contact laws and gravity put side by side in one Model.

Blocks of different runs interact only through a contact law between their groups; the caller
makes sure there is none (and no wires), so each run's blocks see the slope exactly as they would
alone. Only the order of floating-point sums over a sphere's contacts may differ.
"""

from __future__ import annotations

import numpy as np

from tdem.model import Model, fields_with, first_difference


def same_world(a: Model, b: Model) -> bool:
    """Whether two Models share the static world: every field that does not belong to single
    bodies or spheres (slope, groups, contact laws, damping, gravity, wires; tdem.model roles)."""
    return first_difference(a, b, SHARED) is None


SHARED = fields_with("layout", "geometry", "parameter", exclude_per=("body", "sphere"))
"""The Model fields runs put in one world must have in common."""


def merge_models(models: list[Model], prefixes: list[str] | None = None) -> tuple[Model, list[np.ndarray]]:
    """One Model holding every body of ``models`` (which must share their static world and have
    no wires), names prefixed by ``prefixes[k] + '/'``. Returns it and, per input model, the
    indices of its bodies in the merged Model."""
    if not models:
        raise ValueError("nothing to merge")
    base = models[0]
    for m in models[1:]:
        if not same_world(base, m):
            raise ValueError("models to merge must share slope, groups, contact laws and gravity")
    if any(m.wire_count for m in models):
        raise ValueError("models with wires (a drapery) cannot share a world")
    names: list[str] = []
    indices = []
    sphere_start = []
    b0 = s0 = 0
    for k, m in enumerate(models):
        prefix = "" if prefixes is None else f"{prefixes[k]}/"
        names += [prefix + n for n in m.body_names]
        indices.append(np.arange(b0, b0 + m.body_count))
        sphere_start.append(m.body_sphere_start + s0)
        b0 += m.body_count
        s0 += m.sphere_count
    cat = np.concatenate
    body_offset = np.cumsum([0] + [m.body_count for m in models[:-1]])
    merged = Model(
        group_names=list(base.group_names),
        group_local_damping=base.group_local_damping.copy(),
        contact_laws=dict(base.contact_laws),
        body_names=names,
        body_mass=cat([m.body_mass for m in models]),
        body_principal_inertia=cat([m.body_principal_inertia for m in models]),
        body_position=cat([m.body_position for m in models]),
        body_orientation=cat([m.body_orientation for m in models]),
        body_velocity=cat([m.body_velocity for m in models]),
        body_angular_velocity=cat([m.body_angular_velocity for m in models]),
        body_group=cat([m.body_group for m in models]),
        body_fixed=cat([m.body_fixed for m in models]),
        body_sphere_start=cat(sphere_start),
        body_sphere_count=cat([m.body_sphere_count for m in models]),
        sphere_body=cat([m.sphere_body + off for m, off in zip(models, body_offset)]),
        sphere_offset=cat([m.sphere_offset for m in models]),
        sphere_radius=cat([m.sphere_radius for m in models]),
        vertices=base.vertices.copy(),
        facets=base.facets.copy(),
        facet_group=base.facet_group.copy(),
        gravity=base.gravity.copy(),
    )
    return merged, indices
