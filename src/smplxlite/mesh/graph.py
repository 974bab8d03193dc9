"""Mesh connectivity of triangle lists (F, 3): half-edges, vertex adjacency, ring growth, face neighbours,
boundary edges and the holes they bound."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sparse
from scipy.sparse.csgraph import connected_components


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


def grow(mask: np.ndarray, neighbours: sparse.csr_matrix, rings: int) -> np.ndarray:
    """(N,) bool: `mask` and the vertices within `rings` edges of it, along the adjacency `neighbours`."""
    mask = mask.copy()
    for _ in range(rings):
        mask |= (neighbours @ mask.astype(np.float64)) > 0
    return mask


def face_neighbours(faces: np.ndarray) -> np.ndarray:
    """(F, 3) the face across each edge of each face, in half_edges' edge order (-1 on a boundary)."""
    if not len(faces):
        return np.zeros((0, 3), dtype=np.int64)
    edges = np.asarray(half_edges(faces), dtype=np.int64)
    owner = np.tile(np.arange(len(faces)), 3)
    count = int(edges.max()) + 1
    keys = edges[:, 0] * count + edges[:, 1]
    # a directed edge that several faces share (a non-manifold or doubly wound mesh) belongs to the last of them
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    last = np.append(sorted_keys[1:] != sorted_keys[:-1], True)
    unique_keys, unique_owner = sorted_keys[last], owner[order][last]
    reverse = edges[:, 1] * count + edges[:, 0]
    position = np.minimum(np.searchsorted(unique_keys, reverse), len(unique_keys) - 1)
    across = np.where(unique_keys[position] == reverse, unique_owner[position], -1)
    return across.reshape(3, len(faces)).T


def boundary_edges(faces: np.ndarray) -> np.ndarray:
    """(B, 2) the directed half-edges (a, b) of faces (F, 3) whose reverse (b, a) is no face's edge: the mesh's
    boundary, each edge oriented as its one face runs (in half_edges' order)."""
    edges = np.asarray(half_edges(faces), dtype=np.int64)
    return edges[face_neighbours(faces).T.reshape(-1) < 0].reshape(-1, 2)


def holes(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Radii (metres, largest first) of the holes of a mesh, vertices (N, 3) and faces (F, 3): each connected set of
    boundary edges, measured as the largest distance of its vertices from their centroid."""
    boundary = boundary_edges(faces)
    if not len(boundary):
        return np.zeros(0)
    count = len(vertices)
    graph = sparse.coo_matrix((np.ones(len(boundary)), (boundary[:, 0], boundary[:, 1])), shape=(count, count))
    _, labels = connected_components(graph, directed=False)
    on_boundary = np.unique(boundary)
    radii = []
    for label in np.unique(labels[on_boundary]):
        points = vertices[on_boundary[labels[on_boundary] == label]]
        radii.append(np.linalg.norm(points - points.mean(0), axis=1).max())
    return np.sort(radii)[::-1]
