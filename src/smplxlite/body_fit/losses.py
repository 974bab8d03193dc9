"""Loss terms of the body fit, in torch: the Geman-McClure robust penalty, limb lengths and temporal smoothness
(the camera projection in torch is `smplxlite.geometry.Projection`)."""

from __future__ import annotations

import numpy as np
import torch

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
# The pairs whose lengths judge a 3D keypoint plausible: the limbs, and ankle to small toe, which the shape stage
# leaves out (a small toe says little of the shape) but which catch a toe triangulated far off.
PLAUSIBILITY_LIMBS = LIMBS + ((11, 23), (14, 20))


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


def acceleration(sequence: torch.Tensor) -> torch.Tensor:
    """sequence: (F, ...) values per frame; returns (F - 2, ...) second differences x[t+1] - 2 x[t] + x[t-1]
    (empty when F < 3)."""
    return sequence[2:] - 2 * sequence[1:-1] + sequence[:-2]
