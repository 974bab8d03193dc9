"""Rendering for synthetic captures, texture optimisation, evaluation and the avatar's image loss: Embree ray casting
for visibility, torch for differentiable shading, and active-stereo IR views. Cameras and their rays come from
`smplxlite.geometry`."""

from smplxlite.render.ir import IRSensor, Projector, dot_pattern, render_ir
from smplxlite.render.raycast import Hits, RayScene
from smplxlite.render.renderer import UNLIT, Lighting, Render, TexturedMesh, cast_view, render, shade_pixels
from smplxlite.render.shading import lambert, ray_triangle_barycentrics, sample_texture

__all__ = [
    "UNLIT",
    "Hits",
    "IRSensor",
    "Lighting",
    "Projector",
    "RayScene",
    "Render",
    "TexturedMesh",
    "cast_view",
    "dot_pattern",
    "lambert",
    "ray_triangle_barycentrics",
    "render",
    "render_ir",
    "sample_texture",
    "shade_pixels",
]
