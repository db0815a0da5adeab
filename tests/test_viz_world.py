"""A real tdem.World sampled into a Recording: what the application layer will do."""

from __future__ import annotations

import numpy as np
import pytest

from test_viz_recording import _column, _read, tiny_model
from viz.recording import Recording

tdem = pytest.importorskip("tdem")


def test_world_samples_roundtrip(tmp_path):
    try:
        World = tdem.World
        tdem.init(arch=tdem.backend.current_arch() or "cpu")
    except Exception as exc:  # engine not there yet / no Taichi
        pytest.skip(f"tdem.World unavailable: {exc}")
    model = tiny_model()
    world = World(model)
    path = tmp_path / "world.rrd"
    expected = {}
    with Recording(path, model) as rec:
        rec.log_static()
        for _ in range(5):
            s = world.body_state()
            expected[world.step_count] = (world.time, s["position"].copy())
            rec.log_sample(world.time, world.step_count, s["position"], s["orientation"], s["velocity"],
                           s["angular_velocity"], world.energy())
            world.step(20)
    ents, _ = _read(path)
    for term in world.energy():
        assert f"/plots/energy/{term}" in ents
    tr = _column(ents["/world/bodies/ball"], "Transform3D:translation")
    assert sorted(tr) == sorted(expected)
    for step, (t, pos) in expected.items():
        ns, v = tr[step]
        assert abs(ns - t * 1e9) <= 1.0
        np.testing.assert_allclose(v[0], np.float32(pos[0]), rtol=0, atol=0)
