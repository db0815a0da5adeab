"""The static description of a simulation: plain numpy arrays, SI units.

A :class:`Model` is what `dsl.compile` produces and what :class:`tdem.World` consumes. It is
read-only during a run (MuJoCo's mjModel / Warp's Model); the mutable state lives in the World's
Taichi fields. Every array is documented with its shape and unit.

Bodies are rigid: a single sphere is a body with one sphere, a block is a clump of spheres. Body
orientation is stored relative to the body's *principal* frame, so sphere offsets are given in that
frame and the inertia tensor is diagonal there (Chrono DEM-Engine's clump templates work the same way).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tdem.laws.params import HertzMindlinLaw, LinearLaw


ContactLaw = LinearLaw
"""The linear law's coefficients (the name the Model API has always had; tdem.laws.params)."""

@dataclass
class Model:
    """Compiled, sized description of a world. Arrays are float64 / int32 numpy arrays."""

    _host_only = True
    """A World reads its Model on the host only (loads, read-backs), never in a kernel: a World's
    compiled kernels do not depend on its Model's values (tdem.kernel_reuse)."""

    # --- groups -------------------------------------------------------------------------------
    group_names: list[str]
    """Names of all groups (body groups and facet groups share one index space)."""
    group_local_damping: np.ndarray
    """(G,) Cundall local non-viscous damping coefficient per group [-], 0 = none."""
    contact_laws: dict[tuple[int, int], LinearLaw | HertzMindlinLaw]
    """Laws keyed by (group_a, group_b) with a <= b (tdem.laws.params: the law and its
    coefficients). A pair without a law never interacts."""

    # --- bodies -------------------------------------------------------------------------------
    body_names: list[str]
    body_mass: np.ndarray
    """(B,) mass [kg]."""
    body_principal_inertia: np.ndarray
    """(B,3) principal moments of inertia about the centre of mass [kg m^2]."""
    body_position: np.ndarray
    """(B,3) initial centre of mass [m]."""
    body_orientation: np.ndarray
    """(B,4) initial orientation quaternion (w, x, y, z): principal frame -> world."""
    body_velocity: np.ndarray
    """(B,3) initial velocity of the centre of mass [m/s]."""
    body_angular_velocity: np.ndarray
    """(B,3) initial angular velocity, world frame [rad/s]."""
    body_group: np.ndarray
    """(B,) int group index."""
    body_fixed: np.ndarray
    """(B,) int, 1 = the body is not integrated (anchors)."""
    body_sphere_start: np.ndarray
    """(B,) int index of the body's first sphere; a body's spheres are contiguous."""
    body_sphere_count: np.ndarray
    """(B,) int number of spheres of the body."""

    # --- spheres ------------------------------------------------------------------------------
    sphere_body: np.ndarray
    """(S,) int owning body."""
    sphere_offset: np.ndarray
    """(S,3) sphere centre in the owner's principal frame [m]."""
    sphere_radius: np.ndarray
    """(S,) radius [m]."""

    # --- static facets (the slope) -------------------------------------------------------------
    vertices: np.ndarray
    """(V,3) facet vertex positions [m]."""
    facets: np.ndarray
    """(F,3) int vertex indices of each triangle."""
    facet_group: np.ndarray
    """(F,) int group index of each facet."""

    # --- global -------------------------------------------------------------------------------
    gravity: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -9.81]))
    """(3,) gravitational acceleration [m/s^2]."""

    # --- wires (the drapery): tension-only links between single-sphere node bodies --------------
    wire_nodes: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int32))
    """(W,2) int bodies linked by each wire."""
    wire_rest_length: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """(W,) unstrained length l0 [m] (any initial slack included)."""
    wire_curve: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    """(W,) int index of the wire's force-strain curve."""
    wire_stiffness_factor: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """(W,) factor (0, 1] on the initial stiffness (distorted wire model); 1 = the curve's own."""
    curve_strain: np.ndarray = field(default_factory=lambda: np.zeros((0, 1)))
    """(C,P) strain points of each force-strain curve, increasing; (0, 0) is implied [-]."""
    curve_force: np.ndarray = field(default_factory=lambda: np.zeros((0, 1)))
    """(C,P) tensile force of the whole link at those strains [N] (a double twist has twice the
    section, so twice the force); a curve with fewer points is padded by repeating its last one."""
    curve_points: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    """(C,) number of points of each curve; the link ruptures beyond the last."""
    curve_unload_slope: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """(C,) stiffness the link unloads and reloads along [N per unit strain], at least the curve's
    steepest slope (a distorted wire's, tdem.wire_models); 0 = the curve's steepest slope."""
    wire_contact: bool = True
    """Blocks touch the wires along their length, each wire a capsule between its nodes
    (tdem.wire_contacts); False: only at the node spheres, as in Thoeni et al. (2014)."""

    def __post_init__(self) -> None:
        f8 = np.float64
        i4 = np.int32
        self.group_local_damping = np.asarray(self.group_local_damping, f8).reshape(-1)
        self.body_mass = np.asarray(self.body_mass, f8).reshape(-1)
        self.body_principal_inertia = np.asarray(self.body_principal_inertia, f8).reshape(-1, 3)
        self.body_position = np.asarray(self.body_position, f8).reshape(-1, 3)
        self.body_orientation = np.asarray(self.body_orientation, f8).reshape(-1, 4)
        self.body_velocity = np.asarray(self.body_velocity, f8).reshape(-1, 3)
        self.body_angular_velocity = np.asarray(self.body_angular_velocity, f8).reshape(-1, 3)
        self.body_group = np.asarray(self.body_group, i4).reshape(-1)
        self.body_fixed = np.asarray(self.body_fixed, i4).reshape(-1)
        self.body_sphere_start = np.asarray(self.body_sphere_start, i4).reshape(-1)
        self.body_sphere_count = np.asarray(self.body_sphere_count, i4).reshape(-1)
        self.sphere_body = np.asarray(self.sphere_body, i4).reshape(-1)
        self.sphere_offset = np.asarray(self.sphere_offset, f8).reshape(-1, 3)
        self.sphere_radius = np.asarray(self.sphere_radius, f8).reshape(-1)
        self.vertices = np.asarray(self.vertices, f8).reshape(-1, 3)
        self.facets = np.asarray(self.facets, i4).reshape(-1, 3)
        self.facet_group = np.asarray(self.facet_group, i4).reshape(-1)
        self.gravity = np.asarray(self.gravity, f8).reshape(3)
        self.wire_nodes = np.asarray(self.wire_nodes, i4).reshape(-1, 2)
        self.wire_rest_length = np.asarray(self.wire_rest_length, f8).reshape(-1)
        self.wire_curve = np.asarray(self.wire_curve, i4).reshape(-1)
        W = self.wire_nodes.shape[0]
        if np.asarray(self.wire_stiffness_factor).size == 0 and W:
            self.wire_stiffness_factor = np.ones(W)
        self.wire_stiffness_factor = np.asarray(self.wire_stiffness_factor, f8).reshape(-1)
        self.curve_strain = np.atleast_2d(np.asarray(self.curve_strain, f8))
        self.curve_force = np.atleast_2d(np.asarray(self.curve_force, f8))
        self.curve_points = np.asarray(self.curve_points, i4).reshape(-1)
        if np.asarray(self.curve_unload_slope).size == 0:
            self.curve_unload_slope = np.zeros(self.curve_points.shape[0])
        self.curve_unload_slope = np.asarray(self.curve_unload_slope, f8).reshape(-1)
        self.contact_laws = {(min(a, b), max(a, b)): law for (a, b), law in self.contact_laws.items()}
        self.check()

    # counts -----------------------------------------------------------------------------------
    @property
    def body_count(self) -> int:
        return int(self.body_mass.shape[0])

    @property
    def sphere_count(self) -> int:
        return int(self.sphere_radius.shape[0])

    @property
    def facet_count(self) -> int:
        return int(self.facets.shape[0])

    @property
    def wire_count(self) -> int:
        return int(self.wire_nodes.shape[0])

    @property
    def group_count(self) -> int:
        return len(self.group_names)

    def law(self, group_a: int, group_b: int) -> LinearLaw | HertzMindlinLaw | None:
        return self.contact_laws.get((min(group_a, group_b), max(group_a, group_b)))

    def check(self) -> None:
        """Raise ValueError on inconsistent sizes or impossible values (a programming error:
        user input is checked in dsl with file/line context before it gets here)."""
        B, S, F, G = self.body_count, self.sphere_count, self.facet_count, self.group_count
        for name in ("body_principal_inertia", "body_position", "body_orientation", "body_velocity",
                     "body_angular_velocity", "body_group", "body_fixed", "body_sphere_start",
                     "body_sphere_count"):
            if getattr(self, name).shape[0] != B:
                raise ValueError(f"Model.{name} has {getattr(self, name).shape[0]} rows, expected {B}")
        if len(self.body_names) != B:
            raise ValueError("Model.body_names must have one name per body")
        for name in ("sphere_body", "sphere_offset"):
            if getattr(self, name).shape[0] != S:
                raise ValueError(f"Model.{name} has wrong length, expected {S}")
        if self.facet_group.shape[0] != F:
            raise ValueError("Model.facet_group must have one entry per facet")
        if self.group_local_damping.shape[0] != G:
            raise ValueError("Model.group_local_damping must have one entry per group")
        if B and (np.any(self.body_mass <= 0) or np.any(self.body_principal_inertia <= 0)):
            raise ValueError("body masses and principal inertias must be positive")
        if S and np.any(self.sphere_radius <= 0):
            raise ValueError("sphere radii must be positive")
        for b in range(B):
            s0, n = int(self.body_sphere_start[b]), int(self.body_sphere_count[b])
            if n < 1 or np.any(self.sphere_body[s0:s0 + n] != b):
                raise ValueError(f"spheres of body {b} are not contiguous")
        if F and (self.facets.min() < 0 or self.facets.max() >= self.vertices.shape[0]):
            raise ValueError("facet vertex index out of range")
        W = self.wire_count
        if W:
            for name in ("wire_rest_length", "wire_curve", "wire_stiffness_factor"):
                if getattr(self, name).shape[0] != W:
                    raise ValueError(f"Model.{name} must have one entry per wire")
            if self.wire_nodes.min() < 0 or self.wire_nodes.max() >= B:
                raise ValueError("wire node index out of range")
            if np.any(self.wire_nodes[:, 0] == self.wire_nodes[:, 1]):
                raise ValueError("a wire must link two different bodies")
            if np.any(self.wire_rest_length <= 0):
                raise ValueError("wire rest lengths must be positive")
            if np.any(self.wire_stiffness_factor <= 0) or np.any(self.wire_stiffness_factor > 1):
                raise ValueError("wire stiffness factors must be in (0, 1]")
            C = self.curve_points.shape[0]
            if self.wire_curve.min() < 0 or self.wire_curve.max() >= C:
                raise ValueError("wire curve index out of range")
            for c in range(C):
                n = int(self.curve_points[c])
                eps, F = self.curve_strain[c, :n], self.curve_force[c, :n]
                if n < 1 or np.any(np.diff(np.concatenate([[0.0], eps])) <= 0) or np.any(F <= 0):
                    raise ValueError(f"curve {c} must have increasing positive strains and positive forces")
                unload = float(self.curve_unload_slope[c])
                slopes = np.diff(np.concatenate([[0.0], F])) / np.diff(np.concatenate([[0.0], eps]))
                if unload < 0 or (unload > 0 and unload < slopes.max() * (1 - 1e-12)):
                    raise ValueError(f"curve {c}: the unloading slope must be 0 (the steepest) or at "
                                     f"least the curve's steepest slope")
        for (a, b), law in self.contact_laws.items():
            if not (0 <= a < G and 0 <= b < G):
                raise ValueError(f"contact law for unknown group pair {(a, b)}")
            why = law.problem()
            if why is not None:
                raise ValueError(f"contact law {(a, b)} {why}")


