"""The capture layout of docs/architecture.md: reading rig.yaml, locating views and checking that a capture is complete.

<capture>/rig.yaml
<capture>/rgb/<cam>/<frame:06d>.png|jpg        (or images/<cam>/..., EasyMocap's name, when rgb/ does not exist)
<capture>/ir/<cam>/<frame:06d>.png
<capture>/background/{rgb,ir}/<cam>.png
<capture>/annots/<cam>/<frame:06d>.json      (optional)
"""

from __future__ import annotations

import json
import logging
import os
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import jsonschema
import yaml

from smplxlite.errors import SmplxliteError
from smplxlite.io.atomic import write_text_atomic
from smplxlite.io.images import ImageFileError, check_image_complete, image_size, read_image

IMAGE_SUFFIXES = {"rgb": (".png", ".jpg", ".jpeg"), "ir": (".png",)}
_log = logging.getLogger(__name__)
_FRAME_FILE = re.compile(r"^(\d{6})\.(png|jpg|jpeg)$", re.IGNORECASE)


class CaptureError(SmplxliteError):
    """A capture is incomplete or inconsistent. `problems` lists each one, naming the file and what is wrong."""

    def __init__(self, root: Path, problems: list[str], shown: int = 20):
        self.problems = problems
        listed = "\n  ".join(problems[:shown])
        more = f"\n  ... and {len(problems) - shown} more" if len(problems) > shown else ""
        super().__init__(f"capture {root}: {len(problems)} problem(s):\n  {listed}{more}")


@dataclass(frozen=True)
class CameraSpec:
    """A camera as rig.yaml declares it: name, role ('rgb' or 'ir'), image size in pixels, lens (free text; the
    evaluation tables report 'telephoto' lenses apart from the others)."""

    name: str
    role: str
    width: int
    height: int
    lens: str = "standard"


@dataclass
class Board:
    """ChArUco board: squares along x and y, square and marker side in metres, cv2.aruco dictionary name."""

    squares_x: int
    squares_y: int
    square_length: float
    marker_length: float
    dictionary: str


@dataclass
class Rig:
    """The contents of rig.yaml. cameras: by name, in file order; stereo_pairs: (left, right) IR camera names."""

    cameras: dict[str, CameraSpec]
    stereo_pairs: list[tuple[str, str]]
    board: Board
    projectors: list[dict] = field(default_factory=list)
    name: str = ""

    def cameras_with_role(self, role: str) -> list[str]:
        return [name for name, camera in self.cameras.items() if camera.role == role]


@dataclass
class Capture:
    """A capture folder with its rig; frames: sorted frame numbers present in the first camera's folder."""

    root: Path
    rig: Rig
    frames: list[int]

    def view_path(self, role: str, camera: str, frame: int) -> Path:
        """Path of the image of `camera` ('rgb' or 'ir' role) at `frame` (PNG, or JPEG for RGB when that exists)."""
        folder = views_folder(self.root, role) / camera
        for suffix in IMAGE_SUFFIXES[role]:
            candidate = folder / f"{frame:06d}{suffix}"
            if candidate.exists():
                return candidate
        return folder / f"{frame:06d}.png"

    def background_path(self, role: str, camera: str) -> Path:
        return self.root / "background" / role / f"{camera}.png"

    def annots_path(self, camera: str, frame: int) -> Path:
        return self.root / "annots" / camera / f"{frame:06d}.json"


def views_folder(root: str | os.PathLike, role: str) -> Path:
    """The folder of a capture's views of `role`: <root>/rgb or <root>/ir; for RGB, EasyMocap's <root>/images when
    the capture has no rgb/ folder."""
    root = Path(root)
    if role == "rgb" and not (root / "rgb").is_dir() and (root / "images").is_dir():
        return root / "images"
    return root / role


def read_rig(path: str | os.PathLike) -> Rig:
    """Read and validate rig.yaml; raises CaptureError naming the file and each missing or wrong key."""
    path = Path(path)
    data = _read_yaml(path, "rig")
    problems = []
    cameras = {
        entry["name"]: CameraSpec(
            entry["name"], entry["role"], entry["width"], entry["height"], str(entry.get("lens", "standard"))
        )
        for entry in data["cameras"]
    }
    if len(cameras) != len(data["cameras"]):
        problems.append(f"{path}: cameras: names are not unique")
    pairs = [tuple(pair) for pair in data["stereo_pairs"]]
    for left, right in pairs:
        for name in (left, right):
            if name not in cameras or cameras[name].role != "ir":
                problems.append(f"{path}: stereo_pairs: '{name}' is not an IR camera of this rig")
    if problems:
        raise CaptureError(path.parent, problems)
    return Rig(
        cameras=cameras,
        stereo_pairs=pairs,
        board=Board(**data["board"]),
        projectors=data.get("projectors", []),
        name=data.get("name", path.parent.name),
    )


@dataclass
class Floor:
    """The contents of a calibration session's floor.yaml: `view`, the board view k (charuco/<cam>/<k>.png) with a
    board lying flat on the floor, printed face up; `board`, that board (rig.yaml's unless floor.yaml names one)."""

    view: int
    board: Board


