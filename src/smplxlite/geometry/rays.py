"""Pixels and the world rays through them; the depth map of a rectified (distortion-free) camera back to points."""

from __future__ import annotations

import numpy as np

from smplxlite.geometry.camera import Camera


def pixel_grid(width: int, height: int) -> np.ndarray:
    """(height * width, 2) pixel centres (u, v), row by row."""
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    return np.stack([u.ravel(), v.ravel()], axis=1)


def camera_rays(camera: Camera, pixels: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """World rays through pixels (P, 2) (default: every pixel, row by row): origins (P, 3) at the camera centre and
    unit directions (P, 3)."""
    pixels = pixel_grid(camera.width, camera.height) if pixels is None else pixels
    normalised = camera.undistort(pixels)
    directions = np.concatenate([normalised, np.ones((len(normalised), 1))], axis=1) @ camera.R  # R^T d, row-wise
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    return np.broadcast_to(camera.centre, directions.shape).copy(), directions


def depth_to_points(depth: np.ndarray, camera: Camera) -> np.ndarray:
    """World points (P, 3) of the valid (> 0) pixels of a depth map (H, W), metres along the axis of a pinhole camera
    without distortion (a rectified camera), row by row."""
    if np.any(camera.dist):
        raise ValueError("depth_to_points: the camera has lens distortion; depth maps live in rectified cameras")
    pixels = pixel_grid(camera.width, camera.height)
    z = depth.reshape(-1).astype(np.float64)
    valid = z > 0
    normalised = (pixels[valid] - camera.K[:2, 2]) / np.diag(camera.K)[:2]
    local = np.c_[normalised * z[valid, None], z[valid]]
    return (local - camera.t) @ camera.R
