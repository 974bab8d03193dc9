"""Camera files: the project's cameras.json and EasyMocap's intri.yml / extri.yml, read into and written from
`smplxlite.geometry.Camera` (its conventions: docs/architecture.md)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import cv2
import numpy as np
import yaml

from smplxlite.errors import SmplxliteError
from smplxlite.geometry import Camera
from smplxlite.io.atomic import atomic_path, write_text_atomic

ROLES = ("rgb", "ir")


class CameraFileError(SmplxliteError):
    """A camera file is missing, unreadable or inconsistent; the message names the file and the camera."""


def read_cameras_json(path: str | os.PathLike) -> dict[str, Camera]:
    """Read cameras.json (docs/architecture.md): {name: {K, dist, R, t, width, height, role}}; returns cameras by
    name."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise CameraFileError(f"{path}: cannot read camera file: {error}") from error
    if not isinstance(data, dict) or not data:
        raise CameraFileError(f"{path}: expected an object of cameras by name, found {type(data).__name__}")
    cameras = {}
    for name, entry in data.items():
        if not isinstance(entry, dict):
            raise CameraFileError(f"{path}: camera '{name}' is a {type(entry).__name__}, expected an object")
        missing = [key for key in ("K", "dist", "R", "t", "width", "height", "role") if key not in entry]
        if missing:
            raise CameraFileError(f"{path}: camera '{name}' lacks {', '.join(missing)}")
        try:
            cameras[name] = Camera(**{key: entry[key] for key in ("K", "dist", "R", "t", "width", "height", "role")})
        except (TypeError, ValueError) as error:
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
    intri, extri = _read_storage(intri_path), _read_storage(extri_path)
    names = intri.get("names")
    if not isinstance(names, list) or not names:
        raise CameraFileError(f"{intri_path}: no 'names' sequence")
    cameras = {}
    for name in map(str, names):
        K = _read_matrix(intri, f"K_{name}", intri_path, (3, 3))
        dist = _read_matrix(intri, f"dist_{name}", intri_path, None, required=False)
        if f"Rot_{name}" in extri:
            R = _read_matrix(extri, f"Rot_{name}", extri_path, (3, 3))
        else:
            R, _ = cv2.Rodrigues(_read_matrix(extri, f"R_{name}", extri_path, (3, 1)))
        t = _read_matrix(extri, f"T_{name}", extri_path, (3, 1))
        width, height = _read_int(intri, f"W_{name}", intri_path), _read_int(intri, f"H_{name}", intri_path)
        if width is None or height is None:
            if sizes is None or name not in sizes:
                raise CameraFileError(f"{intri_path}: camera '{name}' has no W_/H_ entries and no size was given")
            width, height = sizes[name]
        role = str(intri.get(f"role_{name}", "rgb"))
        cameras[name] = Camera(
            K=K, R=R, t=t, dist=np.zeros(5) if dist is None else dist, width=width, height=height, role=role
        )
        _check_camera(cameras[name], f"{intri_path}: camera '{name}'")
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
    if not np.allclose([camera.K[1, 0], *camera.K[2]], [0.0, 0.0, 0.0, 1.0], atol=1e-9):
        raise CameraFileError(f"{where}: K must be a pinhole matrix [[fx, s, cx], [0, fy, cy], [0, 0, 1]]")
    if not (np.all(np.isfinite(camera.t)) and np.all(np.isfinite(camera.dist))):
        raise CameraFileError(f"{where}: t and dist must be finite")
    if not np.allclose(camera.R @ camera.R.T, np.eye(3), atol=1e-6) or np.linalg.det(camera.R) < 0:
        raise CameraFileError(f"{where}: R is not a rotation matrix")


class _OpenCVLoader(yaml.SafeLoader):
    """PyYAML's safe loader that also reads OpenCV's `!!opencv-matrix` maps (rows, cols, dt, data) as arrays."""


def _opencv_matrix(loader: yaml.SafeLoader, node: yaml.Node) -> np.ndarray:
    fields = loader.construct_mapping(node, deep=True)
    try:
        values = [float(value) for value in fields["data"]]
        return np.asarray(values, dtype=np.float64).reshape(int(fields["rows"]), int(fields["cols"]))
    except (KeyError, TypeError, ValueError) as error:
        raise yaml.constructor.ConstructorError(
            None, None, f"malformed !!opencv-matrix: {error}", node.start_mark
        ) from error


_OpenCVLoader.add_constructor("tag:yaml.org,2002:opencv-matrix", _opencv_matrix)


def _read_storage(path: str | os.PathLike) -> dict:
    """The entries of an OpenCV FileStorage YAML file (intri.yml, extri.yml) by key. Parsed with PyYAML, not
    cv2.FileStorage: OpenCV aborts the process on some malformed files (tests/test_fuzz_readers.py)."""
    path = Path(path)
    if not path.is_file():
        raise CameraFileError(f"{path}: file not found")
    try:  # OpenCV's '%YAML:1.0' directive is not YAML that PyYAML accepts
        text = "\n".join(line for line in path.read_text().splitlines() if not line.startswith("%"))
        data = yaml.load(text, Loader=_OpenCVLoader)  # a safe loader with one more tag
    except (UnicodeDecodeError, yaml.YAMLError) as error:
        raise CameraFileError(f"{path}: not an OpenCV YAML file: {error}") from error
    if not isinstance(data, dict):
        raise CameraFileError(f"{path}: not an OpenCV YAML file of named entries")
    return data


def _write_names(storage: cv2.FileStorage, names: list[str]) -> None:
    storage.startWriteStruct("names", cv2.FILE_NODE_SEQ)
    for name in names:
        storage.write("", name)
    storage.endWriteStruct()


def _read_matrix(
    storage: dict, key: str, path, shape: tuple[int, int] | None, required: bool = True
) -> np.ndarray | None:
    """The matrix `key` of a FileStorage file, of `shape` (None: any), or None when absent and not `required`."""
    if key not in storage:
        if required:
            raise CameraFileError(f"{path}: missing matrix '{key}'")
        return None
    matrix = storage[key]
    if not isinstance(matrix, np.ndarray) or (shape is not None and matrix.size != shape[0] * shape[1]):
        expected = "a matrix" if shape is None else f"a {shape[0]} x {shape[1]} matrix"
        raise CameraFileError(f"{path}: '{key}' is not {expected}")
    return matrix if shape is None else matrix.reshape(shape)


def _read_int(storage: dict, key: str, path) -> int | None:
    value = storage.get(key)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value != int(value):
        raise CameraFileError(f"{path}: '{key}' is {value!r}, expected a whole number")
    return int(value)
