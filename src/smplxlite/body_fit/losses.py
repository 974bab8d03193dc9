"""Loss terms of the body fit, in torch: the Geman-McClure robust penalty, limb lengths, camera projection with
OpenCV distortion, and temporal smoothness."""

from __future__ import annotations

import numpy as np
import torch

from smplxlite.geometry import Camera, distort, distortion_table

# Pairs of keypoints (smplxlite.body.keypoints order) whose distance does not change with pose: the shape stage
# matches them. Body25 limbs, shoulder and hip widths, foot, and the hand bones of both hands.
BODY_LIMBS = (
    (2, 3),
    (3, 4),
    (5, 6),
    (6, 7),
    (9, 10),
    (10, 11),
    (12, 13),
    (13, 14),  # arms and legs
    (2, 5),
    (9, 12),
    (1, 8),  # shoulders, hips, trunk
    (11, 24),
    (14, 21),
    (11, 22),
    (14, 19),  # ankle to heel and big toe
    (15, 16),
    (17, 18),  # eyes, ears
)
_HAND_BONES = tuple((0 if k % 4 == 0 else k, k + 1) for k in range(20))  # wrist or previous point to each point
LIMBS = BODY_LIMBS + tuple((25 + a, 25 + b) for a, b in _HAND_BONES) + tuple((46 + a, 46 + b) for a, b in _HAND_BONES)


def geman_mcclure(squared_residual: torch.Tensor, sigma: float) -> torch.Tensor:
    """Geman-McClure penalty rho(r) = r^2 / (r^2 + sigma^2), of squared residuals (any shape) in the units of
    sigma squared: about (r / sigma)^2 near zero, at most 1 far away, so that outliers pull with bounded force."""
    return squared_residual / (squared_residual + sigma * sigma)


def limb_lengths(keypoints: torch.Tensor | np.ndarray, limbs=LIMBS) -> torch.Tensor | np.ndarray:
    """keypoints: (..., 118, 3 or more); returns (..., L) distances between the limbs' two keypoints."""
    first, second = np.array(limbs).T
    if isinstance(keypoints, torch.Tensor):
        return torch.linalg.norm(keypoints[..., first, :3] - keypoints[..., second, :3], dim=-1)
    return np.linalg.norm(keypoints[..., first, :3] - keypoints[..., second, :3], axis=-1)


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


def acceleration(sequence: torch.Tensor) -> torch.Tensor:
    """sequence: (F, ...) values per frame; returns (F - 2, ...) second differences x[t+1] - 2 x[t] + x[t-1]
    (empty when F < 3)."""
    return sequence[2:] - 2 * sequence[1:-1] + sequence[:-2]
