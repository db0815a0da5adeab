"""Compiling a validated :class:`~dsl.scenario.Scenario` into a :class:`tdem.model.Model`."""

from __future__ import annotations

import contextlib
import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tdem.gauges import Gauge
from tdem.model import Model
from tdem.stopping import StopRule
from tdem.surface import closest_distance, surface_above, surface_below

from .builder import ModelBuilder
from .effects import effect_specs
from .errors import ScenarioError
from .geometry import clumps
from .geometry.fill import mesh_block
from .geometry.raster import load_raster
from .geometry.rotations import quat_from_euler_xyz_deg
from .geometry.slopes import GeometryError, facets_from_arrays, highwall, incline
from .geometry.terrain import highwall_parts, load_mesh_parts, roughen, select_facets
from .scenario import Scenario, declared_groups


@dataclass
class CompiledScenario:
    """What a run needs.

    name: scenario name; model: the compiled Model; duration: simulated time [s];
    timestep: fixed dt [s] or None (automatic); safety: fraction of the critical step for the
    automatic dt [-] (None when dt is fixed); output_every: sampling interval [s];
    effective: the fully resolved scenario (JSON-serialisable, for summary.json), with a
    'derived' section (block mass/volume/inertia, contact stiffness/damping ratio, facet count);
    source: the scenario file; block_names: names of the bodies, in Model order;
    bodies: per body {name, block, test (or None), index (Monte Carlo draw or None)};
    gauges: the gauges (tdem.gauges.Gauge); stop: the stop rule (tdem.stopping.StopRule).
    """

    name: str
    model: Model
    duration: float
    timestep: float | None
    safety: float | None
    output_every: float
    effective: dict
    source: str
    block_names: list[str] = field(default_factory=list)
    bodies: list[dict] = field(default_factory=list)
    gauges: list[Gauge] = field(default_factory=list)
    stop: StopRule = field(default_factory=StopRule)
    drapery: dict | None = None
    """The drapery, when there is one: node bodies, anchor bodies, wire indices, link kinds,
    rupture force per wire [N], total mass [kg], install settings."""
    effects: list[dict] = field(default_factory=list)
    """The ``effects:`` section as specs (dsl.effect_specs): {name, params, file, key}."""
    scenario: Scenario | None = field(default=None, repr=False, compare=False)
    """The Scenario it was compiled from (for errors located at its keys)."""

    def error(self, path: tuple, message: str) -> ScenarioError:
        """A ScenarioError at the scenario key ``path`` (file and line), or naming the file."""
        if self.scenario is not None:
            return self.scenario.error(path, message)
        return ScenarioError(message, file=self.source)


@contextlib.contextmanager
def _at(scenario: Scenario, path: tuple):
    """Turn a ValueError raised inside into a ScenarioError at ``path``."""
    try:
        yield
    except ScenarioError:
        raise
    except GeometryError as exc:
        raise scenario.error(path + exc.subpath, str(exc)) from None
    except (ValueError, OSError) as exc:
        raise scenario.error(path, str(exc)) from None


