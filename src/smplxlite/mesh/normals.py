"""Vertex normals of triangle meshes, in torch (differentiable, for the renderer) or numpy."""

from __future__ import annotations

import sys

import numpy as np


def vertex_normals(vertices, faces):
    """(N, 3) unit vertex normals, area-weighted means of the face normals (faces (F, 3) counter-clockwise).
    Torch tensors in give a tensor out (differentiable w.r.t. the vertices); numpy arrays give a numpy array,
    computed in numpy so that the stages without torch (the scan) need not import it."""
    torch = sys.modules.get("torch")  # a tensor can only come from a process that has imported torch
    if torch is None or not isinstance(vertices, torch.Tensor):
        return _numpy_vertex_normals(np.asarray(vertices), np.asarray(faces, dtype=np.int64))
    corners = vertices[faces]
    face_normals = torch.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0], dim=-1)
    normals = torch.zeros_like(vertices).index_add_(0, faces.reshape(-1), face_normals.repeat_interleave(3, dim=0))
    return normals / normals.norm(dim=-1, keepdim=True).clamp_min(1e-12)


def _numpy_vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """vertex_normals of numpy arrays, one coordinate at a time: gathers from contiguous (N,) arrays and no (F, 3, 3)
    corner array make it about 4 times faster than gathering whole vertices, and faster than torch's index_add on
    the CPU (`benchmarks/normals.py`: 1.3 ms for the Lite mesh's 13k vertices, against 6.5 and 2.3 to 4.3 ms)."""
    x, y, z = (np.ascontiguousarray(vertices[:, axis]) for axis in range(3))
    i, j, k = (np.ascontiguousarray(faces[:, corner]) for corner in range(3))
    ax, ay, az = x[j] - x[i], y[j] - y[i], z[j] - z[i]
    bx, by, bz = x[k] - x[i], y[k] - y[i], z[k] - z[i]
    corners = np.concatenate([i, j, k])
    # each face's normal (a x b, twice its area) added to its three corners
    sums = [
        np.bincount(corners, np.tile(component, 3), len(vertices))
        for component in (ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx)
    ]
    length = np.maximum(np.sqrt(sums[0] ** 2 + sums[1] ** 2 + sums[2] ** 2), 1e-12)
    return np.stack([total / length for total in sums], axis=1).astype(vertices.dtype)
