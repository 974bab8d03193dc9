"""Per-rule time, memory and bytes written of a run, from its benchmark files: the run summary's table and plot."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

from smplxlite.io.atomic import atomic_path
from smplxlite.workflow.resources import benchmark_jobs, benchmark_patterns

if TYPE_CHECKING:
    import pandas

COLUMNS = ("rule", "jobs", "seconds", "slowest_seconds", "cpu_seconds", "max_rss_mb", "written_mb")


def rule_costs(root: str | os.PathLike, rules_dir: str | os.PathLike) -> "pandas.DataFrame":
    """One row per rule with benchmarked jobs under `root`/results/benchmarks: jobs, wall seconds summed over
    jobs and of the slowest job, CPU seconds summed, the largest peak resident memory (MB) and MB written, in the
    order of the most costly rule first."""
    import pandas as pd

    jobs = benchmark_jobs(root, benchmark_patterns(rules_dir))
    if jobs.empty:
        return pd.DataFrame(columns=list(COLUMNS))
    table = jobs.groupby("rule").agg(
        jobs=("s", "size"),
        seconds=("s", "sum"),
        slowest_seconds=("s", "max"),
        cpu_seconds=("cpu_time", "sum"),
        max_rss_mb=("max_rss", "max"),
        written_mb=("io_out", "sum"),
    )
    return table.reset_index().sort_values("seconds", ascending=False, ignore_index=True)[list(COLUMNS)]


def plot_rule_costs(table: "pandas.DataFrame", path: str | os.PathLike) -> None:
    """Write a PNG of `rule_costs`: wall seconds per rule (all jobs, and the slowest job) and peak memory per rule."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = table.iloc[::-1]
    height = max(3.0, 0.32 * len(rows) + 1.2)
    figure, (time_axis, memory_axis) = plt.subplots(1, 2, figsize=(11, height), sharey=True, layout="constrained")
    time_axis.barh(rows.rule, rows.seconds, color="#4c72b0", label="all jobs")
    time_axis.barh(rows.rule, rows.slowest_seconds, color="#dd8452", label="slowest job")
    time_axis.set_xlabel("wall time (s)")
    time_axis.legend(loc="lower right")
    memory_axis.barh(rows.rule, rows.max_rss_mb, color="#55a868")
    memory_axis.set_xlabel("peak resident memory of a job (MB)")
    figure.suptitle(f"{int(table.jobs.sum())} jobs, {table.seconds.sum() / 60:.1f} min of wall time in all")
    with atomic_path(path) as temporary:
        figure.savefig(temporary, dpi=110)
    plt.close(figure)
