"""What each rule's jobs ask a scheduler for, from measured costs (docs/scaling.md).

A rule's cost is measured from Snakemake's per-job benchmark files (`results/benchmarks/`) by
`benchmarks/resources.py` and kept in `workflow/resources.tsv`: per rule, the unit its time grows with, the
seconds per unit and the peak resident memory. The rules turn it into `mem_mb` and `runtime` requests with a margin,
and a retried job asks for more with every attempt, so that a job killed for memory or time comes back with room.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import pandas

# What a job's time grows with: nothing (one job, fixed cost), the frames it covers, or the frames times the
# avatar's training epochs.
UNITS = ("job", "frame", "frame_epoch")
COLUMNS = ("rule", "unit", "jobs", "seconds_per_unit", "max_rss_mb")

_RULE_START = re.compile(r"^\s*(?:rule (\w+):|use rule \w+ as (\w+) with:)", re.MULTILINE)
_BENCHMARK = re.compile(r"^\s+benchmark:\s*\n\s+\"([^\"]+)\"", re.MULTILINE)

# Requests over the measured figure: time and memory vary with the machine, the frame and the neighbours
TIME_MARGIN = 3.0
MEMORY_MARGIN = 1.5
MEMORY_FLOOR_MB = 500
RUNTIME_FLOOR_MINUTES = 5


@dataclass(frozen=True)
class JobCost:
    """The measured cost of one rule's jobs.

    unit: what the time grows with (UNITS); seconds_per_unit: the slowest measured job's seconds over its units;
    max_rss_mb: the largest measured peak resident memory (MB); jobs: how many jobs were measured."""

    unit: str
    seconds_per_unit: float
    max_rss_mb: float
    jobs: int

    def mem_mb(self, attempt: int = 1) -> int:
        """Memory to ask for (MB): the measured peak with a margin, times the attempt."""
        wanted = max(self.max_rss_mb * MEMORY_MARGIN, MEMORY_FLOOR_MB)
        return int(math.ceil(wanted / 100.0) * 100) * attempt

    def runtime(self, units: float, attempt: int = 1) -> int:
        """Wall time to ask for (minutes) for a job of `units` units, times the attempt."""
        minutes = self.seconds_per_unit * max(units, 1) * TIME_MARGIN / 60.0
        return max(int(math.ceil(minutes)), RUNTIME_FLOOR_MINUTES) * attempt


def job_units(unit: str, frames: int, epochs: int) -> int:
    """A job's count of `unit`: 1 for 'job', its frames for 'frame', frames x epochs for 'frame_epoch'."""
    if unit == "job":
        return 1
    if unit == "frame":
        return frames
    if unit == "frame_epoch":
        return frames * epochs
    raise ValueError(f"unknown cost unit {unit!r}; expected one of {', '.join(UNITS)}")


def read_job_costs(path: str | os.PathLike) -> dict[str, JobCost]:
    """{rule: JobCost} from a table of `benchmarks/resources.py` (TSV, `#` comment lines)."""
    import pandas as pd

    table = pd.read_csv(path, sep="\t", comment="#")
    missing = set(COLUMNS) - set(table.columns)
    if missing:
        raise ValueError(
            f"{path}: columns {', '.join(sorted(missing))} missing; rewrite it with benchmarks/resources.py"
        )
    costs = {}
    for row in table.itertuples(index=False):
        if row.unit not in UNITS:
            raise ValueError(f"{path}: rule {row.rule}: unknown unit {row.unit!r}; expected one of {', '.join(UNITS)}")
        costs[row.rule] = JobCost(row.unit, float(row.seconds_per_unit), float(row.max_rss_mb), int(row.jobs))
    return costs


def write_job_costs(path: str | os.PathLike, costs: dict[str, JobCost], comment: str) -> None:
    """Write {rule: JobCost} as the table `read_job_costs` reads, atomically, headed by `comment` lines."""
    from smplxlite.io.atomic import write_text_atomic  # lazily: smplxlite.io loads torch, and the workflow imports this

    lines = [f"# {line}" for line in comment.splitlines()]
    lines.append("\t".join(COLUMNS))
    for rule, cost in sorted(costs.items()):
        lines.append(f"{rule}\t{cost.unit}\t{cost.jobs}\t{cost.seconds_per_unit:.3f}\t{cost.max_rss_mb:.0f}")
    write_text_atomic(path, "\n".join(lines) + "\n")


