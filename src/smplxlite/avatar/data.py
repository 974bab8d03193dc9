"""The avatar's dataset (stage 13, docs/avatar.md): per subject, every fitted frame of its actions as the CVAE reads
it, and the UV-space layout of the Lite model that turns vertices, joints and keypoints into feature maps.

One file per subject, `results/<subject>/avatar_data/dataset.npz` (compressed, no pickles), with F frames, N Lite
vertices, K joints, S = `avatar.uv_size`:

    actions (F,) text, split (F,) text ('train'/'test'), frames (F,) int32      which frame each row is
    v_shaped (F, N, 3) float32       the rest-pose body of the frame's action (its body fit's betas), metres
    offsets (F, N, 3) float32        D of Eq. 4 (written by Lite-D; aligned, below): G_i = v_shaped + offsets
    betas (F, B), expression (F, E), pose (F, K, 3) axis-angle, transl (F, 3)    the body fit of the frame
    face (F, 51, 3) float32, face_valid (F, 51) bool   triangulated face keypoints in the head joint's rest frame
    texture (F, S, S, 3) uint8, seen (F, S, S) bool    the Lite-D texture at S and the texels its views saw
    mean_texture (S, S, 3) float32, uv_mask (S, S) bool     the subject's mean texture (unseen texels filled,
                                     `filled_texture`) and M_T at S
    mean_texture_full (H, W, 3) float32    the same mean texture at the Lite-D textures' resolution, which the
                                     naive avatar and the network's texture render with
    skipped (A,) text                frames without a Lite-D texture, '<action>/<frame>', counted and left out

The avatar's rig (`smplxlite.avatar.rig`) puts every frame on the subject's one body, the mean of its training frames'
betas (the subject's shape that every body fit holds, or their mean where each action fits its own), and averages the
training frames' offsets on that body into the naive avatar's geometry and the CVAE's template.

With `avatar.texture_alignment` rounds (`smplxlite.avatar.align`) each frame's texture, seen texels and offsets are
aligned to the subject's mean texture before they are stored: the same surface showing the same colours, with each
vertex and texel where the mean shows the same material, and the mean texture is that of the aligned training frames.
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from smplxlite.avatar import AvatarError
from smplxlite.avatar.align import UVFlowAligner
from smplxlite.body.keypoints import FACE
from smplxlite.body.lbs import LBS, axis_angle_to_matrix
from smplxlite.body.model import BodyModel
from smplxlite.mesh import island_taps, rasterize_uv, texel_islands, uv_islands, uv_pixels, vertex_uv_pairs

log = logging.getLogger(__name__)

# face keypoints spread into UV within this distance of their anchor on the rest body (metres), Gaussian falloff
FACE_RADIUS = 0.03
HEAD_JOINT = "head"


@dataclass
class ActionInputs:
    """One action of a subject for the dataset: split ('train'/'test'), frames, and the stage folders that hold
    them (Lite-D and Lite-D texture chunk folders, the triangulation chunk folders, the body fit folder)."""

    action: str
    split: str
    frames: list[int]
    lited: list
    lited_textured: list
    triangulation: list
    body_fit: str


@dataclass
class AvatarDataset:
    """The arrays of a dataset file (shapes in the module docstring)."""

    actions: np.ndarray
    split: np.ndarray
    frames: np.ndarray
    v_shaped: np.ndarray
    offsets: np.ndarray
    betas: np.ndarray
    expression: np.ndarray
    pose: np.ndarray
    transl: np.ndarray
    face: np.ndarray
    face_valid: np.ndarray
    texture: np.ndarray
    seen: np.ndarray
    mean_texture: np.ndarray
    uv_mask: np.ndarray
    mean_texture_full: np.ndarray
    skipped: np.ndarray

    @property
    def uv_size(self) -> int:
        return int(self.texture.shape[1])

    def rows(self, split: str) -> np.ndarray:
        """Indices of the frames of `split` ('train' or 'test')."""
        return np.flatnonzero(self.split == split)

    def face_mean(self) -> np.ndarray:
        """(51, 3) each face keypoint's mean position (head frame) over the training frames that have it."""
        train = self.rows("train")
        valid = self.face_valid[train][..., None]
        total = (self.face[train] * valid).sum(0)
        return np.where(valid.sum(0) > 0, total / np.maximum(valid.sum(0), 1), 0.0).astype(np.float32)


