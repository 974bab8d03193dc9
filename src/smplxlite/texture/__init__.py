"""Textures (stages 5 and 11, docs/texture.md): a scan's own UV atlas or the Lite model's fixed UV layout, a first
texture by visibility-aware blending of the RGB views, then refinement of the texture (and of a scan's vertices) by
differentiable rendering against the training views. Held-out views (`texture.holdout_views`) are never used to
make a texture, only to score it. The refinement (torch) is imported on first use, so that the mean texture's job
does not import torch."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from smplxlite.errors import SmplxliteError
from smplxlite.geometry import Camera
from smplxlite.io.meshes import Mesh
from smplxlite.lazy import lazy_attributes
from smplxlite.mesh import pad_islands, rasterize_uv
from smplxlite.settings import schema_settings
from smplxlite.texture.atlas import Atlas, AtlasError, build_atlas
from smplxlite.texture.blend import Blend, View, blend_views

if TYPE_CHECKING:
    import pandas

    from smplxlite.texture.refine import Refinement, RefineOptions

# the refinement function itself is `smplxlite.texture.refine.refine`: the package's name `refine` is its module
__getattr__ = lazy_attributes(__name__, dict.fromkeys(("Refinement", "RefineOptions"), "smplxlite.texture.refine"))

__all__ = [
    "Atlas",
    "AtlasError",
    "Blend",
    "RefineOptions",
    "Refinement",
    "TextureError",
    "TextureSettings",
    "TexturedFrame",
    "View",
    "blend_views",
    "build_atlas",
    "lited_texture_chunk",
    "load_views",
    "mean_texture",
    "scan_texture_chunk",
    "split_views",
    "texture_mesh",
]

log = logging.getLogger(__name__)


class TextureError(SmplxliteError):
    """A texture cannot be made: a camera without calibration, a held-out camera the rig lacks; the message names
    it and the frame."""


@schema_settings("texture")
class TextureSettings:
    """holdout_views: RGB cameras never used to make a texture (scored only); scan_size, lite_size: texels per side
    of scan and Lite-D textures; padding: texels of seam padding around each island (and between xatlas charts);
    atlas: 'xatlas' or 'per_triangle'; atlas_iterations, atlas_chart_fraction: xatlas's chart growing iterations
    and the largest chart's share of the area; angle_power, min_cosine, depth_tolerance (metres), mask_erosion
    (pixels): the blending (`blend_views`); scan_iterations, lite_iterations: refinement steps; texture_lr,
    texture_smoothness, vertex_lr (metres per step), silhouette_weight, laplacian_weight, max_move (metres),
    visibility_every: the refinement (`refine`); device: 'auto', 'cpu' or 'cuda'."""

    holdout_views: tuple[str, ...]
    scan_size: int
    lite_size: int
    padding: int
    atlas: str
    atlas_iterations: int
    atlas_chart_fraction: float
    angle_power: float
    min_cosine: float
    depth_tolerance: float
    mask_erosion: int
    scan_iterations: int
    lite_iterations: int
    texture_lr: float
    texture_smoothness: float
    vertex_lr: float
    silhouette_weight: float
    laplacian_weight: float
    max_move: float
    visibility_every: int
    device: str

    def refine_options(self, iterations: int) -> RefineOptions:
        from smplxlite.texture.refine import RefineOptions

        return RefineOptions(
            iterations=iterations,
            texture_lr=self.texture_lr,
            texture_smoothness=self.texture_smoothness,
            vertex_lr=self.vertex_lr,
            silhouette_weight=self.silhouette_weight,
            laplacian_weight=self.laplacian_weight,
            max_move=self.max_move,
            visibility_every=self.visibility_every,
        )

    def torch_device(self) -> str:
        import torch

        if self.device == "auto":
            return "cuda" if torch.cuda.is_available() else "cpu"
        return self.device


@dataclass
class TexturedFrame:
    """A textured mesh (vertices refined when asked for) with what its making measured. mesh: with uvs, uv_faces
    and texture; seen: (S, S) bool texels that a training view saw; blend: the blended texture before refinement,
    on the vertices before it (start_vertices (N, 3))."""

    mesh: Mesh
    seen: np.ndarray
    blend: np.ndarray
    start_vertices: np.ndarray
    refinement: Refinement
    blend_seconds: float


def split_views(rgb_cameras: list[str], holdout: tuple[str, ...], where: str) -> tuple[list[str], list[str]]:
    """(training, held-out) RGB camera names: `holdout` must name cameras of the rig (an unknown name is an error
    naming it) and leave at least one training view."""
    unknown = [name for name in holdout if name not in rgb_cameras]
    if unknown:
        raise TextureError(
            f"{where}: texture.holdout_views names camera(s) {', '.join(unknown)} that the rig's RGB cameras "
            f"({', '.join(rgb_cameras)}) do not include"
        )
    training = [name for name in rgb_cameras if name not in holdout]
    if not training:
        raise TextureError(f"{where}: texture.holdout_views holds out every RGB camera; no view is left to texture")
    return training, [name for name in rgb_cameras if name in holdout]


def load_views(
    capture, segmentation_dir, cameras: dict[str, Camera], names: list[str], frame: int, where: str = "calibration"
) -> list[View]:
    """The RGB views `names` of `frame`: captured image, the segmentation stage's mask, background plate, calibrated
    camera. A camera that the calibration lacks is an error naming it; a view whose mask is empty is left out with
    a warning. where: the calibration file, named in errors."""
    from smplxlite.io.cameras import select_cameras
    from smplxlite.io.images import read_image

    chosen = select_cameras(cameras, names, f"{where} (frame {frame})")
    views = []
    for name, camera in zip(names, chosen):
        image = read_image(capture.view_path("rgb", name, frame))[:, :, :3]
        mask = read_image(Path(segmentation_dir) / "rgb" / name / f"{frame:06d}.png")[:, :, 0] > 0.5
        background = _background_plate(capture.background_path("rgb", name))
        if (
            image.shape[:2] != (camera.height, camera.width)
            or not mask.shape == background.shape[:2] == image.shape[:2]
        ):
            raise TextureError(
                f"frame {frame}: camera {name}: image {image.shape[1]}x{image.shape[0]}, mask "
                f"{mask.shape[1]}x{mask.shape[0]} and background plate {background.shape[1]}x{background.shape[0]} "
                f"must match the calibration's {camera.width}x{camera.height}"
            )
        if not mask.any():
            log.warning("frame %d: camera %s: empty foreground mask; the view is left out", frame, name)
            continue
        views.append(View(name, camera, image, mask, background))
    return views


@lru_cache(maxsize=64)
def _background_plate(path: Path) -> np.ndarray:
    """A camera's background plate (H, W, 3), read once per process: every frame of a chunk or an action uses it.
    Callers composite over it and never write into it."""
    from smplxlite.io.images import read_image

    plate = read_image(path)[:, :, :3]
    plate.setflags(write=False)
    return plate


def texture_mesh(
    mesh: Mesh,
    views: list[View],
    size: int,
    settings: TextureSettings,
    iterations: int,
    optimise_vertices: bool,
    where: str = "mesh",
) -> TexturedFrame:
    """Blend `views` into the mesh's UV layout (mesh.uvs, mesh.uv_faces) at size x size texels, refine, pad the
    islands. Returns the textured mesh (refined vertices when optimise_vertices) with its measures."""
    from smplxlite.texture.refine import refine  # torch, which the mean texture does not need

    start = time.perf_counter()
    raster = rasterize_uv(mesh.uvs, mesh.uv_faces, size)
    blend = blend_views(
        mesh.vertices,
        mesh.faces,
        raster,
        views,
        settings.angle_power,
        settings.min_cosine,
        settings.depth_tolerance,
        settings.mask_erosion,
    )
    blended = pad_islands(blend.texture, raster.covered, settings.padding)
    blend_seconds = time.perf_counter() - start
    refinement = refine(
        mesh.vertices,
        mesh.faces,
        mesh.uvs,
        mesh.uv_faces,
        blended,
        views,
        settings.refine_options(iterations),
        optimise_vertices=optimise_vertices,
        device=settings.torch_device(),
        where=where,
    )
    texture = pad_islands(refinement.texture, raster.covered, settings.padding)
    textured = Mesh(refinement.vertices, mesh.faces, uvs=mesh.uvs, uv_faces=mesh.uv_faces, texture=texture)
    return TexturedFrame(textured, blend.seen, blended, mesh.vertices, refinement, blend_seconds)


def _score_row(frame: TexturedFrame, training: list[View], holdout: list[View]) -> dict:
    """PSNR/SSIM of the refined mesh and texture on training and held-out views, and of the blended texture on the
    unrefined mesh on training views."""
    from smplxlite.evaluation import mean_score, score_views
    from smplxlite.render import TexturedMesh

    mesh = frame.mesh
    refined = TexturedMesh.from_arrays(mesh.vertices, mesh.faces, mesh.uvs, mesh.uv_faces, mesh.texture)
    blended = TexturedMesh.from_arrays(frame.start_vertices, mesh.faces, mesh.uvs, mesh.uv_faces, frame.blend)
    from smplxlite.geometry import camera_rays

    rays = {view.name: camera_rays(view.camera) for view in training + holdout}
    train, held = score_views([refined], training, rays=rays), score_views([refined], holdout, rays=rays)
    train_blend = score_views([blended], training, rays=rays)
    moves = frame.refinement.moves * 1000.0
    return {
        "iterations": frame.refinement.iterations,
        "blend_s": frame.blend_seconds,
        "refine_s": frame.refinement.seconds,
        "photometric_start": frame.refinement.first_photometric,
        "photometric": frame.refinement.photometric,
        "train_psnr_blend": mean_score(train_blend, "psnr"),
        "train_psnr": mean_score(train, "psnr"),
        "train_ssim": mean_score(train, "ssim"),
        "holdout_psnr": mean_score(held, "psnr"),
        "holdout_ssim": mean_score(held, "ssim"),
        "mean_move_mm": float(moves.mean()) if len(moves) else 0.0,
        "max_move_mm": float(moves.max()) if len(moves) else 0.0,
    }


def scan_texture_chunk(
    capture_root, calibration_path, segmentation_dir, scan_dir, frames: list[int], settings: TextureSettings, out_dir
) -> "pandas.DataFrame":
    """Stage 5: textured scans of `frames`. Reads the scans (stage 4), the RGB views and masks (stage 2) and the
    calibration (stage 1); writes out_dir/<frame:06d>.obj + .mtl + .png (the refined scan with its atlas and
    texture, world metres) and out_dir/summary.tsv (table 'scan_texture'), all at once when the chunk is done.
    A frame without a scan is reported and gets no texture."""
    from smplxlite.io.scans import has_scan, read_scan, scan_path

    def scan_of(frame: int) -> Mesh | None:
        if not has_scan(scan_dir, frame):
            log.warning("frame %d: no scan (%s); no texture", frame, scan_path(scan_dir, frame))
            return None
        return read_scan(scan_dir, frame)

    def texture_scan(scan: Mesh, training: list[View], frame: int, staging: Path) -> tuple[TexturedFrame, dict]:
        atlas = build_atlas(
            scan.vertices,
            scan.faces,
            settings.scan_size,
            settings.padding,
            settings.atlas,
            settings.atlas_iterations,
            settings.atlas_chart_fraction,
            where=f"frame {frame}",
        )
        mesh = Mesh(scan.vertices, scan.faces, uvs=atlas.uvs, uv_faces=atlas.uv_faces)
        textured = texture_mesh(
            mesh, training, settings.scan_size, settings, settings.scan_iterations, True, f"frame {frame}"
        )
        return textured, {"atlas": atlas.method, "atlas_s": atlas.seconds}

    return _texture_chunk(
        capture_root,
        calibration_path,
        segmentation_dir,
        frames,
        settings,
        out_dir,
        "scan_texture",
        scan_of,
        texture_scan,
    )


def lited_texture_chunk(
    capture_root, calibration_path, segmentation_dir, lited_dir, frames: list[int], settings: TextureSettings, out_dir
) -> "pandas.DataFrame":
    """Stage 11: Lite-D textures of `frames` in the Lite model's UV layout, geometry fixed to the Lite-D fits
    (stage 10). Writes out_dir/<frame:06d>.obj + .mtl + .png, out_dir/<frame:06d>_seen.png (texels a training view
    saw: the frame's share of the valid-UV mask) and out_dir/summary.tsv (table 'lited_texture'). A frame without
    a Lite-D fit is reported and gets no texture."""
    from smplxlite.io.images import write_image
    from smplxlite.io.lited import lited_paths, read_lited

    def lited_of(frame: int) -> Mesh | None:
        mesh_path, _ = lited_paths(lited_dir, frame)
        if not mesh_path.is_file():
            log.warning("frame %d: no Lite-D fit (%s); no texture", frame, mesh_path)
            return None
        return read_lited(lited_dir, frame)[0]

    def texture_lited(lited: Mesh, training: list[View], frame: int, staging: Path) -> tuple[TexturedFrame, dict]:
        textured = texture_mesh(
            lited, training, settings.lite_size, settings, settings.lite_iterations, False, f"frame {frame}"
        )
        write_image(staging / f"{frame:06d}_seen.png", textured.seen.astype(np.float32))
        return textured, {}

    return _texture_chunk(
        capture_root,
        calibration_path,
        segmentation_dir,
        frames,
        settings,
        out_dir,
        "lited_texture",
        lited_of,
        texture_lited,
    )


def _texture_chunk(
    capture_root, calibration_path, segmentation_dir, frames, settings, out_dir, table, mesh_of, make_texture
) -> "pandas.DataFrame":
    """The frame loop both texture stages share: per frame the mesh (`mesh_of(frame)`, None when the frame has
    none), its training and held-out views, `make_texture(mesh, training views, frame, staging folder)` (the
    textured frame and the stage's own columns), the textured OBJ and the scores; the chunk's folder is written
    whole at the end."""
    from smplxlite.io.atomic import atomic_folder
    from smplxlite.io.cameras import read_cameras_json
    from smplxlite.io.capture import read_capture
    from smplxlite.io.meshes import write_mesh
    from smplxlite.io.tables import write_summary

    capture = read_capture(capture_root)
    cameras = read_cameras_json(calibration_path)
    training_names, holdout_names = split_views(
        capture.rig.cameras_with_role("rgb"), settings.holdout_views, str(capture_root)
    )
    rows = []
    with atomic_folder(out_dir) as staging:
        for frame in frames:
            start = time.perf_counter()
            mesh = mesh_of(frame)
            if mesh is None:
                rows.append({"frame": frame, "textured": False})
                continue
            training = load_views(capture, segmentation_dir, cameras, training_names, frame, str(calibration_path))
            holdout = load_views(capture, segmentation_dir, cameras, holdout_names, frame, str(calibration_path))
            if not training:
                log.warning("frame %d: every training view has an empty mask; no texture", frame)
                rows.append({"frame": frame, "textured": False})
                continue
            textured, own = make_texture(mesh, training, frame, Path(staging))
            write_mesh(Path(staging) / f"{frame:06d}.obj", textured.mesh)
            row = {"frame": frame, "textured": True} | own | _score_row(textured, training, holdout)
            row["seconds"] = time.perf_counter() - start
            atlas = f"{own['atlas']} atlas {own['atlas_s']:.1f} s, " if "atlas" in own else ""
            log.info(
                "frame %d: %sblend %.1f s, refine %.1f s; PSNR train %.2f (blend %.2f), held out %.2f dB; "
                "vertices moved %.2f mm on average, %.2f mm at most",
                frame,
                atlas,
                row["blend_s"],
                row["refine_s"],
                row["train_psnr"],
                row["train_psnr_blend"],
                row["holdout_psnr"],
                row["mean_move_mm"],
                row["max_move_mm"],
            )
            rows.append(row)
        return write_summary(staging, table, rows)


def mean_texture(lited_texture_dirs: list, out_dir) -> tuple[np.ndarray, np.ndarray]:
    """A subject's mean texture over the Lite-D textures of its training actions (each texel averaged over the
    frames whose training views saw it) and the valid-UV mask M_T (texels seen in at least one frame). Writes
    out_dir/mean_texture.png and out_dir/uv_mask.png; returns (texture (S, S, 3), mask (S, S) bool)."""
    from smplxlite.io.images import read_image, write_image

    total = count = None
    frames = 0
    for folder in map(Path, lited_texture_dirs):
        for seen_path in sorted(folder.glob("*_seen.png")):
            texture = read_image(seen_path.with_name(seen_path.name.replace("_seen", "")))[:, :, :3]
            seen = read_image(seen_path)[:, :, 0] > 0.5
            if total is None:
                total, count = np.zeros(texture.shape, np.float64), np.zeros(seen.shape, np.float64)
            if texture.shape != total.shape:
                raise TextureError(f"{seen_path}: texture {texture.shape} differs from the others' {total.shape}")
            total += texture * seen[..., None]
            count += seen
            frames += 1
    if total is None:
        raise TextureError(f"no Lite-D textures in {', '.join(map(str, lited_texture_dirs))}: no mean texture")
    mask = count > 0
    mean = np.where(mask[..., None], total / np.maximum(count, 1)[..., None], 0.0).astype(np.float32)
    out_dir = Path(out_dir)
    write_image(out_dir / "mean_texture.png", mean)
    write_image(out_dir / "uv_mask.png", mask.astype(np.float32))
    log.info("mean texture of %d frames: %.1f %% of the texels valid", frames, 100 * mask.mean())
    return mean, mask
