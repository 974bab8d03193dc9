"""Camera files: the project's cameras.json and EasyMocap's intri.yml / extri.yml, read into and written from
`smplxlite.geometry.Camera` (its conventions: docs/architecture.md)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import cv2
import numpy as np

from smplxlite.geometry import Camera
from smplxlite.io.atomic import atomic_path, write_text_atomic

ROLES = ("rgb", "ir")


class CameraFileError(ValueError):
    """A camera file is missing, unreadable or inconsistent; the message names the file and the camera."""


def read_cameras_json(path: str | os.PathLike) -> dict[str, Camera]:
    """Read cameras.json (docs/architecture.md): {name: {K, dist, R, t, width, height, role}}; returns cameras by
    name."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise CameraFileError(f"{path}: cannot read camera file: {error}") from error
    if not isinstance(data, dict) or not data:
        raise CameraFileError(f"{path}: expected an object of cameras by name, found {type(data).__name__}")
    cameras = {}
    for name, entry in data.items():
        missing = [key for key in ("K", "dist", "R", "t", "width", "height", "role") if key not in entry]
        if missing:
            raise CameraFileError(f"{path}: camera '{name}' lacks {', '.join(missing)}")
        try:
            cameras[name] = Camera(**{key: entry[key] for key in ("K", "dist", "R", "t", "width", "height", "role")})
        except ValueError as error:
            raise CameraFileError(f"{path}: camera '{name}': {error}") from error
        _check_camera(cameras[name], f"{path}: camera '{name}'")
    return cameras


def select_cameras(cameras: dict[str, Camera], names, where: str) -> list[Camera]:
    """The cameras `names` of a calibration, in that order; raises CameraFileError naming every camera of `names`
    that the calibration (`where`: its file, and for what it is read) does not cover."""
    missing = [name for name in names if name not in cameras]
    if missing:
        raise CameraFileError(f"{where}: no calibration for camera(s) {', '.join(missing)}")
    return [cameras[name] for name in names]


def write_cameras_json(path: str | os.PathLike, cameras: dict[str, Camera]) -> None:
    """Write cameras by name to cameras.json (atomic)."""
    data = {
        name: {
            "K": camera.K.tolist(),
            "dist": camera.dist.tolist(),
            "R": camera.R.tolist(),
            "t": camera.t.tolist(),
            "width": camera.width,
            "height": camera.height,
            "role": camera.role,
        }
        for name, camera in cameras.items()
    }
    write_text_atomic(path, json.dumps(data, indent=1) + "\n")


def read_easymocap(
    intri_path: str | os.PathLike, extri_path: str | os.PathLike, sizes: dict[str, tuple[int, int]] | None = None
) -> dict[str, Camera]:
    """Read EasyMocap's intri.yml (K_<cam>, dist_<cam>) and extri.yml (R_<cam> Rodrigues, T_<cam>, metres).

    sizes: {camera: (width, height)} for files that do not store the image size (EasyMocap's own files do not;
    ours add H_<cam> and W_<cam>). Role is taken from a 'role_<cam>' entry when present, else 'rgb'.
    """
    intri = _open_storage(intri_path)
    extri = _open_storage(extri_path)
    names = _read_names(intri, intri_path)
    cameras = {}
    for name in names:
        K = _read_matrix(intri, f"K_{name}", intri_path)
        dist = _read_matrix(intri, f"dist_{name}", intri_path, required=False)
        if extri.getNode(f"Rot_{name}").isNone():
            R, _ = cv2.Rodrigues(_read_matrix(extri, f"R_{name}", extri_path))
        else:
            R = _read_matrix(extri, f"Rot_{name}", extri_path)
        t = _read_matrix(extri, f"T_{name}", extri_path)
        width, height = _read_int(intri, f"W_{name}"), _read_int(intri, f"H_{name}")
        if width is None or height is None:
            if sizes is None or name not in sizes:
                raise CameraFileError(f"{intri_path}: camera '{name}' has no W_/H_ entries and no size was given")
            width, height = sizes[name]
        role_node = intri.getNode(f"role_{name}")
        role = role_node.string() if not role_node.isNone() else "rgb"
        cameras[name] = Camera(
            K=K, R=R, t=t, dist=np.zeros(5) if dist is None else dist, width=width, height=height, role=role
        )
        _check_camera(cameras[name], f"{intri_path}: camera '{name}'")
    intri.release()
    extri.release()
    return cameras


