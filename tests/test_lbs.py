"""LBS against the smplx package's reference implementation, and the inverse LBS."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from smplxlite.body import LBS, axis_angle_to_matrix, load_body_model, save_body_model
from smplxlite.body.smplx import convert_smplx
from smplxlite.testing import chain_body_model

# Both implementations evaluate the same float64 formula; 1e-6 m is the bound, far above float64 rounding.
EQUAL_METRES = 1e-6


@pytest.fixture(scope="module")
def smplx_model(smplx_file):
    return convert_smplx(smplx_file, hidden_directions=6)


def reference_lbs(model, betas, expression, pose):
    from smplx.lbs import lbs

    t = lambda a: torch.as_tensor(np.asarray(a, dtype=np.float64))  # noqa: E731
    posedirs = model.posedirs if len(model.posedirs) else np.zeros((9 * (model.num_joints - 1), 3 * model.num_vertices))
    return lbs(
        torch.cat([betas, expression], dim=1),
        pose.reshape(len(pose), -1),
        t(model.v_template),
        t(np.concatenate([model.shapedirs, model.exprdirs], axis=2)),
        t(posedirs),
        t(model.J_regressor),
        torch.as_tensor(model.parents),
        t(model.weights),
    )


def random_parameters(model, batch, seed, pose_scale=0.6):
    generator = torch.Generator().manual_seed(seed)
    betas = torch.randn(batch, model.num_shape, generator=generator, dtype=torch.float64)
    expression = torch.randn(batch, model.num_expression, generator=generator, dtype=torch.float64)
    pose = torch.randn(batch, model.num_joints, 3, generator=generator, dtype=torch.float64) * pose_scale
    return betas, expression, pose


def test_lbs_equals_smplx_reference_on_smplx_shaped_model(smplx_model):
    betas, expression, pose = random_parameters(smplx_model, batch=3, seed=1)
    ours = LBS(smplx_model, dtype=torch.float64)(betas, expression, pose)
    vertices, joints = reference_lbs(smplx_model, betas, expression, pose)
    assert (ours.vertices - vertices).abs().max() < EQUAL_METRES
    assert (ours.joints - joints).abs().max() < EQUAL_METRES


@pytest.mark.parametrize("pose_correctives", [True, False])
def test_lbs_equals_reference_with_and_without_pose_correctives(pose_correctives):
    model = chain_body_model(num_joints=6, pose_correctives=pose_correctives)
    betas, expression, pose = random_parameters(model, batch=4, seed=2, pose_scale=1.5)
    ours = LBS(model, dtype=torch.float64)(betas, expression, pose)
    vertices, joints = reference_lbs(model, betas, expression, pose)
    assert (ours.vertices - vertices).abs().max() < EQUAL_METRES
    assert (ours.joints - joints).abs().max() < EQUAL_METRES


def test_rotation_matrices_and_translation_inputs(chain_model):
    lbs = LBS(chain_model, dtype=torch.float64)
    betas, expression, pose = random_parameters(chain_model, batch=2, seed=3)
    translation = torch.tensor([[0.1, -0.2, 3.0], [0.0, 0.0, 0.0]], dtype=torch.float64)
    from_axis_angle = lbs(betas, expression, pose, translation)
    from_matrices = lbs(betas, expression, axis_angle_to_matrix(pose), translation)
    assert torch.allclose(from_axis_angle.vertices, from_matrices.vertices, atol=1e-12)
    untranslated = lbs(betas, expression, pose)
    assert torch.allclose(from_axis_angle.vertices - translation[:, None], untranslated.vertices, atol=1e-12)


def test_rest_pose_is_the_shaped_template(chain_model):
    lbs = LBS(chain_model, dtype=torch.float64)
    output = lbs(betas=torch.randn(2, chain_model.num_shape, dtype=torch.float64))
    assert torch.allclose(output.vertices, output.v_shaped, atol=1e-12)
    assert torch.allclose(output.transforms, torch.eye(4, dtype=torch.float64).expand_as(output.transforms), atol=1e-12)


def test_axis_angle_matches_scipy_and_is_smooth_at_zero():
    rotvec = torch.randn(100, 3, dtype=torch.float64) * 2
    expected = torch.as_tensor(Rotation.from_rotvec(rotvec.numpy()).as_matrix())
    assert torch.allclose(axis_angle_to_matrix(rotvec), expected, atol=1e-12)
    zero = torch.zeros(1, 3, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(axis_angle_to_matrix, (zero,))
    small = (torch.randn(4, 3, dtype=torch.float64) * 1e-7).requires_grad_()
    assert torch.autograd.gradcheck(axis_angle_to_matrix, (small,))


def test_inverse_lbs_recovers_rest_pose_offsets(chain_model):
    lbs = LBS(chain_model, dtype=torch.float64)
    betas, expression, pose = random_parameters(chain_model, batch=3, seed=4, pose_scale=1.0)
    output = lbs(betas, expression, pose, torch.randn(3, 3, dtype=torch.float64))
    offsets = torch.randn_like(output.v_shaped) * 0.02  # clothing displacements D in the rest pose
    posed = lbs.repose(output.v_shaped + offsets, output)
    recovered = lbs.inverse(posed, output) - output.v_shaped
    assert (recovered - offsets).abs().max() < 1e-10
    assert torch.allclose(lbs.repose(output.v_shaped, output), output.vertices, atol=1e-12)


def test_lbs_gradients_flow_to_parameters(chain_model):
    lbs = LBS(chain_model, dtype=torch.float64)
    betas, expression, pose = (x.requires_grad_() for x in random_parameters(chain_model, batch=1, seed=5))
    lbs(betas, expression, pose).vertices.square().sum().backward()
    for parameter in (betas, expression, pose):
        assert parameter.grad is not None and torch.isfinite(parameter.grad).all() and parameter.grad.abs().sum() > 0


def test_keypoints_follow_the_regressor(chain_model):
    lbs = LBS(chain_model, dtype=torch.float64)
    output = lbs(pose=torch.randn(1, chain_model.num_joints, 3, dtype=torch.float64))
    stacked = torch.cat([output.vertices, output.joints], dim=1)[0].numpy()
    assert np.allclose(lbs.keypoints(output)[0].numpy(), chain_model.keypoint_regressor @ stacked, atol=1e-12)


def test_model_file_round_trip_keeps_lbs(tmp_path, smplx_model):
    path = tmp_path / "model.npz"
    save_body_model(path, smplx_model)
    loaded = load_body_model(path)
    betas, expression, pose = random_parameters(smplx_model, batch=1, seed=6)
    # the file stores float32: compare against the float32-rounded arrays
    a = LBS(loaded, dtype=torch.float64)(betas, expression, pose).vertices
    b = LBS(smplx_model, dtype=torch.float64)(betas, expression, pose).vertices
    assert (a - b).abs().max() < 1e-5


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device on this machine")
def test_lbs_on_cuda_matches_cpu(chain_model):
    betas, expression, pose = random_parameters(chain_model, batch=2, seed=7)
    cpu = LBS(chain_model, dtype=torch.float64)(betas, expression, pose).vertices
    gpu = LBS(chain_model, dtype=torch.float64, device="cuda")(betas.cuda(), expression.cuda(), pose.cuda()).vertices
    assert torch.allclose(cpu, gpu.cpu(), atol=1e-9)