def compile(scenario: Scenario) -> CompiledScenario:  # noqa: A001 - the public verb
    """Build the Model of a loaded scenario."""
    t = scenario.tree
    b = ModelBuilder()
    b.set_gravity(t["gravity"])
    derived: dict[str, Any] = {"groups": {}, "contacts": {}, "blocks": {}}

    for name, g in t.get("groups", {}).items():
        with _at(scenario, ("groups", name)):
            b.add_group(name, g["local_damping"])
    for name in declared_groups(scenario):
        b.group_index(name)

    for key, c in t.get("contacts", {}).items():
        ga, gb = key.split("-")
        damping = c.get("damping", {})
        dashpot = {"restitution": damping.get("restitution"), "damping_ratio": damping.get("ratio")}
        with _at(scenario, ("contacts", key)):
            if c["law"] == "hertz_mindlin":
                b.set_hertz_mindlin(ga, gb, youngs_modulus=c["youngs_modulus"], poisson_ratio=c["poisson_ratio"],
                                    friction_deg=c["friction_deg"], impact_speed=c["impact_speed"], **dashpot)
            else:
                b.set_contact(ga, gb, kn=c["kn"], kt=c.get("kt"), kt_over_kn=c.get("kt_over_kn", 0.3),
                              friction_deg=c["friction_deg"],
                              friction_while_pulling=bool(c.get("friction_while_pulling", False)), **dashpot)
        law = b._laws[tuple(sorted((b.group_index(ga), b.group_index(gb))))]
        if law.name == "linear":
            derived["contacts"][key] = {
                "kn": law.normal_stiffness, "kt": law.tangential_stiffness,
                "friction_coefficient": law.friction_coefficient, "damping_ratio": law.damping_ratio}
        else:
            derived["contacts"][key] = {
                "law": law.name, "effective_modulus": law.effective_modulus,
                "effective_shear_modulus": law.effective_shear_modulus,
                "friction_coefficient": law.friction_coefficient, "damping_ratio": law.damping_ratio}

    vertices = np.zeros((0, 3))
    triangles = np.zeros((0, 3), np.int32)
    if "slope" in t:
        vertices, triangles, groups, parts = _slope(scenario)
        b.add_facets(vertices, triangles, group=list(groups))
        lo, hi = vertices.min(axis=0), vertices.max(axis=0)
        derived["slope"] = {"vertex_count": int(vertices.shape[0]),
                            "facet_count": int(triangles.shape[0]),
                            "bounds": [lo.tolist(), hi.tolist()],
                            "facets_per_group": {g: int(np.sum(groups == g))
                                                 for g in dict.fromkeys(groups.tolist())}}
        if parts is not None:
            derived["slope"]["parts"] = sorted(set(parts.tolist()))

    bodies: list[dict] = []
    releases: list[tuple[tuple, np.ndarray, float]] = []  # (key path, position, speed)
    for i, block in enumerate(t.get("blocks", [])):
        shape, report = _block_shape(scenario, i)
        density = None
        if "material" in block:
            density = t["materials"][block["material"]]["density"]
        first_body = len(b.body_info)
        for spec in _releases(scenario, i, shape, vertices, triangles):
            with _at(scenario, spec["path"]):
                body_shape = shape if spec["scale"] == 1.0 else _scaled(shape, spec["scale"])
                mass = block.get("mass")
                b.add_body(spec["name"], body_shape, density=density,
                           mass=None if mass is None else mass * spec["scale"] ** 3,
                           position=spec["position"], orientation_quat=spec["orientation"],
                           velocity=spec["velocity"], angular_velocity=spec["angular_velocity"],
                           group=block["group"], fixed=block["fixed"])
            if triangles.shape[0]:
                _check_clear_of_slope(scenario, spec, b.body_world_spheres(len(b.body_info) - 1),
                                      vertices, triangles)
            releases.append((spec["path"], np.asarray(spec["position"], float),
                             float(np.linalg.norm(spec["velocity"]))))
            bodies.append({"name": spec["name"], "block": block["name"], "test": spec.get("test"),
                           "index": spec.get("index"), "scale": spec["scale"]})
        info = b.body_info[first_body]
        entry = {
            "mass": info.mass, "volume": info.volume, "density": info.density,
            "principal_inertia": info.principal_inertia.tolist(),
            "sphere_count": int(shape.spheres.shape[0]),
            "bounding_radius": _bounding_radius(shape),
            "bodies": [bd["name"] for bd in bodies if bd["block"] == block["name"]],
        }
        if len(entry["bodies"]) > 1:
            masses = [bi.mass for bi in b.body_info[first_body:]]
            entry["mass_range"] = [float(min(masses)), float(max(masses))]
        if report is not None:
            rep = report.as_dict()
            rep["solid_mass"] = info.density * report.solid_volume
            rep["clump_mass"] = info.density * report.clump_volume
            entry["filled_mesh"] = rep
        derived["blocks"][block["name"]] = entry
    derived["bodies"] = {bd["name"]: {k: v for k, v in bd.items() if k != "name"} for bd in bodies}

    drapery = _drapery(scenario, b, vertices, triangles)
    if drapery is not None:
        derived["drapery"] = {"nodes": int(len(drapery["nodes"])), "wires": int(len(drapery["wires"])),
                              "anchors": int(len(drapery["anchors"])),
                              "mass": float(drapery["mass"]),
                              "panel_length": float(drapery["panel_length"])}

    gauges = _gauges(scenario, vertices, triangles, releases)
    stop = _stop_rule(scenario, vertices)

    model = b.finalize()
    if "drapery" in scenario.tree:
        model.wire_contact = scenario.tree["drapery"]["block_contact"] == "wires"
    for gi, name in enumerate(model.group_names):
        derived["groups"][name] = {"index": gi, "local_damping": float(model.group_local_damping[gi])}
    effective = copy.deepcopy(t)
    effective["derived"] = derived
    effective["source"] = {"file": scenario.file, "overrides": list(scenario.overrides)}
    step = t["timestep"]
    return CompiledScenario(
        name=t["scenario"], model=model, duration=float(t["duration"]),
        timestep=float(step["dt"]) if "dt" in step else None,
        safety=float(step["safety"]) if "safety" in step else None,
        output_every=float(t["output"]["every"]), effective=effective, source=scenario.file,
        block_names=[bd["name"] for bd in bodies], bodies=bodies, gauges=gauges, stop=stop,
        drapery=drapery, effects=effect_specs(scenario), scenario=scenario)


