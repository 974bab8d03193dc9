"""The workflow layer's helpers: frame chunks of the capture sheet (common.smk) and the run summary
(`python -m smplxlite.workflow.summary`). The library never imports this package."""

from __future__ import annotations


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
