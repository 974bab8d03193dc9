"""The renderer every stage uses: textured meshes seen by a calibrated camera, differentiable where it matters.

Visibility by Embree ray casting (one ray per pixel through the distorted lens); then, in torch, the barycentrics of
each pixel's ray on its hit triangle are recomputed from the triangle's vertices, so the image has gradients w.r.t.
vertex positions (pixels inside a triangle's footprint; silhouettes move only by the visibility, which is not
differentiated) and w.r.t. the texture. An nvdiffrast backend on CUDA can sit behind `render` with the same outputs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from smplxlite.geometry import Camera, camera_rays
from smplxlite.mesh import vertex_normals
from smplxlite.render.raycast import Hits, RayScene
from smplxlite.render.shading import lambert, ray_triangle_barycentrics, sample_texture


@dataclass
class TexturedMesh:
    """A mesh with a UV texture, as torch tensors on one device.

    vertices: (N, 3) metres (may require grad); faces: (F, 3) long; uvs: (T, 2) OpenGL convention; uv_faces: (F, 3)
    long, one uv per face corner; texture: (H, W, C) in [0, 1] (may require grad)."""

    vertices: torch.Tensor
    faces: torch.Tensor
    uvs: torch.Tensor
    uv_faces: torch.Tensor
    texture: torch.Tensor

    @classmethod
    def from_arrays(cls, vertices, faces, uvs, uv_faces, texture, dtype=torch.float32, device="cpu") -> "TexturedMesh":
        as_float = lambda array: torch.as_tensor(np.asarray(array), dtype=dtype, device=device)  # noqa: E731
        as_long = lambda array: torch.as_tensor(np.asarray(array), dtype=torch.long, device=device)  # noqa: E731
        return cls(as_float(vertices), as_long(faces), as_float(uvs), as_long(uv_faces), as_float(texture))


@dataclass
class Lighting:
    """A directional light plus ambient. direction: (3,) world, towards the light (None: a headlight from the camera
    centre, so that every visible surface is lit); ambient: fraction of the albedo seen without direct light."""

    direction: np.ndarray | None = None
    ambient: float = 0.35

    @property
    def unlit(self) -> bool:
        """Whether the image is the albedo itself (ambient 1): how textures that carry the captured shading are
        rendered (texture refinement, the dataset evaluation)."""
        return self.ambient >= 1.0


UNLIT = Lighting(ambient=1.0)


@dataclass
class Render:
    """One view. image: (H, W, C) torch (differentiable); mask: (H, W) bool, any mesh hit; geometry: (H, W) index of
    the mesh seen, -1 for none; triangle: (H, W) face id within that mesh, -1 for none; barycentrics: (H, W, 3);
    depth: (H, W) z in camera coordinates, metres, inf where nothing is hit; normal: (H, W, 3) world face normals."""

    image: torch.Tensor
    mask: np.ndarray
    geometry: np.ndarray
    triangle: np.ndarray
    barycentrics: np.ndarray
    depth: np.ndarray
    normal: np.ndarray


def cast_view(
    meshes: list, camera: Camera, rays: tuple[np.ndarray, np.ndarray] | None = None, scene: RayScene | None = None
) -> tuple[Hits, np.ndarray, np.ndarray]:
    """Embree visibility of every pixel: meshes are (vertices (N, 3), faces (F, 3)) pairs or TexturedMesh; rays:
    the camera's (origins, directions) when already computed by `camera_rays`; scene: a RayScene already holding
    these meshes in this order (built here when None), so that many views of one frame share one BVH. Returns (hits
    over H*W pixels, ray origins, ray directions)."""
    if scene is None:
        scene = RayScene()
        for mesh in meshes:
            vertices, faces = (mesh.vertices, mesh.faces) if isinstance(mesh, TexturedMesh) else mesh
            scene.add(_numpy(vertices), _numpy(faces))
    origins, directions = camera_rays(camera) if rays is None else rays
    return scene.cast(origins, directions), origins, directions


def render(
    meshes: list[TexturedMesh],
    camera: Camera,
    lighting: Lighting | None = None,
    background: torch.Tensor | None = None,
    rays: tuple[np.ndarray, np.ndarray] | None = None,
    scene: RayScene | None = None,
) -> Render:
    """Render textured meshes into `camera` with Lambert shading; background: (H, W, C) image behind them (zeros
    when None); rays: the camera's rays when already computed (`camera_rays`), to save recomputing them per frame;
    scene: a RayScene of the same meshes in the same order, to share one BVH across views (see `cast_view`).
    All meshes' tensors must share dtype and device."""
    lighting = lighting or Lighting()
    hits, origins, directions = cast_view(meshes, camera, rays, scene)
    height, width = camera.height, camera.width
    reference = meshes[0].texture
    channels = reference.shape[2]
    image = (
        reference.new_zeros(height * width, channels)
        if background is None
        else background.reshape(height * width, channels).to(reference)
    )
    for index, mesh in enumerate(meshes):
        pixels = np.flatnonzero(hits.geometry == index)
        if len(pixels) == 0:
            continue
        colour = shade_pixels(mesh, hits.triangle[pixels], origins[pixels], directions[pixels], lighting)
        image = image.index_put((torch.as_tensor(pixels, device=reference.device),), colour)
    axis = camera.R[2]
    depth = np.where(hits.hit, hits.distance * (directions @ axis), np.inf)
    return Render(
        image=image.reshape(height, width, channels),
        mask=hits.hit.reshape(height, width),
        geometry=hits.geometry.reshape(height, width),
        triangle=hits.triangle.reshape(height, width),
        barycentrics=hits.barycentrics.reshape(height, width, 3),
        depth=depth.reshape(height, width),
        normal=hits.normal.reshape(height, width, 3),
    )


def shade_pixels(
    mesh: TexturedMesh, triangles: np.ndarray, origins: np.ndarray, directions: np.ndarray, lighting: Lighting
) -> torch.Tensor:
    """Colours (P, C) of P rays that hit `triangles` (P,) of `mesh`: barycentrics recomputed in torch, texture
    looked up bilinearly, smooth normals turned towards the viewer, Lambert shading (none when `lighting.unlit`)."""
    dtype, device = mesh.vertices.dtype, mesh.vertices.device
    triangles = torch.as_tensor(triangles, device=device)
    origins_t = torch.as_tensor(origins, dtype=dtype, device=device)
    directions_t = torch.as_tensor(directions, dtype=dtype, device=device)
    corners = mesh.faces[triangles]
    v = mesh.vertices
    weights, _ = ray_triangle_barycentrics(
        origins_t, directions_t, v[corners[:, 0]], v[corners[:, 1]], v[corners[:, 2]]
    )
    uv = (mesh.uvs[mesh.uv_faces[triangles]] * weights[..., None]).sum(1)
    albedo = sample_texture(mesh.texture, uv)
    if lighting.unlit:
        return albedo
    normals = (vertex_normals(v, mesh.faces)[corners] * weights[..., None]).sum(1)
    normals = normals / normals.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    facing = torch.where((normals * directions_t).sum(-1, keepdim=True) > 0, -1.0, 1.0).to(dtype)
    normals = normals * facing
    if lighting.direction is None:
        light = -directions_t
    else:
        light = torch.as_tensor(
            np.asarray(lighting.direction) / np.linalg.norm(lighting.direction), dtype=dtype, device=device
        )
    return lambert(albedo, normals, light, lighting.ambient)


def _numpy(array) -> np.ndarray:
    return array.detach().cpu().numpy() if isinstance(array, torch.Tensor) else np.asarray(array)
