"""The pile's bare physics in one serial Taichi kernel: what one CPU thread can give at best, and
what each of tdem's features costs on top of it.

Not tdem: a probe of how fast Taichi (f64, one thread) steps the benchmark pile when a step does
nothing but the contact law and the integration. It runs on the pile as tdem left it after its
warm-up (``bench_pile.py --bare``), so that it, tdem and YADE time the same dense pile, and it
says how far tdem's own step is from that floor and whether a target such as 10x YADE is in reach
on this machine at all.

What the bare step does, per sphere, in sphere order (the spheres are one-sphere bodies):
- its listed pairs (owner the lower index; listed on the host with scipy's k-d tree for reach
  2 r + skin, skin 0.2 r as tdem's, again whenever a sphere moved half the skin, the springs of
  pairs still listed carried over; the host's listing is not timed): a linear normal spring and a
  viscous dashpot (reduced mass m/2), the incremental tangential spring projected into the
  current tangent plane and capped by Coulomb, the force and torque added to both spheres;
- the five walls of the box as planes (the facets' closest points, for spheres inside the box);
- leapfrog translation and angular velocity, in the same loop (no orientation kept).

``features`` adds what tdem's step does on top (``bench_pile.py --bare-features law,law+books,...``):
- ``law``: tdem's linear law in full: the dashpot's speed capped by the overlap rate and its
  contact-time factor, the carried spring keeping its magnitude and turned with the pair's twist;
- ``books``: the energy books (elastic energy, slider and dashpot work per contact, summed into
  per-sphere fields every step);
- ``bodies``: sphere-to-body indirection: body state in fields of its own, the reduced mass from
  the two bodies' masses with the fixed-body cases, the law's coefficients per pair of groups;
- ``loops``: the bodies integrated in a loop of their own after the contacts, then the spheres
  placed from the bodies with the largest displacement folded (tdem's three loops);
- ``orientation``: each body's quaternion turned by its rotation vector and renormalised;
- ``watch``: the impact state per body, its peak speed and kinetic energy, the non-finite check.
What it leaves out even so: the facets as triangles with edge and vertex features and contact
histories matched across them, the per-pair force records, angular momentum with an inverse
inertia, local damping, the overlap watch and the Verlet rebuild on the device (tdem's ~3 % of a
10k step).
"""

import math
import time

import numpy as np

FEATURES = ("law", "books", "bodies", "loops", "orientation", "watch")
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


