"""Body models: the model file (docs/architecture.md), SMPL-X linear blend skinning in torch, converters (SMPL-X,
anny)."""

from smplxlite.body.lbs import LBS, LBSOutput, axis_angle_to_matrix, matrix_to_axis_angle
from smplxlite.body.model import REGION_NAMES, BodyModel, BodyModelError, load_body_model, save_body_model

__all__ = [
    "LBS",
    "LBSOutput",
    "REGION_NAMES",
    "BodyModel",
    "BodyModelError",
    "axis_angle_to_matrix",
    "load_body_model",
    "matrix_to_axis_angle",
    "save_body_model",
]
