"""2D and 3D keypoint files (docs/architecture.md) as arrays in the order of smplxlite.body.keypoints (118 keypoints).

Every reader returns (118, 3) arrays of (x, y) pixels and confidence, or (118, 4) of (x, y, z) metres and
confidence; confidence 0 means missing, and a missing keypoint has zero coordinates. Layouts:

    annots/<cam>/<frame:06d>.json       EasyMocap (read also as a bare list of people, with "id" for "personID"
                                        and "keypoints2d" for "keypoints"):
                                        {"filename", "height", "width", "annots": [{"personID",
                                        "bbox", "keypoints" (25 x 3), "handl2d", "handr2d" (21 x 3 each),
                                        "face2d" (OpenPose's 70 x 3)}]}
    <name>_keypoints.json               OpenPose: {"version": 1.3, "people": [{"pose_keypoints_2d" (75),
                                        "hand_left_keypoints_2d", "hand_right_keypoints_2d" (63 each),
                                        "face_keypoints_2d" (210)}]}, flat lists of x, y, confidence
    keypoints3d/<frame:06d>.json        EasyMocap: [{"id": 0, "keypoints3d": [[x, y, z, c], ... 118]}]; read also
                                        as EasyMocap writes it: body25 alone (25 rows), body and hands (67),
                                        with OpenPose's 70 face points (137), x, y, z without confidence
                                        (taken as 1), "personID" for "id"
    smpl/<frame:06d>.json               EasyMocap: [{"id": 0, "Rh": [[3]], "Th": [[3]], "poses": [[P]],
                                        "shapes": [[B]], "expression": [[E]], "model": name}] ("model", ours:
                                        the body model that made it; EasyMocap ignores the key)

The face parts hold OpenPose's 70 points: the 17 contour points, our 51, then the 2 pupils; readers keep the 51,
writers put zeros (missing) in the other 19.

Reading rules, the same for every format:
- a file that is missing, not JSON, holds no person, or has a part with a wrong number of keypoints (or rows that
  are not (x, y, confidence)) raises KeypointsError naming the file and what was expected; "no person" raises its
  subclass NoPersonError, so that a stage can report an empty view instead of failing;
- a hand or face part that is absent or an empty list (a detector run without hands or face) is read as missing;
- NaN or infinite coordinates or confidences (JSON NaN, Infinity, null) make that keypoint missing, and a warning
  naming the file and the count is logged (logger smplxlite.io.keypoints); so is a negative confidence;
- several people: `person=None` takes the one with the highest mean body25 confidence (the first of equals);
  an int takes EasyMocap's personID (annots) or the index in OpenPose's "people" list.

Writers are atomic (smplxlite.io.atomic): an interrupted job leaves no partial file. They write a keypoint with a
non-finite value or a confidence of 0 or less as missing (zeros), so that every file is strict JSON.
"""

from __future__ import annotations

import json
import logging
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from smplxlite.body.keypoints import BODY, FACE, LEFT_HAND, NUM_KEYPOINTS, RIGHT_HAND
from smplxlite.errors import SmplxliteError
from smplxlite.io.atomic import write_text_atomic

log = logging.getLogger(__name__)

# OpenPose's 70 face points: 17 contour points first, then the 51 we keep, then the 2 pupils
FACE70 = 70
FACE70_KEPT = slice(17, 68)
# (EasyMocap annots key, OpenPose key, slice of our order, keypoints in the file's part)
_PARTS = (
    ("keypoints", "pose_keypoints_2d", BODY, 25),
    ("handl2d", "hand_left_keypoints_2d", LEFT_HAND, 21),
    ("handr2d", "hand_right_keypoints_2d", RIGHT_HAND, 21),
    ("face2d", "face_keypoints_2d", FACE, FACE70),
)


# keypoints3d files by their row count: (slice of our order, rows of the file) per part. EasyMocap writes body25
# alone (25), body and hands (67), ours (118), or body, hands and OpenPose's 70 face points (137).
_KEYPOINTS3D_LAYOUTS = {
    25: ((BODY, slice(0, 25)),),
    67: ((BODY, slice(0, 25)), (LEFT_HAND, slice(25, 46)), (RIGHT_HAND, slice(46, 67))),
    NUM_KEYPOINTS: ((slice(0, NUM_KEYPOINTS), slice(0, NUM_KEYPOINTS)),),
    137: (
        (BODY, slice(0, 25)),
        (LEFT_HAND, slice(25, 46)),
        (RIGHT_HAND, slice(46, 67)),
        (FACE, slice(67 + 17, 67 + 68)),
    ),
}


