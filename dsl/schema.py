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

from tdem.effects.params import BUILTIN as BUILTIN_EFFECTS
from tdem.laws.params import REQUIRED as LAW_REQUIRED
from tdem.laws.params import SPECS as LAW_SPECS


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
    default: str | None = None
    """The variant used when the tag key is not written (None: the tag must be given)."""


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
        "face_angle_deg": Value("number", "Dip of the face below this bench (default: the "
                                "wall's face_angle_deg); benches with their own angles make a wall "
                                "of several faces.", unit="deg", exclusive_minimum=0.0,
                                maximum=90.0),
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
            "toe ground at z = 0 for toe_length. Extruded over width in y. Its facets are named "
            "by part for `regions`: crest, face, bench, toe.",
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

_GRID = Section(
    "An elevation raster triangulated at its resolution or a coarser one: an ESRI ASCII grid "
    "(.asc: ncols, nrows, xllcorner/xllcenter, yllcorner/yllcenter, cellsize, NODATA_value, then "
    "the rows, north first) or an XYZ point grid (one 'x y z' per line, a complete regular grid "
    "in any order). Each grid cell becomes two triangles through its four nodes; cells touching "
    "NODATA are left out.",
    {
        "file": Value("string", "Raster file, relative to the scenario file.", required=True,
                      example="rasters/gully.asc"),
        "format": Value("string", "File format; auto: .asc/.grd are ESRI ASCII grids, anything "
                        "else an XYZ point grid.", default="auto", choices=("auto", "asc", "xyz")),
        "coarsen": Value("integer", "Keep every n-th node along x and y (and the last row and "
                         "column); 1 = the raster's own resolution.", unit="-", default=1,
                         minimum=1),
    },
)

_ROUGHNESS = Section(
    "Seeded surface roughness: every vertex moves along its normal by a smooth random field "
    "(sum of random cosine modes, Gaussian correlation exp(-r^2/(2 l^2))). Needs facets smaller "
    "than the correlation length to show.",
    {
        "amplitude": Value("number", "Standard deviation of the displacement.", unit="m",
                           required=True, minimum=0.0),
        "correlation_length": Value("number", "Correlation length l of the field.", unit="m",
                                    required=True, exclusive_minimum=0.0),
        "seed": Value("integer", "Seed of the random field (the same seed gives the same "
                      "surface).", unit="-", default=0, minimum=0),
    },
    fill_default=False,
)

_REGION = Section(
    "A region of the slope with its own group (and so its own contact laws): the facets of a "
    "named part, or whose centroid lies in a box or an elevation range. Later regions override "
    "earlier ones; facets in no region keep the slope's group.",
    {
        "group": Value("string", "Group of the selected facets (name it in `contacts`, e.g. "
                       "block-toe).", required=True, pattern=GROUP_NAME),
        "part": Value("string", "Named part: crest, face, bench or toe of a generated highwall; "
                      "an object/group name of a mesh file."),
        "box": Value("number", "Box [[xmin, ymin, zmin], [xmax, ymax, zmax]] holding the facet "
                     "centroids.", unit="m", shape=(2, 3)),
        "elevation": Value("number", "Elevation range [zmin, zmax] of the facet centroids.",
                           unit="m", shape=(2,)),
    },
    one_of=[("part", "box", "elevation")],
)