# ------------------------------------------------------------------------------ field roles
FIELD_ROLES: dict[str, tuple[str, str]] = {
    # name: (role, what it is indexed by)
    "group_names": ("geometry", "group"),  # (per-group fields have room for more: tdem.rooms)
    "group_local_damping": ("parameter", "group"),
    "contact_laws": ("parameter", "group"),
    "body_names": ("label", "body"),
    "body_mass": ("parameter", "body"),
    "body_principal_inertia": ("parameter", "body"),
    "body_position": ("initial", "body"),
    "body_orientation": ("initial", "body"),
    "body_velocity": ("initial", "body"),
    "body_angular_velocity": ("initial", "body"),
    "body_group": ("geometry", "body"),
    "body_fixed": ("geometry", "body"),
    "body_sphere_start": ("geometry", "body"),
    "body_sphere_count": ("geometry", "body"),
    "sphere_body": ("geometry", "sphere"),
    "sphere_offset": ("geometry", "sphere"),
    "sphere_radius": ("geometry", "sphere"),
    "vertices": ("layout", "vertex"),
    "facets": ("layout", "facet"),
    "facet_group": ("layout", "facet"),
    "gravity": ("parameter", "global"),
    "wire_nodes": ("layout", "wire"),
    "wire_rest_length": ("geometry", "wire"),
    "wire_curve": ("geometry", "wire"),
    "wire_stiffness_factor": ("geometry", "wire"),
    "curve_strain": ("geometry", "curve"),
    "curve_force": ("geometry", "curve"),
    "curve_points": ("geometry", "curve"),
    "curve_unload_slope": ("geometry", "curve"),
    "wire_contact": ("layout", "global"),
}
"""The role of every Model field, from which everything that asks "can this World run that
Model?" is derived:

- ``layout``: built into the World's fields and kernels once (the slope, the wire graph): a World
  runs only Models equal in these (World.layout_mismatch);
- ``geometry``: what the bodies and wires are made of (spheres, rest lengths, the wires' curves)
  and which bodies are held (reloaded by World.reset, but a trial that changes them is another
  experiment: tdem.reparam refuses it);
- ``parameter``: materials, contact laws, damping, gravity (trials change them freely);
- ``initial``: the release state (poses and velocities), the start of every run;
- ``label``: names, for output only.

The second entry says what a field is indexed by: ``body``/``sphere`` fields belong to single
bodies (runs batched in one world differ in them, tdem.batch), the others are the world's own."""

ROLES = ("layout", "geometry", "parameter", "initial", "label")


def fields_with(*roles: str, per: tuple[str, ...] | None = None, exclude_per: tuple[str, ...] = ()) -> tuple[str, ...]:
    """Names of the Model fields having one of ``roles`` (all roles when none), indexed by one of
    ``per`` (any when None) and by none of ``exclude_per``, in declaration order."""
    for r in roles:
        if r not in ROLES:
            raise ValueError(f"unknown field role {r!r}; roles: {ROLES}")
    return tuple(n for n, (role, index) in FIELD_ROLES.items()
                 if (not roles or role in roles) and (per is None or index in per) and index not in exclude_per)


def first_difference(a: Model, b: Model, names) -> str | None:
    """The first of the Model fields ``names`` in which a and b differ (None: equal in all)."""
    for name in names:
        x, y = getattr(a, name), getattr(b, name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if np.shape(x) != np.shape(y) or not np.array_equal(x, y):
                return name
        elif x != y:
            return name
    return None