def check_uv_size(dataset: AvatarDataset, path, uv_size: int) -> None:
    """A dataset made at another UV size than avatar.uv_size is an AvatarError naming the file and the fix."""
    if dataset.uv_size != uv_size:
        raise AvatarError(f"{path}: dataset UV size {dataset.uv_size}, avatar.uv_size {uv_size}; rerun avatar_dataset")


def segmentation_folder(folders: list, frame: int):
    """The segmentation chunk folder among `folders` that holds the RGB masks of `frame`, None when none does."""
    return next((folder for folder in folders if list((Path(folder) / "rgb").glob(f"*/{frame:06d}.png"))), None)


def folder_with(folders: list, name: str):
    """The first of `folders` that holds a file `name`, None when none does."""
    return next((folder for folder in folders if (Path(folder) / name).is_file()), None)


def dataset_key(dataset: AvatarDataset) -> str:
    """A digest of every array of the dataset: a checkpoint or a rig's poses of other data are not taken."""
    digest = hashlib.sha256()
    for name in sorted(dataclasses.fields(dataset), key=lambda field: field.name):
        digest.update(np.ascontiguousarray(getattr(dataset, name.name)).tobytes())
    return digest.hexdigest()[:16]


def save_dataset(path, dataset: AvatarDataset) -> None:
    """Write a dataset file atomically."""
    from smplxlite.io.atomic import atomic_path

    with atomic_path(path) as temporary:
        np.savez_compressed(temporary, **{name: getattr(dataset, name) for name in AvatarDataset.__annotations__})


def load_dataset(path) -> AvatarDataset:
    """Read a dataset file; a missing key or a file that is not one is an AvatarError naming it."""
    arrays = read_arrays(path, AvatarDataset.__annotations__, "an avatar dataset", "rerun avatar_dataset")
    return AvatarDataset(**arrays)


