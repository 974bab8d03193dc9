"""Joint refinement of a mesh's texture and vertex positions by differentiable rendering against the RGB views.

Renders are unlit (the texture carries the captured shading, which a Lambert world makes view-independent) with
`smplxlite.render`: Embree says which triangle each pixel sees, torch recomputes the barycentrics from the
triangle's vertices, so colours have gradients w.r.t. the texture and the vertices. Visibility is recast every
`visibility_every` steps. The loss, per step over all training views:

    photometric   mean |I_render - I_captured|^2 over pixels that the render hits inside the foreground mask
  + silhouette    w_s * mean min(|sdf(pi(v))|, 3)^2 over rim vertices (on edges between a front- and a back-facing
                  face, seen by the camera, projecting onto the border of the rendered silhouette): sdf the signed
                  pixel distance to the captured mask's border, so the outer contour moves onto it
  + Laplacian     w_l * mean |L s|^2 (s in mm, L the uniform Laplacian): the normal offsets stay smooth
  + smoothness    w_t * mean |Lap(T - T_blend)|^2 (the 4-neighbour texel Laplacian): without it the texture, which
                  has about as many texels as the views have pixels on the surface, fits the training views' noise
                  and loses on held-out views (docs/texture.md)

where each vertex moves along its starting normal by s (metres), clamped to max_move after each Adam step.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
import torch

from smplxlite.adam import Adam
from smplxlite.geometry import Projection, camera_rays
from smplxlite.logs import Progress
from smplxlite.mesh import adjacency, uniform_laplacian, vertex_normals
from smplxlite.render import UNLIT, RayScene, TexturedMesh, shade_pixels
from smplxlite.texture.blend import View

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RefineOptions:
    """iterations: Adam steps (0: none); texture_lr: per step, colour units; vertex_lr: per step, metres;
    silhouette_weight, laplacian_weight: the loss weights above; max_move: metres a vertex may move; visibility_every:
    steps between visibility recasts; margin: pixels around each mask that the renders cover."""

    iterations: int
    texture_lr: float
    vertex_lr: float
    silhouette_weight: float
    laplacian_weight: float
    max_move: float
    visibility_every: int
    texture_smoothness: float = 0.0
    margin: int = 8


@dataclass
class Refinement:
    """vertices: (N, 3) metres; texture: (S, S, 3) float32; iterations run; seconds; photometric: the last step's
    photometric loss (mean squared colour error); first_photometric: the first step's; moves: (N,) metres."""

    vertices: np.ndarray
    texture: np.ndarray
    iterations: int
    seconds: float
    photometric: float
    first_photometric: float
    moves: np.ndarray


class ViewPixels:
    """The pixels of one view near its mask: rays, captured colours, mask, and the mask's signed distance."""

    def __init__(self, view: View, margin: int):
        import cv2

        mask = view.mask.astype(np.uint8)
        near = cv2.dilate(mask, np.ones((2 * margin + 1,) * 2, np.uint8)) > 0
        rows, columns = np.nonzero(near)
        pixels = np.c_[columns, rows].astype(np.float64)
        self.view = view
        self.rows, self.columns = rows, columns
        self.origins, self.directions = camera_rays(view.camera, pixels)
        self.colours = view.image[rows, columns].astype(np.float32)
        self.inside = view.mask[rows, columns].astype(bool)
        outside = cv2.distanceTransform((mask == 0).astype(np.uint8), cv2.DIST_L2, 5)
        inner = cv2.distanceTransform(mask, cv2.DIST_L2, 5)
        self.sdf = np.where(mask > 0, 0.5 - inner, outside - 0.5).astype(np.float32)  # pixels, 0 on the border


