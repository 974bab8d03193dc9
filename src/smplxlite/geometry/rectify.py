"""Rectification of a calibrated stereo pair side by side (OpenCV's stereoRectify): the rectified left camera,
the baseline, and the remap tables that undistort and rectify both images."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from smplxlite.errors import SmplxliteError
from smplxlite.geometry.camera import Camera


class RectificationError(SmplxliteError):
    """Two cameras that cannot be rectified as a pair; the message names the pair."""


@dataclass
class Rectification:
    """A rectified pair: rectified left camera (pinhole, no distortion, world-to-camera pose), baseline (metres),
    and the remap tables ((x, y) of the left image, (x, y) of the right) of both images."""

    camera: Camera
    baseline: float
    maps: tuple


def rectify_pair(left: Camera, right: Camera, name: str = "pair") -> Rectification:
    """Rectification of two calibrated cameras whose baseline runs along the left camera's x axis."""
    rotation = right.R @ left.R.T
    translation = right.t - rotation @ left.t
    baseline = float(np.linalg.norm(translation))
    if baseline < 1e-3:
        raise RectificationError(
            f"stereo pair {name}: the cameras are {baseline * 1000:.2f} mm apart; not a stereo pair"
        )
    if abs(translation[0]) < 0.7 * baseline:
        raise RectificationError(
            f"stereo pair {name}: the baseline does not run along the left camera's x axis "
            f"(t = {np.round(translation, 4).tolist()}); not rectifiable side by side"
        )
    angle = np.degrees(np.arccos(np.clip((np.trace(rotation) - 1) / 2, -1, 1)))
    if angle > 30:
        raise RectificationError(
            f"stereo pair {name}: the cameras' axes differ by {angle:.1f} degrees; not rectifiable"
        )
    if (left.width, left.height) != (right.width, right.height):
        raise RectificationError(
            f"stereo pair {name}: image sizes differ ({left.width}x{left.height} vs {right.width}x{right.height})"
        )
    size = (left.width, left.height)
    r1, r2, p1, p2, *_ = cv2.stereoRectify(
        left.K,
        left.dist,
        right.K,
        right.dist,
        size,
        rotation,
        translation.reshape(3, 1),
        flags=cv2.CALIB_ZERO_DISPARITY,
        alpha=0,
    )
    maps = tuple(
        cv2.initUndistortRectifyMap(c.K, c.dist, r, p, size, cv2.CV_32FC1)
        for c, r, p in ((left, r1, p1), (right, r2, p2))
    )
    rectified = Camera(
        K=p1[:3, :3], R=r1 @ left.R, t=r1 @ left.t, dist=np.zeros(5), width=left.width, height=left.height, role="ir"
    )
    return Rectification(rectified, float(-p2[0, 3] / p2[0, 0]), maps)
