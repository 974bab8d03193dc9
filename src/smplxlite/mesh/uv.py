"""UV space: the rasteriser that maps each texel to its triangle and barycentrics, seam padding of texture islands,
and a per-triangle atlas for meshes that no chart builder can parametrise.

Texel (i, j) of a size x size map has its centre at uv ((j + 0.5) / size, 1 - (i + 0.5) / size): row 0 is the top
of the image, at v = 1 (OpenGL convention, the one `smplxlite.render.sample_texture` and OBJ files use).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class UVRaster:
    """The texels of a size x size map that a UV layout covers. face: (size, size) id of the face whose UV triangle
    holds the texel's centre, -1 where none does; barycentrics: (size, size, 3) weights of that face's corners."""

    face: np.ndarray
    barycentrics: np.ndarray

    @property
    def covered(self) -> np.ndarray:
        """(size, size) bool: texels inside an island."""
        return self.face >= 0

    def surface_points(self, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
        """(K, 3) the points on the mesh (vertices (N, 3), faces (F, 3)) of the K covered texels, in row-major
        order of `covered`."""
        covered = self.covered
        corners = faces[self.face[covered]]
        return (vertices[corners] * self.barycentrics[covered][..., None]).sum(1)


def rasterize_uv(uvs: np.ndarray, uv_faces: np.ndarray, size: int) -> UVRaster:
    """Rasterise a UV layout (uvs (T, 2), uv_faces (F, 3)) into a size x size grid of texel centres.

    Done by casting one ray per texel centre onto the UV triangles laid flat in Embree (`smplxlite.render.RayScene`),
    which handles millions of texels and degenerate triangles without a hand-written scan converter. Where islands
    overlap, the nearest hit wins (any one of them)."""
    from smplxlite.render.raycast import RayScene

    scene = RayScene()
    scene.add(np.c_[uvs, np.zeros(len(uvs))], uv_faces)
    rows, columns = np.meshgrid(np.arange(size), np.arange(size), indexing="ij")
    u, v = (columns.ravel() + 0.5) / size, 1.0 - (rows.ravel() + 0.5) / size
    hits = scene.cast(np.c_[u, v, np.ones_like(u)], np.tile([0.0, 0.0, -1.0], (len(u), 1)))
    return UVRaster(hits.triangle.reshape(size, size), hits.barycentrics.reshape(size, size, 3))


def uv_islands(uv_faces: np.ndarray) -> np.ndarray:
    """(T,) the island of each uv of a layout (uv_faces (F, 3), T = the uvs it indexes): the connected parts of its
    UV triangles. Two islands that lie side by side in UV are two, however close; texels are not asked."""
    from scipy import sparse
    from scipy.sparse.csgraph import connected_components

    uv_faces = np.asarray(uv_faces, np.int64)
    count = int(uv_faces.max()) + 1
    edges = np.r_[uv_faces[:, [0, 1]], uv_faces[:, [1, 2]], uv_faces[:, [2, 0]]]
    graph = sparse.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(count, count))
    return connected_components(graph, directed=False)[1]


def texel_islands(raster: UVRaster, uv_faces: np.ndarray, islands: np.ndarray) -> np.ndarray:
    """(S, S) the island (`uv_islands`) of each texel of `raster`, -1 outside every island."""
    corner = np.asarray(uv_faces, np.int64)[np.maximum(raster.face, 0), 0]
    return np.where(raster.covered, islands[corner], -1)


def vertex_uv_pairs(faces: np.ndarray, uv_faces: np.ndarray) -> np.ndarray:
    """(P, 2) the distinct (vertex, uv) pairs of a mesh (faces (F, 3)) and its layout (uv_faces (F, 3)): one per
    vertex, several for a vertex on a seam."""
    return np.unique(np.c_[np.asarray(faces, np.int64).ravel(), np.asarray(uv_faces, np.int64).ravel()], axis=0)


def uv_pixels(uv: np.ndarray, size: int) -> np.ndarray:
    """(P, 2) float: uv (P, 2) as (column, row) on a size x size map, texel centres at integers."""
    uv = np.asarray(uv, np.float64)
    return np.c_[uv[:, 0] * size - 0.5, (1 - uv[:, 1]) * size - 0.5]


def island_taps(pixels: np.ndarray, island: np.ndarray, texel_island: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bilinear taps of a (S, S) map at `pixels` (P, 2) (column, row, `uv_pixels`) that read only the texels of
    each point's own `island` (P,) in `texel_island` (S, S, `texel_islands`): a point on an island's border then
    reads neither the map outside it nor the island next to it in UV, which lies elsewhere on the body. Returns
    (P, 4) flat texel indices and (P, 4) weights renormalised to sum to 1, 0 where no tap is on the island."""
    size = texel_island.shape[0]
    pixels = np.asarray(pixels, np.float64)
    low = np.floor(pixels).astype(np.int64)
    fraction = pixels - low
    index, weight = [], []
    for dx, dy in ((0, 0), (1, 0), (0, 1), (1, 1)):
        column, row = low[:, 0] + dx, low[:, 1] + dy
        inside = (column >= 0) & (column < size) & (row >= 0) & (row < size)
        column, row = np.clip(column, 0, size - 1), np.clip(row, 0, size - 1)
        tap = np.where(dx, fraction[:, 0], 1 - fraction[:, 0]) * np.where(dy, fraction[:, 1], 1 - fraction[:, 1])
        index.append(row * size + column)
        weight.append(tap * (inside & (texel_island[row, column] == island) & (island >= 0)))
    index, weight = np.stack(index, 1), np.stack(weight, 1)
    total = weight.sum(1, keepdims=True)
    return index, np.where(total > 1e-6, weight / np.maximum(total, 1e-6), 0.0)