class KeypointsError(SmplxliteError):
    """A keypoint file is missing, unreadable or malformed; the message names the file and what was expected."""


class NoPersonError(KeypointsError):
    """A keypoint file is well formed but holds nobody (OpenPose writes such files for empty views)."""


@dataclass
class SmplParameters:
    """One person's parameters in EasyMocap's smpl layout: Rh (3,) axis-angle root rotation (radians) about the
    body frame's origin; Th (3,) translation (metres); poses (P,) axis-angle of the joints (radians, 3 per joint,
    as the body model orders them); shapes (B,) shape coefficients; expression (E,) expression coefficients
    (empty when the file has none); model: the body model whose joints `poses` follows ('SMPL-X', 'anny', ...; empty
    when the file does not say). EasyMocap's SMPL-X loader reads the first 10 shapes and expressions and 55 joints,
    so a file of another model says which model made it."""

    Rh: np.ndarray
    Th: np.ndarray
    poses: np.ndarray
    shapes: np.ndarray
    expression: np.ndarray = field(default_factory=lambda: np.zeros(0))
    model: str = ""


def annots_json(keypoints: np.ndarray, width: int, height: int, image_name: str, person_id: int = 0) -> dict:
    """EasyMocap's annots of one view with one person: keypoints (118, 3) pixels and confidence in our order;
    width, height: the image size in pixels; image_name: the image path stored as "filename". The face is written
    as OpenPose's 70 points (contour and pupils missing); bbox is the found keypoints' box with a 10 % margin and
    its confidence 1 (0 when nothing was found)."""
    keypoints = _checked_array(keypoints, 3, "keypoints")
    face70 = np.zeros((FACE70, 3))
    face70[FACE70_KEPT] = keypoints[FACE]
    found = keypoints[keypoints[:, 2] > 0, :2]
    box = _box(found) if len(found) else np.zeros(4)
    return {
        "filename": image_name,
        "height": int(height),
        "width": int(width),
        "annots": [
            {
                "personID": int(person_id),
                "bbox": [*np.round(box, 2).tolist(), 1.0 if len(found) else 0.0],
                "keypoints": _rows(keypoints[BODY]),
                "handl2d": _rows(keypoints[LEFT_HAND]),
                "handr2d": _rows(keypoints[RIGHT_HAND]),
                "face2d": _rows(face70),
                "isKeyframe": False,
            }
        ],
    }


def write_annots(
    path: str | os.PathLike, keypoints: np.ndarray, width: int, height: int, image_name: str, person_id: int = 0
) -> None:
    """Write `keypoints` (118, 3) as an EasyMocap annots file (see annots_json), atomically."""
    write_text_atomic(path, json.dumps(annots_json(keypoints, width, height, image_name, person_id)) + "\n")


def read_annots(path: str | os.PathLike, person: int | None = None) -> np.ndarray:
    """(118, 3) keypoints (pixels, confidence) of one person of an EasyMocap annots file.

    person: the personID to read, or None for the person with the highest mean body25 confidence."""
    path = Path(path)
    data = _load_json(path)
    people = data if isinstance(data, list) else data.get("annots") if isinstance(data, dict) else None
    if not isinstance(people, list):
        raise KeypointsError(f"{path}: expected an EasyMocap annots object with an 'annots' list, or a bare list")
    people = [_with_aliases(entry, {"keypoints2d": "keypoints"}) for entry in people]
    parsed = [_person_2d(path, entry, index, openpose=False) for index, entry in enumerate(people)]
    ids = [_person_id(entry, index) for index, entry in enumerate(people)]
    return _choose(path, parsed, ids, person, "personID")


