"""The workflow layer's helpers: frame chunks of the capture sheet (common.smk) and the run summary
(`python -m smplxlite.workflow.summary`). The library never imports this package."""

from __future__ import annotations

import hashlib
import os
import re
import tempfile
from pathlib import Path

from smplxlite.errors import SmplxliteError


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


def export_library_path() -> str:
    """Put the folder this package is imported from first on PYTHONPATH, for the jobs this process starts.

    A job's script then imports the same library as the workflow that planned it, also in an environment that holds
    the dependencies only (`--sdm conda` deploys envs/smplxlite.yaml, which cannot name this repository: Snakemake
    creates it from a copy under .snakemake/conda/). Returns that folder; an installed (not editable) package's
    site-packages is left off PYTHONPATH."""
    folder = str(Path(__file__).resolve().parents[2])
    if Path(folder).name in ("site-packages", "dist-packages"):
        return folder  # an installed package: putting its folder first would shadow a job environment's own
    paths = [path for path in os.environ.get("PYTHONPATH", "").split(os.pathsep) if path]
    if folder not in paths:
        os.environ["PYTHONPATH"] = os.pathsep.join([folder, *paths])
    return folder


class OutputFolderError(SmplxliteError):
    """A folder the run writes to cannot be written; the message names it and what the system said."""


def check_writable(*folders: str | os.PathLike) -> None:
    """Raise OutputFolderError for the first of `folders` (made where missing) in which no file can be created: a
    read-only mount, a folder of another user. The workflow calls it before the first job, so that such
    a folder stops the run with one message instead of failing in Snakemake's own preparation of a job."""
    for folder in map(Path, folders):
        try:
            folder.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryFile(dir=folder):
                pass
        except OSError as error:
            raise OutputFolderError(
                f"{folder}: the run cannot write there ({error.strerror}); make it writable, or run in a working "
                "directory where it is"
            ) from error


def capture_files(root: str | os.PathLike) -> dict[str | None, list[tuple[str, int, int]]]:
    """The files of a capture that the stages read, with their size and modification time, by frame.

    Returns {frame name ('000012'): [(path relative to `root`, bytes, mtime in ns)]} for the per-frame files
    (`<folder>/<camera>/<frame>.<ext>`: images, annotations), and under None the files that every frame shares
    (rig.yaml, the background plates `background/<kind>/<camera>.png`). The synthetic truth (gt/), which no stage
    reads, and other top-level files (the contact sheet) are left out. An empty dict where `root` is not a folder (a
    capture not generated yet). One stat per file."""
    root = Path(root)
    files: dict[str | None, list[tuple[str, int, int]]] = {}
    if not root.is_dir():
        return files
    for entry in _scan(root):
        if entry.is_file() and entry.name == "rig.yaml":
            files.setdefault(None, []).append(_stat_entry(entry, root))
        elif entry.is_dir() and entry.name not in _NOT_READ:
            for camera in _scan(Path(entry.path)):
                if camera.is_file():
                    files.setdefault(None, []).append(_stat_entry(camera, root))
                    continue
                for view in _scan(Path(camera.path)):
                    frame = _FRAME_NAME.match(view.name)
                    files.setdefault(frame and frame.group(1), []).append(_stat_entry(view, root))
    return files


# what Snakemake writes into a directory output when the job that made it has finished
GENERATED_MARK = ".snakemake_timestamp"


def capture_generated_at(root: str | os.PathLike) -> int | None:
    """When (ns) a job of the workflow finished writing the capture `root` (a synthetic capture, a directory output
    with Snakemake's mark in it); None for a capture given to the workflow or not generated yet."""
    mark = Path(root) / GENERATED_MARK
    return mark.stat().st_mtime_ns if mark.is_file() else None


def chunk_fingerprint(
    files: dict[str | None, list[tuple[str, int, int]]], frames: list[int], written_after: int | None = None
) -> str:
    """A digest of the shared files and of every file of `frames` in `capture_files`' listing: it changes when one
    of them is written, replaced, added or removed. With `written_after` (ns, `capture_generated_at` of a capture
    that the workflow generates) only the files written after that time count, and removing a file does not change
    it. '' where no file counts: a capture not generated yet, a generated one as its job left it.

    Snakemake records a job's parameters as it evaluated them while planning, where it compared them with the
    recorded ones (a deleted capture, changed inputs): before a capture that the same run then generates exists. So
    a generated capture's own files must digest as the missing capture does (''), or the next run would rerun every
    chunk. Generating it again reruns the chunks through the capture's time instead (docs/scaling.md).
    """
    digest = hashlib.sha1()
    counted = False
    for key in (None, *(f"{frame:06d}" for frame in frames)):
        for name, size, mtime in sorted(files.get(key, ())):
            if written_after is not None and mtime <= written_after:
                continue
            digest.update(f"{name}\t{size}\t{mtime}\n".encode())
            counted = True
    return digest.hexdigest() if counted else ""


_NOT_READ = {"gt"}
# a per-frame file starts with the frame's six digits: 000012.png, 000012.json, 000012_keypoints.json
_FRAME_NAME = re.compile(r"^(\d{6})(?!\d)")


def _scan(folder: Path) -> list[os.DirEntry]:
    with os.scandir(folder) as entries:
        return sorted(entries, key=lambda entry: entry.name)


def _stat_entry(entry: os.DirEntry, root: Path) -> tuple[str, int, int]:
    stat = entry.stat()
    return Path(entry.path).relative_to(root).as_posix(), stat.st_size, stat.st_mtime_ns
