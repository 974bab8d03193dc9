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
        vertices, faces = np.asarray(vertices), np.asarray(faces, dtype=np.int64)
        corners = vertices[faces]
        face_normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        normals = np.stack(
            [np.bincount(faces.ravel(), np.repeat(face_normals[:, c], 3), len(vertices)) for c in range(3)], axis=1
        )
        return (normals / np.maximum(np.linalg.norm(normals, axis=-1, keepdims=True), 1e-12)).astype(vertices.dtype)
    corners = vertices[faces]
    face_normals = torch.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0], dim=-1)
    normals = torch.zeros_like(vertices).index_add_(0, faces.reshape(-1), face_normals.repeat_interleave(3, dim=0))
    return normals / normals.norm(dim=-1, keepdim=True).clamp_min(1e-12)
