"""A drapery panel laid over the slope and added to a ModelBuilder (numpy only).

The panel pattern (dsl.geometry.mesh_patterns) is draped over the slope's profile: the slope is cut
by vertical planes y = const, the upper surface z(x) of each cut is walked from the panel's top edge
(`top_x`) downwards by arc length, and every node sits `offset` above the surface along its normal.
Slopes are expected to dip towards +x, as the highwall generator builds them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tdem.wire_models import (distorted_curve, distortion_shift, double_twist_curve,
                               double_twist_ratio)

from .builder import ModelBuilder
from .geometry.mesh_patterns import (HEIGHT_PER_OPENING, PATTERNS, ROPE, SELVEDGE, SINGLE, TWIST,
                                     MeshPattern, with_top_rope)


class DraperyError(ValueError):
    """A drapery that cannot be built; `key` names the offending scenario key (relative)."""

    def __init__(self, message: str, key: tuple = ()):
        super().__init__(message)
        self.key = key


@dataclass
class WireSpec:
    diameter: float
    """[m]"""
    curve: np.ndarray
    """(P,2) rows (strain [-], stress [Pa] or force [N])."""
    curve_is_force: bool = False
    density: float = 7850.0
    """[kg/m^3]"""

    @property
    def area(self) -> float:
        return math.pi * self.diameter ** 2 / 4

    def force_curve(self, sections: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """(strains, forces [N]) of a link made of `sections` such wires."""
        c = np.asarray(self.curve, dtype=np.float64)
        scale = 1.0 if self.curve_is_force else self.area
        return c[:, 0], c[:, 1] * scale * sections


WIRE_MODELS = ("double_twist", "distorted", "two_sections")


@dataclass
class WireModel:
    """How the links follow the wire's tensile test (tdem.wire_models): 'double_twist' (WirePM
    type 0: one section per twist, forces x k_DT/k, strains after the first x lambda_eps),
    'distorted' (WirePM type 2: each mesh link longer by lambda_u r l0, on a soft ramp through
    lambda_F F_1) or 'two_sections' (tdem's own: twists of two sections, slack and stiffness factor
    of DraperySpec). Defaults: YADE's net tensile example (examples/WireMatPM/wiretensiltest.py)."""

    type: str = "double_twist"
    lambda_eps: float = 0.4
    lambda_k: float = 0.66
    poisson: float = 0.3
    lambda_u: float = 0.2
    lambda_f: float = 1.0
    seed: int = 0


@dataclass
class DraperySpec:
    pattern: str
    opening: float
    wire: WireSpec
    width: float
    top_x: float = -1.0
    down_to: float | str = "toe"
    center_y: float = 0.0
    mesh_height: float | None = None
    twist_length: float | None = None
    selvedge: WireSpec | None = None
    offset: float = 0.02
    lay: str = "taut"
    node_radius: float = 0.01
    anchor_spacing: float = 1.0
    bolts: list = field(default_factory=list)
    slack: float = 0.0
    stiffness_factor: float = 1.0
    seed: int = 0
    group: str = "drapery"
    top_rope: WireSpec | None = None
    wire_model: WireModel = field(default_factory=WireModel)


@dataclass
class Drapery:
    """What was added: node bodies (N,), anchor bodies (A,), wire indices (W,), link kinds (W,),
    the panel's pattern, and its rupture forces per wire [N]."""

    nodes: np.ndarray
    anchors: np.ndarray
    wires: np.ndarray
    kind: np.ndarray
    pattern: MeshPattern
    rupture_force: np.ndarray
    node_positions: np.ndarray