def write_easymocap(intri_path: str | os.PathLike, extri_path: str | os.PathLike, cameras: dict[str, Camera]) -> None:
    """Write cameras to EasyMocap's intri.yml / extri.yml (atomic), with W_/H_/role_ entries added."""
    names = list(cameras)
    with atomic_path(intri_path) as temporary:
        storage = cv2.FileStorage(str(temporary), cv2.FILE_STORAGE_WRITE)
        _write_names(storage, names)
        for name, camera in cameras.items():
            storage.write(f"K_{name}", camera.K)
            storage.write(f"dist_{name}", camera.dist.reshape(1, -1))
            storage.write(f"W_{name}", camera.width)
            storage.write(f"H_{name}", camera.height)
            storage.write(f"role_{name}", camera.role)
        storage.release()
    with atomic_path(extri_path) as temporary:
        storage = cv2.FileStorage(str(temporary), cv2.FILE_STORAGE_WRITE)
        _write_names(storage, names)
        for name, camera in cameras.items():
            rvec, _ = cv2.Rodrigues(camera.R)
            storage.write(f"R_{name}", rvec)
            storage.write(f"Rot_{name}", camera.R)
            storage.write(f"T_{name}", camera.t.reshape(3, 1))
        storage.release()


def _check_camera(camera: Camera, where: str) -> None:
    if camera.role not in ROLES:
        raise CameraFileError(f"{where}: role must be one of {ROLES}, found '{camera.role}'")
    if camera.width <= 0 or camera.height <= 0:
        raise CameraFileError(f"{where}: image size must be positive, found {camera.width}x{camera.height}")
    if not np.all(np.isfinite(camera.K)) or camera.K[0, 0] <= 0 or camera.K[1, 1] <= 0:
        raise CameraFileError(f"{where}: K must be finite with positive focal lengths")
    if not np.allclose(camera.R @ camera.R.T, np.eye(3), atol=1e-6) or np.linalg.det(camera.R) < 0:
        raise CameraFileError(f"{where}: R is not a rotation matrix")


def _open_storage(path: str | os.PathLike) -> cv2.FileStorage:
    if not Path(path).is_file():
        raise CameraFileError(f"{path}: file not found")
    storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    if not storage.isOpened():
        raise CameraFileError(f"{path}: not an OpenCV FileStorage file")
    return storage


def _read_names(storage: cv2.FileStorage, path) -> list[str]:
    node = storage.getNode("names")
    if node.isNone() or not node.isSeq():
        raise CameraFileError(f"{path}: no 'names' sequence")
    return [node.at(index).string() for index in range(node.size())]


def _write_names(storage: cv2.FileStorage, names: list[str]) -> None:
    storage.startWriteStruct("names", cv2.FILE_NODE_SEQ)
    for name in names:
        storage.write("", name)
    storage.endWriteStruct()


def _read_matrix(storage: cv2.FileStorage, key: str, path, required: bool = True) -> np.ndarray | None:
    node = storage.getNode(key)
    matrix = None if node.isNone() else node.mat()
    if matrix is None:
        if required:
            raise CameraFileError(f"{path}: missing matrix '{key}'")
        return None
    return np.asarray(matrix, dtype=np.float64)


def _read_int(storage: cv2.FileStorage, key: str) -> int | None:
    node = storage.getNode(key)
    return None if node.isNone() else int(node.real())
