"""Helpers for the workflow's rule scripts: logging to the rule's log, progress lines, frame chunks.

Nothing here imports Snakemake: rule scripts pass `snakemake.log[0]` and friends in as plain values.
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
from collections.abc import Iterator
from pathlib import Path

LOG_FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"


@contextlib.contextmanager
def log_to(path: str | os.PathLike, level: int = logging.INFO) -> Iterator[logging.Logger]:
    """Send the library's log records (and warnings) to `path` for the duration of a rule script.

    An exception raised inside the block is logged with its traceback before it propagates, so the rule's log
    says why the job failed."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    handler = logging.FileHandler(path, mode="w")
    handler.setFormatter(logging.Formatter(LOG_FORMAT))
    root = logging.getLogger()
    previous_level = root.level
    root.addHandler(handler)
    root.setLevel(level)
    logging.captureWarnings(True)
    logger = logging.getLogger("smplxlite")
    try:
        yield logger
    except BaseException:
        logger.exception("failed")
        raise
    finally:
        logging.captureWarnings(False)
        root.removeHandler(handler)
        root.setLevel(previous_level)
        handler.close()


class Progress:
    """Logs 'label: k of n, elapsed, rate, remaining' at most every `interval` seconds (and at the end)."""

    def __init__(self, label: str, total: int, logger: logging.Logger | None = None, interval: float = 10.0):
        self.label, self.total, self.interval = label, total, interval
        self.logger = logger or logging.getLogger("smplxlite")
        self.start = self.last = time.perf_counter()
        self.done = 0

    def step(self, count: int = 1) -> None:
        self.done += count
        now = time.perf_counter()
        if now - self.last >= self.interval or self.done >= self.total:
            self.last = now
            elapsed = now - self.start
            rate = self.done / elapsed if elapsed > 0 else float("inf")
            remaining = (self.total - self.done) / rate if rate > 0 else float("inf")
            self.logger.info(
                "%s: %d of %d, %.1f s elapsed, %.2f/s, about %.0f s left",
                self.label, self.done, self.total, elapsed, rate, remaining,
            )


def frame_chunks(first: int, last: int, frames_per_job: int) -> dict[str, list[int]]:
    """Split the inclusive frame range first..last into chunks of `frames_per_job` frames.

    Returns {chunk name: frames}; a chunk is named by its first frame, zero-padded to 6 digits ('000120'),
    the name that the `{chunk}` wildcard takes."""
    if frames_per_job < 1:
        raise ValueError(f"frames_per_job must be at least 1, got {frames_per_job}")
    if last < first:
        raise ValueError(f"frame range {first}..{last} is empty")
    return {
        f"{start:06d}": list(range(start, min(start + frames_per_job, last + 1)))
        for start in range(first, last + 1, frames_per_job)
    }


def config_values(section: dict) -> dict:
    """A config section as keyword arguments of a settings dataclass: YAML lists become tuples (the frozen
    dataclasses' pair and size fields), everything else is passed as it is."""
    return {key: tuple(value) if isinstance(value, list) else value for key, value in section.items()}