def surface_profile(vertices: np.ndarray, triangles: np.ndarray, y: float, step: float = 0.02):
    """Upper surface z(x) of the slope along the line y = const: (x (n,), z (n,)) [m].

    Each facet crossing the plane y = const gives a segment; z(x) is their upper envelope sampled
    every `step` metres.
    """
    tri = vertices[triangles]
    segs = []
    for t in tri:
        pts = []
        for a, b in ((0, 1), (1, 2), (2, 0)):
            ya, yb = t[a, 1] - y, t[b, 1] - y
            if ya == 0.0:
                pts.append(t[a])
            if ya * yb < 0:
                s = ya / (ya - yb)
                pts.append(t[a] + s * (t[b] - t[a]))
        if len(pts) >= 2:
            p = np.array(pts)
            lo, hi = p[np.argmin(p[:, 0])], p[np.argmax(p[:, 0])]
            segs.append((lo[0], lo[2], hi[0], hi[2]))
    if not segs:
        raise DraperyError(f"the slope does not reach y = {y:g} m", ("center_y",))
    segs = np.array(segs)
    x = np.arange(segs[:, 0].min(), segs[:, 2].max() + step / 2, step)
    z = np.full(len(x), -np.inf)
    for x0, z0, x1, z1 in segs:
        inside = (x >= x0 - 1e-12) & (x <= x1 + 1e-12)
        if x1 - x0 < 1e-12:
            zz = np.full(inside.sum(), max(z0, z1))
        else:
            zz = z0 + (z1 - z0) * (x[inside] - x0) / (x1 - x0)
        z[inside] = np.maximum(z[inside], zz)
    keep = np.isfinite(z)
    return x[keep], z[keep]


def _taut(x: np.ndarray, z: np.ndarray, step: float = 0.02):
    """The profile with its concave parts spanned: the upper convex hull of (x, z) (the smallest
    concave function above z), resampled every `step` metres. A mesh hanging from the crest
    under its own weight spans a bench or the foot of a steeper face like a string."""
    hull = []
    for p in zip(x, z):  # monotone chain, x increasing
        while len(hull) >= 2:
            (x0, z0), (x1, z1) = hull[-2], hull[-1]
            if (x1 - x0) * (p[1] - z0) - (z1 - z0) * (p[0] - x0) >= 0.0:  # hull[-1] not above the chord
                hull.pop()
            else:
                break
        hull.append(p)
    hx, hz = np.array(hull).T
    xs = np.union1d(np.arange(x[0], x[-1], step), hx)
    return xs, np.interp(xs, hx, hz)


def _walk(x: np.ndarray, z: np.ndarray, top_x: float):
    """Arc length s(x) from top_x along the profile, with unit outward normals."""
    if not (x[0] <= top_x <= x[-1]):
        raise DraperyError(f"top_x = {top_x:g} m is off the slope (x from {x[0]:.3g} to {x[-1]:.3g} m)",
                           ("cover", "top_x"))
    i0 = int(np.searchsorted(x, top_x, side="right"))
    xs = np.concatenate([[top_x], x[i0:]])
    zs = np.concatenate([[np.interp(top_x, x, z)], z[i0:]])
    ds = np.hypot(np.diff(xs), np.diff(zs))
    s = np.concatenate([[0.0], np.cumsum(ds)])
    tx = np.gradient(xs)
    tz = np.gradient(zs)
    norm = np.hypot(tx, tz)
    nx, nz = -tz / norm, tx / norm  # up and away from the slope for a profile dipping to +x
    return s, xs, zs, nx, nz


MAX_DRAPERY_NODES = 1_000_000
"""Most nodes a drapery panel may have (checked before its pattern is made)."""


def _check_node_count(spec: DraperySpec, length: float) -> None:
    """DraperyError naming the opening when a panel of width x length [m] would have more than
    MAX_DRAPERY_NODES nodes (a hexagonal mesh has two per twist, a twist per half mesh height)."""
    rows = length / spec.opening + 1
    if spec.pattern == "hexagonal":
        rows = 2 * (length / (0.5 * (spec.mesh_height or HEIGHT_PER_OPENING * spec.opening)) + 1)
    count = (spec.width / spec.opening + 1) * rows
    if count > MAX_DRAPERY_NODES:
        raise DraperyError(f"an opening of {spec.opening:g} m over a panel {spec.width:.3g} m wide and "
                           f"{length:.3g} m long makes {count:.3g} nodes, more than the "
                           f"{MAX_DRAPERY_NODES:.0e} a drapery may have; use a coarser equivalent "
                           "mesh (see tdem mesh-test)", ("opening",))


