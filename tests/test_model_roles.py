"""Every Model field has a role (tdem.model.FIELD_ROLES), and the checks derived from the roles
say what they should: a layout change needs a new World, a parameter change does not."""

import dataclasses

import numpy as np

from tdem import batch, reparam
from tdem.model import FIELD_ROLES, ROLES, Model, fields_with


def test_every_model_field_has_a_role():
    names = [f.name for f in dataclasses.fields(Model)]
    missing = [n for n in names if n not in FIELD_ROLES]
    assert not missing, f"give these Model fields a role in tdem.model.FIELD_ROLES: {missing}"
    assert not set(FIELD_ROLES) - set(names)
    assert {r for r, _ in FIELD_ROLES.values()} <= set(ROLES)


def test_derived_checks():
    from dsl import ModelBuilder

    def model(radius=0.1, mass_scale=1.0, z=1.0, floor=0.0):
        b = ModelBuilder()
        b.add_group("block")
        b.add_group("slope")
        b.set_contact("block", "slope", kn=1e6, kt_over_kn=0.3, friction_deg=30)
        b.add_facets(np.array([[-1, -1, floor], [1, -1, floor], [0, 1, floor]]), np.array([[0, 1, 2]]), "slope")
        b.add_sphere("ball", radius, density=2650 * mass_scale, position=[0, 0, z], group="block")
        return b.finalize()

    a = model()
    assert reparam.geometry_difference(a, model(mass_scale=2.0, z=2.0)) is None  # parameter, initial
    assert reparam.geometry_difference(a, model(radius=0.2)) == "sphere_radius"  # geometry
    assert reparam.geometry_difference(a, model(floor=0.5)) == "vertices"  # layout
    assert batch.same_world(a, model(radius=0.2, z=3.0))  # bodies differ, the world is shared
    assert not batch.same_world(a, model(floor=0.5))
    assert "vertices" in fields_with("layout") and "body_position" in fields_with("initial")