def read_arrays(path, names, what: str, remedy: str) -> dict[str, np.ndarray]:
    """The arrays `names` of the .npz file `path`, read without pickles; a missing one, or a file that is not an
    .npz, is an AvatarError that names the file, `what` it should be and the `remedy`."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [name for name in names if name not in data]
            if missing:
                raise AvatarError(f"{path}: not {what}, missing {', '.join(missing)}; {remedy}")
            return {name: data[name] for name in names}
    except (OSError, ValueError) as error:
        if isinstance(error, AvatarError):
            raise
        raise AvatarError(f"{path}: cannot read {what} ({error}); {remedy}") from error


def build_dataset(
    subject: str,
    actions: list[ActionInputs],
    model: BodyModel,
    mean_texture_dir,
    uv_size: int,
    out_path,
    alignment_rounds: int = 0,
) -> AvatarDataset:
    """The dataset of `subject` from the pipeline's own outputs (stages 7, 8, 10, 11; never gt/): every frame of
    `actions` that has a Lite-D fit and texture, at UV size `uv_size`. With `alignment_rounds` > 0 each frame's
    texture and offsets are aligned to the subject's mean texture (`smplxlite.avatar.align`), the mean taken again
    from the aligned training frames after each round, and the dataset's mean texture is the aligned one. A frame
    without a texture is skipped and counted; a subject with no training frame left is an AvatarError naming it.
    Writes `out_path`."""
    import cv2

    from smplxlite.io.body_fit import read_body_fit
    from smplxlite.io.images import read_image
    from smplxlite.io.lited import read_lited

    if not any(action.split == "train" for action in actions):
        raise AvatarError(f"subject {subject}: no action with split 'train' in captures.tsv; its avatar needs one")
    mean = read_image(Path(mean_texture_dir) / "mean_texture.png")[:, :, :3]
    mean_seen = read_image(Path(mean_texture_dir) / "uv_mask.png")[:, :, 0] > 0.5
    aligner = None
    if alignment_rounds > 0:
        size = mean.shape[0]
        aligner = UVFlowAligner(model.vt, model.ft, model.f, size, max_shift=size / 32)
        for round_ in range(alignment_rounds - 1):  # the earlier rounds only sharpen the mean that frames align to
            mean, mean_seen = _aligned_mean(aligner, mean, _training_textures(actions))
            log.info("subject %s: texture alignment round %d of %d", subject, round_ + 1, alignment_rounds)
        reference, aligned_total, aligned_count = mean, np.zeros(mean.shape), np.zeros(mean.shape[:2])
        flow_lengths = []
    lbs = LBS(model, torch.float64)
    head = _joint_index(model, HEAD_JOINT)
    kept = ("mean_texture", "uv_mask", "mean_texture_full", "skipped")
    columns = {name: [] for name in AvatarDataset.__annotations__ if name not in kept}
    skipped = []
    for action in actions:
        fit = read_body_fit(Path(action.body_fit) / "fit.npz")
        for frame in action.frames:
            lited_dir = folder_with(action.lited, f"{frame:06d}_offsets.npy")
            textured_dir = folder_with(action.lited_textured, f"{frame:06d}_seen.png")
            if lited_dir is None or textured_dir is None:
                skipped.append(f"{action.action}/{frame}")
                log.warning(
                    "%s/%s frame %d: no Lite-D %s; skipped",
                    subject,
                    action.action,
                    frame,
                    "fit" if lited_dir is None else "texture",
                )
                continue
            _, offsets = read_lited(lited_dir, frame)
            at = fit.index(frame, str(action.body_fit))
            if not np.isfinite(offsets).all():
                raise AvatarError(f"{lited_dir}/{frame:06d}_offsets.npy: frame {frame}: offsets hold NaN or inf")
            if not all(np.isfinite(a).all() for a in (fit.pose[at], fit.transl[at], fit.betas, fit.expression[at])):
                raise AvatarError(f"{action.body_fit}/fit.npz: frame {frame}: the body fit holds NaN or inf")
            as_tensor = lambda array: torch.as_tensor(np.asarray(array, np.float64)[None])  # noqa: E731
            posed = lbs(
                as_tensor(fit.betas), as_tensor(fit.expression[at]), as_tensor(fit.pose[at]), as_tensor(fit.transl[at])
            )
            texture = read_image(Path(textured_dir) / f"{frame:06d}.png")[:, :, :3]
            seen = read_image(Path(textured_dir) / f"{frame:06d}_seen.png")[:, :, 0] > 0.5
            if aligner is not None:
                flow = aligner.flow(reference, texture)
                texture, seen = aligner.warp(texture, seen, flow)
                rest = posed.v_shaped[0].numpy() + offsets
                offsets = (aligner.move_vertices(rest, flow) - posed.v_shaped[0].numpy()).astype(np.float32)
                flow_lengths.append(float(np.sqrt((flow[aligner.covered] ** 2).sum(-1).mean())))
                if action.split == "train":
                    aligned_total += texture * seen[..., None]
                    aligned_count += seen
            columns["actions"].append(action.action)
            columns["split"].append(action.split)
            columns["frames"].append(frame)
            columns["v_shaped"].append(posed.v_shaped[0].numpy())
            columns["offsets"].append(offsets)
            columns["betas"].append(fit.betas)
            columns["expression"].append(fit.expression[at])
            columns["pose"].append(fit.pose[at])
            columns["transl"].append(fit.transl[at])
            face, valid = _face_in_head_frame(
                _keypoints_of(action.triangulation, frame), posed.transforms[0, head].numpy()
            )
            columns["face"].append(face)
            columns["face_valid"].append(valid)
            columns["texture"].append(_resize(texture, uv_size, cv2.INTER_AREA))
            columns["seen"].append(_resize(seen.astype(np.float32), uv_size, cv2.INTER_AREA) > 0.99)
    if not any(split == "train" for split in columns["split"]):
        raise AvatarError(f"subject {subject}: none of its training frames has a Lite-D texture; no avatar")
    if aligner is not None:
        mean, mean_seen = _seen_mean(aligned_total, aligned_count)
        log.info(
            "subject %s: textures aligned to the mean, %d round(s), flow %.2f texels RMS per frame (median)",
            subject,
            alignment_rounds,
            float(np.median(flow_lengths)),
        )
    mean_full = filled_texture(model, mean, mean_seen, mean_texture_dir)
    arrays = {name: np.asarray(values) for name, values in columns.items()}
    arrays["texture"] = np.rint(np.clip(arrays["texture"], 0, 1) * 255).astype(np.uint8)
    for name in ("v_shaped", "offsets", "betas", "expression", "pose", "transl", "face"):
        arrays[name] = arrays[name].astype(np.float32)
    arrays["frames"] = arrays["frames"].astype(np.int32)
    dataset = AvatarDataset(
        **arrays,
        mean_texture=_resize(mean_full, uv_size, cv2.INTER_AREA).astype(np.float32),
        uv_mask=_resize(mean_seen.astype(np.float32), uv_size, cv2.INTER_AREA) > 0.5,
        mean_texture_full=mean_full,
        skipped=np.asarray(skipped, dtype=str),
    )
    save_dataset(out_path, dataset)
    log.info(
        "subject %s: %d training and %d test frames, %d skipped (no Lite-D texture), UV %d",
        subject,
        len(dataset.rows("train")),
        len(dataset.rows("test")),
        len(skipped),
        uv_size,
    )
    return dataset


def filled_texture(model: BodyModel, texture: np.ndarray, seen: np.ndarray, source) -> np.ndarray:
    """The texture (H, W, 3) with the texels that no training view saw (not `seen`, (H, W) bool) filled from the
    seen texels of their island, and seams padded: what the naive avatar and the CVAE's texture start from, so that a
    part the training views missed renders as its surroundings, not black. No seen texel is an AvatarError naming
    `source`."""
    from smplxlite.mesh import fill_holes, pad_islands

    if not seen.any():
        raise AvatarError(f"{source}: the mean texture has no valid texel (uv_mask.png is empty)")
    covered = rasterize_uv(np.asarray(model.vt), np.asarray(model.ft), texture.shape[0]).covered
    filled = fill_holes(texture, seen & covered, covered)
    return pad_islands(filled, covered, 4).astype(np.float32)


def _training_textures(actions: list[ActionInputs]):
    """(texture (S, S, 3), seen (S, S) bool) of every frame of the training actions that has a Lite-D texture."""
    from smplxlite.io.images import read_image

    for action in actions:
        if action.split != "train":
            continue
        for frame in action.frames:
            folder = folder_with(action.lited_textured, f"{frame:06d}_seen.png")
            if folder is not None:
                seen = read_image(Path(folder) / f"{frame:06d}_seen.png")[:, :, 0] > 0.5
                yield read_image(Path(folder) / f"{frame:06d}.png")[:, :, :3], seen


def _aligned_mean(aligner: UVFlowAligner, reference: np.ndarray, textures) -> tuple[np.ndarray, np.ndarray]:
    """The seen-weighted mean (S, S, 3) and its mask (S, S) of `textures` ((texture, seen) pairs) each aligned to
    `reference`."""
    total, count = np.zeros(reference.shape), np.zeros(reference.shape[:2])
    for texture, seen in textures:
        warped, warped_seen = aligner.warp(texture, seen, aligner.flow(reference, texture))
        total += warped * warped_seen[..., None]
        count += warped_seen
    return _seen_mean(total, count)


def _seen_mean(total: np.ndarray, count: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The mean texture (S, S, 3) of colour sums `total` over `count` (S, S) frames that saw each texel, 0 where none
    did, and the mask of the seen texels."""
    mask = count > 0
    return np.where(mask[..., None], total / np.maximum(count, 1)[..., None], 0.0), mask


