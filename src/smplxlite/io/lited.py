"""Lite-D folders, written by stage 10 (lited): per frame the fitted mesh and its rest-pose displacements.

<folder>/<frame:06d>.obj           the Lite-D mesh, posed, world metres: Wavefront OBJ with the Lite model's
                                   texture coordinates, `v x y z` (N), `vt u v` (T, OpenGL convention: v = 0 at
                                   the image bottom), `f a/ta b/tb c/tc` (F triangles, 1-based ids into v and vt),
                                   in the Lite model's vertex, texture-vertex and face order, so that a texture in
                                   the Lite model's UV layout attaches to it
<folder>/<frame:06d>_offsets.npy   D of Eq. 4: (N, 3) float32 rest-pose offsets in metres, so that
                                   LBS(v_shaped + D) with the frame's body fit is the Lite-D mesh
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from smplxlite.errors import SmplxliteError
from smplxlite.io.atomic import atomic_path
from smplxlite.io.meshes import Mesh, MeshFileError, read_mesh, write_mesh


class LitedFileError(SmplxliteError):
    """A Lite-D file is missing or does not fit its mesh; the message names the file and the frame."""


def lited_paths(folder: str | os.PathLike, frame: int) -> tuple[Path, Path]:
    """The mesh (.obj) and offsets (.npy) of `frame` in a Lite-D folder."""
    stem = f"{frame:06d}"
    return Path(folder) / f"{stem}.obj", Path(folder) / f"{stem}_offsets.npy"


def write_lited(folder: str | os.PathLike, frame: int, mesh: Mesh, offsets: np.ndarray) -> None:
    """Write the Lite-D mesh of `frame` (vertices (N, 3) metres, faces (F, 3), with the Lite model's uvs (T, 2) and
    uv_faces (F, 3)) and its rest-pose offsets (N, 3) metres, each atomically."""
    mesh_path, offsets_path = lited_paths(folder, frame)
    offsets = np.asarray(offsets, dtype=np.float32)
    if mesh.uvs is None:
        raise LitedFileError(f"{mesh_path}: frame {frame}: the Lite-D mesh needs the Lite model's UVs (vt, ft)")
    if offsets.shape != mesh.vertices.shape:
        raise LitedFileError(
            f"{offsets_path}: frame {frame}: offsets {offsets.shape} do not match the mesh's {mesh.vertices.shape}"
        )
    write_mesh(mesh_path, mesh)
    with atomic_path(offsets_path) as temporary:
        np.save(temporary, offsets)


def read_lited(folder: str | os.PathLike, frame: int) -> tuple[Mesh, np.ndarray]:
    """The Lite-D mesh of `frame` (with its UVs) and its rest-pose offsets (N, 3) float32 from a Lite-D folder."""
    mesh_path, offsets_path = lited_paths(folder, frame)
    try:
        mesh = read_mesh(mesh_path)
    except MeshFileError as error:
        raise LitedFileError(f"frame {frame}: {error}") from error
    if mesh.uvs is None:
        raise LitedFileError(f"{mesh_path}: frame {frame}: no texture coordinates (f v/vt)")
    if not offsets_path.is_file():
        raise LitedFileError(f"{offsets_path}: frame {frame}: offsets file not found")
    offsets = np.load(offsets_path, allow_pickle=False)
    if offsets.shape != mesh.vertices.shape:
        raise LitedFileError(
            f"{offsets_path}: frame {frame}: offsets {offsets.shape} do not match the mesh's {mesh.vertices.shape}"
        )
    return mesh, offsets
