"""Generic algorithms on triangle meshes, importable by any stage and depending on none: connectivity (half-edges,
adjacency, rings, face neighbours, boundaries and holes), Laplacians and harmonic smoothing, vertex normals."""

from smplxlite.mesh.graph import adjacency, boundary_edges, face_neighbours, grow, half_edges, holes
from smplxlite.mesh.normals import vertex_normals
from smplxlite.mesh.smoothing import cotangent_adjacency, harmonic, uniform_laplacian

__all__ = [
    "adjacency",
    "boundary_edges",
    "cotangent_adjacency",
    "face_neighbours",
    "grow",
    "half_edges",
    "harmonic",
    "holes",
    "uniform_laplacian",
    "vertex_normals",
]