def pad_islands(texture: np.ndarray, valid: np.ndarray, texels: int, within: np.ndarray | None = None) -> np.ndarray:
    """Seam padding: texture (H, W, C) with the texels outside `valid` (H, W) bool, up to `texels` rings away from
    it, filled ring by ring with the mean of their valid 8-neighbours, so that bilinear lookups and mip-maps near an
    island's border read the island's colours, not the background. Texels further out are left as they are; within:
    (H, W) bool, where the rings may grow (default: anywhere)."""
    import cv2

    texture = np.array(texture, dtype=np.float32, copy=True)
    valid = np.asarray(valid, dtype=bool).copy()
    kernel = np.ones((3, 3), np.float32)
    for _ in range(int(texels)):
        weight = cv2.filter2D(valid.astype(np.float32), -1, kernel, borderType=cv2.BORDER_CONSTANT)
        ring = (weight > 0) & ~valid
        if within is not None:
            ring &= within
        if not ring.any():
            break
        total = cv2.filter2D(texture * valid[..., None], -1, kernel, borderType=cv2.BORDER_CONSTANT)
        total = total.reshape(texture.shape)
        texture[ring] = total[ring] / weight[ring][:, None]
        valid |= ring
    return texture


def fill_holes(texture: np.ndarray, known: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """texture (H, W, C) with every texel of `inside` (H, W) bool that is not `known` (H, W) bool filled from the
    known texels around it (growing rings, each the mean of its filled 8-neighbours), so that no texel inside an
    island keeps the background colour; the rings grow inside islands only, and texels of `inside` that no known
    texel reaches that way are set to the mean of the known texels."""
    inside = np.asarray(inside, dtype=bool)
    known = np.asarray(known, dtype=bool) & inside
    result = np.array(texture, dtype=np.float32, copy=True)
    if not known.any():
        return result
    missing = inside & ~known
    filled = pad_islands(texture, known, texels=max(texture.shape[:2]), within=inside)
    result[missing] = filled[missing]
    # an island (or a part cut off within it) with no known texel: the mean colour of the known ones
    reached = known | (np.abs(filled - texture).sum(-1) > 0)
    lonely = missing & ~reached
    result[lonely] = texture[known].mean(0)
    return result


def per_triangle_atlas(faces: np.ndarray, size: int, gutter: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """The fallback atlas (docs/texture.md): every face gets its own right triangle in a grid of square cells of a
    size x size map, two faces per cell, with `gutter` texels between neighbours. Needs no manifold mesh and never
    fails; it spends texels on gutters and puts a seam on every edge. Returns uvs (3 F, 2) and uv_faces (F, 3)."""
    count = len(faces)
    cells = int(np.ceil(np.sqrt((count + 1) // 2)))
    cell = size / max(cells, 1)
    margin = min(gutter + 0.5, cell / 4)
    index = np.arange(count)
    pair, upper = index // 2, index % 2 == 1
    x0, y0 = (pair % cells) * cell, (pair // cells) * cell
    low, high = margin, cell - margin
    # lower-left triangle (0,0)-(1,0)-(0,1) and upper-right (1,1)-(0,1)-(1,0) of a cell, shrunk by the margin,
    # the upper one offset by a texel so that the two do not share texels along the diagonal
    corners = np.where(
        upper[:, None, None],
        np.array([[high, high], [low + 1, high], [high, low + 1]]),
        np.array([[low, low], [high - 1, low], [low, high - 1]]),
    )
    pixels = corners + np.stack([x0, y0], axis=1)[:, None, :]
    uvs = np.stack([pixels[..., 0] / size, 1.0 - pixels[..., 1] / size], axis=-1).reshape(-1, 2)
    return uvs, np.arange(3 * count).reshape(count, 3)