class UVLayout(torch.nn.Module):
    """The Lite model's UV layout at S x S as torch buffers: what turns per-vertex and per-joint quantities into UV
    feature maps and UV maps back into vertices.

    Buffers: covered (S, S) bool texels inside an island; corners (S, S, 3) vertex ids and barycentrics (S, S, 3) of
    each texel's triangle (zeros outside); skinning (S, S, K) the texels' blended skinning weights; parents (K,);
    face_anchor (S, S) the nearest face keypoint of each texel and face_weight (S, S) its Gaussian falloff (0 far
    from the face); tap_index, tap_weight (P, 4) the bilinear taps of the distinct (vertex, uv) pairs within their
    own UV island and vertex_of (P,) their vertex, so a UV map samples back to vertices with seam duplicates
    averaged; fill_ids and fill: the vertices no pair reaches and their harmonic interpolation (`to_vertices`)."""

    def __init__(self, model: BodyModel, size: int, rest_vertices: np.ndarray):
        super().__init__()
        raster = rasterize_uv(np.asarray(model.vt), np.asarray(model.ft), size)
        faces = np.asarray(model.f, dtype=np.int64)
        covered = raster.covered
        corners = np.where(covered[..., None], faces[np.maximum(raster.face, 0)], 0)
        barycentrics = np.where(covered[..., None], raster.barycentrics, 0.0)
        weights = np.asarray(model.weights, np.float32)
        skinning = (weights[corners] * barycentrics[..., None]).sum(2)
        rest_texels = (np.asarray(rest_vertices)[corners] * barycentrics[..., None]).sum(2)
        anchors = _face_anchors(model, rest_vertices)
        distance = np.linalg.norm(rest_texels[:, :, None] - anchors[None, None], axis=-1)
        nearest = distance.argmin(-1)
        falloff = np.exp(-0.5 * (distance.min(-1) / (FACE_RADIUS / 2)) ** 2) * (distance.min(-1) < FACE_RADIUS)
        uv_faces = np.asarray(model.ft, np.int64)
        pairs = vertex_uv_pairs(faces, uv_faces)
        # each (vertex, uv) pair reads the map bilinearly from the texels of its own UV island only; a pair with no
        # such tap (an island too small to hold a texel centre) is dropped, and a vertex left without any pair takes
        # the harmonic interpolation of its mesh neighbours
        islands = uv_islands(uv_faces)
        pixels = uv_pixels(np.asarray(model.vt, np.float32)[pairs[:, 1]], size)
        tap_index, tap_weight = island_taps(pixels, islands[pairs[:, 1]], texel_islands(raster, uv_faces, islands))
        tap_weight = _near_taps(tap_index, tap_weight, pairs, rest_texels, rest_vertices, model, size)
        reached = tap_weight.sum(1) > 0
        pairs, tap_index, tap_weight = pairs[reached], tap_index[reached], tap_weight[reached]
        unreached = np.ones(model.num_vertices, bool)
        unreached[pairs[:, 0]] = False
        fill_ids, fill = _harmonic_fill(faces, model.num_vertices, unreached)
        tensor = lambda array, dtype=torch.float32: torch.as_tensor(np.ascontiguousarray(array), dtype=dtype)  # noqa: E731
        self.size, self.num_vertices = size, model.num_vertices
        self.register_buffer("covered", tensor(covered, torch.bool))
        self.register_buffer("corners", tensor(corners, torch.long))
        self.register_buffer("barycentrics", tensor(barycentrics))
        self.register_buffer("skinning", tensor(skinning * covered[..., None]))
        self.register_buffer("parents", tensor(np.maximum(np.asarray(model.parents), 0), torch.long))
        self.register_buffer("face_anchor", tensor(nearest, torch.long))
        self.register_buffer("face_weight", tensor(falloff * covered))
        self.register_buffer("tap_index", tensor(tap_index, torch.long))
        self.register_buffer("tap_weight", tensor(tap_weight))
        self.register_buffer("vertex_of", tensor(pairs[:, 0], torch.long))
        self.register_buffer("uv_count", torch.bincount(self.vertex_of, minlength=model.num_vertices).clamp(min=1))
        self.register_buffer("fill_ids", tensor(fill_ids, torch.long))
        self.register_buffer("fill", fill)

    def position_map(self, vertices: torch.Tensor) -> torch.Tensor:
        """vertices (B, N, 3) -> (B, 3, S, S) their surface points at the texels (zeros outside the islands)."""
        points = vertices[:, self.corners]  # (B, S, S, 3 corners, 3)
        return (points * self.barycentrics[None, ..., None]).sum(3).permute(0, 3, 1, 2)

    def normal_map(self, vertex_normals: torch.Tensor) -> torch.Tensor:
        """vertex_normals (B, N, 3) unit -> (B, 3, S, S) the texels' interpolated unit normals (zeros outside the
        islands)."""
        normals = self.position_map(vertex_normals)
        return normals / normals.norm(dim=1, keepdim=True).clamp(min=1e-9) * self.covered

    def pose_map(self, pose: torch.Tensor, transforms: torch.Tensor) -> torch.Tensor:
        """pose (B, K, 3) axis-angle and transforms (B, K, 4, 4) the frame's rest-to-posed joint transforms ->
        (B, 27, S, S): per texel the skinning-weighted (R - I) of its joints' local rotations and of their parents'
        (9 + 9 channels; the root's left out), and of the joints' world rotations (9 channels), which say how the
        surface is turned towards the studio's fixed light and so carry the shading that the textures hold."""
        rotations = axis_angle_to_matrix(pose)
        eye = torch.eye(3, dtype=pose.dtype, device=pose.device)
        local = (rotations - eye).flatten(2)
        local[:, 0] = 0.0
        world = (transforms[..., :3, :3] - eye).flatten(2)
        features = torch.cat([local, local[:, self.parents], world], dim=2)  # (B, K, 27)
        return torch.einsum("hwk,bkc->bchw", self.skinning, features)

    def face_map(self, face: torch.Tensor) -> torch.Tensor:
        """face (B, 51, 3) keypoint displacements (metres, head frame, from the subject's mean) -> (B, 3, S, S) in
        centimetres, each texel near the face carrying its nearest keypoint's displacement times the falloff."""
        return (face[:, self.face_anchor] * self.face_weight[None, ..., None]).permute(0, 3, 1, 2) * 100.0

    def view_map(self, rest_texels: torch.Tensor, transforms: torch.Tensor, centre: torch.Tensor) -> torch.Tensor:
        """The per-texel direction to a camera in the rest (T-pose) frame: rest_texels (B, 3, S, S) surface points,
        transforms (B, K, 4, 4) the frame's rest-to-posed joint transforms, centre (B, 3) the camera centre, world
        metres -> (B, 3, S, S) unit vectors (zeros outside the islands). A blended transform is not a rotation, so
        the direction is taken back through its inverse, as `LBS.inverse` takes points."""
        blended = torch.einsum("hwk,bkij->bhwij", self.skinning, transforms)
        points = rest_texels.permute(0, 2, 3, 1)
        outside = (~self.covered)[None, ..., None, None].to(points.dtype)
        linear = blended[..., :3, :3] + outside * torch.eye(3, dtype=points.dtype, device=points.device)
        posed = torch.einsum("bhwij,bhwj->bhwi", linear, points) + blended[..., :3, 3]
        direction = centre[:, None, None] - posed
        rest_direction = torch.linalg.solve(linear, direction[..., None])[..., 0]
        unit = rest_direction / rest_direction.norm(dim=-1, keepdim=True).clamp(min=1e-9)
        return (unit * self.covered[None, ..., None]).permute(0, 3, 1, 2)

    def to_vertices(self, uv_map: torch.Tensor) -> torch.Tensor:
        """uv_map (B, C, S, S) -> (B, N, C): bilinear samples at each vertex's uvs from the texels of the uv's own
        island only (the taps renormalised: a vertex on an island's border reads neither the unsupervised map
        outside it nor a neighbouring island), averaged over a seam vertex's several uvs; vertices on islands too
        small for a texel interpolated from their mesh neighbours."""
        flat = uv_map.flatten(2)  # (B, C, S*S)
        samples = (flat[:, :, self.tap_index] * self.tap_weight).sum(-1)  # (B, C, P)
        total = uv_map.new_zeros(uv_map.shape[0], uv_map.shape[1], self.num_vertices)
        total = total.index_add(2, self.vertex_of, samples)
        values = (total / self.uv_count).permute(0, 2, 1)
        if len(self.fill_ids):
            filled = torch.stack([torch.sparse.mm(self.fill, value) for value in values])
            values = values.index_copy(1, self.fill_ids, filled)
        return values

    def upsample(self, uv_map: torch.Tensor, size: int) -> torch.Tensor:
        """uv_map (B, C, S, S) -> (B, C, size, size) bilinearly from the texels inside the islands only (renormalised
        by coverage, as `to_vertices`), so that a higher-resolution texture's island borders do not take the map's
        unsupervised values outside them."""
        import torch.nn.functional as functional

        covered = self.covered[None, None].to(uv_map.dtype)
        scale = lambda image: functional.interpolate(  # noqa: E731
            image, size=(size, size), mode="bilinear", align_corners=False
        )
        weight = scale(covered)
        return torch.where(weight > 1e-3, scale(uv_map * covered) / weight.clamp(min=1e-3), scale(uv_map))


