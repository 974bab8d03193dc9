"""Lite-D fits: accuracy, surface quality and seconds per stage, with the paper's two comparisons and trimesh's
nricp_sumner on the same scans. Prints TSV rows; writes close-up pictures with --pictures DIR.

Inputs per action under `--demo` (frame 0, or `--frame`; needs `make demo`): the pipeline's scan and body fit (the
calibration's world), and an ideal scan, the outside of the clothed truth (its mouth cavity and eyeballs left out),
with a body fit from the true cameras. Methods, each from the body fit's pose:
- `lite_d`: the Lite model, both stages and the repair of flipped faces (ours, as the rule runs it);
- `lite_d_no_repair`: the same without the repair; the comparisons below run without it too, which would hide
  what they compare;
- `lite_shifts_only`: the Lite model, stage 2 alone (the paper's Fig. 11 comparison: artifacts in fingers, ears);
- `source_shifts_only`: the source model (anny) plus direct vertex displacement, stage 2 alone (Fig. 3: eyes, lips,
  nostrils, toes);
- `nricp_sumner`: trimesh.registration.nricp_sumner on the posed Lite mesh, its default steps.
Columns: chamfer to the scan (mm) and F-score at 5 mm, seconds, flipped faces and mean edge-length distortion
(|l / l0 - 1| against the posed start) in neighbourhoods of the eyes, lips, nostrils, toes, fingers and ears.

    python benchmarks/lited.py [--pictures docs/images] [--no-nricp] [--scan-to-model 0]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np
import torch

from smplxlite.body.keypoints import KEYPOINT_NAMES
from smplxlite.body.lbs import LBS
from smplxlite.body.lite import LiteSettings
from smplxlite.body.model import load_body_model
from smplxlite.body_fit.fit import BodyFitSettings, fit_sequence
from smplxlite.io.body_fit import read_body_fit
from smplxlite.io.cameras import read_cameras_json
from smplxlite.io.meshes import Mesh, read_mesh
from smplxlite.io.scans import has_scan, read_scan
from smplxlite.lited import LitedSettings, embedded_graph, fit_lited, part_masks, surface_changes
from smplxlite.metrics import chamfer
from smplxlite.triangulation import read_views, triangulate

AREAS = {
    "eyes": (("eyeballs", "eye_sockets"), 0.015),
    "lips": (("mouth_cavity",), 0.012),
    "nostrils": (("nostrils",), 0.008),
    "toes": (("toe_seams",), 0.012),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--demo", default="resources/captures/demo")
    parser.add_argument("--results", default="results")
    parser.add_argument("--model", default="resources/body_models/anny/model.npz")
    parser.add_argument("--lite", default="resources/body_models/anny_lite/model.npz")
    parser.add_argument("--pictures", default=None, help="folder for close-up PNGs (face and hand per method)")
    parser.add_argument("--frame", type=int, default=0, help="the frame of each action that is fitted")
    parser.add_argument("--nricp", action=argparse.BooleanOptionalAction, default=True)
    parser.add_argument(
        "--scan-to-model",
        type=float,
        default=None,
        help="weight_scan_to_model of the Lite-D rows (default: the config's); 0 gives the fits without that term",
    )
    arguments = parser.parse_args()
    torch.set_num_threads(2)
    source, lite = load_body_model(arguments.model), load_body_model(arguments.lite)
    columns = ["scan", "method", "chamfer_mm", "fscore_5mm", "seconds", "stage1_s", "stage2_s"]
    areas = list(AREAS) + ["fingers", "ears"]
    columns += [f"{area}_{what}" for area in areas for what in ("flipped", "distortion")]
    print("\t".join(columns))
    for capture in sorted(path.parent for path in Path(arguments.demo).glob("*/*/annots")):
        subject, action = capture.parent.name, capture.name
        inner = np.zeros(source.num_vertices, dtype=bool)
        for name in LiteSettings().regions:
            inner |= source.region_mask(name)
        frame = arguments.frame
        truth = read_mesh(capture / "gt" / "meshes" / f"{frame:06d}.ply")
        cameras = read_cameras_json(capture / "gt" / "cameras.json")
        frames = sorted(int(p.stem) for p in (capture / "annots" / "rgb00").glob("*.json"))
        names, views = read_views([capture / "annots"], frames)
        chosen = [cameras[name] for name in names]
        ideal_fit = fit_sequence(source, triangulate(views, chosen).points, BodyFitSettings(), views, chosen)
        ideal = Mesh(truth.vertices, truth.faces[~inner[truth.faces].any(1)])
        scans = {"ideal": (ideal, _parameters(ideal_fit, frames.index(frame)))}
        chunks = sorted((Path(arguments.results) / subject / action / "scan").glob("*"))
        pipeline_scans = next((chunk for chunk in chunks if has_scan(chunk, frame)), None)
        pipeline_fit = Path(arguments.results) / subject / action / "body_fit" / "fit.npz"
        if pipeline_scans is not None and pipeline_fit.is_file():
            fitted = read_body_fit(pipeline_fit)
            at = fitted.index(frame, str(pipeline_fit))
            scans["pipeline"] = (
                read_scan(pipeline_scans, frame),
                {
                    "betas": fitted.betas,
                    "pose": fitted.pose[at],
                    "translation": fitted.transl[at],
                    "expression": fitted.expression[at],
                },
            )
        for label, (scan, parameters) in scans.items():
            _compare(f"{subject}/{action}:{label}", scan, parameters, source, lite, areas, arguments)


def _compare(label, scan, parameters, source, lite, areas, arguments) -> None:
    runs = {}
    for model_name, model in (("lite", lite), ("source", source)):
        lbs = LBS(model, torch.float64)
        tensor = lambda array: torch.as_tensor(np.asarray(array)[None], dtype=torch.float64)  # noqa: E731
        posed = lbs(
            betas=tensor(parameters["betas"]),
            expression=tensor(parameters["expression"]),
            pose=tensor(parameters["pose"]),
            translation=tensor(parameters["translation"]),
        )
        start, rest = posed.vertices[0].numpy(), posed.v_shaped[0].numpy()
        faces = np.asarray(model.f, dtype=np.int64)
        masks = _area_masks(source, model)
        graph = embedded_graph(rest, faces)
        # the comparisons run without the repair of flipped faces, which would hide what they compare
        plans = (
            [("lite_d", "both", 16), ("lite_d_no_repair", "both", 0), ("lite_shifts_only", "shifts", 0)]
            if model_name == "lite"
            else [("source_shifts_only", "shifts", 0)]
        )
        for method, stages, repair in plans:
            started = time.perf_counter()
            settings = LitedSettings(stages=stages, untangle_rounds=repair)
            if arguments.scan_to_model is not None:
                settings = dataclasses.replace(settings, weight_scan_to_model=arguments.scan_to_model)
            result = fit_lited(start, faces, graph, scan.vertices, scan.faces, settings)
            runs[method] = (model, start, result.vertices, time.perf_counter() - started, result.seconds, masks)
        if model_name == "lite" and arguments.nricp:
            import trimesh
            from trimesh.registration import nricp_sumner

            started = time.perf_counter()
            target = trimesh.Trimesh(scan.vertices, scan.faces, process=False)
            moved = nricp_sumner(trimesh.Trimesh(start, faces, process=False), target)
            runs["nricp_sumner"] = (model, start, np.asarray(moved), time.perf_counter() - started, {}, masks)
    for method, (model, start, end, seconds, stage_seconds, masks) in runs.items():
        faces = np.asarray(model.f, dtype=np.int64)
        distance = chamfer(Mesh(end, faces), scan)
        changes = surface_changes(start, end, faces, masks)
        values = [
            label,
            method,
            f"{distance['chamfer_mm']:.3f}",
            f"{distance['fscore_5mm']:.3f}",
            f"{seconds:.1f}",
            f"{stage_seconds.get('stage1', float('nan')):.1f}",
            f"{stage_seconds.get('stage2', float('nan')):.1f}",
        ]
        values += [f"{changes[f'{area}_flipped']}\t{changes[f'{area}_distortion']:.4f}" for area in areas]
        print("\t".join(values), flush=True)
        if arguments.pictures:
            _pictures(Path(arguments.pictures), label, method, Mesh(end, faces), model)


def _parameters(fit, frame: int) -> dict:
    return {
        "betas": fit.betas,
        "pose": fit.pose[frame],
        "translation": fit.translation[frame],
        "expression": fit.expression[frame],
    }


def _area_masks(source, model) -> dict[str, np.ndarray]:
    """Vertex masks of the compared neighbourhoods on `model`: within a distance (rest pose) of the source's
    eyes, lips, nostrils and toe seams, the hands' vertices (fingers), and within 3 cm of the ear keypoints."""
    from scipy.spatial import cKDTree

    rest = np.asarray(model.v_template)
    masks = {}
    for area, (regions, radius) in AREAS.items():
        seeds = np.zeros(source.num_vertices, dtype=bool)
        for region in regions:
            seeds |= source.region_mask(region)
        distance, _ = cKDTree(np.asarray(source.v_template)[seeds]).query(rest)
        masks[area] = distance < radius
    masks["fingers"] = part_masks(model)["hands"]
    joints = np.asarray(model.J_regressor) @ np.asarray(model.v_template)
    keypoints = np.asarray(model.keypoint_regressor) @ np.concatenate([model.v_template, joints])
    ears = keypoints[[KEYPOINT_NAMES.index("left_ear"), KEYPOINT_NAMES.index("right_ear")]]
    masks["ears"] = np.min(np.linalg.norm(rest[:, None] - ears[None], axis=-1), axis=1) < 0.03
    return masks


