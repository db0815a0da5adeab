"""Rockfall scenarios without a World: rasters, mesh slopes and parts, roughness, regions,
mesh-filled blocks, named tests and Monte Carlo releases, gauges and stop rules (numpy only), bad
input with file, line and key."""

from pathlib import Path

import numpy as np
import pytest

import dsl
from dsl import ScenarioError
from dsl.geometry.raster import load_raster, read_raster, triangulate_grid
from dsl.schema import SCENARIO, iter_key_paths
from tdem.app.cli import main
from tdem.surface import closest_distance, elevations_at

ROOT = Path(__file__).resolve().parents[1]
SCEN = ROOT / "scenarios"
DATA = SCEN / "rockfall" / "data"

BASE = """\
scenario: t
duration: 1.0
materials:
  rock: {density: 2650}
contacts:
  block-slope: {kn: 1.0e7, friction_deg: 30}
slope:
  generate: {kind: highwall, height: 10, face_angle_deg: 70, width: 10, facet_size: 1.0}
blocks:
  - name: b
    shape: {kind: sphere, radius: 0.2}
    material: rock
    release: {position: [0.5, 0, 10.5]}
"""
# lines: slope generate = 8, blocks = 9, release = 13


def compiled(text, **kw):
    return dsl.compile(dsl.loads(text, file="case.yaml", base_dir=ROOT, **kw))


def error_of(text, **kw):
    with pytest.raises(ScenarioError) as info:
        compiled(text, **kw)
    return info.value


# --- shipped scenarios ------------------------------------------------------------------------

SHIPPED = sorted(str(p.relative_to(ROOT)) for p in SCEN.rglob("*.yaml"))


@pytest.mark.parametrize("path", SHIPPED)
def test_tdem_validate_every_shipped_scenario(path, capsys):
    assert main(["validate", str(ROOT / path)]) == 0, capsys.readouterr().err
    assert "ok" in capsys.readouterr().out


def test_shipped_examples_cover_every_slope_and_block_source():
    slopes, blocks = set(), set()
    for path in SHIPPED:
        t = dsl.load(ROOT / path).tree
        if "slope" in t:
            s = t["slope"]
            slopes.add(s["generate"]["kind"] if "generate" in s else
                       next(k for k in ("mesh", "grid", "facets") if k in s))
            if "grid" in s:
                slopes.add("grid:" + Path(s["grid"]["file"]).suffix)
            if "roughness" in s:
                slopes.add("rough:" + next(k for k in ("generate", "mesh", "grid") if k in s))
        for b in t["blocks"]:
            blocks.add(b["shape"]["kind"])
            blocks.add(next(k for k in ("release", "tests", "monte_carlo") if k in b))
    assert {"highwall", "incline", "mesh", "grid", "facets", "grid:.asc", "grid:.xyz",
            "rough:grid", "rough:generate"} <= slopes
    assert {"sphere", "clump", "box", "mesh", "release", "tests", "monte_carlo"} <= blocks


def test_new_keys_are_documented_in_schema_and_reference():
    paths = iter_key_paths(SCENARIO)
    text = dsl.reference_markdown()
    schema = str(dsl.json_schema())
    for key in ("slope.grid.file", "slope.grid.coarsen", "slope.roughness.amplitude",
                "slope.regions[].part", "slope.regions[].box", "slope.regions[].elevation",
                "blocks[].shape.spheres", "blocks[].shape.fit", "blocks[].shape.mass_from",
                "blocks[].tests[].name", "blocks[].monte_carlo.count", "blocks[].monte_carlo.line",
                "blocks[].monte_carlo.size_scale.max", "blocks[].release.random_orientation",
                "gauges[].plane.normal", "gauges[].polyline", "stop.when", "stop.rest_speed",
                "seed", "slope.generate.benches[].face_angle_deg"):
        assert key in paths, key
        assert f"`{key}`" in text, key
        assert f"'{key.split('.')[-1].removesuffix('[]')}'" in schema, key


# --- rasters ----------------------------------------------------------------------------------