def openpose_json(keypoints: np.ndarray) -> dict:
    """OpenPose's JSON of one person: keypoints (118, 3) in our order as flat pose (25), hand (21 each) and face
    (70, contour and pupils missing) lists of x, y, confidence."""
    keypoints = _checked_array(keypoints, 3, "keypoints")
    face70 = np.zeros((FACE70, 3))
    face70[FACE70_KEPT] = keypoints[FACE]
    flat = lambda rows: np.round(rows, 3).reshape(-1).tolist()  # noqa: E731
    return {
        "version": 1.3,
        "people": [
            {
                "person_id": [-1],
                "pose_keypoints_2d": flat(keypoints[BODY]),
                "face_keypoints_2d": flat(face70),
                "hand_left_keypoints_2d": flat(keypoints[LEFT_HAND]),
                "hand_right_keypoints_2d": flat(keypoints[RIGHT_HAND]),
                "pose_keypoints_3d": [],
                "face_keypoints_3d": [],
                "hand_left_keypoints_3d": [],
                "hand_right_keypoints_3d": [],
            }
        ],
    }


def write_openpose(path: str | os.PathLike, keypoints: np.ndarray) -> None:
    """Write `keypoints` (118, 3) as an OpenPose `<name>_keypoints.json` file (see openpose_json), atomically."""
    write_text_atomic(path, json.dumps(openpose_json(keypoints)) + "\n")


def read_openpose(path: str | os.PathLike, person: int | None = None) -> np.ndarray:
    """(118, 3) keypoints (pixels, confidence) of one person of an OpenPose JSON file (body25 model).

    person: the index in "people", or None for the person with the highest mean body25 confidence."""
    path = Path(path)
    data = _load_json(path)
    people = data.get("people") if isinstance(data, dict) else None
    if not isinstance(people, list):
        raise KeypointsError(f"{path}: expected an OpenPose object with a 'people' list")
    parsed = [_person_2d(path, entry, index, openpose=True) for index, entry in enumerate(people)]
    return _choose(path, parsed, list(range(len(people))), person, "index")


def read_keypoints3d(path: str | os.PathLike, person: int = 0) -> np.ndarray:
    """(118, 4) keypoints (x, y, z metres, confidence) of the entry with "id" `person` of an EasyMocap
    keypoints3d file."""
    path = Path(path)
    entry = _entry_with_id(path, _load_json(path), person, "keypoints3d")
    value = entry.get("keypoints3d")
    if value is None or (isinstance(value, list) and not value):
        raise KeypointsError(f"{path}: person {person} has no 'keypoints3d'")
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise KeypointsError(f"{path}: 'keypoints3d' of person {person} is not a list of numbers") from error
    if array.ndim != 2 or array.shape[1] not in (3, 4) or len(array) not in _KEYPOINTS3D_LAYOUTS:
        raise KeypointsError(
            f"{path}: 'keypoints3d' of person {person} has shape {array.shape}, expected rows of "
            f"(x, y, z[, confidence]) for {', '.join(map(str, sorted(_KEYPOINTS3D_LAYOUTS)))} keypoints"
        )
    if array.shape[1] == 3:  # EasyMocap writes x, y, z alone for points that carry no confidence
        array = np.c_[array, np.ones(len(array))]
    rows = np.zeros((NUM_KEYPOINTS, 4))
    for part, source in _KEYPOINTS3D_LAYOUTS[len(array)]:
        rows[part] = array[source]
    return _clean(path, rows)


def write_keypoints3d(path: str | os.PathLike, keypoints: np.ndarray, person: int = 0) -> None:
    """Write `keypoints` (118, 4) metres and confidence as an EasyMocap keypoints3d file, atomically."""
    keypoints = _checked_array(keypoints, 4, "keypoints3d")
    write_text_atomic(path, json.dumps([{"id": int(person), "keypoints3d": np.round(keypoints, 6).tolist()}]) + "\n")


