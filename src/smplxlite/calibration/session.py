"""Calibration sessions on disk: ChArUco views in, cameras.json, EasyMocap intri.yml / extri.yml and a report out;
or an existing calibration imported instead."""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import re
from dataclasses import asdict
from pathlib import Path

import cv2
import numpy as np

from smplxlite.calibration.charuco import (
    DISTORTION_MODELS,
    CalibrationError,
    CalibrationSettings,
    FloorView,
    calibrate_rig,
    camera_intrinsics,
    charuco_board,
    detect_corners,
    usable_views,
)
from smplxlite.geometry import Camera
from smplxlite.io.atomic import write_text_atomic
from smplxlite.io.cameras import read_cameras_json, read_easymocap, write_cameras_json, write_easymocap
from smplxlite.io.capture import read_floor, read_rig
from smplxlite.logs import Progress

log = logging.getLogger(__name__)
_VIEW_FILE = re.compile(r"^(\d+)\.(png|jpg|jpeg)$", re.IGNORECASE)


def calibrate_session(root: str | os.PathLike, settings: CalibrationSettings) -> tuple[dict[str, Camera], dict]:
    """Calibrate the rig of a ChArUco session folder (rig.yaml, charuco/<cam>/<k>.png, and floor.yaml naming the
    view of a board lying on the floor): detect the board, estimate each camera's intrinsics, detect again with them,
    then adjust all cameras and board poses jointly and put the world where settings.anchor says (the floor view
    takes no part in the adjustment: its board may differ from rig.yaml's). Returns (cameras by name with their
    roles, report). Stops before detecting anything when settings.anchor is 'floor' and the session has no
    floor.yaml.

    OpenCV runs single-threaded here: threaded, the same session gave camera centres that differed by up to 0.3 mm
    from run to run (1.2 mm in a clean-clone test run); single-threaded, it gives the same cameras every time."""
    previous = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        return _calibrate_session(Path(root), settings)
    finally:
        cv2.setNumThreads(previous)


def _calibrate_session(root: Path, settings: CalibrationSettings) -> tuple[dict[str, Camera], dict]:
    rig = read_rig(root / "rig.yaml")
    board = charuco_board(rig.board)
    floor_file = root / "floor.yaml"
    if settings.anchor == "floor" and not floor_file.is_file():
        raise CalibrationError(
            str(root),
            [
                f"no {floor_file}: calibration.anchor 'floor' puts the world on a board lying on the floor, and the"
                " session must name that board view (floor.yaml with 'view: <k>', docs/calibration.md); or set"
                " calibration.anchor to 'camera' or 'board'"
            ],
        )
    floor = read_floor(floor_file, rig.board) if floor_file.is_file() else None
    floor_board = charuco_board(floor.board) if floor else None
    missing = [name for name in rig.cameras if not (root / "charuco" / name).is_dir()]
    if missing:
        raise CalibrationError(str(root), [f"camera '{name}': no folder {root / 'charuco' / name}" for name in missing])
    images = {name: _views(root / "charuco" / name) for name in rig.cameras}
    floor_images = {name: views.pop(floor.view) for name, views in images.items() if floor and floor.view in views}
    if floor and not floor_images:
        raise CalibrationError(str(root), [f"{floor_file}: no camera has the floor view charuco/<cam>/{floor.view}"])
    progress = Progress("cameras detected", len(images), log)
    observations, floor_observations = {}, {}
    object_points = board.getChessboardCorners().astype(np.float64)
    nonzero = DISTORTION_MODELS[settings.distortion]
    for name, views in images.items():
        spec = rig.cameras[name]
        first = {
            view: obs for view, path in views.items() if (obs := detect_corners(_grey(path, spec), board)) is not None
        }
        usable = usable_views(first, object_points, rig.board.square_length, settings.min_view_corners)
        lens = (None, None)
        if len(usable) >= settings.min_views:  # second pass with this camera's lens model
            # at least k1 k2 p1 p2 here, whatever the model calibrated: this lens only guides OpenCV's corner
            # refinement, and from k1 k2 alone it misplaced corners (0.25 against 0.10 px) in a tiny-rig camera
            K, dist, _ = camera_intrinsics(
                usable, object_points, (spec.width, spec.height), max(nonzero, DISTORTION_MODELS["k1k2p1p2"])
            )
            lens = (K, dist)
            first = {
                view: obs
                for view, path in views.items()
                if (obs := detect_corners(_grey(path, spec), board, K, dist)) is not None
            }
        observations[name] = first
        if name in floor_images and (obs := detect_corners(_grey(floor_images[name], spec), floor_board, *lens)):
            floor_observations[name] = obs
        progress.step()
    sizes = {name: (spec.width, spec.height) for name, spec in rig.cameras.items()}
    floor_view = FloorView(floor.view, floor.board, floor_observations) if floor else None
    try:
        result = calibrate_rig(observations, sizes, rig.board, settings, floor_view)
    except CalibrationError as error:
        raise CalibrationError(str(root), error.problems) from error
    cameras = {name: _with_role(camera, rig.cameras[name].role) for name, camera in result.cameras.items()}
    report = {
        "method": "charuco",
        "session": str(root),
        "settings": asdict(settings),
        "cameras": result.report,
        "board_views": len(result.board_poses),
        "rms_px": float(np.sqrt(np.mean([r["rms_px"] ** 2 for r in result.report.values()]))),
    }
    if result.floor:
        report["floor"] = result.floor
    return cameras, report


