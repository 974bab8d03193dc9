"""The calibrated camera: a pinhole with OpenCV's lens model, and its projection of world points.

Conventions (docs/architecture.md): metres, OpenCV camera axes (x right, y down, z forward), extrinsics map world to
camera, `x_cam = R @ x_world + t`, so the camera centre in the world is `-R.T @ t`; the centre of pixel (column u,
row v) is at (u, v). Distortion in OpenCV order (k1, k2, p1, p2[, k3[, k4, k5, k6]]).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from smplxlite.geometry.lens import coefficient_table, distort, undistort_pixels


@dataclass
class Camera:
    """One calibrated pinhole camera with OpenCV distortion.

    K: (3, 3) intrinsics in pixels; dist: (D,) OpenCV distortion coefficients; R: (3, 3) world-to-camera rotation;
    t: (3,) world-to-camera translation in metres; width, height: image size in pixels; role: 'rgb' or 'ir'.
    """

    K: np.ndarray
    R: np.ndarray = field(default_factory=lambda: np.eye(3))
    t: np.ndarray = field(default_factory=lambda: np.zeros(3))
    dist: np.ndarray = field(default_factory=lambda: np.zeros(5))
    width: int = 0
    height: int = 0
    role: str = "rgb"

    def __post_init__(self) -> None:
        self.K = np.asarray(self.K, dtype=np.float64).reshape(3, 3)
        self.R = np.asarray(self.R, dtype=np.float64).reshape(3, 3)
        self.t = np.asarray(self.t, dtype=np.float64).reshape(3)
        self.dist = np.asarray(self.dist, dtype=np.float64).reshape(-1)
        self.width, self.height = int(self.width), int(self.height)

    @property
    def centre(self) -> np.ndarray:
        """(3,) camera centre in world coordinates, metres."""
        return -self.R.T @ self.t

    @property
    def projection(self) -> np.ndarray:
        """(3, 4) projection matrix K [R | t] (ignores distortion)."""
        return self.K @ np.hstack([self.R, self.t[:, None]])

    def world_to_camera(self, points: np.ndarray) -> np.ndarray:
        """points: (N, 3) world points in metres; returns (N, 3) points in camera coordinates."""
        return np.asarray(points, dtype=np.float64) @ self.R.T + self.t

    def project(self, points: np.ndarray) -> np.ndarray:
        """points: (N, 3) world points in metres; returns (N, 2) distorted pixel coordinates."""
        return project_many([self], np.asarray(points, dtype=np.float64).reshape(-1, 3))[0][0]

    def undistort(self, pixels: np.ndarray) -> np.ndarray:
        """pixels: (P, 2) distorted pixel coordinates; returns (P, 2) normalised image coordinates (x/z, y/z)."""
        return undistort_pixels(self.K, self.dist, pixels)


def project_many(cameras: list[Camera], points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """points: (M, 3) world metres; returns distorted pixels (C, M, 2) and depths (C, M) in each of the C cameras,
    vectorised over cameras."""
    rotation = np.stack([camera.R for camera in cameras])
    translation = np.stack([camera.t for camera in cameras])
    camera_points = np.einsum("cij,mj->cmi", rotation, np.asarray(points, dtype=np.float64)) + translation[:, None]
    depth = camera_points[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        x, y = camera_points[..., 0] / depth, camera_points[..., 1] / depth
    x, y = distort(x, y, distortion_table(cameras)[:, :, None])
    K = np.stack([camera.K for camera in cameras])[:, :, :, None]
    pixels = np.stack([K[:, 0, 0] * x + K[:, 0, 1] * y + K[:, 0, 2], K[:, 1, 1] * y + K[:, 1, 2]], axis=-1)
    return pixels, depth


def distortion_table(cameras: list[Camera]) -> np.ndarray:
    """(8, C) distortion coefficients k1, k2, p1, p2, k3, k4, k5, k6 per camera, zeros where not given."""
    return coefficient_table([camera.dist for camera in cameras])


def look_at(
    position, target, K: np.ndarray, width: int, height: int, up=(0.0, 1.0, 0.0), dist=None, role: str = "rgb"
) -> Camera:
    """A camera at `position` (3,) looking at `target` (3,) (world metres, `up` the world's up direction), with
    intrinsics K (3, 3) and OpenCV distortion `dist` (None: none)."""
    position, target, up = (np.asarray(x, dtype=np.float64) for x in (position, target, up))
    forward = (target - position) / np.linalg.norm(target - position)
    right = np.cross(forward, up)
    if np.linalg.norm(right) < 1e-9:
        raise ValueError("look_at: the viewing direction is parallel to up")
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    R = np.stack([right, down, forward])
    return Camera(
        K=K, R=R, t=-R @ position, dist=np.zeros(5) if dist is None else dist, width=width, height=height, role=role
    )


def intrinsics(width: int, height: int, horizontal_fov_degrees: float) -> np.ndarray:
    """(3, 3) K of a centred pinhole with square pixels and the given horizontal field of view."""
    focal = 0.5 * width / np.tan(np.radians(horizontal_fov_degrees) / 2)
    return np.array([[focal, 0.0, (width - 1) / 2], [0.0, focal, (height - 1) / 2], [0.0, 0.0, 1.0]])
