"""The first texture of a mesh: visibility-aware blending of the RGB views into its UV layout.

Each covered texel's surface point is projected into every view; it takes that view's colour (bilinear) where the
mesh's own depth map says the point is the nearest surface at all four pixels of the lookup, where the four pixels
lie inside the view's eroded foreground mask, and where the surface faces the camera. Views are weighted by
cos(angle)^angle_power * (f / z)^2: head-on views and views that see the surface at more pixels per metre count
more. Covered texels that no view sees are filled from their neighbours within the island.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smplxlite.geometry import Camera, camera_rays, project_many
from smplxlite.mesh import UVRaster, fill_holes, vertex_normals


@dataclass
class View:
    """One RGB view of a frame. image: (H, W, 3) float32 in [0, 1]; mask: (H, W) bool foreground (the segmentation
    stage's); background: (H, W, 3) the camera's background plate (what the evaluation composites renders over;
    zeros when not given)."""

    name: str
    camera: Camera
    image: np.ndarray
    mask: np.ndarray
    background: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.background is None:
            self.background = np.zeros_like(self.image)


@dataclass
class Blend:
    """texture: (S, S, 3) float32; weight: (S, S) summed view weights (0: seen by no view)."""

    texture: np.ndarray
    weight: np.ndarray

    @property
    def seen(self) -> np.ndarray:
        return self.weight > 0


def depth_map(scene, camera: Camera, rays=None) -> np.ndarray:
    """(H, W) z of the nearest surface of a `RayScene` in camera coordinates, metres, inf where none."""
    origins, directions = camera_rays(camera) if rays is None else rays
    hits = scene.cast(origins, directions)
    return np.where(hits.hit, hits.distance * (directions @ camera.R[2]), np.inf).reshape(camera.height, camera.width)


def blend_views(
    vertices: np.ndarray,
    faces: np.ndarray,
    raster: UVRaster,
    views: list[View],
    angle_power: float,
    min_cosine: float,
    depth_tolerance: float,
    mask_erosion: int,
) -> Blend:
    """Blend `views` into the texels of `raster` (the UV raster of the mesh's layout) of the mesh (vertices (N, 3)
    metres, faces (F, 3)). depth_tolerance: metres a point may lie behind the depth map and still count as seen;
    mask_erosion: pixels the foreground masks are eroded by, so that no background colour at the silhouette is
    blended in; min_cosine: the most grazing view angle accepted."""
    import cv2

    from smplxlite.render.raycast import RayScene

    size = raster.face.shape[0]
    covered = raster.covered
    points = raster.surface_points(vertices, faces)
    normals = raster.surface_points(vertex_normals(vertices, faces), faces)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True).clip(1e-12)
    scene = RayScene()
    scene.add(vertices, faces)
    total = np.zeros((len(points), 3))
    weight = np.zeros(len(points))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * mask_erosion + 1,) * 2)
    for view in views:
        camera = view.camera
        mask = view.mask.astype(np.uint8)
        if mask_erosion > 0:
            mask = cv2.erode(mask, kernel)
        depth = depth_map(scene, camera)
        pixels, z = (array[0] for array in project_many([camera], points))
        to_camera = camera.centre - points
        distance = np.linalg.norm(to_camera, axis=1)
        cosine = (normals * to_camera).sum(1) / distance.clip(1e-12)
        x0, y0 = np.floor(pixels[:, 0]), np.floor(pixels[:, 1])
        inside = (z > 0) & (cosine > min_cosine) & (x0 >= 0) & (y0 >= 0)
        inside &= (x0 < camera.width - 1) & (y0 < camera.height - 1)
        ids = np.flatnonzero(inside)
        xi, yi = x0[ids].astype(np.int64), y0[ids].astype(np.int64)
        seen = np.ones(len(ids), dtype=bool)
        for dy in (0, 1):
            for dx in (0, 1):
                seen &= (z[ids] <= depth[yi + dy, xi + dx] + depth_tolerance) & (mask[yi + dy, xi + dx] > 0)
        ids, xi, yi = ids[seen], xi[seen], yi[seen]
        fx, fy = (pixels[ids, 0] - xi)[:, None], (pixels[ids, 1] - yi)[:, None]
        image = view.image
        colour = (image[yi, xi] * (1 - fx) + image[yi, xi + 1] * fx) * (1 - fy) + (
            image[yi + 1, xi] * (1 - fx) + image[yi + 1, xi + 1] * fx
        ) * fy
        w = cosine[ids] ** angle_power * (camera.K[0, 0] / z[ids]) ** 2
        total[ids] += w[:, None] * colour
        weight[ids] += w
    texture = np.zeros((size, size, 3), dtype=np.float32)
    texture[covered] = total / weight.clip(1e-20)[:, None]
    weights = np.zeros((size, size))
    weights[covered] = weight
    texture = fill_holes(texture, weights > 0, covered)
    return Blend(texture.astype(np.float32), weights)
