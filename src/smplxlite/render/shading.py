"""Differentiable pieces of the renderer, in torch: ray-triangle barycentrics, vertex normals, bilinear texture
lookup and Lambert shading (vertex normals: `smplxlite.mesh`). Visibility (which triangle a pixel sees) comes from
Embree and is not differentiated;
everything computed from the hit triangle's vertices and the texture is."""

from __future__ import annotations

import torch


def ray_triangle_barycentrics(
    origins: torch.Tensor, directions: torch.Tensor, v0: torch.Tensor, v1: torch.Tensor, v2: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Möller-Trumbore intersection of rays with the planes of their triangles.

    origins, directions: (P, 3); v0, v1, v2: (P, 3) the corners of each ray's triangle, metres. Returns barycentrics
    (P, 3) of the intersection (weights of v0, v1, v2; may leave [0, 1] for rays that miss the triangle) and the
    distance (P,) along the ray. Differentiable w.r.t. the vertices (and rays)."""
    edge1, edge2 = v1 - v0, v2 - v0
    p = torch.cross(directions, edge2, dim=-1)
    determinant = (edge1 * p).sum(-1)
    inverse = 1.0 / determinant
    offset = origins - v0
    u = (offset * p).sum(-1) * inverse
    q = torch.cross(offset, edge1, dim=-1)
    v = (directions * q).sum(-1) * inverse
    distance = (edge2 * q).sum(-1) * inverse
    return torch.stack([1.0 - u - v, u, v], dim=-1), distance


def sample_texture(texture: torch.Tensor, uv: torch.Tensor) -> torch.Tensor:
    """Bilinear lookup: texture (H, W, C), uv (P, 2) in the OpenGL convention (v = 0 at the bottom row's edge);
    returns (P, C). Texel centres sit at ((j + 0.5) / W, 1 - (i + 0.5) / H); lookups clamp at the borders."""
    height, width = texture.shape[:2]
    x = uv[:, 0] * width - 0.5
    y = (1.0 - uv[:, 1]) * height - 0.5
    x0, y0 = torch.floor(x).detach(), torch.floor(y).detach()
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    x0, y0 = x0.long(), y0.long()
    x1, y1 = (x0 + 1).clamp(0, width - 1), (y0 + 1).clamp(0, height - 1)
    x0, y0 = x0.clamp(0, width - 1), y0.clamp(0, height - 1)
    top = texture[y0, x0] * (1 - fx) + texture[y0, x1] * fx
    bottom = texture[y1, x0] * (1 - fx) + texture[y1, x1] * fx
    return top * (1 - fy) + bottom * fy


def lambert(albedo: torch.Tensor, normals: torch.Tensor, light_direction: torch.Tensor, ambient: float) -> torch.Tensor:
    """albedo (P, C) times (ambient + (1 - ambient) max(0, n . l)); normals (P, 3) unit; light_direction (3,) or
    (P, 3) unit, towards the light. Normals facing away from the viewer are flipped before this call (two-sided)."""
    diffuse = (normals * light_direction).sum(-1, keepdim=True).clamp_min(0.0)
    return albedo * (ambient + (1.0 - ambient) * diffuse)
