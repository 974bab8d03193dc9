"""Ray casting through Embree (`open3d.t.geometry.RaycastingScene`): nearest hits with face ids and barycentrics,
and shadow rays. Rays come from `smplxlite.geometry.camera_rays`: world coordinates, metres, unit directions."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
