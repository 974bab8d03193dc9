"""File formats and layouts, one reader and one writer per artifact: cameras, images, meshes, keypoints, the capture
folder. Algorithms never read files themselves; their layouts are in docs/architecture.md."""

from smplxlite.io.atomic import atomic_path, write_text_atomic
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
from smplxlite.io.images import ImageFileError, check_image_complete, image_size, read_image, write_image
from smplxlite.io.meshes import Mesh, MeshFileError, read_mesh, write_mesh

__all__ = [
    "Board",
    "CameraFileError",
    "CameraSpec",
    "Capture",
    "CaptureError",
    "Floor",
    "ImageFileError",
    "Mesh",
    "MeshFileError",
    "Rig",
    "atomic_path",
    "check_image_complete",
    "image_size",
    "read_cameras_json",
    "read_capture",
    "read_easymocap",
    "read_floor",
    "read_image",
    "read_mesh",
    "read_rig",
    "select_cameras",
    "validate_capture",
    "write_cameras_json",
    "write_easymocap",
    "write_image",
    "write_mesh",
    "write_text_atomic",
]
