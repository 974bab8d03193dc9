"""The run's avatar tables (Tab. II and the Tab. III protocol of the paper, docs/avatar.md) from each subject's
evaluation TSVs (`smplxlite.avatar.evaluate`); reads tables only, so that its job does not import torch."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from smplxlite.avatar import MODES, AvatarError

if TYPE_CHECKING:
    import pandas


def avatar_tables(evaluation_dirs: dict, out_dir, ablation_dirs: dict | None = None) -> "pandas.DataFrame":
    """The run's avatar tables from each subject's evaluation folder ({subject: folder}): out_dir/avatar.tsv, one
    row per subject, mode, actions (train/test), lens and view split (train/holdout) with mean PSNR, SSIM, LPIPS and
    CD (mm) and the frame and view counts; out_dir/avatar.md, Tab. II (test actions: reconstruction, driving and the
    two references) and Tab. III (novel view: training actions from held-out cameras; novel pose: test actions),
    and, with ablation_dirs ({subject: {supervision: folder}}), out_dir/avatar_ablation.tsv and its table."""
    import pandas as pd

    from smplxlite.io.atomic import write_text_atomic
    from smplxlite.io.tables import read_summary

    rows, lines = [], []
    views_all, geometry_all = [], []
    for subject, folder in sorted(evaluation_dirs.items()):
        views = read_summary(folder, "avatar_views").assign(subject=subject)
        geometry = read_summary(folder, "avatar_geometry").assign(subject=subject)
        views_all.append(views)
        geometry_all.append(geometry)
    if not views_all:
        raise AvatarError("no avatar evaluation to tabulate: no subject has a training action")
    views, geometry = pd.concat(views_all), pd.concat(geometry_all)
    keys = ["subject", "mode", "actions"]
    cd = geometry.groupby(keys)["chamfer_mm"].mean()
    grouped = views.groupby([*keys, "lens", "split"])
    for key, group in grouped:
        rows.append(
            dict(zip([*keys, "lens", "split"], key))
            | {
                "psnr": group.psnr.mean(),
                "ssim": group.ssim.mean(),
                "lpips": group.lpips.mean(),
                "chamfer_mm": cd.get(key[:3], float("nan")),
                "frames": group.frame.nunique(),
                "views": len(group),
            }
        )
    table = pd.DataFrame(rows)
    out_dir = Path(out_dir)
    write_text_atomic(out_dir / "avatar.tsv", table.to_csv(sep="\t", index=False, na_rep=""))
    lines += _table_two(views, geometry) + [""] + _table_three(views, geometry)
    if ablation_dirs:
        ablation = _ablation_table(ablation_dirs)
        write_text_atomic(out_dir / "avatar_ablation.tsv", ablation.to_csv(sep="\t", index=False, na_rep=""))
        lines += [
            "",
            "Supervision ablation (reconstruction, test actions, every camera)",
            "",
            "| subject | supervision | PSNR | SSIM | CD (mm) |",
            "|---|---|---|---|---|",
        ]
        lines += [
            f"| {r.subject} | {r.supervision} | {r.psnr:.2f} | {r.ssim:.4f} | {r.chamfer_mm:.3f} |"
            for r in ablation.itertuples()
        ]
    write_text_atomic(out_dir / "avatar.md", "\n".join(lines) + "\n")
    return table


def _table_two(views, geometry) -> list[str]:
    test_views, test_geometry = views[views.actions == "test"], geometry[geometry.actions == "test"]
    lines = [
        "Tab. II: test actions, every camera (PSNR dB, SSIM, CD mm to the Lite-D fit)",
        "",
        "| subject | mode | PSNR | SSIM | CD |",
        "|---|---|---|---|---|",
    ]
    for subject in sorted(set(views.subject)):
        for mode in MODES:
            v = test_views[(test_views.subject == subject) & (test_views["mode"] == mode)]
            g = test_geometry[(test_geometry.subject == subject) & (test_geometry["mode"] == mode)]
            cells = [_number(v.psnr.mean(), 2), _number(v.ssim.mean(), 4), _number(g.chamfer_mm.mean(), 3)]
            lines.append(f"| {subject} | {mode} | " + " | ".join(cells) + " |")
    return lines


def _table_three(views, geometry) -> list[str]:
    lines = [
        "Tab. III protocol: novel view (training actions, held-out cameras) and novel pose (test actions, every "
        "camera); LPIPS n/a (no pretrained backbone offline)",
        "",
        "| mode | novel view PSNR | SSIM | LPIPS | CD | novel pose PSNR | SSIM | LPIPS | CD |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    novel_view = views[(views.actions == "train") & (views.split == "holdout")]
    novel_pose = views[views.actions == "test"]
    for mode in MODES:
        cells = []
        for subset, actions in ((novel_view, "train"), (novel_pose, "test")):
            v = subset[subset["mode"] == mode]
            g = geometry[(geometry["mode"] == mode) & (geometry.actions == actions)]
            cells += [_number(v.psnr.mean(), 2), _number(v.ssim.mean(), 4), "n/a", _number(g.chamfer_mm.mean(), 3)]
        lines.append(f"| {mode} | " + " | ".join(cells) + " |")
    return lines


def _ablation_table(ablation_dirs: dict) -> "pandas.DataFrame":
    import pandas as pd

    from smplxlite.io.tables import read_summary

    rows = []
    for subject, folders in sorted(ablation_dirs.items()):
        for supervision, folder in folders.items():
            views = read_summary(folder, "avatar_views")
            geometry = read_summary(folder, "avatar_geometry")
            views = views[(views.actions == "test") & (views["mode"] == "reconstruction")]
            geometry = geometry[(geometry.actions == "test") & (geometry["mode"] == "reconstruction")]
            rows.append(
                {
                    "subject": subject,
                    "supervision": supervision,
                    "psnr": views.psnr.mean(),
                    "ssim": views.ssim.mean(),
                    "chamfer_mm": geometry.chamfer_mm.mean(),
                }
            )
    return pd.DataFrame(rows)


def _number(value: float, digits: int) -> str:
    return "" if not np.isfinite(value) else f"{value:.{digits}f}"
