"""The body fit: its reduced forward model, projection, and accuracy on the tiny synthetic capture against the
ground-truth body parameters; bad inputs."""

from __future__ import annotations

import dataclasses
import json
import logging

import numpy as np
import pytest
import torch

from smplxlite.body.keypoints import BODY, FACE, LEFT_HAND, RIGHT_HAND
from smplxlite.body.lbs import LBS
from smplxlite.body.model import load_body_model
from smplxlite.body_fit import BodyFitError, BodyFitSettings, fit_action, fit_sequence, fit_subject_shape
from smplxlite.body_fit.keypoint_model import joint_groups, keypoint_body_model
from smplxlite.body_fit.losses import LIMBS, limb_lengths
from smplxlite.geometry import Projection, intrinsics, look_at
from smplxlite.io.body_fit import BodyFitFileError, BodyShapeFile, read_body_fit, read_body_shape, write_body_shape
from smplxlite.io.cameras import CameraFileError, read_cameras_json, write_cameras_json
from smplxlite.io.keypoints import read_keypoints3d, read_smpl
from smplxlite.scoring import keypoint_jitter
from tests.conftest import TINY_FIT_FRAMES as FRAMES  # the frames of the tiny_fit fixture


def test_reduced_model_gives_the_full_models_keypoints_and_joints(chain_model):
    full, reduced = LBS(chain_model, torch.float64), LBS(keypoint_body_model(chain_model), torch.float64)
    rng = np.random.default_rng(0)
    arguments = dict(
        betas=torch.tensor(rng.normal(size=(2, 5))),
        expression=torch.tensor(rng.normal(size=(2, 3))),
        pose=torch.tensor(rng.normal(scale=0.4, size=(2, 4, 3))),
        translation=torch.tensor(rng.normal(size=(2, 3))),
    )
    a, b = full(**arguments), reduced(**arguments)
    torch.testing.assert_close(full.keypoints(a), reduced.keypoints(b), rtol=0, atol=1e-12)
    torch.testing.assert_close(a.joints, b.joints, rtol=0, atol=1e-12)


def test_projection_matches_opencv():
    K = intrinsics(640, 480, 70.0)
    cameras = [
        look_at([2.0, 1.5, 2.0], [0, 1, 0], K, 640, 480, dist=[-0.2, 0.05, 0.001, -0.002, 0.01]),
        look_at([-2.0, 1.0, 1.0], [0, 1, 0], K, 640, 480, dist=[0.1, -0.02, 0, 0, 0, 0.01, 0.002, 0.0]),
    ]
    points = np.random.default_rng(1).uniform([-0.5, 0.3, -0.5], [0.5, 1.8, 0.5], (2, 30, 3))
    pixels, depth = Projection(cameras, dtype=torch.float64)(torch.tensor(points))
    for index, camera in enumerate(cameras):
        expected = camera.project(points.reshape(-1, 3)).reshape(2, 30, 2)
        np.testing.assert_allclose(pixels[:, index].numpy(), expected, atol=1e-6)
        np.testing.assert_allclose(
            depth[:, index].numpy(), camera.world_to_camera(points.reshape(-1, 3))[:, 2].reshape(2, 30), atol=1e-9
        )


def test_joint_groups_of_the_open_model(anny_model_file):
    model = load_body_model(anny_model_file)
    groups = joint_groups(model)
    names = [str(name) for name in model.joint_names]
    assert {names[j] for j in groups.face} == {"eye.L", "eye.R"}
    assert all(names[j].endswith(".L") and ("finger" in names[j] or "metacarpal" in names[j]) for j in groups.left_hand)
    assert len(groups.left_hand) == len(groups.right_hand) == 19
    assert "wrist.L" in {names[j] for j in groups.body} and 0 not in groups.body
    assert len(groups.body) + len(groups.hands) + len(groups.face) == model.num_joints - 1


def _truth(root, model):
    lbs = LBS(model, torch.float64)
    truth = [json.loads((root / "gt" / "body" / f"{frame:06d}.json").read_text())[0] for frame in FRAMES]
    tensor = lambda key: torch.tensor(np.array([t[key] for t in truth]), dtype=torch.float64)  # noqa: E731
    output = lbs(
        betas=tensor("shapes")[:, 0],
        expression=tensor("expression")[:, 0],
        pose=tensor("pose"),
        translation=tensor("translation"),
    )
    return lbs, output


