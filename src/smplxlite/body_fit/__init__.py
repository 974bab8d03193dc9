"""The body fit (stage 8): the multi-stage fit of a body model to an action's 3D and 2D keypoints."""

from smplxlite.body_fit.fit import (
    BodyFit,
    BodyFitError,
    BodyFitSettings,
    fit_action,
    fit_sequence,
    fit_subject_shape,
)
from smplxlite.body_fit.keypoint_model import JointGroups, joint_groups, keypoint_body_model

__all__ = [
    "BodyFit",
    "BodyFitError",
    "BodyFitSettings",
    "JointGroups",
    "fit_action",
    "fit_sequence",
    "fit_subject_shape",
    "joint_groups",
    "keypoint_body_model",
]
