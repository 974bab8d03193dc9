"""The body fit file, `body_fit/fit.npz`: the contract between stage 8 (body fit, which writes it) and stage 10
(Lite-D) and the benchmarks, which read it.

A compressed `.npz` without pickles, float32 arrays, int32 frames, text as unicode arrays. F frames, K joints,
B shape and E expression components. Every file holds

    frames (F,) int32          the capture's frame numbers
    model () text              which body model made it: its `meta['source']` ('SMPL-X', 'anny 0.3', ...)
    joint_names (K,) text      the model's joints, in the order of `pose`
    pose (F, K, 3)             axis-angle (radians) of every joint, joint 0 the global rotation about the root joint
    global_orient (F, 3)       pose[:, 0]
    transl (F, 3)              metres, added after posing
    betas (1, B)               shape, one for the action
    expression (F, E)          expression coefficients
    keypoints (F, 118, 3)      the fitted model's keypoints (smplxlite.body.keypoints order), metres

and, when the model is SMPL-X (its 55 joints in SMPL-X's order), the smplx package's other pose arrays, so that
`smplx.SMPLX(model_path, use_pca=False, flat_hand_mean=True, num_betas=B, num_expression_coeffs=E,
batch_size=F)(**arrays)` poses the same body:

    body_pose (F, 63)          joints 1 to 21        jaw_pose, leye_pose, reye_pose (F, 3)   joints 22, 23, 24
    left_hand_pose (F, 45)     joints 25 to 39       right_hand_pose (F, 45)                 joints 40 to 54

The subject's shape, `results/<subject>/body_shape.json` (`write_body_shape`, `read_body_shape`; written by
`body_shape`, read by `body_fit`, whose every action of the subject holds it): {"model": text, "betas": [B floats],
"frames": int, "actions": [text]}, the frames and actions it was fitted on.

Both our LBS and smplx's rotate the body by joint 0's rotation about the root (pelvis) joint of the shaped rest
mesh, J_regressor[0] @ v_shaped, and add the translation last, so global_orient and transl mean the same in both.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from smplxlite.errors import SmplxliteError
from smplxlite.io.atomic import atomic_path, write_text_atomic

# smplx.SMPLX's pose arrays: name and the joints of SMPL-X's 55 that each holds
SMPLX_POSE_PARTS = {
    "global_orient": slice(0, 1),
    "body_pose": slice(1, 22),
    "jaw_pose": slice(22, 23),
    "leye_pose": slice(23, 24),
    "reye_pose": slice(24, 25),
    "left_hand_pose": slice(25, 40),
    "right_hand_pose": slice(40, 55),
}
_COMMON_KEYS = ("frames", "model", "joint_names", "pose", "global_orient", "transl", "betas", "expression", "keypoints")


class BodyFitFileError(SmplxliteError):
    """A body fit file is missing, lacks a key or has inconsistent shapes; the message names the file and key."""


@dataclass
class BodyFitFile:
    """The contents of a body fit file (shapes in the module docstring; betas here (B,)).

    frames (F,) int; betas (B,); pose (F, K, 3) radians; transl (F, 3) metres; expression (F, E);
    keypoints (F, 118, 3) metres; model: the body model's source; joint_names (K,)."""

    frames: np.ndarray
    betas: np.ndarray
    pose: np.ndarray
    transl: np.ndarray
    expression: np.ndarray
    keypoints: np.ndarray
    model: str
    joint_names: np.ndarray

    @property
    def is_smplx(self) -> bool:
        """Whether the joints are SMPL-X's 55, in its order."""
        from smplxlite.body.smplx import JOINT_NAMES

        return [str(name) for name in self.joint_names] == list(JOINT_NAMES)

    def index(self, frame: int, where: str = "body fit") -> int:
        """The position of frame number `frame` in `frames`."""
        found = np.flatnonzero(np.asarray(self.frames) == frame)
        if not len(found):
            raise BodyFitFileError(f"{where}: no body fit for frame {frame}")
        return int(found[0])


def write_body_fit(path: str | os.PathLike, fit: BodyFitFile) -> None:
    """Write `fit` to a body fit file (atomic), with smplx's per-part pose arrays when the model is SMPL-X."""
    path = Path(path)
    arrays = _check(fit, str(path))
    pose = arrays["pose"]
    arrays["global_orient"] = pose[:, 0]
    if fit.is_smplx:
        for name, joints in SMPLX_POSE_PARTS.items():
            arrays[name] = pose[:, joints].reshape(len(pose), -1)
    arrays["betas"] = arrays["betas"][None]
    with atomic_path(path) as temporary:
        np.savez_compressed(temporary, **arrays)


