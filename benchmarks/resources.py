"""Per-rule job costs from a run's benchmark files, the figures behind every rule's `mem_mb` and `runtime`.

Reads Snakemake's per-job benchmark files (results/benchmarks/, one per job: seconds, peak resident memory) of the
runs made with the given configs, matches each file to its rule by the rule's `benchmark:` pattern, divides its
seconds by the job's units (its frames, or frames x avatar epochs for training; UNIT_OF below) and prints one TSV
row per rule: unit, jobs measured, the slowest job's seconds per unit, the largest peak memory (MB). With --write,
also writes the table that the rules read (workflow/resources.tsv). Run it after a pilot run on your own cluster so
that the requests fit your machines and rig.
Usage: python benchmarks/resources.py [--configfile F ...] [--write workflow/resources.tsv]
  (the config of each run whose results/ are measured; later ones win where two name the same subject and action)
"""

from __future__ import annotations

import argparse
import os
import platform
from datetime import date
from pathlib import Path

import pandas as pd

from smplxlite.workflow.resources import (
    JobCost,
    benchmark_jobs,
    benchmark_patterns,
    job_units,
    run_frames,
    write_job_costs,
)

REPO = Path(__file__).resolve().parents[1]
UNIT_OF = {
    "body_model_anny": "job",
    "body_model_smplx": "job",
    "lite": "job",
    "calibration": "job",
    "synthetic_calibration": "job",
    "avatar_tables": "job",
    "avatar_drive": "job",
    "avatar": "frame_epoch",
    "avatar_ablation": "frame_epoch",
}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--configfile", nargs="+", default=["config/config.yaml"])
    parser.add_argument("--root", type=Path, default=Path("."), help="the run's working directory")
    parser.add_argument("--write", type=Path, help="also write the table the rules read")
    args = parser.parse_args()

    frames_of = run_frames(args.root, args.configfile)
    samples = []
    for job in benchmark_jobs(args.root, benchmark_patterns(REPO / "workflow" / "rules")).itertuples():
        frames, epochs = frames_of.frames(job.wildcards)
        if frames is None:
            continue
        unit = UNIT_OF.get(job.rule, "frame")
        samples.append((job.rule, unit, job.s / job_units(unit, frames, epochs), job.max_rss))
    table = pd.DataFrame(samples, columns=["rule", "unit", "seconds_per_unit", "max_rss_mb"])
    costs = {
        rule: JobCost(group.unit.iloc[0], group.seconds_per_unit.max(), group.max_rss_mb.max(), len(group))
        for rule, group in table.groupby("rule")
    }
    print("rule\tunit\tjobs\tseconds_per_unit\tmax_rss_mb\tmem_mb_request")
    for rule, cost in sorted(costs.items()):
        print(f"{rule}\t{cost.unit}\t{cost.jobs}\t{cost.seconds_per_unit:.3f}\t{cost.max_rss_mb:.0f}\t{cost.mem_mb()}")
    if args.write:
        comment = (
            f"Measured by benchmarks/resources.py on {date.today().isoformat()}, on {_machine()}, from the runs "
            f"of {', '.join(args.configfile)}.\n"
            "Per rule: what its time grows with (unit), jobs measured, the slowest job's seconds per unit and the "
            "largest peak resident memory (MB).\nThe rules ask for these with a margin (smplxlite.workflow.resources)."
        )
        write_job_costs(args.write, costs, comment)


def _machine() -> str:
    cpuinfo = Path("/proc/cpuinfo")
    model = (
        next(
            (
                line.split(":", 1)[1].strip()
                for line in cpuinfo.read_text().splitlines()
                if line.startswith("model name")
            ),
            platform.machine(),
        )
        if cpuinfo.is_file()
        else platform.machine()
    )
    return f"{os.cpu_count()} cores of {model}"


if __name__ == "__main__":
    main()