def drapery_spec(scenario: Scenario):
    """The scenario's drapery section as a dsl.drapery.DraperySpec (wire curves converted to the
    units the model takes: curve_units force_per_width becomes the force of one wire). Raises a
    ScenarioError when the scenario has no drapery or a wire curve is wrong."""
    from .drapery import DraperySpec, WireModel, WireSpec

    t = scenario.tree
    if "drapery" not in t:
        raise scenario.error(("drapery",), "the scenario has no drapery section (a mesh with "
                             "pattern, opening and wire)")
    d = t["drapery"]

    def wire(key, fallback=None):
        path = key if isinstance(key, tuple) else (key,)
        w = d
        for k in path:
            w = w.get(k) if isinstance(w, dict) else None
        if w is None:
            return fallback
        curve = w.get("curve", None)
        if curve is None:
            curve = fallback.curve if fallback is not None else None
            is_force = fallback.curve_is_force if fallback is not None else False
        else:
            is_force = w["curve_units"] in ("force", "force_per_width")
            c = np.asarray(curve, dtype=np.float64)
            steps = np.diff(np.concatenate([[0.0], c[:, 0]]))
            if np.any(steps <= 0):
                k = int(np.argmax(steps <= 0))
                raise scenario.error(("drapery",) + path + ("curve", k),
                                     f"the curve's strains must increase from above 0: row {k} has "
                                     f"strain {c[k, 0]:g} after {0.0 if k == 0 else c[k - 1, 0]:g}")
            if np.any(c[:, 1] <= 0):
                raise scenario.error(("drapery",) + path + ("curve",),
                                     "the curve's values must be positive")
            if w["curve_units"] == "force_per_width":
                # A panel test: each wire of a square mesh carries one opening of the panel's width.
                if key != "wire" or d["pattern"] != "square":
                    raise scenario.error(("drapery",) + path + ("curve_units",),
                                         "curve_units: force_per_width (a whole panel's tensile "
                                         "test) is for the wire of a square mesh only, whose "
                                         "wires each carry one opening of the panel's width")
                curve = c * np.array([1.0, float(d["opening"])])
        return WireSpec(float(w["diameter"]), np.asarray(curve, dtype=np.float64), is_force,
                        float(w["density"]))

    mesh_wire = wire("wire")
    m = d["wire_model"]
    if m["type"] != "two_sections":
        for key, off in ((("slack", "lambda"), 0.0), (("initial_stiffness_factor",), 1.0)):
            value = d[key[0]][key[1]] if len(key) == 2 else d[key[0]]
            if value != off:
                raise scenario.error(("drapery",) + key, f"{'.'.join(key)} belongs to wire_model "
                                     f"type two_sections (this scenario's is {m['type']}); the "
                                     f"distorted wire model's slack is wire_model.lambda_u")
    model = WireModel(type=m["type"], lambda_eps=float(m["lambda_eps"]), lambda_k=float(m["lambda_k"]),
                      poisson=float(m["poisson"]), lambda_u=float(m["lambda_u"]),
                      lambda_f=float(m["lambda_F"]), seed=int(m["seed"]))
    return DraperySpec(
        pattern=d["pattern"], opening=float(d["opening"]), wire=mesh_wire,
        width=float(d["cover"]["width"]), top_x=float(d["cover"]["top_x"]),
        down_to=d["cover"].get("down_to_z", "toe"), center_y=float(d["cover"]["center_y"]),
        mesh_height=d.get("mesh_height"), twist_length=d.get("twist_length"),
        selvedge=wire("selvedge", None if "selvedge" not in d else mesh_wire),
        offset=float(d["offset"]), lay=d["lay"], node_radius=float(d["node_radius"]),
        anchor_spacing=float(d["anchors"]["spacing"]), bolts=list(d["anchors"]["bolts"]),
        slack=float(d["slack"]["lambda"]), stiffness_factor=float(d["initial_stiffness_factor"]),
        seed=int(d["slack"]["seed"]), group=d["group"],
        top_rope=wire(("anchors", "top_rope")), wire_model=model)


