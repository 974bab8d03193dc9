"""Stage 13, the avatar: the UV layout's maps, the untrained CVAE as the naive avatar, training that learns, resumes
after a kill -9 and stops on a NaN, refused checkpoints, the dataset's bad inputs, and the tables."""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from smplxlite.avatar import AvatarError, AvatarSettings
from smplxlite.avatar.data import AvatarDataset, UVLayout, save_dataset
from smplxlite.avatar.model import AvatarCVAE
from smplxlite.avatar.rig import RIG_POSES, AvatarRig, RigPoses, fit_pose_to_body
from smplxlite.avatar.shading import fit_irradiance, relight_ratio
from smplxlite.avatar.train import TrainingViews, load_network, train_avatar
from smplxlite.body.lbs import LBS
from smplxlite.body.model import load_body_model
from smplxlite.geometry import Camera
from smplxlite.io.tables import read_summary
from smplxlite.mesh import vertex_normals

SIZE = 32
# the toy dataset's offsets follow its poses exactly: without the clothed template's pose fit, which would explain
# some of them by the pose, the tests below see what the network learns from the pose maps
SMALL = AvatarSettings(
    uv_size=SIZE, channels=8, latent_size=4, condition=4, epochs=3, checkpoint_every=4, clothed_pose_rounds=0
)


def _camera(centre) -> Camera:
    centre = np.asarray(centre, float)
    forward = -centre / np.linalg.norm(centre)
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    rotation = np.stack([right, down, forward])
    K = np.array([[200.0, 0, 80], [0, 200.0, 60], [0, 0, 1]])
    return Camera(K=K, dist=np.zeros(5), R=rotation, t=-rotation @ centre, width=160, height=120)


@pytest.fixture(scope="module")
def lite(anny_lite_file):
    return load_body_model(anny_lite_file)


def toy_dataset(model, frames: int = 4, seed: int = 0) -> AvatarDataset:
    """`frames` frames of the Lite model (the last one a test frame) with small pose changes, and offsets and a
    texture brightness that follow the pose: a dataset that the CVAE can learn."""
    rng = np.random.default_rng(seed)
    lbs = LBS(model, torch.float64)
    rest = lbs().v_shaped[0].numpy().astype(np.float32)
    joints = model.num_joints
    pose = np.zeros((frames, joints, 3), np.float32)
    pose[:, 1:, 0] = np.linspace(-0.1, 0.1, frames)[:, None]  # every joint bends: the pose maps cover the body
    wave = np.sin(rest[:, 1] * 20)[:, None] * np.array([0.0, 0.0, 0.004], np.float32)
    offsets = np.stack([wave * pose[k, 1, 0] * 9 for k in range(frames)]).astype(np.float32)
    base = rng.uniform(0.2, 0.6, (SIZE, SIZE, 3))
    brightness = 1.5 * pose[:, 1, 0, None, None, None]
    textures = np.rint(np.clip(base[None] + brightness, 0, 1) * 255).astype(np.uint8)
    return AvatarDataset(
        actions=np.array(["move"] * frames),
        split=np.array(["train"] * (frames - 1) + ["test"]),
        frames=np.arange(frames, dtype=np.int32),
        v_shaped=np.repeat(rest[None], frames, 0),
        offsets=offsets,
        betas=np.zeros((frames, model.num_shape), np.float32),
        expression=np.zeros((frames, model.num_expression), np.float32),
        pose=pose,
        transl=np.zeros((frames, 3), np.float32),
        face=rng.normal(0, 0.002, (frames, 51, 3)).astype(np.float32),
        face_valid=np.ones((frames, 51), bool),
        texture=textures,
        seen=np.ones((frames, SIZE, SIZE), bool),
        mean_texture=(textures[:-1].mean(0) / 255).astype(np.float32),
        uv_mask=np.ones((SIZE, SIZE), bool),
        mean_texture_full=(textures[:-1].mean(0) / 255).astype(np.float32),
        skipped=np.array([], dtype=str),
    )


def views():
    return TrainingViews({"a": _camera([0.0, 1.0, 3.0]), "b": _camera([3.0, 1.0, 0.0])})


def test_the_uv_layout_samples_a_constant_map_back_exactly_and_moves_position_maps_with_the_mesh(lite):
    rest = np.asarray(lite.v_template, np.float32)
    layout = UVLayout(lite, SIZE, rest)
    constant = torch.full((1, 2, SIZE, SIZE), 0.25)
    assert torch.allclose(layout.to_vertices(constant), torch.full((1, lite.num_vertices, 2), 0.25))
    vertices = torch.as_tensor(rest)[None]
    shift = torch.tensor([0.1, -0.2, 0.3])
    moved = layout.position_map(vertices + shift) - layout.position_map(vertices)
    covered = layout.covered
    assert covered.float().mean() > 0.3
    assert torch.allclose(moved[0][:, covered], shift[:, None].expand(3, int(covered.sum())), atol=1e-5)
    # skinning weights of covered texels sum to one (barycentric blends of rows that do)
    assert torch.allclose(layout.skinning[covered].sum(-1), torch.ones(int(covered.sum())), atol=1e-4)


def test_a_position_map_samples_back_to_its_vertices_within_the_texel_size(lite):
    # at 128 texels a texel spans about 1 cm of body; vertices read only texels of their own island (those of
    # islands too small for a texel are interpolated from their mesh neighbours), so the round trip stays within a
    # few texels
    rest = np.asarray(lite.v_template, np.float32)
    layout = UVLayout(lite, 128, rest)
    back = layout.to_vertices(layout.position_map(torch.as_tensor(rest)[None]))[0].numpy()
    error = np.linalg.norm(back - rest, axis=1)
    assert np.median(error) < 0.003 and np.percentile(error, 90) < 0.01 and np.percentile(error, 99) < 0.03
    # no vertex reads another island (UV-adjacent, elsewhere on the body): the worst stays within a few texels
    assert error.max() < 0.1