def build_drapery(builder: ModelBuilder, spec: DraperySpec, vertices: np.ndarray,
                  triangles: np.ndarray, clear_of: np.ndarray | None = None) -> Drapery:
    """Lay the panel of `spec` over the slope (vertices, triangles) and add it to `builder`.

    clear_of (K,4): spheres [x, y, z, r] of blocks lying against the slope behind the mesh; nodes
    that would cut into them are lifted along the slope normal to clear them by node_radius +
    offset, so the panel starts draped over the block (the installation then settles it)."""
    if len(triangles) == 0:
        raise DraperyError("a drapery needs a slope to lie on", ())
    ys = vertices[:, 1]
    half = spec.width / 2
    if spec.center_y - half < ys.min() - 1e-9 or spec.center_y + half > ys.max() + 1e-9:
        raise DraperyError(
            f"the panel (width {spec.width:g} m at y = {spec.center_y:g} m) does not fit on the slope, "
            f"which spans y from {ys.min():.3g} to {ys.max():.3g} m", ("cover", "width"))
    x, z = surface_profile(vertices, triangles, spec.center_y)
    s, xs, zs, nx, nz = _walk(x, z, spec.top_x)
    if spec.down_to == "toe":
        # the toe: where the profile first reaches (within 1 cm) its lowest elevation
        end = int(np.argmax(zs <= zs.min() + 0.01))
    else:
        below = np.flatnonzero(zs <= float(spec.down_to))
        if len(below) == 0:
            raise DraperyError(f"down_to = {spec.down_to} m is below the slope under the panel "
                               f"(lowest {zs.min():.3g} m)", ("cover", "down_to"))
        end = int(below[0])
    if float(s[end]) <= 0:
        raise DraperyError("the panel has no length between top_x and down_to", ("cover",))
    if spec.lay == "taut":
        s, xs, zs, nx, nz = _walk(*_taut(xs[:end + 1], zs[:end + 1]), spec.top_x)
        end = len(s) - 1
    length = float(s[end])
    _check_node_count(spec, length)
    make = PATTERNS[spec.pattern]
    kwargs = {}
    if spec.pattern == "hexagonal":
        kwargs = dict(mesh_height=spec.mesh_height, twist_length=spec.twist_length)
    try:
        pattern = make(spec.width, length, spec.opening, **kwargs)
    except ValueError as exc:
        raise DraperyError(str(exc), ("opening",)) from None
    if spec.anchor_spacing > pattern.width + 1e-9:
        raise DraperyError(f"anchor spacing {spec.anchor_spacing:g} m is larger than the panel "
                           f"({pattern.width:.3g} m wide)", ("anchors", "spacing"))

    u, v = pattern.nodes[:, 0], pattern.nodes[:, 1]
    sx = np.interp(v, s, xs)
    sz = np.interp(v, s, zs)
    snx = np.interp(v, s, nx)
    snz = np.interp(v, s, nz)
    pos = np.column_stack([sx + spec.offset * snx, spec.center_y - pattern.width / 2 + u,
                           sz + spec.offset * snz])
    # a wire between two nodes laid on either side of a convex edge (the crest, a bench lip) would
    # cut the corner through the rock: lift them until every wire clears the slope by the offset
    pos = _clear_profile(pos, np.column_stack([snx, np.zeros(len(snx)), snz]), pattern.links, x, z,
                         max(spec.offset, spec.node_radius))
    if clear_of is not None:
        pos = _clear_blocks(pos, np.column_stack([snx, np.zeros(len(snx)), snz]), pattern.links,
                            np.asarray(clear_of, dtype=np.float64).reshape(-1, 4),
                            spec.node_radius + spec.offset)

    # anchors along the top edge at the spacing, plus bolts (nearest nodes)
    top = pattern.top
    fixed = np.zeros(len(pos), bool)
    targets = np.arange(u[top].min(), u[top].max() + 1e-9, spec.anchor_spacing)
    for ut in targets:
        fixed[top[np.argmin(np.abs(u[top] - ut))]] = True
    fixed[top[-1]] = True
    for k, bolt in enumerate(spec.bolts):
        d = np.linalg.norm(pos - np.asarray(bolt, float), axis=1)
        if d.min() > 2 * spec.opening:
            raise DraperyError(f"bolt {k} at {list(bolt)} is not on the panel", ("bolts", k))
        fixed[int(np.argmin(d))] = True

    return add_mesh(builder, spec, pattern, pos, fixed)


