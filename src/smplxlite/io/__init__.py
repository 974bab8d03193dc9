"""File formats and layouts: cameras, images, meshes, the capture folder. Algorithms never read files themselves."""

from smplxlite.io.atomic import atomic_path, write_text_atomic
from smplxlite.io.cameras import Camera, CameraFileError, read_cameras_json, read_easymocap, write_cameras_json, write_easymocap
from smplxlite.io.capture import Board, Capture, CaptureError, CameraSpec, Rig, read_capture, read_rig, validate_capture
from smplxlite.io.images import ImageFileError, check_image_complete, image_size, read_image, write_image
from smplxlite.io.meshes import Mesh, MeshFileError, read_mesh, write_mesh

__all__ = [
    "Board", "Camera", "CameraFileError", "CameraSpec", "Capture", "CaptureError", "ImageFileError", "Mesh",
    "MeshFileError", "Rig", "atomic_path", "check_image_complete", "image_size", "read_cameras_json", "read_capture",
    "read_easymocap", "read_image", "read_mesh", "read_rig", "validate_capture", "write_cameras_json",
    "write_easymocap", "write_image", "write_mesh", "write_text_atomic",
]
