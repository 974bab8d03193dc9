"""A subject's frames as tensors on one device, and what turns a network output into a posed, textured avatar.

Every frame is put on the subject's one body, the mean betas of its training frames (each action's body fit has its
own): per frame i, that body's rest pose v_shaped (with the frame's expression), its joint transforms and pose
correctives in the frame's pose, the frame's Lite-D fit re-expressed on it as offsets D_i (G_i = v_shaped + D_i, by
inverse LBS), the face keypoints' displacement from the subject's mean, the Lite-D texture and its mask M_T. The
CVAE's template is G_T = v_shaped + mean_train(D); its output offsets are added to it and posed by the Lite model's
LBS (Eq. 5). A driven rig takes another sequence's poses and face keypoints on the subject's body, template and
textures. A shaded rig re-lights the mean texture for each frame's pose by the subject's light, estimated from its
training frames (`smplxlite.avatar.shading`).

Where each action's fit found its own shape (`body_fit.subject_shape` false, or auto with one training action), the
subject's body is not the body that the fit found, so the fit's joint angles do not place it where the fit's body
was: a rig with `refit_pose` fits each of the subject's frames' pose and translation on the subject's body to that
frame's body fit (`fit_pose_to_body`).

The body fit's pose comes from keypoints, a few degrees off per joint, and each frame's Lite-D offsets absorb that
error (Lite-D deforms the mesh from the body fit's pose): the mean offsets posed by it miss the frame's surface. A rig
with `clothed_pose_rounds` then fits each of the subject's frames' pose and translation with the subject's clothed
template (v_shaped + the mean training offsets) to the frame's posed Lite-D fit, re-expresses the fits on the new
poses and recomputes the template, that many rounds: the pose becomes the articulation that explains the frame's
clothed surface, as the scan shows it, and the offsets keep what no articulation explains. A driven rig takes the
driver's poses as the driver's own rig finds them, and fits the subject's body to the driver's body in them, so that
a frame driven and the same frame evaluated are posed alike.

The fitted poses are the costly part of a rig (about 0.6 s per frame and round on 2 cores). The rule avatar_rig fits
them once per subject (`fit_rig_poses`), for every frame of its dataset, and writes them (`RigPoses`); training builds
its rig from that file, so that a training rerun with other losses, epochs or supervision, and the ablation's three
trainings, do not fit them again. Training writes them beside the model (RIG_POSES), and the evaluation and the
driving build their rigs from them without fitting: the same poses, template and light as the training's rig, to the
bit.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

from smplxlite.adam import Adam
from smplxlite.avatar import AvatarError
from smplxlite.avatar.data import AvatarDataset, UVLayout, dataset_key, read_arrays
from smplxlite.avatar.model import AvatarCVAE
from smplxlite.avatar.shading import Irradiance, fit_irradiance, relight_ratio
from smplxlite.body.lbs import LBS, LBSOutput
from smplxlite.body.model import BodyModel
from smplxlite.logs import Progress
from smplxlite.mesh import adjacency, uniform_laplacian, vertex_normals

if TYPE_CHECKING:
    from smplxlite.avatar import AvatarSettings

log = logging.getLogger(__name__)

# the subject's light is fitted on up to this many training frames, spread over them
LIGHT_FRAMES = 64
# Adam steps and learning rate (radians, metres) of a frame's pose on the subject's body (`fit_pose_to_body`): on the
# avatar benchmark the body RMS is 9.3 mm after 150 steps, 8.9 after 600
POSE_STEPS = 150
POSE_LEARNING_RATE = 0.01
# a frame whose body already lies this close (metres RMS per vertex) to the fit's is not refitted: every frame of a
# subject whose body fits hold the subject's shape (body_fit.subject_shape)
POSE_PLACED = 1e-4
# the file of an avatar folder that holds the poses its training's rig fitted (`RigPoses`)
RIG_POSES = "rig.npz"
# what makes poses of the subject's current dataset and settings: the rule that fits them, then the training
RERUN_RIG = "rerun the avatar_rig and avatar rules"


@dataclass
class Prediction:
    """A decoded batch: offsets (B, N, 3) metres added to the template; rest (B, N, 3) and posed (B, N, 3) vertices,
    world metres; texture (B, 3, S, S) the mean texture (re-lit by `relight` when the rig is shaded) plus the
    residual (not clamped); residual (B, 3, S, S); relight (B, 1, S, S) the factor on the mean texture (ones when the
    rig is not shaded); mu, log_variance (B, L) when the encoder ran, else None; hidden: the decoder's last map, for
    other views' textures."""

    offsets: torch.Tensor
    rest: torch.Tensor
    posed: torch.Tensor
    texture: torch.Tensor
    residual: torch.Tensor
    relight: torch.Tensor
    mu: torch.Tensor | None
    log_variance: torch.Tensor | None
    hidden: torch.Tensor


