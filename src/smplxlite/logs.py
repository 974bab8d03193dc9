"""Logging and progress for long steps: a rule script's log file, and a progress reporter that draws a tqdm bar
where a person watches a terminal and writes a plain line per step into job logs.

Nothing here imports Snakemake: rule scripts pass `snakemake.log[0]` in as a plain path.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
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
    """Progress of `total` steps of a long step named `label`.

    On a terminal (standard error is a TTY and nothing else handles the logger's records there) a tqdm bar; in job
    logs a line 'label: k of n, elapsed, rate, remaining' at most every `interval` seconds and at the end."""

    def __init__(self, label: str, total: int, logger: logging.Logger | None = None, interval: float = 10.0):
        self.label, self.total, self.interval = label, total, interval
        self.logger = logger or logging.getLogger("smplxlite")
        self.start = self.last = time.perf_counter()
        self.done = 0
        self._bar = None
        if sys.stderr.isatty() and not logging.getLogger().handlers:
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=label, unit="step", leave=False)

    def step(self, count: int = 1) -> None:
        self.done += count
        if self._bar is not None:
            self._bar.update(count)
            if self.done >= self.total:
                self._bar.close()
            return
        now = time.perf_counter()
        if now - self.last >= self.interval or self.done >= self.total:
            self.last = now
            elapsed = now - self.start
            rate = self.done / elapsed if elapsed > 0 else float("inf")
            remaining = (self.total - self.done) / rate if rate > 0 else float("inf")
            self.logger.info(
                "%s: %d of %d, %.1f s elapsed, %.2f/s, about %.0f s left",
                self.label,
                self.done,
                self.total,
                elapsed,
                rate,
                remaining,
            )
