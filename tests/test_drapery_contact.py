"""Blocks touch the drapery along its wires (tdem.wire_contacts).

- Lever rule: a sphere resting on one wire between two anchors at a quarter of its length loads
  the anchors with 3/4 and 1/4 of its weight; the sphere sinks by m g / k_n (1 %).
- Counted once: a sphere resting right above the middle node of a straight line of wires is
  carried once (overlap m g / k_n, 1 %), not once per wire meeting there.
- Energy: a sphere bouncing and rolling undamped over a mesh of anchored nodes keeps its energy
  (total drift below 1 % of the kinetic energy at impact), so the contact creates no energy as it
  passes from wire to wire and over nodes.
- Catching: a sphere larger than the opening dropped at 8 m/s onto the middle of a cell of a
  square mesh is caught, identically on a second run; with contacts at the nodes only (the
  paper's model) it goes through, because the cells of a tension-only mesh shear freely.
"""

import numpy as np
import pytest

from dsl.builder import ModelBuilder
from dsl.drapery import DraperySpec, WireSpec, add_mesh
from dsl.geometry.mesh_patterns import square
from tdem import World
from tdem.backend import cpu_team_size

WIRE_CURVE = [[0.0019, 2.5e8], [0.0192, 3.22e8], [0.05, 3.83e8], [0.35, 5.66e8]]  # strain, stress [Pa]
KN = 2.0e6  # N/m


@pytest.fixture(scope="module")
def resting():
    """One world, two set-ups 10 m apart, each a sphere settling on anchored wires: (a) one wire
    of 1 m, the sphere at a quarter of it; (b) a straight line of two wires, the sphere above the
    middle node. Returns (world, model, anchors of a, anchors of b, sphere a, sphere b)."""
    b = ModelBuilder()
    b.add_group("drapery")
    b.add_group("block", local_damping=0.7)
    c = b.add_curve([0.35], [1e6])
    one = b.add_nodes("a", [[0, 0, 0], [1.0, 0, 0]], radius=0.01, masses=0.2, fixed=[True, True])
    b.add_wires([[one[0], one[1]]], c)
    line = b.add_nodes("b", [[-0.5, 10, 0], [0, 10, 0], [0.5, 10, 0]], radius=0.01, masses=0.2,
                       fixed=[True, True, True])
    b.add_wires([[line[0], line[1]], [line[1], line[2]]], c)
    sa = b.add_body("rock_a", [[0.0, 0.0, 0.0, 0.05]], density=2650, group="block")
    sb = b.add_body("rock_b", [[0.0, 0.0, 0.0, 0.05]], density=2650, group="block")
    b.set_contact("block", "drapery", kn=KN, friction_deg=30, restitution=0.2)
    m = b.finalize()
    m.body_position[sa] = [0.25, 0.0, 0.06 - 1e-4]
    m.body_position[sb] = [0.0, 10.0, 0.06 - 1e-4]
    # every node is anchored, so the step only has to resolve the sphere on its contact
    w = World(m, dt=0.05 * np.sqrt(m.body_mass[sa] / KN))
    while w.time < 0.4:
        w.step(1000)
    return w, m, one, line, sa, sb


def test_lever_rule_on_one_wire(resting):
    w, m, nodes, _, blk, _ = resting
    weight = m.body_mass[blk] * 9.81
    load = w.body_loads()[nodes, 2]
    assert load[0] == pytest.approx(-0.75 * weight, rel=1e-3)
    assert load[1] == pytest.approx(-0.25 * weight, rel=1e-3)
    sink = 0.06 - w.body_state()["position"][blk, 2]
    assert sink == pytest.approx(weight / KN, rel=0.01)


def test_node_contact_counted_once(resting):
    w, m, _, nodes, _, blk = resting
    weight = m.body_mass[blk] * 9.81
    sink = 0.06 - w.body_state()["position"][blk, 2]
    assert sink == pytest.approx(weight / KN, rel=0.01)
    load = w.body_loads()[nodes, 2]
    assert load[1] == pytest.approx(-weight, rel=1e-3)
    assert abs(load[0]) + abs(load[2]) < 1e-6 * weight


