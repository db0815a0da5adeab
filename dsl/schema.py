"""The scenario language, declared once.

Everything a scenario file may contain is described here by a tree of small declarative nodes:

- :class:`Value`   a leaf: type, unit, default, bounds, choices, doc;
- :class:`Section` a mapping with a fixed set of keys (and "exactly one of" alternatives);
- :class:`Tagged`  a mapping whose ``kind`` key selects which keys are valid;
- :class:`MapOf`   a mapping of user-chosen names to sections (``materials: {rock: {...}}``);
- :class:`ListOf`  a list of sections (``blocks: [...]``).

The validator (:mod:`dsl.validate`), the JSON Schema and the Markdown reference
(:mod:`dsl.schemadoc`) are all generated from :data:`SCENARIO`, so they cannot drift apart.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Union


class _Missing:
    def __repr__(self) -> str:
        return "MISSING"


MISSING: Any = _Missing()
"""Marker for "no default"."""


@dataclass
class Value:
    """A leaf value.

    kind: 'number' (float, ints accepted), 'integer', 'string', 'boolean';
    shape: None for a scalar, else a tuple of list lengths with None for "any length >= 1",
      e.g. (3,) a 3-vector, (None, 4) a list of [x, y, z, r] rows;
    unit: SI unit written in the reference ('m', 'kg/m^3', '-', 'deg'...);
    minimum / exclusive_minimum / maximum / exclusive_maximum: bounds of a scalar number;
    choices: allowed values of a string; pattern: regular expression of a string.
    """

    kind: str
    doc: str
    unit: str | None = None
    default: Any = MISSING
    required: bool = False
    shape: tuple | None = None
    minimum: float | None = None
    exclusive_minimum: float | None = None
    maximum: float | None = None
    exclusive_maximum: float | None = None
    choices: tuple | None = None
    pattern: str | None = None
    example: Any = MISSING


@dataclass
class Section:
    """A mapping with fixed keys.

    one_of: groups of mutually exclusive keys; in each group exactly one key must be given,
      unless the group's first entry is listed in ``one_of_default`` (then that key, with its
      default, is used when none is given) or ``one_of_optional`` holds the group index.
    closed_message: message for any key at all (a section that accepts no keys yet).
    """

    doc: str
    keys: dict[str, "Node"] = field(default_factory=dict)
    required: bool = False
    one_of: list[tuple[str, ...]] = field(default_factory=list)
    one_of_default: dict[int, str] = field(default_factory=dict)
    one_of_optional: set[int] = field(default_factory=set)
    fill_default: bool = True
    """When absent from the file, insert the section with its defaults (False: leave it out)."""
    closed_message: str | None = None
    requires: dict[str, str] = field(default_factory=dict)
    """key -> another key that must be present for it to be valid (``transform`` needs ``mesh``)."""


@dataclass
class Tagged:
    """A mapping whose ``tag`` key (a string) selects one of several sections."""

    doc: str
    variants: dict[str, Section]
    tag: str = "kind"
    required: bool = False


@dataclass
class MapOf:
    """A mapping of user-chosen names (matching ``name_pattern``) to ``item``."""

    doc: str
    item: "Node"
    name_doc: str = "name"
    name_pattern: str | None = None
    name_pattern_doc: str = ""


@dataclass
class ListOf:
    """A list of ``item`` sections."""

    doc: str
    item: "Node"
    required: bool = False
    min_items: int = 0


Node = Union[Value, Section, Tagged, MapOf, ListOf]

GROUP_NAME = r"^[A-Za-z_][A-Za-z0-9_]*$"
GROUP_NAME_DOC = "letters, digits and '_', starting with a letter or '_' (no '-' or '.')"
PAIR_NAME = r"^[A-Za-z_][A-Za-z0-9_]*-[A-Za-z_][A-Za-z0-9_]*$"


def _vec3(doc: str, unit: str, default: Any = MISSING, required: bool = False) -> Value:
    return Value("number", doc, unit=unit, default=default, required=required, shape=(3,))


_TRANSFORM = Section(
    "Rigid transform applied to the mesh vertices: scale first, then rotate, then translate.",
    {
        "scale": Value("number", "Uniform scale factor of the mesh coordinates.", unit="-",
                       default=1.0, exclusive_minimum=0.0),
        "rotate_deg": _vec3("Rotation as intrinsic x-y-z Euler angles (rotate about x, then the "
                            "new y, then the new z).", "deg", default=[0.0, 0.0, 0.0]),
        "translate": _vec3("Translation added after scaling and rotating.", "m",
                           default=[0.0, 0.0, 0.0]),
    },
    fill_default=False,
)

_BENCH = Section(
    "A horizontal bench interrupting the face.",
    {
        "at": Value("number", "Elevation of the bench above the toe ground (0 < at < height).",
                    unit="m", required=True, exclusive_minimum=0.0),
        "width": Value("number", "Horizontal width of the bench (along x).", unit="m",
                       required=True, exclusive_minimum=0.0),
    },
)

_FACET_SIZE = Value("number", "Largest triangle edge along the profile and along y (each quad of "
                    "that size is split into two triangles).", unit="m", default=2.0,
                    exclusive_minimum=0.0)

_GENERATE = Tagged(
    "A slope generated from a few dimensions.",
    {
        "highwall": Section(
            "A benched highwall: x points away from the wall (downslope), y runs along the wall "
            "centred on 0, z is up. Crest ground at z = height from x = -crest_length to x = 0, "
            "then the face dips at face_angle_deg down to z = 0 (interrupted by benches), then "
            "toe ground at z = 0 for toe_length. Extruded over width in y.",
            {
                "height": Value("number", "Height of the crest above the toe.", unit="m",
                                required=True, exclusive_minimum=0.0),
                "face_angle_deg": Value("number", "Dip of the face from horizontal (90 = vertical).",
                                        unit="deg", required=True, exclusive_minimum=0.0,
                                        maximum=90.0),
                "width": Value("number", "Extent along the wall (y from -width/2 to width/2).",
                               unit="m", required=True, exclusive_minimum=0.0),
                "crest_length": Value("number", "Length of crest ground behind the face (x < 0).",
                                      unit="m", default=5.0, minimum=0.0),
                "toe_length": Value("number", "Length of toe ground in front of the face.",
                                    unit="m", default=15.0, minimum=0.0),
                "benches": ListOf("Benches, each at an elevation strictly between 0 and height.",
                                  _BENCH),
                "facet_size": _FACET_SIZE,
            },
        ),
        "incline": Section(
            "A rectangular plane through `origin` dipping at angle_deg towards +x, so the surface "
            "is z - origin_z = -tan(angle)·(x - origin_x); centred on origin, length along the dip "
            "and width along y. angle 0 gives a flat floor.",
            {
                "angle_deg": Value("number", "Dip of the plane from horizontal.", unit="deg",
                                   required=True, minimum=0.0, exclusive_maximum=90.0),
                "length": Value("number", "Extent along the dip direction (measured in the plane).",
                                unit="m", required=True, exclusive_minimum=0.0),
                "width": Value("number", "Extent across the dip (along y).", unit="m",
                               required=True, exclusive_minimum=0.0),
                "facet_size": _FACET_SIZE,
                "origin": _vec3("Centre of the plane.", "m", default=[0.0, 0.0, 0.0]),
            },
        ),
    },
)

_FACETS = Section(
    "Explicit triangles.",
    {
        "vertices": Value("number", "Vertex positions [[x, y, z], ...].", unit="m",
                          required=True, shape=(None, 3)),
        "triangles": Value("integer", "Vertex indices (0-based) of each triangle [[i, j, k], ...]; "
                           "counter-clockwise seen from the side blocks come from.", unit="-",
                           required=True, shape=(None, 3)),
    },
)

_SLOPE = Section(
    "The static terrain, made of triangle facets. Exactly one of generate, mesh or facets. "
    "Omit the whole section for free flight.",
    {
        "group": Value("string", "Group of the slope facets (used in contacts).", default="slope",
                       pattern=GROUP_NAME),
        "generate": _GENERATE,
        "mesh": Value("string", "Mesh file of any format trimesh reads (STL, OBJ, PLY, OFF, GLB...),"
                      " relative to the scenario file.", example="meshes/site.stl"),
        "transform": _TRANSFORM,
        "facets": _FACETS,
    },
    one_of=[("generate", "mesh", "facets")],
    requires={"transform": "mesh"},
    fill_default=False,
)

_SHAPE = Tagged(
    "Shape of a block, in its own frame (the release position is the block's centre of mass).",
    {
        "sphere": Section("A single sphere.", {
            "radius": Value("number", "Sphere radius.", unit="m", required=True,
                            exclusive_minimum=0.0),
        }),
        "clump": Section("A rigid clump of overlapping spheres; mass and inertia are those of "
                         "their union.", {
            "spheres": Value("number", "Spheres [[x, y, z, r], ...] in the shape's own frame.",
                             unit="m", required=True, shape=(None, 4)),
        }),
        "box": Section("A box filled with overlapping spheres of radius r on a regular grid, "
                       "inset by r so the spheres touch the box faces, spacing <= r. Its mass "
                       "is that of the union of the spheres (edges and corners are rounded: about "
                       "80 % of the full box with the default r for a cube); give `mass` to set "
                       "the mass of the full box instead.", {
            "size": _vec3("Edge lengths [a, b, c] along x, y, z.", "m", required=True),
            "sphere_radius": Value("number", "Radius r of the filling spheres; default "
                                   "min(size)/4, at most min(size)/2.", unit="m",
                                   exclusive_minimum=0.0),
        }),
    },
    required=True,
)

_RELEASE = Section(
    "Initial state of the block.",
    {
        "position": _vec3("Initial position of the block's centre of mass.", "m", required=True),
        "velocity": _vec3("Initial velocity of the centre of mass.", "m/s", default=[0.0, 0.0, 0.0]),
        "angular_velocity": _vec3("Initial angular velocity, world frame.", "rad/s",
                                  default=[0.0, 0.0, 0.0]),
        "orientation_deg": _vec3("Initial orientation of the shape's own frame as intrinsic x-y-z "
                                 "Euler angles.", "deg", default=[0.0, 0.0, 0.0]),
    },
    required=True,
)

_BLOCK = Section(
    "A rigid block (a sphere or a clump of spheres).",
    {
        "name": Value("string", "Unique block name (used in outputs).", required=True),
        "shape": _SHAPE,
        "material": Value("string", "Name of a material in `materials` (gives the density)."),
        "mass": Value("number", "Mass of the block (instead of a material).", unit="kg",
                      exclusive_minimum=0.0),
        "group": Value("string", "Group of the block (used in contacts and damping).",
                       default="block", pattern=GROUP_NAME),
        "fixed": Value("boolean", "A fixed block is not integrated.", default=False),
        "release": _RELEASE,
    },
    one_of=[("material", "mass")],
)

_DAMPING = Section(
    "Viscous normal dashpot, from a coefficient of restitution or a damping ratio "
    "(exactly one). Omit for no viscous damping.",
    {
        "restitution": Value("number", "Normal coefficient of restitution e of a linear "
                             "spring-dashpot; zeta = -ln e / sqrt(pi^2 + ln^2 e).", unit="-",
                             exclusive_minimum=0.0, maximum=1.0),
        "ratio": Value("number", "Damping ratio zeta of the normal dashpot, "
                       "c_n = 2 zeta sqrt(m k_n).", unit="-", minimum=0.0, exclusive_maximum=1.0),
    },
    one_of=[("restitution", "ratio")],
    fill_default=False,
)

_CONTACT = Section(
    "Contact law between two groups: F_n = k_n u_n (compression only), incremental tangential "
    "spring k_t, Coulomb cap |F_t| <= |F_n| tan(friction).",
    {
        "law": Value("string", "Contact law.", default="linear", choices=("linear",)),
        "kn": Value("number", "Normal stiffness k_n.", unit="N/m", required=True,
                    exclusive_minimum=0.0),
        "kt_over_kn": Value("number", "Tangential stiffness as a fraction of k_n.", unit="-",
                            default=0.3, minimum=0.0),
        "kt": Value("number", "Tangential stiffness k_t (instead of kt_over_kn).", unit="N/m",
                    minimum=0.0),
        "friction_deg": Value("number", "Friction angle phi (Coulomb coefficient tan phi).",
                              unit="deg", required=True, minimum=0.0, exclusive_maximum=90.0),
        "damping": _DAMPING,
    },
    one_of=[("kt_over_kn", "kt")],
    one_of_default={0: "kt_over_kn"},
)

SCENARIO = Section(
    "A tdem scenario file.",
    {
        "scenario": Value("string", "Name of the scenario (used in outputs).", required=True),
        "description": Value("string", "Free text."),
        "gravity": _vec3("Gravitational acceleration.", "m/s^2", default=[0.0, 0.0, -9.81]),
        "duration": Value("number", "Simulated time.", unit="s", required=True,
                          exclusive_minimum=0.0),
        "timestep": Section(
            "Time step: automatic (safety x critical step) or fixed (exactly one).",
            {
                "safety": Value("number", "Fraction of the critical time step (automatic dt).",
                                unit="-", default=0.2, exclusive_minimum=0.0, maximum=1.0),
                "dt": Value("number", "Fixed time step.", unit="s", exclusive_minimum=0.0),
            },
            one_of=[("safety", "dt")],
            one_of_default={0: "safety"},
        ),
        "materials": MapOf(
            "Materials by name.",
            Section("A material.", {
                "density": Value("number", "Mass density.", unit="kg/m^3", required=True,
                                 exclusive_minimum=0.0),
            }),
            name_doc="material name",
        ),
        "groups": MapOf(
            "Body and facet groups by name (optional: groups named by blocks, the slope or "
            "contacts exist implicitly with default settings).",
            Section("A group.", {
                "local_damping": Value("number", "Cundall local non-viscous damping coefficient.",
                                       unit="-", default=0.0, minimum=0.0, exclusive_maximum=1.0),
            }),
            name_doc="group name",
            name_pattern=GROUP_NAME,
            name_pattern_doc=GROUP_NAME_DOC,
        ),
        "contacts": MapOf(
            "Contact laws, one per pair of groups, keyed 'groupA-groupB'. A pair without a law "
            "never interacts.",
            _CONTACT,
            name_doc="groupA-groupB",
            name_pattern=PAIR_NAME,
            name_pattern_doc="two group names joined by '-'",
        ),
        "slope": _SLOPE,
        "blocks": ListOf("The blocks.", _BLOCK),
        "effects": Section(
            "Physics beyond the base model (air drag, rolling resistance...). None exist yet.",
            {},
            closed_message="no effects beyond the base model exist yet",
        ),
        "output": Section("Output sampling.", {
            "every": Value("number", "Sampling interval of the trajectory and the recording.",
                           unit="s", default=0.01, exclusive_minimum=0.0),
        }),
    },
)
"""The whole scenario language."""


def iter_key_paths(node: Node = SCENARIO, prefix: str = "") -> list[str]:
    """Every documented key path, e.g. ``blocks[].shape{kind=box}.size`` is listed as
    ``blocks[].shape.size``; map entries appear as ``materials.<material name>.density``."""
    out: list[str] = []

    def walk(n: Node, p: str) -> None:
        if isinstance(n, Section):
            for k, child in n.keys.items():
                q = f"{p}.{k}" if p else k
                out.append(q)
                walk(child, q)
        elif isinstance(n, Tagged):
            out.append(f"{p}.{n.tag}")
            seen: set[str] = set()
            for variant in n.variants.values():
                for k, child in variant.keys.items():
                    q = f"{p}.{k}"
                    if q not in seen:
                        seen.add(q)
                        out.append(q)
                    walk(child, q)
        elif isinstance(n, MapOf):
            walk(n.item, f"{p}.<{n.name_doc}>")
        elif isinstance(n, ListOf):
            walk(n.item, f"{p}[]")

    walk(node, prefix)
    # keep first occurrence order, drop duplicates
    return list(dict.fromkeys(out))