def test_raster_triangulation_reproduces_the_elevations_at_its_nodes():
    x, y, z = read_raster(DATA / "gully.asc")
    assert z.shape == (25, 41) and x[0] == 0.0 and y[0] == -12.0 and x[1] - x[0] == 1.0
    v, t = load_raster(DATA / "gully.asc")
    X, Y = np.meshgrid(x, y)
    nodes = np.column_stack([X.ravel(), Y.ravel()])
    zs = elevations_at(nodes, v, t)
    # every triangle over a node gives that node's elevation (up to rounding)
    err = np.nanmax(np.abs(zs - z.ravel()[:, None]))
    assert np.all(np.isfinite(zs).any(axis=1)) and err < 1e-9
    # coarsened by 4: the kept nodes (every 4th, plus the last row and column) are reproduced
    v4, t4 = load_raster(DATA / "gully.asc", coarsen=4)
    keep_x, keep_y = [0, 4, 8, 12, 16, 20, 24, 28, 32, 36, 40], [0, 4, 8, 12, 16, 20, 24]
    assert v4.shape[0] == len(keep_x) * len(keep_y) and t4.shape[0] < t.shape[0] / 10
    Xk, Yk = np.meshgrid(x[keep_x], y[keep_y])
    zk = elevations_at(np.column_stack([Xk.ravel(), Yk.ravel()]), v4, t4)
    assert np.nanmax(np.abs(zk - z[np.ix_(keep_y, keep_x)].ravel()[:, None])) < 1e-9
    # normals up
    n = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    assert np.all(n[:, 2] > 0)


def test_xyz_grid_in_any_order_and_asc_corner_and_nodata(tmp_path):
    x, y, z = read_raster(DATA / "bench.xyz")
    assert z.shape == (13, 33) and np.all(np.isfinite(z))
    assert z[0, 0] == pytest.approx(8.0) and z[0, -1] == pytest.approx(0.0)
    (tmp_path / "c.asc").write_text("ncols 3\nnrows 2\nxllcorner 10\nyllcorner 20\ncellsize 2\n"
                                    "NODATA_value -9999\n1 2 -9999\n4 5 6\n")
    x, y, z = read_raster(tmp_path / "c.asc")
    assert x.tolist() == [11, 13, 15] and y.tolist() == [21, 23]
    assert z[1].tolist()[:2] == [1, 2] and np.isnan(z[1, 2]) and z[0].tolist() == [4, 5, 6]
    v, t = triangulate_grid(x, y, z)
    assert t.shape[0] == 2  # both triangles of the cell with the NODATA corner are left out
    assert np.all(np.isfinite(v))