def test_fit_meets_the_joint_and_vertex_goals_on_the_tiny_capture(tiny_fit, anny_model_file):
    root, _, out, fit = tiny_fit
    model = load_body_model(anny_model_file)
    lbs, truth = _truth(root, model)
    frames = len(FRAMES)
    tensor = lambda array: torch.tensor(array, dtype=torch.float64)  # noqa: E731
    ours = lbs(
        betas=tensor(np.repeat(fit.betas[None], frames, 0)),
        expression=tensor(fit.expression),
        pose=tensor(fit.pose),
        translation=tensor(fit.translation),
    )
    joint_error = (ours.joints - truth.joints).norm(dim=-1).mean() * 1000
    vertex_error = (ours.vertices - truth.vertices).norm(dim=-1).mean() * 1000
    # goals of the fitting issue: joints within 20 mm and body vertices within 25 mm of the true body
    assert joint_error <= 20.0, f"mean joint error {joint_error:.1f} mm"
    assert vertex_error <= 25.0, f"mean vertex error {vertex_error:.1f} mm"


def test_fit_is_smoother_than_the_triangulated_keypoints(tiny_fit):
    root, keypoints3d_dir, _, fit = tiny_fit
    truth = np.stack([read_keypoints3d(root / "gt" / "keypoints3d" / f"{frame:06d}.json")[:, :3] for frame in FRAMES])
    triangulated = np.stack([read_keypoints3d(keypoints3d_dir / f"{frame:06d}.json") for frame in FRAMES])
    # jitter: the acceleration that the truth does not have, over keypoints triangulated in every frame
    jitter = keypoint_jitter(np.asarray(FRAMES), fit.keypoints, triangulated, truth)
    assert jitter["jitter_fit"] < jitter["jitter_triangulated"]


def test_fit_files_follow_easymocaps_layout(tiny_fit, anny_model_file):
    root, _, out, fit = tiny_fit
    model = load_body_model(anny_model_file)
    lbs, truth = _truth(root, model)
    for index, frame in enumerate(FRAMES):
        parameters = read_smpl(out / "smpl" / f"{frame:06d}.json")
        assert parameters.poses.shape == (3 * model.num_joints,) and np.all(parameters.poses[:3] == 0)
        assert parameters.model == model.meta["source"]
        # EasyMocap's convention: vertices = R(Rh) body(poses, shapes) + Th, the body without its global rotation
        pose = torch.tensor(parameters.poses.reshape(-1, 3))[None]
        body = lbs(
            betas=torch.tensor(parameters.shapes)[None], expression=torch.tensor(parameters.expression)[None], pose=pose
        )
        rotation = _rotation(parameters.Rh)
        vertices = body.vertices[0].numpy() @ rotation.T + parameters.Th
        direct = lbs(
            betas=torch.tensor(fit.betas)[None],
            expression=torch.tensor(fit.expression[index])[None],
            pose=torch.tensor(fit.pose[index])[None],
            translation=torch.tensor(fit.translation[index])[None],
        )
        np.testing.assert_allclose(vertices, direct.vertices[0].numpy(), atol=1e-5)
    written = read_body_fit(out / "fit.npz")
    assert list(written.frames) == FRAMES and written.pose.shape == (len(FRAMES), model.num_joints, 3)
    assert written.model == model.meta["source"] and list(written.joint_names) == list(model.joint_names)
    assert not written.is_smplx
    np.testing.assert_allclose(written.pose, fit.pose, atol=1e-6)  # float32 in the file
    summary = (out / "summary.tsv").read_text().splitlines()
    assert summary[0].startswith("frame\tbody_keypoints") and len(summary) == len(FRAMES) + 1


def _rotation(rotvec):
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(rotvec).as_matrix()


def test_a_frame_without_keypoints_is_fitted_from_its_neighbours(anny_model_file):
    model = load_body_model(anny_model_file)
    lbs = LBS(model, torch.float64)
    pose = torch.zeros(3, model.num_joints, 3, dtype=torch.float64)
    pose[:, 0, 1] = torch.tensor([0.0, 0.1, 0.2])
    output = lbs(pose=pose, translation=torch.tensor([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.02, 0.0, 0.0]]))
    keypoints = np.concatenate([lbs.keypoints(output).numpy(), np.ones((3, 118, 1))], axis=-1)
    keypoints[1] = 0.0  # nobody found in the middle frame
    fit = fit_sequence(model, keypoints, BodyFitSettings(iterations=(20, 20, 30, 10, 10)))
    assert np.all(np.isfinite(fit.pose)) and np.all(np.isfinite(fit.keypoints))
    middle = lbs.keypoints(output)[1, BODY].numpy()
    assert np.linalg.norm(fit.keypoints[1, BODY] - middle, axis=-1).mean() < 0.05