def test_an_untrained_cvae_is_the_naive_avatar(lite):
    dataset = toy_dataset(lite)
    rig = AvatarRig(lite, dataset)
    network = AvatarCVAE(SIZE, 8, 4, 4).eval()
    centres = torch.tensor([[0.0, 1.0, 3.0]])
    with torch.no_grad():
        prediction = rig.predict(network, [1], centres)
    assert torch.equal(prediction.offsets, torch.zeros_like(prediction.offsets))
    assert torch.allclose(prediction.texture[0], rig.mean_texture)
    assert torch.allclose(prediction.posed, rig.posed(rig.template([1]), [1]))


def test_the_texture_head_speaks_in_units_of_the_frames_residual_inside_the_mask():
    network = AvatarCVAE(SIZE, 8, 4, 4)
    residual = torch.zeros(2, 3, SIZE, SIZE)
    residual[:, 0] = 0.05
    residual[:, 1] = 9.0  # outside the mask: does not count
    residual[:, 1, : SIZE // 2] = 0.02
    mask = torch.zeros(2, SIZE, SIZE, dtype=torch.bool)
    mask[:, : SIZE // 2] = True
    network.set_texture_scale(residual, mask)
    # per channel, the root mean square inside the mask; a channel without residual keeps the unit 1
    assert torch.allclose(network.texture_scale, torch.tensor([0.05, 0.02, 1.0]))
    torch.nn.init.normal_(network.texture_head.weight)
    hidden, view = torch.randn(1, network.texture_head.in_channels, SIZE, SIZE), torch.randn(1, 3, SIZE, SIZE)
    scaled = network.texture(hidden, view)
    network.texture_scale.fill_(1.0)
    assert torch.allclose(scaled, network.texture(hidden, view) * torch.tensor([0.05, 0.02, 1.0])[:, None, None])


def test_a_local_codes_cell_encodes_and_decodes_its_own_part_of_the_uv_map_only():
    # 4 numbers per 4 x 4 texels: an 8 x 8 grid at 32 texels. Both sides are convolutional, so a cell reaches only
    # the texels within the decoder's receptive field after the code joins at 8 x 8 (under 3 cells, 12 texels);
    # a global code, through its linear layers, reaches every texel
    torch.manual_seed(0)
    local, global_ = AvatarCVAE(SIZE, 8, 4, 4, latent_texels=4).eval(), AvatarCVAE(SIZE, 8, 4, 4).eval()
    assert local.code_size == 4 * 8 * 8 and global_.code_size == 4
    for network in (local, global_):
        for layer in (network.from_latent, network.geometry_head):  # zero at the start: give the code an effect
            torch.nn.init.normal_(layer.weight, std=0.1)
    features, texture = torch.rand(1, 30, SIZE, SIZE), torch.rand(1, 3, SIZE, SIZE)
    position = torch.rand(1, 3, SIZE, SIZE)
    with torch.no_grad():
        code = torch.zeros(1, local.code_size)
        corner = code.reshape(1, 4, 8, 8).clone()
        corner[:, :, 0, 0] = 1.0  # the cell of texels 0 to 3 in both directions
        change = local.decode(corner.flatten(1), features)[0] - local.decode(code, features)[0]
        assert change[0, :, :4, :4].abs().max() > 1e-4
        assert torch.equal(change[0, :, 16:, :], torch.zeros_like(change[0, :, 16:, :]))
        assert torch.equal(change[0, :, :, 16:], torch.zeros_like(change[0, :, :, 16:]))
        far = global_.decode(torch.ones(1, 4), features)[0] - global_.decode(torch.zeros(1, 4), features)[0]
        assert far[0, :, 16:, 16:].abs().max() > 1e-4
        # the encoder: a change of the position map in one corner moves the code of the cells near it only
        moved = position.clone()
        moved[:, :, :4, :4] += 1.0
        mu = (local.encode(texture, moved)[0] - local.encode(texture, position)[0]).reshape(4, 8, 8)
        assert mu[:, 0, 0].abs().max() > 1e-4 and torch.equal(mu[:, 4:, :], torch.zeros_like(mu[:, 4:, :]))
    with pytest.raises(ValueError, match="latent_texels 3"):
        AvatarCVAE(SIZE, 8, 4, 4, latent_texels=3)


def test_code_dropout_decodes_a_dropped_sample_as_z_zero_and_leaves_the_others_their_sampled_code(lite):
    dataset = toy_dataset(lite)
    rig = AvatarRig(lite, dataset)
    torch.manual_seed(0)
    network = AvatarCVAE(SIZE, 8, 4, 4, latent_texels=4).train()
    for layer in (network.from_latent, network.geometry_head):  # zero at the start: give the code an effect
        torch.nn.init.normal_(layer.weight, std=0.1)
    index = np.array([0, 1, 2] * 4)
    centres = torch.tensor([[0.0, 1.0, 3.0]]).expand(len(index), 3)
    with torch.no_grad():
        sampled = rig.predict(network, index, centres, generator=torch.Generator().manual_seed(3))
        dropped = rig.predict(network, index, centres, generator=torch.Generator().manual_seed(3), code_dropout=0.5)
        zero = rig.predict(network, index, centres, z=torch.zeros(len(index), network.code_size))
    as_zero = [torch.allclose(dropped.offsets[b], zero.offsets[b], atol=1e-7) for b in range(len(index))]
    as_sampled = [torch.allclose(dropped.offsets[b], sampled.offsets[b], atol=1e-7) for b in range(len(index))]
    assert 0 < sum(as_zero) < len(index)  # the seed drops some of the twelve samples, not all
    assert all(z != s for z, s in zip(as_zero, as_sampled))  # each is one or the other, and they differ
    assert torch.equal(dropped.mu, sampled.mu)  # the posterior, which the KL term reads, is the encoder's still


def test_the_subject_light_relights_a_texel_for_a_normal_its_frames_did_not_have():
    # colours of albedo times a directional light plus ambient (what a diffuse surface under one distant light
    # gives), 1 % noise, each texel seen in some frames only: the fitted degree-2 irradiance re-lights the mean
    # colour for new normals to within a few per cent, where the mean colour alone is off by its shading
    rng = np.random.default_rng(0)
    frames, texels = 6, 4000
    light = np.array([0.3, 1.0, 0.6]) / np.linalg.norm([0.3, 1.0, 0.6])
    shade = lambda n: 0.35 + 0.65 * np.clip(n @ light, 0, None)  # noqa: E731
    unit = lambda v: v / np.linalg.norm(v, axis=-1, keepdims=True)  # noqa: E731
    albedo = rng.uniform(0.2, 0.9, (texels, 3))
    normals = unit(unit(rng.normal(size=(texels, 3)))[None] + 0.6 * rng.normal(size=(frames, texels, 3)))
    colours = albedo[None] * shade(normals)[..., None] + rng.normal(0, 0.01, (frames, texels, 3))
    weights = (rng.uniform(size=(frames, texels)) > 0.3).astype(float)
    fitted = fit_irradiance(colours, normals, weights)
    assert fitted.fit_error < 0.02 and fitted.spread > 0.2
    seen = weights.sum(0) > 0
    mean_colour = (weights[..., None] * colours).sum(0) / np.maximum(weights.sum(0), 1)[:, None]
    mean_irradiance = (weights * fitted(normals)).sum(0) / np.maximum(weights.sum(0), 1)
    new = unit(rng.normal(size=(texels, 3)))
    truth = albedo * shade(new)[:, None]
    relit = mean_colour * relight_ratio(fitted, new, mean_irradiance)[:, None]
    rms = lambda error: float(np.sqrt((error[seen] ** 2).mean()))  # noqa: E731
    assert rms(relit - truth) < 0.03 < 0.1 < rms(mean_colour - truth)


def test_a_shaded_rig_relights_the_mean_texture_for_a_turned_body(lite):
    # frames of the body turned about the vertical by 0 to 60 degrees, each texture its albedo times the light at
    # the posed surface's normals: the shaded rig fits the light from the training frames and re-lights the mean
    # texture for the test frame (turned farthest) closer to its texture than the mean texture is
    dataset = toy_dataset(lite)
    count = len(dataset.frames)
    dataset.pose[:] = 0.0
    dataset.pose[:, 0, 1] = np.radians(np.linspace(0, 60, count))
    dataset.offsets[:] = 0.0
    lbs = LBS(lite, torch.float32)
    layout = UVLayout(lite, SIZE, dataset.v_shaped[0])
    posed = lbs(pose=torch.as_tensor(dataset.pose)).vertices
    normals = layout.normal_map(torch.stack([vertex_normals(v, torch.as_tensor(np.asarray(lite.f))) for v in posed]))
    light = torch.tensor([0.3, 1.0, 0.6]) / np.linalg.norm([0.3, 1.0, 0.6])
    shade = 0.35 + 0.65 * torch.einsum("bchw,c->bhw", normals, light).clamp(min=0)
    albedo = np.random.default_rng(1).uniform(0.3, 0.8, (SIZE, SIZE, 3))
    textures = albedo[None] * shade.numpy()[..., None]
    dataset.texture[:] = np.rint(np.clip(textures, 0, 1) * 255).astype(np.uint8)
    dataset.mean_texture[:] = dataset.texture[:-1].mean(0) / 255.0
    covered = layout.covered.numpy()
    rig = AvatarRig(lite, dataset, shaded=True)
    relit = (rig.mean_texture * rig.relight([count - 1]))[0].permute(1, 2, 0).numpy()
    target = dataset.texture[-1] / 255.0
    rms = lambda image: float(np.sqrt(((image - target)[covered] ** 2).mean()))  # noqa: E731
    assert rms(relit) < 0.5 * rms(dataset.mean_texture)
    unshaded = AvatarRig(lite, dataset).relight([count - 1])
    assert torch.equal(unshaded, torch.ones_like(unshaded))


def test_the_rig_puts_actions_fitted_with_other_shapes_on_the_subjects_one_body(lite):
    # one clothed body (the model with offsets, posed), fitted by each action with other betas, as per-action body
    # fits find: each frame's offsets D_i make the fit's LBS(v_shaped_i + D_i) that same surface. The rig poses the
    # subject's one body (mean training betas, placed on each fit's body) and re-expresses every frame's offsets on
    # it: the naive avatar of a test frame fitted with a third shape then lands on the surface far closer than the
    # test fit's v_shaped plus the training actions' mean D does
    dataset = toy_dataset(lite)
    count = len(dataset.frames)
    lbs = LBS(lite, torch.float64)
    tensor = lambda array: torch.as_tensor(np.asarray(array, np.float64))  # noqa: E731
    truth = lbs(pose=tensor(dataset.pose))
    surface = lbs.repose(truth.v_shaped + tensor(dataset.offsets), truth)
    shapes = np.zeros((count, lite.num_shape))
    # a few centimetres of shape each way (0.5 of the first beta moves the tiny model's vertices by 19 mm on
    # average, 0.1 of the second by 25 mm)
    shapes[: count // 2, 0], shapes[count // 2 : -1, 0], shapes[-1, 1] = 0.5, -0.5, 0.1
    dataset.betas[:] = shapes
    # each fit puts its root joint where the body's is, as a fit to the body's keypoints does
    dataset.transl[:] = (truth.joints[:, 0] - lbs(tensor(shapes), pose=tensor(dataset.pose)).joints[:, 0]).numpy()
    fits = lbs(tensor(shapes), pose=tensor(dataset.pose), translation=tensor(dataset.transl))
    dataset.v_shaped[:] = fits.v_shaped.numpy()
    dataset.offsets[:] = (lbs.inverse(surface, fits) - fits.v_shaped).numpy()
    rig = AvatarRig(lite, dataset)
    assert torch.allclose(rig.target, surface.float(), atol=1e-5)
    every = np.arange(count)
    assert torch.allclose(rig.posed(rig.v_shaped + rig.offsets, every), rig.target, atol=1e-4)
    test = [count - 1]
    naive = rig.posed(rig.template(test), test)[0].double()
    test_fit = lbs(tensor(shapes[-1:]), None, tensor(dataset.pose[-1:]), tensor(dataset.transl[-1:]))
    per_action = lbs.repose(tensor(dataset.v_shaped[-1] + dataset.offsets[:-1].mean(0))[None], test_fit)[0]
    error = lambda vertices: float((vertices - surface[-1]).norm(dim=-1).mean())  # noqa: E731
    # measured: 3.1 mm against 16.2 mm
    assert error(naive) < 0.005 and error(naive) < 0.5 * error(per_action)


def test_a_frames_pose_fitted_on_the_subjects_body_lands_it_on_the_fits_body(lite):
    # each action's fit found other betas; the fit's joint angles do not put the subject's one body where the fit's
    # body was, the pose fitted on the subject's body does
    dataset = toy_dataset(lite)
    count = len(dataset.frames)
    shapes = np.zeros((count, lite.num_shape), np.float32)
    shapes[: count // 2, 0], shapes[count // 2 :, 0], shapes[:, 1] = 0.5, -0.5, 0.05
    dataset.betas[:] = shapes
    lbs = LBS(lite)
    tensor = lambda array: torch.as_tensor(np.asarray(array, np.float32))  # noqa: E731
    fits = lbs(tensor(shapes), tensor(dataset.expression), tensor(dataset.pose), tensor(dataset.transl)).vertices
    every = np.arange(count)
    error = lambda rig: float((rig.posed(rig.v_shaped, every) - fits).norm(dim=-1).mean())  # noqa: E731
    angles, fitted = AvatarRig(lite, dataset), AvatarRig(lite, dataset, refit_pose=True)
    assert not torch.allclose(fitted.pose, angles.pose)
    # measured: 4.8 mm against 11.6 mm
    assert error(fitted) < 0.6 * error(angles)
    # a body of the same shape is brought back to its pose from every angle 0.1 radians off
    betas = tensor(shapes[:1])
    pose = tensor(dataset.pose[:1]) + 0.1 * torch.randn(
        (1, lite.num_joints, 3), generator=torch.Generator().manual_seed(0)
    )
    body = lbs(betas, pose=tensor(dataset.pose[:1])).vertices
    expression = torch.zeros((1, lite.num_expression))
    found, translation = fit_pose_to_body(lbs, betas, expression, pose, torch.zeros((1, 3)), body)
    distance = lambda pose, translation: float(  # noqa: E731
        (lbs(betas, expression, pose, translation).vertices - body).norm(dim=-1).mean()
    )
    # measured: 3.5 mm from 128 mm
    assert distance(found, translation) < 0.005 and distance(pose, None) > 0.1
    # a body that is already where the other lies keeps its pose: Adam's first steps, about a learning rate each
    # whatever the gradient, would move it away
    exact = tensor(dataset.pose[:1])
    kept, shift = fit_pose_to_body(lbs, betas, expression, exact + 1e-5, torch.zeros((1, 3)), body, steps=5)
    assert torch.equal(kept, exact + 1e-5) and torch.equal(shift, torch.zeros((1, 3)))
    # in a batch, a frame already on its body takes no steps while the other is fitted
    two = lambda tensor: tensor.expand(2, *tensor.shape[1:])  # noqa: E731
    poses, shifts = fit_pose_to_body(
        lbs, two(betas), two(expression), torch.cat([exact, pose]), torch.zeros((2, 3)), two(body)
    )
    assert torch.equal(poses[0], exact[0]) and torch.equal(shifts[0], torch.zeros(3))
    assert distance(poses[1:], shifts[1:]) < 0.005


def test_the_clothed_template_fit_recovers_the_poses_that_the_body_fits_missed(lite):
    # the body fits' poses are off by a few degrees per joint, and each frame's Lite-D offsets absorb the error: the
    # naive avatar, the mean offsets in those poses, misses every frame's surface; fitting each frame's pose with the
    # clothed template to its Lite-D fit brings it back
    dataset = toy_dataset(lite, frames=6)
    count = len(dataset.frames)
    lbs = LBS(lite)
    tensor = lambda array: torch.as_tensor(np.asarray(array, np.float32))  # noqa: E731
    truth = lbs(pose=tensor(dataset.pose))
    clothes = tensor(dataset.offsets[0] + 0.01 * vertex_normals(dataset.v_shaped[0], lite.f))  # the same every frame
    surface = lbs.repose(truth.v_shaped + clothes, truth)
    noise = torch.randn((count, lite.num_joints, 3), generator=torch.Generator().manual_seed(0))
    dataset.pose[:] = (tensor(dataset.pose) + 0.05 * noise * (torch.arange(lite.num_joints) > 0)[None, :, None]).numpy()
    fits = lbs(pose=tensor(dataset.pose))
    dataset.offsets[:] = (lbs.inverse(surface, fits) - fits.v_shaped).numpy()
    every = np.arange(count)
    error = lambda rig: float((rig.posed(rig.template(every), every) - surface).norm(dim=-1).mean())  # noqa: E731
    body_error = lambda rig: float(  # noqa: E731
        (lbs(pose=rig.pose, translation=rig.translation).vertices - truth.vertices).norm(dim=-1).mean()
    )
    body, clothed = AvatarRig(lite, dataset), AvatarRig(lite, dataset, clothed_pose_rounds=2)
    assert torch.allclose(clothed.target, body.target) and torch.allclose(body.target, surface, atol=1e-4)
    # the clothed rig still re-expresses each fit exactly on its own poses
    assert torch.allclose(clothed.posed(clothed.v_shaped + clothed.offsets, every), clothed.target, atol=1e-4)
    # the bare body in the fitted poses lies nearer the true body too: the fit recovers the articulation.
    # measured: 2.4 against 78.8 mm, and the bare body 40 against 83 mm (the twist of a limb moves little surface)
    assert error(clothed) < 0.1 * error(body), (error(clothed), error(body))
    assert body_error(clothed) < 0.7 * body_error(body), (body_error(clothed), body_error(body))


def test_a_rig_fits_each_frame_once_per_round_and_is_built_again_from_its_saved_poses_without_fitting(
    lite, monkeypatch, tmp_path
):
    # a driven rig needs the subject's training frames on its body twice, for the template and for the light; the
    # pose fits, about half a second per frame, run once per frame and round; the evaluation and the driving take the
    # poses that the training's rig fitted
    from smplxlite.avatar import rig as rig_module

    dataset = toy_dataset(lite)
    dataset.betas[: len(dataset.frames) // 2, 0] = 0.3  # another shape per action: the fits move the poses
    settings = dataclasses.replace(AvatarSettings(), clothed_pose_rounds=1)
    assert settings.shading and settings.refit_pose
    fitted, fit = [], rig_module.fit_pose_to_body

    def counted(lbs, betas, *rest):
        fitted.append(len(betas))
        return fit(lbs, betas, *rest)

    monkeypatch.setattr(rig_module, "fit_pose_to_body", counted)
    rounds, own = settings.clothed_pose_rounds, len(dataset.frames)
    alone = AvatarRig.from_settings(lite, dataset, settings)
    driver = toy_dataset(lite, frames=3, seed=1)
    driver_rig = AvatarRig.from_settings(lite, driver, settings)
    assert fitted == [own] * (1 + rounds) + [len(driver.frames)] * (1 + rounds), fitted
    fitted.clear()
    driven = AvatarRig.from_settings(lite, dataset, settings, driver=driver, rows=np.array([0, 2]))
    # the subject's frames on its body once, then once per round with its clothed template, in the batches of its
    # own rig; the driver's frames the same way in the driver's rig; then the driver's two frames on this body
    assert fitted == [own] * (1 + rounds) + [len(driver.frames)] * (1 + rounds) + [2], fitted
    # the same template and light as the rig of the subject alone, whose frames were fitted in the same batches (in
    # batches of another size, Adam's steps near the optimum, about a learning rate whatever the gradient, carry the
    # batch's rounding into the poses: 1 mm of template after two rounds)
    assert torch.equal(driven.template_offsets, alone.template_offsets)
    assert torch.equal(driven.mean_irradiance, alone.mean_irradiance)

    # the poses as training writes them beside the model, read back: the same rigs, to the bit, without a fit but
    # the driver's frames on this body
    alone.saved_poses().write(tmp_path / "subject" / RIG_POSES)
    driver_rig.saved_poses().write(tmp_path / "driver" / RIG_POSES)
    poses, driver_poses = RigPoses.of_avatar(tmp_path / "subject"), RigPoses.of_avatar(tmp_path / "driver")
    assert RigPoses.of_avatar(tmp_path) is None  # a folder without them: the rig fits the poses
    fitted.clear()
    again = AvatarRig.from_settings(lite, dataset, settings, poses=poses)
    driven_again = AvatarRig.from_settings(
        lite, dataset, settings, driver=driver, rows=np.array([0, 2]), poses=poses, driver_poses=driver_poses
    )
    assert fitted == [2], fitted
    for name in ("pose", "translation", "transforms", "offsets", "target", "template_offsets", "mean_irradiance"):
        assert torch.equal(getattr(again, name), getattr(alone, name)), name
    for name in ("pose", "translation", "transforms", "template_offsets", "mean_irradiance"):
        assert torch.equal(getattr(driven_again, name), getattr(driven, name)), name
    # poses of other settings or of another dataset are refused with the reason
    with pytest.raises(AvatarError, match="clothed_pose_rounds 1, the settings ask for True and 2"):
        AvatarRig(lite, dataset, refit_pose=True, clothed_pose_rounds=2, poses=poses)
    with pytest.raises(AvatarError, match="another dataset"):
        AvatarRig.from_settings(lite, driver, settings, poses=poses)
    with pytest.raises(AvatarError, match=r"body poses have shapes .* not \(R,\), \(R, "):
        short = dataclasses.replace(poses, body_pose=poses.body_pose[1:])
        AvatarRig.from_settings(lite, dataset, settings, poses=short)
    with pytest.raises(AvatarError, match="not a rig's poses, missing"):
        np.savez(tmp_path / "other.npz", pose=np.zeros(3))
        RigPoses.load(tmp_path / "other.npz")


def test_training_lowers_the_loss_logs_the_latent_and_writes_the_model(lite, tmp_path):
    save_dataset(tmp_path / "dataset.npz", toy_dataset(lite))
    settings = dataclasses.replace(SMALL, epochs=30)
    final = _train(lite, tmp_path, settings)
    table = read_summary(tmp_path / "out", "avatar_training")
    assert len(table) == 30 * 3 * 2 and final["step"] == len(table) - 1  # epochs x frames x cameras
    first, last = table[table.epoch == 0], table[table.epoch == 29]
    # the offsets and the brightness follow the pose: the decoder learns them from the pose maps. The texture head
    # steps in units of the frames' own residual (AvatarCVAE.set_texture_scale), about 0.08 of the colour range here,
    # so 180 steps take it about 60 % of the way (80 % when it stepped in colour values, which on real data is unstable)
    assert last.texture.mean() < 0.5 * first.texture.mean() and last.geometry.mean() < 0.85 * first.geometry.mean()
    latent = read_summary(tmp_path / "out", "avatar_latent")
    assert len(latent) == 30 * settings.latent_size and {"kl", "mu_variance", "active"} <= set(latent.columns)
    network = load_network(tmp_path / "out" / "model.pt", settings, lite.num_vertices)
    assert network.latent_size == settings.latent_size
    # the texture head's unit: the training frames' textures less the re-lit mean, inside M_T
    dataset = toy_dataset(lite)
    rig = AvatarRig.from_settings(lite, dataset, settings, poses=RigPoses.of_avatar(tmp_path / "out"))
    train = dataset.rows("train")
    with torch.no_grad():
        residual = rig.texture[train] - rig.mean_texture * rig.relight(train)
    mask = rig.texture_mask[train][:, None]
    expected = ((residual**2 * mask).sum(dim=(0, 2, 3)) / mask.sum(dim=(0, 2, 3))).sqrt()
    assert torch.allclose(network.texture_scale, expected, rtol=1e-4)
    # a model saved before the head had a unit speaks in colour values, as it was trained
    saved = torch.load(tmp_path / "out" / "model.pt", weights_only=True)
    del saved["network"]["texture_scale"]
    torch.save(saved, tmp_path / "colour_unit.pt")
    assert torch.equal(
        load_network(tmp_path / "colour_unit.pt", settings, lite.num_vertices).texture_scale, torch.ones(3)
    )


def test_max_grad_norm_scales_larger_gradients_down_to_it_and_the_norm_before_clipping_is_logged(
    lite, tmp_path, monkeypatch
):
    save_dataset(tmp_path / "dataset.npz", toy_dataset(lite))
    clipped_norms = []
    clip = torch.nn.utils.clip_grads_with_norm_

    def recording(parameters, max_norm, total_norm, foreach=None):
        parameters = list(parameters)
        clip(parameters, max_norm, total_norm, foreach)
        gradients = [p.grad for p in parameters if p.grad is not None]
        clipped_norms.append(float(torch.nn.utils.get_total_norm(gradients)))

    monkeypatch.setattr(torch.nn.utils, "clip_grads_with_norm_", recording)
    _train(lite, tmp_path, SMALL, out="free", checkpoints="free_checkpoints")
    assert clipped_norms == []  # 0: off
    free = read_summary(tmp_path / "free", "avatar_training")
    bound = 0.5 * float(free.grad_norm.min())  # below every step's norm: every step is clipped
    _train(lite, tmp_path, dataclasses.replace(SMALL, max_grad_norm=bound), out="clipped")
    clipped = read_summary(tmp_path / "clipped", "avatar_training")
    assert len(clipped_norms) == len(clipped) == len(free)
    # torch divides by the norm plus 1e-6, which counts at this toy's norms of about 1e-3
    np.testing.assert_allclose(clipped_norms, bound * clipped.grad_norm / (clipped.grad_norm + 1e-6), rtol=1e-4)
    assert (clipped.grad_norm > bound).all()  # the logged norm is the one before clipping
    # the first step sees the same gradient either way; the updates after it differ
    assert clipped.loss.iloc[0] == free.loss.iloc[0] and not np.allclose(clipped.loss, free.loss)


def test_training_takes_the_poses_that_the_rig_rule_fitted_and_refuses_those_of_other_settings(
    lite, tmp_path, monkeypatch
):
    from smplxlite.avatar import rig as rig_module
    from smplxlite.avatar.rig import fit_rig_poses

    dataset = toy_dataset(lite)
    dataset.betas[: len(dataset.frames) // 2, 0] = 0.3  # another shape per action: the fits move the poses
    save_dataset(tmp_path / "dataset.npz", dataset)
    settings = dataclasses.replace(SMALL, epochs=1, clothed_pose_rounds=1)
    poses = fit_rig_poses(tmp_path / "dataset.npz", _lite_path(lite, tmp_path), settings, tmp_path / "rig.npz")
    assert len(poses.body_rows) == len(poses.clothed_rows) == len(dataset.frames)
    fitted = []
    monkeypatch.setattr(rig_module, "fit_pose_to_body", lambda *args, **kwargs: fitted.append(args))
    train_avatar(
        tmp_path / "dataset.npz",
        tmp_path / "lite.npz",
        views(),
        settings,
        tmp_path / "out",
        tmp_path / "checkpoints",
        rig_poses_path=tmp_path / "rig.npz",
    )
    assert fitted == []  # built from the file, no pose fitted
    kept = RigPoses.of_avatar(tmp_path / "out")
    for name in ("body_rows", "body_pose", "body_translation", "clothed_rows", "clothed_pose", "clothed_translation"):
        assert np.array_equal(getattr(kept, name), getattr(poses, name)), name
    with pytest.raises(
        AvatarError, match="clothed_pose_rounds 1, the settings ask for True and 2; rerun the avatar_rig"
    ):
        train_avatar(
            tmp_path / "dataset.npz",
            tmp_path / "lite.npz",
            views(),
            dataclasses.replace(settings, clothed_pose_rounds=2),
            tmp_path / "other",
            tmp_path / "checkpoints",
            rig_poses_path=tmp_path / "rig.npz",
        )
    assert not (tmp_path / "other").exists()


def test_image_supervision_renders_the_captured_views_and_logs_both_image_terms(lite, tmp_path):
    from smplxlite.texture import View

    save_dataset(tmp_path / "dataset.npz", toy_dataset(lite))
    cameras = views().cameras
    mask = np.zeros((120, 160), bool)
    mask[10:110, 60:100] = True  # a box about the body's place in the image, as a segmentation would give

    def captured(action, frame):
        return [View(name, camera, np.full((120, 160, 3), 0.5, np.float32), mask) for name, camera in cameras.items()]

    settings = dataclasses.replace(SMALL, epochs=1).for_supervision("image")
    _train(lite, tmp_path, settings, training=TrainingViews(cameras, captured))
    table = read_summary(tmp_path / "out", "avatar_training")
    assert (table.image > 0).all() and table["mask"].notna().all() and np.isfinite(table.loss).all()
    # image supervision weighs no texture term (the appendix's 'Img' row); the column still logs its value
    assert settings.weight("texture") == 0.0 and settings.weight("image") == settings.weight("mask") == 5.0


def test_a_model_of_another_size_is_refused_with_the_sizes_named(lite, tmp_path, caplog):
    save_dataset(tmp_path / "dataset.npz", toy_dataset(lite))
    _train(lite, tmp_path, dataclasses.replace(SMALL, epochs=1))
    with pytest.raises(AvatarError, match=r"another size: channels 8 \(settings: 16\)"):
        load_network(tmp_path / "out" / "model.pt", dataclasses.replace(SMALL, channels=16), lite.num_vertices)
    with pytest.raises(AvatarError, match=r"another size: latent_texels 0 \(settings: 4\)"):
        load_network(tmp_path / "out" / "model.pt", dataclasses.replace(SMALL, latent_texels=4), lite.num_vertices)
    # a model saved before local codes has a global one, and loads as such
    saved = torch.load(tmp_path / "out" / "model.pt", weights_only=True)
    del saved["sizes"]["latent_texels"]
    torch.save(saved, tmp_path / "global.pt")
    assert load_network(tmp_path / "global.pt", SMALL, lite.num_vertices).latent_texels == 0
    # a model trained with other rig settings loads, with a warning that names them
    with caplog.at_level("WARNING", logger="smplxlite.avatar.train"):
        flipped = dataclasses.replace(SMALL, refit_pose=not SMALL.refit_pose)
        load_network(tmp_path / "out" / "model.pt", flipped, lite.num_vertices)
    assert f"refit_pose {SMALL.refit_pose}, used with {not SMALL.refit_pose}" in caplog.text


def test_the_decoder_drives_a_signal_beyond_the_training_frames_as_the_nearest_one_they_showed(lite, tmp_path, caplog):
    dataset = toy_dataset(lite)
    save_dataset(tmp_path / "dataset.npz", dataset)
    _train(lite, tmp_path, dataclasses.replace(SMALL, epochs=1))
    network = load_network(tmp_path / "out" / "model.pt", SMALL, lite.num_vertices)
    rig = AvatarRig(lite, dataset)
    train = dataset.rows("train")
    with torch.no_grad():
        maps = rig.condition(train)
    # the range is the training frames' own, texel by texel
    assert torch.equal(network.condition_low, maps.amin(0)) and torch.equal(network.condition_high, maps.amax(0))
    unbounded = load_network(tmp_path / "out" / "model.pt", SMALL, lite.num_vertices)
    unbounded.condition_low.fill_(-torch.inf)
    unbounded.condition_high.fill_(torch.inf)
    z = torch.zeros(len(train), SMALL.latent_size)
    far = maps * 10.0  # ten times the training frames' rotations and face displacements
    with torch.no_grad():
        # a training frame is decoded as it was trained
        assert torch.equal(network.decode(z, maps)[0], unbounded.decode(z, maps)[0])
        # a signal beyond the range as the one clamped into it, which differs from extrapolating it
        clamped = torch.maximum(torch.minimum(far, network.condition_high), network.condition_low)
        assert torch.equal(network.decode(z, far)[0], unbounded.decode(z, clamped)[0])
        assert not torch.allclose(unbounded.decode(z, far)[0], unbounded.decode(z, clamped)[0])
    # a model saved before the range was kept loads unbounded, with a warning
    saved = torch.load(tmp_path / "out" / "model.pt", weights_only=True)
    for key in ("condition_low", "condition_high"):
        del saved["network"][key]
    torch.save(saved, tmp_path / "old.pt")
    with caplog.at_level("WARNING", logger="smplxlite.avatar.train"):
        old = load_network(tmp_path / "old.pt", SMALL, lite.num_vertices)
    assert "not clamped" in caplog.text and torch.isinf(old.condition_high).all()


def test_a_nan_loss_stops_training_with_the_step_and_the_last_checkpoint_named(lite, tmp_path, monkeypatch):
    import re

    # the third training frame's pose and face maps turn NaN (the dataset stage refuses NaN in its inputs, and the
    # rig's template and light average over every training frame, so the NaN enters where only that frame reads it)
    condition = AvatarRig.condition

    def poisoned(rig, index):
        maps = condition(rig, index)
        return torch.where(torch.as_tensor(np.isin(np.atleast_1d(index), [2]))[:, None, None, None], np.nan, maps)

    monkeypatch.setattr(AvatarRig, "condition", poisoned)
    save_dataset(tmp_path / "dataset.npz", toy_dataset(lite))
    settings = dataclasses.replace(SMALL, checkpoint_every=1)
    with pytest.raises(
        AvatarError, match=r"step \d+ \(epoch 0, move frame 2 camera [ab]\): the loss is not finite"
    ) as raised:
        _train(lite, tmp_path, settings)
    step = int(re.search(r"step (\d+)", str(raised.value)).group(1))
    # a checkpoint after every step: the last good one is the step before the failure
    expected = f"last.pt (step {step})" if step else "last good checkpoint: none yet"
    assert expected in str(raised.value)
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_training_killed_at_a_checkpoint_resumes_to_the_uninterrupted_result(lite, tmp_path):
    save_dataset(tmp_path / "dataset.npz", toy_dataset(lite))
    lite_path = _lite_path(lite, tmp_path)
    settings = dataclasses.replace(SMALL, epochs=30, checkpoint_every=10)
    train_avatar(tmp_path / "dataset.npz", lite_path, views(), settings, tmp_path / "whole", tmp_path / "whole_ckpt")
    script = (
        "import dataclasses, sys; sys.path.insert(0, sys.argv[1]);"
        "from tests.test_avatar import SMALL, views; from smplxlite.avatar.train import train_avatar;"
        "s = dataclasses.replace(SMALL, epochs=30, checkpoint_every=10);"
        "train_avatar(sys.argv[2], sys.argv[3], views(), s, sys.argv[4], sys.argv[5])"
    )
    checkpoint = tmp_path / "ckpt" / "last.pt"
    job = subprocess.Popen(
        [
            sys.executable,
            "-c",
            script,
            str(Path(__file__).parents[1]),
            str(tmp_path / "dataset.npz"),
            str(lite_path),
            str(tmp_path / "out"),
            str(tmp_path / "ckpt"),
        ]
    )
    deadline = time.monotonic() + 120
    while not checkpoint.exists() and job.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    os.kill(job.pid, signal.SIGKILL)
    job.wait()
    assert checkpoint.exists() and not (tmp_path / "out").exists(), "the job finished before it could be killed"
    train_avatar(tmp_path / "dataset.npz", lite_path, views(), settings, tmp_path / "out", tmp_path / "ckpt")
    whole = read_summary(tmp_path / "whole", "avatar_training")
    resumed = read_summary(tmp_path / "out", "avatar_training")
    assert len(resumed) == len(whole) == 30 * 3 * 2
    # the same samples and noise after the resume: CPU float arithmetic gives the same losses to 1e-5
    np.testing.assert_allclose(resumed.loss.to_numpy(), whole.loss.to_numpy(), rtol=1e-5)


def test_a_checkpoint_of_other_settings_is_not_resumed(lite, tmp_path, caplog, monkeypatch):
    save_dataset(tmp_path / "dataset.npz", toy_dataset(lite))
    with monkeypatch.context() as patch:  # keep the checkpoint, as an interrupted run leaves it
        patch.setattr(Path, "unlink", lambda self, missing_ok=False: None)
        _train(lite, tmp_path, dataclasses.replace(SMALL, epochs=1), out="a", checkpoints="ckpt")
    assert (tmp_path / "ckpt" / "last.pt").is_file()
    with caplog.at_level("WARNING"):
        other = dataclasses.replace(SMALL, epochs=1, learning_rate=1e-3)
        _train(lite, tmp_path, other, out="b", checkpoints="ckpt")
    assert "a checkpoint of other settings (learning_rate); training from the start" in caplog.text
    assert read_summary(tmp_path / "b", "avatar_training").step.iloc[0] == 0
    assert not (tmp_path / "ckpt" / "last.pt").exists()  # removed once the model is written


def test_a_subject_without_training_frames_stops_with_the_subject_named(lite, tmp_path):
    from smplxlite.avatar import ActionInputs, build_dataset

    action = ActionInputs("walking", "test", [0], [], [], [], str(tmp_path))
    with pytest.raises(AvatarError, match="subject s07: no action with split 'train'"):
        build_dataset("s07", [action], lite, tmp_path, SIZE, tmp_path / "dataset.npz")


def test_a_frame_without_a_texture_is_skipped_and_counted(lite, tmp_path):
    from smplxlite.avatar import ActionInputs, build_dataset, load_dataset
    from smplxlite.io.body_fit import BodyFitFile, write_body_fit
    from smplxlite.io.images import write_image
    from smplxlite.io.lited import write_lited
    from smplxlite.io.meshes import Mesh

    frames = [0, 1, 2]
    fit = BodyFitFile(
        frames=np.array(frames),
        betas=np.zeros(lite.num_shape, np.float32),
        pose=np.zeros((3, lite.num_joints, 3), np.float32),
        transl=np.zeros((3, 3), np.float32),
        expression=np.zeros((3, lite.num_expression), np.float32),
        keypoints=np.zeros((3, 118, 3), np.float32),
        model=str(lite.meta.get("source", "anny")),
        joint_names=np.asarray(lite.joint_names),
    )
    write_body_fit(tmp_path / "body_fit" / "fit.npz", fit)
    mesh = Mesh(np.asarray(lite.v_template), np.asarray(lite.f), uvs=lite.vt, uv_faces=lite.ft)
    for frame in frames:
        write_lited(tmp_path / "lited", frame, mesh, np.zeros((lite.num_vertices, 3)))
    for frame in (0, 2):  # frame 1 has no texture
        write_image(tmp_path / "textured" / f"{frame:06d}.png", np.full((64, 64, 3), 0.5, np.float32))
        write_image(tmp_path / "textured" / f"{frame:06d}_seen.png", np.ones((64, 64, 3), np.float32))
    write_image(tmp_path / "mean" / "mean_texture.png", np.full((64, 64, 3), 0.5, np.float32))
    write_image(tmp_path / "mean" / "uv_mask.png", np.ones((64, 64, 3), np.float32))
    action = ActionInputs(
        "greeting", "train", frames, [tmp_path / "lited"], [tmp_path / "textured"], [], str(tmp_path / "body_fit")
    )
    dataset = build_dataset("s01", [action], lite, tmp_path / "mean", SIZE, tmp_path / "dataset.npz")
    assert list(dataset.frames) == [0, 2] and list(dataset.skipped) == ["greeting/1"]
    assert load_dataset(tmp_path / "dataset.npz").texture.shape == (2, SIZE, SIZE, 3)
    assert not dataset.face_valid.any()  # no triangulation folder: no face keypoints, not a failure
    assert dataset.mean_texture_full.shape == (64, 64, 3)
    # textures without a feature to align: the alignment moves neither texels nor vertices
    aligned = build_dataset(
        "s01", [action], lite, tmp_path / "mean", SIZE, tmp_path / "aligned.npz", alignment_rounds=2
    )
    np.testing.assert_allclose(aligned.offsets, dataset.offsets, atol=1e-7)
    np.testing.assert_array_equal(aligned.texture, dataset.texture)
    np.testing.assert_allclose(aligned.mean_texture_full, dataset.mean_texture_full, atol=1e-6)


def test_the_workflow_lists_the_avatar_keys_and_supervisions_of_the_library():
    # common.smk writes them out (importing the avatar package at every workflow start would load torch)
    import re

    from smplxlite.avatar import DRIVING_KEYS, SUPERVISIONS

    text = (Path(__file__).parents[1] / "workflow" / "rules" / "common.smk").read_text()
    listed = {
        name: re.findall(r'"(\w+)"', re.search(name + r" = \(([^)]*)\)", text).group(1))
        for name in ("DRIVING_KEYS", "SUPERVISIONS")
    }
    assert tuple(listed["DRIVING_KEYS"]) == DRIVING_KEYS and tuple(listed["SUPERVISIONS"]) == tuple(SUPERVISIONS)


def _train(lite, tmp_path, settings: AvatarSettings, out: str = "out", checkpoints: str = "checkpoints", training=None):
    """Train on tmp_path/dataset.npz into tmp_path/out, checkpoints in tmp_path/checkpoints."""
    return train_avatar(
        tmp_path / "dataset.npz",
        _lite_path(lite, tmp_path),
        training or views(),
        settings,
        tmp_path / out,
        tmp_path / checkpoints,
    )


def _lite_path(lite, tmp_path) -> Path:
    from smplxlite.body.model import save_body_model

    path = tmp_path / "lite.npz"
    if not path.exists():
        save_body_model(path, lite)
    return path
