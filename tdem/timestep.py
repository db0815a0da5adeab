"""Critical time step of the explicit integrator (numpy, from the Model).

For a mass m on a spring k the explicit scheme is stable for dt < 2 sqrt(m/k); contacts stack and
clumps have rotational modes, so the critical step we report is the smaller, conservative
sqrt(m/k) of the lightest body against the stiffest spring it can meet, taken over translation and
rotation (I / (k l^2), l the body's farthest sphere surface from its centre of mass). Each law
says how stiff it gets for a body (``critical_stiffness(mass, radius)``, tdem.laws.params): the
linear law max(k_n, k_t); Hertz-Mindlin, which stiffens with the overlap, its tangent stiffness
S_n = 2 E* sqrt(R u) at the overlap of a head-on impact of the body at the law's impact_speed. The step used is
safety × that value (DEFAULT_SAFETY unless the scenario says); YADE's wire examples use
0.2 sqrt(m / 2k). ``chosen_step`` is that choice, made once for World, reparam and the assembler.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tdem.model import Model

DEFAULT_SAFETY = 0.2
"""fraction of the critical step used when a scenario gives neither dt nor safety."""


@dataclass
class CriticalStep:
    dt: float
    """critical time step [s] (inf when no body can touch anything)."""
    body: int
    """the body that sets it (-1 when none)."""
    stiffness: float
    """the stiffest spring that body can meet [N/m]."""
    mass: float
    """that body's mass [kg]."""


def critical_timestep(model: Model, extra_stiffness: np.ndarray | None = None) -> CriticalStep:
    """Critical dt of `model`; extra_stiffness (B,) adds per-body springs acting on the centre of
    mass (the wires on a drapery node) [N/m]."""
    laws_of_group: dict[int, list] = {g: [] for g in range(model.group_count)}
    for (a, b), law in model.contact_laws.items():
        laws_of_group[a].append(law)
        if b != a:
            laws_of_group[b].append(law)
    best = CriticalStep(float("inf"), -1, 0.0, 0.0)
    for b in range(model.body_count):
        if model.body_fixed[b]:
            continue
        m = model.body_mass[b]
        s0, n = model.body_sphere_start[b], model.body_sphere_count[b]
        radius = float(np.max(model.sphere_radius[s0:s0 + n]))
        k_contact = max([law.critical_stiffness(float(m), radius)
                         for law in laws_of_group[int(model.body_group[b])]], default=0.0)
        k = k_contact + (float(extra_stiffness[b]) if extra_stiffness is not None else 0.0)
        if k <= 0:
            continue
        reach = np.max(np.linalg.norm(model.sphere_offset[s0:s0 + n], axis=1) + model.sphere_radius[s0:s0 + n])
        dt = np.sqrt(m / k)
        if k_contact > 0:  # contacts act at the surface and turn the body; wires pull on its centre
            dt = min(dt, np.sqrt(np.min(model.body_principal_inertia[b]) / (k_contact * reach * reach)))
        if dt < best.dt:
            best = CriticalStep(float(dt), b, float(k), float(m))
    return best


def chosen_step(model: Model, dt: float | None = None,
                safety: float | None = None) -> tuple[float, CriticalStep]:
    """(dt [s], critical step) a World runs `model` with: the fixed `dt`, or `safety` (default
    DEFAULT_SAFETY) × the critical step of the model's contacts and its wires (a drapery node's
    wires stiffen it). ValueError when there is no automatic step (nothing can touch) or the step
    is not a positive number."""
    from tdem.wires import node_wire_stiffness  # numpy only; lazy: tdem.wires imports Taichi

    critical = critical_timestep(model, node_wire_stiffness(model))
    return step_from(critical.dt, dt, safety), critical


def step_from(critical_dt: float, dt: float | None = None, safety: float | None = None) -> float:
    """The time step [s] for a critical step `critical_dt` [s] (chosen_step's rule, also for a
    sweep's world group, whose step is that of its stiffest run): the fixed `dt`, or `safety`
    (default DEFAULT_SAFETY) × critical_dt. ValueError as chosen_step."""
    if dt is None:
        if not np.isfinite(critical_dt):
            raise ValueError("no contact can happen, so no automatic time step: give a fixed dt "
                             "(timestep: {dt: ...})")
        dt = (DEFAULT_SAFETY if safety is None else safety) * critical_dt
    if not (dt > 0 and np.isfinite(dt)):
        raise ValueError(f"time step must be positive, got {dt}")
    return float(dt)