def run_bare(case: dict, state: dict, steps: int, repeat: int, features=()) -> dict:
    """Time ``repeat`` runs of ``steps`` bare steps from ``state`` (position, velocity,
    angular_velocity of each sphere), with tdem's ``features`` added (see FEATURES); Taichi must
    be initialised (f64, the threads wanted)."""
    import taichi as ti

    unknown = set(features) - set(FEATURES)
    if unknown:
        raise ValueError(f"unknown bare-kernel features {sorted(unknown)}; known: {', '.join(FEATURES)}")
    LAW, BOOKS, BODIES, LOOPS, ORIENT, WATCH = (f in features for f in FEATURES)
    n, r, m = case["n"], case["radius"], case["mass"]
    inertia = 0.4 * m * r * r
    dt, kn, kt = case["dt"], case["kn"], case["kt"]
    mu = math.tan(math.radians(case["friction_deg"]))
    zeta = case["damping_ratio"]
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
    vec = lambda shape: ti.Vector.field(3, ti.f64, shape)  # noqa: E731
    pos, vel, angvel = vec(n), vec(n), vec(n)
    force, torque = vec(n), vec(n)  # the partner sums: owners add, the partner reads and zeroes
    row_start = ti.field(ti.i32, n + 1)
    pair_partner = ti.field(ti.i32, capacity)
    pair_shear = vec(capacity)
    wall_shear = ti.Vector.field(3, ti.f64, (n, 5))
    plane_n, plane_d = vec(5), ti.field(ti.f64, 5)
    listed_at = vec(n)  # where each sphere was when the list was built
    contacts, done, farthest = ti.field(ti.i32, ()), ti.field(ti.i32, ()), ti.field(ti.f64, ())
    # (features) body state, per-group coefficients, books, orientation, watch
    body_pos, body_vel, body_angvel = vec(n), vec(n), vec(n)
    body_mass, body_fixed, body_group = ti.field(ti.f64, n), ti.field(ti.i32, n), ti.field(ti.i32, n)
    sphere_body, sphere_radius = ti.field(ti.i32, n), ti.field(ti.f64, n)
    kn_g, kt_g, mu_g, zeta_g = (ti.field(ti.f64, (2, 2)) for _ in range(4))  # per pair of groups
    sphere_force, sphere_torque = vec(n), vec(n)
    elastic, friction_work, damping_work = ti.field(ti.f64, n), ti.field(ti.f64, n), ti.field(ti.f64, n)
    quat = ti.Vector.field(4, ti.f64, n)
    in_contact, facet_contacts = ti.field(ti.i32, n), ti.field(ti.i32, n)
    peak_speed, peak_kinetic, nonfinite = ti.field(ti.f64, n), ti.field(ti.f64, n), ti.field(ti.i32, ())
    for f, a in ((pos, state["position"]), (vel, state["velocity"]), (angvel, state["angular_velocity"]),
                 (body_pos, state["position"]), (body_vel, state["velocity"]),
                 (body_angvel, state["angular_velocity"]), (plane_n, wall_normal), (plane_d, wall_offset)):
        f.from_numpy(a)
    body_mass.from_numpy(np.full(n, m))
    sphere_body.from_numpy(np.arange(n, dtype=np.int32))
    sphere_radius.from_numpy(np.full(n, r))
    quat.from_numpy(np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)))
    for f, value in ((kn_g, kn), (kt_g, kt), (mu_g, mu), (zeta_g, zeta)):
        f.from_numpy(np.full((2, 2), value))
    if not BODIES:  # the bodies are the spheres: one set of fields
        body_pos, body_vel, body_angvel = pos, vel, angvel

    @ti.func
    def law(overlap, normal, rel, shear_old, m_eff, spin, k_n, k_t, mu_, z):
        """Force on the sphere whose velocity relative to the other is rel; normal from it to the
        other. Returns (force, new spring, elastic energy, slider work, dashpot work)."""
        approach = rel.dot(normal)
        root = ti.sqrt(m_eff * k_n)
        dashpot = 2.0 * z * root
        damped = approach
        if ti.static(LAW):
            if ti.abs(approach) * dt > overlap:
                damped = ti.math.sign(approach) * (overlap / dt)
            q = ti.sqrt(1.0 - z * z)
            contact_time_kq, step_kq = math.pi * root, dt * k_n * q
            if contact_time_kq > 2.0 * step_kq:
                dashpot *= contact_time_kq / (contact_time_kq - step_kq)
        fn = k_n * overlap + dashpot * damped
        ft = shear_old
        if ti.static(LAW):
            old2 = ft.dot(ft)
            if old2 > 0.0:
                along = ft.dot(normal)
                ft = ft - normal * along
                e = along * along / old2
                if e < 1.0e-6:
                    ft = ft * (1.0 + e * (0.5 + 0.375 * e))
                else:
                    new2 = ft.dot(ft)
                    if new2 > 0.0:
                        ft = ft * ti.sqrt(old2 / new2)
            ft = ft + spin.cross(ft) * dt
        else:
            ft = ft - normal * ft.dot(normal)
        cap = mu_ * ti.max(fn, 0.0)
        slider = 0.0
        if ti.static(BOOKS):  # (the stored spring over a fallen cap relaxes through the slider)
            mag2 = ft.dot(ft)
            if mag2 > cap * cap:
                slider += 0.5 * (mag2 - cap * cap) / k_t
                ft *= cap / ti.sqrt(mag2)
        ft = ft - k_t * dt * (rel - normal * approach)
        mag2 = ft.dot(ft)
        if mag2 > cap * cap:
            mag = ti.sqrt(mag2)
            if ti.static(BOOKS):
                slider += (mag - cap) * cap / k_t
            ft *= cap / mag
        stored, dashpot_work = 0.0, 0.0
        if ti.static(BOOKS):
            stored = 0.5 * k_n * overlap * overlap + 0.5 * ft.dot(ft) / k_t
            dashpot_work = dashpot * damped * 0.5 * (2.0 * approach - fn / m_eff * dt) * dt
        return -fn * normal + ft, ft, stored, slider, dashpot_work

    @ti.func
    def integrate(b, f, t):
        """Body b's leapfrog step under contact force f and torque t (+ its orientation and
        watch); returns its new (position, velocity, angular velocity)."""
        vb = body_vel[b] + (f * (1.0 / body_mass[b]) + ti.Vector(gravity)) * dt
        wb = body_angvel[b] + t * (dt / inertia)
        xb = body_pos[b] + vb * dt
        body_pos[b], body_vel[b], body_angvel[b] = xb, vb, wb
        if ti.static(ORIENT):  # the quaternion turned by w dt (series, as tdem below 0.02 rad)
            w = wb * dt
            th2 = w.dot(w)
            h, c = 0.5 * (1.0 - th2 / 24.0), 1.0 - th2 / 8.0
            q = quat[b]
            qn = ti.Vector([c * q[0] - h * (w[0] * q[1] + w[1] * q[2] + w[2] * q[3]),
                            c * q[1] + h * (w[0] * q[0] + w[1] * q[3] - w[2] * q[2]),
                            c * q[2] + h * (w[1] * q[0] - w[0] * q[3] + w[2] * q[1]),
                            c * q[3] + h * (w[2] * q[0] + w[0] * q[2] - w[1] * q[1])])
            quat[b] = qn / qn.norm()
        if ti.static(WATCH):
            if facet_contacts[b] > 0 and in_contact[b] == 0:
                in_contact[b] = 1
            elif facet_contacts[b] == 0 and in_contact[b] == 1:
                in_contact[b] = 0
            v2 = vb.dot(vb)
            peak = peak_speed[b]
            if v2 > peak * peak * (1.0 - 1.0e-12):
                peak_speed[b] = ti.max(peak, ti.sqrt(v2))
            peak_kinetic[b] = ti.max(peak_kinetic[b], 0.5 * body_mass[b] * v2 + 0.5 * inertia * wb.dot(wb))
            for k in ti.static(range(3)):
                if not (ti.abs(xb[k]) <= 1.0e300 and ti.abs(vb[k]) <= 1.0e300):
                    nonfinite[None] = 1
        return xb, vb, wb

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
                    xi, vi, wi, ci, mi, gi, ri = pos[i], vel[i], angvel[i], pos[i], m, 0, r
                    if ti.static(BODIES):
                        b = sphere_body[i]
                        vi, wi, ci, mi, gi, ri = (body_vel[b], body_angvel[b], body_pos[b], body_mass[b],
                                                  body_group[b], sphere_radius[i])
                    f, t = force[i], torque[i]
                    stored, slider, dashpot_work = 0.0, 0.0, 0.0
                    walls = 0
                    for p in range(row_start[i], row_start[i + 1]):
                        j = pair_partner[p]
                        d = pos[j] - xi
                        d2 = d.dot(d)
                        rj = r
                        if ti.static(BODIES):
                            rj = sphere_radius[j]
                        ft = ti.Vector([0.0, 0.0, 0.0])
                        if d2 < (ri + rj) * (ri + rj):
                            dist = ti.sqrt(d2)
                            normal = d * (1.0 / dist)
                            overlap = ri + rj - dist
                            cp = xi + normal * (ri - 0.5 * overlap)
                            vj, wj, cj, m_eff = vel[j], angvel[j], pos[j], 0.5 * m
                            k_n, k_t, mu_, z = kn, kt, mu, zeta
                            if ti.static(BODIES):
                                bj = sphere_body[j]
                                vj, wj, cj, mj = body_vel[bj], body_angvel[bj], body_pos[bj], body_mass[bj]
                                m_eff = mi * mj / (mi + mj)
                                if body_fixed[bj] == 1:
                                    m_eff = mi
                                elif body_fixed[sphere_body[i]] == 1:
                                    m_eff = mj
                                gj = body_group[bj]
                                k_n, k_t, mu_, z = kn_g[gi, gj], kt_g[gi, gj], mu_g[gi, gj], zeta_g[gi, gj]
                            rel = vi + wi.cross(cp - ci) - vj - wj.cross(cp - cj)
                            spin = normal * (0.5 * (wi + wj).dot(normal))
                            fij, ft, e1, e2, e3 = law(overlap, normal, rel, pair_shear[p], m_eff, spin,
                                                      k_n, k_t, mu_, z)
                            f += fij
                            t += (cp - ci).cross(fij)
                            force[j] -= fij
                            torque[j] += (cp - cj).cross(-fij)
                            stored += e1
                            slider += e2
                            dashpot_work += e3
                            touching += 1
                        pair_shear[p] = ft
                    for q in ti.static(range(5)):
                        gap = plane_n[q].dot(xi) + plane_d[q]
                        ft = ti.Vector([0.0, 0.0, 0.0])
                        if gap < ri:
                            normal = -plane_n[q]
                            lever = ri * normal
                            fw, ft, e1, e2, e3 = law(ri - gap, normal, vi + wi.cross(lever), wall_shear[i, q], mi,
                                                     normal * (0.5 * wi.dot(normal)), kn, kt, mu, zeta)
                            f += fw
                            t += lever.cross(fw)
                            stored += e1
                            slider += e2
                            dashpot_work += e3
                            touching += 1
                            walls += 1
                        wall_shear[i, q] = ft
                    force[i] = ti.Vector([0.0, 0.0, 0.0])
                    torque[i] = ti.Vector([0.0, 0.0, 0.0])
                    if ti.static(BOOKS):
                        elastic[i] = stored
                        friction_work[i] += slider
                        damping_work[i] += dashpot_work
                    if ti.static(WATCH):
                        facet_contacts[i] = walls
                    if ti.static(LOOPS):
                        sphere_force[i], sphere_torque[i] = f, t
                    else:
                        xb, vb, wb = integrate(i, f, t)
                        if ti.static(BODIES):
                            pos[i], vel[i], angvel[i] = xb, vb, wb
                        moved = xb - listed_at[i]
                        if moved.dot(moved) > 0.25 * skin * skin:
                            stale = 1
                if ti.static(LOOPS):
                    for b in range(n):
                        integrate(b, sphere_force[b], sphere_torque[b])
                    for i in range(n):
                        x = pos[i]
                        if ti.static(BODIES):
                            b = sphere_body[i]
                            x = body_pos[b]
                            pos[i], vel[i], angvel[i] = x, body_vel[b], body_angvel[b]
                        moved = x - listed_at[i]
                        farthest[None] = ti.max(farthest[None], moved.dot(moved))
                    if farthest[None] > 0.25 * skin * skin:
                        stale = 1
                    farthest[None] = 0.0
                contacts[None] = touching
                done[None] += 1
        return done[None]

    def relist() -> None:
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
    return dict(engine="bare", features=list(features), spheres=n, steps=steps, wall_s=wall, wall_s_all=walls,
                sphere_steps_per_s=n * steps / wall, contacts_end=int(contacts[None]),
                listed_pairs_per_sphere=len(partner) / n, rebuilds_per_step=rebuilds / (repeat * steps),
                rebuild_host_s=host)