def _near_taps(tap_index, tap_weight, pairs, rest_texels, rest_vertices, model: BodyModel, size: int) -> np.ndarray:
    """tap_weight (P, 4) with the taps whose texel's rest surface point lies farther from the pair's vertex than the
    UV layout's local scale allows left out, renormalised (0 where none is left). A texel one tap away in UV is at
    most sqrt(2) texels away, which the triangles around the uv stretch by at most their largest ratio of 3D to UV
    edge length; beyond 3 texels of that stretch it belongs to another part of the same island (a neighbouring
    finger or toe across a slit in the layout), which bilinear sampling must not read.

    pairs: (P, 2) vertex and uv ids; rest_texels: (S, S, 3) the rest surface point of each texel; rest_vertices:
    (N, 3); size: S."""
    faces, uv_faces = np.asarray(model.f, np.int64), np.asarray(model.ft, np.int64)
    uvs, rest = np.asarray(model.vt, np.float64), np.asarray(rest_vertices, np.float64)
    stretch = np.zeros(len(uvs))
    for a, b in ((0, 1), (1, 2), (2, 0)):
        ratio = np.linalg.norm(rest[faces[:, a]] - rest[faces[:, b]], axis=1) / np.maximum(
            np.linalg.norm(uvs[uv_faces[:, a]] - uvs[uv_faces[:, b]], axis=1), 1e-9
        )
        for corner in (a, b):
            np.maximum.at(stretch, uv_faces[:, corner], ratio)
    reach = 3.0 * stretch[pairs[:, 1]] / size
    distance = np.linalg.norm(rest_texels.reshape(-1, 3)[tap_index] - rest[pairs[:, 0], None], axis=-1)
    weight = np.where(distance <= reach[:, None], tap_weight, 0.0)
    total = weight.sum(1, keepdims=True)
    return np.where(total > 1e-6, weight / np.maximum(total, 1e-6), 0.0).astype(np.float32)


