"""Camera projection in torch (differentiable), for the stages that optimise through it: the body fit's 2D term,
texture refinement's silhouette term. The same OpenCV lens model as `smplxlite.geometry.lens`."""

from __future__ import annotations

import numpy as np
import torch

from smplxlite.geometry.camera import Camera, distortion_table
from smplxlite.geometry.lens import distort


class Projection(torch.nn.Module):
    """World points to distorted pixels for a set of cameras (OpenCV model: k1, k2, p1, p2, k3 and, where given,
    the rational k4, k5, k6), as torch buffers."""

    def __init__(self, cameras: list[Camera], dtype: torch.dtype = torch.float32, device: str | torch.device = "cpu"):
        super().__init__()
        as_tensor = lambda array: torch.as_tensor(np.asarray(array), dtype=dtype, device=device)  # noqa: E731
        self.register_buffer("rotation", as_tensor(np.stack([camera.R for camera in cameras])))
        self.register_buffer("translation", as_tensor(np.stack([camera.t for camera in cameras])))
        self.register_buffer("K", as_tensor(np.stack([camera.K for camera in cameras])))
        self.register_buffer("dist", as_tensor(distortion_table(cameras)[:, None, :, None]))  # (8, 1, C, 1)

    def forward(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """points: (B, M, 3) world metres; returns pixels (B, C, M, 2) and depth (B, C, M) in each camera."""
        camera = torch.einsum("cij,bmj->bcmi", self.rotation, points) + self.translation[None, :, None]
        depth = camera[..., 2]
        x, y = (camera[..., :2] / depth.clamp(min=1e-6)[..., None]).unbind(-1)
        xd, yd = distort(x, y, self.dist)
        K = self.K[None, :, None]
        u = K[..., 0, 0] * xd + K[..., 0, 1] * yd + K[..., 0, 2]
        v = K[..., 1, 1] * yd + K[..., 1, 2]
        return torch.stack([u, v], dim=-1), depth
