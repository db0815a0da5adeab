"""The flat test panel of a scenario's drapery mesh, for the uniaxial tensile test (numpy only).

A rectangle of the scenario's mesh (pattern, opening, mesh height, twist length, wire and selvedge,
slack with its seed, initial stiffness factor) lies flat in the plane z = 0, panel coordinates
(u, v) on (x, y). Its nodes on one edge are clamped, those on the opposite edge are the pulled
clamp; tdem.panel_test pulls them apart and reads the force per metre of width, as a panel test
of EN 10223-3 does.

Directions: 'along' pulls along v, the panel's fall line (the direction of a hexagonal mesh's
twists); 'across' pulls along u.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from tdem.model import Model

from .builder import ModelBuilder
from .compile import drapery_spec
from .drapery import DraperySpec, add_mesh
from .geometry.mesh_patterns import PATTERNS
from .scenario import Scenario

DIRECTIONS = ("along", "across")

# The test panel has the mesh's real node masses and no gravity, as in a test frame; it is pulled
# slowly from rest (tdem.panel_test.pull) with the nodes damped as in YADE's net tensile example
# (examples/WireMatPM/wiretensiltest.py: NewtonIntegrator damping 0.5).
TEST_DAMPING = 0.5


@dataclass
class TensilePanel:
    """A test panel ready to pull.

    model: the Model (zero gravity); clamped: node bodies held fixed; pulled: node
    bodies of the moving clamp (fixed in the model; the pull drives them); direction (3,): unit
    vector of the pull; length: clamp-to-clamp distance [m]; width: the width the clamp force is
    divided by [m] (see tributary_width); wire_count: wires of the panel; spec: the mesh.
    """

    model: Model
    clamped: np.ndarray
    pulled: np.ndarray
    direction: np.ndarray
    length: float
    width: float
    wire_count: int
    spec: DraperySpec


def tributary_width(across: np.ndarray) -> float:
    """Width [m] carried by clamp nodes at positions `across` (along the clamp edge): their extent
    plus one mean spacing, each node carrying an equal share. A square mesh's n wires then carry n
    openings of width, as curve_units: force_per_width assumes, and a wide panel tends to the
    nominal force per metre whatever its edges."""
    x = np.unique(np.round(np.asarray(across, dtype=np.float64), 9))
    if len(x) < 2:
        raise ValueError("a clamp needs at least two nodes across the pull")
    extent = float(x[-1] - x[0])
    return extent * len(x) / (len(x) - 1)


def tensile_panel(scenario: Scenario, width: float = 1.0, length: float | None = None,
                  direction: str = "along", local_damping: float = TEST_DAMPING) -> TensilePanel:
    """Build the flat test panel of the scenario's drapery mesh: `width` [m] across the pull by
    `length` [m] along it (default 0.5 m, or 2.5 openings for a coarse mesh, so that rows of free
    nodes lie between the clamps), pulled `direction` ('along' the fall line or 'across' it).
    local_damping of the nodes [-] (default TEST_DAMPING, YADE's example's).

    Raises a ScenarioError when the scenario has no drapery or its mesh does not fit the panel."""
    if direction not in DIRECTIONS:
        raise ValueError(f"direction must be one of {DIRECTIONS}, got {direction!r}")
    spec = drapery_spec(scenario)
    if length is None:
        length = max(0.5, 2.5 * spec.opening)
    # the mesh alone: a top rope is not part of a panel test (pulled across, it would run along
    # the pull and carry the load itself)
    spec = dataclasses.replace(spec, top_rope=None)
    pull_axis = 1 if direction == "along" else 0  # v or u
    size_u, size_v = (width, length) if direction == "along" else (length, width)
    kwargs = {}
    if spec.pattern == "hexagonal":
        kwargs = dict(mesh_height=spec.mesh_height, twist_length=spec.twist_length)
    try:
        pattern = PATTERNS[spec.pattern](size_u, size_v, spec.opening, **kwargs)
    except ValueError as exc:
        raise scenario.error(("drapery", "opening"), f"{exc} (the test panel is {width:g} m wide "
                             f"and {length:g} m long)") from None
    along = pattern.nodes[:, pull_axis]
    clamped = along <= along.min() + 1e-9
    pulled = along >= along.max() - 1e-9
    if np.all(clamped | pulled):
        raise scenario.error(("drapery", "opening"), f"the test panel ({length:g} m long) has no "
                             f"node between its clamps: make it longer than two meshes")
    pos = np.column_stack([pattern.nodes, np.zeros(len(pattern.nodes))])

    b = ModelBuilder()
    b.set_gravity([0.0, 0.0, 0.0])
    b.add_group(spec.group, local_damping=local_damping)
    mesh = add_mesh(b, spec, pattern, pos, clamped | pulled)
    unit = np.zeros(3)
    unit[pull_axis] = 1.0
    return TensilePanel(model=b.finalize(), clamped=mesh.nodes[clamped], pulled=mesh.nodes[pulled],
                        direction=unit, length=float(np.ptp(along)),
                        width=tributary_width(pattern.nodes[pulled, 1 - pull_axis]),
                        wire_count=len(mesh.wires), spec=spec)

