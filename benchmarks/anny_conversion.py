"""Time of the anny body model conversion, and the shape-space error against the number of residual components.

Prints two TSV tables. Timing: step, seconds (loading anny with its cache built, reading its arrays, the whole
conversion with the default settings). Accuracy: residual_components, shape-space vertex error on held-out adult
phenotypes (mean, p95, max, mm) and the joint regressor error on held-out phenotypes over anny's whole range.
Usage: python benchmarks/anny_conversion.py [--threads N]
"""

from __future__ import annotations

import argparse
import time

import torch

from smplxlite.body.anny import AnnyConversionSettings, convert_anny, load_anny, read_anny


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    print("step\tseconds")
    start = time.perf_counter()
    model = load_anny()
    print(f"load_anny\t{time.perf_counter() - start:.2f}")
    start = time.perf_counter()
    read_anny(model)
    print(f"read_anny\t{time.perf_counter() - start:.2f}")
    start = time.perf_counter()
    _, default_report = convert_anny(AnnyConversionSettings(), model)
    print(f"convert_anny\t{time.perf_counter() - start:.2f}")

    print()
    print(
        "residual_components\tshape_mean_mm\tshape_p95_mm\tshape_max_mm\tjoint_median_mm\tjoint_max_mm\tposing_max_mm"
    )
    for residual in (0, 5, 10, 20):
        report = default_report
        if residual != AnnyConversionSettings().residual_shape_components:
            _, report = convert_anny(AnnyConversionSettings(residual_shape_components=residual), model)
        space = report["shape_space"]["full"]
        joints = report["joint_regressor"]
        print(
            f"{residual}\t{space['mean_mm']:.3f}\t{space['p95_mm']:.3f}\t{space['max_mm']:.3f}\t"
            f"{joints['held_out_median_mm']:.4f}\t{joints['held_out_max_mm']:.3f}\t{report['posing_max_mm']:.4f}"
        )


if __name__ == "__main__":
    main()