def _square_mesh(opening=0.4, size=2.0, node_radius=0.02, anchored="edges"):
    p = square(size, size, opening)
    u, v = p.nodes[:, 0], p.nodes[:, 1]
    pos = np.column_stack([u - size / 2, v - size / 2, np.zeros(len(u))])
    edge = (np.isclose(u, u.min()) | np.isclose(u, u.max()) | np.isclose(v, v.min())
            | np.isclose(v, v.max()))
    fixed = edge if anchored == "edges" else np.ones(len(u), bool)
    b = ModelBuilder()
    b.add_group("drapery", local_damping=0.2)
    b.add_group("block")
    spec = DraperySpec(pattern="square", opening=opening, wire=WireSpec(6.7e-3, np.array(WIRE_CURVE)),
                       width=size, node_radius=node_radius)
    add_mesh(b, spec, p, pos, fixed)
    # a cell centre next to the middle of the panel
    xs = np.unique(np.round(pos[:, 0], 9))
    centre = xs[np.argmin(np.abs(xs))] + opening / 2
    return b, centre


def test_rolling_over_anchored_mesh_conserves_energy():
    b, centre = _square_mesh(anchored="all")
    blk = b.add_body("rock", [[0.0, 0.0, 0.0, 0.25]], density=2650, group="block")
    b.set_contact("block", "drapery", kn=KN, friction_deg=30)
    m = b.finalize()
    m.body_position[blk] = [centre - 0.35, centre + 0.1, 0.5]
    m.body_velocity[blk] = [1.5, 0.4, -2.0]
    w = World(m, dt=0.01 * np.sqrt(m.body_mass[blk] / KN))  # all nodes anchored: the sphere sets dt
    e0 = w.energy()
    v_impact2 = 2.0 ** 2 + 2 * 9.81 * 0.23 + 1.5 ** 2 + 0.4 ** 2
    ke_impact = 0.5 * m.body_mass[blk] * v_impact2
    drift = 0.0
    while w.time < 0.6:
        w.step(500)
        drift = max(drift, abs(w.energy()["total"] - e0["total"]))
    assert w.energy()["friction_work"] > 0  # it slid and rolled over wires and nodes
    assert drift < 0.01 * ke_impact, f"energy drift {drift:.3g} J of {ke_impact:.3g} J"


def _drop(wire_contact: bool, **world_options):
    b, centre = _square_mesh()
    blk = b.add_body("rock", [[0.0, 0.0, 0.0, 0.3]], density=2650, group="block")
    b.set_contact("block", "drapery", kn=KN, friction_deg=30)
    m = b.finalize()
    m.body_position[blk] = [centre, centre, 0.35]
    m.body_velocity[blk] = [0.0, 0.0, -8.0]
    m.wire_contact = wire_contact
    w = World(m, safety=0.2, **world_options)

    def run():
        while w.time < 0.25:
            w.step(2000)
            w.check()
        return w.body_state()["position"][blk], int(w.wires.state()["broken"].sum())
    return w, run


@pytest.fixture(scope="module")
def catch_runs():
    """Final position of a 0.3 m sphere dropped at 8 m/s on a 0.4 m mesh, and broken wires, by
    contact model; the wire-contact run twice (World.reset between), and once more with the
    World's loops in parallel (one launch per step, as on a GPU) and shared by a team of CPU threads."""
    w, run = _drop(True)
    # the nodes touch the block through their wires only: no sphere pair to list, but the cells
    # are binned (the wire contacts find the nodes near a block sphere there)
    assert not w.grid.has_pairs and w.grid.bins_cells
    out = {"wires": run()}
    w.reset()
    out["wires again"] = run()
    out["world"] = w
    out["state again"] = w.wires.state(), w.body_state()["position"]  # (later tests step w on)
    parallel, run_parallel = _drop(True, parallel_threshold=0, cpu_team=False)
    assert not parallel.serial
    out["wires in parallel"] = run_parallel()
    team, run_team = _drop(True, parallel_threshold=0)  # CPU threads sharing many-steps launches
    assert team.team == cpu_team_size() and team.serial == (team.team > 1)
    assert team.rebuild_apart == team.serial  # a team rebuilds in a launch of its own too
    out["wires by a team"] = run_team()
    out["team"], out["team state"] = team, (team.wires.state(), team.body_state()["position"])
    nodes, run_nodes = _drop(False)
    assert nodes.grid.has_pairs  # the block against the nodes as spheres
    out["nodes"] = run_nodes()
    return out


