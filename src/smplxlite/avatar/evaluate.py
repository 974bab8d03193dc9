"""Evaluation of the avatars (Tab. II and III of the paper, docs/avatar.md) and the driving of every avatar by one
sequence (the appendix's experiment).

Modes, each rendered unlit into every RGB camera and scored like the dataset evaluation (`score_views`: PSNR over
the union of the masks with the render over the background plate, SSIM on their bounding box):

    reconstruction  z = mu of the encoder on the frame's own Lite-D geometry (the paper's "z from E")
    driving         z ~ N(0, 1), seeded by (seed, dataset row): pose, face keypoints and camera only
    naive           no network: the mean training offsets and the mean texture, posed by LBS
    oracle          the frame's own textured Lite-D (stages 10 and 11): the ceiling

The naive avatar's texture and the base of the network's is the subject's full-resolution mean texture of its
dataset (`mean_texture_full`: aligned where the dataset's textures are, the texels no training view saw filled from
their island); the network adds its residual, upsampled from UV size S.
CD is the chamfer distance of the posed avatar to the frame's Lite-D fit (mm); the oracle's is 0 by construction and
left empty. LPIPS needs pretrained backbone weights that no package ships offline: the column is empty ("n/a").
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

from smplxlite.avatar import MODES, AvatarError, AvatarSettings
from smplxlite.avatar.data import (
    check_uv_size,
    folder_with,
    load_dataset,
    segmentation_folder,
)
from smplxlite.avatar.rig import AvatarRig, RigPoses
from smplxlite.avatar.train import load_network
from smplxlite.evaluation import score_rows, side_by_side

if TYPE_CHECKING:
    import pandas

log = logging.getLogger(__name__)


@dataclass
class EvaluationAction:
    """One action of the subject: its split, capture folder, calibration (cameras.json), and the segmentation and
    Lite-D texture chunk folders."""

    action: str
    split: str
    capture: str
    cameras: str
    segmentation: list
    lited_textured: list


def evaluate_avatar(
    dataset_path,
    model_dir,
    lite_model_path,
    actions: list[EvaluationAction],
    holdout_views: tuple[str, ...],
    settings: AvatarSettings,
    out_dir,
) -> tuple["pandas.DataFrame", "pandas.DataFrame"]:
    """Score every frame of the subject's dataset in every mode (MODES) and RGB camera. Writes out_dir/views.tsv
    (table 'avatar_views'), out_dir/geometry.tsv ('avatar_geometry') and out_dir/compare.png (captured,
    reconstruction, driving, naive and oracle of the first test frame, or the first frame when there is none, from the
    first held-out camera), atomically."""
    from smplxlite.body.model import load_body_model
    from smplxlite.geometry import camera_rays
    from smplxlite.io.atomic import atomic_folder
    from smplxlite.io.cameras import read_cameras_json
    from smplxlite.io.capture import read_capture
    from smplxlite.io.images import write_image
    from smplxlite.io.meshes import Mesh, read_mesh
    from smplxlite.io.tables import write_summary
    from smplxlite.logs import Progress
    from smplxlite.metrics import chamfer
    from smplxlite.texture import load_views

    device = settings.torch_device()
    dataset = load_dataset(dataset_path)
    model = load_body_model(lite_model_path)
    rig = AvatarRig.from_settings(model, dataset, settings, device, poses=RigPoses.of_avatar(model_dir))
    check_uv_size(dataset, dataset_path, settings.uv_size)
    network = load_network(Path(model_dir) / "model.pt", settings, model.num_vertices, device)
    mean_full = torch.as_tensor(dataset.mean_texture_full, device=device)
    calibrations = {action.cameras: read_cameras_json(action.cameras) for action in actions}
    by_action = {action.action: action for action in actions}
    faces = np.asarray(model.f)
    view_rows, geometry_rows, picture = [], [], {}
    test_rows = dataset.rows("test")
    picture_row = None  # the first test frame with views (the first frame when there is no test frame)
    progress = Progress("avatar evaluation frames", len(dataset.frames), log)
    rays, captures = {}, {}
    for row in range(len(dataset.frames)):
        action_name, frame = str(dataset.actions[row]), int(dataset.frames[row])
        action = by_action.get(action_name)
        if action is None:
            raise AvatarError(f"{dataset_path}: frame {frame} of action {action_name}, which the run does not list")
        if action_name not in captures:
            captures[action_name] = read_capture(action.capture)
        capture = captures[action_name]
        names = capture.rig.cameras_with_role("rgb")
        lens = {name: capture.rig.cameras[name].lens for name in names}
        segmentation = segmentation_folder(action.segmentation, frame)
        oracle_dir = folder_with(action.lited_textured, f"{frame:06d}.obj")
        if segmentation is None or oracle_dir is None:
            raise AvatarError(f"{action_name} frame {frame}: no segmentation or Lite-D texture among the inputs")
        views = load_views(capture, segmentation, calibrations[action.cameras], names, frame, action.cameras)
        if not views:
            log.warning("%s frame %d: every view's mask is empty; the frame is left out", action_name, frame)
            progress.step()
            continue
        if picture_row is None and (dataset.split[row] == "test" or not len(test_rows)):
            picture_row = row
        for view in views:
            if (action.cameras, view.name) not in rays:
                rays[(action.cameras, view.name)] = camera_rays(view.camera)
        oracle = read_mesh(Path(oracle_dir) / f"{frame:06d}.obj")
        centres = torch.as_tensor(np.array([view.camera.centre for view in views]), dtype=torch.float32, device=device)
        meshes = _mode_meshes(rig, network, row, centres, mean_full, oracle, settings.seed)
        meta = {"action": action_name, "actions": str(dataset.split[row]), "frame": frame}
        for mode, (vertices, textures) in meshes.items():
            scores = [
                _score(vertices, faces, model, textures[k], view, rays[(action.cameras, view.name)])
                for k, view in enumerate(views)
            ]
            for entry in score_rows(frame, mode, scores, lens, holdout_views):
                entry["mode"] = entry.pop("model")
                view_rows.append(meta | entry | {"lpips": float("nan")})
            distance = (
                float("nan")
                if mode == "oracle"
                else chamfer(Mesh(vertices, faces), oracle, samples=20000)["chamfer_mm"]
            )
            geometry_rows.append(meta | {"mode": mode, "chamfer_mm": distance})
            if row == picture_row:
                chosen = next((k for k, view in enumerate(views) if view.name in holdout_views), 0)
                picture["captured"] = np.where(views[chosen].mask[..., None], views[chosen].image, 0.0)
                picture[mode] = scores[chosen].image
        progress.step()
    with atomic_folder(out_dir) as staging:
        views_table = write_summary(staging, "avatar_views", view_rows)
        geometry_table = write_summary(staging, "avatar_geometry", geometry_rows)
        if picture:
            write_image(staging / "compare.png", side_by_side([picture[name] for name in ("captured", *MODES)]))
    return views_table, geometry_table


def _mode_meshes(rig: AvatarRig, network, row: int, centres, mean_full, oracle, seed: int) -> dict:
    """{mode: (posed vertices (N, 3), [texture (H, W, 3) per camera])} of one frame."""
    count = len(centres)
    with torch.no_grad():
        naive = rig.posed(rig.template([row]), [row])[0]
        result = {"reconstruction": None, "driving": None, "naive": (naive.cpu().numpy(), [mean_full] * count)}
        generator = torch.Generator(device=centres.device).manual_seed(seed * 1_000_003 + 7 * int(rig.rows[row]))
        latent = torch.randn((1, network.code_size), generator=generator, device=centres.device)
        for mode, z in (("reconstruction", None), ("driving", latent)):
            prediction = rig.predict(network, [row], centres[:1], z=z)
            relit = _relit_mean(rig, mean_full, prediction.relight)
            textures = [
                _full_texture(rig, relit, rig.residual_for(network, prediction, [row], centres[k : k + 1]))
                for k in range(count)
            ]
            result[mode] = (prediction.posed[0].cpu().numpy(), textures)
    result["oracle"] = (oracle.vertices, [torch.as_tensor(oracle.texture, dtype=torch.float32)] * count)
    return result


def _relit_mean(rig: AvatarRig, mean_full: torch.Tensor, relight: torch.Tensor) -> torch.Tensor:
    """mean_full (H, W, 3) times a frame's re-lighting factor (1, 1, S, S) upsampled from the islands
    (`UVLayout.upsample`): the same for every camera of the frame."""
    return mean_full * rig.layout.upsample(relight, mean_full.shape[0])[0].permute(1, 2, 0)


def _full_texture(rig: AvatarRig, base: torch.Tensor, residual: torch.Tensor) -> torch.Tensor:
    """base (H, W, 3), the re-lit mean texture (`_relit_mean`), plus a residual (1, 3, S, S) upsampled from the
    islands (`UVLayout.upsample`), clamped to [0, 1]."""
    upsampled = rig.layout.upsample(residual, base.shape[0])[0]
    return (base + upsampled.permute(1, 2, 0)).clamp(0.0, 1.0)


def _score(vertices, faces, model, texture, view, rays):
    from smplxlite.evaluation import score_views
    from smplxlite.render import TexturedMesh

    mesh = TexturedMesh.from_arrays(vertices, faces, model.vt, model.ft, texture.detach().cpu().numpy())
    return score_views([mesh], [view], keep_images=True, rays={view.name: rays})[0]


def drive_avatars(
    driver_dataset_path,
    driver_action: str,
    avatars: dict,
    lite_model_path,
    camera,
    settings: AvatarSettings,
    out_dir,
    driver_model_dir=None,
) -> int:
    """Drive every avatar ({subject: (dataset path, model folder)}) with the poses and face
    keypoints of `driver_action` in the driver dataset, each on its own body, z = 0 (the prior's mean), rendered unlit
    from `camera` (`smplxlite.geometry.Camera`). The rigs take the poses that each avatar's training fitted, and the
    driver's from the avatar folder `driver_model_dir` of the driver's subject (`RigPoses`). Writes
    out_dir/contact_sheet.png (a row per subject, up to six frames across), out_dir/drive.gif (every driven frame,
    subjects side by side) and out_dir/frames.txt. Returns the frame count."""
    from PIL import Image

    from smplxlite.body.model import load_body_model
    from smplxlite.io.atomic import atomic_folder, atomic_path
    from smplxlite.io.images import write_image
    from smplxlite.render import UNLIT, TexturedMesh, render

    device = settings.torch_device()
    driver = load_dataset(driver_dataset_path)
    rows = np.flatnonzero(driver.actions == driver_action)
    if len(rows) == 0:
        raise AvatarError(f"{driver_dataset_path}: no frame of action '{driver_action}' to drive the avatars with")
    if settings.drive_frames > 0:
        rows = rows[np.linspace(0, len(rows) - 1, min(settings.drive_frames, len(rows))).round().astype(int)]
    model = load_body_model(lite_model_path)
    centre = torch.as_tensor(np.asarray(camera.centre)[None], dtype=torch.float32, device=device)
    renders = {}
    driver_poses = RigPoses.of_avatar(driver_model_dir) if driver_model_dir is not None else None
    for subject, (dataset_path, model_dir) in sorted(avatars.items()):
        dataset = load_dataset(dataset_path)
        check_uv_size(dataset, dataset_path, settings.uv_size)
        poses = RigPoses.of_avatar(model_dir)
        rig = AvatarRig.from_settings(
            model, dataset, settings, device, driver=driver, rows=rows, poses=poses, driver_poses=driver_poses
        )
        network = load_network(Path(model_dir) / "model.pt", settings, model.num_vertices, device)
        mean_full = torch.as_tensor(dataset.mean_texture_full, device=device)
        images = []
        with torch.no_grad():
            for k in range(rig.count):
                prediction = rig.predict(network, [k], centre, z=torch.zeros(1, network.code_size, device=device))
                texture = _full_texture(rig, _relit_mean(rig, mean_full, prediction.relight), prediction.residual)
                mesh = TexturedMesh(prediction.posed[0], rig.faces, rig.uvs, rig.uv_faces, texture)
                images.append(render([mesh], camera, UNLIT).image.cpu().numpy())
        renders[subject] = images
        log.info("drove %s with %d frames of %s", subject, rig.count, driver_action)
    subjects = sorted(renders)
    frames = [side_by_side([renders[s][k] for s in subjects], margin=4) for k in range(len(rows))]
    columns = np.linspace(0, len(rows) - 1, min(6, len(rows))).round().astype(int)
    sheet_rows = [side_by_side([renders[s][k] for k in columns], margin=4) for s in subjects]
    width = max(r.shape[1] for r in sheet_rows)
    sheet = np.concatenate([np.pad(r, ((0, 0), (0, width - r.shape[1]), (0, 0))) for r in sheet_rows], axis=0)
    with atomic_folder(out_dir) as staging:
        write_image(staging / "contact_sheet.png", sheet)
        height = max(f.shape[0] for f in frames)
        width = max(f.shape[1] for f in frames)
        pictures = [
            Image.fromarray(
                np.rint(np.pad(f, ((0, height - f.shape[0]), (0, width - f.shape[1]), (0, 0))) * 255)
                .clip(0, 255)
                .astype(np.uint8)
            )
            for f in frames
        ]
        with atomic_path(staging / "drive.gif") as temporary:
            pictures[0].save(temporary, save_all=True, append_images=pictures[1:], duration=120, loop=0)
        (staging / "frames.txt").write_text(
            "".join(f"{driver_action} {int(driver.frames[r])}\n" for r in rows), encoding="utf-8"
        )
    return len(rows)
