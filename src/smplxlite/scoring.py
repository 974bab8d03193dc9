"""Scores of a finished run against the synthetic capture's truth (docs/architecture.md, "Scoring a run").

No stage imports this module: it reads `gt/`, which the stages never do. The sweep benchmark and the tests call it
on the outputs that the pipeline wrote with its own calibration, so that every figure is that of the pipeline as it
runs. The calibrated world is moved into the truth's by the rigid alignment of the camera centres (`world_alignment`)
before anything is compared. Distances in millimetres.

`score_action` returns one row per frame (`FRAME_COLUMNS`) and one per action (`ACTION_COLUMNS`); a value is NaN
where its stage wrote nothing for that frame (a scan without a person in view, a frame that the fit skipped).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from scipy.spatial.transform import Rotation

from smplxlite.body.keypoints import BODY, FACE, LEFT_HAND, RIGHT_HAND
from smplxlite.body.lbs import LBS
from smplxlite.body.model import BodyModel
from smplxlite.geometry import Camera, camera_rays
from smplxlite.io.body_fit import read_body_fit
from smplxlite.io.cameras import read_cameras_json
from smplxlite.io.capture import read_capture
from smplxlite.io.depth import depth_path, read_depth, read_rectified_cameras
from smplxlite.io.images import read_image
from smplxlite.io.keypoints import read_keypoints3d, read_smpl
from smplxlite.io.lited import lited_paths, read_lited
from smplxlite.io.meshes import Mesh, read_mesh
from smplxlite.io.scans import has_scan, read_scan
from smplxlite.metrics import chamfer, rigid_alignment, sample_surface
from smplxlite.render import RayScene

__all__ = [
    "ACTION_COLUMNS",
    "FRAME_COLUMNS",
    "Alignment",
    "keypoint_jitter",
    "score_action",
    "seen_from",
    "true_body",
    "world_alignment",
]

FRAME_COLUMNS = (
    "subject",
    "action",
    "frame",
    "rgb_iou",
    "ir_iou",
    "depth_median_mm",
    "depth_valid",
    "scan_chamfer_mm",
    "scan_fscore_5mm",
    "scan_chamfer_seen_mm",
    "scan_fscore_5mm_seen",
    "triangulated_body_mm",
    "triangulated_hands_mm",
    "triangulated_face_mm",
    "triangulated_body_to_detector_mm",
    "triangulated_hands_to_detector_mm",
    "triangulated_face_to_detector_mm",
    "fit_joint_mm",
    "fit_vertex_mm",
    "fit_body_mm",
    "fit_hands_mm",
    "fit_face_mm",
    "lited_scan_mm",
    "lited_truth_mm",
    "face_flipped",
    "hands_flipped",
    "feet_flipped",
)
ACTION_COLUMNS = (
    "subject",
    "action",
    "frames",
    "jitter_fit",
    "jitter_triangulated",
    "truth_acceleration",
    "seconds_per_frame",
)

# the stages whose benchmark files give the seconds per frame: per chunk, and per action (the body fit)
_CHUNK_STAGES = ("segmentation", "stereo", "scan", "keypoints2d", "triangulation", "lited")
_ACTION_STAGES = ("body_fit",)
# a surface point counts as seen from a camera when nothing lies nearer on its ray by more than this (metres)
_SEEN_TOLERANCE = 0.003


@dataclass(frozen=True)
class Alignment:
    """The rigid map of the calibrated world onto the truth's: x_truth = rotation @ x + translation."""

    rotation: np.ndarray
    translation: np.ndarray

    def points(self, points: np.ndarray) -> np.ndarray:
        """Points (..., 3) of the calibrated world in the truth's."""
        return points @ self.rotation.T + self.translation

    def to_calibrated(self, points: np.ndarray) -> np.ndarray:
        """Points (..., 3) of the truth's world in the calibrated one (the inverse of `points`)."""
        return (points - self.translation) @ self.rotation

    def camera(self, camera: Camera) -> Camera:
        """`camera` of the calibrated world as a camera of the truth's (same image, same intrinsics)."""
        rotation = camera.R @ self.rotation.T
        return Camera(
            K=camera.K,
            R=rotation,
            t=camera.t - rotation @ self.translation,
            dist=camera.dist,
            width=camera.width,
            height=camera.height,
            role=camera.role,
        )


