"""Generic algorithms on triangle meshes, importable by any stage and depending on none: connectivity (half-edges,
adjacency, rings, face neighbours, boundaries and holes), Laplacians and harmonic smoothing, vertex normals, and UV
space (the texel rasteriser, seam padding, the per-triangle atlas)."""

from smplxlite.mesh.graph import adjacency, boundary_edges, face_neighbours, grow, half_edges, holes
from smplxlite.mesh.normals import vertex_normals
from smplxlite.mesh.smoothing import cotangent_adjacency, harmonic, uniform_laplacian
from smplxlite.mesh.uv import UVRaster, fill_holes, pad_islands, per_triangle_atlas, rasterize_uv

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
    "pad_islands",
    "per_triangle_atlas",
    "rasterize_uv",
    "uniform_laplacian",
    "vertex_normals",
]
