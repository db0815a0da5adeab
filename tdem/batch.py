"""Many independent runs in one world (numpy, no Taichi): the bodies of several Models over the same
slope and gravity put side by side in one Model, each run with its own contact laws and group
damping.

Blocks of different runs never interact: where the runs' group parameters differ (a sweep over a
friction angle or a restitution), or where a run's blocks may touch each other (a contact law
between two block groups), a run's blocks get groups of their own, copies of the groups its bodies
use, with that run's contact laws against each other and against the slope's groups, and no law
towards another run's copies; runs with the same group parameters and blocks that cannot touch
share the groups. So each run's blocks see the slope, and each other, exactly as they would alone,
with the same coefficients: only the order of floating-point sums over a sphere's contacts may
differ.
"""

from __future__ import annotations

import numpy as np

from tdem.model import Model, fields_with, first_difference


def same_world(a: Model, b: Model) -> bool:
    """Whether two Models share the static world, so that their bodies can run in one Model: every
    field that does not belong to single bodies or spheres (slope, group names, gravity, wires;
    tdem.model roles) but the contact laws' coefficients and the groups' damping, which merged
    runs keep each for themselves (merge_models); the pairs of groups with a law must be the same."""
    return first_difference(a, b, SHARED) is None and sorted(a.contact_laws) == sorted(b.contact_laws)


OWN_PER_RUN = ("contact_laws", "group_local_damping")
"""The per-group parameters each merged run keeps (its blocks get groups of their own)."""

SHARED = tuple(n for n in fields_with("layout", "geometry", "parameter", exclude_per=("body", "sphere"))
               if n not in OWN_PER_RUN)
"""The Model fields runs put in one world must have in common."""


def _group_parameters(m: Model, body_groups: list[int]) -> tuple:
    """What a run's blocks feel of its groups: the laws of every pair with a body group and the
    body groups' local damping."""
    laws = tuple(sorted((pair, law.key()) for pair, law in m.contact_laws.items()
                        if pair[0] in body_groups or pair[1] in body_groups))
    return laws, tuple(float(m.group_local_damping[g]) for g in body_groups)


def merge_models(models: list[Model], prefixes: list[str] | None = None) -> tuple[Model, list[np.ndarray]]:
    """One Model holding every body of ``models`` (which must share their static world, same_world,
    and have no wires), names prefixed by ``prefixes[k] + '/'``. Returns it and, per input model, the
    indices of its bodies in the merged Model. The first run keeps the groups as they are; a run
    whose group parameters differ from every run before it (or any run after the first, where a
    run's blocks may touch each other) gets copies of the body groups, named ``group~n`` for its
    n-th set, appended after the Model's groups."""
    if not models:
        raise ValueError("nothing to merge")
    base = models[0]
    for m in models[1:]:
        if not same_world(base, m):
            raise ValueError("models to merge must share slope, groups, pairs of groups with a law and gravity")
    if any(m.wire_count for m in models):
        raise ValueError("models with wires (a drapery) cannot share a world")
    G = base.group_count
    body_groups = sorted({int(g) for m in models for g in np.unique(m.body_group)})
    facet_groups = {int(g) for g in np.unique(base.facet_group)}
    # blocks of one run that may touch each other would touch another run's in shared groups
    touching = any(a in body_groups and b in body_groups for a, b in base.contact_laws)
    group_set, sets = [], {}  # per run its set of groups; the first run of each set by its key
    for k, m in enumerate(models):
        key = k if touching else _group_parameters(m, body_groups)
        group_set.append(sets.setdefault(key, len(sets)))
    first_of_set = {s: models[group_set.index(s)] for s in range(len(sets))}

    def group_map(s: int) -> np.ndarray:
        """Group index -> the index of run set s's copy (the first set: the groups themselves)."""
        g = np.arange(G)
        if s > 0:
            g[body_groups] = G + (s - 1) * len(body_groups) + np.arange(len(body_groups))
        return g

    maps = [group_map(s) for s in range(len(sets))]
    group_names = list(base.group_names)
    damping = [base.group_local_damping]
    laws = dict(base.contact_laws)
    for s in range(1, len(sets)):
        m, to = first_of_set[s], maps[s]
        group_names += [f"{base.group_names[g]}~{s}" for g in body_groups]
        damping.append(m.group_local_damping[body_groups])
        for (a, b), law in m.contact_laws.items():
            # the copy's law with its own copies (blocks of one run) and with the slope's groups
            for x, y in ((a, b), (b, a)):
                if x in body_groups:
                    if y in body_groups:
                        laws[tuple(sorted((int(to[x]), int(to[y]))))] = law
                    if y in facet_groups:
                        laws[tuple(sorted((int(to[x]), y)))] = law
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
        group_names=group_names,
        group_local_damping=cat(damping).astype(float),
        contact_laws=laws,
        body_names=names,
        body_mass=cat([m.body_mass for m in models]),
        body_principal_inertia=cat([m.body_principal_inertia for m in models]),
        body_position=cat([m.body_position for m in models]),
        body_orientation=cat([m.body_orientation for m in models]),
        body_velocity=cat([m.body_velocity for m in models]),
        body_angular_velocity=cat([m.body_angular_velocity for m in models]),
        body_group=cat([maps[group_set[k]][m.body_group] for k, m in enumerate(models)]),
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
