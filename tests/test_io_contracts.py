"""The file contracts between stages (docs/architecture.md): each writer's output read back by its reader and
by the tools of the field that the layout is meant for."""

from __future__ import annotations

import zipfile

import numpy as np
import OpenImageIO as oiio
import pytest

from smplxlite.geometry import Camera
from smplxlite.io.body_fit import SMPLX_POSE_PARTS, BodyFitFile, BodyFitFileError, read_body_fit, write_body_fit
from smplxlite.io.depth import (
    DepthFileError,
    depth_path,
    read_depth,
    read_rectified_cameras,
    write_depth,
    write_rectified_cameras,
)
from smplxlite.io.images import write_image

# -- depth folders (stereo -> scan) ------------------------------------------------------------------------------


def test_depth_round_trip_in_one_exr_with_named_channels(tmp_path):
    rng = np.random.default_rng(0)
    depth = rng.uniform(1.5, 3.5, (30, 40)).astype(np.float32)
    depth[:5] = 0.0
    confidence = rng.random((30, 40)).astype(np.float32)
    path = write_depth(tmp_path, "ir00a", 12, depth, confidence)
    assert path == tmp_path / "ir00a" / "000012_depth.exr" == depth_path(tmp_path, "ir00a", 12)
    read_back, confidence_back = read_depth(tmp_path, "ir00a", 12)
    assert read_back.dtype == np.float32 and np.array_equal(read_back, depth)  # float32, lossless (zip)
    assert np.array_equal(confidence_back, confidence)
    reader = oiio.ImageInput.open(str(path))
    spec = reader.spec()
    reader.close()
    assert list(spec.channelnames) == ["Z", "confidence"] and spec.z_channel == 0
    assert spec.format == oiio.TypeDesc("float") and spec.get_string_attribute("compression") == "zip"
    assert (spec.width, spec.height) == (40, 30)


def test_depth_errors_name_the_file_camera_and_frame(tmp_path):
    with pytest.raises(DepthFileError, match=r"000003_depth.exr \(camera ir01a, frame 3\): no depth file"):
        read_depth(tmp_path, "ir01a", 3)
    write_image(depth_path(tmp_path, "ir01a", 3), np.zeros((4, 5, 1), dtype=np.float32))  # an unnamed channel
    with pytest.raises(DepthFileError, match=r"camera ir01a, frame 3\): no channel Z, confidence"):
        read_depth(tmp_path, "ir01a", 3)
    with pytest.raises(DepthFileError, match="camera ir01a, frame 3: depth and confidence"):
        write_depth(tmp_path, "ir01a", 3, np.zeros((4, 5)), np.zeros((5, 4)))


def test_rectified_cameras_round_trip_and_refuse_distortion(tmp_path):
    K = np.array([[300.0, 0, 159.5], [0, 300, 119.5], [0, 0, 1]])
    cameras = {"ir00a": Camera(K=K, t=[0.1, 0.0, 0.0], width=320, height=240, role="ir")}
    write_rectified_cameras(tmp_path, cameras)
    assert (tmp_path / "rectified.json").is_file()
    loaded = read_rectified_cameras(tmp_path)
    assert list(loaded) == ["ir00a"] and np.allclose(loaded["ir00a"].K, K)
    assert np.allclose(loaded["ir00a"].t, [0.1, 0, 0])
    with pytest.raises(DepthFileError, match="ir00b has lens distortion"):
        write_rectified_cameras(tmp_path, {"ir00b": Camera(K=K, dist=[0.1, 0, 0, 0, 0], width=320, height=240)})


# -- the body fit file (body_fit -> lited, benchmarks) -------------------------------------------------------------


@pytest.fixture(scope="module")
def smplx_model(smplx_file):
    from smplxlite.body.smplx import convert_smplx

    return convert_smplx(smplx_file, hidden_directions=6)


def random_fit(model, frames, seed=0, pose_scale=0.6) -> BodyFitFile:
    rng = np.random.default_rng(seed)
    count = len(frames)
    return BodyFitFile(
        frames=np.asarray(frames),
        betas=rng.normal(size=model.num_shape),
        pose=rng.normal(scale=pose_scale, size=(count, model.num_joints, 3)),
        transl=rng.normal(scale=0.5, size=(count, 3)) + [0.0, 0.0, 3.0],
        expression=rng.normal(size=(count, model.num_expression)),
        keypoints=rng.normal(size=(count, 118, 3)),
        model=str(model.meta["source"]),
        joint_names=model.joint_names,
    )


