"""Renderer and synthetic-capture speed: Embree rays per second against triangle count, generation time of the tiny
and demo presets, and the paper preset's dry run (job graph size and build time).

Prints TSV tables. Usage: python benchmarks/synthetic_generation.py [--threads N] [--skip-demo]
Run from the repository root (the dry run uses config/paper/config.yaml); needs the converted anny model
(resources/body_models/anny/model.npz, made by `make demo`).
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import open3d as o3d
import torch

from smplxlite.geometry import camera_rays, intrinsics, look_at
from smplxlite.render import RayScene
from smplxlite.synthetic import SyntheticSettings, generate_calibration, generate_capture

MODEL = Path("resources/body_models/anny/model.npz")


def rays_per_second() -> None:
    print("triangles\trays\tseconds\trays_per_second")
    camera = look_at((0, 0, 2.5), (0, 0, 0), intrinsics(640, 480, 50.0), 640, 480)
    origins, directions = camera_rays(camera)
    for resolution in (20, 60, 180, 540):
        mesh = o3d.geometry.TriangleMesh.create_sphere(radius=0.5, resolution=resolution)
        scene = RayScene()
        scene.add(np.asarray(mesh.vertices), np.asarray(mesh.triangles))
        scene.cast(origins, directions)  # builds the BVH
        start = time.perf_counter()
        repeats = 5
        for _ in range(repeats):
            scene.cast(origins, directions)
        seconds = (time.perf_counter() - start) / repeats
        print(f"{len(mesh.triangles)}\t{len(origins)}\t{seconds:.4f}\t{len(origins) / seconds:.3e}")


def generation_times(presets: list[str]) -> None:
    print("preset\twhat\tframes\tcameras\tseconds")
    for name in presets:
        settings = SyntheticSettings.from_config({"preset": name})
        frames = list(range(settings.preset.frames_per_action))
        cameras = len(settings.rig().cameras)
        with tempfile.TemporaryDirectory() as folder:
            start = time.perf_counter()
            generate_capture(settings, MODEL, "s01", "greeting", frames, Path(folder) / "capture")
            print(f"{name}\tcapture\t{len(frames)}\t{cameras}\t{time.perf_counter() - start:.1f}")
            start = time.perf_counter()
            generate_calibration(settings, Path(folder) / "calibration")
            print(
                f"{name}\tcalibration\t{settings.preset.calibration_views}\t{cameras}\t"
                f"{time.perf_counter() - start:.1f}"
            )


def paper_dry_run() -> None:
    print("config\tjobs\tseconds")
    start = time.perf_counter()
    result = subprocess.run(
        [sys.executable, "-m", "snakemake", "-n", "--cores", "1", "--configfile", "config/paper/config.yaml"],
        capture_output=True,
        text=True,
        check=True,
    )
    seconds = time.perf_counter() - start
    total = re.search(r"^total\s+(\d+)$", result.stdout, flags=re.MULTILINE).group(1)
    print(f"config/paper/config.yaml\t{total}\t{seconds:.1f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--skip-demo", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    o3d.core.Device("CPU:0")
    rays_per_second()
    print()
    generation_times(["tiny"] if args.skip_demo else ["tiny", "demo"])
    print()
    paper_dry_run()


if __name__ == "__main__":
    main()
