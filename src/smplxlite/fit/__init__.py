"""Body fitting (DESIGN §1, stage 8): the multi-stage fit of a body model to an action's 3D and 2D keypoints."""

from smplxlite.fit.body_fit import BodyFit, FitError, FitSettings, fit_action, fit_sequence
from smplxlite.fit.keypoint_model import JointGroups, joint_groups, keypoint_body_model

__all__ = ["BodyFit", "FitError", "FitSettings", "JointGroups", "fit_action", "fit_sequence", "joint_groups", "keypoint_body_model"]
