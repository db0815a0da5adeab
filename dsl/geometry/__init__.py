"""Geometry generation for scenarios (numpy only): slopes, clumps, rotations."""

from .clumps import (ClumpShape, MassProperties, box, clump, principal_frame, sphere,
                     union_mass_properties)
from .rotations import (matrix_from_quat, quat_from_euler_xyz_deg, quat_from_matrix,
                        quat_multiply)
from .slopes import (facets_from_arrays, highwall, incline, load_mesh_file, transform_vertices)

__all__ = [
    "ClumpShape", "MassProperties", "box", "clump", "principal_frame", "sphere",
    "union_mass_properties", "matrix_from_quat", "quat_from_euler_xyz_deg", "quat_from_matrix",
    "quat_multiply", "facets_from_arrays", "highwall", "incline", "load_mesh_file",
    "transform_vertices",
]