_SLOPE = Section(
    "The static terrain, made of triangle facets. Exactly one of generate, mesh, grid or facets. "
    "Omit the whole section for free flight.",
    {
        "group": Value("string", "Group of the slope facets (used in contacts).", default="slope",
                       pattern=GROUP_NAME),
        "generate": _GENERATE,
        "mesh": Value("string", "Mesh file of any format trimesh reads (STL, OBJ, PLY, OFF, GLB...),"
                      " relative to the scenario file. Its objects/groups are parts for "
                      "`regions`.", example="meshes/site.stl"),
        "grid": _GRID,
        "transform": _TRANSFORM,
        "facets": _FACETS,
        "roughness": _ROUGHNESS,
        "regions": ListOf("Regions with their own groups (rock face, toe ground, muck pile...).",
                          _REGION),
    },
    one_of=[("generate", "mesh", "grid", "facets")],
    requires={"transform": ("mesh", "grid")},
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
        "mesh": Section("A closed (watertight) rock mesh, any format trimesh reads, filled with "
                        "overlapping spheres by greedy coverage of inscribed spheres. The shape's "
                        "own frame is the mesh's (after scale). summary.json reports the clump's "
                        "volume and principal inertias against the solid's.", {
            "file": Value("string", "Mesh file, relative to the scenario file.", required=True,
                          example="meshes/rock.obj"),
            "spheres": Value("integer", "Number of filling spheres N.", unit="-", default=30,
                             minimum=1, maximum=500),
            "scale": Value("number", "Uniform scale of the mesh coordinates.", unit="-",
                           default=1.0, exclusive_minimum=0.0),
            "fit": Value("string", "volume: radii scaled so the union of the spheres has the "
                         "solid's volume; inscribed: spheres stay inside the solid.",
                         default="volume", choices=("volume", "inscribed")),
            "mass_from": Value("string", "solid: mass, centre and inertia of the solid mesh (the "
                               "spheres only give the contact surface); spheres: those of the "
                               "union of the spheres.", default="solid",
                               choices=("solid", "spheres")),
        }),
    },
    required=True,
)

def _release_keys() -> dict:
    return {
        "position": _vec3("Initial position of the block's centre of mass (must be above the "
                          "slope, clear of it).", "m", required=True),
        "velocity": _vec3("Initial velocity of the centre of mass.", "m/s", default=[0.0, 0.0, 0.0]),
        "angular_velocity": _vec3("Initial angular velocity, world frame.", "rad/s",
                                  default=[0.0, 0.0, 0.0]),
        "orientation_deg": _vec3("Initial orientation of the shape's own frame as intrinsic x-y-z "
                                 "Euler angles.", "deg", default=[0.0, 0.0, 0.0]),
        "random_orientation": Value("boolean", "Draw the orientation uniformly at random "
                                    "(from the scenario's `seed`) instead of orientation_deg.",
                                    default=False),
    }


_RELEASE = Section(
    "One release: the initial state of the block (one body named after the block).",
    _release_keys(),
    one_of=[("orientation_deg", "random_orientation")],
    one_of_default={0: "orientation_deg"},
    fill_default=False,
)

_TEST = Section(
    "A named test: one release of the block, as a field campaign repeats drops. Each test is a "
    "body of the one world, named '<block>.<test>' in the outputs.",
    {"name": Value("string", "Test name (unique within the block).", required=True,
                   pattern=r"^[A-Za-z0-9_]+$"), **_release_keys()},
    one_of=[("orientation_deg", "random_orientation")],
    one_of_default={0: "orientation_deg"},
)


def _range3(doc: str, unit: str) -> Section:
    return Section(doc + " Each component is drawn uniformly between min and max.", {
        "min": _vec3("Lower bound.", unit, default=[0.0, 0.0, 0.0]),
        "max": _vec3("Upper bound.", unit, default=[0.0, 0.0, 0.0]),
    })


_MONTE_CARLO = Section(
    "Monte Carlo releases: `count` bodies of this block in one world (they do not touch each "
    "other unless a contact law names the block's group with itself), each drawn from the "
    "distributions below with the scenario's `seed`; the same seed gives the same releases. "
    "Bodies are named '<block>.<k>' (k = 0 .. count-1, zero-padded).",
    {
        "count": Value("integer", "Number of releases N.", unit="-", required=True, minimum=1,
                       maximum=100000),
        "line": Value("number", "Release points drawn uniformly on the segment [[x, y, z], "
                      "[x, y, z]] (e.g. along the crest).", unit="m", shape=(2, 3)),
        "area": Value("number", "Release points drawn uniformly in the box [[xmin, ymin, zmin], "
                      "[xmax, ymax, zmax]] (an area of the crest when zmin = zmax).", unit="m",
                      shape=(2, 3)),
        "clearance": Value("number", "If given, each release height is the slope surface below "
                           "the drawn point plus the block's bounding radius plus this clearance "
                           "(the drawn z is ignored).", unit="m", minimum=0.0),
        "velocity": _range3("Initial velocity.", "m/s"),
        "angular_velocity": _range3("Initial angular velocity (world frame).", "rad/s"),
        "orientation": Value("string", "random: uniform random orientations; fixed: every "
                             "body at orientation_deg.", default="random",
                             choices=("random", "fixed")),
        "orientation_deg": _vec3("Orientation of every body when orientation is fixed.", "deg",
                                 default=[0.0, 0.0, 0.0]),
        "size_scale": Section("Block size factor s, drawn uniformly in [min, max]: the shape is "
                              "scaled by s and its mass by s^3.", {
            "min": Value("number", "Smallest factor.", unit="-", default=1.0,
                         exclusive_minimum=0.0),
            "max": Value("number", "Largest factor.", unit="-", default=1.0,
                         exclusive_minimum=0.0),
        }),
    },
    one_of=[("line", "area")],
    fill_default=False,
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
        "tests": ListOf("Named tests: several releases of this block, each a body.", _TEST,
                        min_items=1),
        "monte_carlo": _MONTE_CARLO,
    },
    one_of=[("material", "mass"), ("release", "tests", "monte_carlo")],
)

