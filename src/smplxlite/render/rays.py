"""Camera rays with OpenCV distortion, and ray casting through Embree (`open3d.t.geometry.RaycastingScene`).

Pixel coordinates follow OpenCV: the centre of pixel (column u, row v) is at (u, v). Rays are in world coordinates,
metres, with unit directions.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from smplxlite.io.cameras import Camera

# Undistortion iterates OpenCV's fixed point to this accuracy; the default 5 iterations leave up to a pixel of error
# at the image corners of wide lenses.
_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12)


def look_at(position, target, K: np.ndarray, width: int, height: int, up=(0.0, 1.0, 0.0), dist=None,
            role: str = "rgb") -> Camera:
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
    return Camera(K=K, R=R, t=-R @ position, dist=np.zeros(5) if dist is None else dist, width=width, height=height, role=role)


def intrinsics(width: int, height: int, horizontal_fov_degrees: float) -> np.ndarray:
    """(3, 3) K of a centred pinhole with square pixels and the given horizontal field of view."""
    focal = 0.5 * width / np.tan(np.radians(horizontal_fov_degrees) / 2)
    return np.array([[focal, 0.0, (width - 1) / 2], [0.0, focal, (height - 1) / 2], [0.0, 0.0, 1.0]])


def pixel_grid(width: int, height: int) -> np.ndarray:
    """(height * width, 2) pixel centres (u, v), row by row."""
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    return np.stack([u.ravel(), v.ravel()], axis=1)


def undistort_pixels(camera: Camera, pixels: np.ndarray) -> np.ndarray:
    """pixels: (P, 2) distorted pixel coordinates; returns (P, 2) normalised image coordinates (x/z, y/z)."""
    pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 1, 2)
    if not np.any(camera.dist):
        normalised = (pixels.reshape(-1, 2) - camera.K[:2, 2]) @ np.linalg.inv(camera.K[:2, :2]).T
        return normalised
    return cv2.undistortPoints(pixels, camera.K, camera.dist, R=None, P=None, criteria=_UNDISTORT_CRITERIA).reshape(-1, 2)


def camera_rays(camera: Camera, pixels: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """World rays through pixels (P, 2) (default: every pixel, row by row): origins (P, 3) at the camera centre and
    unit directions (P, 3)."""
    pixels = pixel_grid(camera.width, camera.height) if pixels is None else pixels
    normalised = undistort_pixels(camera, pixels)
    directions = np.concatenate([normalised, np.ones((len(normalised), 1))], axis=1) @ camera.R  # R^T d, row-wise
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    return np.broadcast_to(camera.centre, directions.shape).copy(), directions


@dataclass
class Hits:
    """Ray casting results for P rays. triangle: (P,) face id, -1 where the ray hits nothing; geometry: (P,) id of
    the mesh hit (order of `RayScene.add`), -1 on a miss; barycentrics: (P, 3) weights of the face's three vertices;
    distance: (P,) metres along the ray, inf on a miss; normal: (P, 3) unit face normal (zero on a miss)."""

    triangle: np.ndarray
    geometry: np.ndarray
    barycentrics: np.ndarray
    distance: np.ndarray
    normal: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        return self.triangle >= 0


class RayScene:
    """Triangle meshes in one Embree scene; rays return the nearest hit with its face and barycentrics.

    Embree's (u, v) hit coordinates weigh the face's vertices as (1 - u - v, u, v)."""

    def __init__(self):
        import open3d as o3d

        self._o3d = o3d
        self._scene = o3d.t.geometry.RaycastingScene()
        self.face_offsets: list[int] = []

    def add(self, vertices: np.ndarray, faces: np.ndarray) -> int:
        """Add a mesh: vertices (N, 3) metres, faces (F, 3); returns its geometry id."""
        o3d = self._o3d
        geometry = self._scene.add_triangles(
            o3d.core.Tensor(np.ascontiguousarray(vertices, dtype=np.float32)),
            o3d.core.Tensor(np.ascontiguousarray(faces, dtype=np.uint32)),
        )
        self.face_offsets.append(len(faces))
        return int(geometry)

    def cast(self, origins: np.ndarray, directions: np.ndarray) -> Hits:
        """Nearest hits of rays (P, 3) origins and (P, 3) unit directions."""
        rays = np.ascontiguousarray(np.concatenate([origins, directions], axis=1), dtype=np.float32)
        result = self._scene.cast_rays(self._o3d.core.Tensor(rays))
        distance = result["t_hit"].numpy().astype(np.float64)
        hit = np.isfinite(distance)
        triangle = np.where(hit, result["primitive_ids"].numpy().astype(np.int64), -1)
        geometry = np.where(hit, result["geometry_ids"].numpy().astype(np.int64), -1)
        uv = result["primitive_uvs"].numpy().astype(np.float64)
        barycentrics = np.where(hit[:, None], np.stack([1.0 - uv[:, 0] - uv[:, 1], uv[:, 0], uv[:, 1]], axis=1), 0.0)
        normal = np.where(hit[:, None], result["primitive_normals"].numpy().astype(np.float64), 0.0)
        return Hits(triangle, geometry, barycentrics, np.where(hit, distance, np.inf), normal)

    def occluded(self, origins: np.ndarray, directions: np.ndarray, max_distance: np.ndarray | float) -> np.ndarray:
        """(P,) bool: whether anything lies on each ray before max_distance (metres): shadow rays."""
        return self.cast(origins, directions).distance < max_distance
