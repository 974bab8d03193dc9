"""Procedural textures in a mesh's UV layout: each texel is traced back to its point on the rest surface (ray
casting onto the UV triangles), then coloured from that 3D point, so patterns run continuously across UV seams."""

from __future__ import annotations

import numpy as np

from smplxlite.body.keypoints import KEYPOINT_NAMES
from smplxlite.body.model import BodyModel
from smplxlite.mesh import rasterize_uv
from smplxlite.synthetic.subjects import BOTTOM, SHOES, TOP, Garments, Subject


def subject_texture(
    body: BodyModel,
    person: Subject,
    garments: Garments,
    vertices: np.ndarray,
    joints: np.ndarray,
    keypoints: np.ndarray,
    size: int,
    rng: np.random.Generator,
) -> np.ndarray:
    """(size, size, 3) float32 texture of `person` in the body's UV layout: skin with face detail (brows, lips, eyes,
    hair), garment fabrics with patterns. vertices: (N, 3) shaped rest mesh; joints: (K, 3); keypoints: (118, 3) of the
    rest pose, metres."""
    raster = rasterize_uv(body.vt, body.ft, size)
    face, weights = raster.face, raster.barycentrics
    covered = face >= 0
    corners = body.f[face[covered]]
    points = (vertices[corners] * weights[covered][..., None]).sum(1)
    label = _majority(garments.labels, corners, weights[covered], 4)
    region = _majority(body.regions, corners, weights[covered], len(body.region_names))
    region_names = [str(n) for n in body.region_names]
    colour = np.zeros((len(points), 3))

    skin = np.array(person.skin) * (
        1 + 0.05 * _noise(points, 0.03, rng)[:, None] + 0.03 * _noise(points, 0.006, rng)[:, None]
    )
    colour[:] = skin
    _face_detail(
        colour, points, person, keypoints, joints, [str(n) for n in body.joint_names], body, region, region_names, rng
    )
    top = label == TOP
    colour[top] = _fabric(points[top], person.pattern, person.top_colours, rng)
    bottom = label == BOTTOM
    if person.bottom == "skirt":
        colour[bottom] = _fabric(points[bottom], "plaid", (person.bottom_colour, (0.9, 0.85, 0.7)), rng)
    else:
        twill = 0.9 + 0.1 * np.sin(2 * np.pi * (points[bottom, 0] + points[bottom, 1]) / 0.006)
        colour[bottom] = np.array(person.bottom_colour) * (twill + 0.08 * _noise(points[bottom], 0.02, rng))[:, None]
    shoes = label == SHOES
    colour[shoes] = np.array([0.12, 0.10, 0.09]) * (1 + 0.2 * _noise(points[shoes], 0.01, rng))[:, None]

    texture = np.zeros((size, size, 3))
    texture[covered] = np.clip(colour, 0, 1)
    return _fill_empty(texture, covered).astype(np.float32)


def _face_detail(colour, points, person: Subject, keypoints, joints, joint_names, body, region, region_names, rng):
    """Hair, eyebrows, lips, eyes and the inside of the mouth, painted in place on `colour` (P, 3)."""
    index = {name: k for k, name in enumerate(KEYPOINT_NAMES)}
    head = joints[joint_names.index("head")]
    brows = [keypoints[[index[f"face_{side}_eyebrow_{k}"] for k in range(5)]] for side in ("right", "left")]
    brow_y = max(b[:, 1].max() for b in brows)
    ears = keypoints[[index["left_ear"], index["right_ear"]]]
    on_head = np.linalg.norm(points - (head + [0, 0.06, 0]), axis=1) < 0.14
    hair = on_head & (
        (points[:, 1] > brow_y + 0.03)
        | ((points[:, 2] < ears[:, 2].mean() + 0.01) & (points[:, 1] > ears[:, 1].mean() - 0.04))
    )
    hair &= region == 0
    strands = 1 + 0.15 * np.sin(2 * np.pi * points[:, 0] / 0.003) * _noise(points, 0.02, rng)
    colour[hair] = np.array(person.hair) * strands[hair, None]
    for brow in brows:
        distance = _polyline_distance(points, brow)
        colour[(distance < 0.004) & (points[:, 2] > head[2])] = np.array(person.hair) * 0.9
    lips = keypoints[[index[f"face_outer_lip_{k}"] for k in range(12)]]
    in_lips = _inside_polygon(points[:, :2], lips[:, :2]) & (points[:, 2] > lips[:, 2].min() - 0.01) & (region == 0)
    colour[in_lips] = colour[in_lips] * 0.55 + np.array([0.75, 0.25, 0.28]) * 0.45
    eyeball = region == region_names.index("eyeballs")
    for side in ("L", "R"):
        centre = joints[joint_names.index(f"eye.{side}")]
        direction = points - centre
        direction /= np.linalg.norm(direction, axis=1, keepdims=True).clip(1e-9)
        mine = eyeball & (np.linalg.norm(points - centre, axis=1) < 0.03)
        colour[mine] = [0.93, 0.92, 0.90]
        colour[mine & (direction[:, 2] > np.cos(np.radians(24)))] = np.array(person.hair) * 0.8 + 0.1
        colour[mine & (direction[:, 2] > np.cos(np.radians(10)))] = [0.03, 0.03, 0.03]
    for name, value in (
        ("mouth_cavity", (0.45, 0.12, 0.12)),
        ("tongue", (0.75, 0.35, 0.35)),
        ("eye_sockets", (0.35, 0.2, 0.18)),
    ):
        if name in region_names:
            colour[region == region_names.index(name)] = value


