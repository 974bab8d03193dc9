"""File formats and layouts, one reader and one writer per artifact: cameras, images, meshes, keypoints, the capture
folder, and the files between stages (depth folders, scans, the body fit file, Lite-D folders, the stages' tables).
Algorithms never read files themselves; their layouts are in docs/architecture.md."""

from smplxlite.io.atomic import atomic_path, write_text_atomic
from smplxlite.io.body_fit import BodyFitFile, BodyFitFileError, read_body_fit, write_body_fit
from smplxlite.io.cameras import (
    CameraFileError,
    read_cameras_json,
    read_easymocap,
    select_cameras,
    write_cameras_json,
    write_easymocap,
)
from smplxlite.io.capture import (
    Board,
    CameraSpec,
    Capture,
    CaptureError,
    Floor,
    Rig,
    read_capture,
    read_floor,
    read_rig,
    validate_capture,
)
from smplxlite.io.depth import DepthFileError, read_depth, read_rectified_cameras, write_depth, write_rectified_cameras
from smplxlite.io.images import (
    ImageFileError,
    check_image_complete,
    image_size,
    read_exr_channels,
    read_image,
    write_image,
)
from smplxlite.io.lited import LitedFileError, read_lited, write_lited
from smplxlite.io.meshes import Mesh, MeshFileError, read_mesh, write_mesh
from smplxlite.io.scans import ScanFileError, has_scan, read_scan, write_scan
from smplxlite.io.tables import TABLES, TableFileError, read_summary, write_summary

__all__ = [
    "TABLES",
    "Board",
    "BodyFitFile",
    "BodyFitFileError",
    "CameraFileError",
    "CameraSpec",
    "Capture",
    "CaptureError",
    "Floor",
    "DepthFileError",
    "ImageFileError",
    "LitedFileError",
    "Mesh",
    "MeshFileError",
    "Rig",
    "ScanFileError",
    "TableFileError",
    "atomic_path",
    "check_image_complete",
    "has_scan",
    "image_size",
    "read_body_fit",
    "read_cameras_json",
    "read_capture",
    "read_depth",
    "read_easymocap",
    "read_floor",
    "read_exr_channels",
    "read_image",
    "read_lited",
    "read_mesh",
    "read_rectified_cameras",
    "read_rig",
    "read_scan",
    "read_summary",
    "select_cameras",
    "validate_capture",
    "write_body_fit",
    "write_cameras_json",
    "write_depth",
    "write_easymocap",
    "write_image",
    "write_lited",
    "write_mesh",
    "write_rectified_cameras",
    "write_scan",
    "write_summary",
    "write_text_atomic",
]
