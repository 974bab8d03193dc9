"""Mesh topology and smoothing shared by the Lite transfer and the Lite-D fit: half-edges, vertex adjacency, ring
growth, face neighbours, cotangent weights, and constrained (harmonic) Laplacian smoothing."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sparse
from scipy.sparse.linalg import splu


def half_edges(faces: np.ndarray) -> np.ndarray:
    """(3F, 2) directed edges of faces (F, 3): all edges (0, 1), then all (1, 2), then all (2, 0)."""
    return np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])


def adjacency(faces: np.ndarray, count: int) -> sparse.csr_matrix:
    """(count, count) symmetric 0/1 vertex adjacency of faces (F, 3)."""
    edges = half_edges(faces)
    rows, cols = np.concatenate([edges[:, 0], edges[:, 1]]), np.concatenate([edges[:, 1], edges[:, 0]])
    matrix = sparse.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(count, count)).tocsr()
    matrix.data[:] = 1.0
    return matrix


def cotangent_adjacency(vertices: np.ndarray, faces: np.ndarray, floor: float = 1e-6) -> sparse.csr_matrix:
    """(N, N) symmetric cotangent weights of the mesh vertices (N, 3), faces (F, 3): half the cotangents of the two
    angles facing each edge, their sum clamped at `floor` (obtuse angles give negative cotangents, which break the
    maximum principle of harmonic interpolation). With them, unlike uniform weights, harmonic interpolation
    reproduces a displacement that varies linearly over a flat irregular patch, so it leaves thin faces unturned."""
    rows, cols, weights = [], [], []
    for corner in range(3):
        i, j, k = faces[:, corner], faces[:, (corner + 1) % 3], faces[:, (corner + 2) % 3]
        a, b = vertices[i] - vertices[k], vertices[j] - vertices[k]  # the angle at k faces edge (i, j)
        cotangent = (a * b).sum(1) / np.maximum(np.linalg.norm(np.cross(a, b), axis=1), 1e-20)
        rows += [i, j]
        cols += [j, i]
        weights += [0.5 * cotangent] * 2
    matrix = sparse.coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                               shape=(len(vertices),) * 2).tocsr()
    matrix.data = np.maximum(matrix.data, floor)
    return matrix


def grow(mask: np.ndarray, neighbours: sparse.csr_matrix, rings: int) -> np.ndarray:
    """(N,) bool: `mask` and the vertices within `rings` edges of it, along the adjacency `neighbours`."""
    mask = mask.copy()
    for _ in range(rings):
        mask |= (neighbours @ mask.astype(np.float64)) > 0
    return mask


def face_neighbours(faces: np.ndarray) -> np.ndarray:
    """(F, 3) the face across each edge of each face, in half_edges' edge order (-1 on a boundary)."""
    edges = half_edges(faces)
    owner = np.tile(np.arange(len(faces)), 3)
    index = {edge: face for edge, face in zip(map(tuple, edges.tolist()), owner.tolist())}
    across = np.array([index.get((b, a), -1) for a, b in edges.tolist()], dtype=np.int64)
    return across.reshape(3, len(faces)).T


def harmonic(values: np.ndarray, neighbours: sparse.csr_matrix, free: np.ndarray) -> np.ndarray:
    """Constrained Laplacian smoothing: values (N, 3) with each free vertex's replaced by the mean of its
    neighbours' weighted by `neighbours` (N, N) (the Laplacian of those weights zero there, one sparse solve), the
    others fixed. A 0/1 `adjacency` gives the uniform Laplacian, `cotangent_adjacency` the cotangent one."""
    if not free.any():
        return values
    laplacian = sparse.diags(np.asarray(neighbours.sum(1)).ravel()) - neighbours
    free_ids, fixed_ids = np.flatnonzero(free), np.flatnonzero(~free)
    solver = splu(laplacian[free_ids][:, free_ids].tocsc())
    rhs = -laplacian[free_ids][:, fixed_ids] @ values[fixed_ids]
    result = values.copy()
    result[free_ids] = np.column_stack([solver.solve(rhs[:, axis]) for axis in range(3)])
    return result


def uniform_laplacian(neighbours: sparse.csr_matrix) -> sparse.csr_matrix:
    """I - D^-1 A of a vertex adjacency A: each vertex minus the mean of its neighbours."""
    degree = np.asarray(neighbours.sum(1)).ravel()
    return (sparse.identity(neighbours.shape[0]) - sparse.diags(1.0 / np.maximum(degree, 1)) @ neighbours).tocsr()


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(N, 3) unit area-weighted vertex normals of numpy arrays, by smplxlite.render's vertex_normals."""
    import torch

    from smplxlite.render import vertex_normals as torch_vertex_normals

    return torch_vertex_normals(torch.as_tensor(vertices), torch.as_tensor(np.asarray(faces, dtype=np.int64))).numpy()