def benchmark_patterns(rules_dir: str | os.PathLike) -> dict[str, str]:
    """{rule: its `benchmark:` path pattern}, read from the rule files (*.smk) in `rules_dir`."""
    patterns = {}
    for smk in sorted(Path(rules_dir).glob("*.smk")):
        text = smk.read_text()
        starts = list(_RULE_START.finditer(text))
        for start, end in zip(starts, [*starts[1:], None], strict=False):
            block = text[start.end() : end.start() if end else len(text)]
            benchmark = _BENCHMARK.search(block)
            if benchmark:
                patterns[start.group(1) or start.group(2)] = benchmark.group(1)
    return patterns


def benchmark_jobs(root: str | os.PathLike, patterns: dict[str, str]) -> "pandas.DataFrame":
    """One row per benchmarked job of a run's working directory `root`: rule, the job's wildcards (a dict),
    seconds (s), peak resident memory (max_rss, MB), MB written (io_out) and CPU seconds (cpu_time), as Snakemake's
    benchmark files under results/benchmarks/ hold them."""
    import pandas as pd

    root = Path(root)
    # the most literal pattern first: results/benchmarks/evaluation/avatar.tsv is avatar_tables', not a {subject}'s
    by_literal_length = sorted(patterns.items(), key=lambda item: -len(re.sub(r"\{\w+\}", "", item[1])))
    regexes = {
        rule: re.compile(re.sub(r"\\\{(\w+)\\\}", r"(?P<\1>[^/]+)", re.escape(pattern)) + "$")
        for rule, pattern in by_literal_length
    }
    rows = []
    for path in sorted((root / "results" / "benchmarks").rglob("*.tsv")):
        relative = path.relative_to(root).as_posix()
        for rule, regex in regexes.items():
            match = regex.match(relative)
            if match is None:
                continue
            measured = pd.read_csv(path, sep="\t").iloc[-1]
            rows.append(
                {
                    "rule": rule,
                    "wildcards": match.groupdict(),
                    **{key: float(measured[key]) for key in ("s", "max_rss", "io_out", "cpu_time") if key in measured},
                }
            )
            break
    return pd.DataFrame(rows, columns=["rule", "wildcards", "s", "max_rss", "io_out", "cpu_time"])


@dataclass(frozen=True)
class RunFrames:
    """The frames of the jobs of one or more runs, from their configs: per (subject, action, chunk), per (subject,
    action), per subject and in all, and each subject's avatar epochs."""

    counts: dict
    epochs: dict

    def frames(self, wildcards: dict) -> tuple[int | None, int]:
        """The frames a job with these wildcards covers (None when no config has its subject and action) and the
        avatar epochs of its subject."""
        key = tuple(wildcards[name] for name in ("subject", "action", "chunk") if name in wildcards)
        return self.counts.get(key), self.epochs.get(wildcards.get("subject"), 1)

    def actions(self) -> dict[tuple[str, str], int]:
        """{(subject, action): frames}."""
        return {key: value for key, value in self.counts.items() if len(key) == 2}


def run_frames(root: str | os.PathLike, configfiles: list[str]) -> RunFrames:
    """RunFrames of the runs made in `root` with `configfiles` (each on top of config/config.yaml, as Snakemake
    merges them; a later config wins where two name the same subject and action)."""
    import pandas as pd
    import yaml

    from smplxlite.workflow import frame_chunks

    root = Path(root)
    counts, epochs = {}, {}
    for configfile in configfiles:
        config = yaml.safe_load((root / "config" / "config.yaml").read_text())
        _merge(config, yaml.safe_load((root / configfile).read_text()) or {})
        sheet = pd.read_csv(root / config["captures"], sep="\t", dtype=str, comment="#")
        for row in sheet.itertuples(index=False):
            epochs[row.subject] = int(config.get("avatar", {}).get("epochs", 1))
            chunks = frame_chunks(int(row.first_frame), int(row.last_frame), int(config["frames_per_job"]))
            for chunk, frames in chunks.items():
                counts[(row.subject, row.action, chunk)] = len(frames)
            counts[(row.subject, row.action)] = sum(len(frames) for frames in chunks.values())
    for (subject, *rest), value in list(counts.items()):
        if len(rest) == 1:
            counts[(subject,)] = counts.get((subject,), 0) + value
            counts[()] = counts.get((), 0) + value
    return RunFrames(counts, epochs)


def _merge(base: dict, update: dict) -> None:
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            _merge(base[key], value)
        else:
            base[key] = value
