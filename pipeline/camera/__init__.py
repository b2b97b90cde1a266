"""Lens models (docs/conventions.md): five projections plus the additional parameters A, B, C."""

from pipeline.camera.additional import GROUPS, PAPER_LENS, PARAM_INDEX, PARAM_NAMES, PARAM_UNITS
from pipeline.camera.collinearity import (
    object_to_camera,
    project_object,
    project_object_with_jacobians,
)
from pipeline.camera.frames import (
    EXTERIOR_NAMES,
    angles_from_matrix,
    gon_to_rad,
    image_centre_px,
    image_mm_to_pixel,
    pixel_to_image_mm,
    rad_to_gon,
    rotation_matrix,
)
from pipeline.camera.model import (
    Camera,
    incidence_angle,
    nominal_camera,
    parameter_vector,
    project,
    project_with_jacobians,
    unproject,
)
from pipeline.camera.projections import PROJECTIONS, get_projection

MODEL_NAMES = tuple(PROJECTIONS)

__all__ = [
    "EXTERIOR_NAMES", "GROUPS", "MODEL_NAMES", "PAPER_LENS", "PARAM_INDEX", "PARAM_NAMES",
    "PARAM_UNITS", "PROJECTIONS",
    "Camera", "angles_from_matrix", "get_projection", "gon_to_rad", "image_centre_px",
    "image_mm_to_pixel", "incidence_angle", "nominal_camera", "object_to_camera",
    "parameter_vector", "pixel_to_image_mm", "project", "project_object",
    "project_object_with_jacobians", "project_with_jacobians", "rad_to_gon", "rotation_matrix",
    "unproject",
]
