"""A Python API that assembles a :class:`tdem.model.Model` (in the style of Warp's ModelBuilder).

Used by :func:`dsl.compile` and directly by sweep scripts and tests::

    b = ModelBuilder()
    b.set_contact("block", "slope", kn=1e8, friction_deg=30, restitution=0.4)
    b.add_sphere("s1", radius=0.3, density=2650, position=[0, 0, 1])
    b.add_facets(vertices, triangles, group="slope")
    model = b.finalize()

Errors are ValueError (programming errors); :mod:`dsl.compile` checks user input first and adds
file/line context.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tdem.laws.params import (HertzMindlinLaw, LinearLaw, damping_ratio_from_restitution,
                              restitution_from_damping_ratio)  # noqa: F401 (dsl exports them)
from tdem.model import Model

from .geometry.clumps import ClumpShape
from .geometry.rotations import matrix_from_quat, quat_from_euler_xyz_deg, quat_from_matrix, quat_multiply


def _dashpot_ratio(restitution: float | None, damping_ratio: float | None) -> float:
    """zeta of a law's normal dashpot from a restitution or a damping ratio (at most one)."""
    if restitution is not None and damping_ratio is not None:
        raise ValueError("give restitution or damping_ratio, not both")
    if restitution is not None:
        return damping_ratio_from_restitution(restitution)
    if damping_ratio is not None:
        zeta = float(damping_ratio)
        if not 0.0 <= zeta < 1.0:
            raise ValueError(f"damping ratio must be in [0, 1), got {zeta:g}")
        return zeta
    return 0.0


@dataclass
class BodyInfo:
    """What the builder derived for one body (for summaries): mass [kg], volume [m^3] of the
    sphere union, principal moments [kg m^2], density [kg/m^3]."""

    name: str
    mass: float
    volume: float
    density: float
    principal_inertia: np.ndarray