def _harmonic_fill(faces: np.ndarray, count: int, free: np.ndarray) -> tuple[np.ndarray, torch.Tensor]:
    """(ids of the `free` (N,) vertices, their harmonic interpolation from the other vertices as a sparse (F, N)
    torch matrix): the uniform Laplacian zero at the free vertices, the others fixed (`smplxlite.mesh.harmonic`'s
    system, solved once for every fixed value). A part with no fixed vertex gets zeros."""
    from scipy import sparse
    from scipy.sparse.linalg import spsolve

    from smplxlite.mesh import adjacency

    ids = np.flatnonzero(free)
    if len(ids) == 0:
        return ids, torch.sparse_coo_tensor(torch.zeros((2, 0), dtype=torch.long), torch.zeros(0), (0, count))
    neighbours = adjacency(faces, count)
    laplacian = (sparse.diags(np.asarray(neighbours.sum(1)).ravel()) - neighbours).tocsr()
    # only the fixed vertices next to a free one enter the right-hand side: solving for those columns alone, not
    # for every fixed vertex, took the layout of the tiny Lite model from 1.9 s to milliseconds (35 free of 12 149)
    coupling = laplacian[ids]
    fixed = np.setdiff1d(np.unique(coupling.indices), ids)
    system = (coupling[:, ids] + 1e-9 * sparse.eye(len(ids))).tocsc()
    weights = sparse.coo_matrix(spsolve(system, -coupling[:, fixed].toarray()).reshape(len(ids), len(fixed)))
    indices = np.vstack([weights.row, fixed[weights.col]])
    matrix = torch.sparse_coo_tensor(
        indices, weights.data.astype(np.float32), (len(ids), count), check_invariants=False
    )
    return ids, matrix.coalesce()


