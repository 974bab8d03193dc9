"""Print where a run left its outputs: `python -m smplxlite.workflow.summary [working directory]`."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from smplxlite.io.tables import read_summary, summary_path


def summarise(root: Path) -> list[str]:
    """Lines naming the body models, per-capture results, report and logs found under `root`."""
    lines = [f"Outputs under {root.resolve()}:"]
    for model in sorted(root.glob("resources/body_models/*/model.npz")):
        lines.append(f"  body model       {model}")
        report = model.with_name("conversion.json")
        if report.is_file():
            lines.append(f"  conversion       {report}: {_conversion_line(report)}")
    for calibration in sorted(root.glob("resources/captures/*/calibration/rig.yaml")):
        lines.append(f"  calibration      {calibration.parent}")
    for capture in sorted(root.glob("resources/captures/*/*/*/rig.yaml")):
        sheet = capture.with_name("contact_sheet.png")
        lines.append(f"  capture          {capture.parent}" + (f" (look: {sheet})" if sheet.is_file() else ""))
    for report in sorted(root.glob("results/calibration/*/report.json")):
        lines.append(f"  calibrated       {report.parent}: {_calibration_line(report)}")
    for results in sorted(
        path
        for path in root.glob("results/*/*")
        if path.is_dir() and path.parent.name not in ("benchmarks", "calibration")
    ):
        stages = sorted(child.name for child in results.iterdir() if child.is_dir())
        lines.append(f"  results          {results}: {', '.join(stages)}")
        fit = results / "body_fit"
        if summary_path(fit, "body_fit").is_file():
            lines.append(f"  body fit         {fit}: {_fit_line(fit)}")
        lited = sorted(path.parent for path in (results / "lited").glob(f"*/{summary_path('', 'lited')}"))
        if lited:
            lines.append(f"  Lite-D           {results / 'lited'}: {_lited_line(lited)}")
        for stage, label in (("scan_textured", "textured scans  "), ("lited_textured", "Lite-D textures ")):
            table = "scan_texture" if stage == "scan_textured" else "lited_texture"
            folders = sorted(path.parent for path in (results / stage).glob(f"*/{summary_path('', table)}"))
            if folders:
                lines.append(f"  {label} {results / stage}: {_texture_line(folders, table)}")
    for mean in sorted(root.glob("results/*/avatar_data/mean_texture.png")):
        lines.append(f"  mean texture     {mean} (valid texels: {mean.with_name('uv_mask.png')})")
    evaluation = root / "results" / "evaluation" / "dataset.md"
    if evaluation.is_file():
        lines.append(f"  evaluation       {evaluation.parent} (subjects.tsv, actions.tsv, frames.tsv):")
        lines += ["", *evaluation.read_text().splitlines(), ""]
    for model in sorted(root.glob("results/*/avatar/model.pt")):
        lines.append(
            f"  avatar           {model.parent} (training.tsv, latent.tsv); scored in "
            f"{model.parent.with_name('avatar_evaluation')} (compare.png)"
        )
    drive = root / "results" / "avatar_drive"
    if drive.is_dir():
        lines.append(f"  driven avatars   {drive} (contact_sheet.png, drive.gif)")
    avatar = root / "results" / "evaluation" / "avatar.md"
    if avatar.is_file():
        lines.append(f"  avatar tables    {avatar.with_suffix('.tsv')}:")
        lines += ["", *avatar.read_text().splitlines(), ""]
    costs = root / "results" / "report" / "rule_costs.png"
    if costs.is_file():
        lines.append(f"  time and memory  {costs} ({costs.with_suffix('.tsv').name}: per rule)")
    report = root / "results" / "report.html"
    lines.append(
        f"  report           {report}"
        + (
            ""
            if report.is_file()
            else " (written by `snakemake --report results/report.html`: `make demo` and `make report`)"
        )
    )
    if (root / "logs").is_dir():
        lines.append(f"  logs             {root / 'logs'} (one per job)")
    if (root / "results" / "benchmarks").is_dir():
        lines.append(f"  job benchmarks   {root / 'results' / 'benchmarks'} (time and memory per job)")
    return lines


def _calibration_line(path: Path) -> str:
    data = json.loads(path.read_text())
    rms = [entry["rms_px"] for entry in data.get("cameras", {}).values() if "rms_px" in entry]
    if not rms:
        return f"{data.get('method', '?')} ({len(data.get('cameras', {}))} cameras)"
    return f"{len(rms)} cameras, RMS reprojection error at most {max(rms):.3f} px"


def _fit_line(folder: Path) -> str:
    table = read_summary(folder, "body_fit")
    parts = [f"{len(table)} frames"] + [
        f"{part} {table[f'{part}_distance_mm'].mean():.1f} mm" for part in ("body", "hands", "face")
    ]
    return ", ".join(parts) + " from the 3D keypoints (mean)"


def _lited_line(folders: list[Path]) -> str:
    import pandas as pd

    table = pd.concat([read_summary(folder, "lited") for folder in folders])
    fitted = table[table.fitted.astype(bool)]
    if fitted.empty:
        return f"{len(table)} frames, none with a scan"
    return (
        f"{len(fitted)} of {len(table)} frames fitted, chamfer to the scan {fitted.chamfer_mm.mean():.2f} mm "
        f"(from {fitted.start_chamfer_mm.mean():.2f} mm at the body fit), "
        f"{fitted.matched.mean():.0%} of vertices matched"
    )


def _texture_line(folders: list[Path], table_name: str) -> str:
    import pandas as pd

    table = pd.concat([read_summary(folder, table_name) for folder in folders])
    done = table[table.textured.astype(bool)]
    if done.empty:
        return f"{len(table)} frames, none textured"
    return (
        f"{len(done)} of {len(table)} frames textured, {done.seconds.mean():.1f} s per frame; PSNR on training views "
        f"{done.train_psnr.mean():.2f} dB (blending alone {done.train_psnr_blend.mean():.2f}), held-out "
        f"{done.holdout_psnr.mean():.2f} dB"
    )


def _conversion_line(path: Path) -> str:
    data = json.loads(path.read_text())
    regressor = data.get("joint_regressor", {})
    parts = []
    if "held_out_median_mm" in regressor:
        parts.append(
            f"joint regressor median {regressor['held_out_median_mm']:.3f} mm, "
            f"worst {regressor['held_out_max_mm']:.3f} mm on held-out phenotypes"
        )
    shape = data.get("shape_space", {}).get("full")
    if shape:
        parts.append(f"shape space mean {shape['mean_mm']:.2f} mm")
    return "; ".join(parts) or "see file"


if __name__ == "__main__":
    print("\n".join(summarise(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("."))))
