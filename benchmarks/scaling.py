"""The paper's scale on paper: per-rule cost per frame measured on this machine, multiplied out for the paper preset.

Reads the benchmark files of the runs made with the given configs (as benchmarks/resources.py does) and the bytes
their outputs hold, and prints two TSV tables:
- per rule: what its cost grows with, measured seconds per unit (mean over jobs), peak memory (MB), MB on disk per
  unit, the factor from the measured rig to the paper rig, the units at paper scale, core-hours (seconds x threads)
  and the disk it leaves at paper scale (GB);
- totals: core-hours, GPU-hours of the avatar, disk, and the wall time on N nodes of C cores (perfect packing).
Factors: a stage's time and output grow with the pixels it reads (views x width x height), or its views, or neither
(per frame) -- a first-order model, stated per rule in SCALES_WITH.
Usage: python benchmarks/scaling.py [--configfile F ...] [--node-cores 32] [--nodes 1 10 50]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from smplxlite.synthetic.presets import PRESETS
from smplxlite.workflow.resources import benchmark_jobs, benchmark_patterns, run_frames

REPO = Path(__file__).resolve().parents[1]
PAPER_FRAMES = 5 * 15 * 200
# What each rule's time and output grow with, from the measured rig to the paper's
SCALES_WITH = {
    "capture_check": "all_pixels",
    "segmentation": "all_pixels",
    "stereo": "ir_pixels",
    "scan": "ir_pixels",
    "scan_texture": "rgb_pixels",
    "keypoints2d": "rgb_views",
    "triangulation": "rgb_views",
    "body_fit": "frame",
    "lited": "frame",
    "lited_texture": "rgb_pixels",
    "evaluation": "rgb_pixels",
    "mean_texture": "frame",
    "avatar_dataset": "frame",
    "avatar": "rgb_views",
    "avatar_evaluation": "rgb_pixels",
}
# What each rule's output grows with: masks and depth maps with their views' pixels; meshes, textures (their size
# sizes are settings, texture.scan_size and lite_size) and tables do not grow with the rig
DISK_SCALES_WITH = {"segmentation": "all_pixels", "stereo": "ir_pixels"}
# threads of the rules that ask for more than one (workflow/rules)
THREADS = {"body_fit": 2, "lited": 2, "scan_texture": 2, "lited_texture": 2, "avatar": 2, "avatar_evaluation": 2}
# the output folder of a rule under results/<subject>/<action>/ (or results/<subject>/), for its bytes on disk
OUTPUT_FOLDER = {
    "capture_check": "capture_check",
    "segmentation": "segmentation",
    "stereo": "stereo",
    "scan": "scan",
    "scan_texture": "scan_textured",
    "keypoints2d": "keypoints2d",
    "triangulation": "triangulation",
    "body_fit": "body_fit",
    "lited": "lited",
    "lited_texture": "lited_textured",
    "evaluation": "evaluation",
}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--configfile", nargs="+", default=["config/config.yaml"])
    parser.add_argument("--root", type=Path, default=Path("."))
    parser.add_argument("--measured-preset", default="demo", help="the synthetic preset of the measured runs")
    parser.add_argument("--node-cores", type=int, default=32)
    parser.add_argument("--nodes", type=int, nargs="+", default=[1, 10, 50])
    args = parser.parse_args()

    factors = _factors(PRESETS[args.measured_preset], PRESETS["paper"])
    frames_of = run_frames(args.root, args.configfile)
    jobs = benchmark_jobs(args.root, benchmark_patterns(REPO / "workflow" / "rules"))
    disk = _disk_per_frame(args.root, frames_of)

    print(
        "rule\tscales_with\tseconds_per_frame\tpeak_mb\tdisk_mb_per_frame\tfactor\tpaper_frames\tpaper_core_hours\t"
        "paper_disk_gb"
    )
    total_core_hours = total_gpu_hours = total_disk = 0.0
    for rule, scale in SCALES_WITH.items():
        measured = jobs[jobs.rule == rule]
        per_frame = []
        for job in measured.itertuples():
            frames, epochs = frames_of.frames(job.wildcards)
            if frames:
                # avatar training: per frame and epoch, at the paper's appendix setting of 5 epochs
                per_frame.append(job.s / frames / (epochs / 5 if rule == "avatar" else 1))
        if not per_frame:
            continue
        seconds = sum(per_frame) / len(per_frame)
        core_hours = seconds * factors[scale] * PAPER_FRAMES * THREADS.get(rule, 1) / 3600
        disk_mb = disk.get(rule, 0.0)
        disk_gb = disk_mb * factors[DISK_SCALES_WITH.get(rule, "frame")] * PAPER_FRAMES / 1024
        if rule == "avatar":
            total_gpu_hours += core_hours / THREADS[rule]
        else:
            total_core_hours += core_hours
        total_disk += disk_gb
        print(
            f"{rule}\t{scale}\t{seconds:.2f}\t{measured.max_rss.max():.0f}\t{disk_mb:.2f}\t{factors[scale]:.1f}\t"
            f"{PAPER_FRAMES}\t{core_hours:.0f}\t{disk_gb:.0f}"
        )
    print()
    print("total\tvalue")
    print(f"core_hours_cpu_stages\t{total_core_hours:.0f}")
    print(f"avatar_cpu_hours_measured_rate\t{total_gpu_hours:.0f}")
    print(f"disk_gb\t{total_disk:.0f}")
    for nodes in args.nodes:
        hours = total_core_hours / nodes / args.node_cores
        print(f"wall_hours_on_{nodes}_nodes_of_{args.node_cores}_cores\t{hours:.1f}")


def _factors(measured, paper) -> dict[str, float]:
    def views(preset, rings):
        return sum(ring.count for ring in rings)

    def rgb_views(preset):
        return views(preset, preset.rgb_rings) + views(preset, preset.telephoto_rings)

    def ir_views(preset):
        return 2 * views(preset, preset.ir_rings)

    def pixels(preset, kind):
        size = preset.rgb_size if kind == "rgb" else preset.ir_size
        count = rgb_views(preset) if kind == "rgb" else ir_views(preset)
        return count * size[0] * size[1]

    rgb = pixels(paper, "rgb") / pixels(measured, "rgb")
    ir = pixels(paper, "ir") / pixels(measured, "ir")
    both = (pixels(paper, "rgb") + pixels(paper, "ir")) / (pixels(measured, "rgb") + pixels(measured, "ir"))
    return {
        "frame": 1.0,
        "rgb_views": rgb_views(paper) / rgb_views(measured),
        "rgb_pixels": rgb,
        "ir_pixels": ir,
        "all_pixels": both,
    }


def _disk_per_frame(root: Path, frames_of) -> dict[str, float]:
    """MB per frame of each rule's output folders, over the (subject, action) rows of the given configs."""
    totals: dict[str, list[float]] = {}
    for (subject, action), frames in frames_of.actions().items():
        for rule, folder in OUTPUT_FOLDER.items():
            path = root / "results" / subject / action / folder
            if path.is_dir():
                size = sum(file.stat().st_size for file in path.rglob("*") if file.is_file())
                totals.setdefault(rule, []).append(size / 2**20 / frames)
    return {rule: sum(values) / len(values) for rule, values in totals.items()}


if __name__ == "__main__":
    main()
