"""Keypoints and regions on anny's mesh, found from its rig, its face segmentation and its geometry.

All positions are in the body frame of `smplxlite.body.anny` (y up, facing +z, the body's left at +x), metres, on the
neutral rest mesh; every keypoint becomes a regressor row over vertices or joints, so it follows shape, expression and
pose. The face landmarks follow the 68-point scheme less its contour and pupils, ordered as seen from the front
(increasing x, image left to right for a camera facing the person): eyes and lips from the borders between skin and
anny's eye and mouth cavities, the rest by frontal ray casting at positions measured from those borders.
"""

from __future__ import annotations

import numpy as np

from smplxlite.body.keypoints import FINGERS, KeypointSources
from smplxlite.body.model import REGION_NAMES
from smplxlite.body.regions import visibility

# anny segmentation labels of faces that are not skin seen from outside
EYEBALL_LABELS = ("eye_back.L", "eye_front.L", "eye_back.R", "eye_front.R")
CAVITY_LABELS = EYEBALL_LABELS + ("eye_cavity.L", "eye_cavity.R", "mouth_cavity", "tongue")
_SIDES = {"left": "L", "right": "R"}
# BODY25 joints at anny bone heads
_BODY_JOINTS = {
    "neck": "neck01",
    "right_shoulder": "upperarm01.R",
    "right_elbow": "lowerarm01.R",
    "right_wrist": "wrist.R",
    "left_shoulder": "upperarm01.L",
    "left_elbow": "lowerarm01.L",
    "left_wrist": "wrist.L",
    "right_hip": "upperleg01.R",
    "right_knee": "lowerleg01.R",
    "right_ankle": "foot.R",
    "left_hip": "upperleg01.L",
    "left_knee": "lowerleg01.L",
    "left_ankle": "foot.L",
}
_COCO_POINTS = ("nose", "left_eye", "right_eye", "left_ear", "right_ear")
# anny numbers fingers from the thumb (finger1) to the little finger (finger5), three bones each.
_FINGER_BONES = dict(zip(FINGERS, ("finger1", "finger2", "finger3", "finger4", "finger5")))
# (bone of the tip, bone before it) of the big and the small toe
_TOE_BONES = {"big_toe": ("toe1-2", "toe1-1"), "small_toe": ("toe5-3", "toe5-2")}
# Nostrils and toe seams are folds: vertices seen from under this fraction of ray directions, where an open surface
# is seen from about half of them (measured on anny's neutral mesh: nostrils 0.12-0.2, between the toes 0-0.15).
NOSTRIL_VISIBILITY = 0.2
TOE_SEAM_VISIBILITY = 0.15
# Nostrils lie within this distance (metres) of anny's COCO nose point, below it.
NOSTRIL_RADIUS = 0.025


def anny_regions(arrays, vertices: np.ndarray, directions: int = 256) -> tuple[np.ndarray, np.ndarray]:
    """Per-vertex regions (N,) of REGION_NAMES and the names: eyeballs, eye sockets, mouth cavity and tongue from anny's
    face segmentation (vertices whose faces all carry the label), nostrils and toe seams from visibility (folds near
    the nose tip and between the toes), and 'hidden' for any other vertex no outside ray reaches.

    arrays: AnnyArrays; vertices: (N, 3) the neutral rest mesh."""
    faces = arrays.faces
    names = list(REGION_NAMES)
    regions = np.zeros(len(vertices), dtype=np.int32)
    seen = visibility(vertices, faces, directions)
    groups = {
        "tongue": ("tongue",),
        "eyeballs": EYEBALL_LABELS,
        "mouth_cavity": ("mouth_cavity",),
        "eye_sockets": ("eye_cavity.L", "eye_cavity.R"),
    }
    for region, labels in groups.items():
        free = regions == 0
        regions[free & _vertices_only_in(faces, np.isin(arrays.face_labels, labels), len(vertices))] = names.index(
            region
        )
    regions[(regions == 0) & _near_nose(arrays, vertices) & (seen < NOSTRIL_VISIBILITY)] = names.index("nostrils")
    toe_bones = [k for k, name in enumerate(arrays.bone_names) if name.startswith("toe")]
    on_toes = arrays.weights[:, toe_bones].sum(axis=1) > 0.5
    regions[(regions == 0) & on_toes & (seen < TOE_SEAM_VISIBILITY)] = names.index("toe_seams")
    regions[(regions == 0) & (seen == 0.0)] = names.index("hidden")
    return regions, np.array(names)


