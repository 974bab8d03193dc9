"""Linear blend skinning exactly as SMPL-X does it, batched in torch (CPU or GPU), and its inverse.

v_shaped = v_template + shapedirs @ betas + exprdirs @ expression
J        = J_regressor @ v_shaped
v_posed  = v_shaped + posedirs^T (R[1:] - I)        (pose correctives; skipped when P = 0)
G_k      = G_parent(k) [R_k | J_k - J_parent(k)]     (rigid transforms along the tree)
v        = sum_k weights_k (G_k - [0 | G_k J_k]) v_posed
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from smplxlite.body.model import BodyModel


def axis_angle_to_matrix(rotvec: torch.Tensor) -> torch.Tensor:
    """rotvec: (..., 3) axis-angle in radians; returns (..., 3, 3) rotation matrices (Rodrigues' formula).

    Uses the Taylor expansion near zero so that values and gradients stay exact at the identity."""
    theta2 = (rotvec * rotvec).sum(-1, keepdim=True)[..., None]
    small = theta2 < 1e-12
    theta = torch.sqrt(torch.where(small, torch.ones_like(theta2), theta2))
    sin_term = torch.where(small, 1.0 - theta2 / 6.0, torch.sin(theta) / theta)
    cos_term = torch.where(
        small, 0.5 - theta2 / 24.0, (1.0 - torch.cos(theta)) / torch.where(small, torch.ones_like(theta2), theta2)
    )
    skew = _skew(rotvec)
    eye = torch.eye(3, dtype=rotvec.dtype, device=rotvec.device).expand(skew.shape)
    return eye + sin_term * skew + cos_term * (skew @ skew)


def matrix_to_axis_angle(matrix: torch.Tensor) -> torch.Tensor:
    """matrix: (..., 3, 3) rotations; returns (..., 3) axis-angle in radians (angle in [0, pi])."""
    import scipy.spatial.transform as transform

    flat = matrix.detach().reshape(-1, 3, 3).cpu().double().numpy()
    rotvec = transform.Rotation.from_matrix(flat).as_rotvec()
    return torch.as_tensor(rotvec, dtype=matrix.dtype, device=matrix.device).reshape(*matrix.shape[:-2], 3)


@dataclass
class LBSOutput:
    """vertices: (B, N, 3) posed; joints: (B, K, 3) posed; transforms: (B, K, 4, 4) from rest to posed,
    per joint; v_shaped: (B, N, 3) rest pose with shape and expression; pose_offsets: (B, N, 3) correctives."""

    vertices: torch.Tensor
    joints: torch.Tensor
    transforms: torch.Tensor
    v_shaped: torch.Tensor
    pose_offsets: torch.Tensor


class LBS(torch.nn.Module):
    """A body model file as torch buffers, posed by SMPL-X's linear blend skinning.

    model: the body model; dtype, device: where the buffers live (float64 for checks, float32 for fitting).
    """

    def __init__(self, model: BodyModel, dtype: torch.dtype = torch.float32, device: str | torch.device = "cpu"):
        super().__init__()
        as_tensor = lambda array: torch.as_tensor(np.asarray(array), dtype=dtype, device=device)  # noqa: E731
        self.register_buffer("v_template", as_tensor(model.v_template))
        self.register_buffer("shapedirs", as_tensor(model.shapedirs))
        self.register_buffer("exprdirs", as_tensor(model.exprdirs))
        self.register_buffer("posedirs", as_tensor(model.posedirs))
        self.register_buffer("J_regressor", as_tensor(model.J_regressor))
        self.register_buffer("weights", as_tensor(model.weights))
        self.register_buffer("keypoint_regressor", as_tensor(model.keypoint_regressor))
        # shape and expression components as one (B + E, 3N) matrix: a single matmul blends both
        blend = np.concatenate([model.shapedirs, model.exprdirs], axis=2).reshape(3 * model.num_vertices, -1).T
        self.register_buffer("blend_basis", as_tensor(blend))
        self.register_buffer("faces", torch.as_tensor(np.asarray(model.f, dtype=np.int64), device=device))
        self.parents = np.asarray(model.parents, dtype=np.int64)
        self._levels = _tree_levels(self.parents)

    @property
    def num_joints(self) -> int:
        return len(self.parents)

    def forward(
        self,
        betas: torch.Tensor | None = None,
        expression: torch.Tensor | None = None,
        pose: torch.Tensor | None = None,
        translation: torch.Tensor | None = None,
    ) -> LBSOutput:
        """betas: (B, B_s) shape; expression: (B, E); pose: (B, K, 3) axis-angle or (B, K, 3, 3) rotations
        (joint 0 is the global orientation about the root joint); translation: (B, 3) metres added at the end.
        Missing arguments are zeros (batch size taken from the others, 1 if none)."""
        batch = next((x.shape[0] for x in (betas, expression, pose, translation) if x is not None), 1)
        zeros = lambda *shape: self.v_template.new_zeros(batch, *shape)  # noqa: E731
        betas = zeros(self.shapedirs.shape[2]) if betas is None else betas
        expression = zeros(self.exprdirs.shape[2]) if expression is None else expression
        pose = zeros(self.num_joints, 3) if pose is None else pose
        rotations = pose if pose.shape[-2:] == (3, 3) else axis_angle_to_matrix(pose)
        coefficients = torch.cat([betas, expression], dim=1)
        v_shaped = self.v_template + (coefficients @ self.blend_basis).reshape(batch, -1, 3)
        joints_rest = torch.einsum("kn,bnc->bkc", self.J_regressor, v_shaped)
        pose_offsets = self.pose_correctives(rotations)
        transforms = self.joint_transforms(rotations, joints_rest)
        vertices = _skin(self.weights, transforms, v_shaped + pose_offsets)
        joints = transforms[..., :3, 3] + torch.einsum("bkij,bkj->bki", transforms[..., :3, :3], joints_rest)
        if translation is not None:
            vertices = vertices + translation[:, None]
            joints = joints + translation[:, None]
            transforms = transforms.clone()
            transforms[..., :3, 3] += translation[:, None]
        return LBSOutput(vertices, joints, transforms, v_shaped, pose_offsets)

    def pose_correctives(self, rotations: torch.Tensor) -> torch.Tensor:
        """rotations: (B, K, 3, 3); returns (B, N, 3) pose-corrective offsets (zeros when the model has none)."""
        batch = rotations.shape[0]
        if self.posedirs.shape[0] == 0:
            return self.v_template.new_zeros(batch, *self.v_template.shape)
        eye = torch.eye(3, dtype=rotations.dtype, device=rotations.device)
        features = (rotations[:, 1:] - eye).reshape(batch, -1)
        return (features @ self.posedirs).reshape(batch, -1, 3)

    def joint_transforms(self, rotations: torch.Tensor, joints_rest: torch.Tensor) -> torch.Tensor:
        """rotations: (B, K, 3, 3) local; joints_rest: (B, K, 3); returns (B, K, 4, 4) rest-to-posed transforms
        (the world transform of each joint composed with the inverse of its rest placement, as SMPL-X's A)."""
        batch, count = rotations.shape[:2]
        offsets = joints_rest.clone()
        offsets[:, 1:] -= joints_rest[:, self.parents[1:]]
        local = _homogeneous(rotations, offsets)
        world = local.clone()
        for level in self._levels[1:]:  # one batched product per tree depth instead of one per joint
            world[:, level] = world[:, self.parents[level]] @ local[:, level]
        placed = torch.einsum("bkij,bkj->bki", world[..., :3, :3], joints_rest)
        relative = world.clone()
        relative[..., :3, 3] -= placed
        return relative

    def keypoints(self, output: LBSOutput) -> torch.Tensor:
        """Keypoints (B, M, 3) of the model's keypoint order from posed vertices and joints."""
        return torch.einsum("mj,bjc->bmc", self.keypoint_regressor, torch.cat([output.vertices, output.joints], dim=1))

    def repose(
        self, rest_vertices: torch.Tensor, output: LBSOutput, weights: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Pose rest-pose vertices (B, N, 3), e.g. `output.v_shaped + D` with clothing offsets D, like the body of
        `output`: pose correctives added, then skinned with its transforms (translation included). weights: (N, K)
        skinning weights to use instead of the model's (a loose garment's, `smplxlite.synthetic.subjects`). Returns
        (B, N, 3); `repose(output.v_shaped, output)` equals `output.vertices`."""
        weights = self.weights if weights is None else weights.to(self.weights)
        return _skin(weights, output.transforms, rest_vertices + output.pose_offsets)

    def inverse(self, posed_vertices: torch.Tensor, output: LBSOutput) -> torch.Tensor:
        """Un-pose vertices, the inverse of `repose`: posed_vertices (B, N, 3) in the pose of `output`;
        returns (B, N, 3) rest-pose vertices X with repose(X, output) = posed_vertices.

        The rest-pose offsets of clothing are `inverse(...) - output.v_shaped` (the paper's D, Eq. 4)."""
        batch, count = output.transforms.shape[:2]
        blended = (self.weights @ output.transforms.reshape(batch, count, 16)).reshape(batch, -1, 4, 4)
        local = torch.linalg.solve(blended[..., :3, :3], (posed_vertices - blended[..., :3, 3])[..., None])[..., 0]
        return local - output.pose_offsets


def _skin(weights: torch.Tensor, transforms: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    batch, count = transforms.shape[:2]
    blended = (weights @ transforms[:, :, :3, :].reshape(batch, count, 12)).reshape(batch, -1, 3, 4)
    return (blended[..., :3] * points[:, :, None, :]).sum(-1) + blended[..., 3]


def _homogeneous(rotations: torch.Tensor, translations: torch.Tensor) -> torch.Tensor:
    matrix = rotations.new_zeros(*rotations.shape[:-2], 4, 4)
    matrix[..., :3, :3] = rotations
    matrix[..., :3, 3] = translations
    matrix[..., 3, 3] = 1.0
    return matrix


def _skew(vector: torch.Tensor) -> torch.Tensor:
    x, y, z = vector.unbind(-1)
    zero = torch.zeros_like(x)
    return torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], dim=-1).reshape(*vector.shape[:-1], 3, 3)


def _tree_levels(parents: np.ndarray) -> list[np.ndarray]:
    depth = np.zeros(len(parents), dtype=np.int64)
    for joint in range(1, len(parents)):
        depth[joint] = depth[parents[joint]] + 1
    return [np.flatnonzero(depth == level) for level in range(depth.max() + 1)]