def read_floor(path: str | os.PathLike, board: Board) -> Floor:
    """Read and validate a calibration session's floor.yaml; `board` is the rig's board, taken when the file names
    none. Raises CaptureError naming the file and each missing or wrong key."""
    path = Path(path)
    data = _read_yaml(path, "floor")
    return Floor(view=data["view"], board=Board(**data["board"]) if "board" in data else board)


def read_capture(root: str | os.PathLike) -> Capture:
    """Read a capture folder's rig.yaml and list its frames (from the first RGB camera, else the first camera)."""
    root = Path(root)
    if not root.is_dir():
        raise CaptureError(root, [f"{root}: capture folder not found"])
    rig = read_rig(root / "rig.yaml")
    reference = (rig.cameras_with_role("rgb") or list(rig.cameras))[0]
    folder = views_folder(root, rig.cameras[reference].role) / reference
    frames = sorted(int(match.group(1)) for entry in _listdir(folder) if (match := _FRAME_FILE.match(entry)))
    return Capture(root=root, rig=rig, frames=frames)


def validate_capture(
    capture: Capture, frames: list[int] | None = None, roles: tuple[str, ...] = ("rgb", "ir"), decode: bool = False
) -> None:
    """Check that every camera of the rig has a view for every frame, readable and of the rig's resolution.

    frames: frame numbers to check (default: the capture's frames); roles: which camera roles to check;
    decode: also decode every image (slow, catches corrupt data that an intact file end does not reveal).
    Also reports camera folders that rig.yaml does not declare and missing background plates.
    Raises CaptureError listing every problem found.
    """
    frames = capture.frames if frames is None else list(frames)
    problems = []
    if not frames:
        problems.append(f"{capture.root}: no frames found")
    for role in roles:
        declared = capture.rig.cameras_with_role(role)
        folder = views_folder(capture.root, role)
        present = set(_listdir(folder))
        for extra in sorted(present - set(declared)):
            problems.append(f"{folder / extra}: camera '{extra}' is not declared in rig.yaml")
        for camera in declared:
            spec = capture.rig.cameras[camera]
            if camera not in present:
                problems.append(f"{folder / camera}: folder of camera '{camera}' is missing")
                continue
            for frame in frames:
                problems += _check_view(
                    capture.view_path(role, camera, frame), spec, decode, f"camera '{camera}' frame {frame}"
                )
            background = capture.background_path(role, camera)
            if background.exists():
                problems += _check_view(background, spec, decode, f"background of camera '{camera}'")
            else:
                problems.append(f"{background}: background plate of camera '{camera}' is missing")
    if problems:
        raise CaptureError(capture.root, problems)


def _check_view(path: Path, spec: CameraSpec, decode: bool, what: str) -> list[str]:
    if not path.is_file():
        return [f"{path}: {what} is missing"]
    try:
        check_image_complete(path)
        if decode:
            height, width = read_image(path).shape[:2]
        else:
            width, height = image_size(path)
    except ImageFileError as error:
        return [f"{what}: {error}"]
    if (width, height) != (spec.width, spec.height):
        return [f"{path}: {what} is {width}x{height}, rig.yaml says {spec.width}x{spec.height}"]
    return []


def _listdir(folder: Path) -> list[str]:
    return sorted(os.listdir(folder)) if folder.is_dir() else []


def _read_yaml(path: Path, schema: str) -> dict:
    """A session file (<schema>.yaml) read and validated against io/schemas/<schema>.schema.yaml; raises
    CaptureError naming the file and each missing or wrong key."""
    if not path.is_file():
        raise CaptureError(path.parent, [f"{path}: {schema}.yaml not found"])
    try:
        data = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as error:
        raise CaptureError(path.parent, [f"{path}: not valid YAML: {error}"]) from error
    validator = jsonschema.Draft202012Validator(_schema(schema))
    problems = [
        f"{path}: {'/'.join(str(p) for p in error.absolute_path) or 'top level'}: {error.message}"
        for error in validator.iter_errors(data if data is not None else {})
    ]
    if problems:
        raise CaptureError(path.parent, problems)
    return data


def _schema(name: str) -> dict:
    return yaml.safe_load(resources.files("smplxlite.io").joinpath(f"schemas/{name}.schema.yaml").read_text())


def check_capture_to_file(
    root: str | os.PathLike, frames: list[int], report_path: str | os.PathLike, decode: bool = False
) -> dict:
    """Validate `frames` of the capture at `root` and write a JSON report (cameras, frames checked).

    Raises CaptureError (and writes nothing) when anything is wrong."""
    capture = read_capture(root)
    validate_capture(capture, frames=frames, decode=decode)
    report = {
        "capture": str(root),
        "frames": list(frames),
        "cameras": {role: capture.rig.cameras_with_role(role) for role in ("rgb", "ir")},
        "stereo_pairs": [list(pair) for pair in capture.rig.stereo_pairs],
        "decoded": decode,
        "problems": [],
    }
    write_text_atomic(report_path, json.dumps(report, indent=1) + "\n")
    _log.info("capture %s: frames %s complete", root, frames)
    return report
