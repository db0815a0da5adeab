"""The installed mesh of the main job lies on the rock, not in it.

scenarios/highwall_drapery.yaml is compiled and its drapery installed as `tdem run` installs it
(settled under gravity until its kinetic energy is below the scenario's threshold, the block held),
as a 3 m strip of its 12 m cover (`drapery.cover.width=3`: the same slope, mesh, anchors and block,
560 nodes instead of 2170, installed in 7 s instead of 23). Every wire is sampled at 21 points
along its axis; a point's depth is its distance to the slope's profile (the generated highwall's
corner points, exact) where it lies below it. Without wire-slope contacts 27 of the whole cover's
wires cut into the rock at the crest edge and the bench lip, up to 6.9 cm (issue 15), and 12 of
the strip's, up to 9.6 cm (session 36, the contacts switched off in a scratch run); with them
(tdem.wire_slope_contacts) no wire is inside the rock deeper than the node radius, in the strip
and in the whole cover (0 wires below the profile at all, measured the same session).
"""

from pathlib import Path

import numpy as np

import dsl
from dsl.geometry.slopes import highwall_profile
from tdem import World
from tdem.installation import install

SCEN = Path(__file__).resolve().parents[1] / "scenarios" / "highwall_drapery.yaml"
STRIP = ["drapery.cover.width=3.0"]
"""the main job's drapery over a strip of the slope: what cuts into the rock does so at the
crest edge and the bench lip along the whole width, so a strip shows it as the whole cover does"""


def depth_below_profile(points: np.ndarray, profile: np.ndarray) -> np.ndarray:
    """(N,) depth [m] of points (N,2) (x, z) below the polyline profile (P,2) (x increasing along
    it, z a function of x): their distance to it where they lie below, 0 elsewhere."""
    x, z = points[:, 0], points[:, 1]
    below = z < np.interp(x, profile[:, 0], profile[:, 1])
    a, b = profile[:-1], profile[1:]
    ab = b - a
    t = np.clip(((points[:, None, :] - a[None]) * ab[None]).sum(-1) / (ab * ab).sum(-1)[None], 0.0, 1.0)
    nearest = a[None] + t[..., None] * ab[None]
    dist = np.linalg.norm(points[:, None, :] - nearest, axis=-1).min(axis=1)
    return np.where(below, dist, 0.0)


def test_installed_main_job_mesh_has_no_wire_in_the_rock():
    scenario = dsl.load(SCEN, overrides=STRIP)
    c = dsl.compile(scenario)
    d, m = c.drapery, c.model
    gen = scenario.tree["slope"]["generate"]
    profile = np.array(highwall_profile(gen["height"], gen["face_angle_deg"], gen["crest_length"],
                                        gen["toe_length"], gen["benches"]))
    w = World(m, safety=scenario.tree["timestep"]["safety"])
    blocks = np.array([m.body_names.index(n) for n in c.block_names])
    inst = d["install"]
    result = install(w, d["nodes"], blocks, kinetic_threshold=inst["kinetic_threshold"],
                     max_time=inst["max_time"], use_cache=False)
    assert result.settled
    pos = w.body_state()["position"]
    ends = pos[m.wire_nodes]
    s = np.linspace(0.0, 1.0, 21)
    pts = ends[:, :1, :] + s[None, :, None] * (ends[:, 1:, :] - ends[:, :1, :])  # (W, 21, 3)
    depth = depth_below_profile(pts[..., [0, 2]].reshape(-1, 2), profile).reshape(len(ends), -1).max(axis=1)
    radius = float(scenario.tree["drapery"]["node_radius"])
    print(f"deepest wire point {depth.max() * 100:.2f} cm below the rock surface, {np.sum(depth > 0)} of "
          f"{len(depth)} wires below it at all, node radius {radius * 100:g} cm")
    assert depth.max() < radius