_GAUGE = Section(
    "A gauge recording every block crossing (time, position, velocity, speed, rotational speed, "
    "kinetic energy and passing height of the centre of mass above the slope), interpolated "
    "between samples on the cubic Hermite path through both positions and velocities. Exactly "
    "one of plane or polyline.",
    {
        "name": Value("string", "Unique gauge name (used in events.csv and summary.json).",
                      required=True, pattern=r"^[A-Za-z0-9_]+$"),
        "plane": Section("An unbounded plane through `point` with normal `normal` (a portal, "
                         "a barrier line...). Direction +1 means crossing along the normal.", {
            "point": _vec3("A point of the plane.", "m", required=True),
            "normal": _vec3("Normal of the plane (need not be unit length).", "-", required=True),
        }, fill_default=False),
        "polyline": Value("number", "A vertical curtain standing on a polyline in plan "
                          "[[x, y], ...] (the toe line, a barrier's foot...). Direction +1 means "
                          "crossing from right to left, walking from the first point.", unit="m",
                          shape=(None, 2)),
    },
    one_of=[("plane", "polyline")],
)

_STOP = Section(
    "When a block's part in the run is over, and when the run stops early: once every block "
    "satisfies one of the conditions in `when` (the duration always ends the run). The rest "
    "thresholds also decide each block's state (at_rest / moving / left_domain) in "
    "summary.json.",
    {
        "when": Value("string", "Conditions: at_rest (slow for rest_time), past_gauge (crossed "
                      "`gauge`), left_domain (outside the slope's bounds grown by domain_margin). "
                      "Empty: run to the duration.", default=[], shape=(None,),
                      choices=("at_rest", "past_gauge", "left_domain")),
        "gauge": Value("string", "Gauge name for past_gauge."),
        "rest_speed": Value("number", "A block is slow below this speed...", unit="m/s",
                            default=0.05, exclusive_minimum=0.0),
        "rest_angular_speed": Value("number", "...and below this rotational speed.",
                                    unit="rad/s", default=0.5, exclusive_minimum=0.0),
        "rest_time": Value("number", "A block is at rest once slow at every sample for this "
                           "long.", unit="s", default=0.2, minimum=0.0),
        "domain_margin": Value("number", "Margin added to the slope's bounding box to make the "
                               "domain (the floor is its lowest point minus the margin).",
                               unit="m", default=1.0, minimum=0.0),
    },
)

def _wire_section(doc: str, required_curve: bool) -> Section:
    keys = {
        "diameter": Value("number", "Wire diameter.", unit="m", required=True, exclusive_minimum=0.0),
        "density": Value("number", "Density of the wire steel.", unit="kg/m^3", default=7850.0,
                         exclusive_minimum=0.0),
        "curve": Value("number", "Tensile test of one wire: rows [strain, value], strain increasing "
                       "from above 0; (0, 0) is implied, the wire breaks past the last row. Values "
                       "are stresses (curve_units: stress, F = sigma A), forces, or forces per metre of "
                       "panel width (curve_units: force_per_width).", unit="-, Pa, N or N/m",
                       required=required_curve, shape=(None, 2),
                       example=[[0.0019, 2.5e8], [0.0192, 3.22e8], [0.05, 3.83e8], [0.35, 5.66e8]]),
        "curve_units": Value("string", "What the curve's second column is: 'stress' or 'force' "
                             "of one wire, or 'force_per_width', the tensile test of a whole mesh "
                             "panel (force per metre of width against the panel's strain, as "
                             "EN 10223-3 reports it) for an equivalent square mesh whose wires "
                             "each carry value x opening: a coarse mesh with the strength *and* "
                             "the compliance of the real one (`tdem mesh-test` measures a "
                             "mesh's curve).", default="stress",
                             choices=("stress", "force", "force_per_width")),
    }
    return Section(doc, keys, fill_default=False)


