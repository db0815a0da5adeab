"""Compiling a validated :class:`~dsl.scenario.Scenario` into a :class:`tdem.model.Model`."""

from __future__ import annotations

import contextlib
import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tdem.model import Model

from .builder import ModelBuilder
from .errors import ScenarioError
from .geometry import clumps
from .geometry.slopes import (GeometryError, facets_from_arrays, highwall, incline,
                              load_mesh_file)
from .scenario import Scenario, declared_groups


@dataclass
class CompiledScenario:
    """What a run needs.

    name: scenario name; model: the compiled Model; duration: simulated time [s];
    timestep: fixed dt [s] or None (automatic); safety: fraction of the critical step for the
    automatic dt [-] (None when dt is fixed); output_every: sampling interval [s];
    effective: the fully resolved scenario (JSON-serialisable, for summary.json), with a
    'derived' section (block mass/volume/inertia, contact stiffness/damping ratio, facet count);
    source: the scenario file; block_names: names of the bodies, in Model order.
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
        with _at(scenario, ("contacts", key)):
            b.set_contact(ga, gb, kn=c["kn"], kt=c.get("kt"), kt_over_kn=c.get("kt_over_kn", 0.3),
                          friction_deg=c["friction_deg"], restitution=damping.get("restitution"),
                          damping_ratio=damping.get("ratio"))
        law = b._laws[tuple(sorted((b.group_index(ga), b.group_index(gb))))]
        derived["contacts"][key] = {
            "kn": law.normal_stiffness, "kt": law.tangential_stiffness,
            "friction_coefficient": law.friction_coefficient, "damping_ratio": law.damping_ratio}

    if "slope" in t:
        vertices, triangles = _slope_geometry(scenario)
        b.add_facets(vertices, triangles, group=t["slope"]["group"])
        lo, hi = vertices.min(axis=0), vertices.max(axis=0)
        derived["slope"] = {"vertex_count": int(vertices.shape[0]),
                            "facet_count": int(triangles.shape[0]),
                            "bounds": [lo.tolist(), hi.tolist()]}

    for i, block in enumerate(t.get("blocks", [])):
        shape = _block_shape(scenario, i)
        rel = block["release"]
        density = None
        if "material" in block:
            density = t["materials"][block["material"]]["density"]
        with _at(scenario, ("blocks", i)):
            b.add_body(block["name"], shape, density=density, mass=block.get("mass"),
                       position=rel["position"], orientation_deg=rel["orientation_deg"],
                       velocity=rel["velocity"], angular_velocity=rel["angular_velocity"],
                       group=block["group"], fixed=block["fixed"])
        info = b.body_info[-1]
        derived["blocks"][block["name"]] = {
            "mass": info.mass, "volume": info.volume, "density": info.density,
            "principal_inertia": info.principal_inertia.tolist(),
            "sphere_count": int(shape.spheres.shape[0]),
            "bounding_radius": float(np.max(np.linalg.norm(
                shape.spheres[:, :3] - shape.mass_properties.centre, axis=1) + shape.spheres[:, 3])),
        }

    model = b.finalize()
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
        block_names=list(model.body_names))


def _slope_geometry(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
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
                return highwall(gen["height"], gen["face_angle_deg"], gen["width"],
                                crest_length=gen["crest_length"], toe_length=gen["toe_length"],
                                benches=gen.get("benches", []), facet_size=gen["facet_size"])
            return incline(gen["angle_deg"], gen["length"], gen["width"],
                           facet_size=gen["facet_size"], origin=gen["origin"])
    if "mesh" in slope:
        file = Path(slope["mesh"])
        if not file.is_absolute():
            file = scenario.base_dir / file
        tr = slope.get("transform", {})
        try:
            return load_mesh_file(file, scale=tr.get("scale", 1.0),
                                  rotate_deg=tr.get("rotate_deg", (0.0, 0.0, 0.0)),
                                  translate=tr.get("translate", (0.0, 0.0, 0.0)))
        except FileNotFoundError:
            raise scenario.error(("slope", "mesh"), f"mesh file not found: {file}") from None
        except (GeometryError, ValueError, OSError) as exc:
            raise scenario.error(("slope", "mesh"), str(exc)) from None
    facets = slope["facets"]
    try:
        return facets_from_arrays(facets["vertices"], facets["triangles"])
    except GeometryError as exc:
        raise scenario.error(("slope", "facets") + exc.subpath, str(exc)) from None


def _block_shape(scenario: Scenario, i: int) -> clumps.ClumpShape:
    shape = scenario.tree["blocks"][i]["shape"]
    path = ("blocks", i, "shape")
    kind = shape["kind"]
    if kind == "sphere":
        return clumps.sphere(shape["radius"])
    if kind == "clump":
        spheres = np.asarray(shape["spheres"], dtype=np.float64)
        for k, row in enumerate(spheres):
            if not row[3] > 0:
                raise scenario.error(path + ("spheres", k),
                                     f"sphere {k} has radius {row[3]:g} m: radii must be > 0 m")
        return clumps.clump(spheres)
    size = np.asarray(shape["size"], dtype=np.float64)
    for k in range(3):
        if not size[k] > 0:
            raise scenario.error(path + ("size", k), f"box edge {'xyz'[k]} is {size[k]:g} m: "
                                 "edges must be > 0 m")
    with _at(scenario, path + (("sphere_radius",) if "sphere_radius" in shape else ())):
        return clumps.box(size, shape.get("sphere_radius"))
