"""UV atlases of scans: xatlas charts packed into a square map, or the per-triangle fallback (`smplxlite.mesh.uv`)
for meshes that xatlas cannot chart."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from smplxlite.errors import SmplxliteError
from smplxlite.mesh.uv import per_triangle_atlas

log = logging.getLogger(__name__)


class AtlasError(SmplxliteError):
    """No atlas could be built for a mesh; the message names the frame."""


@dataclass
class Atlas:
    """uvs: (T, 2) OpenGL convention; uv_faces: (F, 3) ids into uvs, in the mesh's face order; method: 'xatlas' or
    'per_triangle'; seconds: time to build it."""

    uvs: np.ndarray
    uv_faces: np.ndarray
    method: str
    seconds: float


def build_atlas(
    vertices: np.ndarray,
    faces: np.ndarray,
    size: int,
    padding: int,
    method: str = "xatlas",
    max_iterations: int = 1,
    chart_fraction: float = 0.005,
    where: str = "mesh",
) -> Atlas:
    """A UV atlas of a triangle mesh (vertices (N, 3) metres, faces (F, 3)) for a size x size texture with `padding`
    texels between charts. method 'xatlas' falls back to the per-triangle atlas (logged, naming `where`) when
    xatlas fails or leaves faces out; 'per_triangle' builds the fallback directly. max_iterations: xatlas's chart
    growing iterations; chart_fraction: the largest chart's area as a fraction of the mesh's (0: unlimited). Small
    charts make xatlas several times faster (its chart growing costs more than linear in a chart's size) for a few
    per cent of texels (docs/texture.md)."""
    start = time.perf_counter()
    if method == "xatlas":
        try:
            uvs, uv_faces = _xatlas(vertices, faces, size, padding, max_iterations, chart_fraction)
            return Atlas(uvs, uv_faces, "xatlas", time.perf_counter() - start)
        except (RuntimeError, ValueError) as error:
            log.warning("%s: xatlas could not build an atlas (%s); using the per-triangle atlas", where, error)
    elif method != "per_triangle":
        raise AtlasError(f"{where}: texture.atlas must be 'xatlas' or 'per_triangle', got '{method}'")
    if len(faces) == 0:
        raise AtlasError(f"{where}: the mesh has no faces; no atlas")
    uvs, uv_faces = per_triangle_atlas(faces, size, gutter=max(1, padding // 2))
    return Atlas(uvs, uv_faces, "per_triangle", time.perf_counter() - start)


def _xatlas(vertices, faces, size, padding, max_iterations, chart_fraction) -> tuple[np.ndarray, np.ndarray]:
    import xatlas

    if len(faces) == 0:
        raise ValueError("no faces")
    atlas = xatlas.Atlas()
    atlas.add_mesh(np.ascontiguousarray(vertices, dtype=np.float32), np.ascontiguousarray(faces, dtype=np.uint32))
    charts = xatlas.ChartOptions()
    charts.max_iterations = int(max_iterations)
    if chart_fraction > 0:
        corners = np.asarray(vertices, dtype=np.float64)[faces]
        area = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)
        charts.max_chart_area = float(chart_fraction * area.sum())
    packing = xatlas.PackOptions()
    packing.resolution = int(size)
    packing.padding = int(padding)
    packing.bilinear = True
    packing.create_image = False
    atlas.generate(charts, packing)
    mapping, uv_faces, uvs = atlas[0]
    uv_faces = np.asarray(uv_faces, dtype=np.int64)
    if uv_faces.shape != faces.shape or not np.array_equal(np.asarray(mapping)[uv_faces], faces):
        raise ValueError(f"the atlas has {len(uv_faces)} faces in another order than the mesh's {len(faces)}")
    return np.asarray(uvs, dtype=np.float64), uv_faces
