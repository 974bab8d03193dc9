"""The body model file of docs/architecture.md: one `.npz` format for SMPL-X, the open default and every Lite model.

Keys and shapes (N vertices, F faces, K joints, B shape and E expression components, T texture vertices,
P pose features, M keypoints):

    v_template (N, 3) metres            f (F, 3) vertex ids
    shapedirs (N, 3, B)                 exprdirs (N, 3, E)
    posedirs (P, 3N), P = 9 (K - 1), or P = 0 for a model without pose correctives (equivalent to all zeros)
    J_regressor (K, N)                  parents (K,), parents[0] = -1, parents[k] < k
    weights (N, K) skinning weights     vt (T, 2), ft (F, 3) per-wedge UVs
    keypoint_regressor (M, N + K)       maps [posed vertices; posed joints] to the keypoints of smplxlite.body.keypoints
    joint_names (K,)  keypoint_names (M,)
    regions (N,) int labels, region_names (R,): label k is region_names[k]; 0 is 'body'
    meta: JSON text: source, licence, and how the file was made
"""

from __future__ import annotations

import json
import os
import tokenize
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from smplxlite.errors import SmplxliteError
from smplxlite.io.atomic import atomic_path

ARRAY_KEYS = (
    "v_template",
    "f",
    "shapedirs",
    "exprdirs",
    "posedirs",
    "J_regressor",
    "parents",
    "weights",
    "vt",
    "ft",
    "keypoint_regressor",
    "joint_names",
    "keypoint_names",
    "regions",
    "region_names",
)
REGION_NAMES = (
    "body",
    "eyeballs",
    "mouth_cavity",
    "tongue",
    "teeth",
    "nostrils",
    "inner_ears",
    "toe_seams",
    "inner_lips",
    "eye_sockets",
    "hidden",
)


_FLOATS, _INTEGERS, _NAMES = "f", "iu", "U"
_KIND_NAMES = {_FLOATS: "floating point", _INTEGERS: "integers", _NAMES: "strings"}
_ARRAY_KINDS = {
    **dict.fromkeys(
        ("v_template", "shapedirs", "exprdirs", "posedirs", "J_regressor", "weights", "vt", "keypoint_regressor"),
        _FLOATS,
    ),
    **dict.fromkeys(("f", "ft", "parents", "regions"), _INTEGERS),
    **dict.fromkeys(("joint_names", "keypoint_names", "region_names"), _NAMES),
}


class BodyModelError(SmplxliteError):
    """A body model file is missing keys or has inconsistent shapes; the message names the file and the key."""