_DRAPERY = Section(
    "A wire-mesh drapery hanging over the slope, anchored along its top edge: nodes are small "
    "spheres carrying the wire mass, linked by tension-only wires (Thoeni et al. 2014). The panel "
    "is draped over the slope's profile at y = center_y (slopes dipping towards +x), from top_x "
    "down to the toe or to down_to_z. Its nodes form the group `group`; give contact laws "
    "'block-drapery' and 'drapery-slope' (nodes never touch each other). Before the blocks are "
    "released the mesh settles under gravity (install); the settled mesh is cached and reused.",
    {
        "group": Value("string", "Group of the mesh nodes.", default="drapery", pattern=GROUP_NAME),
        "pattern": Value("string", "Mesh type: double-twisted hexagonal (EN 10223-3), square "
                         "(welded) or diamond (chain-link).", required=True,
                         choices=("hexagonal", "square", "diamond")),
        "opening": Value("number", "Mesh opening: hexagonal D (distance between neighbouring "
                         "twists, 0.08 for 8x10), square/diamond mesh side.", unit="m",
                         required=True, exclusive_minimum=0.0),
        "mesh_height": Value("number", "Hexagonal mesh height H: the period of the twists "
                             "along a column; default 2 openings (8x10: 0.16, as Thoeni et al. "
                             "2013 model it).", unit="m", exclusive_minimum=0.0),
        "twist_length": Value("number", "Hexagonal twist length; default 0.5 opening "
                              "(8x10: 0.04).", unit="m",
                              exclusive_minimum=0.0),
        "wire": _wire_section("The mesh wire (a twist is two of them; see wire_model).", True),
        "selvedge": _wire_section("The border wire: a straight wire down each side of the panel "
                                  "from corner to corner through the nodes on it, as in YADE's "
                                  "net tensile example (default: the mesh wire; its curve "
                                  "defaults to the mesh wire's).", False),
        "cover": Section("Where the panel lies.", {
            "width": Value("number", "Panel width across the slope (along y).", unit="m",
                           required=True, exclusive_minimum=0.0),
            "center_y": Value("number", "y of the panel's centre line.", unit="m", default=0.0),
            "top_x": Value("number", "x of the top edge (the anchor line), behind the crest.",
                           unit="m", default=-1.0),
            "down_to_z": Value("number", "Lowest elevation the panel reaches; omit to hang down "
                               "to the toe.", unit="m"),
        }, required=True),
        "offset": Value("number", "Distance of the laid mesh above the slope surface.", unit="m",
                        default=0.02, minimum=0.0),
        "lay": Value("string", "How the panel is laid before it settles: 'taut' spans the "
                     "concave parts of the profile (benches, the foot of a steeper face) as the "
                     "hanging mesh does under its own weight, so it has less far to move while it "
                     "settles; 'surface' follows the profile everywhere.", default="taut",
                     choices=("taut", "surface")),
        "block_contact": Value("string", "Where blocks touch the mesh: 'wires' along every wire "
                               "(a capsule of node_radius between its nodes, so a block larger "
                               "than the opening cannot slip between nodes); 'nodes' only at "
                               "the node spheres, as in Thoeni et al. (2014).", default="wires",
                               choices=("wires", "nodes")),
        "node_radius": Value("number", "Contact radius of the mesh nodes.", unit="m", default=0.01,
                             exclusive_minimum=0.0),
        "anchors": Section("Anchoring along the top edge, and bolts.", {
            "spacing": Value("number", "Spacing of the anchored nodes along the top edge (both "
                             "corners are always anchored).", unit="m", default=1.0,
                             exclusive_minimum=0.0),
            "bolts": Value("number", "Extra anchor points [x, y, z]: the nearest node is fixed.",
                           unit="m", default=[], shape=(None, 3)),
            "top_rope": _wire_section("A support rope along the panel's top edge, fixed at the "
                                      "anchors: the top row of nodes hangs on it between anchors "
                                      "(links of the rope's section and curve join consecutive "
                                      "top nodes, in place of the mesh's own links there; the "
                                      "rope's mass goes to those nodes). Rope tests are usually "
                                      "given as force (curve_units: force).", True),
        }),
        "wire_model": Section(
            "How the mesh links follow the wire's tensile test (tdem.wire_models). "
            "'double_twist' (YADE's WirePM type 0, Bertrand's approach, Thoeni et al. 2013): a "
            "twist keeps one wire section; its forces and stiffness are scaled by k_DT/k = "
            "2 (lambda_k k_h/k + 1 - lambda_k), k_h/k = (l0 d / A) / (48 cos(alpha) (41/9 (1 + nu) + "
            "17/4 tan^2(alpha))), alpha = atan(l0 / (3 pi d)), with l0 the twist length and d the "
            "wire diameter, and the strains after the curve's first point by lambda_eps; single "
            "wires keep the curve. 'distorted' (WirePM type 2, Thoeni et al. 2013): every mesh "
            "link is longer than the distance l0 between its nodes by dl = lambda_u r l0 (r "
            "triangular on [0, 1], mode 0.5, seeded); it carries force from zero on a soft ramp "
            "up to lambda_F times the first point's force (reached at dl + lambda_F eps_1 (l0 + "
            "dl)), then the curve shifted by dl, and unloads with the undistorted stiffness "
            "F_1 / (eps_1 (l0 + dl)); twists have two sections. 'two_sections': tdem's earlier "
            "model: twists of two sections at the wire's strains, `slack` a force-free gap, "
            "`initial_stiffness_factor`. The selvedge and the top rope are straight wires of "
            "their own curves in every model. Defaults: YADE's net tensile example "
            "(examples/WireMatPM/wiretensiltest.py; WireMat's own defaults are lambda_eps 0.47, "
            "lambda_k 0.73, nu 0.25).", {
                "type": Value("string", "The wire model.", default="double_twist",
                              choices=("double_twist", "distorted", "two_sections")),
                "lambda_eps": Value("number", "double_twist: factor on the strains after the "
                                    "first point.", unit="-", default=0.4, exclusive_minimum=0.0,
                                    maximum=1.0),
                "lambda_k": Value("number", "double_twist: weight of the helix stiffness k_h.",
                                  unit="-", default=0.66, minimum=0.0, maximum=1.0),
                "poisson": Value("number", "double_twist: Poisson ratio nu of the wire (in k_h).",
                                 unit="-", default=0.3, minimum=0.0, exclusive_maximum=0.5),
                "lambda_u": Value("number", "distorted: largest relative distortion dl / l0.",
                                  unit="-", default=0.2, minimum=0.0, maximum=1.0),
                "lambda_F": Value("number", "distorted: force at the end of the soft ramp, as a "
                                  "fraction of the first point's (1: no separate ramp point).",
                                  unit="-", default=1.0, exclusive_minimum=0.0, maximum=1.0),
                "seed": Value("integer", "distorted: random seed of the distortions.", default=0,
                              minimum=0),
            }),
        "slack": Section("wire_model two_sections only: stochastic initial slack of the wires, a "
                         "force-free gap: rest length l0 (1 + lambda r), r triangular on [0, 1] "
                         "with mode 0.5.", {
            "lambda": Value("number", "lambda_u, relative slack.", unit="-", default=0.0,
                            minimum=0.0, maximum=1.0),
            "seed": Value("integer", "Random seed of the slack.", default=0, minimum=0),
        }),
        "initial_stiffness_factor": Value("number", "wire_model two_sections only: factor on the "
                                          "wires' initial stiffness; 1 keeps the curve's.", unit="-",
                                          default=1.0, exclusive_minimum=0.0, maximum=1.0),
        "install": Section("Settling before the release.", {
            "kinetic_threshold": Value("number", "The mesh is installed when its kinetic energy "
                                       "falls below this.", unit="J", default=1e-3,
                                       exclusive_minimum=0.0),
            "max_time": Value("number", "Longest settling time.", unit="s", default=5.0,
                              exclusive_minimum=0.0),
            "cache": Value("boolean", "Save the settled mesh and reuse it for later runs of the "
                           "same slope and mesh ($TDEM_CACHE or ~/.cache/tdem).", default=True),
        }),
    },
    fill_default=False,
)


