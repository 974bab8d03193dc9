"""Job logs and progress, staged output folders and the frame chunks of the workflow."""

from __future__ import annotations

import logging

import pytest

from smplxlite.logs import Progress, log_to
from smplxlite.workflow import frame_chunks


def test_a_rule_log_gets_progress_lines_and_the_traceback_of_a_failure(tmp_path):
    path = tmp_path / "logs" / "job.log"
    with pytest.raises(RuntimeError), log_to(path):
        progress = Progress("frames", 3, interval=0.0)
        for _ in range(3):
            progress.step()
        raise RuntimeError("frame 2: no scan")
    text = path.read_text()
    assert "frames: 1 of 3" in text and "frames: 3 of 3" in text
    assert "failed" in text and "RuntimeError: frame 2: no scan" in text
    assert not logging.getLogger().handlers or all(
        getattr(handler, "baseFilename", None) != str(path) for handler in logging.getLogger().handlers
    )


def test_progress_lines_are_throttled_to_the_interval_and_the_end(caplog):
    with caplog.at_level(logging.INFO, logger="smplxlite"):
        progress = Progress("views", 100, interval=3600.0)
        for _ in range(100):
            progress.step()
    lines = [record.getMessage() for record in caplog.records if record.getMessage().startswith("views:")]
    assert lines == [lines[-1]] and lines[-1].startswith("views: 100 of 100")


def test_frame_chunks_are_named_by_their_first_frame():
    assert frame_chunks(3, 9, 3) == {"000003": [3, 4, 5], "000006": [6, 7, 8], "000009": [9]}
    with pytest.raises(ValueError, match="frame range 5..4 is empty"):
        frame_chunks(5, 4, 1)
    with pytest.raises(ValueError, match="frames_per_job must be at least 1"):
        frame_chunks(0, 4, 0)


def test_a_staged_folder_replaces_its_target_only_when_complete(tmp_path):
    from smplxlite.io.atomic import atomic_folder

    target = tmp_path / "out" / "chunk"
    target.mkdir(parents=True)
    (target / "old.txt").write_text("old")
    with pytest.raises(RuntimeError), atomic_folder(target) as staging:
        (staging / "half.txt").write_text("half")
        raise RuntimeError("interrupted")
    assert sorted(path.name for path in (tmp_path / "out").iterdir()) == ["chunk"]  # no temporary left behind
    assert (target / "old.txt").read_text() == "old"
    with atomic_folder(target) as staging:
        (staging / "new.txt").write_text("new")
    assert sorted(path.name for path in target.iterdir()) == ["new.txt"]