def _drapery(scenario: Scenario, builder: ModelBuilder, vertices, triangles) -> dict | None:
    """Lay the scenario's drapery over the slope (see dsl.drapery); None without one."""
    from .drapery import DraperyError, build_drapery

    if "drapery" not in scenario.tree:
        return None
    d = scenario.tree["drapery"]
    spec = drapery_spec(scenario)
    blocks = [builder.body_world_spheres(i) for i in range(len(builder.body_info))]
    clear_of = np.concatenate(blocks) if blocks else None
    try:
        built = build_drapery(builder, spec, vertices, triangles, clear_of=clear_of)
    except DraperyError as exc:
        raise scenario.error(("drapery",) + tuple(exc.key), str(exc)) from None
    masses = [builder._bodies[int(n)]["mass"] for n in built.nodes]
    return {"nodes": built.nodes, "anchors": built.anchors, "wires": built.wires, "kind": built.kind,
            "rupture_force": built.rupture_force, "mass": float(np.sum(masses)),
            "panel_length": built.pattern.length, "install": dict(d["install"]),
            "wire_nodes_local": built.pattern.links}


def _slope(scenario: Scenario):
    """(vertices, triangles, group name per facet, part name per facet or None)."""
    slope = scenario.tree["slope"]
    vertices, triangles, parts = _slope_geometry(scenario)
    if "roughness" in slope:
        r = slope["roughness"]
        vertices = roughen(vertices, triangles, r["amplitude"], r["correlation_length"], r["seed"])
        try:
            vertices, triangles = facets_from_arrays(vertices, triangles)
        except GeometryError as exc:
            raise scenario.error(("slope", "roughness", "amplitude"), f"the roughened surface is "
                                 f"degenerate ({exc}); use a smaller amplitude") from None
    groups = np.array([slope["group"]] * triangles.shape[0], dtype=object)
    for k, region in enumerate(slope.get("regions", [])):
        path = ("slope", "regions", k)
        if "part" in region:
            known = sorted(set(parts.tolist())) if parts is not None else []
            if region["part"] not in known:
                raise scenario.error(path + ("part",), f"unknown part '{region['part']}'"
                                     f"{_did_you_mean(region['part'], known)}; parts of this "
                                     "slope: " + (", ".join(f"'{p}'" for p in known) or
                                                  "none (only generated highwalls and mesh files "
                                                  "have named parts)"))
        if "box" in region:
            lo, hi = np.asarray(region["box"][0]), np.asarray(region["box"][1])
            if np.any(lo > hi):
                raise scenario.error(path + ("box",), "box min corner must not exceed its max corner")
        if "elevation" in region and region["elevation"][0] > region["elevation"][1]:
            raise scenario.error(path + ("elevation",), "elevation range must be [zmin, zmax] "
                                 "with zmin <= zmax")
        sel = select_facets(vertices, triangles, parts, part=region.get("part"),
                            box=region.get("box"), elevation=region.get("elevation"))
        if not np.any(sel):
            raise scenario.error(path, f"region for group '{region['group']}' selects no facet "
                                 "of the slope")
        groups[sel] = region["group"]
    return vertices, triangles, groups, parts


def _did_you_mean(word, options) -> str:
    from .errors import did_you_mean

    return did_you_mean(word, options)