def _law_section(name: str) -> Section:
    """A contact law's keys, from its declaration in tdem.laws.params (and its dashpot)."""
    spec = LAW_SPECS[name]
    keys: dict[str, Node] = {}
    for key, prm in spec.params.items():
        required = prm.default is LAW_REQUIRED
        keys[key] = Value(prm.kind, prm.doc, unit=prm.unit, required=required,
                          default=MISSING if required or prm.default is None else prm.default,
                          minimum=prm.minimum, maximum=prm.maximum,
                          exclusive_minimum=prm.exclusive_minimum, exclusive_maximum=prm.exclusive_maximum)
    keys["damping"] = Section(
        spec.damping_doc,
        {
            "restitution": Value("number", spec.restitution_doc, unit="-", exclusive_minimum=0.0,
                                 maximum=1.0),
            "ratio": Value("number", spec.ratio_doc, unit="-", minimum=0.0, exclusive_maximum=1.0),
        },
        one_of=[("restitution", "ratio")],
        fill_default=False,
    )
    return Section(spec.doc, keys, one_of=list(spec.one_of), one_of_default=dict(spec.one_of_default))


_CONTACT = Tagged(
    "Contact law between two groups, selected by `law` (default `linear`); the laws, their "
    "formulas and sources are in the README (Contact laws).",
    {name: _law_section(name) for name in LAW_SPECS},
    tag="law",
    default="linear",
)