def refine(
    vertices: np.ndarray,
    faces: np.ndarray,
    uvs: np.ndarray,
    uv_faces: np.ndarray,
    texture: np.ndarray,
    views: list[View],
    options: RefineOptions,
    optimise_vertices: bool = True,
    device: str = "cpu",
    where: str = "mesh",
) -> Refinement:
    """Refine `texture` (S, S, 3) and, when optimise_vertices, the vertices (N, 3) metres of a mesh (faces (F, 3),
    uvs (T, 2), uv_faces (F, 3)) against `views` (the training views only). Progress goes to the log."""
    start = time.perf_counter()
    torch_device = torch.device(device)
    dtype = torch.float32
    base = torch.as_tensor(vertices, dtype=dtype, device=torch_device)
    faces_t = torch.as_tensor(np.asarray(faces, dtype=np.int64), device=torch_device)
    # a copy: Adam updates the parameter in place, and the caller keeps the texture it passed (the blend)
    colour = torch.nn.Parameter(torch.tensor(np.asarray(texture, dtype=np.float32), device=torch_device))
    initial = colour.detach().clone()
    stencil = torch.tensor([[0.0, 1.0, 0.0], [1.0, -4.0, 1.0], [0.0, 1.0, 0.0]], device=torch_device)
    stencil = stencil.expand(3, 1, 3, 3).contiguous()
    # vertices move along their starting normals only: a move along the surface changes no geometry, it only slides
    # the texture under the views, which the photometric term would exploit to fit noise
    normals = vertex_normals(base, faces_t)
    offset = torch.nn.Parameter(torch.zeros(len(base), 1, dtype=dtype, device=torch_device))
    groups = [{"params": [colour], "lr": options.texture_lr}]
    if optimise_vertices:
        groups.append({"params": [offset], "lr": options.vertex_lr})
    optimiser = Adam(groups)
    laplacian = _sparse(uniform_laplacian(adjacency(faces, len(vertices))), torch_device) if optimise_vertices else None
    pixels = [ViewPixels(view, options.margin) for view in views]
    edges = shared_edges(faces) if optimise_vertices else None  # the topology is fixed: pair the edges once
    projection = Projection([view.camera for view in views], dtype=dtype, device=torch_device)
    sdf = [torch.as_tensor(p.sdf, device=torch_device)[None, None] for p in pixels]
    mesh = TexturedMesh(
        base,
        faces_t,
        torch.as_tensor(uvs, dtype=dtype, device=torch_device),
        torch.as_tensor(uv_faces, device=torch_device),
        colour,
    )
    progress = Progress(f"{where}: refinement steps", options.iterations, log)
    first = last = float("nan")
    batch = rims = None
    for step in range(options.iterations):
        delta = offset * normals
        current = base + delta
        if step % max(options.visibility_every, 1) == 0:
            batch, rims = visible_batch(current.detach().cpu().numpy(), faces, pixels, edges, torch_device)
        optimiser.zero_grad()
        mesh.vertices = current
        triangles, origins, directions, targets = batch
        rendered = shade_pixels(mesh, triangles, origins, directions, UNLIT)
        photometric = ((rendered - targets) ** 2).mean()
        loss = photometric
        if options.texture_smoothness > 0:
            change = (colour - initial).permute(2, 0, 1)[None]
            curvature = torch.nn.functional.conv2d(change, stencil, groups=3)
            loss = loss + options.texture_smoothness * (curvature**2).mean()
        if optimise_vertices:
            loss = loss + options.laplacian_weight * (torch.sparse.mm(laplacian, offset * 1000.0) ** 2).mean()
            if options.silhouette_weight > 0 and any(len(rim) for rim in rims):
                loss = loss + options.silhouette_weight * silhouette_loss(current, rims, projection, sdf, views)
        loss.backward()
        optimiser.step()
        with torch.no_grad():
            colour.clamp_(0.0, 1.0)
            if optimise_vertices:
                offset.clamp_(-options.max_move, options.max_move)
        last = float(photometric.detach())
        first = last if step == 0 else first
        progress.step()
    moves = offset.detach().abs()[:, 0].cpu().numpy()
    return Refinement(
        vertices=(base + offset * normals).detach().cpu().numpy().astype(np.float64),
        texture=colour.detach().cpu().numpy(),
        iterations=options.iterations,
        seconds=time.perf_counter() - start,
        photometric=last,
        first_photometric=first,
        moves=moves,
    )


def visible_batch(vertices, faces, pixels: list[ViewPixels], edges, device):
    """The photometric batch of every view (hit triangles, rays and captured colours of the pixels the mesh covers
    inside the mask) and, when `edges` (`shared_edges`) are given, each view's visible rim vertices, for the mesh
    as it is now."""
    scene = RayScene()
    scene.add(vertices, faces)
    triangles, origins, directions, targets, rims = [], [], [], [], []
    for p in pixels:
        hits = scene.cast(p.origins, p.directions)
        keep = hits.hit & p.inside
        triangles.append(hits.triangle[keep])
        origins.append(p.origins[keep])
        directions.append(p.directions[keep])
        targets.append(p.colours[keep])
        rims.append(
            _silhouette_vertices(scene, vertices, faces, edges, p, hits.hit)
            if edges is not None
            else np.zeros(0, np.int64)
        )
    as_float = lambda arrays: torch.as_tensor(np.concatenate(arrays), dtype=torch.float32, device=device)  # noqa: E731
    batch = (np.concatenate(triangles), as_float(origins), as_float(directions), as_float(targets))
    return batch, rims


