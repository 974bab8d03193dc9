"""The sweep: every subject (s01 to s05) x every one of the 15 actions through stages 0 to 10 on the demo rig, scored
against the synthetic truth (smplxlite.scoring). Prints one Markdown table per metric (subjects as rows, actions as
columns), writes the scores as TSV and a heat map of the metrics against their goals.

Each action's clip is the paper's length (`--clip` frames at 30 fps, so that consecutive frames are 33 ms apart as in
a capture), and the run takes `--frames` consecutive frames of it around the action's most extreme pose (the frame
whose joints turn farthest from the rest pose, summed over the joints below the root): the hardest frames of the
action and a window over which jitter is measured. Calibration runs once; the run is an ordinary Snakemake run in
`--workdir` (its own config and captures sheet, written here), so a second call resumes where the first stopped and
`--score-only` scores what is there (`--run-only` runs without scoring, for a sweep run in several calls). `--subjects`
and `--actions` choose the cells that a call runs (the sheet always holds all 75); every cell run through Lite-D is
scored. `--until body_fit` stops at the body fit (captures, 2D keypoints, triangulation and fit; no masks, depth or
scans) and scores the cells fitted. `--detector easy` generates the captures with the detector of the first releases
(config/detectors/easy.yaml) instead of the default one, for comparison; each detector needs its own working directory.

    python benchmarks/sweep.py [--workdir runs/sweep] [--subjects s01 s02] [--actions walking posing]
        [--frames 3] [--clip 200] [--cores 2] [--detector real|easy] [--score-only | --run-only]
        [--until lited|body_fit] [--picture docs/images/sweep.png]

Needs the anny body model in the working directory (the run converts it first). Run from the repository root.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from smplxlite.body.model import load_body_model
from smplxlite.scoring import score_action
from smplxlite.synthetic import ACTIONS, SyntheticSettings, capture_motion

REPO = Path(__file__).resolve().parents[1]
SUBJECTS = ("s01", "s02", "s03", "s04", "s05")
# the paper's split: 9 actions train the avatar, 6 test it (only the sheet needs it here)
TRAIN_ACTIONS = 9
# the stages that a sweep can stop after (`--until`)
STAGES = ("lited", "body_fit")
MODEL = Path("resources/body_models/anny/model.npz")
CALIBRATION = Path("results/calibration/sweep_calibration/cameras.json")

# the metrics of the tables and the heat map: (column, how a cell sums its frames, goal, what the goal is)
METRICS = (
    ("rgb_iou", "mean", None, "RGB mask IoU"),
    ("ir_iou", "mean", None, "IR mask IoU"),
    ("depth_median_mm", "mean", None, "median depth error, mm"),
    ("scan_chamfer_seen_mm", "mean", None, "scan chamfer to the seen truth, mm"),
    ("scan_fscore_5mm_seen", "mean", None, "scan F-score at 5 mm, seen truth"),
    ("scan_chamfer_mm", "mean", None, "scan chamfer to the whole truth, mm"),
    ("triangulated_body_mm", "mean", None, "triangulated body keypoints, mm"),
    ("triangulated_hands_mm", "mean", None, "triangulated hand keypoints, mm"),
    ("triangulated_face_mm", "mean", None, "triangulated face keypoints, mm"),
    ("triangulated_body_to_detector_mm", "mean", None, "triangulated body keypoints to the detector's own, mm"),
    ("fit_joint_mm", "mean", 20.0, "fit joints, mm (goal 20)"),
    ("fit_vertex_mm", "mean", 25.0, "fit vertices (PVE), mm (goal 25)"),
    ("fit_hands_mm", "mean", None, "fit hand keypoints, mm"),
    ("fit_face_ratio", "mean", 1.5, "fit face keypoints / triangulated (goal 1.5)"),
    ("jitter_ratio", "mean", 1.0, "fit jitter / triangulated jitter (goal below 1)"),
    ("lited_scan_mm", "mean", 3.5, "Lite-D chamfer to the scan, mm (goal 3.5: 1.5 x the demo's worst)"),
    ("lited_truth_mm", "mean", None, "Lite-D chamfer to the truth, mm"),
    ("flipped", "sum", 0, "flipped faces in face, hands and feet (goal 0)"),
    ("seconds_per_frame", "mean", None, "seconds per frame, stages 2 to 10"),
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--workdir", type=Path, default=Path("runs/sweep"))
    parser.add_argument("--subjects", nargs="+", default=list(SUBJECTS))
    parser.add_argument("--actions", nargs="+", default=list(ACTIONS))
    parser.add_argument("--frames", type=int, default=3)
    parser.add_argument("--clip", type=int, default=200)
    parser.add_argument("--cores", type=int, default=2)
    parser.add_argument(
        "--detector",
        choices=("real", "easy"),
        default="real",
        help="the simulated detector: the default (as hard as a real one) or config/detectors/easy.yaml; "
        "give each its own --workdir",
    )
    parser.add_argument("--score-only", action="store_true", help="score the cells run so far, run nothing")
    parser.add_argument("--run-only", action="store_true", help="run the chosen cells, score nothing")
    parser.add_argument("--picture", type=Path, default=None, help="heat map PNG (default: <workdir>/sweep.png)")
    parser.add_argument(
        "--until",
        choices=STAGES,
        default="lited",
        help="the last stage to run: body_fit runs and scores the fits alone, without masks, depth or scans",
    )
    arguments = parser.parse_args()
    workdir = arguments.workdir.resolve()
    workdir.mkdir(parents=True, exist_ok=True)
    config = _write_config(workdir, arguments.clip, arguments.frames, arguments.detector)
    if not (workdir / MODEL).is_file():
        # the windows come from the body model's motion: a first sheet lets the workflow make the model
        _write_sheet(workdir, config, arguments.frames, body=None)
        _snakemake(workdir, arguments.cores, str(MODEL))
    sheet = _write_sheet(workdir, config, arguments.frames, body=load_body_model(workdir / MODEL))
    if not arguments.score_only:
        chosen = sheet[sheet.subject.isin(arguments.subjects) & sheet.action.isin(arguments.actions)]
        targets = [_target(row, arguments.until) for row in chosen.itertuples()]
        started = time.perf_counter()
        _snakemake(workdir, arguments.cores, "--keep-going", *targets)
        _add_seconds(workdir, time.perf_counter() - started)
    if arguments.run_only:
        return
    frames, actions = _score(workdir, sheet, arguments.until)
    frames.to_csv(workdir / "scores_frames.tsv", sep="\t", index=False)
    actions.to_csv(workdir / "scores_actions.tsv", sep="\t", index=False)
    cells = _cells(frames, actions)
    cells.to_csv(workdir / "scores_cells.tsv", sep="\t", index=False)
    seconds = float((workdir / "run_seconds.txt").read_text()) if (workdir / "run_seconds.txt").is_file() else np.nan
    print(f"sweep: {len(cells)} cells, {len(frames)} frames; run {seconds / 3600:.2f} h on {arguments.cores} cores\n")
    for column, _, goal, title in METRICS:
        print(_markdown(cells, column, title, goal), "\n")
    _heat_map(cells, arguments.picture or workdir / "sweep.png")


def _write_config(workdir: Path, clip: int, frames: int, detector: str) -> dict:
    """The run's config: the demo rig, the `detector` ("real": the default, "easy": config/detectors/easy.yaml),
    clips of `clip` frames, one chunk per capture."""
    config = {
        "captures": "captures.tsv",
        "frames_per_job": frames,
        "synthetic": {"preset": "demo", "root": "resources/captures/sweep", "overrides": {"frames_per_action": clip}},
    }
    if detector == "easy":
        easy = yaml.safe_load((REPO / "config" / "detectors" / "easy.yaml").read_text())
        config["synthetic"]["detector"] = easy["synthetic"]["detector"]
    (workdir / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    return config


def extreme_window(settings: SyntheticSettings, body, subject: str, action: str, clip: int, frames: int) -> int:
    """The first frame of the `frames` consecutive frames centred on the clip's most extreme pose: the frame whose
    joints below the root turn farthest from the rest pose, summed."""
    rotations = capture_motion(settings, body, subject, action, clip).rotations[:, 1:]
    cosine = np.clip((np.trace(rotations, axis1=-2, axis2=-1) - 1) / 2, -1.0, 1.0)
    extreme = int(np.argmax(np.arccos(cosine).sum(1)))
    return int(np.clip(extreme - frames // 2, 0, clip - frames))


def _write_sheet(workdir: Path, config: dict, frames: int, body) -> pd.DataFrame:
    """The captures sheet of every subject and action, whichever of them a call runs: the sweep's definition (each
    window around its action's most extreme pose; from frame 0 where `body`, the body model, is None)."""
    settings = SyntheticSettings.from_config(config["synthetic"], seed=0)
    root = config["synthetic"]["root"]
    rows = []
    for subject in SUBJECTS:
        for action in ACTIONS:
            clip = settings.preset.frames_per_action
            first = 0 if body is None else extreme_window(settings, body, subject, action, clip, frames)
            split = "train" if ACTIONS.index(action) < TRAIN_ACTIONS else "test"
            capture = f"{root}/{subject}/{action}"
            rows.append((subject, action, capture, f"{root}/calibration", first, first + frames - 1, split))
    columns = ["subject", "action", "capture", "calibration", "first_frame", "last_frame", "split"]
    sheet = pd.DataFrame(rows, columns=columns)
    sheet.to_csv(workdir / "captures.tsv", sep="\t", index=False)
    return sheet


