"""Per-vertex region labels of a body model: from a user file of vertex ids, or computed from geometry."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from smplxlite.body.model import REGION_NAMES, BodyModelError


def fibonacci_directions(count: int) -> np.ndarray:
    """(count, 3) unit vectors spread evenly over the sphere (Fibonacci lattice)."""
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    radius = np.sqrt(1.0 - z * z)
    azimuth = np.pi * (1.0 + 5**0.5) * k
    return np.stack([radius * np.cos(azimuth), radius * np.sin(azimuth), z], axis=1)


def hidden_vertices(
    vertices: np.ndarray, faces: np.ndarray, directions: int = 128, tolerance: float = 1e-4
) -> np.ndarray:
    """Vertices that no ray from outside the mesh reaches, over `directions` directions (Embree ray casting).

    vertices: (N, 3) metres; faces: (F, 3); tolerance: metres a ray may stop short of the vertex and still count as
    reaching it. Returns (N,) bool, True where the vertex is hidden from every direction (cavities, inner surfaces).
    """
    return visibility(vertices, faces, directions, tolerance) == 0.0


def visibility(vertices: np.ndarray, faces: np.ndarray, directions: int = 128, tolerance: float = 1e-4) -> np.ndarray:
    """(N,) fraction of `directions` directions from which a ray cast from outside the mesh reaches each vertex.

    0 inside cavities, small in folds (between toes, in nostrils), about 0.5 on an open convex surface."""
    import open3d as o3d

    vertices = np.asarray(vertices, dtype=np.float32)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(vertices), o3d.core.Tensor(np.asarray(faces, dtype=np.uint32)))
    extent = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0))) + 1.0
    seen = np.zeros(len(vertices))
    for direction in fibonacci_directions(directions).astype(np.float32):
        origins = vertices + extent * direction
        rays = np.concatenate([origins, np.broadcast_to(-direction, origins.shape)], axis=1)
        hit = scene.cast_rays(o3d.core.Tensor(np.ascontiguousarray(rays)))["t_hit"].numpy()
        seen += hit >= extent - tolerance
    return seen / directions


def read_region_file(path: str | os.PathLike, num_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """Read {region name: [vertex ids]} (JSON); returns (regions (N,) labels, region_names).

    Names must come from REGION_NAMES (besides 'body'); a vertex may belong to one region only."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise BodyModelError(f"{path}: cannot read region file: {error}") from error
    names = list(REGION_NAMES)
    regions = np.zeros(num_vertices, dtype=np.int32)
    for name, ids in data.items():
        if name not in names or name == "body":
            raise BodyModelError(f"{path}: unknown region '{name}' (known: {', '.join(names[1:])})")
        ids = np.asarray(ids, dtype=np.int64)
        if ids.size and (ids.min() < 0 or ids.max() >= num_vertices):
            raise BodyModelError(f"{path}: region '{name}' has vertex ids outside [0, {num_vertices})")
        if np.any(regions[ids] != 0):
            raise BodyModelError(f"{path}: region '{name}' overlaps another region")
        regions[ids] = names.index(name)
    return regions, np.array(names)