def anny_keypoint_regressor(arrays, vertices: np.ndarray, joints: np.ndarray, regions: np.ndarray) -> np.ndarray:
    """(118, N + K) keypoint regressor on anny: body25 from bone heads and anny's COCO surface points, toes and heels
    from extreme vertices of the foot bones, hands from finger bone heads and fingertip vertices, the 51 face points
    from the eye and mouth borders and frontal ray casting.

    arrays: AnnyArrays; vertices: (N, 3) neutral rest mesh; joints: (K, 3) its bone heads; regions: (N,) from
    `anny_regions` (the nostrils place the base of the nose)."""
    bones = {name: k for k, name in enumerate(arrays.bone_names)}
    sources = KeypointSources(len(vertices), len(joints))
    for name, bone in _BODY_JOINTS.items():
        sources.joint(name, bones[bone])
    sources.blend("mid_hip", [("joint", bones["upperleg01.L"], 0.5), ("joint", bones["upperleg01.R"], 0.5)])
    for name in _COCO_POINTS:
        ids = np.flatnonzero(arrays.coco_regressor[name])
        sources.vertices(name, ids, arrays.coco_regressor[name][ids])
    dominant = np.argmax(arrays.weights, axis=1)
    for side, suffix in _SIDES.items():
        for toe, (bone, before) in _TOE_BONES.items():
            sources.vertex(
                f"{side}_{toe}",
                _tip_vertex(vertices, joints, dominant, bones[f"{bone}.{suffix}"], bones[f"{before}.{suffix}"]),
            )
        sources.vertex(f"{side}_heel", _heel_vertex(vertices, dominant == bones[f"foot.{suffix}"]))
        sources.joint(f"{side}_hand_wrist", bones[f"wrist.{suffix}"])
        for finger, bone in _FINGER_BONES.items():
            for k in (1, 2, 3):
                sources.joint(f"{side}_hand_{finger}_{k}", bones[f"{bone}-{k}.{suffix}"])
            tip = _tip_vertex(vertices, joints, dominant, bones[f"{bone}-3.{suffix}"], bones[f"{bone}-2.{suffix}"])
            sources.vertex(f"{side}_hand_{finger}_4", tip)
    nostrils = regions == list(REGION_NAMES).index("nostrils")
    for name, (ids, weights) in face_landmarks(arrays, vertices, nostrils).items():
        sources.vertices(f"face_{name}", ids, weights)
    return sources.matrix()