def _target(row, until: str) -> str:
    """The output that runs a captures sheet row through the stage `until`."""
    folder = f"results/{row.subject}/{row.action}"
    return f"{folder}/body_fit" if until == "body_fit" else f"{folder}/lited/{row.first_frame:06d}"


def _snakemake(workdir: Path, cores: int, *arguments: str) -> None:
    command = [sys.executable, "-m", "snakemake", "-s", str(REPO / "Snakefile"), "-d", str(workdir)]
    command += ["--configfile", str(workdir / "config.yaml"), "--cores", str(cores), "--rerun-incomplete"]
    print("$", " ".join(command + list(arguments)), file=sys.stderr, flush=True)
    subprocess.run(command + list(arguments), check=False)


def _add_seconds(workdir: Path, seconds: float) -> None:
    """Add `seconds` to the run's total (a resumed sweep adds each call's)."""
    path = workdir / "run_seconds.txt"
    total = float(path.read_text()) if path.is_file() else 0.0
    path.write_text(f"{total + seconds:.1f}\n")


def _score(workdir: Path, sheet: pd.DataFrame, until: str) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The frame and action scores of the cells run through the stage `until`."""
    body = load_body_model(workdir / MODEL)
    frames, actions = [], []
    for row in sheet.itertuples():
        capture = workdir / row.capture
        if not (workdir / "results" / row.subject / row.action / until).is_dir():
            print(f"{row.subject}/{row.action}: not run through {until} yet", file=sys.stderr)
            continue
        scored = score_action(
            workdir / "results", capture, workdir / CALIBRATION, body, list(range(row.first_frame, row.last_frame + 1))
        )
        frames.append(scored[0])
        actions.append(scored[1])
        print(f"scored {row.subject}/{row.action}", file=sys.stderr, flush=True)
    return pd.concat(frames, ignore_index=True), pd.concat(actions, ignore_index=True)


def _cells(frames: pd.DataFrame, actions: pd.DataFrame) -> pd.DataFrame:
    """One row per (subject, action): each metric summed over the cell's frames as METRICS says."""
    frames = frames.assign(
        fit_face_ratio=frames.fit_face_mm / frames.triangulated_face_mm,
        flipped=frames[["face_flipped", "hands_flipped", "feet_flipped"]].sum(axis=1, min_count=1),
    )
    rules = {column: how for column, how, _, _ in METRICS if column in frames}
    cells = frames.groupby(["subject", "action"], sort=False).agg(rules).reset_index()
    actions = actions.assign(jitter_ratio=actions.jitter_fit / actions.jitter_triangulated)
    keep = ["subject", "action", "jitter_fit", "jitter_triangulated", "jitter_ratio", "truth_acceleration"]
    return cells.merge(actions[keep + ["seconds_per_frame"]], on=["subject", "action"], how="left")