def _slope_geometry(scenario: Scenario):
    slope = scenario.tree["slope"]
    if "generate" in slope:
        gen = slope["generate"]
        path = ("slope", "generate")
        with _at(scenario, path):
            if gen["kind"] == "highwall":
                for k, bench in enumerate(gen.get("benches", [])):
                    if bench["at"] >= gen["height"]:
                        raise scenario.error(path + ("benches", k, "at"),
                                             f"bench at {bench['at']:g} m is not below the crest "
                                             f"(height {gen['height']:g} m)")
                v, t = highwall(gen["height"], gen["face_angle_deg"], gen["width"],
                                crest_length=gen["crest_length"], toe_length=gen["toe_length"],
                                benches=gen.get("benches", []), facet_size=gen["facet_size"])
                parts = highwall_parts(gen["height"], gen["face_angle_deg"], gen["crest_length"],
                                       gen["toe_length"], gen.get("benches", []), v, t)
                return v, t, parts
            v, t = incline(gen["angle_deg"], gen["length"], gen["width"],
                           facet_size=gen["facet_size"], origin=gen["origin"])
            return v, t, None
    tr = slope.get("transform", {})
    transform = dict(scale=tr.get("scale", 1.0), rotate_deg=tr.get("rotate_deg", (0.0, 0.0, 0.0)),
                     translate=tr.get("translate", (0.0, 0.0, 0.0)))
    if "mesh" in slope:
        file = _resolve(scenario, slope["mesh"])
        try:
            return load_mesh_parts(file, **transform)
        except FileNotFoundError:
            raise scenario.error(("slope", "mesh"), f"mesh file not found: {file}") from None
        except (GeometryError, ValueError, OSError) as exc:
            raise scenario.error(("slope", "mesh"), str(exc)) from None
    if "grid" in slope:
        grid = slope["grid"]
        file = _resolve(scenario, grid["file"])
        try:
            v, t = load_raster(file, coarsen=grid["coarsen"], fmt=grid["format"])
        except FileNotFoundError:
            raise scenario.error(("slope", "grid", "file"), f"raster file not found: {file}") from None
        except (GeometryError, ValueError, OSError) as exc:
            raise scenario.error(("slope", "grid", "file"), f"malformed raster: {exc}") from None
        from .geometry.slopes import transform_vertices

        return transform_vertices(v, **transform), t, None
    facets = slope["facets"]
    try:
        v, t = facets_from_arrays(facets["vertices"], facets["triangles"])
        return v, t, None
    except GeometryError as exc:
        raise scenario.error(("slope", "facets") + exc.subpath, str(exc)) from None


def _resolve(scenario: Scenario, name: str) -> Path:
    file = Path(name)
    return file if file.is_absolute() else scenario.base_dir / file


def _block_shape(scenario: Scenario, i: int):
    """(ClumpShape, FillReport or None) of block i."""
    shape = scenario.tree["blocks"][i]["shape"]
    path = ("blocks", i, "shape")
    kind = shape["kind"]
    if kind == "sphere":
        return clumps.sphere(shape["radius"]), None
    if kind == "clump":
        spheres = np.asarray(shape["spheres"], dtype=np.float64)
        for k, row in enumerate(spheres):
            if not row[3] > 0:
                raise scenario.error(path + ("spheres", k),
                                     f"sphere {k} has radius {row[3]:g} m: radii must be > 0 m")
        return clumps.clump(spheres), None
    if kind == "mesh":
        file = _resolve(scenario, shape["file"])
        try:
            return mesh_block(file, shape["spheres"], scale=shape["scale"],
                              mass_from=shape["mass_from"], fit=shape["fit"])
        except FileNotFoundError:
            raise scenario.error(path + ("file",), f"block mesh file not found: {file}") from None
        except (GeometryError, ValueError, OSError) as exc:
            raise scenario.error(path + ("file",), str(exc)) from None
    size = np.asarray(shape["size"], dtype=np.float64)
    for k in range(3):
        if not size[k] > 0:
            raise scenario.error(path + ("size", k), f"box edge {'xyz'[k]} is {size[k]:g} m: "
                                 "edges must be > 0 m")
    with _at(scenario, path + (("sphere_radius",) if "sphere_radius" in shape else ())):
        return clumps.box(size, shape.get("sphere_radius")), None


def _scaled(shape: clumps.ClumpShape, s: float) -> clumps.ClumpShape:
    """The shape scaled by s about its own origin: mass properties scale as s^3 (volume), s
    (centre) and s^5 (unit-density inertia)."""
    p = shape.mass_properties
    spheres = shape.spheres * s
    props = clumps.MassProperties(p.volume * s ** 3, p.centre * s, p.inertia * s ** 5)
    return clumps.ClumpShape(spheres, kind=shape.kind, _props=props)


def _bounding_radius(shape: clumps.ClumpShape) -> float:
    return float(np.max(np.linalg.norm(shape.spheres[:, :3] - shape.mass_properties.centre, axis=1)
                        + shape.spheres[:, 3]))


