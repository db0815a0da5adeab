"""viz.recording writes a readable .rrd whose poses and scalars match what was logged."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pytest

from tdem.model import ContactLaw, Model
from viz.recording import Recording

rr_chunk = pytest.importorskip("rerun.chunk")


def tiny_model() -> Model:
    """Two bodies (a single sphere and a two-sphere clump) above two facets (one square), each facet
    in its own slope region ("slope" and "toe")."""
    r = np.array([0.1, 0.2, 0.15])
    return Model(
        group_names=["block", "slope", "toe"],
        group_local_damping=[0.0, 0.0, 0.0],
        contact_laws={(0, 1): ContactLaw(1e6, 3e5, 0.5, 0.1), (0, 2): ContactLaw(1e6, 3e5, 0.7, 0.1)},
        body_names=["ball", "rock 1"],  # a space: entity path escaping is exercised
        body_mass=[10.0, 40.0],
        body_principal_inertia=[[0.04, 0.04, 0.04], [0.5, 0.8, 0.9]],
        body_position=[[0.0, 0.0, 1.0], [1.0, 0.0, 2.0]],
        body_orientation=[[1, 0, 0, 0], [1, 0, 0, 0]],
        body_velocity=np.zeros((2, 3)),
        body_angular_velocity=np.zeros((2, 3)),
        body_group=[0, 0],
        body_fixed=[0, 0],
        body_sphere_start=[0, 1],
        body_sphere_count=[1, 2],
        sphere_body=[0, 1, 1],
        sphere_offset=[[0, 0, 0], [-0.1, 0, 0], [0.12, 0, 0]],
        sphere_radius=r,
        vertices=[[-2, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0]],
        facets=[[0, 1, 2], [0, 2, 3]],
        facet_group=[1, 2],
    )


def _samples(n: int):
    rng = np.random.default_rng(7)
    for k in range(n):
        t = 0.01 * k
        pos = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 2.0]]) + rng.normal(size=(2, 3))
        q = rng.normal(size=(2, 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        vel = rng.normal(size=(2, 3))
        omega = rng.normal(size=(2, 3))
        energy = {"kinetic": float(k), "potential": -float(k), "total": 0.5 + 0.25 * k}
        yield t, 10 * k, pos, q, vel, omega, energy


def _read(path):
    """{entity: [chunk record batches]} of the first recording store, plus the blueprint stores."""
    reader = rr_chunk.RrdReader(path)
    out: dict[str, list[pa.RecordBatch]] = {}
    for chunk in reader.stream():
        out.setdefault(chunk.entity_path, []).append((chunk.is_static, chunk.to_record_batch()))
    return out, reader


def _column(batches, name):
    """Concatenate one column over chunks, by step (the sequence timeline)."""
    rows = {}
    for _, b in batches:
        if name not in b.schema.names:
            continue
        steps = b.column("step").to_pylist()
        sim_ns = b.column("sim_time").cast(pa.int64()).to_pylist()
        vals = b.column(name).to_pylist()
        for s, ns, v in zip(steps, sim_ns, vals):
            rows[s] = (ns, v)
    return rows


def test_recording_roundtrip(tmp_path):
    model = tiny_model()
    path = tmp_path / "sub" / "recording.rrd"
    samples = list(_samples(7))
    rec = Recording(path, model, application_id="tdem-test", flush_every=3)  # 3 + 3 + 1 on close
    rec.log_static()
    for s in samples:
        rec.log_sample(*s)
    rec.close()
    rec.close()  # idempotent

    assert path.is_file() and path.stat().st_size > 0
    ents, reader = _read(path)
    assert len(reader.recordings()) == 1
    assert len(reader.blueprints()) == 1  # the default blueprint travels in the file

    for e in ("/world/slope/slope", "/world/slope/toe", "/world/bodies/ball", "/world/bodies/rock\\ 1", "/world/bodies/ball/spheres",
              "/world/bodies/rock\\ 1/spheres", "/world/trails", "/plots/energy/kinetic",
              "/plots/energy/potential", "/plots/energy/total", "/plots/speed/ball",
              "/plots/kinetic_energy/rock\\ 1/total", "/plots/kinetic_energy/rock\\ 1/translational",
              "/plots/kinetic_energy/rock\\ 1/rotational", "/plots/height/ball", "/plots/energy_drift/drift"):
        assert e in ents, f"missing entity {e}; have {sorted(ents)}"

    # static geometry: one mesh per slope region, each holding its own facets, in their own colour
    colors = set()
    for group, facet in (("slope", 0), ("toe", 1)):
        assert all(static for static, _ in ents[f"/world/slope/{group}"])
        mesh = ents[f"/world/slope/{group}"][0][1]
        verts = np.array(mesh.column("Mesh3D:vertex_positions").to_pylist()[0])
        tri = np.array(mesh.column("Mesh3D:triangle_indices").to_pylist()[0])
        assert tri.shape == (1, 3)
        np.testing.assert_allclose(verts[tri[0]], model.vertices[model.facets[facet]], atol=1e-6)
        colors.add(mesh.column("Mesh3D:albedo_factor").to_pylist()[0][0])
    assert len(colors) == 2
    spheres = ents["/world/bodies/rock\\ 1/spheres"][0][1]
    np.testing.assert_allclose(spheres.column("Points3D:radii").to_pylist()[0], [0.2, 0.15], rtol=1e-6)
    np.testing.assert_allclose(spheres.column("Points3D:positions").to_pylist()[0], model.sphere_offset[1:],
                               atol=1e-6)

    # poses: the translation and quaternion (xyzw) logged at each step are the ones given
    for b, ent in enumerate(("/world/bodies/ball", "/world/bodies/rock\\ 1")):
        tr = _column(ents[ent], "Transform3D:translation")
        qu = _column(ents[ent], "Transform3D:quaternion")
        assert sorted(tr) == [s[1] for s in samples]
        for t, step, pos, q, *_ in samples:
            ns, v = tr[step]
            assert abs(ns - t * 1e9) <= 1.0
            # Rerun stores Vec3D / Quaternion components as float32
            np.testing.assert_allclose(v[0], np.float32(pos[b]), rtol=0, atol=0)
            np.testing.assert_allclose(qu[step][1][0], np.float32(q[b, [1, 2, 3, 0]]), rtol=0, atol=0)

    # scalars
    ke = _column(ents["/plots/energy/kinetic"], "Scalars:scalars")
    assert [ke[s[1]][1][0] for s in samples] == [float(k) for k in range(len(samples))]
    speed = _column(ents["/plots/speed/ball"], "Scalars:scalars")
    for t, step, pos, q, vel, *_ in samples:
        assert speed[step][1][0] == pytest.approx(np.linalg.norm(vel[0]))
    height = _column(ents["/plots/height/rock\\ 1"], "Scalars:scalars")
    for t, step, pos, *_ in samples:
        assert height[step][1][0] == pytest.approx(pos[1, 2])

    # kinetic energy of the clump: translational + rotational in the principal frame
    kec = _column(ents["/plots/kinetic_energy/rock\\ 1/total"], "Scalars:scalars")
    ket = _column(ents["/plots/kinetic_energy/rock\\ 1/translational"], "Scalars:scalars")
    ker = _column(ents["/plots/kinetic_energy/rock\\ 1/rotational"], "Scalars:scalars")
    for t, step, pos, q, vel, omega, _ in samples:
        w, u = q[1, 0], q[1, 1:]
        R = np.array([  # principal -> world
            [1 - 2 * (u[1] ** 2 + u[2] ** 2), 2 * (u[0] * u[1] - w * u[2]), 2 * (u[0] * u[2] + w * u[1])],
            [2 * (u[0] * u[1] + w * u[2]), 1 - 2 * (u[0] ** 2 + u[2] ** 2), 2 * (u[1] * u[2] - w * u[0])],
            [2 * (u[0] * u[2] - w * u[1]), 2 * (u[1] * u[2] + w * u[0]), 1 - 2 * (u[0] ** 2 + u[1] ** 2)],
        ])
        wb = R.T @ omega[1]
        expected = 0.5 * 40.0 * vel[1] @ vel[1] + 0.5 * wb @ (model.body_principal_inertia[1] * wb)
        assert kec[step][1][0] == pytest.approx(expected, rel=1e-9)
        assert ket[step][1][0] == pytest.approx(0.5 * 40.0 * vel[1] @ vel[1], rel=1e-9)
        assert ker[step][1][0] == pytest.approx(expected - 0.5 * 40.0 * vel[1] @ vel[1], rel=1e-9, abs=1e-12)

    # energy drift: total(t) - total(first sample)
    drift = _column(ents["/plots/energy_drift/drift"], "Scalars:scalars")
    assert sorted(drift) == [s[1] for s in samples]
    assert [drift[s[1]][1][0] for s in samples] == [0.25 * k for k in range(len(samples))]

    # trails: one segment per body from the previous sample (none at the first sample)
    trails = _column(ents["/world/trails"], "LineStrips3D:strips")
    assert sorted(trails) == [s[1] for s in samples[1:]]
    for prev, cur in zip(samples, samples[1:]):
        segs = trails[cur[1]][1]
        assert len(segs) == 2
        for b in range(2):
            np.testing.assert_allclose(segs[b], [prev[2][b], cur[2][b]], atol=1e-5)


def test_many_particles_as_point_cloud(tmp_path):
    """Above max_posed_bodies single spheres go to one world/particles cloud; clumps stay posed."""
    model = tiny_model()
    path = tmp_path / "cloud.rrd"
    with Recording(path, model, max_posed_bodies=1, blueprint=False) as rec:
        rec.log_static()
        for s in _samples(3):
            rec.log_sample(*s)
    ents, reader = _read(path)
    assert "/world/particles" in ents and "/world/bodies/rock\\ 1" in ents
    assert "/world/bodies/ball" not in ents
    assert len(reader.blueprints()) == 0
    cloud = _column(ents["/world/particles"], "Points3D:positions")
    for t, step, pos, *_ in _samples(3):
        np.testing.assert_allclose(cloud[step][1], [pos[0]], atol=1e-5)


def test_origin_shift_keeps_float32_precision(tmp_path):
    """Site coordinates (UTM-like) are logged relative to `origin`, so float32 keeps mm precision."""
    model = tiny_model()
    far = np.array([512345.0, 5123456.0, 800.0])
    model.vertices = model.vertices + far
    path = tmp_path / "utm.rrd"
    with Recording(path, model, origin=far, blueprint=False) as rec:
        rec.log_static()
        for t, step, pos, q, vel, omega, energy in _samples(3):
            rec.log_sample(t, step, pos + far, q, vel, omega, energy)
    ents, _ = _read(path)
    for group, facet in (("slope", 0), ("toe", 1)):
        mesh = ents[f"/world/slope/{group}"][0][1]
        verts = np.array(mesh.column("Mesh3D:vertex_positions").to_pylist()[0])
        tri = np.array(mesh.column("Mesh3D:triangle_indices").to_pylist()[0])
        np.testing.assert_allclose(verts[tri[0]], model.vertices[model.facets[facet]] - far, atol=1e-6)
    tr = _column(ents["/world/bodies/ball"], "Transform3D:translation")
    height = _column(ents["/plots/height/ball"], "Scalars:scalars")
    for t, step, pos, *_ in _samples(3):
        np.testing.assert_allclose(tr[step][1][0], pos[0], atol=1e-6)
        assert height[step][1][0] == pytest.approx(pos[0, 2] + far[2], abs=1e-9)
    props = ents.get("/__properties/tdem")
    assert props is not None, sorted(ents)