def _pictures(folder: Path, label: str, method: str, mesh: Mesh, model) -> None:
    """Shaded close-ups (face, right hand) of a fitted mesh: flat shading by face normal, so that flipped or
    folded faces show as dark specks."""
    from smplxlite.geometry import camera_rays, intrinsics, look_at
    from smplxlite.io.images import write_image
    from smplxlite.render.raycast import RayScene

    joints = np.asarray(model.J_regressor) @ mesh.vertices  # approximate: the posed mesh's regressed joints
    keypoints = np.asarray(model.keypoint_regressor) @ np.concatenate([mesh.vertices, joints])
    targets = {
        "face": keypoints[KEYPOINT_NAMES.index("nose")],
        "hand": keypoints[KEYPOINT_NAMES.index("right_hand_middle_1")],
    }
    scene = RayScene()
    scene.add(mesh.vertices, mesh.faces)
    centre = mesh.vertices.mean(0)
    for part, target in targets.items():
        outward = target - centre
        outward[1] = 0.0
        outward = outward / max(np.linalg.norm(outward), 1e-9)
        distance = 0.35 if part == "face" else 0.3
        up = (
            (0.0, 1.0, 0.0) if targets["face"][1] > centre[1] else (0.0, -1.0, 0.0)
        )  # y up (truth) or down (calibration)
        camera = look_at(target + distance * outward, target, intrinsics(320, 320, 40.0), 320, 320, up=up)
        origins, directions = camera_rays(camera)
        hits = scene.cast(origins, directions)
        light = -directions + np.array([0.2, 0.5, 0.0])
        light /= np.linalg.norm(light, axis=1, keepdims=True)
        shade = np.where(hits.hit, 0.15 + 0.85 * np.clip((hits.normal * light).sum(1), 0, 1), 1.0)
        image = np.repeat(shade.reshape(320, 320, 1), 3, axis=2).astype(np.float32)
        name = f"{label.replace('/', '_').replace(':', '_')}_{method}_{part}.png"
        write_image(folder / name, image)


if __name__ == "__main__":
    main()
