"""The file contracts between stages (docs/architecture.md): each writer's output read back by its reader and
by the tools of the field that the layout is meant for."""

from __future__ import annotations

import numpy as np
import OpenImageIO as oiio
import pytest

from smplxlite.geometry import Camera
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
