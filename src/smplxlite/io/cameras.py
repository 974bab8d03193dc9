"""Camera models and their files: the project's cameras.json and EasyMocap's intri.yml / extri.yml.

Conventions (DESIGN §3): metres, OpenCV camera axes (x right, y down, z forward), extrinsics map world to camera,
`x_cam = R @ x_world + t`, so the camera centre in the world is `-R.T @ t`. Distortion in OpenCV order
(k1, k2, p1, p2[, k3[, k4, k5, k6]]).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from smplxlite.io.atomic import atomic_path, write_text_atomic

ROLES = ("rgb", "ir")


class CameraFileError(ValueError):
    """A camera file is missing, unreadable or inconsistent; the message names the file and the camera."""


@dataclass
class Camera:
    """One calibrated pinhole camera with OpenCV distortion.

    K: (3, 3) intrinsics in pixels; dist: (D,) OpenCV distortion coefficients; R: (3, 3) world-to-camera rotation;
    t: (3,) world-to-camera translation in metres; width, height: image size in pixels; role: 'rgb' or 'ir'.
    """

    K: np.ndarray
    R: np.ndarray = field(default_factory=lambda: np.eye(3))
    t: np.ndarray = field(default_factory=lambda: np.zeros(3))
    dist: np.ndarray = field(default_factory=lambda: np.zeros(5))
    width: int = 0
    height: int = 0
    role: str = "rgb"

    def __post_init__(self) -> None:
        self.K = np.asarray(self.K, dtype=np.float64).reshape(3, 3)
        self.R = np.asarray(self.R, dtype=np.float64).reshape(3, 3)
        self.t = np.asarray(self.t, dtype=np.float64).reshape(3)
        self.dist = np.asarray(self.dist, dtype=np.float64).reshape(-1)
        self.width, self.height = int(self.width), int(self.height)

    @property
    def centre(self) -> np.ndarray:
        """(3,) camera centre in world coordinates, metres."""
        return -self.R.T @ self.t

    @property
    def projection(self) -> np.ndarray:
        """(3, 4) projection matrix K [R | t] (ignores distortion)."""
        return self.K @ np.hstack([self.R, self.t[:, None]])

    def world_to_camera(self, points: np.ndarray) -> np.ndarray:
        """points: (N, 3) world points in metres; returns (N, 3) points in camera coordinates."""
        return np.asarray(points, dtype=np.float64) @ self.R.T + self.t

    def project(self, points: np.ndarray) -> np.ndarray:
        """points: (N, 3) world points in metres; returns (N, 2) distorted pixel coordinates (OpenCV model)."""
        rvec, _ = cv2.Rodrigues(self.R)
        pixels, _ = cv2.projectPoints(np.asarray(points, dtype=np.float64).reshape(-1, 1, 3), rvec, self.t, self.K, self.dist)
        return pixels.reshape(-1, 2)


def distort(x, y, coefficients):
    """OpenCV's lens model on normalised image coordinates x, y (numpy arrays or torch tensors, any shape):
    coefficients (k1, k2, p1, p2, k3, k4, k5, k6), each broadcastable against x (missing ones as zeros). Returns
    the distorted (x, y). Arithmetic only, so the same code serves numpy and torch (autograd included)."""
    k1, k2, p1, p2, k3, k4, k5, k6 = coefficients
    r2 = x * x + y * y
    radial = (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
    return (x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
            y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y)


def project_many(cameras: list[Camera], points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """points: (M, 3) world metres; returns distorted pixels (C, M, 2) and depths (C, M) in each of the C cameras
    (up to 8 distortion coefficients: k1, k2, p1, p2, k3, k4, k5, k6), vectorised over cameras."""
    rotation = np.stack([camera.R for camera in cameras])
    translation = np.stack([camera.t for camera in cameras])
    camera_points = np.einsum("cij,mj->cmi", rotation, np.asarray(points, dtype=np.float64)) + translation[:, None]
    depth = camera_points[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        x, y = camera_points[..., 0] / depth, camera_points[..., 1] / depth
    coefficients = distortion_table(cameras)[:, :, None]
    x, y = distort(x, y, coefficients)
    K = np.stack([camera.K for camera in cameras])[:, :, :, None]
    pixels = np.stack([K[:, 0, 0] * x + K[:, 0, 1] * y + K[:, 0, 2], K[:, 1, 1] * y + K[:, 1, 2]], axis=-1)
    return pixels, depth


def distortion_table(cameras: list[Camera]) -> np.ndarray:
    """(8, C) distortion coefficients k1, k2, p1, p2, k3, k4, k5, k6 per camera, zeros where not given."""
    table = np.zeros((8, len(cameras)))
    for index, camera in enumerate(cameras):
        if len(camera.dist) > 8:
            raise CameraFileError(f"camera {index}: {len(camera.dist)} distortion coefficients; up to 8 are supported here")
        table[:len(camera.dist), index] = camera.dist
    return table


def read_cameras_json(path: str | os.PathLike) -> dict[str, Camera]:
    """Read cameras.json (DESIGN §4): {name: {K, dist, R, t, width, height, role}}; returns cameras by name."""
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
        cameras[name] = Camera(K=K, R=R, t=t, dist=np.zeros(5) if dist is None else dist, width=width, height=height, role=role)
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