MALFORMED = {
    "short row": ("ncols 3\nnrows 2\nxllcenter 0\nyllcenter 0\ncellsize 1\n1 2 3\n4 5\n",
                  "line 7: expected ncols = 3 values, got 2"),
    "not a number": ("ncols 2\nnrows 2\nxllcenter 0\nyllcenter 0\ncellsize 1\n1 x\n4 5\n",
                     "line 6: 'x' is not a number"),
    "missing header": ("ncols 2\nxllcenter 0\nyllcenter 0\ncellsize 1\n1 2\n4 5\n",
                       "missing header 'nrows'"),
    "missing rows": ("ncols 2\nnrows 3\nxllcenter 0\nyllcenter 0\ncellsize 1\n1 2\n4 5\n",
                     "expected nrows = 3 rows of data, got 2"),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_raster_exits_2_naming_file_line_and_key(tmp_path, capsys, case):
    content, words = MALFORMED[case]
    (tmp_path / "dem.asc").write_text(content)
    scen = tmp_path / "s.yaml"
    scen.write_text("scenario: r\nduration: 1\nslope:\n  grid: {file: dem.asc}\n")
    assert main(["validate", str(scen)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert f"{scen}, line 4, key 'slope.grid.file'" in err and "malformed raster" in err
    assert words in err


def test_incomplete_xyz_grid_is_an_error(tmp_path):
    (tmp_path / "g.xyz").write_text("0 0 1\n1 0 1\n0 1 1\n1 1 1\n2 0 1\n")
    e = error_of(f"scenario: r\nduration: 1\nslope:\n  grid: {{file: {tmp_path / 'g.xyz'}}}\n")
    assert e.key == "slope.grid.file" and "complete regular grid" in e.message


# --- mesh slopes, parts, regions, roughness ----------------------------------------------------

def test_mesh_slope_keeps_obj_objects_as_parts_and_regions_select_them():
    c = compiled(BASE.replace("  generate: {kind: highwall, height: 10, face_angle_deg: 70, width: "
                              "10, facet_size: 1.0}",
                              "  mesh: scenarios/rockfall/data/highwall_24m.obj\n  regions:\n"
                              "    - {group: toe, part: toe}\n    - {group: ledge, box: [[-1, -20, 11.9], "
                              "[30, 20, 12.1]]}").replace("10.5]", "24.5]"))
    d = c.effective["derived"]["slope"]
    assert d["parts"] == ["bench", "crest", "face", "toe"]
    assert d["facets_per_group"] == {"slope": 340, "toe": 160, "ledge": 40}
    m = c.model
    toe = m.group_names.index("toe")
    cen = m.vertices[m.facets[m.facet_group == toe]].mean(axis=1)
    assert np.allclose(cen[:, 2], 0.0) and cen[:, 0].min() > 10.0


def test_region_by_elevation_and_unknown_part():
    c = compiled(BASE.replace("facet_size: 1.0}", "facet_size: 1.0}\n  regions: [{group: low, "
                              "elevation: [-1, 0.01]}]"))
    m = c.model
    low = m.facet_group == m.group_names.index("low")
    assert low.sum() == 15 * 10 * 2  # 15 m of toe ground, 1 m facets, 10 m wide
    e = error_of(BASE.replace("facet_size: 1.0}", "facet_size: 1.0}\n  regions: [{group: low, "
                              "part: tow}]"))
    assert (e.line, e.key) == (9, "slope.regions[0].part") and "did you mean 'toe'" in e.message


def test_multi_face_highwall_and_seeded_roughness():
    text = BASE.replace("facet_size: 1.0}", "facet_size: 1.0, benches: [{at: 5, width: 2, "
                        "face_angle_deg: 45}]}")
    plain = compiled(text).model.vertices
    assert plain[:, 0].max() == pytest.approx(5 * np.tan(np.radians(20)) + 2 + 5 + 15)
    rough = text.replace("facet_size: 1.0, benches", "facet_size: 0.5, benches").replace(
        "blocks:", "  roughness: {amplitude: 0.05, correlation_length: 2.0, seed: 1}\nblocks:")
    smooth = compiled(rough.replace("  roughness: {amplitude: 0.05, correlation_length: 2.0, "
                                    "seed: 1}\n", "")).model.vertices
    a = compiled(rough).model.vertices
    b = compiled(rough).model.vertices
    c = compiled(rough.replace("seed: 1}", "seed: 2}")).model.vertices
    d = np.linalg.norm(a - smooth, axis=1)
    assert np.array_equal(a, b) and not np.allclose(a, c)
    assert 0.6 * 0.05 < np.sqrt(np.mean(d ** 2)) < 1.4 * 0.05


# --- blocks from meshes -----------------------------------------------------------------------

MESH_BLOCK = BASE.replace("shape: {kind: sphere, radius: 0.2}",
                          "shape: {kind: mesh, file: scenarios/rockfall/data/rock.obj, spheres: 30}")


def test_filled_mesh_block_is_close_to_the_solid():
    """Rock mesh (0.109 m^3) filled with 30 spheres, radii fitted to the volume: clump volume
    within 1 % and each principal inertia within 6 % of the solid's; the body carries the solid's
    own mass and inertia (mass_from: solid)."""
    c = compiled(MESH_BLOCK)
    rep = c.effective["derived"]["blocks"]["b"]["filled_mesh"]
    assert rep["sphere_count"] == 30
    assert abs(rep["volume_error"]) < 0.01
    assert max(abs(e) for e in rep["inertia_errors"]) < 0.06
    assert rep["clump_centre_offset"] < 0.01
    m = c.model
    assert m.body_mass[0] == pytest.approx(2650 * rep["solid_volume"], rel=1e-12)
    assert np.allclose(np.sort(m.body_principal_inertia[0]),
                       2650 * np.array(rep["solid_principal_inertia"]), rtol=1e-9)
    # inscribed spheres stay inside the solid: the volume falls short (14 % at 30 spheres)
    ins = compiled(MESH_BLOCK.replace("spheres: 30}", "spheres: 30, fit: inscribed, "
                                      "mass_from: spheres}"))
    rep2 = ins.effective["derived"]["blocks"]["b"]["filled_mesh"]
    assert -0.2 < rep2["volume_error"] < -0.05
    assert ins.model.body_mass[0] == pytest.approx(2650 * rep2["clump_volume"], rel=1e-12)
    # the inscribed spheres lie inside the solid
    from dsl.geometry.fill import fill_spheres, load_solid
    from tdem.surface import winding_number

    solid = load_solid(DATA / "rock.obj")
    sp = fill_spheres(solid.vertices, solid.faces, 30)
    assert np.all(winding_number(sp[:, :3], solid.vertices, solid.faces) > 0.5)
    assert np.all(closest_distance(sp[:, :3], solid.vertices, solid.faces) >= sp[:, 3] - 1e-12)


def test_non_watertight_block_mesh_exits_2(tmp_path, capsys):
    import trimesh

    mesh = trimesh.load(DATA / "rock.obj", force="mesh")
    mesh.update_faces(np.arange(len(mesh.faces)) != 0)  # punch a hole
    mesh.export(tmp_path / "open.obj")
    scen = tmp_path / "s.yaml"
    scen.write_text(MESH_BLOCK.replace("scenarios/rockfall/data/rock.obj", str(tmp_path / "open.obj")))
    assert main(["validate", str(scen)]) == 2
    err = capsys.readouterr().err
    assert "line 11" in err and "'blocks[0].shape.file'" in err and "not watertight" in err


# --- releases ---------------------------------------------------------------------------------

MC = BASE.replace("    release: {position: [0.5, 0, 10.5]}", """\
    monte_carlo:
      count: 8
      line: [[0.5, -4, 10.5], [1.0, 4, 10.5]]
      velocity: {min: [0.5, -0.1, 0], max: [1.5, 0.1, 0]}
      angular_velocity: {min: [0, -2, 0], max: [0, 2, 0]}
      size_scale: {min: 0.5, max: 1.0}""")


def test_monte_carlo_releases_are_reproducible_by_seed_and_differ_across_seeds():
    a, b = compiled(MC), compiled(MC)
    c = compiled(MC, overrides=["seed=7"])
    assert a.block_names == [f"b.{k}" for k in range(8)]
    for key in ("body_position", "body_orientation", "body_velocity", "body_angular_velocity",
                "body_mass"):
        assert np.array_equal(getattr(a.model, key), getattr(b.model, key)), key
        assert not np.allclose(getattr(a.model, key), getattr(c.model, key)), key
    p = a.model.body_position
    # on the segment, spread over it
    s = (p[:, 1] + 4) / 8
    assert np.allclose(p[:, 0], 0.5 + 0.5 * s) and np.allclose(p[:, 2], 10.5)
    assert np.ptp(s) > 0.5
    v = a.model.body_velocity
    assert np.all((v[:, 0] >= 0.5) & (v[:, 0] <= 1.5) & (np.abs(v[:, 1]) <= 0.1) & (v[:, 2] == 0))
    full = 2650 * 4 / 3 * np.pi * 0.2 ** 3
    scale = np.cbrt(a.model.body_mass / full)
    assert np.all((scale >= 0.5) & (scale <= 1.0)) and np.ptp(scale) > 0.1
    assert np.allclose(a.model.sphere_radius, 0.2 * scale)
    q = a.model.body_orientation
    assert np.allclose(np.linalg.norm(q, axis=1), 1) and np.ptp(q[:, 0]) > 0.1
    # no block-block law: they never interact
    assert all(a.model.group_names[i] != "block" or a.model.group_names[j] != "block"
               for i, j in a.model.contact_laws)
    assert [bd["index"] for bd in a.bodies] == list(range(8))


def test_monte_carlo_clearance_places_blocks_above_the_surface():
    c = compiled(MC.replace("line: [[0.5, -4, 10.5], [1.0, 4, 10.5]]",
                            "area: [[-3, -4, 0], [6, 4, 0]]\n      clearance: 0.05"))
    m = c.model
    gap = closest_distance(m.body_position, m.vertices, m.facets) - m.sphere_radius
    assert np.all(gap > 0.05 - 1e-6) and np.all(gap < 0.5)
    assert np.ptp(m.body_position[:, 2]) > 2.0  # some over the crest, some over the face


def test_named_tests_become_bodies_of_one_world():
    c = compiled(BASE.replace("    release: {position: [0.5, 0, 10.5]}", """\
    tests:
      - {name: T1, position: [0.5, -2, 10.5]}
      - {name: T2, position: [0.5, 2, 10.5], velocity: [2, 0, 0], random_orientation: true}"""))
    assert c.block_names == ["b.T1", "b.T2"]
    assert c.model.body_velocity[1].tolist() == [2, 0, 0]
    assert [bd["test"] for bd in c.bodies] == ["T1", "T2"]
    e = error_of(BASE.replace("    release: {position: [0.5, 0, 10.5]}", """\
    tests:
      - {name: T1, position: [0.5, -2, 10.5]}
      - {name: T1, position: [0.5, 2, 10.5]}"""))
    assert (e.line, e.key) == (15, "blocks[0].tests[1].name") and "duplicate" in e.message


def test_release_point_below_the_slope_exits_2(tmp_path, capsys):
    scen = tmp_path / "s.yaml"
    scen.write_text(BASE.replace("position: [0.5, 0, 10.5]", "position: [1.0, 0, 2.0]"))
    assert main(["validate", str(scen)]) == 2
    err = capsys.readouterr().err
    assert "line 13" in err and "'blocks[0].release.position'" in err and "below the slope" in err
    e = error_of(BASE.replace("position: [0.5, 0, 10.5]", "position: [-2, 0, 10.1]"))
    assert e.key == "blocks[0].release.position" and "overlaps the slope by 0.1 m" in e.message


# --- gauges and stop rules --------------------------------------------------------------------

def test_gauge_that_no_block_can_cross_exits_2(tmp_path, capsys):
    scen = tmp_path / "s.yaml"
    scen.write_text(BASE + "gauges:\n  - {name: far, plane: {point: [100, 0, 0], normal: [1, 0, 0]}}\n")
    assert main(["validate", str(scen)]) == 2
    err = capsys.readouterr().err
    assert "line 15" in err and "'gauges[0].plane'" in err and "no block can cross it" in err
    e = error_of(BASE + "gauges:\n  - {name: high, plane: {point: [0, 0, 50], normal: [0, 0, 1]}}\n")
    assert "no block can cross it" in e.message
    e = error_of(BASE + "gauges:\n  - {name: side, polyline: [[0, 30], [10, 30]]}\n")
    assert e.key == "gauges[0].polyline" and "no block can cross it" in e.message
    ok = compiled(BASE + "gauges:\n  - {name: toe, polyline: [[5, -5], [5, 5]]}\n")
    assert ok.gauges[0].kind == "polyline"


def test_stop_rule_checks():
    c = compiled(BASE + "gauges:\n  - {name: toe, polyline: [[5, -5], [5, 5]]}\n"
                 "stop: {when: [past_gauge, at_rest], gauge: toe, rest_time: 0.5}\n")
    assert c.stop.when == ("past_gauge", "at_rest") and c.stop.rest_time == 0.5
    assert c.stop.domain_lo is not None
    e = error_of(BASE + "stop: {when: [past_gauge], gauge: tow}\n")
    assert e.key == "stop.gauge" and "unknown gauge" in e.message
    e = error_of(BASE + "stop: {when: [at_rset]}\n")
    assert e.key == "stop.when[0]" and "did you mean 'at_rest'" in e.message


@pytest.mark.parametrize("text,key,hint", [
    (MC.replace("count: 8", "cuont: 8"), "blocks[0].monte_carlo.cuont", "did you mean 'count'"),
    (BASE + "gauges:\n  - {name: g, polylin: [[0, 0], [1, 1]]}\n", "gauges[0].polylin",
     "did you mean 'polyline'"),
    (BASE.replace("facet_size: 1.0}", "facet_size: 1.0}\n  roughnes: {amplitude: 0.1}"),
     "slope.roughnes", "did you mean 'roughness'"),
    (BASE.replace("release: {position", "relaese: {position"), "blocks[0].relaese",
     "did you mean 'release'"),
])
def test_misspelt_new_keys_get_did_you_mean(text, key, hint):
    e = error_of(text)
    assert e.key == key and hint in e.message and e.file == "case.yaml" and e.line
