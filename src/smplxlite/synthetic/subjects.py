"""Synthetic subjects: body shapes, garments as offsets from the body with pose-dependent wrinkles and, when loose,
their own skinning weights, and procedural textures (skin with face detail, fabric patterns) in the body model's UV
layout.

Garments follow the Lite-D idea of the paper: the clothed surface is the body's rest mesh plus per-vertex offsets D,
posed by the body's skinning, or by a loose garment's own weights (`garment_weights`), so the posed clothed surface
of every frame is known exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sparse
from scipy.spatial import cKDTree

from smplxlite.body.anny import PHENOTYPES, phenotypes_to_betas
from smplxlite.body.model import BodyModel
from smplxlite.mesh import adjacency

SKIN, TOP, BOTTOM, SHOES = 0, 1, 2, 3
LABEL_NAMES = ("skin", "top", "bottom", "shoes")
_TORSO = ("spine", "clavicle", "shoulder01", "pelvis", "root", "upperarm")
_LEGS = ("pelvis", "root", "upperleg", "lowerleg")
_FEET = ("foot", "toe")
_OPENING_BAND = 0.04  # metres over which a loose garment's collar, cuffs, waistband and hems hold to the body


@dataclass(frozen=True)
class Subject:
    """A synthetic person. phenotypes: anny phenotypes in [0, 1] (6,); skin, hair, top_colours (2 colours),
    bottom_colour: RGB in [0, 1]; top: 'shirt' (short sleeves) or 'long_shirt'; pattern: 'stripes', 'checks' or
    'dots'; bottom: 'trousers' or 'skirt'."""

    name: str
    phenotypes: tuple[float, ...]
    skin: tuple[float, float, float]
    hair: tuple[float, float, float]
    top: str
    pattern: str
    top_colours: tuple[tuple[float, float, float], tuple[float, float, float]]
    bottom: str
    bottom_colour: tuple[float, float, float]

    def betas(self, num_shape: int) -> np.ndarray:
        """Shape coefficients (num_shape,): the 6 phenotype components, residual components zero."""
        betas = np.zeros(num_shape)
        betas[: len(PHENOTYPES)] = phenotypes_to_betas(np.array(self.phenotypes))
        return betas


SUBJECTS = (
    Subject(
        "s01",
        (0.15, 0.55, 0.5, 0.45, 0.55, 0.5),
        (0.86, 0.67, 0.55),
        (0.20, 0.12, 0.07),
        "shirt",
        "stripes",
        ((0.80, 0.22, 0.18), (0.95, 0.92, 0.85)),
        "trousers",
        (0.16, 0.24, 0.45),
    ),
    Subject(
        "s02",
        (0.9, 0.6, 0.65, 0.55, 0.6, 0.55),
        (0.62, 0.44, 0.32),
        (0.06, 0.05, 0.05),
        "long_shirt",
        "checks",
        ((0.15, 0.45, 0.30), (0.85, 0.85, 0.80)),
        "trousers",
        (0.25, 0.22, 0.20),
    ),
    Subject(
        "s03",
        (0.05, 0.45, 0.4, 0.6, 0.4, 0.45),
        (0.95, 0.80, 0.70),
        (0.55, 0.35, 0.15),
        "shirt",
        "dots",
        ((0.95, 0.85, 0.30), (0.20, 0.20, 0.35)),
        "skirt",
        (0.55, 0.12, 0.25),
    ),
    Subject(
        "s04",
        (0.8, 0.75, 0.45, 0.7, 0.45, 0.5),
        (0.45, 0.30, 0.22),
        (0.30, 0.30, 0.30),
        "long_shirt",
        "stripes",
        ((0.20, 0.30, 0.70), (0.90, 0.90, 0.95)),
        "trousers",
        (0.35, 0.30, 0.22),
    ),
    Subject(
        "s05",
        (0.35, 0.5, 0.55, 0.4, 0.7, 0.6),
        (0.78, 0.58, 0.45),
        (0.10, 0.08, 0.06),
        "shirt",
        "checks",
        ((0.60, 0.20, 0.55), (0.95, 0.95, 0.95)),
        "skirt",
        (0.10, 0.10, 0.12),
    ),
)


def subject(name: str) -> Subject:
    """The subject named `name` (s01 ... s05); other names get a subject of their own, drawn from the name."""
    for candidate in SUBJECTS:
        if candidate.name == name:
            return candidate
    index = sum(map(ord, name)) % len(SUBJECTS)
    return SUBJECTS[index]


@dataclass
class Garments:
    """labels: (N,) SKIN, TOP, BOTTOM or SHOES per vertex; offsets: (N, 3) rest-pose displacement D in metres."""

    labels: np.ndarray
    offsets: np.ndarray


def dress(body: BodyModel, person: Subject, vertices: np.ndarray, normals: np.ndarray, joints: np.ndarray) -> Garments:
    """Garment labels and rest-pose offsets of `person` on the shaped rest mesh vertices (N, 3) with unit normals
    (N, 3) and rest joints (K, 3)."""
    names = [str(n) for n in body.joint_names]
    head_y = joints[names.index("neck01"), 1]
    hip_y = joints[names.index("upperleg01.L"), 1]
    knee_y = joints[names.index("lowerleg01.L"), 1]
    ankle_y = joints[names.index("foot.L"), 1]
    torso_bones = _bones(names, _TORSO + (("lowerarm",) if person.top == "long_shirt" else ()))
    on_torso = body.weights[:, torso_bones].sum(1) > 0.5
    on_legs = body.weights[:, _bones(names, _LEGS)].sum(1) > 0.5
    on_feet = body.weights[:, _bones(names, _FEET)].sum(1) > 0.5
    y = vertices[:, 1]
    labels = np.full(len(vertices), SKIN)
    bottom_end = knee_y - 0.06 if person.bottom == "skirt" else ankle_y + 0.05
    labels[on_legs & (y < hip_y + 0.12) & (y > bottom_end)] = BOTTOM
    labels[on_torso & (y < head_y - 0.03) & (y > hip_y - 0.04)] = TOP
    labels[on_feet & (y < ankle_y + 0.04)] = SHOES
    offsets = np.zeros_like(vertices)
    hem = np.clip((hip_y + 0.06 - y) / 0.1, 0, 1)  # the shirt hangs looser towards its hem
    offsets[labels == TOP] = normals[labels == TOP] * (0.010 + 0.012 * hem[labels == TOP, None])
    offsets[labels == SHOES] = normals[labels == SHOES] * 0.006
    bottom = labels == BOTTOM
    if person.bottom == "skirt":
        pelvis = joints[names.index("root")]
        outward = vertices[bottom] - pelvis
        outward[:, 1] = 0.0
        outward /= np.linalg.norm(outward, axis=1, keepdims=True).clip(1e-6)
        flare = 0.008 + 0.3 * np.clip(hip_y - y[bottom], 0, None)
        offsets[bottom] = outward * flare[:, None]
    else:
        offsets[bottom] = normals[bottom] * 0.008
    return Garments(labels, offsets)


def wrinkles(
    body: BodyModel,
    garments: Garments,
    vertices: np.ndarray,
    normals: np.ndarray,
    joints: np.ndarray,
    rotations: np.ndarray,
    amplitude: float = 0.004,
    wavelength: float = 0.025,
) -> np.ndarray:
    """Pose-dependent rest-pose offsets (N, 3) of the cloth near elbows, knees and hips: folds across the limb whose
    depth grows with the joint's bend. rotations: (K, 3, 3) local joint rotations of the frame."""
    names = [str(n) for n in body.joint_names]
    offsets = np.zeros_like(vertices)
    dressed = garments.labels != SKIN
    for joint, child in (("lowerarm01", "wrist"), ("lowerleg01", "foot"), ("upperleg01", "lowerleg01")):
        for side in ("L", "R"):
            k, c = names.index(f"{joint}.{side}"), names.index(f"{child}.{side}")
            bend = np.arccos(np.clip((np.trace(rotations[k]) - 1) / 2, -1, 1)) / (np.pi / 2)
            axis = joints[c] - joints[k]
            axis /= np.linalg.norm(axis)
            along = (vertices - joints[k]) @ axis
            radial = np.linalg.norm(vertices - joints[k] - along[:, None] * axis, axis=1)
            near = np.exp(-((along / 0.08) ** 2)) * (radial < 0.12) * dressed
            offsets += (
                normals * (amplitude * bend * near * (0.5 + 0.5 * np.sin(2 * np.pi * along / wavelength)))[:, None]
            )
    return offsets