def _effect_section(name: str) -> Section:
    spec = BUILTIN_EFFECTS[name]
    keys = {}
    for p, prm in spec.params.items():
        keys[p] = Value("number", prm.doc, unit=prm.unit,
                        default=list(prm.default) if prm.size else prm.default,
                        shape=(prm.size,) if prm.size else None,
                        minimum=None if prm.size else prm.minimum,
                        maximum=None if prm.size else prm.maximum)
    return Section(spec.doc + " Off unless given.", keys, fill_default=False)


_PLUGIN = Section(
    "An effect of your own: a Python file registering an Effect subclass (see "
    "docs/tutorial-missing-physics.md). Its parameters are checked against the bounds the file "
    "declares when the scenario is run.",
    {
        "file": Value("string", "The plugin file, relative to the scenario file.", required=True),
        "name": Value("string", "Which registered effect of the file (needed when it registers several)."),
        "params": MapOf("Parameter values by name (numbers, in the units the plugin declares); "
                        "missing ones take the plugin's defaults.",
                        Value("number", "A parameter value, in the unit the plugin declares.",
                              unit="as declared"), name_doc="parameter"),
    },
)

_EFFECTS = Section(
    "Physics beyond the base model, each off unless listed here, with its parameters. Vector "
    "parameters are bounded per component: " + "; ".join(
        f"{n}.{p} in [{prm.minimum:g}, {prm.maximum:g}] {prm.unit}"
        for n, spec in BUILTIN_EFFECTS.items() for p, prm in spec.params.items() if prm.size) + ".",
    {**{name: _effect_section(name) for name in BUILTIN_EFFECTS},
     "plugins": ListOf("Effects from your own Python files.", _PLUGIN)},
)


SCENARIO = Section(
    "A tdem scenario file.",
    {
        "scenario": Value("string", "Name of the scenario (used in outputs).", required=True),
        "description": Value("string", "Free text."),
        "gravity": _vec3("Gravitational acceleration.", "m/s^2", default=[0.0, 0.0, -9.81]),
        "duration": Value("number", "Simulated time.", unit="s", required=True,
                          exclusive_minimum=0.0),
        "seed": Value("integer", "Seed of the random release draws (Monte Carlo releases, random "
                      "orientations); the same seed gives the same releases.", unit="-",
                      default=0, minimum=0),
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
        "drapery": _DRAPERY,
        "blocks": ListOf("The blocks.", _BLOCK),
        "effects": _EFFECTS,
        "gauges": ListOf("Gauges (planes or plan polylines) recording block crossings.",
                         _GAUGE),
        "stop": _STOP,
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
