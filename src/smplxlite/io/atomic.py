"""Atomic output: write a file, or fill a folder, under a temporary name beside the target, and rename it onto the
target only when complete."""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

from smplxlite.errors import SmplxliteError

# a writer that fails with less than this free beside its output ran out of space, whatever its own error says
# (OpenImageIO, open3d and OpenCV report a failed write without the system's reason)
LOW_SPACE_BYTES = 1 << 20


class OutputSpaceError(SmplxliteError):
    """An output could not be written for want of space; the message names the file, the folder and what is free."""


def partial_name(path: str | os.PathLike) -> Path:
    """The name an output is written under until it is complete: .partial.<name> beside it. One name per output,
    not a random one, so that the rerun of a job killed mid-write (kill -9, a node lost) replaces what it left rather
    than leaving it beside the output for ever; one job writes an output at a time (Snakemake's DAG)."""
    path = Path(path)
    return path.with_name(f".partial.{path.name}")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside `path`; rename it onto `path` only if the block completes.

    The temporary name, partial_name(path), ends like `path` so that writers choosing the format by extension
    (cv2, OpenImageIO, open3d, numpy) behave as for the final name. On an exception the temporary file is removed,
    so an interrupted job never leaves a plausible output behind; one that a killed job left is replaced by the
    next write of the same file.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    temporary = partial_name(target)
    temporary.unlink(missing_ok=True)
    try:
        yield temporary
        os.replace(temporary, target)
    except Exception as error:
        _raise_if_out_of_space(target, error)
        raise
    finally:
        temporary.unlink(missing_ok=True)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write `text` (UTF-8) to `path` atomically."""
    with atomic_path(path) as temporary:
        temporary.write_text(text, encoding="utf-8")


@contextlib.contextmanager
def atomic_folder(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary folder beside the folder `path`; it replaces `path` (and whatever was there) only if the
    block completes, and is removed on an exception, so that an interrupted job never leaves a half-filled folder."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    temporary = partial_name(target)
    shutil.rmtree(temporary, ignore_errors=True)  # what a killed job left
    temporary.mkdir()
    try:
        yield temporary
        shutil.rmtree(target, ignore_errors=True)
        os.replace(temporary, target)
    except Exception as error:
        _raise_if_out_of_space(target, error)
        raise
    finally:
        shutil.rmtree(temporary, ignore_errors=True)


def _raise_if_out_of_space(target: Path, error: Exception) -> None:
    """Raise OutputSpaceError for `error`, a failed write of `target`, when the disk is full: the system said so
    (ENOSPC), or under LOW_SPACE_BYTES are free beside it (the writer's temporary file still holds its part)."""
    free = shutil.disk_usage(target.parent).free
    if (isinstance(error, OSError) and error.errno == errno.ENOSPC) or free < LOW_SPACE_BYTES:
        raise OutputSpaceError(
            f"{target}: no space left on the device ({free} bytes free in {target.parent}): {error}"
        ) from error