def import_calibration(root: str | os.PathLike) -> tuple[dict[str, Camera], dict]:
    """Read a given calibration from a session folder: cameras.json, else EasyMocap intri.yml + extri.yml (image
    sizes from their W_/H_ entries or from the folder's rig.yaml). Where the folder has a rig.yaml, its roles hold:
    EasyMocap's files carry none (they would all read as RGB), and rig.yaml is what the stages read views by."""
    root = Path(root)
    rig = read_rig(root / "rig.yaml") if (root / "rig.yaml").is_file() else None
    if (root / "cameras.json").is_file():
        cameras = read_cameras_json(root / "cameras.json")
        source = root / "cameras.json"
    elif (root / "intri.yml").is_file() and (root / "extri.yml").is_file():
        sizes = None if rig is None else {name: (spec.width, spec.height) for name, spec in rig.cameras.items()}
        cameras = read_easymocap(root / "intri.yml", root / "extri.yml", sizes)
        source = root / "intri.yml"
    else:
        raise CalibrationError(str(root), ["no cameras.json and no intri.yml + extri.yml to import"])
    if rig is not None:
        missing = [name for name in rig.cameras if name not in cameras]
        if missing:
            raise CalibrationError(
                str(source),
                [
                    f"no calibration for camera(s) {', '.join(missing)} of rig.yaml; the file calibrates "
                    f"{', '.join(cameras)}: is it the calibration of another rig?"
                ],
            )
        cameras = {
            name: dataclasses.replace(camera, role=rig.cameras[name].role) if name in rig.cameras else camera
            for name, camera in cameras.items()
        }
    return cameras, {
        "method": "import",
        "session": str(root),
        "source": str(source),
        "cameras": {name: {} for name in cameras},
    }


def write_calibration(cameras: dict[str, Camera], report: dict, cameras_json, intri, extri, report_path) -> None:
    """cameras.json, EasyMocap's intri.yml / extri.yml and the JSON report, each written atomically."""
    write_cameras_json(cameras_json, cameras)
    write_easymocap(intri, extri, cameras)
    write_text_atomic(report_path, json.dumps(report, indent=1) + "\n")


def calibrate_to_files(root, settings: CalibrationSettings, cameras_json, intri, extri, report_path) -> dict:
    """The calibration rule: calibrate (settings.method 'charuco') or import (method 'import') and write the files."""
    if settings.method == "charuco":
        cameras, report = calibrate_session(root, settings)
    elif settings.method == "import":
        cameras, report = import_calibration(root)
    else:
        raise ValueError(f"calibration.method must be 'charuco' or 'import', got '{settings.method}'")
    write_calibration(cameras, report, cameras_json, intri, extri, report_path)
    for name, entry in report["cameras"].items():
        if entry:
            log.info(
                "camera %s: %d views, %d corners, RMS %.3f px", name, entry["views"], entry["corners"], entry["rms_px"]
            )
    return report


def _views(folder: Path) -> dict[int, Path]:
    return {
        int(match.group(1)): folder / entry
        for entry in sorted(os.listdir(folder))
        if (match := _VIEW_FILE.match(entry))
    }


def _grey(path: Path, spec) -> np.ndarray:
    image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise CalibrationError(str(path), [f"camera '{spec.name}': unreadable board image"])
    if image.shape[::-1] != (spec.width, spec.height):
        raise CalibrationError(
            str(path),
            [
                f"camera '{spec.name}': board image is {image.shape[1]}x{image.shape[0]}, "
                f"rig.yaml says {spec.width}x{spec.height}"
            ],
        )
    return image


def _with_role(camera: Camera, role: str) -> Camera:
    camera.role = role
    return camera
