"""The pile's bare physics in one serial Taichi kernel: what one CPU thread can give at best.

Not tdem: a probe of how fast Taichi (f64, one thread) steps the benchmark pile when a step does
nothing but the contact law and the integration. It runs on the pile as tdem left it after its
warm-up (``bench_pile.py --bare``), so that the two and YADE time the same dense pile, and it says
how far tdem's own step is from that floor and whether a target such as 10x YADE is in reach at
all on this machine.

What the bare step does, per sphere, in sphere order (the spheres are one-sphere bodies):
- its listed pairs (owner the lower index; listed on the host with scipy's k-d tree for reach
  2 r + skin, skin 0.2 r as tdem's, again whenever a sphere moved half the skin, the springs of
  pairs still listed carried over; the host's listing is not timed): a linear normal spring and a
  viscous dashpot (reduced mass m/2), the incremental tangential spring projected into the
  current tangent plane and capped by Coulomb, the force and torque added to both spheres;
- the five walls of the box as planes (the facets' closest points, for spheres inside the box);
- leapfrog translation and angular velocity (a sphere: no orientation kept).

What it leaves out that tdem's step does: the sphere-to-body map and clump bodies, contact laws and
dashpots per pair of groups, the carried spring's magnitude and twist, the dashpot's cap in the
steps a contact begins and ends and its contact-time factor, the energy books (elastic energy,
friction and dashpot work), the facets as triangles with edge and vertex features and contact
histories matched across them, the Verlet rebuilds (tdem's ~3 % of a 10k step), the orientation,
local damping, impact logs, peak speeds and the non-finite check.
"""


import math
import time

import numpy as np

import pile_common as pc

SKIN_RADII = 0.2  # tdem's default Verlet skin, in radii of the smallest sphere


