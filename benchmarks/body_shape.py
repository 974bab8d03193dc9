"""Where a fitted body shape's error comes from: each subject's shape fitted to the same frames of its training
actions from three sources, and its rest-pose vertices scored against the true shape's. Prints TSV rows.

The sources, for the frames that the sweep triangulated (`benchmarks/sweep.py`, its working directory):

- `triangulation`: the run's own 3D keypoints (results/<subject>/<action>/triangulation/), with its 2D keypoints
  (keypoints2d/) and calibration in the refine stage, as the pipeline's fits use them;
- `detector_points`: the points that the simulated detector aims at (gt/detector_keypoints3d/), noise-free: what
  the detector's own keypoint definition alone costs the shape (docs/synthetic.md: each body keypoint sits a fixed
  offset, RMS 2 cm, from the body model's, in the frame of its joint);
- `model_keypoints`: the body model's keypoints of the true body (gt/keypoints3d/): the fit with nothing to bridge.

Each source is fitted per training action (`fit_sequence` on the action's frames, every stage) and pooled over all
of them (one fit, one shape; the smoothness term within each action). Rows also give the mean of the per-action
shapes, which `body_fit.subject_shape` holds (`fit_subject_shape`). `rest_mm`: mean distance of the rest-pose vertices
to the true shape's; `height_mm`: the rest mesh's height minus the truth's.

    python benchmarks/body_shape.py [--workdir runs/sweep] [--subjects s03 s05]
        [--sources triangulation detector_points model_keypoints]

Run from the repository root after the sweep has triangulated the subjects' training actions.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from sweep import CALIBRATION, MODEL  # the sweep's working directory is the one read here

from smplxlite.body.lbs import LBS
from smplxlite.body.model import load_body_model
from smplxlite.body_fit.fit import BodyFitSettings, fit_sequence, read_fit_views
from smplxlite.io.keypoints import read_keypoints3d, read_smpl

# where each source keeps a frame's 3D keypoints: (the results or the capture, the folder below it)
SOURCES = {
    "triangulation": ("results", "triangulation"),
    "detector_points": ("capture", "gt/detector_keypoints3d"),
    "model_keypoints": ("capture", "gt/keypoints3d"),
}
COLUMNS = ("subject", "source", "frames_of", "frames", "rest_mm", "height_mm", "seconds", "betas")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--workdir", type=Path, default=Path("runs/sweep"))
    parser.add_argument("--subjects", nargs="+", default=None, help="default: every subject triangulated")
    parser.add_argument("--sources", nargs="+", default=list(SOURCES), choices=list(SOURCES))
    parser.add_argument("--threads", type=int, default=2)
    arguments = parser.parse_args()
    torch.set_num_threads(arguments.threads)
    workdir = arguments.workdir
    sheet = pd.read_csv(workdir / "captures.tsv", sep="\t")
    sheet = sheet[sheet["split"] == "train"]
    model = load_body_model(workdir / MODEL)
    lbs = LBS(model, torch.float64)
    settings = BodyFitSettings()
    print("\t".join(COLUMNS), flush=True)
    for subject, rows in sheet.groupby("subject", sort=True):
        if arguments.subjects and subject not in arguments.subjects:
            continue
        frames = {row.action: _triangulated_frames(workdir, subject, row.action) for row in rows.itertuples()}
        frames = {action: found for action, found in frames.items() if found}
        if not frames:
            continue
        captures = {row.action: workdir / row.capture for row in rows.itertuples()}
        first = next(iter(frames))
        truth = read_smpl(captures[first] / "gt" / "body" / f"{frames[first][0]:06d}.json").shapes.reshape(-1)
        true_rest = _rest(lbs, truth)
        for source in arguments.sources:
            place, folder = SOURCES[source]
            keypoints = {
                action: np.stack(
                    [
                        read_keypoints3d(_keypoint_file(workdir, subject, action, captures[action], place, folder, f))
                        for f in found
                    ]
                )
                for action, found in frames.items()
            }
            views = {action: (None, None, None) for action in keypoints}
            if source == "triangulation":
                views = {action: _views(workdir, subject, action, found) for action, found in frames.items()}
            shapes = []
            for action, points in keypoints.items():
                started = time.perf_counter()
                betas = fit_sequence(model, points, settings, *views[action][1:]).betas
                shapes.append(betas)
                _print(subject, source, action, len(points), lbs, betas, true_rest, time.perf_counter() - started)
            _print(subject, source, "mean of the actions", sum(map(len, keypoints.values())), lbs,
                   np.mean(shapes, axis=0), true_rest, 0.0)  # fmt: skip
            started = time.perf_counter()
            segments = np.concatenate([np.full(len(points), index) for index, points in enumerate(keypoints.values())])
            pooled_views = (None, None)
            if source == "triangulation":  # one calibration, the sweep's: the cameras that every action has
                names = sorted(set.intersection(*(set(of) for of, _, _ in views.values())))
                first_names, _, first_cameras = next(iter(views.values()))
                pooled_views = (
                    np.concatenate([found[:, [of.index(name) for name in names]] for of, found, _ in views.values()]),
                    [first_cameras[first_names.index(name)] for name in names],
                )
            everything = np.concatenate(list(keypoints.values()))
            pooled = fit_sequence(model, everything, settings, *pooled_views, segments=segments).betas
            _print(subject, source, "pooled", len(segments), lbs, pooled, true_rest, time.perf_counter() - started)


def _triangulated_frames(workdir: Path, subject: str, action: str) -> list[int]:
    folder = workdir / "results" / subject / action / "triangulation"
    return sorted(int(path.stem) for path in folder.glob("*/[0-9]*.json"))


def _views(workdir: Path, subject: str, action: str, frames: list[int]):
    """The action's camera names (C), 2D keypoints (F, C, 118, 3) of `frames` and the sweep calibration's cameras
    (C) that saw them (`read_fit_views`)."""
    folders = sorted((workdir / "results" / subject / action / "keypoints2d").glob("*"))
    return read_fit_views(folders, frames, workdir / CALIBRATION)


def _keypoint_file(workdir, subject, action, capture, place, folder, frame) -> Path:
    if place == "capture":
        return capture / folder / f"{frame:06d}.json"
    found = sorted((workdir / "results" / subject / action / folder).glob(f"*/{frame:06d}.json"))
    return found[0]


def _rest(lbs: LBS, betas: np.ndarray) -> np.ndarray:
    """(N, 3) rest-pose vertices of the shape `betas` (B,)."""
    return lbs(betas=torch.as_tensor(np.asarray(betas, dtype=np.float64))[None]).v_shaped[0].numpy()


def _print(subject, source, frames_of, count, lbs, betas, true_rest, seconds) -> None:
    rest = _rest(lbs, betas)
    distance = 1000 * np.linalg.norm(rest - true_rest, axis=1).mean()
    height = 1000 * (np.ptp(rest[:, 1]) - np.ptp(true_rest[:, 1]))
    shape = " ".join(f"{value:.2f}" for value in betas)
    row = (subject, source, frames_of, count, f"{distance:.1f}", f"{height:+.1f}", f"{seconds:.1f}", shape)
    print("\t".join(map(str, row)), flush=True)


if __name__ == "__main__":
    main()