def face_landmarks(arrays, vertices: np.ndarray, nostrils: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The 51 face points of smplxlite.body.keypoints.FACE51 as {name: (vertex ids, weights)} on the neutral mesh.

    nostrils: (N,) bool, the nostril vertices (their extent gives the width and height of the nose base)."""
    faces, labels = arrays.faces, arrays.face_labels
    skin = ~np.isin(labels, CAVITY_LABELS)
    caster = _FrontalCaster(vertices, faces[skin])
    points: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    eyes = {}
    for side, suffix in (("right", "R"), ("left", "L")):
        eyes[side] = _Border(vertices, _border_vertices(faces, skin, labels == f"eye_cavity.{suffix}"))
        for k, point in enumerate(eyes[side].ring(upper=(1 / 3, 2 / 3), lower=(2 / 3, 1 / 3))):
            points[f"{side}_eye_{k}"] = point
    mouth = _Border(vertices, _border_vertices(faces, skin, labels == "mouth_cavity"))
    for k, point in enumerate(mouth.ring(upper=(0.25, 0.5, 0.75), lower=(0.75, 0.5, 0.25))):
        points[f"inner_lip_{k}"] = point

    eye_width = np.mean([eyes[side].width for side in eyes])
    eye_line = np.mean([eyes[side].centre[1] for side in eyes])
    midline = np.mean([eyes[side].centre[0] for side in eyes])
    # Eyebrows: an arch over each eye, from the outer end (right brow) or inner end (left brow), increasing x.
    for side, sign in (("right", -1.0), ("left", 1.0)):
        eye = eyes[side]
        outer, inner = eye.centre[0] + sign * 0.65 * eye_width, eye.centre[0] - sign * 0.45 * eye_width
        xs = np.linspace(min(outer, inner), max(outer, inner), 5)
        t = (xs - xs[0]) / (xs[-1] - xs[0])
        ys = eye.top + 0.7 * eye_width + 0.12 * eye_width * np.sin(np.pi * (t if side == "left" else 1 - t) ** 0.8)
        for k, (x, y) in enumerate(zip(xs, ys)):
            points[f"{side}_eyebrow_{k}"] = caster.hit(x, y)
    # Nose: the tip is the most forward skin point on the midline between the eyes and the mouth.
    tip_y = caster.most_forward(midline, mouth.top, eye_line)
    for k, y in enumerate(np.linspace(eye_line, tip_y, 4)):
        points[f"nose_bridge_{k}"] = caster.hit(midline, y)
    # Nose base: from the columella (centre) out to the alae, just below the nostrils and about 1.5 times as wide.
    if not nostrils.any():
        raise ValueError("anny mesh: no nostril vertices found; the nose base cannot be placed")
    alae = 1.5 * float(np.abs(vertices[nostrils, 0] - midline).max())
    base_y = float(vertices[nostrils, 1].min()) - 0.15 * alae
    for k, (dx, dy) in enumerate(zip((-1.0, -0.5, 0.0, 0.5, 1.0), (0.3, 0.1, 0.0, 0.1, 0.3))):
        points[f"nose_bottom_{k}"] = caster.hit(midline + dx * alae, base_y + dy * alae)
    # Outer lips: the vermilion border around the inner lip line, widest at the centre.
    half_width = 0.5 * mouth.width
    corner_out = 0.06 * mouth.width
    lefts, rights = mouth.left[0] - corner_out, mouth.right[0] + corner_out
    fractions_upper, fractions_lower = (1 / 6, 2 / 6, 3 / 6, 4 / 6, 5 / 6), (5 / 6, 4 / 6, 3 / 6, 2 / 6, 1 / 6)
    outer = [caster.hit(lefts, mouth.left[1])]
    for f in fractions_upper:
        x = lefts + f * (rights - lefts)
        outer.append(caster.hit(x, mouth.upper_at(x) + 0.32 * half_width * np.sin(np.pi * f) ** 0.7))
    outer.append(caster.hit(rights, mouth.right[1]))
    for f in fractions_lower:
        x = lefts + f * (rights - lefts)
        outer.append(caster.hit(x, mouth.lower_at(x) - 0.42 * half_width * np.sin(np.pi * f) ** 0.8))
    for k, point in enumerate(outer):
        points[f"outer_lip_{k}"] = point
    return points


class _Border:
    """A closed border (eye opening, inner lip line) on the mesh: its vertices split into an upper and a lower chain
    at the two corners (the vertices of least and greatest x)."""

    def __init__(self, vertices: np.ndarray, ids: np.ndarray):
        if len(ids) < 6:
            raise ValueError(f"anny mesh: a border of the face has {len(ids)} vertices, expected a closed loop")
        self.vertices = vertices
        self.ids = ids
        points = vertices[ids]
        self.left_id, self.right_id = ids[np.argmin(points[:, 0])], ids[np.argmax(points[:, 0])]
        self.left, self.right = vertices[self.left_id], vertices[self.right_id]
        t = (points[:, 0] - self.left[0]) / (self.right[0] - self.left[0])
        corner_line = self.left[1] + t * (self.right[1] - self.left[1])
        upper, lower = points[:, 1] >= corner_line, points[:, 1] < corner_line
        self.upper = ids[upper][np.argsort(points[upper, 0])]
        self.lower = ids[lower][np.argsort(points[lower, 0])]
        self.width = float(self.right[0] - self.left[0])
        self.centre = 0.5 * (self.left + self.right)
        self.top = float(points[:, 1].max())

    def ring(self, upper: tuple[float, ...], lower: tuple[float, ...]) -> list[tuple[np.ndarray, np.ndarray]]:
        """Points of the 68-point order: left corner, upper chain at x fractions `upper`, right corner, lower chain
        at x fractions `lower`; each as (vertex ids, weights) interpolating between neighbouring border vertices."""
        points = [(np.array([self.left_id]), np.array([1.0]))]
        points += [self._at(self.upper, f) for f in upper]
        points.append((np.array([self.right_id]), np.array([1.0])))
        points += [self._at(self.lower, f) for f in lower]
        return points

    def upper_at(self, x: float) -> float:
        return float(np.interp(x, self.vertices[self.upper, 0], self.vertices[self.upper, 1]))

    def lower_at(self, x: float) -> float:
        return float(np.interp(x, self.vertices[self.lower, 0], self.vertices[self.lower, 1]))

    def _at(self, chain: np.ndarray, fraction: float) -> tuple[np.ndarray, np.ndarray]:
        x = self.left[0] + fraction * self.width
        xs = self.vertices[chain, 0]
        after = int(np.clip(np.searchsorted(xs, x), 1, len(chain) - 1))
        span = xs[after] - xs[after - 1]
        weight = 0.5 if span <= 0 else float(np.clip((x - xs[after - 1]) / span, 0.0, 1.0))
        return chain[[after - 1, after]], np.array([1.0 - weight, weight])


class _FrontalCaster:
    """Rays cast along -z at (x, y) onto the skin of the face; hits become barycentric weights on a triangle."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        import open3d as o3d

        self.faces = faces
        self.front = float(vertices[:, 2].max()) + 0.5
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(o3d.core.Tensor(vertices.astype(np.float32)), o3d.core.Tensor(faces.astype(np.uint32)))

    def cast(self, xs: np.ndarray, ys: np.ndarray) -> dict[str, np.ndarray]:
        import open3d as o3d

        rays = np.zeros((len(xs), 6), dtype=np.float32)
        rays[:, 0], rays[:, 1], rays[:, 2], rays[:, 5] = xs, ys, self.front, -1.0
        return {key: value.numpy() for key, value in self.scene.cast_rays(o3d.core.Tensor(rays)).items()}

    def hit(self, x: float, y: float) -> tuple[np.ndarray, np.ndarray]:
        result = self.cast(np.array([x]), np.array([y]))
        if not np.isfinite(result["t_hit"][0]):
            raise ValueError(f"anny mesh: no skin in front at x={x:.3f} m, y={y:.3f} m")
        u, v = result["primitive_uvs"][0]
        return self.faces[int(result["primitive_ids"][0])], np.array([1.0 - u - v, u, v])

    def most_forward(self, x: float, low: float, high: float, steps: int = 200) -> float:
        """y in [low, high] (metres) where the skin on the vertical line at x comes furthest forward."""
        ys = np.linspace(low, high, steps)
        depth = self.cast(np.full(steps, x), ys)["t_hit"]
        return float(ys[np.nanargmin(np.where(np.isfinite(depth), depth, np.nan))])


def _border_vertices(faces: np.ndarray, skin: np.ndarray, cavity: np.ndarray) -> np.ndarray:
    """Vertex ids shared by skin faces and cavity faces (masks (F,) bool)."""
    return np.intersect1d(faces[skin].reshape(-1), faces[cavity].reshape(-1))


def _vertices_only_in(faces: np.ndarray, face_mask: np.ndarray, num_vertices: int) -> np.ndarray:
    """(N,) bool: vertices all of whose faces are in face_mask (vertices on no face are excluded)."""
    inside, outside = np.zeros(num_vertices, bool), np.zeros(num_vertices, bool)
    inside[faces[face_mask].reshape(-1)] = True
    outside[faces[~face_mask].reshape(-1)] = True
    return inside & ~outside


def _coco_point(arrays, vertices: np.ndarray, name: str) -> np.ndarray:
    return arrays.coco_regressor[name] @ vertices


def _tip_vertex(vertices, joints, dominant, bone: int, before: int) -> int:
    """The vertex skinned mostly to `bone` that lies furthest along the direction from the head of `before` to its
    head."""
    ids = np.flatnonzero(dominant == bone)
    if len(ids) == 0:
        raise ValueError(f"anny mesh: no vertex is skinned mostly to bone {bone}")
    direction = joints[bone] - joints[before]
    return int(ids[np.argmax((vertices[ids] - joints[bone]) @ direction)])


def _heel_vertex(vertices: np.ndarray, on_foot: np.ndarray, sole: float = 0.02) -> int:
    """The rearmost vertex (least z) of the foot among those within `sole` metres of its lowest point."""
    ids = np.flatnonzero(on_foot)
    low = ids[vertices[ids, 1] < vertices[ids, 1].min() + sole]
    return int(low[np.argmin(vertices[low, 2])])


def _near_nose(arrays, vertices: np.ndarray) -> np.ndarray:
    """(N,) bool: vertices within NOSTRIL_RADIUS of anny's COCO nose point and at least 5 mm below it."""
    nose = _coco_point(arrays, vertices, "nose")
    return (np.linalg.norm(vertices - nose, axis=1) < NOSTRIL_RADIUS) & (vertices[:, 1] < nose[1] - 0.005)