def test_body_fit_round_trip_of_a_model_other_than_smplx(tmp_path, chain_model):
    fit = random_fit(chain_model, [4, 5, 6])
    write_body_fit(tmp_path / "fit.npz", fit)
    with zipfile.ZipFile(tmp_path / "fit.npz") as archive:  # compressed
        assert {info.compress_type for info in archive.infolist()} == {zipfile.ZIP_DEFLATED}
    with np.load(tmp_path / "fit.npz", allow_pickle=False) as data:
        assert sorted(data.files) == sorted(
            ["frames", "model", "joint_names", "pose", "global_orient", "transl", "betas", "expression", "keypoints"]
        )
        assert data["betas"].shape == (1, chain_model.num_shape) and data["pose"].dtype == np.float32
        assert data["frames"].dtype == np.int32 and str(data["model"]) == "test chain"
        np.testing.assert_array_equal(data["global_orient"], data["pose"][:, 0])
    read = read_body_fit(tmp_path / "fit.npz")
    assert not read.is_smplx and read.model == "test chain" and list(read.frames) == [4, 5, 6]
    assert list(read.joint_names) == [str(name) for name in chain_model.joint_names]
    for key in ("betas", "pose", "transl", "expression", "keypoints"):
        np.testing.assert_allclose(getattr(read, key), getattr(fit, key), rtol=1e-6, atol=1e-6)  # float32
    assert read.index(5) == 1
    with pytest.raises(BodyFitFileError, match="no body fit for frame 7"):
        read.index(7)


def test_body_fit_errors_name_the_file_and_key(tmp_path, chain_model):
    fit = random_fit(chain_model, [0, 1])
    fit.transl = fit.transl[:1]
    with pytest.raises(BodyFitFileError, match=r"fit.npz: transl has shape \(1, 3\), expected \(2, 3\)"):
        write_body_fit(tmp_path / "fit.npz", fit)
    assert not (tmp_path / "fit.npz").exists()
    np.savez(
        tmp_path / "old.npz", frames=[0], betas=np.zeros(3), pose=np.zeros((1, 4, 3)), translation=np.zeros((1, 3))
    )
    with pytest.raises(BodyFitFileError, match="old.npz: missing keys model, joint_names, global_orient, transl"):
        read_body_fit(tmp_path / "old.npz")


def test_an_smplx_fit_poses_smplx_SMPLX_like_our_lbs(tmp_path, smplx_file, smplx_model):
    """The smplx package loads the SMPL-X-shaped file and the fit's smplx-named arrays and gives our vertices."""
    import smplx
    import torch

    from smplxlite.body.lbs import LBS

    fit = random_fit(smplx_model, [10, 11, 12], seed=1)
    write_body_fit(tmp_path / "fit.npz", fit)
    with np.load(tmp_path / "fit.npz", allow_pickle=False) as data:
        arrays = {key: data[key] for key in data.files}
    frames = len(fit.frames)
    expected = {"global_orient": 3, "body_pose": 63, "jaw_pose": 3, "leye_pose": 3, "reye_pose": 3}
    expected |= {"left_hand_pose": 45, "right_hand_pose": 45, "transl": 3, "expression": 100}
    for key, width in expected.items():
        assert arrays[key].shape == (frames, width), key
    assert arrays["betas"].shape == (1, 300) and read_body_fit(tmp_path / "fit.npz").is_smplx
    body = smplx.SMPLX(
        model_path=str(smplx_file),
        use_pca=False,
        flat_hand_mean=True,
        num_betas=300,
        num_expression_coeffs=100,
        use_face_contour=False,
        batch_size=frames,
        dtype=torch.float64,
    )
    names = ("betas", "expression", "transl", *SMPLX_POSE_PARTS)
    output = body(**{key: torch.as_tensor(arrays[key], dtype=torch.float64) for key in names})
    read = read_body_fit(tmp_path / "fit.npz")
    tensor = lambda array: torch.as_tensor(np.asarray(array), dtype=torch.float64)  # noqa: E731
    ours = LBS(smplx_model, dtype=torch.float64)(
        betas=tensor(read.betas)[None].expand(frames, -1),
        expression=tensor(read.expression),
        pose=tensor(read.pose),
        translation=tensor(read.transl),
    )
    assert output.vertices.shape == ours.vertices.shape == (frames, 10475, 3)
    assert (output.vertices - ours.vertices).abs().max() < 1e-5
    # the root joint (pelvis) is where both rotate the body: the same point after posing
    assert (output.joints[:, 0] - ours.joints[:, 0]).abs().max() < 1e-5
