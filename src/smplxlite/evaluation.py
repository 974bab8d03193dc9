"""Dataset evaluation (stage 12, docs/texture.md): textured meshes rendered into the RGB cameras and scored against
the captured images (PSNR and SSIM of `smplxlite.metrics`, standard and telephoto cameras apart, training and
held-out views apart), and the chamfer distance of each Lite-D fit to its scan. The texture stages score their
own outputs with the same `score_views`."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from smplxlite.errors import SmplxliteError
from smplxlite.metrics import masked_psnr, masked_ssim

if TYPE_CHECKING:
    import pandas

    from smplxlite.render import Lighting, TexturedMesh

log = logging.getLogger(__name__)


@dataclass
class ViewScore:
    """One view's scores: camera name, PSNR (dB) over the union of the masks, SSIM on their bounding box; image:
    the render (H, W, 3) with the background zeroed and mask: its (H, W) foreground, kept when asked for."""

    camera: str
    psnr: float
    ssim: float
    image: np.ndarray | None = None
    mask: np.ndarray | None = None


def score_views(
    meshes: list[TexturedMesh],
    views,
    lighting: Lighting | None = None,
    keep_images: bool = False,
    rays: dict | None = None,
) -> list[ViewScore]:
    """Render `meshes` into each view (`smplxlite.texture.View`: camera, captured image, captured mask, background
    plate) and score the render against the captured image: PSNR over the union of the rendered and the captured
    masks with the render composited over the background plate, SSIM on the union's bounding box with the
    background zeroed in both (docs/texture.md). Textures that carry the captured shading render unlit (None, the
    default: `smplxlite.render.UNLIT`); the oracle renders the true albedo under the true light. rays: {camera
    name: (origins, directions)} of `smplxlite.geometry.camera_rays`, to compute a camera's rays once for many
    frames."""
    from smplxlite.render import UNLIT, RayScene, render

    lighting = UNLIT if lighting is None else lighting

    scene = RayScene()  # one BVH for every view
    for mesh in meshes:
        scene.add(mesh.vertices.detach().cpu().numpy(), mesh.faces.cpu().numpy())
    scores = []
    for view in views:
        result = render(meshes, view.camera, lighting, rays=(rays or {}).get(view.name), scene=scene)
        image = result.image.detach().cpu().numpy()
        mask = result.mask
        composite = np.where(mask[..., None], image, view.background)
        scores.append(
            ViewScore(
                view.name,
                masked_psnr(composite, view.image, mask | view.mask),
                masked_ssim(image, view.image, mask, view.mask),
                np.where(mask[..., None], image, 0.0).astype(np.float32) if keep_images else None,
                mask if keep_images else None,
            )
        )
    return scores


def side_by_side(images: list[np.ndarray], margin: int = 8) -> np.ndarray:
    """Images (H, W, 3) of one size cropped to the bounding box of their non-black pixels, side by side."""
    stack = np.stack(images)
    rows, columns = np.nonzero(stack.max(axis=(0, 3)) > 0)
    if len(rows) == 0:
        return np.concatenate(images, axis=1)
    top, bottom = max(rows.min() - margin, 0), rows.max() + margin + 1
    left, right = max(columns.min() - margin, 0), columns.max() + margin + 1
    return np.concatenate([image[top:bottom, left:right] for image in images], axis=1)


def score_rows(frame: int, model: str, scores: list[ViewScore], lens: dict, holdout_views) -> list[dict]:
    """Rows of the 'evaluation_views' table for one frame and model: lens by camera name (rig.yaml's), split by
    `holdout_views`."""
    return [
        {
            "frame": frame,
            "model": model,
            "camera": score.camera,
            "lens": lens[score.camera],
            "split": "holdout" if score.camera in holdout_views else "train",
            "psnr": score.psnr,
            "ssim": score.ssim,
        }
        for score in scores
    ]


def mean_score(scores: list[ViewScore], field: str) -> float:
    """Mean PSNR or SSIM over views (nan when there are none); PSNR averages the views' dB, as the paper's tables."""
    values = [getattr(score, field) for score in scores if np.isfinite(getattr(score, field))]
    return float(np.mean(values)) if values else float("nan")


MODELS = ("scan", "lited")


def evaluate_action(
    capture_root,
    calibration_path,
    segmentation_dirs: list,
    scan_textured_dirs: list,
    lited_textured_dirs: list,
    frames: list[int],
    holdout_views: tuple[str, ...],
    out_dir,
    chamfer_samples: int = 20000,
) -> tuple["pandas.DataFrame", "pandas.DataFrame"]:
    """Stage 12 for one (subject, action): every textured scan and textured Lite-D of `frames` (stages 5 and 11,
    their chunk folders in frame order) rendered into every RGB camera and scored against the captured image and the
    segmentation stage's mask (folders per chunk); the chamfer distance of each Lite-D mesh to its textured scan.
    Writes out_dir/views.tsv (table 'evaluation_views': frame, model, camera, lens, split, PSNR, SSIM),
    out_dir/geometry.tsv (table 'evaluation_geometry') and out_dir/compare.png (the first evaluated frame in the
    first held-out camera: captured, textured scan, textured Lite-D, and the Lite-D render laid over the captured
    view), atomically as one folder. A frame missing either textured mesh is reported and left out."""
    from pathlib import Path

    from smplxlite.geometry import camera_rays
    from smplxlite.io.atomic import atomic_folder
    from smplxlite.io.cameras import read_cameras_json
    from smplxlite.io.capture import read_capture
    from smplxlite.io.images import write_image
    from smplxlite.io.meshes import read_mesh
    from smplxlite.io.tables import write_summary
    from smplxlite.logs import Progress
    from smplxlite.metrics import chamfer
    from smplxlite.render import TexturedMesh
    from smplxlite.texture import load_views, split_views

    capture = read_capture(capture_root)
    cameras = read_cameras_json(calibration_path)
    names = capture.rig.cameras_with_role("rgb")
    split_views(names, holdout_views, str(capture_root))  # a held-out camera the rig lacks is an error
    lens = {name: capture.rig.cameras[name].lens for name in names}
    rays = {name: camera_rays(cameras[name]) for name in names if name in cameras}
    view_rows, geometry_rows = [], []
    picture = None
    progress = Progress(f"evaluation of {capture_root}", len(frames), log)
    for frame in frames:
        found = {}
        for model, folders in (("scan", scan_textured_dirs), ("lited", lited_textured_dirs)):
            path = next(
                (Path(f) / f"{frame:06d}.obj" for f in folders if (Path(f) / f"{frame:06d}.obj").is_file()), None
            )
            if path is not None:
                found[model] = read_mesh(path)
        if len(found) < len(MODELS):
            log.warning(
                "frame %d: no textured %s; the frame is left out", frame, " or ".join(sorted(set(MODELS) - set(found)))
            )
            progress.step()
            continue
        segmentation = next((f for f in segmentation_dirs if list((Path(f) / "rgb").glob(f"*/{frame:06d}.png"))), None)
        if segmentation is None:
            raise EvaluationError(f"frame {frame}: no segmentation masks in {', '.join(map(str, segmentation_dirs))}")
        views = load_views(capture, segmentation, cameras, names, frame, str(calibration_path))
        scores = {}
        for model, mesh in found.items():
            textured = TexturedMesh.from_arrays(mesh.vertices, mesh.faces, mesh.uvs, mesh.uv_faces, mesh.texture)
            scores[model] = score_views([textured], views, keep_images=picture is None, rays=rays)
            view_rows += score_rows(frame, model, scores[model], lens, holdout_views)
        if picture is None and views:
            picture = _comparison(views, scores, holdout_views)
        geometry = chamfer(found["lited"], found["scan"], samples=chamfer_samples)
        geometry_rows.append({"frame": frame} | {key: geometry[key] for key in _GEOMETRY})
        progress.step()
    with atomic_folder(out_dir) as staging:
        views_table = write_summary(staging, "evaluation_views", view_rows)
        geometry_table = write_summary(staging, "evaluation_geometry", geometry_rows)
        if picture is not None:
            write_image(staging / "compare.png", picture)
    return views_table, geometry_table


def _comparison(views, scores: dict, holdout_views) -> np.ndarray:
    """Captured | textured scan | textured Lite-D | the Lite-D render over the captured view, in the first held-out
    camera (else the first), each inside the union of the captured and rendered masks."""
    chosen = next((k for k, view in enumerate(views) if view.name in holdout_views), 0)
    view, scan, lited = views[chosen], scores["scan"][chosen], scores["lited"][chosen]
    union = view.mask | scan.mask | lited.mask
    captured = np.where(union[..., None], view.image, 0.0)
    overlay = np.where(lited.mask[..., None], 0.5 * view.image + 0.5 * lited.image, captured)
    return side_by_side([captured, scan.image, lited.image, overlay])


_GEOMETRY = ("chamfer_mm", "accuracy_mm", "completeness_mm")


class EvaluationError(SmplxliteError):
    """An evaluation input is missing; the message names the frame and the folders."""


def dataset_tables(action_dirs: dict, out_dir) -> dict:
    """The dataset tables (paper Tab. I and the appendix's complete table) from the per-action evaluations
    (action_dirs: {(subject, action): folder of `evaluate_action`}): per subject, per action and per frame, PSNR and
    SSIM of each model by lens ('std', 'tele') and split ('train', 'holdout'), and the chamfer distance Lite-D to
    scan (mm, the paper's x 1e-3 m). Writes out_dir/subjects.tsv, actions.tsv, frames.tsv and dataset.md (the
    Markdown table the run summary prints). Returns the three tables by name."""
    from pathlib import Path

    import pandas as pd

    from smplxlite.io.atomic import write_text_atomic
    from smplxlite.io.tables import read_summary

    views, geometry = [], []
    for (subject, action), folder in action_dirs.items():
        for table, rows in (("evaluation_views", views), ("evaluation_geometry", geometry)):
            frame = read_summary(folder, table)
            frame.insert(0, "action", action)
            frame.insert(0, "subject", subject)
            rows.append(frame)
    views = pd.concat(views, ignore_index=True)
    geometry = pd.concat(geometry, ignore_index=True)
    views["lens"] = (
        views["lens"].where(views["lens"] == "telephoto", "standard").map({"standard": "std", "telephoto": "tele"})
    )
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    tables = {}
    for name, keys in (
        ("subjects", ["subject"]),
        ("actions", ["subject", "action"]),
        ("frames", ["subject", "action", "frame"]),
    ):
        wide = views.pivot_table(
            index=keys, columns=["model", "split", "lens"], values=["psnr", "ssim"], aggfunc="mean"
        )
        wide.columns = [f"{model}_{split}_{metric}_{lens}" for metric, model, split, lens in wide.columns]
        wide = wide[sorted(wide.columns)]
        cd = geometry.groupby(keys)[list(_GEOMETRY)].mean()
        table = wide.join(cd).reset_index()
        write_text_atomic(out_dir / f"{name}.tsv", table.to_csv(sep="\t", index=False))
        tables[name] = table
    write_text_atomic(out_dir / "dataset.md", markdown_table(views, geometry))
    return tables


def markdown_table(views: "pandas.DataFrame", geometry: "pandas.DataFrame") -> str:
    """Tab. I of the paper as Markdown: per subject, PSNR (dB) and SSIM of the textured scan and the textured
    Lite-D on held-out and training views (all lenses), and the Lite-D to scan chamfer distance (x 1e-3 m)."""
    lines = [
        "| subject | scan PSNR held-out | scan SSIM held-out | Lite-D PSNR held-out | Lite-D SSIM held-out "
        "| scan PSNR train | Lite-D PSNR train | CD (x 1e-3 m) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for subject, rows in views.groupby("subject"):
        value = lambda model, split, metric: rows[(rows.model == model) & (rows.split == split)][metric].mean()  # noqa: E731
        cd = geometry[geometry.subject == subject]["chamfer_mm"].mean()
        lines.append(
            f"| {subject} | {value('scan', 'holdout', 'psnr'):.2f} | {value('scan', 'holdout', 'ssim'):.4f} "
            f"| {value('lited', 'holdout', 'psnr'):.2f} | {value('lited', 'holdout', 'ssim'):.4f} "
            f"| {value('scan', 'train', 'psnr'):.2f} | {value('lited', 'train', 'psnr'):.2f} | {cd:.3f} |"
        )
    return "\n".join(lines) + "\n"