@dataclass
class RigPoses:
    """The poses that a rig fitted for its subject's own frames, from which a rig of the same settings and dataset is
    built again without fitting them (`AvatarRig(poses=...)`). refit_pose, clothed_pose_rounds: the settings of the
    rig that fitted them; dataset: the digest of its dataset (`dataset_key`); body_rows (R,) dataset rows with
    body_pose (R, K, 3) axis-angle and body_translation (R, 3) metres, each frame's pose on the subject's body fitted
    to its body fit (`refit_pose`); clothed_rows (C,), clothed_pose (C, K, 3), clothed_translation (C, 3): the same
    after the last round with the clothed template (`clothed_pose_rounds`)."""

    refit_pose: bool
    clothed_pose_rounds: int
    dataset: str
    body_rows: np.ndarray
    body_pose: np.ndarray
    body_translation: np.ndarray
    clothed_rows: np.ndarray
    clothed_pose: np.ndarray
    clothed_translation: np.ndarray

    def write(self, path) -> None:
        """Write the poses to `path` (.npz) atomically."""
        from smplxlite.io.atomic import atomic_path

        with atomic_path(path) as temporary:
            np.savez(temporary, **{field: np.asarray(getattr(self, field)) for field in self.__annotations__})

    @classmethod
    def load(cls, path) -> "RigPoses":
        """The poses in `path`; a file that is not one is an AvatarError naming it."""
        values = read_arrays(path, cls.__annotations__, "a rig's poses", RERUN_RIG)
        values["refit_pose"] = bool(values["refit_pose"])
        values["clothed_pose_rounds"] = int(values["clothed_pose_rounds"])
        values["dataset"] = str(values["dataset"])
        return cls(**values)

    @classmethod
    def of_avatar(cls, model_dir) -> "RigPoses | None":
        """The poses in the avatar folder `model_dir` (RIG_POSES); None when it holds none, and the rig fits them."""
        path = Path(model_dir) / RIG_POSES
        if not path.is_file():
            log.info("%s: no fitted poses; the rig fits them", model_dir)
            return None
        return cls.load(path)

    def check(self, dataset: AvatarDataset, refit_pose: bool, clothed_pose_rounds: int, rows: np.ndarray) -> None:
        """Refuse, with the reason, poses of another dataset, of other settings, of other shapes, or without every row
        of `rows`."""
        if self.dataset != dataset_key(dataset):
            raise AvatarError(f"the rig's poses were fitted on another dataset; {RERUN_RIG}")
        if (self.refit_pose, self.clothed_pose_rounds) != (refit_pose, clothed_pose_rounds):
            raise AvatarError(
                f"the rig's poses were fitted with refit_pose {self.refit_pose} and clothed_pose_rounds "
                f"{self.clothed_pose_rounds}, the settings ask for {refit_pose} and {clothed_pose_rounds}; {RERUN_RIG}"
            )
        joints = dataset.pose.shape[1]
        for name, held, wanted in (
            ("body", self.body_rows, refit_pose),
            ("clothed", self.clothed_rows, clothed_pose_rounds > 0),
        ):
            pose, translation = getattr(self, f"{name}_pose"), getattr(self, f"{name}_translation")
            if held.ndim != 1 or pose.shape != (len(held), joints, 3) or translation.shape != (len(held), 3):
                raise AvatarError(
                    f"the rig's {name} poses have shapes {held.shape}, {pose.shape} and {translation.shape}, not "
                    f"(R,), (R, {joints}, 3) and (R, 3)"
                )
            missing = np.setdiff1d(rows, held) if wanted else []
            if len(missing):
                raise AvatarError(f"the rig's poses hold no {name} pose of dataset rows {missing.tolist()}")


