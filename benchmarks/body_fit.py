"""Body fit accuracy against the ground-truth body parameters, jitter, and seconds per frame. Prints TSV rows.

- `demo`: each demo capture's simulated detections, triangulated (Algorithm 1) with the true cameras and with the
  ChArUco calibration (its world aligned to the truth's through the camera centres), then fitted; mean joint error,
  mean vertex error of the body (PVE) and keypoint error per part, in mm, and jitter (mean |acceleration - the
  truth's| of the keypoints, mm per frame squared) of the fit vs the triangulated keypoints. Needs `make demo`.
- `sequence`: speed and jitter on a longer clip: walking over `--frames` frames (the synthetic motion),
  detected in 10 ring views with 1.5 px noise and 2 % outliers, triangulated and fitted (3D and 2D terms).

    python benchmarks/body_fit.py [--frames 60] [--demo resources/captures/demo]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from smplxlite.body.keypoints import BODY, FACE, LEFT_HAND, RIGHT_HAND
from smplxlite.body.lbs import LBS
from smplxlite.body.model import load_body_model
from smplxlite.body_fit.fit import BodyFitSettings, fit_sequence
from smplxlite.io.cameras import read_cameras_json
from smplxlite.io.keypoints import read_keypoints3d
from smplxlite.scoring import Alignment, keypoint_jitter, true_body, world_alignment
from smplxlite.testing import camera_ring as ring
from smplxlite.testing import observe_points as observe
from smplxlite.triangulation import TriangulationSettings, read_views, triangulate

IDENTITY = Alignment(np.eye(3), np.zeros(3))
COLUMNS = (
    "scenario",
    "capture",
    "cameras",
    "frames",
    "seconds_per_frame",
    "joint_mm",
    "vertex_mm",
    "body_mm",
    "hands_mm",
    "face_mm",
    "jitter_fit",
    "jitter_triangulated",
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--demo", default="resources/captures/demo")
    parser.add_argument("--model", default="resources/body_models/anny/model.npz")
    parser.add_argument("--calibration", default="results/calibration/demo_calibration/cameras.json")
    arguments = parser.parse_args()
    torch.set_num_threads(2)
    model = load_body_model(arguments.model)
    lbs = LBS(model, torch.float64)
    print("\t".join(COLUMNS))
    for capture in sorted(path.parent for path in Path(arguments.demo).glob("*/*/annots")):
        frames = sorted(int(path.stem) for path in (capture / "gt" / "body").glob("*.json"))
        names, views = read_views([capture / "annots"], frames)
        truth = true_body(lbs, capture, frames)
        keypoints_truth = np.stack(
            [read_keypoints3d(capture / "gt" / "keypoints3d" / f"{f:06d}.json")[:, :3] for f in frames]
        )
        true_cameras = read_cameras_json(capture / "gt" / "cameras.json")
        sources = {"true_cameras": (true_cameras, IDENTITY)}
        if Path(arguments.calibration).is_file():
            calibrated = read_cameras_json(arguments.calibration)
            sources["charuco_calibration"] = (calibrated, world_alignment(calibrated, true_cameras))
        for label, (cameras, to_truth) in sources.items():
            chosen = [cameras[name] for name in names]
            triangulated = triangulate(views, chosen, TriangulationSettings()).points
            started = time.perf_counter()
            fit = fit_sequence(model, triangulated, BodyFitSettings(), views, chosen)
            seconds = time.perf_counter() - started
            _row(
                "demo",
                f"{capture.parent.name}/{capture.name}:{label}",
                len(names),
                lbs,
                fit,
                truth,
                keypoints_truth,
                triangulated,
                seconds,
                to_truth,
            )
    _sequence(model, lbs, arguments.frames)


def _sequence(model, lbs, frames: int) -> None:
    from smplxlite.synthetic.motion import action_motion
    from smplxlite.synthetic.subjects import subject

    betas = subject("s02").betas(model.num_shape)
    rest = lbs(betas=torch.tensor(betas[None]))
    joints_rest = model.J_regressor @ rest.v_shaped[0].numpy()
    motion = action_motion(
        "walking",
        model.joint_names,
        joints_rest,
        model.meta.get("expression_components", []),
        frames,
        np.random.default_rng(0),
    )
    lift = -float(rest.v_shaped[0, :, 1].min())  # feet on the floor, as the generator stands its subjects
    output = lbs(
        betas=torch.tensor(np.repeat(betas[None], frames, 0)),
        expression=torch.tensor(motion.expression),
        pose=torch.tensor(motion.rotations),
        translation=torch.tensor(motion.translation + [0.0, lift, 0.0]),
    )
    keypoints = lbs.keypoints(output).numpy()
    cameras = ring(10)
    views, _ = observe(cameras, keypoints, noise=1.5, outliers=0.02, dropout=0.03, seed=3)
    triangulated = triangulate(views, cameras, TriangulationSettings()).points
    started = time.perf_counter()
    fit = fit_sequence(model, triangulated, BodyFitSettings(), views, cameras)
    seconds = time.perf_counter() - started
    _row(
        "sequence",
        f"walking {frames} frames",
        len(cameras),
        lbs,
        fit,
        output,
        keypoints,
        triangulated,
        seconds,
        IDENTITY,
    )


def _row(scenario, name, cameras, lbs, fit, truth, keypoints_truth, triangulated, seconds, to_truth) -> None:
    frames = len(fit.pose)
    tensor = lambda array: torch.tensor(np.asarray(array), dtype=torch.float64)  # noqa: E731
    ours = lbs(
        betas=tensor(np.repeat(fit.betas[None], frames, 0)),
        expression=tensor(fit.expression),
        pose=tensor(fit.pose),
        translation=tensor(fit.translation),
    )
    move = to_truth.points
    joint = np.linalg.norm(move(ours.joints.numpy()) - truth.joints.numpy(), axis=-1).mean() * 1000
    vertex = np.linalg.norm(move(ours.vertices.numpy()) - truth.vertices.numpy(), axis=-1).mean() * 1000
    error = np.linalg.norm(move(fit.keypoints) - keypoints_truth, axis=-1) * 1000
    triangulated = np.concatenate([move(triangulated[..., :3]), triangulated[..., 3:]], axis=-1)
    jitter = keypoint_jitter(np.arange(frames), move(fit.keypoints), triangulated, keypoints_truth)
    values = [
        scenario,
        name,
        cameras,
        frames,
        f"{seconds / frames:.3f}",
        f"{joint:.2f}",
        f"{vertex:.2f}",
        f"{error[:, BODY].mean():.2f}",
        f"{error[:, np.r_[LEFT_HAND, RIGHT_HAND]].mean():.2f}",
        f"{error[:, FACE].mean():.2f}",
        f"{jitter['jitter_fit']:.2f}",
        f"{jitter['jitter_triangulated']:.2f}",
    ]
    print("\t".join(map(str, values)), flush=True)


if __name__ == "__main__":
    main()