def _silhouette_vertices(scene: RayScene, vertices, faces, edges, pixels: ViewPixels, hit: np.ndarray) -> np.ndarray:
    """Ids of the rim vertices (`_rim_vertices`) of a view that project within 1.5 pixels of the border of the
    rendered silhouette (hit: the view's near-mask pixels that the mesh covers): contours inside the silhouette
    (an arm in front of the body) have no mask border to move to."""
    import cv2

    from smplxlite.geometry import project_many

    camera = pixels.view.camera
    ids = _rim_vertices(scene, vertices, faces, edges, camera)
    if len(ids) == 0:
        return ids
    rendered = np.zeros((camera.height, camera.width), np.uint8)
    rendered[pixels.rows[hit], pixels.columns[hit]] = 1
    border = cv2.distanceTransform(1 - rendered, cv2.DIST_L2, 5) + cv2.distanceTransform(rendered, cv2.DIST_L2, 5)
    projected = project_many([camera], vertices[ids])[0][0]
    column = np.clip(np.rint(projected[:, 0]).astype(np.int64), 0, camera.width - 1)
    row = np.clip(np.rint(projected[:, 1]).astype(np.int64), 0, camera.height - 1)
    return ids[border[row, column] <= 1.5]


def shared_edges(faces) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The edges that two faces share, whatever their orientation: (E, 2) vertex ids, and (E,) the two faces."""
    from smplxlite.mesh import half_edges

    key = np.sort(half_edges(faces), axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    key, face_of = key[order], np.tile(np.arange(len(faces)), 3)[order]
    pair = np.flatnonzero((key[1:] == key[:-1]).all(1))
    return key[pair], face_of[pair], face_of[pair + 1]


def _rim_vertices(scene: RayScene, vertices, faces, edges, camera) -> np.ndarray:
    """Ids of the vertices on the contour generator seen from `camera` (on a shared edge, `shared_edges`, between a
    face turned towards it and one turned away) that the camera sees (no surface in front of them)."""
    corners = vertices[faces]
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    front = (normals * (camera.centre - corners.mean(1))).sum(1) > 0
    vertex_pairs, first, second = edges
    ids = np.unique(vertex_pairs[front[first] != front[second]].ravel())
    if len(ids) == 0:
        return ids
    to_vertex = vertices[ids] - camera.centre
    distance = np.linalg.norm(to_vertex, axis=1)
    hits = scene.cast(np.broadcast_to(camera.centre, to_vertex.shape).copy(), to_vertex / distance[:, None])
    return ids[hits.distance >= distance - 1e-3]


def silhouette_loss(vertices: torch.Tensor, rims, projection: Projection, sdf, views: list[View]) -> torch.Tensor:
    """Mean squared signed distance (pixels) of the projected rim vertices to each view's mask border."""
    import torch.nn.functional as functional

    pixels, _ = projection(vertices[None])
    total, count = vertices.new_zeros(()), 0
    for index, rim in enumerate(rims):
        if len(rim) == 0:
            continue
        camera = views[index].camera
        uv = pixels[0, index, torch.as_tensor(rim, device=vertices.device)]
        grid = torch.stack([(uv[:, 0] + 0.5) / camera.width * 2 - 1, (uv[:, 1] + 0.5) / camera.height * 2 - 1], -1)
        distance = functional.grid_sample(sdf[index], grid[None, None], align_corners=False, padding_mode="border")
        # clamped: a vertex more than 3 pixels off the mask's border meets a segmentation error, not a contour
        total = total + (distance.clamp(-3.0, 3.0) ** 2).sum()
        count += len(rim)
    return total / max(count, 1)


def _sparse(matrix, device) -> torch.Tensor:
    coo = matrix.tocoo()
    indices = torch.as_tensor(np.vstack([coo.row, coo.col]), dtype=torch.long)
    return torch.sparse_coo_tensor(
        indices, torch.as_tensor(coo.data, dtype=torch.float32), coo.shape, check_invariants=False
    ).to(device)
