"""Rendering for synthetic captures, texture optimisation, evaluation and the avatar's image loss: Embree ray casting
for visibility, torch for differentiable shading, and active-stereo IR views."""

from smplxlite.render.ir import IRSensor, Projector, dot_pattern, render_ir
from smplxlite.render.rays import Hits, RayScene, camera_rays, intrinsics, look_at, pixel_grid, undistort_pixels
from smplxlite.render.renderer import Lighting, Render, TexturedMesh, cast_view, render, shade_pixels
from smplxlite.render.shading import lambert, ray_triangle_barycentrics, sample_texture, vertex_normals

__all__ = [
    "Hits", "IRSensor", "Lighting", "Projector", "RayScene", "Render", "TexturedMesh", "camera_rays", "cast_view",
    "dot_pattern", "intrinsics", "lambert", "look_at", "pixel_grid", "ray_triangle_barycentrics", "render", "render_ir", "sample_texture",
    "shade_pixels", "undistort_pixels", "vertex_normals",
]