def read_body_fit(path: str | os.PathLike) -> BodyFitFile:
    """Read and check a body fit file of `write_body_fit`."""
    path = Path(path)
    if not path.is_file():
        raise BodyFitFileError(f"{path}: body fit file not found")
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [key for key in _COMMON_KEYS if key not in data.files]
            if missing:
                raise BodyFitFileError(f"{path}: missing keys {', '.join(missing)}")
            arrays = {key: data[key] for key in data.files}
    except (OSError, ValueError) as error:
        if isinstance(error, BodyFitFileError):
            raise
        raise BodyFitFileError(f"{path}: not a readable body fit file: {error}") from error
    betas = arrays["betas"]
    if betas.ndim != 2 or len(betas) != 1:
        raise BodyFitFileError(f"{path}: betas has shape {betas.shape}, expected (1, B)")
    fit = BodyFitFile(
        frames=arrays["frames"].astype(np.int64),
        betas=betas[0].astype(np.float64),
        pose=arrays["pose"].astype(np.float64),
        transl=arrays["transl"].astype(np.float64),
        expression=arrays["expression"].astype(np.float64),
        keypoints=arrays["keypoints"].astype(np.float64),
        model=str(arrays["model"]),
        joint_names=arrays["joint_names"].astype(str),
    )
    _check(fit, str(path))
    parts = {"global_orient": slice(0, 1)} | (SMPLX_POSE_PARTS if fit.is_smplx else {})
    for name, joints in parts.items():
        if name not in arrays:
            raise BodyFitFileError(f"{path}: missing key {name} (an SMPL-X fit)")
        expected = fit.pose[:, joints].reshape(len(fit.pose), -1)
        if arrays[name].shape != expected.shape or not np.allclose(arrays[name], expected, atol=1e-6):
            raise BodyFitFileError(
                f"{path}: {name} {arrays[name].shape} does not hold joints {joints.start} to {joints.stop - 1} of pose"
            )
    return fit


@dataclass
class BodyShapeFile:
    """A subject's shape: betas (B,) of `model`, fitted on `frames` frames of `actions`."""

    model: str
    betas: np.ndarray
    frames: int
    actions: list[str]


def write_body_shape(path: str | os.PathLike, shape: BodyShapeFile) -> None:
    """Write a subject's shape file (JSON, atomic)."""
    record = {
        "model": shape.model,
        "betas": [float(value) for value in np.asarray(shape.betas, dtype=np.float64).reshape(-1)],
        "frames": int(shape.frames),
        "actions": list(shape.actions),
    }
    write_text_atomic(path, json.dumps(record, indent=1) + "\n")


def read_body_shape(path: str | os.PathLike) -> BodyShapeFile:
    """Read and check a subject's shape file of `write_body_shape`."""
    path = Path(path)
    if not path.is_file():
        raise BodyFitFileError(f"{path}: subject shape file not found")
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:
        raise BodyFitFileError(f"{path}: not a readable subject shape file: {error}") from error
    missing = [
        key for key in ("model", "betas", "frames", "actions") if not isinstance(record, dict) or key not in record
    ]
    if missing:
        raise BodyFitFileError(f"{path}: missing keys {', '.join(missing)}")
    betas = np.asarray(record["betas"], dtype=np.float64)
    if betas.ndim != 1 or not len(betas) or not np.isfinite(betas).all():
        raise BodyFitFileError(f"{path}: betas must be a list of finite numbers")
    return BodyShapeFile(str(record["model"]), betas, int(record["frames"]), [str(a) for a in record["actions"]])


def _check(fit: BodyFitFile, where: str) -> dict[str, np.ndarray]:
    """The file's float32 / int32 / text arrays of `fit`; raises BodyFitFileError naming a wrong shape."""
    frames, joints = len(np.asarray(fit.frames)), len(np.asarray(fit.joint_names))
    expected = {
        "frames": (frames,),
        "betas": (None,),
        "pose": (frames, joints, 3),
        "transl": (frames, 3),
        "expression": (frames, None),
        "keypoints": (frames, None, 3),
        "joint_names": (joints,),
    }
    arrays = {}
    for key, shape in expected.items():
        value = np.asarray(getattr(fit, key))
        if value.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, value.shape)):
            text = ", ".join("any" if s is None else str(s) for s in shape)
            raise BodyFitFileError(f"{where}: {key} has shape {value.shape}, expected ({text})")
        if key == "frames":
            value = value.astype(np.int32)
        elif key == "joint_names":
            value = value.astype(str)
        else:
            if not np.all(np.isfinite(value)):
                raise BodyFitFileError(f"{where}: {key} has non-finite values")
            value = value.astype(np.float32)
        arrays[key] = value
    arrays["model"] = np.array(str(fit.model))
    return arrays