def world_alignment(estimated: dict[str, Camera], truth: dict[str, Camera]) -> Alignment:
    """The rigid transform that best maps the centres of the `estimated` cameras onto those of the `truth` (least
    squares over the cameras of `truth`)."""
    names = list(truth)
    rotation, translation = rigid_alignment(
        np.array([estimated[name].centre for name in names]), np.array([truth[name].centre for name in names])
    )
    return Alignment(rotation, translation)


def seen_from(scene: RayScene, centre: np.ndarray, points: np.ndarray, tolerance: float = _SEEN_TOLERANCE):
    """(P,) whether each of `points` (P, 3) on the scene's surface is in direct view of `centre` (3,): nothing nearer
    on its ray by more than `tolerance` metres."""
    directions = points - centre
    distance = np.linalg.norm(directions, axis=1)
    origins = np.broadcast_to(centre, points.shape).copy()
    return scene.cast(origins, directions / distance[:, None]).distance > distance - tolerance


def true_body(lbs: LBS, capture: str | os.PathLike, frames: list[int]):
    """The true body of each of `frames` posed by `lbs` from the capture's gt/body files (EasyMocap's layout:
    vertices = R(Rh) body(poses) + Th): an LBS output with vertices and joints (F, ., 3) in the truth's world."""
    capture = Path(capture)
    parameters = [read_smpl(capture / "gt" / "body" / f"{frame:06d}.json") for frame in frames]
    tensor = lambda key: torch.tensor(np.stack([getattr(p, key) for p in parameters]), dtype=torch.float64)  # noqa: E731
    pose = tensor("poses").reshape(len(frames), -1, 3).clone()
    rotation = torch.tensor(Rotation.from_rotvec(np.stack([p.Rh for p in parameters])).as_matrix())
    body = lbs(betas=tensor("shapes"), expression=tensor("expression"), pose=pose)
    shift = tensor("Th")[:, None]
    body.vertices = torch.einsum("fij,fnj->fni", rotation, body.vertices) + shift
    body.joints = torch.einsum("fij,fnj->fni", rotation, body.joints) + shift
    return body