@dataclass
class BodyModel:
    """Arrays of a body model file (see the module docstring for keys and shapes)."""

    v_template: np.ndarray
    f: np.ndarray
    shapedirs: np.ndarray
    exprdirs: np.ndarray
    posedirs: np.ndarray
    J_regressor: np.ndarray
    parents: np.ndarray
    weights: np.ndarray
    vt: np.ndarray
    ft: np.ndarray
    keypoint_regressor: np.ndarray
    joint_names: np.ndarray
    keypoint_names: np.ndarray
    regions: np.ndarray
    region_names: np.ndarray
    meta: dict = field(default_factory=dict)

    @property
    def num_vertices(self) -> int:
        return len(self.v_template)

    @property
    def num_joints(self) -> int:
        return len(self.parents)

    @property
    def num_shape(self) -> int:
        return self.shapedirs.shape[2]

    @property
    def num_expression(self) -> int:
        return self.exprdirs.shape[2]

    def region_mask(self, name: str) -> np.ndarray:
        """(N,) bool: the vertices labelled `name`."""
        names = [str(n) for n in self.region_names]
        if name not in names:
            return np.zeros(self.num_vertices, dtype=bool)
        return self.regions == names.index(name)

    def validate(self, where: str = "body model") -> None:
        """Raise BodyModelError naming the first inconsistency between keys."""
        n, k = self.num_vertices, self.num_joints
        expected = {
            "v_template": (n, 3),
            "shapedirs": (n, 3, None),
            "exprdirs": (n, 3, None),
            "J_regressor": (k, n),
            "weights": (n, k),
            "f": (None, 3),
            "ft": (len(self.f), 3),
            "vt": (None, 2),
            "keypoint_regressor": (None, n + k),
            "joint_names": (k,),
            "keypoint_names": (len(self.keypoint_regressor),),
            "regions": (n,),
        }
        for key, shape in expected.items():
            actual = np.shape(getattr(self, key))
            if len(actual) != len(shape) or any(s is not None and s != a for s, a in zip(shape, actual)):
                raise BodyModelError(f"{where}: {key} has shape {actual}, expected {_shape_text(shape)}")
        if self.posedirs.shape not in ((9 * (k - 1), 3 * n), (0, 3 * n)):
            raise BodyModelError(
                f"{where}: posedirs has shape {self.posedirs.shape}, expected ({9 * (k - 1)}, {3 * n}) or (0, {3 * n})"
            )
        if self.parents[0] != -1 or np.any(self.parents[1:] < 0) or np.any(self.parents[1:] >= np.arange(1, k)):
            raise BodyModelError(f"{where}: parents must start with -1 and list each parent before its child")
        if self.f.min() < 0 or self.f.max() >= n:
            raise BodyModelError(f"{where}: f has vertex ids outside [0, {n})")
        if len(self.vt) and (self.ft.min() < 0 or self.ft.max() >= len(self.vt)):
            raise BodyModelError(f"{where}: ft has ids outside [0, {len(self.vt)})")
        if np.any(self.weights < -1e-6) or not np.allclose(self.weights.sum(axis=1), 1.0, atol=1e-4):
            raise BodyModelError(f"{where}: weights must be non-negative with rows summing to 1")
        if self.regions.min() < 0 or self.regions.max() >= len(self.region_names):
            raise BodyModelError(f"{where}: regions has labels outside region_names")
        for key in (key for key, kind in _ARRAY_KINDS.items() if kind == _FLOATS):
            if not np.all(np.isfinite(getattr(self, key))):
                raise BodyModelError(f"{where}: {key} has non-finite values")


def load_body_model(path: str | os.PathLike) -> BodyModel:
    """Load and validate a body model file."""
    path = Path(path)
    if not path.is_file():
        raise BodyModelError(f"{path}: body model file not found")
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [key for key in (*ARRAY_KEYS, "meta") if key not in data.files]
            if not missing:
                arrays = {key: data[key] for key in ARRAY_KEYS}
                meta = json.loads(str(data["meta"]))
    # numpy parses an array's header as Python literals: a damaged one raises what the tokenizer raises
    except (OSError, EOFError, ValueError, SyntaxError, tokenize.TokenError, zipfile.BadZipFile, zlib.error) as error:
        raise BodyModelError(f"{path}: not a readable body model file (npz of arrays, no pickles): {error}") from error
    if missing:
        raise BodyModelError(f"{path}: missing keys {', '.join(missing)}")
    if not isinstance(meta, dict):
        raise BodyModelError(f"{path}: meta must be a JSON object, found {type(meta).__name__}")
    for key, kinds in _ARRAY_KINDS.items():
        if arrays[key].dtype.kind not in kinds:
            raise BodyModelError(f"{path}: {key} has dtype {arrays[key].dtype}, expected {_KIND_NAMES[kinds]}")
    model = BodyModel(**arrays, meta=meta)
    model.validate(str(path))
    return model


def save_body_model(path: str | os.PathLike, model: BodyModel) -> None:
    """Validate and write a body model file atomically (compressed npz, float32 arrays, no pickles)."""
    model.validate(str(path))
    stored = {_FLOATS: np.float32, _INTEGERS: np.int32, _NAMES: str}
    arrays = {key: np.asarray(getattr(model, key)).astype(stored[_ARRAY_KINDS[key]]) for key in ARRAY_KEYS}
    with atomic_path(path) as temporary:
        np.savez_compressed(temporary, **arrays, meta=np.array(json.dumps(model.meta, sort_keys=True)))


def _shape_text(shape: tuple) -> str:
    return "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"