@dataclass
class SubjectFrames:
    """Frames on the subject's body (`AvatarRig._subject_frames`): pose (F, K, 3) axis-angle, translation (F, 3)
    metres, transforms (F, K, 4, 4)
    rest to posed, correctives (F, N, 3) pose correctives, v_shaped (F, N, 3) the subject's rest body with each
    frame's expression; target (F, N, 3) the posed Lite-D fits and offsets (F, N, 3) their rest-pose offsets on the
    subject's body, or None without targets."""

    pose: torch.Tensor
    translation: torch.Tensor
    transforms: torch.Tensor
    correctives: torch.Tensor
    v_shaped: torch.Tensor
    target: torch.Tensor | None
    offsets: torch.Tensor | None


class AvatarRig:
    """The frames of `dataset` (or, with `driver`, the poses and face keypoints of the driver dataset's `rows`, on this
    subject's body) on `device`, with the Lite model's UV layout at the dataset's UV size. shaded: re-light the mean
    texture per frame by the subject's light (`light`, `mean_irradiance`; None when not shaded). refit_pose: fit the
    pose of each frame on the subject's body to the frame's body fit (`fit_pose_to_body`); clothed_pose_rounds: then
    fit each of the subject's own frames' pose with the clothed template to its Lite-D fit, that many rounds (and
    take a driver's poses from the driver's own rig); `pose` and `translation` hold the poses used; each of the
    subject's own frames is fitted once per rig and round, however many of its parts need it. poses: the subject's
    frames' poses as a rig of the same settings fitted them (`saved_poses`), taken instead of fitting them;
    driver_poses: the same of the driver's own rig."""

    def __init__(
        self,
        model: BodyModel,
        dataset: AvatarDataset,
        device: str = "cpu",
        driver: AvatarDataset | None = None,
        rows: np.ndarray | None = None,
        shaded: bool = False,
        refit_pose: bool = False,
        clothed_pose_rounds: int = 0,
        poses: RigPoses | None = None,
        driver_poses: RigPoses | None = None,
    ):
        self.device = torch.device(device)
        self.dataset = dataset
        tensor = lambda array: torch.as_tensor(np.asarray(array, np.float32), device=self.device)  # noqa: E731
        self.lbs = LBS(model, torch.float32, self.device)
        self.faces = torch.as_tensor(np.asarray(model.f, np.int64), device=self.device)
        self.uvs = tensor(model.vt)
        self.uv_faces = torch.as_tensor(np.asarray(model.ft, np.int64), device=self.device)
        laplacian = uniform_laplacian(adjacency(np.asarray(model.f), model.num_vertices)).tocoo()
        self.laplacian = torch.sparse_coo_tensor(
            np.vstack([laplacian.row, laplacian.col]),
            laplacian.data.astype(np.float32),
            laplacian.shape,
            check_invariants=False,
        ).to(self.device)
        self.mean_texture = tensor(dataset.mean_texture).permute(2, 0, 1)
        self.model, self.refit_pose, self.clothed_pose_rounds = model, refit_pose, clothed_pose_rounds
        self._driver_poses: tuple[AvatarDataset, torch.Tensor, torch.Tensor, torch.Tensor] | None = None
        self._fitted_poses: dict[int, tuple[torch.Tensor, torch.Tensor]] = {}  # dataset row -> pose, translation
        self._clothed_poses: dict[int, tuple[torch.Tensor, torch.Tensor]] = {}  # the same, fitted with the template
        self._driver_rig_poses = driver_poses
        train = dataset.rows("train")
        self.subject_betas = tensor(dataset.betas[train].mean(0))
        if driver is None:
            source, rows = dataset, np.arange(len(dataset.frames)) if rows is None else rows
            self.texture = tensor(source.texture[rows] / 255.0).permute(0, 3, 1, 2)
            self.texture_mask = torch.as_tensor(source.seen[rows] & source.uv_mask, device=self.device)
        else:  # another sequence's poses on this subject's body: no targets
            source, rows = driver, np.arange(len(driver.frames)) if rows is None else rows
            self.texture = self.texture_mask = None
        face = (source.face[rows] - source.face_mean()) * source.face_valid[rows][..., None]
        self.rows = rows
        self.count = len(rows)
        self.face = tensor(face)
        # the subject's own frames, from which the template and the light take its training frames: a driven rig
        # takes every one of them, fitted in the same batches as the subject's own rig, so that both have the same
        # template and light
        self._own_rows = rows if driver is None else np.arange(len(dataset.frames))
        if poses is not None:  # the clothed poses of the last round: the frames and template of that round
            poses.check(dataset, refit_pose, clothed_pose_rounds, np.union1d(self._own_rows, train))
            self._take_poses(poses)
        own = self._subject_frames(dataset, self._own_rows, targets=True)
        self.template_offsets = self._template_offsets(dataset, train, own)
        for _ in range(clothed_pose_rounds if poses is None else 0):
            self._fit_clothed_poses(dataset, np.union1d(self._own_rows, train), own)
            own = self._subject_frames(dataset, self._own_rows, targets=True)
            self.template_offsets = self._template_offsets(dataset, train, own)
        frames = own if driver is None else self._subject_frames(source, rows, targets=False)
        self.pose, self.translation = frames.pose, frames.translation
        self.transforms, self.pose_offsets, self.v_shaped = frames.transforms, frames.correctives, frames.v_shaped
        self.target, self.offsets = frames.target, frames.offsets
        rest = self.lbs(self.subject_betas[None]).v_shaped[0] + self.template_offsets
        self.layout = UVLayout(model, dataset.uv_size, rest.cpu().numpy()).to(self.device)
        self.light: Irradiance | None = None
        self.mean_irradiance: torch.Tensor | None = None
        if shaded:
            self.light, self.mean_irradiance = self._fit_light(dataset, own)

    @classmethod
    def from_settings(
        cls,
        model: BodyModel,
        dataset: AvatarDataset,
        settings: "AvatarSettings",
        device: str = "cpu",
        driver: AvatarDataset | None = None,
        rows: np.ndarray | None = None,
        poses: RigPoses | None = None,
        driver_poses: RigPoses | None = None,
    ) -> "AvatarRig":
        """The rig that `settings` ask for (their `shading`, `refit_pose` and `clothed_pose_rounds`), as training,
        evaluation and driving build it."""
        return cls(
            model,
            dataset,
            device,
            driver,
            rows,
            shaded=settings.shading,
            refit_pose=settings.refit_pose,
            clothed_pose_rounds=settings.clothed_pose_rounds,
            poses=poses,
            driver_poses=driver_poses,
        )

    def saved_poses(self) -> RigPoses:
        """The poses this rig fitted for its subject's own frames, to build it again without fitting them."""
        parts, joints = {}, self.lbs.num_joints
        for name, fits in (("body", self._fitted_poses), ("clothed", self._clothed_poses)):
            rows = np.array(sorted(fits), np.int64)
            parts[f"{name}_rows"] = rows
            values = [[part.cpu().numpy() for part in fits[row]] for row in rows]
            parts[f"{name}_pose"] = np.array([pose for pose, _ in values], np.float32).reshape(-1, joints, 3)
            parts[f"{name}_translation"] = np.array([shift for _, shift in values], np.float32).reshape(-1, 3)
        return RigPoses(self.refit_pose, self.clothed_pose_rounds, dataset_key(self.dataset), **parts)

    def _take_poses(self, poses: RigPoses) -> None:
        tensor = lambda array: torch.as_tensor(array, device=self.device)  # noqa: E731
        for fits, rows, pose, translation in (
            (self._fitted_poses, poses.body_rows, poses.body_pose, poses.body_translation),
            (self._clothed_poses, poses.clothed_rows, poses.clothed_pose, poses.clothed_translation),
        ):
            fits.update({int(row): (tensor(pose[i]), tensor(translation[i])) for i, row in enumerate(rows)})

    def _subject_frames(self, source: AvatarDataset, rows: np.ndarray, targets: bool) -> "SubjectFrames":
        """The subject's body (`subject_betas`) in the poses of `source`'s frames `rows`, in chunks of frames: each
        frame's body fit with its betas replaced by the subject's and its translation moved so that the subject's
        body lies where the fit's body lies (their mean vertices coincide); with `refit_pose`, its pose and
        translation then fitted to the fit's body (`fit_pose_to_body`). With `targets`, also the frames' posed
        Lite-D fits (their own body fits posed v_shaped + D) and their rest-pose offsets on the subject's body, the
        inverse LBS of the fits with the subject's skeleton minus its v_shaped: every frame's offsets on one
        skeleton, as the template and the network need them, whatever shape each action's fit found."""
        tensor = lambda array: torch.as_tensor(np.asarray(array, np.float32), device=self.device)  # noqa: E731
        parts = {
            name: [] for name in ("pose", "translation", "transforms", "correctives", "v_shaped", "target", "offsets")
        }
        with torch.no_grad():
            for start in range(0, len(rows), 64):
                part = rows[start : start + 64]
                expression, pose = tensor(source.expression[part]), tensor(source.pose[part])
                if source is not self.dataset and self.clothed_pose_rounds:
                    driver_betas, driver_pose, driver_translation = self._driver_clothed_poses(source)
                    pose = driver_pose[part]
                    own = self.lbs(driver_betas.expand(len(part), -1), expression, pose, driver_translation[part])
                else:
                    own = self.lbs(tensor(source.betas[part]), expression, pose, tensor(source.transl[part]))
                betas = self.subject_betas.expand(len(part), -1)
                # the least-squares translation of the subject's body onto the fit's
                transl = (own.vertices - self.lbs(betas, expression, pose).vertices).mean(1)
                if self.refit_pose:
                    pose, transl = self._fitted_pose(source, part, betas, expression, pose, transl, own.vertices)
                if source is self.dataset and self._clothed_poses:
                    pose, transl = pose.clone(), transl.clone()
                    for i, row in enumerate(part):
                        if int(row) in self._clothed_poses:
                            pose[i], transl[i] = self._clothed_poses[int(row)]
                subject = self.lbs(betas, expression, pose, transl)
                parts["pose"].append(pose)
                parts["translation"].append(transl)
                parts["transforms"].append(subject.transforms)
                parts["correctives"].append(subject.pose_offsets)
                parts["v_shaped"].append(subject.v_shaped)
                if targets:
                    target = self.lbs.repose(own.v_shaped + tensor(source.offsets[part]), own)
                    parts["target"].append(target)
                    parts["offsets"].append(self.lbs.inverse(target, subject) - subject.v_shaped)
        joined = {name: torch.cat(values) if values else None for name, values in parts.items()}
        return SubjectFrames(**joined)

    def _fitted_pose(
        self,
        source: AvatarDataset,
        part: np.ndarray,
        betas: torch.Tensor,
        expression: torch.Tensor,
        pose: torch.Tensor,
        translation: torch.Tensor,
        body: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """`fit_pose_to_body` for `source`'s frames `part`; the subject's own frames are fitted once and then taken
        from `_fitted_poses` (a driven rig needs its training frames for the template and again for the light).
        Each frame's fit is independent of the others in its batch, so a frame taken from there is the one that a
        fresh fit would give, to the rounding of a batch of another size."""
        if source is not self.dataset:
            return fit_pose_to_body(self.lbs, betas, expression, pose, translation, body)
        todo = [i for i, row in enumerate(part) if int(row) not in self._fitted_poses]
        if todo:
            fitted = fit_pose_to_body(
                self.lbs, betas[todo], expression[todo], pose[todo], translation[todo], body[todo]
            )
            for i, frame_pose, frame_translation in zip(todo, *fitted):
                self._fitted_poses[int(part[i])] = (frame_pose, frame_translation)
        poses, translations = zip(*(self._fitted_poses[int(row)] for row in part))
        return torch.stack(poses), torch.stack(translations)

    def _training_frames(self, dataset: AvatarDataset, rows: np.ndarray, own: SubjectFrames | None):
        """The subject's frames `rows` of `dataset` with targets (`_subject_frames`): taken from `own`, this rig's
        own frames (the subject's rows `_own_rows`), when it holds every one of them; None when it does not."""
        if own is None:
            return None
        position = np.full(len(dataset.frames), -1)
        position[self._own_rows] = np.arange(len(self._own_rows))
        at = position[rows]
        if (at < 0).any():
            return None
        return SubjectFrames(
            own.pose[at],
            own.translation[at],
            own.transforms[at],
            own.correctives[at],
            own.v_shaped[at],
            own.target[at],
            own.offsets[at],
        )

    def _driver_clothed_poses(self, driver: AvatarDataset) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The driver's body (its subject's betas (B_s,)) and every driver frame's pose (F, K, 3) and translation
        (F, 3) as the driver's own rig poses them with `clothed_pose_rounds` (its clothed template fitted to its
        Lite-D fits), so that a sequence drives this body in the poses its own avatar is evaluated in; computed once."""
        if self._driver_poses is None or self._driver_poses[0] is not driver:
            rig = AvatarRig(
                self.model,
                driver,
                self.device,
                refit_pose=self.refit_pose,
                clothed_pose_rounds=self.clothed_pose_rounds,
                poses=self._driver_rig_poses,
            )
            self._driver_poses = (driver, rig.subject_betas, rig.pose, rig.translation)
        return self._driver_poses[1:]

    def _fit_clothed_poses(self, dataset: AvatarDataset, rows: np.ndarray, own: SubjectFrames) -> None:
        """One round of `clothed_pose_rounds`: each of `rows` (rows of the subject's own dataset) gets the pose and
        translation that bring the subject's clothed template, v_shaped + the current template offsets, closest to
        the frame's posed Lite-D fit (`fit_pose_to_body` with the offsets), from the pose it has now; the frames are
        taken from `own`, the rig's own frames in their current poses, where it holds them."""
        fitted = {}
        progress = Progress("the rig's poses with the clothed template, frames", len(rows), log)
        for start in range(0, len(rows), 64):
            part = rows[start : start + 64]
            frames = self._training_frames(dataset, part, own) or self._subject_frames(dataset, part, targets=True)
            betas = self.subject_betas.expand(len(part), -1)
            expression = torch.as_tensor(np.asarray(dataset.expression[part], np.float32), device=self.device)
            poses, translations = fit_pose_to_body(
                self.lbs, betas, expression, frames.pose, frames.translation, frames.target, self.template_offsets
            )
            fitted.update({int(row): (poses[i], translations[i]) for i, row in enumerate(part)})
            progress.step(len(part))
        self._clothed_poses.update(fitted)

    def _template_offsets(self, dataset: AvatarDataset, train: np.ndarray, own: SubjectFrames | None) -> torch.Tensor:
        """(N, 3) the mean rest-pose offsets of the training frames on the subject's body (`_subject_frames`): the
        template of the CVAE and the naive avatar's geometry; from `own` when it holds them, else posed in chunks
        of frames."""
        frames = self._training_frames(dataset, train, own)
        if frames is not None:
            return frames.offsets.mean(0)
        total = torch.zeros((self.lbs.v_template.shape[0], 3), device=self.device)
        for start in range(0, len(train), 64):
            total += self._subject_frames(dataset, train[start : start + 64], targets=True).offsets.sum(0)
        return total / len(train)

    def _fit_light(self, dataset: AvatarDataset, own: SubjectFrames | None) -> tuple[Irradiance, torch.Tensor]:
        """The subject's light from up to LIGHT_FRAMES of its training frames (their Lite-D textures at S against the
        world normals of their posed Lite-D fits) and the mean texture's irradiance per texel (S, S): the irradiance
        at the normals of the template posed by each of those frames, averaged over the frames that saw the texel,
        as the mean texture averages their colours."""
        train = dataset.rows("train")
        rows = np.unique(train[np.linspace(0, len(train) - 1, min(LIGHT_FRAMES, len(train))).round().astype(int)])
        frames = self._training_frames(dataset, rows, own) or self._subject_frames(dataset, rows, targets=True)
        output = LBSOutput(frames.v_shaped, None, frames.transforms, None, frames.correctives)
        normal_maps = {}
        with torch.no_grad():
            for name, posed in (
                ("fit", frames.target),
                ("template", self.lbs.repose(frames.v_shaped + self.template_offsets, output)),
            ):
                normals = torch.stack([vertex_normals(vertices, self.faces) for vertices in posed])
                normal_maps[name] = self.layout.normal_map(normals).permute(0, 2, 3, 1).cpu().numpy()
        covered = self.layout.covered.cpu().numpy()
        weights = (dataset.seen[rows] & dataset.uv_mask & covered).astype(np.float64)
        flat = lambda array: array.reshape(len(rows), -1, *array.shape[3:])  # noqa: E731
        light = fit_irradiance(flat(dataset.texture[rows] / 255.0), flat(normal_maps["fit"]), flat(weights))
        irradiance = light(normal_maps["template"])  # (F, S, S)
        seen = weights.sum(0)
        mean = np.where(seen > 0, (weights * irradiance).sum(0) / np.maximum(seen, 1), irradiance.mean(0))
        log.info(
            "the subject's light from %d training frames: irradiance spread %.3f over the seen texels, fit error %.4f",
            len(rows),
            light.spread,
            light.fit_error,
        )
        return light, torch.as_tensor(np.where(covered, mean, 1.0), dtype=torch.float32, device=self.device)

    def relight(self, index) -> torch.Tensor:
        """(B, 1, S, S) the factor that re-lights the mean texture for frames `index`: the subject's irradiance at
        the normals of the template posed by each frame over the mean texture's (`_fit_light`); ones outside the
        islands and when the rig is not shaded."""
        size = self.layout.size
        if self.light is None:
            return torch.ones((len(index), 1, size, size), device=self.device)
        with torch.no_grad():
            posed = self.posed(self.template(index), index)
            normals = torch.stack([vertex_normals(vertices, self.faces) for vertices in posed])
            normal_map = self.layout.normal_map(normals).permute(0, 2, 3, 1)
            ratio = relight_ratio(self.light, normal_map, self.mean_irradiance)
            return torch.where(self.layout.covered, ratio, torch.ones_like(ratio))[:, None]

    def posed(self, rest: torch.Tensor, index) -> torch.Tensor:
        """rest (B, N, 3) vertices of frames `index` (B positions of this rig's frames) posed by their body fit."""
        output = LBSOutput(rest, None, self.transforms[index], None, self.pose_offsets[index])
        return self.lbs.repose(rest, output)

    def template(self, index) -> torch.Tensor:
        """(B, N, 3) the CVAE's template G_T of frames `index`: v_shaped + the mean training offsets."""
        return self.v_shaped[index] + self.template_offsets

    def position_residual(self, index) -> torch.Tensor:
        """(B, 3, S, S) P(G_i) - P(G_T) in centimetres, the encoder's geometry input."""
        return (
            self.layout.position_map(self.v_shaped[index] + self.offsets[index])
            - self.layout.position_map(self.template(index))
        ) * 100.0

    def condition(self, index) -> torch.Tensor:
        """(B, 30, S, S) the pose and face maps of frames `index`."""
        pose = self.layout.pose_map(self.pose[index], self.transforms[index])
        return torch.cat([pose, self.layout.face_map(self.face[index])], dim=1)

    def view(self, index, centres: torch.Tensor) -> torch.Tensor:
        """(B, 3, S, S) the view maps of frames `index` seen from camera centres (B, 3), world metres."""
        rest = self.layout.position_map(self.template(index))
        return self.layout.view_map(rest, self.transforms[index], centres)

    def predict(
        self,
        network: AvatarCVAE,
        index,
        centres: torch.Tensor,
        z: torch.Tensor | None = None,
        generator=None,
        code_dropout: float = 0.0,
    ) -> Prediction:
        """Decode frames `index` seen from `centres` (B, 3). z None: reconstruction, z ~ N(mu, sigma^2) from the
        encoder (noise from `generator`; the mean when generator is None and the network is in eval mode), each
        sample's code zeroed with probability `code_dropout` (drawn from `generator`, after the noise); else the
        given latent codes (B, L), e.g. N(0, 1) samples for driving."""
        index = np.atleast_1d(index)
        mu = log_variance = None
        if z is None:
            mean = self.mean_texture.expand(len(index), -1, -1, -1)
            mu, log_variance = network.encode(mean, self.position_residual(index))
            if network.training or generator is not None:
                noise = (
                    torch.randn(mu.shape, generator=generator, device=mu.device)
                    if generator is not None
                    else (torch.randn_like(mu))
                )
                z = mu + (0.5 * log_variance).exp() * noise
            else:
                z = mu
            if code_dropout > 0 and generator is not None:
                kept = torch.rand(len(index), generator=generator, device=mu.device) >= code_dropout
                z = z * kept[:, None]
        geometry, hidden = network.decode(z, self.condition(index))
        residual = network.texture(hidden, self.view(index, centres))
        offsets = self.layout.to_vertices(geometry) / 100.0
        rest = self.template(index) + offsets
        relight = self.relight(index)
        return Prediction(
            offsets=offsets,
            rest=rest,
            posed=self.posed(rest, index),
            texture=self.mean_texture * relight + residual,
            residual=residual,
            relight=relight,
            mu=mu,
            log_variance=log_variance,
            hidden=hidden,
        )

    def residual_for(self, network: AvatarCVAE, prediction: Prediction, index, centres: torch.Tensor) -> torch.Tensor:
        """The texture residual (B, 3, S, S) of an already decoded batch seen from other camera centres (B, 3)."""
        return network.texture(prediction.hidden, self.view(np.atleast_1d(index), centres))


def fit_rig_poses(dataset_path, lite_model_path, settings: "AvatarSettings", out_path) -> RigPoses:
    """Fit the poses of the subject's rig (its `refit_pose` and `clothed_pose_rounds`; `AvatarRig`) for every frame of
    the dataset at `dataset_path` on the Lite model at `lite_model_path`, and write them to `out_path` (.npz,
    atomically): the rule avatar_rig, whose file training takes. The rig's light is not fitted here: it depends on
    the shading setting, not on the poses' fit, and training recomputes it from the poses. Returns the poses."""
    from smplxlite.avatar.data import load_dataset
    from smplxlite.body.model import load_body_model

    dataset = load_dataset(dataset_path)
    started = time.perf_counter()
    log.info(
        "fitting the rig's poses of %d frames (refit_pose %s, clothed_pose_rounds %d)",
        len(dataset.frames),
        settings.refit_pose,
        settings.clothed_pose_rounds,
    )
    rig = AvatarRig(
        load_body_model(lite_model_path),
        dataset,
        settings.torch_device(),
        refit_pose=settings.refit_pose,
        clothed_pose_rounds=settings.clothed_pose_rounds,
    )
    poses = rig.saved_poses()
    poses.write(out_path)
    log.info(
        "fitted in %.1f s: %d body poses, %d clothed poses",
        time.perf_counter() - started,
        len(poses.body_rows),
        len(poses.clothed_rows),
    )
    return poses


def fit_pose_to_body(
    lbs: LBS,
    betas: torch.Tensor,
    expression: torch.Tensor,
    pose: torch.Tensor,
    translation: torch.Tensor,
    body: torch.Tensor,
    offsets: torch.Tensor | None = None,
    steps: int = POSE_STEPS,
) -> tuple[torch.Tensor, torch.Tensor]:
    """The pose (B, K, 3) axis-angle and translation (B, 3) metres of the body `betas` (B, B_s), `expression` (B, E)
    that bring its vertices (its rest body plus `offsets` (N, 3), a clothed template, when given) closest to `body`
    (B, N, 3), another body's posed vertices of the same topology (mean
    squared distance; Adam from `pose`, `translation`, `steps` steps; a frame that the steps did not bring closer keeps
    its start, and so does a frame that starts within POSE_PLACED of `body`, with no steps). Each frame's fit is its
    own: the loss sums the frames, so a frame's steps do not depend on the others in the batch. On the avatar benchmark
    the subject's mean body lands 9.3 mm RMS from each action's body fit this way, against 14.7 mm with the fit's own
    angles."""

    def error(betas, expression, pose, translation, body):
        output = lbs(betas, expression, pose, translation)
        posed = output.vertices if offsets is None else lbs.repose(output.v_shaped + offsets, output)
        return ((posed - body) ** 2).sum(-1).mean(-1)

    start_pose, start_translation = pose.detach(), translation.detach()
    with torch.no_grad():
        start_error = error(betas, expression, start_pose, start_translation, body)
    pose, translation = start_pose.clone(), start_translation.clone()
    moving = start_error > POSE_PLACED**2
    if not moving.any():
        return pose, translation
    betas, expression, body, start_error = betas[moving], expression[moving], body[moving], start_error[moving]
    with torch.enable_grad():
        fitted_pose = start_pose[moving].clone().requires_grad_(True)
        fitted_translation = start_translation[moving].clone().requires_grad_(True)
        optimiser = Adam([fitted_pose, fitted_translation], lr=POSE_LEARNING_RATE)
        for _ in range(steps):
            loss = error(betas, expression, fitted_pose, fitted_translation, body).sum()
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
    with torch.no_grad():
        fitted_pose, fitted_translation = fitted_pose.detach(), fitted_translation.detach()
        better = error(betas, expression, fitted_pose, fitted_translation, body) < start_error
        pose[moving] = torch.where(better[:, None, None], fitted_pose, start_pose[moving])
        translation[moving] = torch.where(better[:, None], fitted_translation, start_translation[moving])
    return pose, translation
