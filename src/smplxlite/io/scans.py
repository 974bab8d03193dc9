"""Scan folders, written by stage 4 (scan) and read by stage 10 (Lite-D) and the benchmarks.

<folder>/<frame:06d>.ply    the scan of a frame: binary little-endian PLY (open3d's), world metres (the
                            calibration's frame), vertex x y z and normals nx ny nz as doubles, triangles as
                            uint32 vertex ids; a frame with nobody in view has none
<folder>/summary.tsv        one row per frame (`smplxlite.io.tables`, table 'scan')
"""

from __future__ import annotations

import os
from pathlib import Path

from smplxlite.errors import SmplxliteError
from smplxlite.io.meshes import Mesh, MeshFileError, read_mesh, write_mesh


class ScanFileError(SmplxliteError):
    """A scan file is missing or malformed; the message names the file and the frame."""


def scan_path(folder: str | os.PathLike, frame: int) -> Path:
    """The scan of `frame` in a scan folder."""
    return Path(folder) / f"{frame:06d}.ply"


def write_scan(folder: str | os.PathLike, frame: int, mesh: Mesh) -> Path:
    """Write the scan of `frame` (vertices (N, 3) metres, faces (F, 3), vertex normals (N, 3)) atomically; returns
    its path."""
    path = scan_path(folder, frame)
    if mesh.vertex_normals is None:
        raise ScanFileError(f"{path}: frame {frame}: a scan carries vertex normals")
    write_mesh(path, mesh)
    return path


def has_scan(folder: str | os.PathLike, frame: int) -> bool:
    """Whether the scan folder holds a scan of `frame` (none: nobody was in view)."""
    return scan_path(folder, frame).is_file()


def read_scan(folder: str | os.PathLike, frame: int) -> Mesh:
    """The scan of `frame` with its vertex normals."""
    path = scan_path(folder, frame)
    try:
        mesh = read_mesh(path)
    except MeshFileError as error:
        raise ScanFileError(f"frame {frame}: {error}") from error
    if len(mesh.faces) == 0:
        raise ScanFileError(f"{path}: frame {frame}: the scan has no faces")
    return mesh
