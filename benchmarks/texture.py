"""Textures and the dataset evaluation (stages 5, 11, 12) on the demo, with the oracle row, the geometry check of
the vertex refinement, the seconds per frame, and the renderer's differentiable forward + backward time per view.
Prints TSV rows. Needs `make demo` (its results/ and captures).

Rows:
- `scores`: PSNR (dB) and SSIM of each model by split (train, holdout) and lens (standard, telephoto), the mean
  over the demo's frames, from the pipeline's own evaluation (results/<subject>/<action>/evaluation/views.tsv) for
  `scan` and `lited`, and measured here, with the same `score_views`, for two oracles: the true clothed mesh with
  the true texture under the true light, rendered into the true cameras (`oracle_true_cameras`: the ceiling that
  image noise leaves) and into the pipeline's calibrated cameras (`oracle_calibrated`: the truth moved into the
  calibrated world by the rigid alignment of the camera centres; what the calibration's error leaves); and the same
  two with the true mesh textured by this pipeline's blending and refinement from the training views, geometry
  fixed (`true_geometry_true_cameras`, `true_geometry_calibrated`: what the texturing itself leaves).
- `seconds`: per frame, scan texture, Lite-D texture and evaluation (the texture summaries and the evaluation job's
  benchmark), with the training-view PSNR of the blended texture and of the refined one.
- `geometry`: chamfer distance (mm) of each scan to the truth before and after the vertex refinement.
- `renderer`: one view of a textured scan, forward + backward, split into ray casting, shading and backward.

    python benchmarks/texture.py [--frames 0 1 2 3] [--results runs/x/results --holdout-views rgb00 tele00]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from smplxlite.evaluation import score_rows, score_views
from smplxlite.geometry import camera_rays
from smplxlite.io.cameras import read_cameras_json
from smplxlite.io.capture import read_capture
from smplxlite.io.meshes import Mesh, read_mesh
from smplxlite.io.scans import read_scan
from smplxlite.io.tables import read_summary
from smplxlite.metrics import chamfer
from smplxlite.render import UNLIT, TexturedMesh, cast_view, shade_pixels
from smplxlite.scoring import world_alignment
from smplxlite.synthetic import SyntheticSettings
from smplxlite.synthetic.generate import rgb_lighting
from smplxlite.texture import TextureSettings, load_views, texture_mesh


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--demo", default="resources/captures/demo")
    parser.add_argument("--results", default="results")
    parser.add_argument("--subject", default="s01")
    parser.add_argument("--actions", nargs="+", default=["greeting", "walking"])
    parser.add_argument("--frames", nargs="+", type=int, default=[0, 1, 2, 3])
    parser.add_argument("--pictures", default=None, help="folder for texture_heldout.png (frame 0, held-out views)")
    parser.add_argument(
        "--holdout-views",
        nargs="+",
        default=None,
        help="the held-out cameras of the run that wrote --results (default: texture.holdout_views' default)",
    )
    arguments = parser.parse_args()
    torch.set_num_threads(2)
    results, demo = Path(arguments.results), Path(arguments.demo)
    settings = TextureSettings()
    holdout = tuple(arguments.holdout_views) if arguments.holdout_views else settings.holdout_views
    light = rgb_lighting(SyntheticSettings.from_config({}))
    calibrated = read_cameras_json(results / "calibration" / "demo_calibration" / "cameras.json")
    scores, geometry, seconds = [], [], []
    for action in arguments.actions:
        root = demo / arguments.subject / action
        base = results / arguments.subject / action
        capture = read_capture(root)
        truth_cameras = read_cameras_json(root / "gt" / "cameras.json")
        names = capture.rig.cameras_with_role("rgb")
        lens = {name: capture.rig.cameras[name].lens for name in names}
        alignment = world_alignment(calibrated, truth_cameras)
        rest = read_mesh(root / "gt" / "clothed_rest.obj")
        evaluation = read_summary(base / "evaluation", "evaluation_views")
        evaluation = evaluation[evaluation.frame.isin(arguments.frames)]
        scores.append(evaluation.assign(action=action))
        for frame in arguments.frames:
            chunk = _chunk_of(base / "scan_textured", frame)
            segmentation = base / "segmentation" / chunk
            truth = read_mesh(root / "gt" / "meshes" / f"{frame:06d}.ply")
            in_calibrated = alignment.to_calibrated(truth.vertices)
            for label, cameras, vertices in (
                ("true_cameras", truth_cameras, truth.vertices),
                ("calibrated", calibrated, in_calibrated),
            ):
                views = load_views(capture, segmentation, cameras, names, frame)
                oracle = TexturedMesh.from_arrays(vertices, truth.faces, rest.uvs, rest.uv_faces, rest.texture)
                rows = score_rows(frame, f"oracle_{label}", score_views([oracle], views, light), lens, holdout)
                # our texturing (blend and refinement from the training views, geometry fixed) on the true geometry
                training = [view for view in views if view.name not in holdout]
                made = texture_mesh(
                    Mesh(vertices, truth.faces, uvs=rest.uvs, uv_faces=rest.uv_faces),
                    training,
                    settings.lite_size,
                    settings,
                    settings.lite_iterations,
                    False,
                ).mesh
                ours = TexturedMesh.from_arrays(made.vertices, made.faces, made.uvs, made.uv_faces, made.texture)
                rows += score_rows(frame, f"true_geometry_{label}", score_views([ours], views), lens, holdout)
                scores.append(pd.DataFrame(rows).assign(action=action))
            truth_aligned = Mesh(in_calibrated, truth.faces)
            before = chamfer(read_scan(base / "scan" / chunk, frame), truth_aligned)["chamfer_mm"]
            after = chamfer(read_mesh(base / "scan_textured" / chunk / f"{frame:06d}.obj"), truth_aligned)["chamfer_mm"]
            geometry.append((action, frame, before, after))
        for stage, table in (("scan_texture", "scan_texture"), ("lited_texture", "lited_texture")):
            for chunk_dir in sorted((base / f"{stage.split('_')[0]}_textured").iterdir()):
                summary = read_summary(chunk_dir, table)
                for row in summary.itertuples():
                    seconds.append((action, stage, row.frame, row.seconds, row.train_psnr_blend, row.train_psnr))
        timing = pd.read_csv(results / "benchmarks" / arguments.subject / action / "evaluation.tsv", sep="\t")
        frame_count = len(evaluation.frame.unique())
        seconds.append((action, "evaluation", -1, float(timing.s.iloc[0]) / max(frame_count, 1), np.nan, np.nan))
    table = pd.concat(scores, ignore_index=True)
    table["lens"] = table["lens"].where(table["lens"] == "telephoto", "standard")
    print("table\tmodel\tsplit\tlens\tpsnr_db\tssim\tviews")
    for (model, split, lens_kind), rows in table.groupby(["model", "split", "lens"]):
        print(f"scores\t{model}\t{split}\t{lens_kind}\t{rows.psnr.mean():.2f}\t{rows.ssim.mean():.4f}\t{len(rows)}")
    for (model, split), rows in table.groupby(["model", "split"]):
        print(f"scores\t{model}\t{split}\tall\t{rows.psnr.mean():.2f}\t{rows.ssim.mean():.4f}\t{len(rows)}")
    print("table\taction\tstage\tframe\tseconds\ttrain_psnr_blend\ttrain_psnr")
    for action, stage, frame, value, blend, refined in seconds:
        print(f"seconds\t{action}\t{stage}\t{frame}\t{value:.2f}\t{blend:.2f}\t{refined:.2f}")
    print("table\taction\tframe\tchamfer_before_mm\tchamfer_after_mm\tchange_mm")
    for action, frame, before, after in geometry:
        print(f"geometry\t{action}\t{frame}\t{before:.3f}\t{after:.3f}\t{after - before:+.3f}")
    first = results / arguments.subject / arguments.actions[0]
    first_capture = read_capture(demo / arguments.subject / arguments.actions[0])
    _renderer_profile(first, first_capture, calibrated, names)
    if arguments.pictures:
        _picture(first, first_capture, calibrated, holdout, Path(arguments.pictures) / "texture_heldout.png")


def _picture(base: Path, capture, cameras, holdout, path: Path) -> None:
    """Per held-out view of frame 0 (rows): the captured image, the textured scan and the textured Lite-D rendered
    over the background plate, and their absolute errors (x 4), cropped to the person."""
    import cv2

    from smplxlite.io.images import write_image

    chunk = _chunk_of(base / "scan_textured", 0)
    views = load_views(capture, base / "segmentation" / chunk, cameras, list(holdout), 0)
    meshes = {}
    for model in ("scan_textured", "lited_textured"):
        mesh = read_mesh(base / model / chunk / "000000.obj")
        meshes[model] = TexturedMesh.from_arrays(mesh.vertices, mesh.faces, mesh.uvs, mesh.uv_faces, mesh.texture)
    rows = []
    for view in views:
        tiles = [view.image]
        errors = []
        for model in ("scan_textured", "lited_textured"):
            score = score_views([meshes[model]], [view], keep_images=True)[0]
            composite = np.where(score.mask[..., None], score.image, view.background)
            tiles.append(composite)
            errors.append(np.clip(4 * np.abs(composite - view.image), 0, 1))
        tiles += errors
        rows_any, columns_any = np.flatnonzero(view.mask.any(1)), np.flatnonzero(view.mask.any(0))
        top, bottom = max(rows_any[0] - 10, 0), min(rows_any[-1] + 10, view.mask.shape[0])
        left, right = max(columns_any[0] - 10, 0), min(columns_any[-1] + 10, view.mask.shape[1])
        crop = [tile[top:bottom, left:right] for tile in tiles]
        height = 300
        scaled = [
            cv2.resize(tile.astype(np.float32), (int(tile.shape[1] * height / tile.shape[0]), height)) for tile in crop
        ]
        rows.append(np.concatenate(scaled, axis=1))
    width = max(row.shape[1] for row in rows)
    rows = [cv2.resize(row, (width, int(round(row.shape[0] * width / row.shape[1])))) for row in rows]
    write_image(path, np.concatenate(rows, axis=0))
    print(
        f"# picture: {path} (rows: {', '.join(view.name for view in views)}; columns: captured, scan, Lite-D, "
        "scan error x4, Lite-D error x4)"
    )


def _chunk_of(folder: Path, frame: int) -> str:
    for chunk in sorted(folder.iterdir()):
        if (chunk / f"{frame:06d}.obj").is_file():
            return chunk.name
    raise FileNotFoundError(f"{folder}: no chunk holds frame {frame}")


def _renderer_profile(base: Path, capture, cameras, names, repeats: int = 5) -> None:
    """Forward + backward of one training view of frame 0's textured scan: ray casting (Embree), the torch forward
    (barycentrics, texture lookup) and the backward, in milliseconds (median of `repeats`)."""
    chunk = _chunk_of(base / "scan_textured", 0)
    mesh = read_mesh(base / "scan_textured" / chunk / "000000.obj")
    view = load_views(capture, base / "segmentation" / chunk, cameras, [names[0]], 0)[0]
    textured = TexturedMesh.from_arrays(mesh.vertices, mesh.faces, mesh.uvs, mesh.uv_faces, mesh.texture)
    textured.vertices.requires_grad_(True)
    textured.texture.requires_grad_(True)
    rays = camera_rays(view.camera)
    timings = {"cast_ms": [], "forward_ms": [], "backward_ms": []}
    for _ in range(repeats):
        start = time.perf_counter()
        hits, origins, directions = cast_view([textured], view.camera, rays)
        cast = time.perf_counter()
        pixels = np.flatnonzero(hits.hit)
        colour = shade_pixels(textured, hits.triangle[pixels], origins[pixels], directions[pixels], UNLIT)
        target = torch.as_tensor(view.image.reshape(-1, 3)[pixels])
        loss = ((colour - target) ** 2).mean()
        forward = time.perf_counter()
        loss.backward()
        backward = time.perf_counter()
        timings["cast_ms"].append(1000 * (cast - start))
        timings["forward_ms"].append(1000 * (forward - cast))
        timings["backward_ms"].append(1000 * (backward - forward))
    print("table\tview\tpixels\tfaces\tcast_ms\tforward_ms\tbackward_ms")
    medians = {key: float(np.median(values)) for key, values in timings.items()}
    print(
        f"renderer\t{view.name}\t{len(pixels)}\t{len(mesh.faces)}\t{medians['cast_ms']:.1f}\t"
        f"{medians['forward_ms']:.1f}\t{medians['backward_ms']:.1f}"
    )


if __name__ == "__main__":
    main()
