"""The studio around the subject: a tiled floor at y = 0 and a curtained cylindrical wall, with textures, so that
backgrounds have structure for segmentation and IR stereo has surfaces behind the subject."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FLOOR_SIZE = 9.0
WALL_RADIUS = 4.5
WALL_HEIGHT = 4.0


@dataclass
class Surface:
    """A textured mesh: vertices (N, 3) metres, faces (F, 3), uvs (T, 2), uv_faces (F, 3), texture (H, W, 3) in [0, 1],
    ir_albedo: IR reflectance."""

    vertices: np.ndarray
    faces: np.ndarray
    uvs: np.ndarray
    uv_faces: np.ndarray
    texture: np.ndarray
    ir_albedo: float


def studio(rng: np.random.Generator, texture_size: int = 512) -> list[Surface]:
    """Floor and wall of the synthetic studio."""
    half = FLOOR_SIZE / 2
    floor_vertices = np.array([[-half, 0, -half], [half, 0, -half], [half, 0, half], [-half, 0, half]], dtype=float)
    floor_faces = np.array([[0, 2, 1], [0, 3, 2]])  # normal +y
    floor_uvs = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    tiles = texture_size // 18  # tiles of 0.5 m
    rows, columns = np.mgrid[0:texture_size, 0:texture_size]
    checker = ((rows // tiles + columns // tiles) % 2).astype(float)
    grain = rng.normal(0, 0.03, (texture_size, texture_size))
    floor = (0.55 + 0.12 * checker + grain)[..., None] * np.array([0.85, 0.8, 0.72])
    segments = 48
    angles = np.linspace(0, 2 * np.pi, segments + 1)
    ring = np.stack([WALL_RADIUS * np.sin(angles), np.zeros_like(angles), WALL_RADIUS * np.cos(angles)], axis=1)
    wall_vertices = np.concatenate([ring, ring + [0, WALL_HEIGHT, 0]])
    bottom, top = np.arange(segments), np.arange(segments) + segments + 1
    wall_faces = np.concatenate([np.stack([bottom, top, bottom + 1], 1), np.stack([bottom + 1, top, top + 1], 1)])
    wall_uvs = np.concatenate(
        [np.c_[angles / (2 * np.pi), np.zeros_like(angles)], np.c_[angles / (2 * np.pi), np.ones_like(angles)]]
    )
    folds = 0.5 + 0.5 * np.sin(2 * np.pi * columns / (texture_size / 60)) ** 2
    hue = np.array([0.45, 0.5, 0.58]) + 0.15 * np.sin(
        2 * np.pi * columns[..., None] / texture_size * np.array([3, 5, 7])
    )
    wall = hue * (0.6 + 0.3 * folds)[..., None] + rng.normal(0, 0.02, (texture_size, texture_size, 1))
    return [
        Surface(floor_vertices, floor_faces, floor_uvs, floor_faces, np.clip(floor, 0, 1), 0.45),
        Surface(wall_vertices, wall_faces, wall_uvs, wall_faces, np.clip(wall, 0, 1), 0.55),
    ]