def _grid(cells: pd.DataFrame, column: str) -> pd.DataFrame:
    """`column` of the cells with subjects as rows and actions as columns, the actions in the paper's order."""
    table = cells.pivot(index="subject", columns="action", values=column)
    return table.reindex(columns=[action for action in ACTIONS if action in table.columns])


def _markdown(cells: pd.DataFrame, column: str, title: str, goal) -> str:
    table = _grid(cells, column)
    digits = 0 if column == "flipped" else 3 if table.abs().max().max() < 2 else 1
    lines = [f"**{title}**", "", "| subject | " + " | ".join(table.columns) + " |"]
    lines.append("|---" * (len(table.columns) + 1) + "|")
    for subject, values in table.iterrows():
        cells_text = [_cell(value, digits, goal, column) for value in values]
        lines.append(f"| {subject} | " + " | ".join(cells_text) + " |")
    return "\n".join(lines)


def _cell(value: float, digits: int, goal, column: str) -> str:
    """A table cell, in bold where it misses its goal."""
    if not np.isfinite(value):
        return "-"
    text = f"{value:.{digits}f}"
    missed = goal is not None and (value > goal if column != "jitter_ratio" else value >= goal)
    return f"**{text}**" if missed else text


def _heat_map(cells: pd.DataFrame, path: Path) -> None:
    """The metrics with goals as subject x action maps of value / goal (red past 1), flips as counts."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shown = [(column, goal, title) for column, _, goal, title in METRICS if goal is not None]
    rows = cells.subject.nunique()
    figure, axes = plt.subplots(len(shown), 1, figsize=(12, (1.4 + 0.3 * rows) * len(shown)), constrained_layout=True)
    for axis, (column, goal, title) in zip(axes, shown):
        table = _grid(cells, column)
        values = table.to_numpy(dtype=float)
        shown_values = values if goal == 0 else values / goal
        image = axis.imshow(
            shown_values, cmap="RdYlGn_r", vmin=0, vmax=2 if goal else max(1, np.nanmax(values)), aspect="auto"
        )
        axis.set_xticks(range(len(table.columns)), table.columns, rotation=30, ha="right", fontsize=8)
        axis.set_yticks(range(len(table.index)), table.index, fontsize=8)
        axis.set_title(title, fontsize=9)
        for (i, j), value in np.ndenumerate(values):
            if np.isfinite(value):
                axis.text(j, i, f"{value:.0f}" if goal == 0 else f"{value:.2g}", ha="center", va="center", fontsize=7)
        figure.colorbar(image, ax=axis, shrink=0.8, label="count" if goal == 0 else "value / goal")
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    print(f"heat map: {path}", file=sys.stderr)


if __name__ == "__main__":
    main()
