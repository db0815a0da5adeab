"""The phases of World._advance as kernels of their own, and their CPU time per launch from one
stored state (profile_pile.py, profile_drapery.py)."""

import time

import taichi as ti


def phase_kernels(world) -> dict:
    """Kernels running one phase of a step over the whole World, as World._advance runs it
    (serial or parallel as the World is: a parallel loop's partner sums are atomics): the sphere
    pairs, the facet contacts with the partner sums, the block-wire contacts, the wire tensions
    and the wire-slope contacts where the World has them, the bodies' loads and integration, and placing the spheres with the
    displacement watch."""
    serial = world.serial

    @ti.kernel
    def sphere_pairs():
        ti.loop_config(serialize=serial)
        for i in range(world._spheres()):
            world._pair_contacts(i)

    @ti.kernel
    def facets_and_partner_sums():
        ti.loop_config(serialize=serial)
        for i in range(world._spheres()):
            world._facet_contacts(i, 0, 1)

    @ti.kernel
    def block_wire_contacts():
        ti.loop_config(serialize=serial)
        for k in range(world.wire_contacts.count):
            world.wire_contacts.contacts(k, 0, 1)

    @ti.kernel
    def wire_tensions():
        ti.loop_config(serialize=serial)
        for k in range(world.W):
            world.wires.update(k, world.body_pos, 0.0)

    @ti.kernel
    def wire_slope_contacts():
        ti.loop_config(serialize=serial)
        for k in range(world.W):
            world.wire_slope.contacts(k)

    @ti.kernel
    def bodies():
        ti.loop_config(serialize=serial)
        for b in range(world._bodies()):
            world._advance_body(b, 0)

    @ti.kernel
    def place_spheres():
        ti.loop_config(serialize=serial)
        for i in range(world._spheres()):
            world._place_sphere(i)
            world.grid.track_displacement(i)

    phases = {"sphere pairs": sphere_pairs, "facets + partner sums": facets_and_partner_sums}
    if world.has_wire_contacts:
        phases["block-wire contacts"] = block_wire_contacts
    if world.has_wires:
        phases["wire tensions"] = wire_tensions
    if world.has_wire_slope:
        phases["wire-slope contacts"] = wire_slope_contacts
    phases["bodies"] = bodies
    phases["place spheres"] = place_spheres
    return phases


def load_stored(world, stored) -> None:
    """The World back at ``stored`` (World.state()), ready for any one phase."""
    world.load_state(stored)
    # a serial World's pair pass adds each pair's force to its partner's sums, which the
    # partner's facet pass reads and zeroes: zero between steps, but not after a pair pass alone
    world.partner_force.fill(0.0)
    world.partner_torque.fill(0.0)


def cpu_seconds_per_launch(world, stored, launch, repeat: int) -> float:
    """Process CPU seconds of one call of ``launch`` from ``stored``: the best of three timings of
    ``repeat`` calls, each after loading the state (a first call compiles)."""
    load_stored(world, stored)
    launch()
    ti.sync()
    best = float("inf")
    for _ in range(3):
        load_stored(world, stored)
        t0 = time.process_time()
        for _ in range(repeat):
            launch()
        ti.sync()
        best = min(best, time.process_time() - t0)
    return best / repeat
