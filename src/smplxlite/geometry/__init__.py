"""Camera geometry, the one home of the camera model that every stage projects, undistorts and casts rays with:
the pinhole `Camera`, OpenCV's lens model and its inverse, projection in torch, pixel rays, and stereo
rectification."""

from typing import TYPE_CHECKING

from smplxlite.geometry.camera import Camera, distortion_table, intrinsics, look_at, project_many
from smplxlite.geometry.lens import UNDISTORT_CRITERIA, coefficient_table, distort, undistort_pixels
from smplxlite.geometry.rays import camera_rays, depth_to_points, pixel_grid
from smplxlite.geometry.rectify import Rectification, RectificationError, rectify_pair
from smplxlite.lazy import lazy_attributes

if TYPE_CHECKING:
    from smplxlite.geometry.projection import Projection

__getattr__ = lazy_attributes(__name__, {"Projection": "smplxlite.geometry.projection"})

__all__ = [
    "UNDISTORT_CRITERIA",
    "Camera",
    "Projection",
    "Rectification",
    "RectificationError",
    "camera_rays",
    "coefficient_table",
    "depth_to_points",
    "distort",
    "distortion_table",
    "intrinsics",
    "look_at",
    "pixel_grid",
    "project_many",
    "rectify_pair",
    "undistort_pixels",
]
