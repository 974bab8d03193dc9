"""Body models: the model file (docs/architecture.md), SMPL-X linear blend skinning in torch, converters (SMPL-X,
anny)."""

from typing import TYPE_CHECKING

from smplxlite.body.model import REGION_NAMES, BodyModel, BodyModelError, load_body_model, save_body_model
from smplxlite.lazy import lazy_attributes

if TYPE_CHECKING:
    from smplxlite.body.lbs import LBS, LBSOutput, axis_angle_to_matrix, matrix_to_axis_angle

# skinning is in torch, imported where it is first used
__getattr__ = lazy_attributes(
    __name__, dict.fromkeys(("LBS", "LBSOutput", "axis_angle_to_matrix", "matrix_to_axis_angle"), "smplxlite.body.lbs")
)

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