def random_quaternions(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n,4) uniformly distributed unit quaternions (w, x, y, z) (Shoemake's method)."""
    u1, u2, u3 = rng.random(n), rng.random(n), rng.random(n)
    a, b = np.sqrt(1.0 - u1), np.sqrt(u1)
    q = np.column_stack([b * np.cos(2 * np.pi * u3), a * np.sin(2 * np.pi * u2),
                         a * np.cos(2 * np.pi * u2), b * np.sin(2 * np.pi * u3)])
    return q * np.where(q[:, :1] < 0, -1.0, 1.0)


def _releases(scenario: Scenario, i: int, shape: clumps.ClumpShape, vertices, triangles):
    """The bodies of block i: dicts of name, position, orientation (quaternion), velocity,
    angular_velocity, scale and the key path to blame."""
    t = scenario.tree
    block = t["blocks"][i]
    rng = np.random.default_rng([int(t["seed"]), i])

    def one(rel: dict, path: tuple, name: str, **extra) -> dict:
        q = random_quaternions(rng, 1)[0] if rel.get("random_orientation") else \
            quat_from_euler_xyz_deg(rel.get("orientation_deg", [0.0, 0.0, 0.0]))
        return dict(name=name, path=path, position=rel["position"], orientation=q,
                    velocity=rel["velocity"], angular_velocity=rel["angular_velocity"], scale=1.0,
                    **extra)

    if "release" in block:
        return [one(block["release"], ("blocks", i, "release", "position"), block["name"])]
    if "tests" in block:
        return [one(test, ("blocks", i, "tests", k, "position"), f"{block['name']}.{test['name']}",
                    test=test["name"]) for k, test in enumerate(block["tests"])]
    mc = block["monte_carlo"]
    base = ("blocks", i, "monte_carlo")
    n = int(mc["count"])
    for key in ("velocity", "angular_velocity", "size_scale"):
        if key in mc and np.any(np.asarray(mc[key]["min"]) > np.asarray(mc[key]["max"])):
            raise scenario.error(base + (key, "min"), f"{key}.min exceeds {key}.max")
    where = "line" if "line" in mc else "area"
    a, c = np.asarray(mc[where][0], float), np.asarray(mc[where][1], float)
    if where == "line":
        pos = a + rng.random((n, 1)) * (c - a)
    else:
        if np.any(a > c):
            raise scenario.error(base + ("area",), "area min corner must not exceed its max corner")
        pos = a + rng.random((n, 3)) * (c - a)
    vel = [np.asarray(mc["velocity"][k], float) for k in ("min", "max")]
    spin = [np.asarray(mc["angular_velocity"][k], float) for k in ("min", "max")]
    velocity = vel[0] + rng.random((n, 3)) * (vel[1] - vel[0])
    angular = spin[0] + rng.random((n, 3)) * (spin[1] - spin[0])
    if mc["orientation"] == "random":
        quats = random_quaternions(rng, n)
    else:
        quats = np.tile(quat_from_euler_xyz_deg(mc["orientation_deg"]), (n, 1))
    lo, hi = mc["size_scale"]["min"], mc["size_scale"]["max"]
    scale = lo + rng.random(n) * (hi - lo)
    if "clearance" in mc:
        if triangles.shape[0] == 0:
            raise scenario.error(base + ("clearance",), "clearance needs a slope to stand on")
        top = np.column_stack([pos[:, :2], np.full(n, 1e12)])
        ground = surface_below(top, vertices, triangles)
        bad = np.nonzero(np.isnan(ground))[0]
        if bad.size:
            k = int(bad[0])
            raise scenario.error(base + (where,), f"release {k} drawn at (x, y) = "
                                 f"({pos[k, 0]:.3g}, {pos[k, 1]:.3g}) m is not above the slope")
        # start at the surface below plus the bounding radius, then rise until the bounding
        # sphere is clear of the whole surface (on a steep slope the nearest point is not below)
        need = _bounding_radius(shape) * scale + mc["clearance"]
        pos[:, 2] = ground + need
        for _ in range(20):
            deficit = need - closest_distance(pos, vertices, triangles)
            if np.all(deficit <= 1e-9):
                break
            pos[:, 2] += np.maximum(deficit, 0.0) * 1.5 + 1e-9
    width = len(str(n - 1))
    return [dict(name=f"{block['name']}.{k:0{width}d}", path=base + (where,), position=pos[k],
                 orientation=quats[k], velocity=velocity[k], angular_velocity=angular[k],
                 scale=float(scale[k]), index=k) for k in range(n)]


def _check_clear_of_slope(scenario: Scenario, spec: dict, spheres: np.ndarray, vertices,
                          triangles) -> None:
    """A release must be above the slope and clear of it."""
    centre = np.asarray(spec["position"], float)
    what = f"release of '{spec['name']}' at ({', '.join(f'{v:.3g}' for v in centre)}) m"
    above = surface_above(centre[None], vertices, triangles)[0]
    below = surface_below(centre[None], vertices, triangles)[0]
    if np.isfinite(above) and not np.isfinite(below):
        raise scenario.error(spec["path"], f"{what} is below the slope: the surface is "
                             f"{above - centre[2]:.3g} m above it (z = {above:.4g} m); release "
                             "blocks above the slope surface")
    gap = closest_distance(spheres[:, :3], vertices, triangles) - spheres[:, 3]
    if gap.min() < 0:
        raise scenario.error(spec["path"], f"{what} overlaps the slope by {-gap.min():.3g} m; "
                             "release blocks clear of the slope surface")


def _domain(vertices, releases) -> tuple[np.ndarray, np.ndarray]:
    """Box a block can reach: the slope's bounds, the release points and, upwards, the highest
    point a release can reach with its initial speed."""
    pts = [vertices] + [r[1][None] for r in releases]
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    for _, p, speed in releases:
        hi[2] = max(hi[2], p[2] + speed * speed / (2 * 9.81))
    return lo, hi


def _gauges(scenario: Scenario, vertices, triangles, releases) -> list[Gauge]:
    t = scenario.tree
    out = []
    for k, g in enumerate(t.get("gauges", [])):
        path = ("gauges", k)
        with _at(scenario, path):
            if "plane" in g:
                gauge = Gauge(g["name"], "plane", point=g["plane"]["point"],
                              normal=g["plane"]["normal"])
            else:
                gauge = Gauge(g["name"], "polyline", points=g["polyline"])
        if triangles.shape[0] and releases:
            lo, hi = _domain(vertices, releases)
            if "plane" in g:
                corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                                    for z in (lo[2], hi[2])])
                side = (corners - gauge.point) @ gauge.normal
                if np.all(side > 0) or np.all(side < 0):
                    raise scenario.error(path + ("plane",), f"gauge '{g['name']}' lies outside the "
                                         "region blocks can reach (the slope's bounds x "
                                         f"{lo[0]:.3g}..{hi[0]:.3g}, y {lo[1]:.3g}..{hi[1]:.3g}, z "
                                         f"{lo[2]:.3g}..{hi[2]:.3g} m and the releases): no block "
                                         "can cross it")
            elif not any(_segment_meets_box(a, b, lo[:2], hi[:2])
                         for a, b in zip(gauge.points[:-1], gauge.points[1:])):
                raise scenario.error(path + ("polyline",), f"gauge '{g['name']}' lies outside the "
                                     f"slope in plan (x {lo[0]:.3g}..{hi[0]:.3g}, y "
                                     f"{lo[1]:.3g}..{hi[1]:.3g} m): no block can cross it")
        out.append(gauge)
    return out


def _segment_meets_box(a, b, lo, hi) -> bool:
    """Liang-Barsky: does the 2-D segment a-b meet the box [lo, hi]?"""
    t0, t1 = 0.0, 1.0
    d = b - a
    for k in range(2):
        if abs(d[k]) < 1e-300:
            if a[k] < lo[k] or a[k] > hi[k]:
                return False
            continue
        ta, tb = (lo[k] - a[k]) / d[k], (hi[k] - a[k]) / d[k]
        t0, t1 = max(t0, min(ta, tb)), min(t1, max(ta, tb))
        if t0 > t1:
            return False
    return True


def _stop_rule(scenario: Scenario, vertices) -> StopRule:
    stop = scenario.tree["stop"]
    lo = hi = None
    if vertices.shape[0]:
        m = stop["domain_margin"]
        lo = vertices.min(axis=0) - m
        hi = vertices.max(axis=0) + m
        hi[2] = np.inf  # blocks may fly above the slope
    return StopRule(when=tuple(dict.fromkeys(stop["when"])), rest_speed=stop["rest_speed"],
                    rest_angular_speed=stop["rest_angular_speed"], rest_time=stop["rest_time"],
                    gauge=stop.get("gauge"), domain_lo=lo, domain_hi=hi)
