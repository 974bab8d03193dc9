"""Calibration of the rig (stage 1): ChArUco detection, intrinsics, extrinsics and a joint bundle adjustment, or the
import of a given calibration."""

from smplxlite.calibration.charuco import (
    CalibrationError,
    CalibrationResult,
    CalibrationSettings,
    FloorView,
    calibrate_rig,
    detect_corners,
)
from smplxlite.calibration.session import calibrate_session, calibrate_to_files, import_calibration, write_calibration

__all__ = [
    "CalibrationError",
    "CalibrationResult",
    "CalibrationSettings",
    "FloorView",
    "calibrate_rig",
    "calibrate_session",
    "calibrate_to_files",
    "detect_corners",
    "import_calibration",
    "write_calibration",
]