def test_sphere_larger_than_opening_is_caught(catch_runs):
    (pos, broken) = catch_runs["wires"]
    assert pos[2] > -0.6, f"the sphere went through the mesh (z = {pos[2]:.2f} m)"
    assert np.array_equal(catch_runs["wires again"][0], pos)  # reproducible: no float atomics
    # the lists (the reverse lists of the wire contacts too) are built by parallel passes and
    # sorted, so parallel loops give the serial World's result bit for bit
    assert np.array_equal(catch_runs["wires in parallel"][0], pos)
    assert np.array_equal(catch_runs["wires by a team"][0], pos)
    # the team takes its wires in the order of their nodes (the mesh numbers them by direction),
    # not by index: the same mesh state all the same
    team = catch_runs["team"]
    order = team.wires.team_order.to_numpy()[:team.W]
    assert sorted(order) == list(range(team.W)) and not np.array_equal(order, np.arange(team.W))
    assert np.all(np.diff(team.model.wire_nodes[order].min(axis=1)) >= 0)
    (team_wires, team_bodies), (wires, bodies) = catch_runs["team state"], catch_runs["state again"]
    for name in ("tension", "strain", "plastic_strain", "broken"):
        assert np.array_equal(team_wires[name], wires[name]), name
    assert np.array_equal(team_bodies, bodies)


def test_nodes_only_let_it_through(catch_runs):
    pos, broken = catch_runs["nodes"]
    assert pos[2] < -0.8 and broken == 0  # through the sheared cells, no wire broken


def _launch_sizes_run(w, cuts, steps, sampled):
    """w from its start for ``steps`` steps in calls of the sizes ``cuts`` (cycled): stepped, or
    sampled at the end of each call (step_and_snapshot); the samples' positions and velocities,
    the final state and the rebuild count."""
    w.reset()
    samples = []
    done, k = 0, 0
    while done < steps:
        n = min(cuts[k % len(cuts)], steps - done)
        if sampled:  # packed by the last stepping launch
            done_n, snap = w.step_and_snapshot(n)
            assert done_n == n
        else:
            assert w.step(n) == n
            snap = w.take_snapshot()
        samples.append(np.concatenate([snap["bodies"].ravel(), snap["wires"].ravel(), [snap["contacts"]]]))
        done += n
        k += 1
    state = w.body_state()
    return samples, np.concatenate([state["position"].ravel(), state["velocity"].ravel()]), w.grid.stats()["rebuilds"]


def test_rebuilds_in_their_own_launch_give_the_same_run_in_any_launch_size(catch_runs):
    """A World with wires rebuilds its lists in a launch of its own (World.rebuild_apart: the
    many-steps launch stops at the step that asks for it, the host rebuilds and goes on): the
    drop stepped in launches of one step, of uneven sizes and in one call, and sampled at the end
    of each call (the sample packed after a rebuild the last step asked for), gives the same
    samples, state and rebuild count bit for bit."""
    w = catch_runs["world"]
    if not w.serial:
        pytest.skip("one launch per step (a GPU's path, --gpu-path): the host rebuilds anyway")
    assert w.rebuild_apart
    steps = 3000
    ones = [1] * 1000 + [steps]
    ref = _launch_sizes_run(w, ones, steps, sampled=False)
    assert ref[2] > 5  # the lists were rebuilt during the run
    for cuts, sampled in (([7, 333, 1, 1024], False), ([steps], False), (ones, True), ([7, 333, 1, 1024], True)):
        r = _launch_sizes_run(w, cuts, steps, sampled)
        assert np.array_equal(r[1], ref[1]) and r[2] == ref[2], (cuts[:4], sampled)
        if cuts is ones:  # the same calls: the same samples, packed or taken after
            assert all(np.array_equal(a, b) for a, b in zip(r[0], ref[0]))
    # a sample packed by the stepping launch equals the snapshot taken after it
    w.reset()
    for n in [1] * 200 + [97] * 20:
        packed = w.step_and_snapshot(n)[1]
        after = w.take_snapshot(reset_overlap=False)
        for key in ("bodies", "wires", "anchor_forces"):
            assert np.array_equal(packed[key], after[key]), key
        assert packed["contacts"] == after["contacts"] and packed["energy"] == after["energy"]