def read_smpl(path: str | os.PathLike, person: int = 0) -> SmplParameters:
    """The parameters of the entry with "id" `person` of an EasyMocap smpl file (also the synthetic capture's
    gt/body files, whose extra keys are ignored). Values may be nested as EasyMocap writes them ([[...]]) or flat.
    Raises KeypointsError for a missing key, a wrong length (Rh, Th: 3; poses: a multiple of 3) or a value that
    is not finite (parameters cannot be missing)."""
    path = Path(path)
    entry = _entry_with_id(path, _load_json(path), person, "smpl")
    values = {}
    for key in ("Rh", "Th", "poses", "shapes", "expression"):
        if key not in entry:
            if key == "expression":
                values[key] = np.zeros(0)
                continue
            raise KeypointsError(f"{path}: person {person} has no '{key}'")
        try:
            array = np.asarray(entry[key], dtype=float)
        except (TypeError, ValueError) as error:
            raise KeypointsError(f"{path}: '{key}' of person {person} is not a list of numbers") from error
        if array.ndim > 2 or (array.ndim == 2 and array.shape[0] != 1):
            raise KeypointsError(f"{path}: '{key}' of person {person} has shape {array.shape}, expected (1, n) or (n,)")
        array = array.reshape(-1)
        if not np.all(np.isfinite(array)):
            raise KeypointsError(f"{path}: '{key}' of person {person} has NaN or infinite values")
        values[key] = array
    for key in ("Rh", "Th"):
        if len(values[key]) != 3:
            raise KeypointsError(f"{path}: '{key}' of person {person} has {len(values[key])} values, expected 3")
    if len(values["poses"]) % 3:
        raise KeypointsError(
            f"{path}: 'poses' of person {person} has {len(values['poses'])} values, expected a multiple of 3"
        )
    model = entry.get("model", "")
    if not isinstance(model, str):
        raise KeypointsError(f"{path}: 'model' of person {person} is not a string")
    return SmplParameters(**values, model=model)


def write_smpl(path: str | os.PathLike, parameters: SmplParameters, person: int = 0) -> None:
    """Write `parameters` as an EasyMocap smpl file (each value nested as [[...]]), atomically."""
    entry = {"id": int(person)}
    for key in ("Rh", "Th", "poses", "shapes", "expression"):
        entry[key] = [np.round(np.asarray(getattr(parameters, key), dtype=float).reshape(-1), 8).tolist()]
    if parameters.model:
        entry["model"] = parameters.model
    write_text_atomic(path, json.dumps([entry]) + "\n")


def read_views(folders: list, frames: list[int]) -> tuple[list[str], np.ndarray]:
    """2D keypoints of `frames` from chunk folders of <cam>/<frame:06d>.json (EasyMocap annots; a frame may sit
    in any of the folders). Returns the camera names (sorted) and (F, C, 118, 3); a view whose file holds nobody
    is all missing. Stops with the file named when a camera lacks a frame, and when fewer than 2 cameras exist."""
    folders = [Path(folder) for folder in folders]
    names = sorted(
        {camera.name for folder in folders if folder.is_dir() for camera in folder.iterdir() if camera.is_dir()}
    )
    if len(names) < 2:
        raise KeypointsError(
            f"{', '.join(map(str, folders))}: 2D keypoints of at least 2 cameras needed, found {len(names)}"
        )
    return names, np.stack([[_view_keypoints(folders, name, frame) for name in names] for frame in frames])


def _load_json(path: Path):
    if not path.is_file():
        raise KeypointsError(f"{path}: keypoint file not found")
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise KeypointsError(f"{path}: not valid JSON: {error}") from error


def _person_2d(path: Path, entry, index: int, openpose: bool) -> np.ndarray:
    if not isinstance(entry, dict):
        raise KeypointsError(f"{path}: person {index} is not a JSON object")
    keypoints = np.zeros((NUM_KEYPOINTS, 3))
    for annots_key, openpose_key, part, count in _PARTS:
        key = openpose_key if openpose else annots_key
        rows = _part(path, entry.get(key), key, count, 3, required=part == BODY, person=index, flat=openpose)
        keypoints[part] = rows[FACE70_KEPT] if part == FACE else rows
    return keypoints


