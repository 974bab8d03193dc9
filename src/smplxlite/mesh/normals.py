"""Vertex normals of triangle meshes, in torch (differentiable, for the renderer) or numpy."""

from __future__ import annotations

import numpy as np
import torch


def vertex_normals(vertices, faces):
    """(N, 3) unit vertex normals, area-weighted means of the face normals (faces (F, 3) counter-clockwise).
    Torch tensors in give a tensor out (differentiable w.r.t. the vertices); numpy arrays give a numpy array."""
    if not isinstance(vertices, torch.Tensor):
        return vertex_normals(torch.as_tensor(vertices), torch.as_tensor(np.asarray(faces, dtype=np.int64))).numpy()
    corners = vertices[faces]
    face_normals = torch.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0], dim=-1)
    normals = torch.zeros_like(vertices).index_add_(0, faces.reshape(-1), face_normals.repeat_interleave(3, dim=0))
    return normals / normals.norm(dim=-1, keepdim=True).clamp_min(1e-12)
