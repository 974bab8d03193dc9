"""Generic algorithms on triangle meshes, importable by any stage and depending on none: connectivity (half-edges,
adjacency, rings, face neighbours, boundaries and holes), Laplacians and harmonic smoothing, vertex normals, and UV
space (the texel rasteriser, islands and bilinear taps within them, seam padding, the per-triangle atlas)."""

from smplxlite.mesh.graph import adjacency, boundary_edges, face_neighbours, grow, half_edges, holes
from smplxlite.mesh.normals import vertex_normals
from smplxlite.mesh.smoothing import cotangent_adjacency, harmonic, uniform_laplacian
from smplxlite.mesh.uv import (
    UVRaster,
    fill_holes,
    island_taps,
    pad_islands,
    per_triangle_atlas,
    rasterize_uv,
    texel_islands,
    uv_islands,
    uv_pixels,
    vertex_uv_pairs,
)

__all__ = [
    "UVRaster",
    "adjacency",
    "boundary_edges",
    "cotangent_adjacency",
    "face_neighbours",
    "fill_holes",
    "grow",
    "half_edges",
    "harmonic",
    "holes",
    "island_taps",
    "pad_islands",
    "per_triangle_atlas",
    "rasterize_uv",
    "texel_islands",
    "uniform_laplacian",
    "uv_islands",
    "uv_pixels",
    "vertex_normals",
    "vertex_uv_pairs",
]