class ModelBuilder:
    """Accumulates groups, contact laws, bodies and facets, then builds a Model."""

    def __init__(self) -> None:
        self.group_names: list[str] = []
        self._group_damping: list[float] = []
        self._laws: dict[tuple[int, int], LinearLaw | HertzMindlinLaw] = {}
        self._bodies: list[dict] = []
        self._spheres: list[np.ndarray] = []  # per body: (n,4) offsets in principal frame + r
        self._vertices: list[np.ndarray] = []
        self._facets: list[np.ndarray] = []
        self._facet_group: list[np.ndarray] = []
        self._n_vertices = 0
        self.gravity = np.array([0.0, 0.0, -9.81])
        self.body_info: list[BodyInfo] = []

    # --- groups and contacts ----------------------------------------------------------------
    def add_group(self, name: str, local_damping: float = 0.0) -> int:
        """Add (or update) a group; local_damping is Cundall's coefficient in [0, 1). Returns its
        index."""
        if not isinstance(name, str) or not name or "-" in name:
            raise ValueError(f"invalid group name {name!r} (non-empty, no '-')")
        if not 0.0 <= float(local_damping) < 1.0:
            raise ValueError(f"local damping must be in [0, 1), got {local_damping}")
        if name in self.group_names:
            i = self.group_names.index(name)
            self._group_damping[i] = float(local_damping)
            return i
        self.group_names.append(name)
        self._group_damping.append(float(local_damping))
        return len(self.group_names) - 1

    def group_index(self, group: str | int) -> int:
        """Index of a group by name (created with default settings if new) or index."""
        if isinstance(group, (int, np.integer)):
            if not 0 <= int(group) < len(self.group_names):
                raise ValueError(f"unknown group index {group}")
            return int(group)
        if group in self.group_names:
            return self.group_names.index(group)
        return self.add_group(group)

    def set_contact(self, group_a: str | int, group_b: str | int, kn: float, kt: float | None = None,
                    kt_over_kn: float = 0.3, friction_deg: float = 30.0,
                    restitution: float | None = None, damping_ratio: float | None = None,
                    friction_while_pulling: bool = False) -> None:
        """Set the linear contact law between two groups.

        kn: normal stiffness [N/m] > 0; kt: tangential stiffness [N/m] (default kt_over_kn·kn);
        friction_deg: friction angle [deg] in [0, 90); restitution e in (0, 1] or damping_ratio
        zeta in [0, 1) (at most one; none = no viscous damping); friction_while_pulling: the
        Coulomb cap follows |F_n| also while the dashpot pulls (YADE's FrictViscoPM), else only
        the compression.
        """
        a, b = self.group_index(group_a), self.group_index(group_b)
        kn = float(kn)
        if not (math.isfinite(kn) and kn > 0):
            raise ValueError(f"normal stiffness must be positive, got {kn:g} N/m")
        kt = kn * float(kt_over_kn) if kt is None else float(kt)
        if not (math.isfinite(kt) and kt >= 0):
            raise ValueError(f"tangential stiffness must not be negative, got {kt:g} N/m")
        if not 0.0 <= float(friction_deg) < 90.0:
            raise ValueError(f"friction angle must be in [0, 90) deg, got {friction_deg}")
        zeta = _dashpot_ratio(restitution, damping_ratio)
        self._laws[(min(a, b), max(a, b))] = LinearLaw(
            normal_stiffness=kn, tangential_stiffness=kt,
            friction_coefficient=math.tan(math.radians(float(friction_deg))), damping_ratio=zeta,
            friction_while_pulling=bool(friction_while_pulling))

    def set_hertz_mindlin(self, group_a: str | int, group_b: str | int, youngs_modulus: float,
                          poisson_ratio: float = 0.25, friction_deg: float = 30.0,
                          restitution: float | None = None, damping_ratio: float | None = None,
                          impact_speed: float = 20.0) -> None:
        """Set the Hertz-Mindlin law between two groups of one material (tdem.laws.hertz_mindlin).

        youngs_modulus: E [Pa] > 0; poisson_ratio: nu in [0, 0.5); friction_deg as set_contact;
        restitution e in (0, 1] or damping_ratio zeta = -beta in [0, 1) of the Tsuji dashpot (at
        most one; none = no viscous damping); impact_speed [m/s]: the largest impact speed the
        automatic time step is made for.
        """
        a, b = self.group_index(group_a), self.group_index(group_b)
        if not 0.0 <= float(friction_deg) < 90.0:
            raise ValueError(f"friction angle must be in [0, 90) deg, got {friction_deg}")
        law = HertzMindlinLaw(youngs_modulus=float(youngs_modulus), poisson_ratio=float(poisson_ratio),
                              friction_coefficient=math.tan(math.radians(float(friction_deg))),
                              damping_ratio=_dashpot_ratio(restitution, damping_ratio),
                              impact_speed=float(impact_speed))
        why = law.problem()
        if why is not None or not all(map(math.isfinite, (law.youngs_modulus, law.impact_speed))):
            raise ValueError(f"Hertz-Mindlin law {why or 'has non-finite parameters'}: E = "
                             f"{youngs_modulus:g} Pa, nu = {poisson_ratio:g}, impact speed {impact_speed:g} m/s")
        self._laws[(min(a, b), max(a, b))] = law

    def set_gravity(self, gravity) -> None:
        """Gravitational acceleration (3,) [m/s^2]."""
        g = np.asarray(gravity, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(g)):
            raise ValueError("gravity must be finite")
        self.gravity = g

    # --- bodies -----------------------------------------------------------------------------
    def add_body(self, name: str, spheres_xyzr, density: float | None = None,
                 mass: float | None = None, position=(0.0, 0.0, 0.0), orientation_quat=None,
                 orientation_deg=None, velocity=(0.0, 0.0, 0.0), angular_velocity=(0.0, 0.0, 0.0),
                 group: str | int = "block", fixed: bool = False) -> int:
        """Add a rigid body made of spheres.

        spheres_xyzr: (N,4) [x, y, z, r] [m] in the shape's own frame (or a ClumpShape);
        density [kg/m^3] or mass [kg] (exactly one); position: world position of the centre of
        mass [m]; orientation of the shape's own frame, as a quaternion (w, x, y, z) or intrinsic
        x-y-z Euler angles [deg] (at most one; default identity); velocity [m/s];
        angular_velocity [rad/s] (world frame). Returns the body index.

        The stored orientation maps the body's principal frame to the world, so sphere world
        positions are position + R(q) @ sphere_offset, equal to position + R_user @ (x - com).
        """
        if not isinstance(name, str) or not name:
            raise ValueError("a body needs a non-empty name")
        if name in (b["name"] for b in self._bodies):
            raise ValueError(f"duplicate body name '{name}'")
        shape = spheres_xyzr if isinstance(spheres_xyzr, ClumpShape) else ClumpShape(spheres_xyzr)
        if (density is None) == (mass is None):
            raise ValueError("give exactly one of density or mass")
        props = shape.mass_properties
        if density is not None:
            density = float(density)
            if not (math.isfinite(density) and density > 0):
                raise ValueError(f"density must be positive, got {density:g} kg/m^3")
            mass = density * props.volume
        else:
            mass = float(mass)
            if not (math.isfinite(mass) and mass > 0):
                raise ValueError(f"mass must be positive, got {mass:g} kg")
            density = mass / props.volume
        moments, rot_shape_from_principal, offsets = shape.principal()
        if orientation_quat is not None and orientation_deg is not None:
            raise ValueError("give orientation_quat or orientation_deg, not both")
        if orientation_quat is not None:
            q_user = np.asarray(orientation_quat, dtype=np.float64).reshape(4)
            norm = np.linalg.norm(q_user)
            if not norm > 0:
                raise ValueError("orientation quaternion must not be zero")
            q_user = q_user / norm
        elif orientation_deg is not None:
            q_user = quat_from_euler_xyz_deg(orientation_deg)
        else:
            q_user = np.array([1.0, 0.0, 0.0, 0.0])
        q_principal = quat_from_matrix(rot_shape_from_principal)
        q = quat_multiply(q_user, q_principal)
        q /= np.linalg.norm(q)
        inertia = density * np.maximum(moments, 0.0)
        if np.any(inertia <= 0):
            raise ValueError(f"body '{name}' has a non-positive principal moment of inertia")
        self._bodies.append(dict(
            name=name, mass=mass, inertia=inertia,
            position=np.asarray(position, dtype=np.float64).reshape(3),
            orientation=q,
            velocity=np.asarray(velocity, dtype=np.float64).reshape(3),
            angular_velocity=np.asarray(angular_velocity, dtype=np.float64).reshape(3),
            group=self.group_index(group), fixed=int(bool(fixed))))
        self._spheres.append(np.column_stack([offsets, shape.spheres[:, 3]]))
        self.body_info.append(BodyInfo(name, mass, props.volume, density, inertia.copy()))
        return len(self._bodies) - 1

    def add_sphere(self, name: str, radius: float, density: float | None = None,
                   mass: float | None = None, **kwargs) -> int:
        """A single-sphere body of ``radius`` [m]; other arguments as :meth:`add_body`."""
        if not float(radius) > 0:
            raise ValueError(f"sphere radius must be positive, got {radius}")
        return self.add_body(name, [[0.0, 0.0, 0.0, float(radius)]], density=density, mass=mass,
                             **kwargs)

    def body_world_spheres(self, body: int) -> np.ndarray:
        """(N,4) world sphere centres and radii of a body at its initial pose [m]."""
        b = self._bodies[body]
        s = self._spheres[body]
        centres = b["position"] + s[:, :3] @ matrix_from_quat(b["orientation"]).T
        return np.column_stack([centres, s[:, 3]])

    # --- facets -----------------------------------------------------------------------------
    def add_facets(self, vertices, triangles, group="slope") -> int:
        """Add static triangles: vertices (V,3) [m], triangles (F,3) 0-based indices into these
        vertices; group: one group (name or index) for all, or a sequence with one group name per
        triangle (slope regions). Returns the group index (of the first triangle)."""
        v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
        t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
        if t.size and (t.min() < 0 or t.max() >= v.shape[0]):
            raise ValueError("facet vertex index out of range")
        if isinstance(group, (str, int, np.integer)):
            groups = np.full(t.shape[0], self.group_index(group), dtype=np.int32)
        else:
            names = list(group)
            if len(names) != t.shape[0]:
                raise ValueError("give one group per triangle")
            groups = np.array([self.group_index(n) for n in names], dtype=np.int32)
        g = int(groups[0]) if groups.size else self.group_index("slope")
        self._vertices.append(v)
        self._facets.append(t + self._n_vertices)
        self._facet_group.append(groups)
        self._n_vertices += v.shape[0]
        return g

    # --- build ------------------------------------------------------------------------------
    # --- drapery: node bodies, wires and their force-strain curves ----------------------------
    def add_nodes(self, prefix: str, positions, radius: float, masses, group: str | int = "drapery",
                  fixed=None) -> np.ndarray:
        """Add many single-sphere node bodies at once (mesh nodes carrying the wire mass).

        positions (N,3) [m]; radius [m] of the contact sphere; masses (N,) [kg] > 0; fixed (N,)
        bools (anchors). Names are f"{prefix}{i}". Returns the body indices (N,).
        """
        pos = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        mass = np.broadcast_to(np.asarray(masses, dtype=np.float64), (len(pos),))
        fix = np.zeros(len(pos), bool) if fixed is None else np.asarray(fixed, bool).reshape(-1)
        r = float(radius)
        if not r > 0 or np.any(~(mass > 0)):
            raise ValueError("node radius and masses must be positive")
        g = self.group_index(group)
        first = len(self._bodies)
        sphere = np.array([[0.0, 0.0, 0.0, r]])
        for i in range(len(pos)):
            inertia = np.full(3, 0.4 * mass[i] * r * r)
            self._bodies.append(dict(
                name=f"{prefix}{i}", mass=float(mass[i]), inertia=inertia, position=pos[i],
                orientation=np.array([1.0, 0.0, 0.0, 0.0]), velocity=np.zeros(3),
                angular_velocity=np.zeros(3), group=g, fixed=int(fix[i])))
            self._spheres.append(sphere)
        return np.arange(first, first + len(pos), dtype=np.int32)

    def add_curve(self, strain, force, unload_slope: float = 0.0) -> int:
        """A force-strain curve of a whole link: strains [-] increasing from above 0, forces [N]
        (the point (0, 0) is implied; the link breaks past the last strain), unloading along
        unload_slope [N per unit strain] (0: the curve's steepest slope). Returns its index."""
        e = np.asarray(strain, dtype=np.float64).reshape(-1)
        f = np.asarray(force, dtype=np.float64).reshape(-1)
        if e.size == 0 or e.size != f.size or np.any(np.diff(np.concatenate([[0.0], e])) <= 0) \
                or np.any(f <= 0):
            raise ValueError("a force-strain curve needs increasing positive strains and positive forces")
        curves = self.__dict__.setdefault("_curves", [])
        curves.append((e, f, float(unload_slope)))
        return len(curves) - 1

    def add_wires(self, nodes, curve, rest_length=None, stiffness_factor=1.0) -> np.ndarray:
        """Tension-only links between body pairs nodes (W,2) following curve `curve` (an index, or
        (W,) indices, one per link).

        rest_length (W,) [m] defaults to the current distance; stiffness_factor (W,) in (0, 1].
        Returns the wire indices."""
        pairs = np.asarray(nodes, dtype=np.int32).reshape(-1, 2)
        wires = self.__dict__.setdefault("_wires", [])
        if rest_length is None:
            pos = np.array([self._bodies[i]["position"] for i in range(len(self._bodies))])
            rest_length = np.linalg.norm(pos[pairs[:, 1]] - pos[pairs[:, 0]], axis=1)
        rest = np.broadcast_to(np.asarray(rest_length, dtype=np.float64), (len(pairs),)).copy()
        factor = np.broadcast_to(np.asarray(stiffness_factor, dtype=np.float64), (len(pairs),)).copy()
        first = sum(len(w[0]) for w in wires)
        curves = np.broadcast_to(np.asarray(curve, dtype=np.int32), (len(pairs),)).copy()
        wires.append((pairs, rest, curves, factor))
        return np.arange(first, first + len(pairs), dtype=np.int32)

    def _wire_arrays(self) -> dict:
        wires = self.__dict__.get("_wires", [])
        curves = self.__dict__.get("_curves", [])
        if not wires:
            return {}
        P = max(len(c[0]) for c in curves)
        cs = np.zeros((len(curves), P))
        cf = np.zeros((len(curves), P))
        for c, (e, f, _) in enumerate(curves):
            cs[c, :len(e)], cf[c, :len(f)] = e, f
            cs[c, len(e):], cf[c, len(f):] = e[-1], f[-1]
        return dict(
            wire_nodes=np.concatenate([w[0] for w in wires]),
            wire_rest_length=np.concatenate([w[1] for w in wires]),
            wire_curve=np.concatenate([w[2] for w in wires]),
            wire_stiffness_factor=np.concatenate([w[3] for w in wires]),
            curve_strain=cs, curve_force=cf,
            curve_points=np.array([len(c[0]) for c in curves], np.int32),
            curve_unload_slope=np.array([c[2] for c in curves]))

    def finalize(self) -> Model:
        """Build the Model (arrays copied; the builder can keep being used)."""
        counts = [s.shape[0] for s in self._spheres]
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int32) if counts else \
            np.zeros(0, np.int32)
        spheres = np.concatenate(self._spheres) if self._spheres else np.zeros((0, 4))
        bodies = self._bodies

        def col(key, width):
            return np.array([b[key] for b in bodies], dtype=np.float64).reshape(-1, width)

        return Model(
            group_names=list(self.group_names),
            group_local_damping=np.array(self._group_damping, dtype=np.float64),
            contact_laws=dict(self._laws),
            body_names=[b["name"] for b in bodies],
            body_mass=np.array([b["mass"] for b in bodies], dtype=np.float64),
            body_principal_inertia=col("inertia", 3),
            body_position=col("position", 3),
            body_orientation=col("orientation", 4),
            body_velocity=col("velocity", 3),
            body_angular_velocity=col("angular_velocity", 3),
            body_group=np.array([b["group"] for b in bodies], dtype=np.int32),
            body_fixed=np.array([b["fixed"] for b in bodies], dtype=np.int32),
            body_sphere_start=starts,
            body_sphere_count=np.array(counts, dtype=np.int32),
            sphere_body=np.repeat(np.arange(len(bodies), dtype=np.int32), counts),
            sphere_offset=spheres[:, :3],
            sphere_radius=spheres[:, 3],
            vertices=np.concatenate(self._vertices) if self._vertices else np.zeros((0, 3)),
            facets=np.concatenate(self._facets) if self._facets else np.zeros((0, 3), np.int32),
            facet_group=np.concatenate(self._facet_group) if self._facet_group else
            np.zeros(0, np.int32),
            gravity=self.gravity.copy(),
            **self._wire_arrays(),
        )