def _part(
    path: Path, value, key: str, count: int, width: int, required: bool, person: int, flat: bool = False
) -> np.ndarray:
    """(count, width) rows of a part; an absent or empty optional part is all missing."""
    if value is None or (isinstance(value, list) and not value):
        if required:
            raise KeypointsError(f"{path}: person {person} has no '{key}', expected {count} keypoints")
        return np.zeros((count, width))
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise KeypointsError(f"{path}: '{key}' of person {person} is not a list of numbers") from error
    if flat:
        if array.ndim != 1 or array.size % width:
            raise KeypointsError(
                f"{path}: '{key}' has {array.size} values, expected {count * width} ({count} keypoints x {width})"
            )
        array = array.reshape(-1, width)
    if array.ndim != 2 or array.shape[1] != width:
        raise KeypointsError(
            f"{path}: '{key}' of person {person} has shape {array.shape}, expected rows of {width} values"
        )
    if len(array) != count:
        raise KeypointsError(f"{path}: '{key}' has {len(array)} keypoints, expected {count}")
    return array


def _clean(path: Path, keypoints: np.ndarray) -> np.ndarray:
    """Keypoints with any non-finite value or a negative confidence become missing (logged); missing ones get
    zero coordinates."""
    keypoints = keypoints.copy()
    bad = ~np.all(np.isfinite(keypoints), axis=1) | (np.nan_to_num(keypoints[:, -1], nan=0.0) < 0)
    if bad.any():
        log.warning("%s: %d keypoint(s) with NaN, infinite or negative values set to missing", path, int(bad.sum()))
    keypoints[bad] = 0.0
    keypoints[keypoints[:, -1] <= 0] = 0.0
    return keypoints


def _choose(path: Path, people: list[np.ndarray], ids: list, person: int | None, what: str) -> np.ndarray:
    if not people:
        raise NoPersonError(f"{path}: no person in the file")
    if person is None:
        scores = [
            np.nan_to_num(keypoints[BODY, 2], nan=0.0, posinf=0.0, neginf=0.0).clip(0).mean() for keypoints in people
        ]
        return _clean(path, people[int(np.argmax(scores))])
    if person not in ids:
        raise KeypointsError(f"{path}: no person with {what} {person} (present: {ids})")
    return _clean(path, people[ids.index(person)])


def _entry_with_id(path: Path, data, person: int, layout: str) -> dict:
    if not isinstance(data, list):
        raise KeypointsError(f"{path}: expected an EasyMocap {layout} list of people")
    if not data:
        raise NoPersonError(f"{path}: no person in the file")
    ids = [_person_id(entry, None) for entry in data]
    if person not in ids:
        raise KeypointsError(f"{path}: no person with id {person} (present: {ids})")
    return data[ids.index(person)]


def _person_id(entry, default):
    """A person's id: EasyMocap writes "id" in some files and "personID" in others, and reads both."""
    if not isinstance(entry, dict):
        return default
    return entry.get("id", entry.get("personID", default))


def _with_aliases(entry, aliases: dict[str, str]):
    """`entry` with each alias key (as other EasyMocap versions write it) under its canonical name."""
    if not isinstance(entry, dict):
        return entry
    entry = dict(entry)
    for alias, key in aliases.items():
        if alias in entry and key not in entry:
            entry[key] = entry.pop(alias)
    return entry


def _checked_array(keypoints: np.ndarray, width: int, what: str) -> np.ndarray:
    array = np.asarray(keypoints, dtype=float)
    if array.shape != (NUM_KEYPOINTS, width):
        raise ValueError(f"{what}: expected shape ({NUM_KEYPOINTS}, {width}), got {array.shape}")
    array = array.copy()
    array[~np.all(np.isfinite(array), axis=1) | ~(array[:, -1] > 0)] = 0.0
    return array


def _box(pixels: np.ndarray, margin: float = 0.1) -> np.ndarray:
    low, high = pixels.min(0), pixels.max(0)
    pad = margin * (high - low)
    return np.concatenate([low - pad, high + pad])


def _rows(array: np.ndarray) -> list:
    return np.round(array, 3).tolist()


def _view_keypoints(folders: list[Path], camera: str, frame: int) -> np.ndarray:
    paths = [folder / camera / f"{frame:06d}.json" for folder in folders]
    path = next((path for path in paths if path.is_file()), None)
    if path is None:
        raise KeypointsError(f"{paths[0]}: no 2D keypoints of camera {camera} for frame {frame}")
    try:
        return read_annots(path)
    except NoPersonError:  # nobody detected in this view: every keypoint missing
        return np.zeros((NUM_KEYPOINTS, 3))