def garment_weights(body: BodyModel, garments: Garments, vertices: np.ndarray, slack: float) -> np.ndarray:
    """Skinning weights (N, K) of a loose garment: the body's weights averaged over about `slack` metres along each
    garment's surface, so that its cloth is not bound to the nearest bone but bridges the joints it spans, as a shirt
    over a bent elbow or a raised arm does. At its openings (collar, cuffs, waistband, hems: where another label begins)
    a garment holds to the body and loosens over 4 cm from there, so the clothed surface stays continuous. Skin and
    shoes keep the body's weights; slack 0 gives the body's weights (garments skinned as the body is). vertices: the
    shaped rest mesh (N, 3). Rows stay convex combinations of the body's rows."""
    weights = np.asarray(body.weights, dtype=np.float64)
    if slack <= 0:
        return weights.copy()
    labels = garments.labels
    loose = (labels == TOP) | (labels == BOTTOM)
    edges = adjacency(np.asarray(body.f), len(vertices)).tocoo()
    within = loose[edges.row] & (labels[edges.row] == labels[edges.col])
    rows, cols = edges.row[within], edges.col[within]
    degree = np.bincount(rows, minlength=len(vertices)).astype(np.float64)
    step = sparse.csr_matrix((0.5 / degree[rows], (rows, cols)), shape=(len(vertices), len(vertices))) + sparse.diags(
        np.where(degree > 0, 0.5, 1.0)
    )
    mean_edge = float(np.linalg.norm(vertices[rows] - vertices[cols], axis=1).mean())
    # a lazy random walk (stay, or step to a neighbour on the same garment, at even odds) spreads by about
    # mean_edge * sqrt(steps / 2)
    averaged = weights.copy()
    for _ in range(int(np.ceil(2 * (slack / mean_edge) ** 2))):
        averaged = step @ averaged
    opening = np.zeros(len(vertices))
    for label in (TOP, BOTTOM):
        inside = labels == label
        if inside.any() and (~inside).any():
            opening[inside] = cKDTree(vertices[~inside]).query(vertices[inside])[0]
    # the ring next to an opening is bound, and the cloth loosens over the band beyond it
    hold = (np.clip((opening - mean_edge) / _OPENING_BAND, 0, 1) * loose)[:, None]
    return (1 - hold) * weights + hold * averaged


def _bones(names: list[str], prefixes: tuple[str, ...]) -> list[int]:
    return [k for k, name in enumerate(names) if name.startswith(prefixes)]
