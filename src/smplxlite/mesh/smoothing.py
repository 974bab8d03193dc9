"""Laplacians of triangle meshes and constrained (harmonic) Laplacian smoothing: uniform and cotangent weights."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sparse
from scipy.sparse.linalg import splu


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
    matrix = sparse.coo_matrix(
        (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(len(vertices),) * 2
    ).tocsr()
    matrix.data = np.maximum(matrix.data, floor)
    return matrix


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
