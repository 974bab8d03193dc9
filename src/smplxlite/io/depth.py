"""Depth folders, the contract between stage 3 (stereo, which writes them) and stage 4 (scan, which reads them).

    <folder>/rectified.json                     the rectified left camera of each stereo pair, cameras.json format,
                                                named after the left camera (a pinhole without distortion)
    <folder>/<left cam>/<frame:06d>_depth.exr   one EXR per pair and frame, float32, zip compressed, two channels:
                                                `Z` depth in metres along the rectified left camera's optical axis
                                                (0 where invalid) and `confidence` in [0, 1] (0 where invalid)

`Z` is the depth channel's name in OpenEXR's standard attributes and the one that compositing and 3D tools
(Nuke, Blender, OpenImageIO's `z_channel`) look for; channels are found by name, not by position.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from smplxlite.errors import SmplxliteError
from smplxlite.geometry import Camera
from smplxlite.io.cameras import CameraFileError, read_cameras_json, write_cameras_json
from smplxlite.io.images import ImageFileError, read_exr_channels, write_image

DEPTH_CHANNEL = "Z"
CONFIDENCE_CHANNEL = "confidence"
RECTIFIED_FILE = "rectified.json"


class DepthFileError(SmplxliteError):
    """A depth folder's file is missing or malformed; the message names the file, the camera and the frame."""


def depth_path(folder: str | os.PathLike, camera_name: str, frame: int) -> Path:
    """The EXR of `camera_name` (a pair's left camera) at `frame` in a depth folder."""
    return Path(folder) / camera_name / f"{frame:06d}_depth.exr"


def write_depth(
    folder: str | os.PathLike, camera_name: str, frame: int, depth: np.ndarray, confidence: np.ndarray
) -> Path:
    """Write the depth (H, W) metres (0 invalid) and confidence (H, W) in [0, 1] of the pair whose left camera is
    `camera_name` at `frame` as one EXR with channels `Z` and `confidence` (atomic); returns its path."""
    path = depth_path(folder, camera_name, frame)
    depth, confidence = np.asarray(depth, dtype=np.float32), np.asarray(confidence, dtype=np.float32)
    if depth.ndim != 2 or confidence.shape != depth.shape:
        raise DepthFileError(
            f"{path}: camera {camera_name}, frame {frame}: depth and confidence must be two (H, W) arrays of one "
            f"size, got {depth.shape} and {confidence.shape}"
        )
    write_image(path, np.stack([depth, confidence], axis=2), channel_names=(DEPTH_CHANNEL, CONFIDENCE_CHANNEL))
    return path


def read_depth(folder: str | os.PathLike, camera_name: str, frame: int) -> tuple[np.ndarray, np.ndarray]:
    """Depth (H, W) float32 metres (0 invalid) and confidence (H, W) float32 in [0, 1] of `camera_name` at `frame`
    from a depth folder of `write_depth`."""
    path = depth_path(folder, camera_name, frame)
    where = f"{path} (camera {camera_name}, frame {frame})"
    if not path.is_file():
        raise DepthFileError(f"{where}: no depth file")
    try:
        channels = read_exr_channels(path)
    except ImageFileError as error:
        raise DepthFileError(f"{where}: {error}") from error
    missing = [name for name in (DEPTH_CHANNEL, CONFIDENCE_CHANNEL) if name not in channels]
    if missing:
        raise DepthFileError(f"{where}: no channel {', '.join(missing)} (channels: {', '.join(channels)})")
    return channels[DEPTH_CHANNEL], channels[CONFIDENCE_CHANNEL]


def write_rectified_cameras(folder: str | os.PathLike, cameras: dict[str, Camera]) -> None:
    """Write the rectified left camera of each pair, by left camera name, to folder/rectified.json (atomic)."""
    for name, camera in cameras.items():
        if np.any(camera.dist != 0):
            raise DepthFileError(f"{Path(folder) / RECTIFIED_FILE}: rectified camera {name} has lens distortion")
    write_cameras_json(Path(folder) / RECTIFIED_FILE, cameras)


def read_rectified_cameras(folder: str | os.PathLike) -> dict[str, Camera]:
    """The rectified left cameras by name from folder/rectified.json, each a pinhole without distortion."""
    path = Path(folder) / RECTIFIED_FILE
    try:
        cameras = read_cameras_json(path)
    except CameraFileError as error:
        raise DepthFileError(str(error)) from error
    for name, camera in cameras.items():
        if np.any(camera.dist != 0):
            raise DepthFileError(f"{path}: camera {name} has lens distortion; a rectified camera has none")
    return cameras
