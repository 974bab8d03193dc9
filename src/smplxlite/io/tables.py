"""The stages' tables: one writer and one reader for every `summary.tsv` (and the body fit's `stages.tsv`), with
the columns of each fixed here, in their order.

Tab-separated UTF-8 with a header row, one row per frame (per view and frame for the segmentation, per stage for
`stages.tsv`); numbers as Python writes them (full precision), booleans `True` / `False`, a missing value (a frame
that has none, e.g. the chamfer distance of a frame without a scan) as an empty field. Distances in the column's
unit (`_mm`: millimetres, `_px`: pixels, `_cm2`: square centimetres), times in seconds (`_s`, `seconds`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from smplxlite.errors import SmplxliteError
from smplxlite.io.atomic import write_text_atomic

if TYPE_CHECKING:
    import pandas

_PARTS = ("face", "hands", "feet", "body")
# what the texture stages measure per frame: seconds per step, the photometric loss (mean squared colour error) at
# the first and last refinement step, PSNR (dB) and SSIM of the refined texture on training and held-out views and
# of the blended one on training views, and how far the refinement moved the vertices
_TEXTURE_COLUMNS = (
    "iterations",
    "blend_s",
    "refine_s",
    "seconds",
    "photometric_start",
    "photometric",
    "train_psnr_blend",
    "train_psnr",
    "train_ssim",
    "holdout_psnr",
    "holdout_ssim",
    "mean_move_mm",
    "max_move_mm",
)


@dataclass(frozen=True)
class Table:
    """A table's file name in its stage's folder, its columns in order and those that hold text."""

    file: str
    columns: tuple[str, ...]
    text: tuple[str, ...] = ()


TABLES = {
    "segmentation": Table("summary.tsv", ("role", "camera", "frame", "foreground", "empty"), ("role", "camera")),
    "scan": Table(
        "summary.tsv",
        (
            "frame",
            "points",
            "vertices",
            "faces",
            "holes",
            "largest_hole_mm",
            "holes_over_max",
            "dropped_components",
            "dropped_area_cm2",
            "status",
        ),
        ("status",),
    ),
    "triangulation": Table(
        "summary.tsv",
        (
            "frame",
            "body_found",
            "left_hand_found",
            "right_hand_found",
            "face_found",
            "mean_inlier_views",
            "mean_error_px",
            "hypotheses",
        ),
    ),
    "body_fit": Table(
        "summary.tsv",
        (
            "frame",
            "body_keypoints",
            "body_distance_mm",
            "body_dropped",
            "hands_keypoints",
            "hands_distance_mm",
            "hands_dropped",
            "face_keypoints",
            "face_distance_mm",
            "face_dropped",
        ),
    ),
    "body_fit_stages": Table("stages.tsv", ("stage", "start", "end", "evaluations", "seconds"), ("stage",)),
    "lited": Table(
        "summary.tsv",
        (
            "frame",
            "fitted",
            "chamfer_mm",
            "accuracy_mm",
            "completeness_mm",
            "fscore_5mm",
            "start_chamfer_mm",
            "matched",
            "stage1_s",
            "stage2_s",
            *(f"{part}_{what}" for part in _PARTS for what in ("flipped", "distortion")),
        ),
    ),
    "scan_texture": Table(
        "summary.tsv",
        ("frame", "textured", "atlas", "atlas_s", *_TEXTURE_COLUMNS),
        ("atlas",),
    ),
    "lited_texture": Table("summary.tsv", ("frame", "textured", *_TEXTURE_COLUMNS)),
    "evaluation_views": Table(
        "views.tsv", ("frame", "model", "camera", "lens", "split", "psnr", "ssim"), ("model", "camera", "lens", "split")
    ),
    "evaluation_geometry": Table("geometry.tsv", ("frame", "chamfer_mm", "accuracy_mm", "completeness_mm")),
    # stage 13: per training step the weighted terms' raw values (kl: with free bits and warm-up, kl_raw: without;
    # image and mask empty under texture supervision), per epoch and latent dimension the posterior's statistics
    "avatar_training": Table(
        "training.tsv",
        (
            "step",
            "epoch",
            "lr",
            "loss",
            "geometry",
            "laplacian",
            "texture",
            "kl",
            "kl_raw",
            "image",
            "mask",
            "grad_norm",
            "seconds",
        ),
    ),
    "avatar_latent": Table("latent.tsv", ("epoch", "dimension", "kl", "mu_variance", "active")),
    # per frame, mode and camera (views) and per frame and mode (geometry); actions: the frame's split in captures.tsv
    "avatar_views": Table(
        "views.tsv",
        ("action", "actions", "frame", "mode", "camera", "lens", "split", "psnr", "ssim", "lpips"),
        ("action", "actions", "mode", "camera", "lens", "split"),
    ),
    "avatar_geometry": Table(
        "geometry.tsv", ("action", "actions", "frame", "mode", "chamfer_mm"), ("action", "actions", "mode")
    ),
}


class TableFileError(SmplxliteError):
    """A table is missing, unreadable or lacks columns of its contract; the message names the file."""


def summary_path(folder: str | os.PathLike, table: str) -> Path:
    """The file of `table` (a key of TABLES) in its stage's output folder."""
    return Path(folder) / _table(table).file


def write_summary(folder: str | os.PathLike, table: str, rows) -> "pandas.DataFrame":
    """Write `rows` (dicts or a DataFrame) as `table` (a key of TABLES) into folder, atomically, with the table's
    columns in their order; a column a row lacks is written empty, a column outside the table is an error.
    Returns the table as written."""
    import pandas as pd

    spec, path = _table(table), summary_path(folder, table)
    frame = rows.copy() if isinstance(rows, pd.DataFrame) else pd.DataFrame(list(rows))
    extra = [column for column in frame.columns if column not in spec.columns]
    if extra:
        raise TableFileError(f"{path}: columns {', '.join(map(str, extra))} are not in the {table} table")
    frame = frame.reindex(columns=list(spec.columns))
    for column in spec.text:  # a missing text value is an empty field, read back as ''
        frame[column] = frame[column].astype(object).where(frame[column].notna(), "")
    write_text_atomic(path, frame.to_csv(sep="\t", index=False))
    return frame


def read_summary(folder: str | os.PathLike, table: str) -> "pandas.DataFrame":
    """Read `table` (a key of TABLES) from folder: every column of the table, text columns as text (a camera
    named 001 stays '001', an empty one ''), other empty fields as NaN."""
    import pandas as pd

    spec, path = _table(table), summary_path(folder, table)
    if not path.is_file():
        raise TableFileError(f"{path}: {table} table not found")
    try:
        frame = pd.read_csv(
            path,
            sep="\t",
            dtype={column: str for column in spec.text},
            keep_default_na=False,
            na_values={column: [""] for column in spec.columns if column not in spec.text},
        )
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as error:
        raise TableFileError(f"{path}: not a readable table: {error}") from error
    missing = [column for column in spec.columns if column not in frame.columns]
    if missing:
        raise TableFileError(f"{path}: the {table} table lacks columns {', '.join(missing)}")
    return frame[list(spec.columns)]


def _table(table: str) -> Table:
    if table not in TABLES:
        raise TableFileError(f"unknown table '{table}' (known: {', '.join(TABLES)})")
    return TABLES[table]