def _fabric(points: np.ndarray, pattern: str, colours, rng) -> np.ndarray:
    """Colours (P, 3) of a woven fabric with a pattern ('stripes', 'checks', 'dots', 'plaid') at rest points (P, 3)."""
    first, second = np.array(colours[0]), np.array(colours[1])
    x, y = points[:, 0], points[:, 1]
    if pattern == "stripes":
        mix = (np.sin(2 * np.pi * y / 0.05) > 0.3).astype(float)
    elif pattern == "checks":
        mix = ((np.sin(2 * np.pi * x / 0.06) > 0) ^ (np.sin(2 * np.pi * y / 0.06) > 0)).astype(float)
    elif pattern == "dots":
        cell = np.stack([np.mod(x, 0.05) - 0.025, np.mod(y, 0.05) - 0.025], axis=1)
        mix = (np.linalg.norm(cell, axis=1) < 0.011).astype(float)
    else:  # plaid: two crossing stripe sets
        mix = 0.5 * (np.sin(2 * np.pi * x / 0.08) > 0.5) + 0.5 * (np.sin(2 * np.pi * y / 0.08) > 0.5)
    base = first * (1 - mix[:, None]) + second * mix[:, None]
    weave = 1 + 0.06 * np.sin(2 * np.pi * x / 0.004) * np.sin(2 * np.pi * y / 0.004) + 0.05 * _noise(points, 0.015, rng)
    return base * weave[:, None]


def _noise(points: np.ndarray, wavelength: float, rng: np.random.Generator, waves: int = 6) -> np.ndarray:
    """(P,) smooth pseudo-random field in about [-1, 1] with features of `wavelength` metres (a sum of plane waves)."""
    directions = rng.normal(size=(waves, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    scales = wavelength * rng.uniform(0.7, 1.4, waves)
    phases = rng.uniform(0, 2 * np.pi, waves)
    return np.sin(2 * np.pi * (points @ directions.T) / scales + phases).sum(1) / np.sqrt(waves)


def _majority(labels: np.ndarray, corners: np.ndarray, weights: np.ndarray, count: int) -> np.ndarray:
    """Per texel, the label carrying most barycentric weight among its face's corners."""
    votes = np.zeros((len(corners), count))
    for j in range(3):
        np.add.at(votes, (np.arange(len(corners)), labels[corners[:, j]]), weights[:, j])
    return votes.argmax(1)


def _polyline_distance(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    distance = np.full(len(points), np.inf)
    for a, b in zip(line[:-1], line[1:]):
        t = np.clip(((points - a) @ (b - a)) / ((b - a) @ (b - a)), 0, 1)
        distance = np.minimum(distance, np.linalg.norm(points - (a + t[:, None] * (b - a)), axis=1))
    return distance


def _inside_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """(P,) bool: 2-D points inside a closed polygon (even-odd rule)."""
    inside = np.zeros(len(points), dtype=bool)
    x, y = points[:, 0], points[:, 1]
    for (x0, y0), (x1, y1) in zip(polygon, np.roll(polygon, -1, axis=0)):
        crosses = (y0 > y) != (y1 > y)
        at = x0 + (y - y0) * (x1 - x0) / np.where(y1 == y0, 1e-12, y1 - y0)
        inside ^= crosses & (x < at)
    return inside


def _fill_empty(texture: np.ndarray, covered: np.ndarray) -> np.ndarray:
    """Give texels outside every UV triangle the colour of the nearest covered texel, so that bilinear lookups at
    island borders do not bleed black."""
    from scipy.ndimage import distance_transform_edt

    _, (rows, columns) = distance_transform_edt(~covered, return_indices=True)
    return texture[rows, columns]