def score_action(
    results: str | os.PathLike,
    capture_root: str | os.PathLike,
    calibration: str | os.PathLike,
    body_model: BodyModel,
    frames: list[int] | None = None,
    samples: int = 50_000,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The scores of one action of a run: (frame rows with FRAME_COLUMNS, one action row with ACTION_COLUMNS).

    results: the run's results folder; capture_root: the capture `<root>/<subject>/<action>` with its gt/;
    calibration: the cameras.json that the run calibrated (or imported); body_model: the model that the body fit used
    and the generator posed (the truth's parameters are in its pose space); frames: those to score (default: every
    frame of the capture that the run scanned or fitted); samples: surface points per chamfer."""
    results, capture_root = Path(results), Path(capture_root)
    subject, action = capture_root.parent.name, capture_root.name
    folder = results / subject / action
    truth_cameras = read_cameras_json(capture_root / "gt" / "cameras.json")
    cameras = read_cameras_json(calibration)
    alignment = world_alignment(cameras, truth_cameras)
    capture = read_capture(capture_root)
    frames = sorted(capture.frames if frames is None else frames)
    fit_path = folder / "body_fit" / "fit.npz"
    fit = read_body_fit(fit_path) if fit_path.is_file() else None
    lbs = LBS(body_model, dtype=torch.float64)
    rows, true_keypoints, triangulated = [], {}, {}
    for frame in frames:
        truth = read_mesh(capture_root / "gt" / "meshes" / f"{frame:06d}.ply")
        true_keypoints[frame] = read_keypoints3d(capture_root / "gt" / "keypoints3d" / f"{frame:06d}.json")[:, :3]
        triangulated[frame] = _triangulated(folder, alignment, frame)
        scene = RayScene()
        scene.add(truth.vertices, truth.faces)
        row = {"subject": subject, "action": action, "frame": frame}
        row.update(_mask_scores(folder, capture_root, capture, frame))
        row.update(_depth_scores(folder, scene, alignment, frame))
        row.update(_scan_scores(folder, truth, scene, truth_cameras, alignment, frame, samples))
        row.update(_triangulation_scores(triangulated[frame], true_keypoints[frame]))
        aimed = capture_root / "gt" / "detector_keypoints3d" / f"{frame:06d}.json"
        if aimed.is_file():  # captures of the first releases have none: their detector aimed at the body's
            aimed_at = read_keypoints3d(aimed)[:, :3]
            row.update(_triangulation_scores(triangulated[frame], aimed_at, suffix="_to_detector"))
        row.update(_lited_scores(folder, truth, alignment, frame, samples))
        rows.append(row)
    table = pd.DataFrame(rows)
    fit_scores, jitter = _fit_scores(fit, lbs, capture_root, alignment, frames, triangulated, true_keypoints)
    table = table.merge(fit_scores, on="frame", how="left") if len(fit_scores) else table
    table = table.reindex(columns=FRAME_COLUMNS)
    action_row = {"subject": subject, "action": action, "frames": len(frames), **jitter}
    action_row["seconds_per_frame"] = _seconds_per_frame(results, subject, action, len(frames))
    return table, pd.DataFrame([action_row]).reindex(columns=ACTION_COLUMNS)


def _chunk_file(folder: Path, stage: str, name: str) -> Path | None:
    """The file `name` of the first chunk of `stage` that holds it, or None."""
    for chunk in sorted((folder / stage).glob("*")):
        if (chunk / name).exists():
            return chunk / name
    return None


def _mask_scores(folder: Path, capture_root: Path, capture, frame: int) -> dict:
    """Mean IoU of the segmentation's masks with the true ones, RGB and IR cameras apart."""
    scores = {}
    for role in ("rgb", "ir"):
        values = []
        for name in capture.rig.cameras_with_role(role):
            path = _chunk_file(folder, "segmentation", f"{role}/{name}/{frame:06d}.png")
            if path is None:
                continue
            ours = read_image(path)[..., 0] > 0.5
            truth = read_image(capture_root / "gt" / "masks" / name / f"{frame:06d}.png")[..., 0] > 0.5
            values.append(np.sum(ours & truth) / max(np.sum(ours | truth), 1))
        scores[f"{role}_iou"] = float(np.mean(values)) if values else np.nan
    return scores


def _depth_scores(folder: Path, scene: RayScene, alignment: Alignment, frame: int) -> dict:
    """Median depth error (mm) where both the stereo depth and the true surface are, and the fraction of the true
    surface's pixels that hold a depth, over every pair's rectified left view."""
    errors, valid, total = [], 0, 0
    for chunk in sorted((folder / "stereo").glob("*")):
        if not (chunk / "rectified.json").is_file():
            continue
        for name, camera in read_rectified_cameras(chunk).items():
            if not depth_path(chunk, name, frame).is_file():
                continue
            depth, _ = read_depth(chunk, name, frame)
            true_camera = alignment.camera(camera)
            origins, directions = camera_rays(true_camera)
            hits = scene.cast(origins, directions)
            true_depth = np.where(hits.hit, hits.distance * (directions @ true_camera.R[2]), 0.0)
            true_depth = true_depth.reshape(depth.shape)
            both = (depth > 0) & (true_depth > 0)
            errors.append(np.abs(depth[both] - true_depth[both]))
            valid, total = valid + both.sum(), total + (true_depth > 0).sum()
    if not errors:
        return {"depth_median_mm": np.nan, "depth_valid": np.nan}
    return {"depth_median_mm": float(np.median(np.concatenate(errors)) * 1000), "depth_valid": valid / max(total, 1)}


def _scan_scores(folder, truth: Mesh, scene, truth_cameras, alignment, frame: int, samples: int) -> dict:
    """Chamfer and F@5mm of the scan to the true surface, whole and over the part that an IR camera sees."""
    chunks = [chunk for chunk in sorted((folder / "scan").glob("*")) if has_scan(chunk, frame)]
    if not chunks:
        return dict.fromkeys(("scan_chamfer_mm", "scan_fscore_5mm", "scan_chamfer_seen_mm", "scan_fscore_5mm_seen"))
    scan = read_scan(chunks[0], frame)
    scan = Mesh(alignment.points(scan.vertices), scan.faces)
    points = sample_surface(truth, samples, np.random.default_rng(0))
    seen = np.zeros(len(points), dtype=bool)
    for camera in truth_cameras.values():
        if camera.role == "ir":
            seen |= seen_from(scene, camera.centre, points)
    whole = chamfer(scan, truth, samples=samples)
    visible = chamfer(scan, truth, samples=samples, truth_points=points[seen])
    return {
        "scan_chamfer_mm": whole["chamfer_mm"],
        "scan_fscore_5mm": whole["fscore_5mm"],
        "scan_chamfer_seen_mm": visible["chamfer_mm"],
        "scan_fscore_5mm_seen": visible["fscore_5mm"],
    }


_PARTS = {"body": BODY, "hands": np.r_[LEFT_HAND, RIGHT_HAND], "face": FACE}


def _triangulated(folder: Path, alignment: Alignment, frame: int) -> np.ndarray | None:
    """The triangulation's keypoints (118, 4) of `frame` in the truth's world (confidence 0: not found), or None."""
    path = _chunk_file(folder, "triangulation", f"{frame:06d}.json")
    if path is None:
        return None
    keypoints = read_keypoints3d(path)
    keypoints[:, :3] = alignment.points(keypoints[:, :3])
    return keypoints


def _triangulation_scores(ours: np.ndarray | None, truth: np.ndarray, suffix: str = "") -> dict:
    """Mean distance (mm) of the triangulated keypoints `ours` (118, 4) to the true ones (118, 3), per part, over the
    keypoints found: the body model's keypoints, or with suffix "_to_detector" those the simulated detector aims at
    (its own definition, off the body model's by its bias), which measure the triangulation alone."""
    if ours is None:
        return {f"triangulated_{part}{suffix}_mm": np.nan for part in _PARTS}
    error = np.linalg.norm(ours[:, :3] - truth, axis=1) * 1000
    found = ours[:, 3] > 0
    return {
        f"triangulated_{part}{suffix}_mm": float(error[rows][found[rows]].mean()) if found[rows].any() else np.nan
        for part, rows in _PARTS.items()
    }


def _lited_scores(folder: Path, truth: Mesh, alignment: Alignment, frame: int, samples: int) -> dict:
    """Lite-D's chamfer to the scan (as the stage reports it), to the true surface, and its flipped faces."""
    keys = ("lited_scan_mm", "lited_truth_mm", "face_flipped", "hands_flipped", "feet_flipped")
    chunks = [c for c in sorted((folder / "lited").glob("*")) if lited_paths(c, frame)[0].is_file()]
    if not chunks:
        return dict.fromkeys(keys)
    summary = pd.read_csv(chunks[0] / "summary.tsv", sep="\t").set_index("frame").loc[frame]
    mesh, _ = read_lited(chunks[0], frame)
    to_truth = chamfer(Mesh(alignment.points(mesh.vertices), mesh.faces), truth, samples=samples)
    return {
        "lited_scan_mm": float(summary.chamfer_mm),
        "lited_truth_mm": to_truth["chamfer_mm"],
        **{f"{area}_flipped": int(summary[f"{area}_flipped"]) for area in ("face", "hands", "feet")},
    }


def _fit_scores(fit, lbs: LBS, capture_root: Path, alignment: Alignment, frames, triangulated, true_keypoints):
    """Per frame: the fit's joint and vertex error and its keypoint error per part (mm); per action: the jitter of
    the fit's and the triangulated keypoints (mean |acceleration - the truth's|, mm per frame squared, over runs of
    three consecutive frames and the keypoints found in all of them) and the mean |acceleration| of the true
    keypoints there, the scale of the motion that the jitter is measured on. triangulated, true_keypoints: {frame:
    (118, 4) or None} and {frame: (118, 3)}, in the truth's world."""
    jitter = dict.fromkeys(("jitter_fit", "jitter_triangulated", "truth_acceleration"), np.nan)
    if fit is None:
        return pd.DataFrame(), jitter
    fitted = [frame for frame in frames if frame in set(np.asarray(fit.frames).tolist())]
    if not fitted:
        return pd.DataFrame(), jitter
    at = [fit.index(frame) for frame in fitted]
    tensor = lambda array: torch.tensor(np.asarray(array), dtype=torch.float64)  # noqa: E731
    ours = lbs(
        betas=tensor(np.repeat(fit.betas[None], len(at), 0)),
        expression=tensor(fit.expression[at]),
        pose=tensor(fit.pose[at]),
        translation=tensor(fit.transl[at]),
    )
    truth = true_body(lbs, capture_root, fitted)
    keypoints_truth = np.stack([true_keypoints[frame] for frame in fitted])
    joint = np.linalg.norm(alignment.points(ours.joints.numpy()) - truth.joints.numpy(), axis=-1).mean(1) * 1000
    vertex = np.linalg.norm(alignment.points(ours.vertices.numpy()) - truth.vertices.numpy(), axis=-1).mean(1) * 1000
    keypoints = alignment.points(np.asarray(fit.keypoints[at], dtype=np.float64))
    error = np.linalg.norm(keypoints - keypoints_truth, axis=-1) * 1000
    table = pd.DataFrame(
        {
            "frame": fitted,
            "fit_joint_mm": joint,
            "fit_vertex_mm": vertex,
            **{f"fit_{part}_mm": error[:, rows].mean(1) for part, rows in _PARTS.items()},
        }
    )
    missing = np.zeros((len(keypoints_truth[0]), 4))
    found = np.stack([missing if triangulated[frame] is None else triangulated[frame] for frame in fitted])
    jitter = keypoint_jitter(np.asarray(fitted), keypoints, found, keypoints_truth)
    return table, jitter


def keypoint_jitter(frames, fitted, triangulated, truth) -> dict:
    """Jitter (mm per frame squared) of the fitted (F, M, 3) and triangulated (F, M, 4: x, y, z, confidence)
    keypoints, metres, against the truth (F, M, 3): mean |acceleration - the truth's| over the runs of three
    consecutive frames in `frames` (F,) and the keypoints triangulated in all three, as `jitter_fit` and
    `jitter_triangulated`; `truth_acceleration`, the true keypoints' mean |acceleration| there. NaN without such a
    run."""
    middle = [k for k in range(1, len(frames) - 1) if frames[k - 1] == frames[k] - 1 and frames[k + 1] == frames[k] + 1]
    if not middle:
        return dict.fromkeys(("jitter_fit", "jitter_triangulated", "truth_acceleration"), np.nan)
    middle = np.asarray(middle)
    accel = lambda x: x[middle + 1] - 2 * x[middle] + x[middle - 1]  # noqa: E731
    found = (triangulated[..., 3] > 0)[np.r_[middle - 1, middle, middle + 1]].all(0)
    true_accel = accel(truth)
    fit_error = np.linalg.norm(accel(fitted) - true_accel, axis=-1)[:, found]
    triangulated_error = np.linalg.norm(accel(triangulated[..., :3]) - true_accel, axis=-1)[:, found]
    return {
        "jitter_fit": fit_error.mean() * 1000,
        "jitter_triangulated": triangulated_error.mean() * 1000,
        "truth_acceleration": np.linalg.norm(true_accel, axis=-1)[:, found].mean() * 1000,
    }


def _seconds_per_frame(results: Path, subject: str, action: str, frames: int) -> float:
    """Seconds of every per-frame stage of the action (its Snakemake benchmark files) per frame scored."""
    benchmarks = results / "benchmarks" / subject / action
    files = [path for stage in _CHUNK_STAGES for path in (benchmarks / stage).glob("*.tsv")]
    files += [benchmarks / f"{stage}.tsv" for stage in _ACTION_STAGES if (benchmarks / f"{stage}.tsv").is_file()]
    if not files or not frames:
        return np.nan
    return float(sum(pd.read_csv(path, sep="\t").s.iloc[0] for path in files) / frames)