def _pairs(position: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """Compressed rows of the pairs within ``reach`` [m], by owner (the lower index), each row
    sorted by partner: (row starts (n+1,), partners)."""
    from scipy.spatial import cKDTree

    n = len(position)
    pairs = cKDTree(position).query_pairs(reach, output_type="ndarray")
    pairs = np.sort(pairs, axis=1)
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    start = np.zeros(n + 1, np.int32)
    np.add.at(start, pairs[:, 0] + 1, 1)
    return np.cumsum(start).astype(np.int32), pairs[:, 1].astype(np.int32)


def run_bare(case: dict, state: dict, steps: int, repeat: int) -> dict:
    """Time ``repeat`` runs of ``steps`` bare steps from ``state`` (position, velocity,
    angular_velocity of each sphere); Taichi must be initialised (f64, the threads wanted)."""
    import taichi as ti

    n, r, m = case["n"], case["radius"], case["mass"]
    inertia = 0.4 * m * r * r
    dt, kn, kt = case["dt"], case["kn"], case["kt"]
    mu = math.tan(math.radians(case["friction_deg"]))
    zeta = case["damping_ratio"]
    dashpot_pair = 2.0 * zeta * math.sqrt(0.5 * m * kn)
    dashpot_wall = 2.0 * zeta * math.sqrt(m * kn)
    gravity = [float(g) for g in case["gravity"]]
    v = case["box_vertices"]
    lx, ly = float(v[:, 0].max()), float(v[:, 1].max())
    # the walls as planes n.x + d >= 0 inside the box: floor, y = 0, x = lx, y = ly, x = 0
    wall_normal = np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0], [0, -1, 0], [1, 0, 0]], np.float64)
    wall_offset = np.array([0.0, 0.0, lx, ly, 0.0])
    skin = SKIN_RADII * r
    reach = 2.0 * r + skin

    start, partner = _pairs(state["position"], reach)
    capacity = max(2 * len(partner), 1)  # room for a denser list later
    pos = ti.Vector.field(3, ti.f64, n)
    vel = ti.Vector.field(3, ti.f64, n)
    angvel = ti.Vector.field(3, ti.f64, n)
    force = ti.Vector.field(3, ti.f64, n)   # the partner sums: owners add, the partner reads and zeroes
    torque = ti.Vector.field(3, ti.f64, n)
    row_start = ti.field(ti.i32, n + 1)
    pair_partner = ti.field(ti.i32, capacity)
    pair_shear = ti.Vector.field(3, ti.f64, capacity)
    wall_shear = ti.Vector.field(3, ti.f64, (n, 5))
    plane_n = ti.Vector.field(3, ti.f64, 5)
    plane_d = ti.field(ti.f64, 5)
    contacts = ti.field(ti.i32, ())
    pos.from_numpy(state["position"])
    vel.from_numpy(state["velocity"])
    angvel.from_numpy(state["angular_velocity"])
    plane_n.from_numpy(wall_normal)
    plane_d.from_numpy(wall_offset)

    @ti.func
    def law(overlap, normal, relative_velocity, shear_old, dashpot):
        """Force on the sphere whose velocity relative to the other is relative_velocity; normal
        from it to the other; returns (force, new tangential spring)."""
        approach = relative_velocity.dot(normal)
        fn = kn * overlap + dashpot * approach
        ft = shear_old - normal * shear_old.dot(normal) - kt * dt * (relative_velocity - normal * approach)
        cap = mu * ti.max(fn, 0.0)
        ft2 = ft.dot(ft)
        if ft2 > cap * cap:
            ft *= cap / ti.sqrt(ft2)
        return -fn * normal + ft, ft

    listed_at = ti.Vector.field(3, ti.f64, n)  # where each sphere was when the list was built
    done = ti.field(ti.i32, ())

    @ti.kernel
    def bare_steps(k: ti.i32) -> ti.i32:
        """Up to k steps; stops after the step in which a sphere moved more than half the skin
        since the list was built (the host lists again). Returns the steps done."""
        ti.loop_config(serialize=True)
        for _ in range(1):
            done[None] = 0
            stale = 0
            for s in range(k):
                if stale == 1:
                    break
                touching = 0
                for i in range(n):
                    xi, vi, wi = pos[i], vel[i], angvel[i]
                    f, t = force[i], torque[i]
                    for p in range(row_start[i], row_start[i + 1]):
                        j = pair_partner[p]
                        d = pos[j] - xi
                        d2 = d.dot(d)
                        ft = ti.Vector([0.0, 0.0, 0.0])
                        if d2 < 4.0 * r * r:
                            dist = ti.sqrt(d2)
                            normal = d * (1.0 / dist)
                            lever = r * normal
                            rel = vi + wi.cross(lever) - vel[j] + angvel[j].cross(lever)
                            fij, ft = law(2.0 * r - dist, normal, rel, pair_shear[p], dashpot_pair)
                            f += fij
                            t += lever.cross(fij)
                            force[j] -= fij
                            torque[j] += lever.cross(fij)  # (-lever) x (-fij)
                            touching += 1
                        pair_shear[p] = ft
                    for q in ti.static(range(5)):
                        gap = plane_n[q].dot(xi) + plane_d[q]
                        ft = ti.Vector([0.0, 0.0, 0.0])
                        if gap < r:
                            normal = -plane_n[q]
                            lever = r * normal
                            fw, ft = law(r - gap, normal, vi + wi.cross(lever), wall_shear[i, q], dashpot_wall)
                            f += fw
                            t += lever.cross(fw)
                            touching += 1
                        wall_shear[i, q] = ft
                    vi += (f * (1.0 / m) + ti.Vector(gravity)) * dt
                    wi += t * (dt / inertia)
                    vel[i] = vi
                    angvel[i] = wi
                    xi += vi * dt
                    pos[i] = xi
                    force[i] = ti.Vector([0.0, 0.0, 0.0])
                    torque[i] = ti.Vector([0.0, 0.0, 0.0])
                    moved = xi - listed_at[i]
                    if moved.dot(moved) > 0.25 * skin * skin:
                        stale = 1
                contacts[None] = touching
                done[None] += 1
        return done[None]

    def relist() -> float:
        """The pair list from the current positions, the springs of pairs still listed carried."""
        nonlocal start, partner
        old = {}
        shear = pair_shear.to_numpy()
        for i in range(n):  # (host work, outside the timing)
            for p in range(start[i], start[i + 1]):
                old[(i, int(partner[p]))] = shear[p]
        x = pos.to_numpy()
        listed_at.from_numpy(x)
        start, partner = _pairs(x, reach)
        if len(partner) > capacity:
            raise RuntimeError("the pile's pair list outgrew the bare kernel's room")
        new_shear = np.zeros((capacity, 3))
        for i in range(n):
            for p in range(start[i], start[i + 1]):
                new_shear[p] = old.get((i, int(partner[p])), 0.0)
        row_start.from_numpy(start)
        pair_partner.from_numpy(np.pad(partner, (0, capacity - len(partner))))
        pair_shear.from_numpy(new_shear)
        return x

    relist()
    bare_steps(10)  # compile
    walls, rebuilds, host = [], 0, 0.0
    for _ in range(repeat):
        wall = 0.0
        left = steps
        while left > 0:
            t0 = time.perf_counter()
            left -= bare_steps(left)
            wall += time.perf_counter() - t0
            if left > 0:  # a sphere moved half the skin: list again (host time, not counted)
                t0 = time.perf_counter()
                relist()
                host += time.perf_counter() - t0
                rebuilds += 1
        walls.append(wall)
    wall = min(walls)
    return dict(engine="bare", spheres=n, steps=steps, wall_s=wall, wall_s_all=walls,
                sphere_steps_per_s=n * steps / wall, contacts_end=int(contacts[None]),
                listed_pairs_per_sphere=len(partner) / n, rebuilds_per_step=rebuilds / (repeat * steps),
                rebuild_host_s=host)
