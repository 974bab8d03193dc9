"""Accuracy and speed of stages 1 to 4 on a synthetic capture against its ground truth: calibration, masks, stereo
depth and scans, with per-frame timings (segmentation, stereo per pair, fusion, Poisson open3d vs pymeshlab on the
same points).

Usage: python benchmarks/scan_accuracy.py [--root resources/captures/demo] [--calibration
results/calibration/demo_calibration/cameras.json] [--results results]
Run after `make demo`. Prints TSV tables. The stages run here with the ground truth's cameras, so that their depth
and scans compare with the truth directly; the scans the pipeline wrote (with the calibrated cameras, under
--results) are compared too, moved into the truth's frame by the rigid alignment of the calibrated camera centres.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from smplxlite.geometry import camera_rays
from smplxlite.io.cameras import read_cameras_json
from smplxlite.io.capture import read_capture
from smplxlite.io.images import read_image
from smplxlite.io.meshes import read_mesh
from smplxlite.io.scans import has_scan, read_scan
from smplxlite.mesh import holes
from smplxlite.metrics import chamfer, sample_surface
from smplxlite.render import RayScene
from smplxlite.scan import ScanSettings, fuse, reconstruct
from smplxlite.scoring import Alignment, seen_from, world_alignment
from smplxlite.segmentation import SegmentationSettings, iou, ir_mask, rgb_mask
from smplxlite.stereo import StereoSettings, pair_depth, rectify_pair


def calibration_errors(estimated: dict, truth: dict, alignment: Alignment) -> tuple[float, float, float]:
    """(max centre error mm, max rotation error degrees, median centre error mm) after `alignment`, the best rigid
    alignment of the centres (world_alignment)."""
    names = list(truth)
    rotation, translation = alignment.rotation, alignment.translation
    centres, angles = [], []
    for n in names:
        centres.append(np.linalg.norm(rotation @ estimated[n].centre + translation - truth[n].centre) * 1000)
        relative = (estimated[n].R @ rotation.T).T @ truth[n].R
        angles.append(np.degrees(np.arccos(np.clip((np.trace(relative) - 1) / 2, -1, 1))))
    return float(np.max(centres)), float(np.max(angles)), float(np.median(centres))


def world_frame_errors(estimated: dict, truth: dict, alignment: Alignment) -> dict:
    """How far the calibrated world is from the truth's floor-aligned, y-up world, without aligning it: the angle
    (degrees) between the two up axes, the height (mm) of the calibrated floor plane y = 0 over the true floor at the
    true origin, and the camera centres' errors (mm, median and max) compared directly."""
    rotation, translation = alignment.rotation, alignment.translation  # x_truth = rotation @ x + translation
    up = rotation @ np.array([0.0, 1.0, 0.0])
    direct = [np.linalg.norm(estimated[n].centre - truth[n].centre) * 1000 for n in truth]
    return {
        "up_axis_deg": float(np.degrees(np.arccos(np.clip(up[1], -1.0, 1.0)))),
        "floor_height_mm": float(up @ translation / up[1] * 1000),
        "direct_median_centre_mm": float(np.median(direct)),
        "direct_max_centre_mm": float(np.max(direct)),
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--root", default="resources/captures/demo")
    parser.add_argument("--calibration", default="results/calibration/demo_calibration/cameras.json")
    parser.add_argument("--results", default="results")
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    root = Path(args.root)
    captures = sorted(path.parent for path in root.glob("*/*/rig.yaml"))
    truth_cameras = read_cameras_json(captures[0] / "gt" / "cameras.json")
    calibration = Path(args.calibration)
    alignment = None
    if calibration.is_file():
        cameras = read_cameras_json(calibration)
        alignment = world_alignment(cameras, truth_cameras)
        worst_centre, worst_angle, median_centre = calibration_errors(cameras, truth_cameras, alignment)
        import json

        report = json.loads((calibration.parent / "report.json").read_text())
        world = world_frame_errors(cameras, truth_cameras, alignment)
        print("calibration\tmax_rms_px\tmedian_centre_mm\tmax_centre_mm\tmax_rotation_deg\t" + "\t".join(world))
        print(
            f"{calibration}\t{max(c['rms_px'] for c in report['cameras'].values() if 'rms_px' in c):.3f}\t"
            f"{median_centre:.2f}\t{worst_centre:.2f}\t{worst_angle:.3f}\t"
            + "\t".join(f"{value:.3f}" for value in world.values())
        )
        print()
    # the stages below run in the ground truth's frame so that depth and scans compare directly
    cameras = truth_cameras
    settings = SegmentationSettings()
    print(
        "capture\tframe\trgb_iou\tir_iou\tsegment_s\tdepth_valid\tdepth_valid_both_seen\tdepth_median_mm\twls_valid_both_seen\twls_median_mm\tstereo_s_per_pair\tfusion_s\t"
        "open3d_s\tpymeshlab_s\tchamfer_mm\tchamfer_visible_mm\tfscore_5mm\tfscore_5mm_visible\tpymeshlab_chamfer_visible_mm\tholes\tholes_over_max\tlargest_hole_mm\t"
        "pipeline_chamfer_mm\tpipeline_chamfer_visible_mm\tpipeline_fscore_5mm_visible"
    )
    for capture_root in captures:
        capture = read_capture(capture_root)
        for frame in capture.frames:
            truth = read_mesh(capture_root / "gt" / "meshes" / f"{frame:06d}.ply")
            scene = RayScene()
            scene.add(truth.vertices, truth.faces)
            start = time.perf_counter()
            ious = {"rgb": [], "ir": []}
            masks = {}
            for role, segment in (("rgb", rgb_mask), ("ir", ir_mask)):
                for name in capture.rig.cameras_with_role(role):
                    mask = segment(
                        read_image(capture.view_path(role, name, frame)),
                        read_image(capture.background_path(role, name)),
                        settings,
                    )
                    masks[name] = mask
                    ious[role].append(
                        iou(mask, read_image(capture_root / "gt" / "masks" / name / f"{frame:06d}.png")[..., 0] > 0.5)
                    )
            segment_seconds = time.perf_counter() - start
            stereo_seconds = 0.0
            views, valid_fraction, valid_both, errors, wls_valid_both, wls_errors = [], [], [], [], [], []
            for left, right in capture.rig.stereo_pairs:
                start = time.perf_counter()
                rectification = rectify_pair(cameras[left], cameras[right])
                left_image, right_image = (read_image(capture.view_path("ir", name, frame)) for name in (left, right))
                depth, _ = pair_depth(left_image, right_image, masks[left], rectification, StereoSettings())
                stereo_seconds += (time.perf_counter() - start) / len(capture.rig.stereo_pairs)
                views.append((depth, rectification.camera))
                origins, directions = camera_rays(rectification.camera)
                hits = scene.cast(origins, directions)
                true_depth = np.where(hits.hit, hits.distance * (directions @ rectification.camera.R[2]), 0.0).reshape(
                    depth.shape
                )
                valid = (depth > 0) & (true_depth > 0)
                valid_fraction.append(valid.sum() / max((true_depth > 0).sum(), 1))
                # the foreground that the right camera sees too: where matching can find depth at all
                points = origins[hits.hit] + directions[hits.hit] * hits.distance[hits.hit, None]
                both = np.zeros(len(origins), dtype=bool)
                both[hits.hit] = seen_from(scene, cameras[right].centre, points)
                both = both.reshape(depth.shape)
                valid_both.append((valid & both).sum() / max(both.sum(), 1))
                filtered, _ = pair_depth(
                    left_image, right_image, masks[left], rectification, StereoSettings(filter="wls")
                )
                kept = (filtered > 0) & (true_depth > 0)
                wls_valid_both.append((kept & both).sum() / max(both.sum(), 1))
                wls_errors.append(np.abs(filtered[kept] - true_depth[kept]))
                errors.append(np.abs(depth[valid] - true_depth[valid]))
            start = time.perf_counter()
            cloud = fuse(views, ScanSettings())
            fusion_seconds = time.perf_counter() - start
            start = time.perf_counter()
            mesh = reconstruct(cloud, ScanSettings()).mesh
            open3d_seconds = time.perf_counter() - start
            radii = holes(mesh.vertices, mesh.faces)
            start = time.perf_counter()
            alternative = reconstruct(cloud, ScanSettings(method="pymeshlab")).mesh
            pymeshlab_seconds = time.perf_counter() - start
            points = sample_surface(truth, 100_000, np.random.default_rng(0))
            seen = np.zeros(len(points), dtype=bool)
            for camera in cameras.values():
                if camera.role == "ir":
                    seen |= seen_from(scene, camera.centre, points)
            whole, visible = chamfer(mesh, truth), chamfer(mesh, truth, truth_points=points[seen])
            other = chamfer(alternative, truth, truth_points=points[seen])
            pipeline = _pipeline_scan(Path(args.results), capture_root, frame, alignment)
            if pipeline is None:
                written = "\t".join(["nan"] * 3)
            else:
                whole_written, seen_written = (
                    chamfer(pipeline, truth),
                    chamfer(pipeline, truth, truth_points=points[seen]),
                )
                written = "\t".join(
                    [
                        f"{whole_written['chamfer_mm']:.2f}",
                        f"{seen_written['chamfer_mm']:.2f}",
                        f"{seen_written['fscore_5mm']:.3f}",
                    ]
                )
            print(
                f"{capture_root.parent.name}/{capture_root.name}\t{frame}\t{np.mean(ious['rgb']):.4f}\t"
                f"{np.mean(ious['ir']):.4f}\t{segment_seconds:.2f}\t{np.mean(valid_fraction):.3f}\t"
                f"{np.mean(valid_both):.3f}\t{np.median(np.concatenate(errors)) * 1000:.2f}\t"
                f"{np.mean(wls_valid_both):.3f}\t{np.median(np.concatenate(wls_errors)) * 1000:.2f}\t"
                f"{stereo_seconds:.2f}\t{fusion_seconds:.2f}\t{open3d_seconds:.2f}\t{pymeshlab_seconds:.2f}\t"
                f"{whole['chamfer_mm']:.2f}\t{visible['chamfer_mm']:.2f}\t{whole['fscore_5mm']:.3f}\t"
                f"{visible['fscore_5mm']:.3f}\t{other['chamfer_mm']:.2f}\t{len(radii)}\t"
                f"{int(np.sum(radii > ScanSettings().max_hole))}\t{radii.max(initial=0) * 1000:.0f}\t{written}"
            )


def _pipeline_scan(results: Path, capture_root: Path, frame: int, alignment):
    """The pipeline's scan of `frame` (results/<subject>/<action>/scan/<chunk>/<frame>.ply) moved into the truth's
    frame by `alignment`, or None when it or the alignment is missing."""
    chunks = sorted((results / capture_root.parent.name / capture_root.name / "scan").glob("*"))
    found = [chunk for chunk in chunks if has_scan(chunk, frame)]
    if alignment is None or not found:
        return None
    mesh = read_scan(found[0], frame)
    mesh.vertices = alignment.points(mesh.vertices)
    return mesh


if __name__ == "__main__":
    main()