def _profile_corners(x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """(K,2) the points of a sampled profile where its slope changes (its ends included)."""
    slope = np.diff(z) / np.diff(x)
    keep = np.concatenate([[True], np.abs(np.diff(slope)) > 1e-9, [True]])
    return np.column_stack([x[keep], z[keep]])


def _clearance(points: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Signed distance [m] of points (..., 2) (x, z) to the profile through corners (K,2): positive
    above it, negative below (in the rock)."""
    flat = points.reshape(-1, 2)
    a, ab = corners[:-1], np.diff(corners, axis=0)
    t = np.clip(((flat[:, None, :] - a[None]) * ab[None]).sum(-1) / (ab * ab).sum(-1)[None], 0.0, 1.0)
    dist = np.linalg.norm(flat[:, None, :] - (a[None] + t[..., None] * ab[None]), axis=-1).min(axis=1)
    below = flat[:, 1] < np.interp(flat[:, 0], corners[:, 0], corners[:, 1])
    return np.where(below, -dist, dist).reshape(points.shape[:-1])


def _clear_profile(pos: np.ndarray, normal: np.ndarray, links: np.ndarray, x: np.ndarray, z: np.ndarray,
                   gap: float, samples: int = 9, rounds: int = 200) -> np.ndarray:
    """Lift nodes along the slope normal until every wire between two nodes clears the slope's
    profile (x, z) by `gap` [m] (the lay is the same at every y): the chord of a wire laid across
    a convex edge otherwise passes under the corner. Each end is lifted by the deficit of the
    samples on its side, as _clear_blocks does."""
    corners = _profile_corners(x, z)
    pos = pos.copy()
    t = np.linspace(0.0, 1.0, samples)
    for _ in range(rounds):
        a, b = pos[links[:, 0]], pos[links[:, 1]]
        pts = a[:, None, :] + t[None, :, None] * (b - a)[:, None, :]
        deficit = np.maximum(gap - _clearance(pts[..., [0, 2]], corners), 0.0)
        worst = deficit.max(axis=1)
        if worst.max() <= 1e-6 * gap:
            break
        lift = np.zeros(len(pos))
        np.maximum.at(lift, links[:, 0], (deficit * (1.0 - t)[None, :]).max(axis=1))
        np.maximum.at(lift, links[:, 1], (deficit * t[None, :]).max(axis=1))
        pos += normal * (1.05 * lift + 1e-4 * gap * (lift > 0))[:, None]
    return pos


def _clear_blocks(pos: np.ndarray, normal: np.ndarray, links: np.ndarray, spheres: np.ndarray,
                  gap: float, samples: int = 9, rounds: int = 200) -> np.ndarray:
    """Lift nodes along the slope normal until every node and every wire between two nodes
    clears every block sphere by `gap` [m]: the panel then passes in front of (over) a block lying
    against the slope, which ends up behind the mesh, and no wire starts inside a block (blocks
    touch the wires along their length, tdem.wire_contacts)."""
    pos = pos.copy()
    centres, radii = spheres[:, :3], spheres[:, 3]
    reach = radii + gap
    # only the wires that can come near a block (a node lifts by at most the block's diameter)
    span = np.linalg.norm(pos[links[:, 1]] - pos[links[:, 0]], axis=1)
    near = np.zeros(len(links), bool)
    for c, r in zip(centres, reach):
        d = np.minimum(np.linalg.norm(pos[links[:, 0]] - c, axis=1), np.linalg.norm(pos[links[:, 1]] - c, axis=1))
        near |= d < 2 * r + span + gap
    links = links[near]
    if len(links) == 0:  # no block near the panel
        return pos
    t = np.linspace(0.0, 1.0, samples)
    for _ in range(rounds):
        a, b = pos[links[:, 0]], pos[links[:, 1]]
        pts = a[:, None, :] + t[None, :, None] * (b - a)[:, None, :]  # (L, samples, 3)
        deficit = np.zeros(pts.shape[:2])
        for c, r in zip(centres, reach):
            deficit = np.maximum(deficit, r - np.linalg.norm(pts - c, axis=2))
        worst = deficit.max(axis=1)
        if worst.max() <= 1e-9:
            break
        # lift each end by the deficit of the samples on its side of the wire, and a little more
        # so that the iteration ends
        side_a = (deficit * (1.0 - t)[None, :]).max(axis=1)
        side_b = (deficit * t[None, :]).max(axis=1)
        lift = np.zeros(len(pos))
        np.maximum.at(lift, links[:, 0], np.where(worst > 0, side_a, 0.0))
        np.maximum.at(lift, links[:, 1], np.where(worst > 0, side_b, 0.0))
        pos += normal * (1.05 * lift + 1e-4 * (lift > 0))[:, None]
    return pos


def add_mesh(builder: ModelBuilder, spec: DraperySpec, pattern: MeshPattern, pos: np.ndarray,
             fixed: np.ndarray) -> Drapery:
    """Add the nodes (at pos (N,3) [m], `fixed` ones anchored) and wires of `pattern`: node masses
    lumped from the wires (a twist is two wires of steel), the links' curves by spec.wire_model
    (tdem.wire_models), the selvedge of its own wire and the top rope (if spec has one) as
    straight wires of their own curves."""
    if spec.top_rope is not None:
        pattern = with_top_rope(pattern)
    model = spec.wire_model
    if model.type not in WIRE_MODELS:
        raise DraperyError(f"unknown wire model {model.type!r}", ("wire_model", "type"))
    # each kind of link: the wire it is made of and how many of them (twists hold two)
    selvedge = spec.selvedge or spec.wire
    made_of = {SINGLE: (spec.wire, 1.0), TWIST: (spec.wire, 2.0), SELVEDGE: (selvedge, 1.0),
               ROPE: (spec.top_rope or spec.wire, 1.0)}
    link_len = np.linalg.norm(pos[pattern.links[:, 1]] - pos[pattern.links[:, 0]], axis=1)
    area = np.zeros(len(link_len))
    dens = np.zeros(len(link_len))
    for kind_id, (wire_spec, n_sections) in made_of.items():
        sel = pattern.kind == kind_id
        area[sel] = wire_spec.area * n_sections
        dens[sel] = wire_spec.density
    link_mass = dens * area * link_len
    node_mass = np.zeros(len(pos))
    np.add.at(node_mass, pattern.links[:, 0], 0.5 * link_mass)
    np.add.at(node_mass, pattern.links[:, 1], 0.5 * link_mass)
    node_mass = np.maximum(node_mass, 1e-9)

    nodes = builder.add_nodes(f"{spec.group}_node", pos, spec.node_radius, node_mass, group=spec.group,
                              fixed=fixed)
    wires = np.zeros(len(pattern.links), np.int32)
    rupture = np.zeros(len(pattern.links))
    for kind_id, (wire_spec, n_sections) in made_of.items():
        sel = np.flatnonzero(pattern.kind == kind_id)
        if len(sel) == 0:
            continue
        pairs = nodes[pattern.links[sel]]
        if model.type == "two_sections":
            w, f = _two_sections_links(builder, spec, wire_spec, n_sections, kind_id, pairs,
                                       link_len, sel)
        elif model.type == "double_twist" or kind_id in (SELVEDGE, ROPE):
            w, f = _double_twist_links(builder, spec, wire_spec, kind_id, pairs, pattern, sel)
        else:
            w, f = _distorted_links(builder, spec, wire_spec, n_sections, pairs, sel, len(link_len))
        wires[sel], rupture[sel] = w, f
    return Drapery(nodes, nodes[fixed], wires, pattern.kind.copy(), pattern, rupture, pos)


def _two_sections_links(builder, spec, wire_spec, n_sections, kind_id, pairs, link_len, sel):
    """tdem's own model: twists of two sections at the wire's strains; slack as a force-free gap
    in the rest length l0 (1 + slack r) (r triangular on [0, 1], mode 0.5, one per link of the
    panel, link_len (all links) [m]) and the stiffness factor, neither on the top rope."""
    rest = link_len[sel].copy()
    if spec.slack > 0 and kind_id != ROPE:
        r = np.random.default_rng(spec.seed).triangular(0.0, 0.5, 1.0, size=len(link_len))
        rest = rest * (1 + spec.slack * r[sel])
    strain, force = wire_spec.force_curve(n_sections)
    factor = 1.0 if kind_id == ROPE else spec.stiffness_factor
    return builder.add_wires(pairs, builder.add_curve(strain, force), rest_length=rest,
                             stiffness_factor=factor), force[-1]


def _double_twist_links(builder, spec, wire_spec, kind_id, pairs, pattern, sel):
    """WirePM type 0: a twist keeps one section, its curve scaled (double_twist_curve) with k_h
    from its length in the flat panel; every other link has the wire's own curve."""
    strain, force = wire_spec.force_curve(1.0)
    if kind_id != TWIST:
        return builder.add_wires(pairs, builder.add_curve(strain, force)), force[-1]
    m = spec.wire_model
    flat = np.linalg.norm(np.diff(pattern.nodes[pattern.links[sel]], axis=1)[:, 0], axis=1)
    wires = np.zeros(len(sel), np.int32)
    rupture = np.zeros(len(sel))
    for length in np.unique(np.round(flat, 9)):
        here = np.flatnonzero(np.round(flat, 9) == length)
        ratio = double_twist_ratio(wire_spec.diameter, length, m.lambda_k, m.poisson)
        try:
            e, f, unload = double_twist_curve(strain, force, ratio, m.lambda_eps)
        except ValueError as exc:
            raise DraperyError(str(exc), ("wire_model", "lambda_eps")) from None
        wires[here] = builder.add_wires(pairs[here], builder.add_curve(e, f, unload))
        rupture[here] = f[-1]
    return wires, rupture


def _distorted_links(builder, spec, wire_spec, n_sections, pairs, sel, link_count):
    """WirePM type 2: each mesh link distorted by its own shift lambda_u r (one r per link of the
    panel's link_count, seeded), on its own curve (distorted_curve); twists of two sections of
    the wire."""
    m = spec.wire_model
    strain, force = wire_spec.force_curve(n_sections)
    shifts = distortion_shift(link_count, m.lambda_u, m.seed)[sel]
    curves = np.zeros(len(sel), np.int32)
    for k, shift in enumerate(shifts):
        curves[k] = builder.add_curve(*distorted_curve(strain, force, float(shift), m.lambda_f))
    return builder.add_wires(pairs, curves), force[-1]