def test_keypoints_far_off_their_limbs_are_left_out(anny_model_file):
    """A wrist, an ankle and a small toe triangulated 0.3 to 0.7 m off (two views agreeing on a guess) are dropped,
    and the arm and the foot are fitted from the rest: the ankle, not the toes and the heel that it spoils the limbs
    of; without the check the fit follows them."""
    model = load_body_model(anny_model_file)
    lbs = LBS(model, torch.float64)
    pose = torch.zeros(3, model.num_joints, 3, dtype=torch.float64)
    pose[:, 0, 1] = torch.tensor([0.0, 0.1, 0.2])
    truth = lbs.keypoints(lbs(pose=pose)).numpy()
    keypoints = np.concatenate([truth, np.ones((3, 118, 1))], axis=-1)
    keypoints[1, 7, :3] += [0.7, 0.0, 0.2]  # left wrist (body25)
    keypoints[2, 20, :3] += [0.0, 0.0, 0.5]  # left small toe
    keypoints[0, 11, :3] += [0.0, 0.0, -0.3]  # right ankle
    settings = BodyFitSettings(iterations=(20, 20, 30, 10, 10))
    fit = fit_sequence(model, keypoints, settings)
    assert sorted(zip(*np.nonzero(fit.dropped))) == [(0, 11), (1, 7), (2, 20)]
    elbow_wrist = [6, 7]
    assert np.linalg.norm(fit.keypoints[1, elbow_wrist] - truth[1, elbow_wrist], axis=-1).max() < 0.03
    assert np.linalg.norm(fit.keypoints[2, 20] - truth[2, 20]) < 0.03
    assert np.linalg.norm(fit.keypoints[0, 11] - truth[0, 11]) < 0.03
    trusting = fit_sequence(model, keypoints, dataclasses.replace(settings, limb_outlier_fraction=100.0))
    assert not trusting.dropped.any()
    assert np.linalg.norm(trusting.keypoints[1, 7] - truth[1, 7]) > 0.1