def _joint_index(model: BodyModel, name: str) -> int:
    names = [str(joint) for joint in model.joint_names]
    if name not in names:
        raise AvatarError(f"the Lite model has no joint '{name}' to express the face keypoints in")
    return names.index(name)


def _face_anchors(model: BodyModel, rest_vertices: np.ndarray) -> np.ndarray:
    """(51, 3) the face keypoints of the rest body: the model's keypoint regressor on its rest vertices and joints."""
    rest = np.asarray(rest_vertices, np.float64)
    joints = np.asarray(model.J_regressor) @ rest
    return (np.asarray(model.keypoint_regressor) @ np.concatenate([rest, joints]))[FACE]


def _face_in_head_frame(keypoints: np.ndarray | None, head: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Face keypoints (118, 4) world metres + confidence -> ((51, 3) in the head joint's rest frame, (51,) valid);
    no file: none valid."""
    if keypoints is None:
        return np.zeros((51, 3), np.float32), np.zeros(51, bool)
    face = keypoints[FACE]
    valid = (face[:, 3] > 0) & np.isfinite(face[:, :3]).all(1)
    local = (np.nan_to_num(face[:, :3]) - head[:3, 3]) @ head[:3, :3]
    return np.where(valid[:, None], local, 0.0).astype(np.float32), valid


def _keypoints_of(folders: list, frame: int) -> np.ndarray | None:
    from smplxlite.io.keypoints import KeypointsError, read_keypoints3d

    folder = folder_with(folders, f"{frame:06d}.json")
    if folder is None:
        return None
    try:
        return read_keypoints3d(Path(folder) / f"{frame:06d}.json")
    except KeypointsError as error:  # a frame without a person has no keypoints: its face map is empty
        log.warning("frame %d: %s; no face keypoints", frame, error)
        return None


def _resize(image: np.ndarray, size: int, interpolation: int) -> np.ndarray:
    import cv2

    if image.shape[0] == size and image.shape[1] == size:
        return image.astype(np.float32)
    return cv2.resize(image.astype(np.float32), (size, size), interpolation=interpolation)
