"""Texture-guided correspondence between a subject's frames (`avatar.texture_alignment`, docs/avatar.md).

A Lite-D fit places each vertex on the frame's surface by closest points (stage 10), which say nothing about where
along the surface a vertex lies: from frame to frame the vertices slide over the cloth, and the Lite-D texture, made
on the fit, slides with them. The mean of such textures is blurred, and a frame's texture differs from the mean by
its slide, which no pose predicts. Here each frame's texture is aligned to the subject's mean texture by optical flow
in the Lite model's UV layout (OpenCV's DIS flow, within each UV island), and the frame's vertices are moved along its
own rest-pose surface by the same flow: the texel at UV u then shows the material that the mean shows at u, and the
vertex at u lies where that material lies. The surface and what it shows are the frame's own; only the
correspondence changes.
"""

from __future__ import annotations

import cv2
import numpy as np

from smplxlite.mesh import island_taps, rasterize_uv, texel_islands, uv_islands, uv_pixels, vertex_uv_pairs

_LUMA = np.array([0.299, 0.587, 0.114], np.float32)


class UVFlowAligner:
    """Optical flow between textures of one UV layout (uvs (T, 2), uv_faces (F, 3), faces (F, 3)) at size x size,
    and what it moves: textures, their seen masks and the mesh's vertices. `max_shift` bounds a flow vector, in
    texels; a flow that leaves its texel's UV island (`smplxlite.mesh.uv_islands`) is dropped (the island next to it
    in UV lies elsewhere on the body)."""

    def __init__(self, uvs: np.ndarray, uv_faces: np.ndarray, faces: np.ndarray, size: int, max_shift: float):
        self.size, self.max_shift = size, max_shift
        self.faces = np.asarray(faces, np.int64)
        raster = rasterize_uv(np.asarray(uvs), np.asarray(uv_faces), size)
        self.face, self.barycentrics, self.covered = raster.face, raster.barycentrics, raster.covered
        islands = uv_islands(uv_faces)
        self.island = texel_islands(raster, uv_faces, islands)
        pairs = vertex_uv_pairs(self.faces, uv_faces)
        self.pair_vertex, self.pair_island = pairs[:, 0], islands[pairs[:, 1]]
        self.pair_pixel = uv_pixels(np.asarray(uvs)[pairs[:, 1]], size).astype(np.float32)
        self._grid = np.meshgrid(np.arange(size, dtype=np.float32), np.arange(size, dtype=np.float32))
        self._dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)

    def flow(self, reference: np.ndarray, texture: np.ndarray) -> np.ndarray:
        """(S, S, 2) float32 texels: where in `texture` (S, S, 3, colours in [0, 1]) each texel's content in
        `reference` lies (x right, y down); 0 outside the islands, where it would leave its island or exceed
        `max_shift`."""
        flow = self._dis.calc(_gray(reference), _gray(texture), None)
        x, y = self._grid
        target_x = np.clip(np.rint(x + flow[..., 0]).astype(np.int64), 0, self.size - 1)
        target_y = np.clip(np.rint(y + flow[..., 1]).astype(np.int64), 0, self.size - 1)
        dropped = (self.island[target_y, target_x] != self.island) | ~self.covered
        dropped |= np.linalg.norm(flow, axis=-1) > self.max_shift
        flow[dropped] = 0.0
        return flow

    def warp(self, texture: np.ndarray, seen: np.ndarray, flow: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`texture` (S, S, 3) and its `seen` mask (S, S) bool read at each texel plus its `flow`."""
        x, y = self._grid
        map_x, map_y = x + flow[..., 0], y + flow[..., 1]
        warped = cv2.remap(texture.astype(np.float32), map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        warped_seen = cv2.remap(seen.astype(np.uint8), map_x, map_y, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
        return warped, warped_seen > 0

    def move_vertices(self, vertices: np.ndarray, flow: np.ndarray) -> np.ndarray:
        """(N, 3) each vertex of the mesh `vertices` (N, 3) moved along the same mesh by the flow at its UV: by the
        difference of the mesh's points at its UV plus the flow and at its UV, both read bilinearly from the texels
        of its own island (so that no flow moves no vertex); a seam vertex's UVs averaged, a vertex whose UVs find no
        texel of their island kept where it is."""
        vertices = np.asarray(vertices, np.float64)
        points = self.raster_points(vertices)
        shift = np.stack([_bilinear(flow[..., k], self.pair_pixel) for k in range(2)], -1)
        at_target, reached_target = self._island_bilinear(points, self.pair_pixel + shift)
        at_uv, reached_uv = self._island_bilinear(points, self.pair_pixel)
        reached = reached_target & reached_uv
        moved_sum, count = np.zeros_like(vertices), np.zeros(len(vertices))
        np.add.at(moved_sum, self.pair_vertex[reached], (at_target - at_uv)[reached])
        np.add.at(count, self.pair_vertex[reached], 1)
        return vertices + moved_sum / np.maximum(count, 1)[:, None]

    def _island_bilinear(self, points: np.ndarray, pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """((P, 3), (P,) bool) `points` (S, S, 3) read bilinearly at `pixels` (P, 2) from the texels of each pair's
        island (`smplxlite.mesh.island_taps`); False where no tap is in it."""
        index, weight = island_taps(pixels, self.pair_island, self.island)
        values = (points.reshape(-1, 3)[index] * weight[..., None]).sum(1)
        return values, weight.sum(1) > 0

    def raster_points(self, vertices: np.ndarray) -> np.ndarray:
        """(S, S, 3) each covered texel's point on the mesh `vertices` (N, 3); 0 elsewhere."""
        corners = self.faces[np.maximum(self.face, 0)]
        points = (np.asarray(vertices)[corners] * self.barycentrics[..., None]).sum(2)
        return np.where(self.covered[..., None], points, 0.0)


def _gray(texture: np.ndarray) -> np.ndarray:
    return np.rint(255 * np.clip(np.asarray(texture, np.float32) @ _LUMA, 0, 1)).astype(np.uint8)


def _bilinear(image: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """(P,) `image` (S, S) float32 read bilinearly at `pixels` (P, 2) x, y."""
    values = cv2.remap(
        np.ascontiguousarray(image, np.float32), pixels[:, None, 0], pixels[:, None, 1], cv2.INTER_LINEAR
    )
    return values[:, 0]