def test_the_subject_shape_is_fitted_on_all_its_actions_and_held_in_each(anny_model_file, tmp_path):
    """The mean of the shapes fitted on each of two actions recovers the body's limbs; a fit given that shape has no
    shape stage of its own and holds it through the refine stage that would free it; the smoothness term does not
    span two actions."""
    from smplxlite.body_fit.fit import _Problem
    from smplxlite.io.keypoints import write_keypoints3d

    model = load_body_model(anny_model_file)
    lbs = LBS(model, torch.float64)
    betas = np.zeros(model.num_shape)
    betas[:6] = [0.6, -0.4, 0.3, 0.5, -0.5, 0.2]
    pose = torch.zeros(6, model.num_joints, 3, dtype=torch.float64)
    pose[:, 0, 1] = torch.tensor([0.0, 0.1, 0.2, 1.0, 1.1, 1.2])  # two actions that turn the other way
    truth = lbs.keypoints(lbs(betas=torch.tensor(betas)[None].repeat(6, 1), pose=pose)).numpy()
    keypoints = np.concatenate([truth, np.ones((6, 118, 1))], axis=-1)
    folders = [tmp_path / "s01" / action / "triangulation" / "000000" for action in ("greeting", "walking")]
    for index, frame in enumerate([0, 1, 2, 0, 1, 2]):
        write_keypoints3d(folders[index // 3] / f"{frame:06d}.json", keypoints[index])
    settings = BodyFitSettings(iterations=(20, 20, 30, 10, 10))
    fitted = fit_subject_shape(folders, anny_model_file, settings, tmp_path / "s01" / "body_shape.json")
    rest = lambda shape: lbs.keypoints(lbs(betas=torch.tensor(shape)[None]))[0].numpy()  # noqa: E731
    limbs = limb_lengths(rest(betas), LIMBS)
    assert np.abs(limb_lengths(rest(fitted), LIMBS) - limbs).max() < 0.002  # the mean shape's are 28 mm off
    assert read_body_shape(tmp_path / "s01" / "body_shape.json").actions == ["greeting", "walking"]
    assert settings.free_shape_in_refine
    fit = fit_sequence(model, keypoints[:3], settings, betas=fitted)
    assert "shape" not in [stage["stage"] for stage in fit.stages]
    np.testing.assert_array_equal(fit.betas, fitted)
    # runs of three frames within one action only: 0-1-2 and 3-4-5, not 1-2-3 nor 2-3-4
    problem = _Problem(model, keypoints, settings, None, None, segments=np.array([0, 0, 0, 1, 1, 1]))
    assert problem.smooth_weight.tolist() == [1.0, 0.0, 0.0, 1.0]
    with pytest.raises(BodyFitError, match="shape components"):
        fit_sequence(model, keypoints, settings, betas=np.zeros(3))
    with pytest.raises(BodyFitError, match="one label per frame"):
        fit_sequence(model, keypoints, settings, segments=np.zeros(2))


def test_the_subject_shape_is_the_mean_of_its_actions_shapes(anny_model_file, tmp_path):
    """Two actions of bodies of different shapes: the subject's shape is the mean of the shapes that each action's
    own fit finds, and its rest mesh lies within 2 mm of the mean of the two true rest meshes."""
    from smplxlite.io.keypoints import write_keypoints3d

    model = load_body_model(anny_model_file)
    lbs = LBS(model, torch.float64)
    shapes = np.zeros((2, model.num_shape))
    shapes[0, :6] = [0.6, -0.4, 0.3, 0.5, -0.5, 0.2]
    shapes[1, :6] = [-0.2, 0.4, -0.3, -0.1, 0.5, -0.4]
    pose = torch.zeros(3, model.num_joints, 3, dtype=torch.float64)
    pose[:, 0, 1] = torch.tensor([0.0, 0.1, 0.2])
    settings = BodyFitSettings(iterations=(20, 20, 30, 10, 10))
    folders, own = [], []
    for shape, action in zip(shapes, ("greeting", "walking")):
        truth = lbs.keypoints(lbs(betas=torch.tensor(shape)[None].repeat(3, 1), pose=pose)).numpy()
        keypoints = np.concatenate([truth, np.ones((3, 118, 1))], axis=-1)
        folders.append(tmp_path / "s01" / action / "triangulation" / "000000")
        for frame in range(3):
            write_keypoints3d(folders[-1] / f"{frame:06d}.json", keypoints[frame])
        own.append(fit_sequence(model, keypoints, settings).betas)
    fitted = fit_subject_shape(folders, anny_model_file, settings, tmp_path / "s01" / "body_shape.json")
    rest = lambda shape: lbs(betas=torch.tensor(np.asarray(shape, dtype=np.float64))[None]).v_shaped[0].numpy()  # noqa: E731
    # to the rounding that L-BFGS in float32 carries from one run to another (up to 1e-2 of a weak coefficient)
    assert np.linalg.norm(rest(fitted) - rest(np.mean(own, axis=0)), axis=1).mean() < 5e-4
    middle = (rest(shapes[0]) + rest(shapes[1])) / 2
    assert np.linalg.norm(rest(fitted) - middle, axis=1).mean() < 0.002


def test_the_subject_shape_file_is_written_and_checked(tiny_fit, anny_model_file, tmp_path, caplog):
    root, keypoints3d_dir, _, fit = tiny_fit
    # the workflow's layout, results/<subject>/<action>/<stage>/<chunk>, of the fixture's one action
    action = tmp_path / "results" / "s01" / "greeting"
    for stage, folder in (("triangulation", keypoints3d_dir), ("keypoints2d", root / "annots")):
        (action / stage).mkdir(parents=True)
        (action / stage / "000000").symlink_to(folder)
    shape_path = tmp_path / "s01" / "body_shape.json"
    betas = fit_subject_shape(
        [action / "triangulation" / "000000"],
        anny_model_file,
        BodyFitSettings(),
        shape_path,
        keypoints2d_dirs=[action / "keypoints2d" / "000000"],
        cameras_paths={"greeting": root / "gt" / "cameras.json"},
    )
    shape = read_body_shape(shape_path)
    assert shape.frames == len(FRAMES) and shape.actions == ["greeting"]
    np.testing.assert_allclose(shape.betas, betas)
    # a subject of one action: its shape is the one that the action's own fit finds, 2D keypoints and all, to the
    # rounding that L-BFGS in float32 carries from one run to another (measured: 1.3e-3 of a coefficient)
    np.testing.assert_allclose(betas, fit.betas, atol=1e-2)
    # each action reads its own views and calibration, as its own fit does: two actions of two calibration files
    # both fit their 2D keypoints; an action given no calibration is named, and so is a camera that an action's
    # calibration lacks
    other = tmp_path / "results" / "s01" / "walking"
    for stage in ("triangulation", "keypoints2d"):
        (other / stage).mkdir(parents=True)
        (other / stage / "000000").symlink_to(action / stage / "000000")
    calibration = read_cameras_json(root / "gt" / "cameras.json")
    write_cameras_json(tmp_path / "day2" / "cameras.json", calibration)
    write_cameras_json(tmp_path / "lacking.json", dict(list(calibration.items())[1:]))
    folders = {
        stage: [place / stage / "000000" for place in (action, other)] for stage in ("triangulation", "keypoints2d")
    }
    quick = BodyFitSettings(iterations=(2, 2, 2, 2, 2))

    def shape_of_both(calibrations):
        return fit_subject_shape(
            folders["triangulation"],
            anny_model_file,
            quick,
            tmp_path / "both.json",
            keypoints2d_dirs=folders["keypoints2d"],
            cameras_paths=calibrations,
        )

    with caplog.at_level(logging.INFO, logger="smplxlite.body_fit.fit"):
        shape_of_both({"greeting": root / "gt" / "cameras.json", "walking": tmp_path / "day2" / "cameras.json"})
    for name in ("greeting", "walking"):
        assert f"{name}: shape from {len(FRAMES)} frames, 4 views" in caplog.text
    with pytest.raises(BodyFitError, match=r"no calibration given for action\(s\) walking"):
        shape_of_both({"greeting": root / "gt" / "cameras.json"})
    with pytest.raises(CameraFileError, match="lacking.json for the body fit: no calibration for camera"):
        shape_of_both({"greeting": tmp_path / "lacking.json", "walking": root / "gt" / "cameras.json"})
    wrong = tmp_path / "wrong.json"
    write_body_shape(wrong, BodyShapeFile(shape.model, np.zeros(3), 3, ["greeting"]))
    with pytest.raises(BodyFitError, match="wrong.json: 3 shape components"):
        fit_action(
            [keypoints3d_dir],
            [root / "annots"],
            root / "gt" / "cameras.json",
            anny_model_file,
            FRAMES,
            BodyFitSettings(),
            tmp_path / "out",
            subject_shape=wrong,
        )
    assert not (tmp_path / "out").exists()
    wrong.write_text('{"model": "anny", "betas": [1.0]}')
    with pytest.raises(BodyFitFileError, match="wrong.json: missing keys frames, actions"):
        read_body_shape(wrong)
    with pytest.raises(BodyFitError, match="no 3D keypoint file"):
        fit_subject_shape([tmp_path / "empty"], anny_model_file, BodyFitSettings(), tmp_path / "none.json")


def test_bad_inputs_are_named(anny_model_file):
    model = load_body_model(anny_model_file)
    with pytest.raises(BodyFitError, match="frames, 118, 4"):
        fit_sequence(model, np.zeros((3, 117, 4)))
    with pytest.raises(BodyFitError, match="no 3D keypoint"):
        fit_sequence(model, np.zeros((3, 118, 4)))
    with pytest.raises(BodyFitError, match="come together"):
        fit_sequence(model, np.ones((3, 118, 4)), keypoints2d=np.zeros((3, 2, 118, 3)))
    with pytest.raises(BodyFitError, match="one per stage"):
        BodyFitSettings(iterations=(1, 2))
    nan = np.full((2, 118, 4), np.nan)
    with pytest.raises(BodyFitError, match="no 3D keypoint"):
        fit_sequence(model, nan)


def test_a_camera_missing_from_the_calibration_is_named(tiny_fit, anny_model_file, tmp_path):
    root, keypoints3d_dir, _, _ = tiny_fit
    cameras = read_cameras_json(root / "gt" / "cameras.json")
    from smplxlite.io.cameras import write_cameras_json

    dropped = sorted(name for name in cameras if cameras[name].role == "rgb")[0]
    write_cameras_json(tmp_path / "cameras.json", {name: camera for name, camera in cameras.items() if name != dropped})
    with pytest.raises(ValueError, match=f"no calibration for camera.*{dropped}"):
        fit_action(
            [keypoints3d_dir],
            [root / "annots"],
            tmp_path / "cameras.json",
            anny_model_file,
            FRAMES,
            BodyFitSettings(),
            tmp_path / "out",
        )
    assert not (tmp_path / "out").exists()


def test_parts_are_reported(tiny_fit):
    _, _, out, _ = tiny_fit
    import pandas as pd

    table = pd.read_csv(out / "summary.tsv", sep="\t")
    assert set(table.columns) >= {"body_distance_mm", "hands_distance_mm", "face_distance_mm"}
    assert (table.body_keypoints <= BODY.stop).all() and (table.face_keypoints <= FACE.stop - FACE.start).all()
    assert (table.hands_keypoints <= (LEFT_HAND.stop - LEFT_HAND.start) + (RIGHT_HAND.stop - RIGHT_HAND.start)).all()
