"""Multi-stage fit of a body model (SMPL-X, the open default, any model file) to the 3D and 2D keypoints of an
action, batched over its frames (stage 8, docs/architecture.md), in the way EasyMocap fits SMPL-X, with the same stages:

1. shape: shape coefficients from limb lengths (the median of each limb over the frames), or the shape given (in
   the workflow, the subject's: the mean of the shapes that every stage finds on each of its training actions,
   `fit_subject_shape`, held in each action's fit); then, per frame, 3D keypoints whose limbs are far longer or
   shorter than the shape's are dropped (a wrist triangulated on the wrong side of the body, a toe on the floor half
   a metre away) before they steer the later stages;
2. global: per frame rotation and translation, from a rigid alignment of the torso keypoints, then refined;
3. body: body joints (torso, limbs, head, feet) to the body keypoints;
4. hands and face: finger joints to the hand keypoints, expression and face joints to the face keypoints;
5. refine: everything at once with the 2D keypoints of every view added (their reprojection error).

Each stage minimises, with L-BFGS, the Geman-McClure penalty of confidence-weighted keypoint residuals plus
priors: squared pose per joint group, joint limits (a bound on each joint's rotation angle), squared shape and
expression, and the acceleration of the model's keypoints over consecutive frames (temporal smoothness, robust
too, so that it removes jitter without flattening fast motion).
"""

from __future__ import annotations

import logging
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from smplxlite.body.keypoints import BODY, FACE, LEFT_HAND, RIGHT_HAND
from smplxlite.body.lbs import LBS, axis_angle_to_matrix, matrix_to_axis_angle
from smplxlite.body.model import BodyModel
from smplxlite.body_fit.keypoint_model import JointGroups, joint_groups, keypoint_body_model
from smplxlite.body_fit.losses import LIMBS, PLAUSIBILITY_LIMBS, acceleration, geman_mcclure, limb_lengths
from smplxlite.errors import SmplxliteError
from smplxlite.geometry import Camera, Projection
from smplxlite.settings import schema_settings

log = logging.getLogger(__name__)

TORSO = [1, 2, 5, 8, 9, 12]  # neck, shoulders, mid hip, hips (body25)
STAGES = ("shape", "global", "body", "hands_face", "refine")


class BodyFitError(SmplxliteError):
    """Inputs of the fit that do not fit together; the message says which."""


@schema_settings("body_fit")
class BodyFitSettings:
    """sigma_3d: Geman-McClure scale of 3D keypoint residuals (m) in the last two stages; sigma_3d_initial: in the
    global and body stages, which start far from the answer, where a small scale would flatten the pull of the
    limbs that are furthest off (about least squares below it); sigma_2d: of 2D residuals (px);
    min_confidence: keypoints below it are ignored; weight_*: weights of the terms (data terms per keypoint,
    priors per parameter, all as means); pose_limit_*: the largest rotation angle (rad) of a joint of each group;
    iterations: L-BFGS iterations per stage (shape, global, body, hands_face, refine); free_shape_in_refine: let
    the shape move in the last stage; subject_shape: in the workflow, fit one shape per subject on its training
    actions (`fit_subject_shape`, at most subject_shape_frames frames) and hold it in every action's fit, instead of
    a shape per action (True, False, or 'auto': for a subject of two training actions or more); limb_outlier_fraction,
    limb_outlier_min: a 3D keypoint is dropped from a frame when its limbs' lengths differ from the fitted shape's by
    more than the larger of this fraction of the shape's length and this many metres; device: 'cpu', 'cuda' or
    'auto'."""

    sigma_3d: float
    sigma_3d_initial: float
    sigma_2d: float
    min_confidence: float
    weight_3d: float
    weight_2d: float
    weight_limbs: float
    weight_shape: float
    weight_expression: float
    weight_pose_body: float
    weight_pose_hands: float
    weight_pose_face: float
    weight_limits: float
    weight_smooth: float
    sigma_smooth: float
    pose_limit_body: float
    pose_limit_hands: float
    pose_limit_face: float
    iterations: tuple[int, ...]
    free_shape_in_refine: bool
    subject_shape: bool | str
    subject_shape_frames: int
    limb_outlier_fraction: float
    limb_outlier_min: float
    device: str

    def __post_init__(self) -> None:
        if len(self.iterations) != len(STAGES):
            raise BodyFitError(
                f"body_fit.iterations lists {len(self.iterations)} numbers, one per stage {STAGES} expected"
            )

    @property
    def torch_device(self) -> torch.device:
        if self.device == "auto":
            return torch.device("cuda" if torch.cuda.is_available() else "cpu")
        return torch.device(self.device)


@dataclass
class BodyFit:
    """The fitted parameters of an action of F frames: betas (B,), pose (F, K, 3) axis-angle with joint 0 the
    global rotation about the root joint, translation (F, 3) metres, expression (F, E); keypoints (F, 118, 3) of
    the fitted model; dropped (F, 118) bool: the 3D keypoints left out for implausible limbs; per-stage objective
    values and seconds in `stages`."""

    betas: np.ndarray
    pose: np.ndarray
    translation: np.ndarray
    expression: np.ndarray
    keypoints: np.ndarray
    dropped: np.ndarray
    stages: list[dict] = field(default_factory=list)


def fit_sequence(
    model: BodyModel,
    keypoints3d: np.ndarray,
    settings: BodyFitSettings = BodyFitSettings(),
    keypoints2d: np.ndarray | None = None,
    cameras: list[Camera] | None = None,
    betas: np.ndarray | None = None,
    segments: np.ndarray | None = None,
) -> BodyFit:
    """Fit `model` to keypoints3d: (F, 118, 4) x, y, z metres and confidence per frame (consecutive frames of one
    action), and, in the last stage, to keypoints2d: (F, C, 118, 3) pixels and confidence seen by `cameras` (C).
    betas (B,): the shape, held in every stage (the subject's, `fit_subject_shape`), instead of the one that these
    frames' shape stage finds and the refine stage moves. segments (F,): a label per frame where the frames are not
    all consecutive (frames of several actions, or with gaps): the smoothness term spans only three frames in a row
    of one label."""
    keypoints3d = np.asarray(keypoints3d, dtype=np.float64)
    if keypoints3d.ndim != 3 or keypoints3d.shape[1:] != (len(model.keypoint_names), 4):
        raise BodyFitError(f"keypoints3d must be (frames, {len(model.keypoint_names)}, 4), got {keypoints3d.shape}")
    if (keypoints2d is None) != (cameras is None):
        raise BodyFitError("keypoints2d and cameras come together")
    if keypoints2d is not None and np.shape(keypoints2d)[:2] != (len(keypoints3d), len(cameras)):
        raise BodyFitError(
            f"keypoints2d must be (frames={len(keypoints3d)}, cameras={len(cameras)}, keypoints, 3), "
            f"got {np.shape(keypoints2d)}"
        )
    if segments is not None and np.shape(segments) != (len(keypoints3d),):
        raise BodyFitError(f"segments must have one label per frame ({len(keypoints3d)}), got {np.shape(segments)}")
    problem = _Problem(model, keypoints3d, settings, keypoints2d, cameras, segments)
    if betas is not None:
        betas = np.asarray(betas, dtype=np.float64).reshape(-1)
        if len(betas) != model.num_shape:
            raise BodyFitError(f"betas must have the model's {model.num_shape} shape components, got {len(betas)}")
        with torch.no_grad():
            problem.betas.copy_(torch.as_tensor(betas, dtype=problem.betas.dtype))
    problem.run(shape=betas is None)
    return problem.result()


class _Problem:
    """The parameters, the targets and the objective of one sequence fit."""

    def __init__(
        self, model: BodyModel, keypoints3d: np.ndarray, settings: BodyFitSettings, keypoints2d, cameras, segments=None
    ):
        device, dtype = settings.torch_device, torch.float32
        self.settings = settings
        self.lbs = LBS(keypoint_body_model(model), dtype=dtype, device=device)
        self.groups: JointGroups = joint_groups(model)
        frames = len(keypoints3d)
        finite = np.isfinite(keypoints3d).all(-1)
        confidence = np.where(finite & (keypoints3d[..., 3] >= settings.min_confidence), keypoints3d[..., 3], 0.0)
        tensor = lambda array: torch.as_tensor(np.asarray(array), dtype=dtype, device=device)  # noqa: E731
        self.target = tensor(np.where(confidence[..., None] > 0, keypoints3d[..., :3], 0.0))
        self.confidence = tensor(confidence)
        self.projection = None
        if keypoints2d is not None:
            keypoints2d = np.asarray(keypoints2d, dtype=np.float64)
            good = np.isfinite(keypoints2d).all(-1) & (keypoints2d[..., 2] >= settings.min_confidence)
            self.target2d = tensor(np.where(good[..., None], keypoints2d[..., :2], 0.0))
            self.confidence2d = tensor(np.where(good, keypoints2d[..., 2], 0.0))
            self.projection = Projection(cameras, dtype=dtype, device=device)
        self.betas = torch.zeros(model.num_shape, dtype=dtype, device=device, requires_grad=True)
        self.pose = torch.zeros(frames, model.num_joints, 3, dtype=dtype, device=device, requires_grad=True)
        self.translation = torch.zeros(frames, 3, dtype=dtype, device=device, requires_grad=True)
        self.expression = torch.zeros(frames, model.num_expression, dtype=dtype, device=device, requires_grad=True)
        self.limits = torch.zeros(model.num_joints, dtype=dtype, device=device)
        self.limits[self.groups.body] = settings.pose_limit_body
        self.limits[self.groups.hands] = settings.pose_limit_hands
        self.limits[self.groups.face] = settings.pose_limit_face
        self.limits[0] = float("inf")
        self.stages: list[dict] = []
        # 1 for each run of three frames within one segment, which the smoothness term spans; None: every run
        self.smooth_weight = None
        labels = None if segments is None else np.asarray(segments)
        if labels is not None and (labels != labels[0]).any():
            self.smooth_weight = tensor((labels[2:] == labels[1:-1]) & (labels[1:-1] == labels[:-2]))
        self.dropped = np.zeros(confidence.shape, dtype=bool)
        if not (confidence > 0).any():
            raise BodyFitError("no 3D keypoint in any frame: nothing to fit")

    # -- stages ------------------------------------------------------------------------------------------------

    def run(self, shape: bool = True) -> None:
        """Every stage; `shape` False: the betas are given (the subject's) and held: no shape stage, and the refine
        stage leaves them as they are."""
        iterations = dict(zip(STAGES, self.settings.iterations))
        if shape:
            self._stage("shape", [self.betas], iterations["shape"], self._shape_objective)
        self._drop_implausible_limbs()
        self._initial_global()
        body = np.concatenate([[0], self.groups.body])
        self._aim_bones(self.groups.body)
        self._stage(
            "global",
            [self.pose, self.translation],
            iterations["global"],
            lambda: self._objective(keypoints=TORSO, joints=[0], sigma=self.settings.sigma_3d_initial),
            joints=[0],
        )
        self._stage(
            "body",
            [self.pose, self.translation],
            iterations["body"],
            lambda: self._objective(keypoints=np.r_[BODY], joints=body, sigma=self.settings.sigma_3d_initial),
            joints=body,
        )
        detail = np.concatenate([self.groups.hands, self.groups.face])
        self._aim_bones(np.concatenate([self.groups.body, self.groups.hands]), only=self.groups.hands)
        everything = np.arange(self.pose.shape[1])
        self._stage(
            "hands_face",
            [self.pose, self.expression],
            iterations["hands_face"],
            lambda: self._objective(keypoints=np.r_[LEFT_HAND, RIGHT_HAND, FACE], joints=detail, expression=True),
            joints=detail,
        )
        free_shape = self.settings.free_shape_in_refine and shape
        refine = [self.pose, self.translation, self.expression] + ([self.betas] if free_shape else [])
        self._stage(
            "refine",
            refine,
            iterations["refine"],
            lambda: self._objective(
                keypoints=np.arange(self.target.shape[1]),
                joints=everything,
                expression=True,
                shape=free_shape,
                use_2d=True,
            ),
            joints=everything,
        )

    def _stage(self, name: str, parameters: list[torch.Tensor], iterations: int, objective, joints=None) -> None:
        if iterations <= 0:
            return
        started = time.perf_counter()
        mask = None
        if joints is not None:
            mask = torch.zeros(self.pose.shape[1], 1, dtype=self.pose.dtype, device=self.pose.device)
            mask[np.asarray(joints)] = 1.0
        optimiser = torch.optim.LBFGS(
            parameters,
            lr=1.0,
            max_iter=iterations,
            history_size=20,
            line_search_fn="strong_wolfe",
            tolerance_grad=1e-9,
            tolerance_change=1e-12,
        )
        evaluations = 0

        def closure():
            nonlocal evaluations
            evaluations += 1
            optimiser.zero_grad()
            value = objective()
            value.backward()
            if mask is not None and self.pose.grad is not None:
                self.pose.grad.mul_(mask)  # joints outside this stage stay as they are
            return value

        first = float(closure().detach())
        optimiser.step(closure)
        with torch.no_grad():
            last = float(objective())
        seconds = time.perf_counter() - started
        self.stages.append({"stage": name, "start": first, "end": last, "evaluations": evaluations, "seconds": seconds})
        log.info(
            "fit stage %s: objective %.5g -> %.5g in %d evaluations, %.1f s", name, first, last, evaluations, seconds
        )

    def _drop_implausible_limbs(self) -> None:
        """Leave out, per frame, the 3D keypoints that make limbs (PLAUSIBILITY_LIMBS) implausibly long or short for
        the fitted shape. A bad limb's two ends are suspects; the one in most bad limbs goes first (then the one
        with the larger share of bad limbs among its seen ones, then the less confident), and the limbs are judged
        again without it, until no bad limb is left: an elbow far off spoils both arm bones and goes, leaving
        shoulder and wrist; an ankle far off spoils the limbs to both toes and goes, not the two toes; a wrist far
        off spoils its forearm, a bad limb of the elbow's two, and goes."""
        settings = self.settings
        with torch.no_grad():
            rest = self.lbs.keypoints(self.lbs(betas=self.betas[None]))[0].cpu().numpy()
        first, second = np.array(PLAUSIBILITY_LIMBS).T
        expected = limb_lengths(rest, PLAUSIBILITY_LIMBS)
        allowed = np.maximum(settings.limb_outlier_fraction * expected, settings.limb_outlier_min)
        target = self.target.cpu().numpy()
        confidence = self.confidence.cpu().numpy().copy()
        bad_limbs = np.abs(limb_lengths(target, PLAUSIBILITY_LIMBS) - expected) > allowed  # (F, L)
        for frame in np.flatnonzero(bad_limbs.any(1)):
            seen = confidence[frame] > 0
            while True:
                live = seen[first] & seen[second]
                bad = live & bad_limbs[frame]
                if not bad.any():
                    break
                count_bad = np.bincount(np.r_[first[bad], second[bad]], minlength=len(seen))
                count_live = np.bincount(np.r_[first[live], second[live]], minlength=len(seen))
                share = count_bad / np.maximum(count_live, 1)
                suspects = np.flatnonzero(count_bad)
                worst = max(suspects, key=lambda key: (count_bad[key], share[key], -confidence[frame, key]))
                seen[worst] = False
                confidence[frame, worst] = 0.0
                self.dropped[frame, worst] = True
        if self.dropped.any():
            log.info(
                "%d 3D keypoints in %d frames left out: their limbs are implausible for the fitted shape",
                self.dropped.sum(),
                self.dropped.any(1).sum(),
            )
            self.confidence = torch.as_tensor(confidence, dtype=self.confidence.dtype, device=self.confidence.device)

    def _initial_global(self) -> None:
        """Per frame rotation and translation that carry the rest pose's torso keypoints onto the observed ones
        (Kabsch); frames with fewer than 3 torso keypoints take the nearest frame's."""
        with torch.no_grad():
            rest = self._keypoints(torch.zeros_like(self.pose), torch.zeros_like(self.translation))[0]
            root = self.lbs(betas=self.betas[None]).joints[0, 0]
            seen = (self.confidence[:, TORSO] > 0).sum(1) >= 3
            if not seen.any():
                raise BodyFitError(
                    "no frame has 3 torso keypoints (neck, shoulders, hips): the fit cannot place the body"
                )
            good = np.flatnonzero(seen.cpu().numpy())
            for frame in range(len(self.pose)):
                source = good[np.argmin(np.abs(good - frame))]
                weight = self.confidence[source, TORSO]
                rotation, translation = _kabsch(rest[TORSO], self.target[source, TORSO], weight)
                # LBS rotates about the root joint, then translates: R (x - j0) + j0 + t = R x + (t + j0 - R j0)
                self.pose[frame, 0] = matrix_to_axis_angle(rotation)
                self.translation[frame] = translation - root + rotation @ root

    def _aim_bones(self, joints: np.ndarray, only: np.ndarray | None = None) -> None:
        """Initial rotations by aiming bones (inverse kinematics, swing only): from the root outwards, each joint
        that carries a keypoint of its own is turned so that the directions from it to the keypoint joints below it
        (the nearest observed ones: the wrist stands in for an unseen elbow) point where the observed keypoints
        are: the smallest rotation for one child, the best one (Kabsch) for several. Joints in between keep their
        rotation; the L-BFGS stages then fix the twist.

        joints: the joints that may be turned and carry keypoints; only: turn just these (the others still give
        the directions). A frame that sees no keypoint below a joint takes that joint's rotation from the nearest
        frame that does."""
        anchors = self._anchors
        allowed = set(int(j) for j in (joints if only is None else only))
        usable = {joint: key for joint, key in anchors.items() if joint in set(int(j) for j in joints)}
        parents = self.lbs.parents
        depth = np.array([0 if k == 0 else 1 for k in range(len(parents))])
        for joint in range(1, len(parents)):
            depth[joint] = depth[parents[joint]] + 1
        children: dict[int, list[int]] = {joint: [] for joint in usable}
        for joint in usable:
            ancestor = parents[joint]
            while ancestor >= 0 and ancestor not in usable:
                ancestor = parents[ancestor]
            if ancestor >= 0:
                children[ancestor].append(joint)
        seen = (self.confidence > 0).cpu().numpy()
        with torch.no_grad():
            for joint in sorted(children, key=lambda j: depth[j]):
                if joint not in allowed or not children[joint]:
                    continue
                output = self.lbs(
                    betas=self.betas[None].expand(len(self.pose), -1), pose=self.pose, translation=self.translation
                )
                world = output.transforms[:, joint, :3, :3]
                parent_world = output.transforms[:, parents[joint], :3, :3]
                aimed = []
                for frame in range(len(self.pose)):
                    targets = _observed_below(joint, children, usable, seen[frame])
                    if not targets:
                        continue
                    aimed.append(frame)
                    keys = [usable[target] for target in targets]
                    # from where the joint now is (its parents were aimed already) to where the keypoints are
                    current = output.joints[frame, targets] - output.joints[frame, joint]
                    observed = self.target[frame, keys] - output.joints[frame, joint]
                    turn = _aligning_rotation(current, observed, self.confidence[frame, keys])
                    local = parent_world[frame].T @ turn @ world[frame]
                    self.pose[frame, joint] = matrix_to_axis_angle(local)
                if aimed:  # frames that see nothing below this joint start from the nearest frame that does
                    aimed = np.array(aimed)
                    for frame in sorted(set(range(len(self.pose))) - set(aimed.tolist())):
                        self.pose[frame, joint] = self.pose[aimed[np.argmin(np.abs(aimed - frame))], joint]

    @property
    def _anchors(self) -> dict[int, int]:
        """{joint: keypoint} for the keypoints that are exactly one joint of the model."""
        regressor = self.lbs.keypoint_regressor.cpu().numpy()
        vertices = self.lbs.v_template.shape[0]
        found = {}
        for key, row in enumerate(regressor):
            entries = np.flatnonzero(np.abs(row) > 1e-8)
            if len(entries) == 1 and entries[0] >= vertices and abs(row[entries[0]] - 1) < 1e-6:
                found.setdefault(int(entries[0] - vertices), key)
        return found

    # -- objective ---------------------------------------------------------------------------------------------

    def _keypoints(self, pose: torch.Tensor, translation: torch.Tensor, expression: torch.Tensor | None = None):
        frames = len(pose)
        betas = self.betas[None].expand(frames, -1)
        expression = torch.zeros_like(self.expression) if expression is None else expression
        output = self.lbs(betas=betas, expression=expression, pose=pose, translation=translation)
        return self.lbs.keypoints(output)

    def _shape_objective(self) -> torch.Tensor:
        measured, weight = self._measured_limbs
        rest = self.lbs.keypoints(self.lbs(betas=self.betas[None]))[0]
        residual = (limb_lengths(rest) - measured) ** 2
        data = (weight * geman_mcclure(residual, self.settings.sigma_3d)).sum() / weight.sum().clamp(min=1e-9)
        return self.settings.weight_limbs * data + self.settings.weight_shape * (self.betas**2).mean()

    @property
    def _measured_limbs(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Median length (m) of each limb over the frames that see both its ends, and a 0/1 weight."""
        if not hasattr(self, "_limbs"):
            target = self.target.cpu().numpy()
            seen = self.confidence.cpu().numpy() > 0
            first, second = np.array(LIMBS).T
            lengths = np.where(seen[:, first] & seen[:, second], limb_lengths(target), np.nan)
            with warnings.catch_warnings():  # a limb seen in no frame has no median: weight 0 below
                warnings.simplefilter("ignore", RuntimeWarning)
                measured = np.nanmedian(lengths, axis=0)
            weight = np.isfinite(measured).astype(np.float64)
            self._limbs = (
                torch.as_tensor(np.nan_to_num(measured), dtype=self.betas.dtype, device=self.betas.device),
                torch.as_tensor(weight, dtype=self.betas.dtype, device=self.betas.device),
            )
        return self._limbs

    def _objective(
        self,
        keypoints,
        joints,
        expression: bool = False,
        shape: bool = False,
        use_2d: bool = False,
        sigma: float | None = None,
    ):
        settings = self.settings
        sigma = settings.sigma_3d if sigma is None else sigma
        predicted = self._keypoints(self.pose, self.translation, self.expression if expression else None)
        keypoints = np.asarray(keypoints)
        confidence = self.confidence[:, keypoints]
        squared = ((predicted[:, keypoints] - self.target[:, keypoints]) ** 2).sum(-1)
        # scaled by sigma^2 so that a residual well below sigma costs the same whatever sigma is
        robust = geman_mcclure(squared, sigma) * (sigma / settings.sigma_3d) ** 2
        value = settings.weight_3d * (confidence * robust).sum() / confidence.sum().clamp(min=1e-9)
        if use_2d and self.projection is not None:
            pixels, depth = self.projection(predicted)
            weight = self.confidence2d * (depth > 0)
            squared2d = ((pixels - self.target2d) ** 2).sum(-1)
            value = value + settings.weight_2d * (
                weight * geman_mcclure(squared2d, settings.sigma_2d)
            ).sum() / weight.sum().clamp(min=1e-9)
        value = value + self._pose_prior(joints)
        if expression:
            value = value + settings.weight_expression * (self.expression**2).mean()
        if shape:
            value = value + settings.weight_shape * (self.betas**2).mean()
        if len(predicted) >= 3 and settings.weight_smooth > 0:
            # robust as well: jitter (accelerations about sigma_smooth and below) is smoothed away, while the large
            # accelerations of real motion, or of frames far apart in time, pull with vanishing force
            jerk = geman_mcclure((acceleration(predicted[:, keypoints]) ** 2).sum(-1), settings.sigma_smooth)
            if self.smooth_weight is None:
                value = value + settings.weight_smooth * jerk.mean()
            elif self.smooth_weight.sum() > 0:  # the runs of three frames within one segment
                runs = self.smooth_weight[:, None]
                value = value + settings.weight_smooth * (jerk * runs).sum() / (runs.sum() * jerk.shape[1])
        return value

    def _pose_prior(self, joints) -> torch.Tensor:
        settings = self.settings
        squared = (self.pose**2).sum(-1)  # (F, K) squared rotation angle
        value = self.pose.new_zeros(())
        for group, weight in (
            (self.groups.body, settings.weight_pose_body),
            (self.groups.hands, settings.weight_pose_hands),
            (self.groups.face, settings.weight_pose_face),
        ):
            if len(group):
                value = value + weight * squared[:, group].mean()
        angle = torch.sqrt(squared[:, 1:] + 1e-12)
        excess = torch.relu(angle - self.limits[1:])
        return value + settings.weight_limits * (excess**2).mean()

    def result(self) -> BodyFit:
        with torch.no_grad():
            keypoints = self._keypoints(self.pose, self.translation, self.expression)
        numpy = lambda tensor: tensor.detach().cpu().double().numpy()  # noqa: E731
        return BodyFit(
            numpy(self.betas),
            numpy(self.pose),
            numpy(self.translation),
            numpy(self.expression),
            numpy(keypoints),
            self.dropped,
            self.stages,
        )


def _kabsch(source: torch.Tensor, target: torch.Tensor, weight: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Rotation R and translation t minimising sum w |R source + t - target|^2 over points (n, 3) with weights
    (n,); points of weight 0 take no part."""
    weight = weight / weight.sum()
    source_mean = (weight[:, None] * source).sum(0)
    target_mean = (weight[:, None] * target).sum(0)
    rotation = _best_rotation(source - source_mean, target - target_mean, weight)
    return rotation, target_mean - rotation @ source_mean


def _best_rotation(source: torch.Tensor, target: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """The rotation (3, 3) minimising sum w |R source - target|^2 over vectors (n, 3) with weights (n,) (SVD of
    the weighted covariance, reflections excluded)."""
    covariance = (target * weight[:, None]).T.double() @ source.double()
    u, _, vt = torch.linalg.svd(covariance)
    sign = float(torch.sign(torch.linalg.det(u @ vt)))
    return (u @ torch.diag(torch.tensor([1.0, 1.0, sign], dtype=torch.float64, device=u.device)) @ vt).to(source.dtype)


def _observed_below(joint: int, children: dict, keys: dict, seen: np.ndarray) -> list[int]:
    """The nearest keypoint joints below `joint` whose keypoints are observed (seen: (118,) bool), looking past
    unobserved ones."""
    found = []
    for child in children.get(joint, []):
        found.extend([child] if seen[keys[child]] else _observed_below(child, children, keys, seen))
    return found


def _aligning_rotation(current: torch.Tensor, observed: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """Rotation (3, 3) turning directions current (n, 3) onto observed (n, 3), weights (n,): the smallest rotation
    between the two directions when one has weight, else the weighted Kabsch rotation."""
    use = weight > 0
    current, observed, weight = current[use], observed[use], weight[use]
    if len(current) == 1:
        a = current[0] / current[0].norm().clamp(min=1e-9)
        b = observed[0] / observed[0].norm().clamp(min=1e-9)
        axis = torch.linalg.cross(a, b)
        sine, cosine = axis.norm(), (a * b).sum()
        if sine < 1e-8:
            return torch.eye(3, dtype=current.dtype, device=current.device)
        return axis_angle_to_matrix(axis / sine * torch.atan2(sine, cosine))
    return _best_rotation(current, observed, weight)


def fit_action(
    keypoints3d_dirs: list,
    keypoints2d_dirs: list,
    cameras_path,
    body_model_path,
    frames: list[int],
    settings: BodyFitSettings,
    out_dir,
    subject_shape=None,
) -> BodyFit:
    """Fit the body model file `body_model_path` to the action's frames: 3D keypoints from
    keypoints3d_dirs (chunk folders of <frame:06d>.json, EasyMocap keypoints3d), 2D keypoints from
    keypoints2d_dirs (chunk folders of <cam>/<frame:06d>.json, EasyMocap annots) seen by the cameras of
    cameras_path. Writes out_dir/smpl/<frame:06d>.json (EasyMocap smpl layout: Rh, Th, poses with the root's
    three zeros first, shapes, expression), out_dir/fit.npz (`smplxlite.io.body_fit`: frames, model,
    joint_names, pose, global_orient, transl, betas, expression, keypoints, and smplx's per-part pose arrays for
    SMPL-X) and out_dir/summary.tsv (per frame: keypoints used, the mean distance of the fit to them, mm, and
    the keypoints dropped for implausible limbs, per part) and out_dir/stages.tsv (objective and seconds per stage).
    subject_shape: the subject's shape file (`fit_subject_shape`): the fit holds its betas, with no shape stage of
    its own, so that every action of the subject has the one shape."""
    from smplxlite.body.model import load_body_model
    from smplxlite.io.body_fit import BodyFitFile, read_body_shape, write_body_fit
    from smplxlite.io.keypoints import SmplParameters, read_keypoints3d, write_smpl
    from smplxlite.io.tables import write_summary

    started = time.perf_counter()
    model = load_body_model(body_model_path)
    keypoints3d = np.stack([read_keypoints3d(_frame_file(keypoints3d_dirs, frame, "")) for frame in frames])
    _, keypoints2d, cameras = read_fit_views(keypoints2d_dirs, frames, cameras_path)
    log.info("fitting %s to %d frames (%d views)", Path(body_model_path).name, len(frames), len(cameras))
    betas = None
    if subject_shape is not None:
        shape = read_body_shape(subject_shape)
        if len(shape.betas) != model.num_shape:
            raise BodyFitError(
                f"{subject_shape}: {len(shape.betas)} shape components, the body model {body_model_path} has "
                f"{model.num_shape}; rerun its body_shape"
            )
        betas = shape.betas
        log.info("the subject's shape, held (fitted on %d frames of %s)", shape.frames, ", ".join(shape.actions))
    fit = fit_sequence(model, keypoints3d, settings, keypoints2d, cameras, betas=betas)
    out_dir = Path(out_dir)
    rows = []
    model_name = str(model.meta.get("source", Path(body_model_path).name))
    root_rest = model.J_regressor[0] @ (model.v_template + model.shapedirs @ fit.betas)
    for index, frame in enumerate(frames):
        rotation = axis_angle_to_matrix(torch.as_tensor(fit.pose[index, 0])).numpy()
        poses = fit.pose[index].copy()
        poses[0] = 0.0
        parameters = SmplParameters(
            Rh=fit.pose[index, 0],
            Th=fit.translation[index] + root_rest - rotation @ root_rest,
            poses=poses.reshape(-1),
            shapes=fit.betas,
            expression=fit.expression[index],
            model=model_name,
        )
        write_smpl(out_dir / "smpl" / f"{frame:06d}.json", parameters)
        seen = (keypoints3d[index, :, 3] > 0) & ~fit.dropped[index]
        distance = np.linalg.norm(fit.keypoints[index] - keypoints3d[index, :, :3], axis=-1) * 1000
        row = {"frame": frame}
        for part, keys in (("body", BODY), ("hands", np.r_[LEFT_HAND, RIGHT_HAND]), ("face", FACE)):
            use = seen[keys]
            row[f"{part}_keypoints"] = int(use.sum())
            row[f"{part}_distance_mm"] = float(distance[keys][use].mean()) if use.any() else float("nan")
            row[f"{part}_dropped"] = int(fit.dropped[index, keys].sum())
        if fit.dropped[index].any():
            log.info("frame %d: 3D keypoints %s left out, implausible limbs", frame, np.flatnonzero(fit.dropped[index]))
        if not seen.any():
            log.warning("frame %d: no 3D keypoint; its fit rests on its neighbours and the priors", frame)
        rows.append(row)
    write_body_fit(
        out_dir / "fit.npz",
        BodyFitFile(
            frames=np.asarray(frames),
            betas=fit.betas,
            pose=fit.pose,
            transl=fit.translation,
            expression=fit.expression,
            keypoints=fit.keypoints,
            model=model_name,
            joint_names=model.joint_names,
        ),
    )
    write_summary(out_dir, "body_fit", rows)
    write_summary(out_dir, "body_fit_stages", fit.stages)
    elapsed = time.perf_counter() - started
    log.info("fitted %d frames in %.1f s (%.2f s per frame)", len(frames), elapsed, elapsed / len(frames))
    return fit


def read_fit_views(keypoints2d_dirs: list, frames: list[int], cameras_path) -> tuple[list[str], np.ndarray, list]:
    """What a fit's refine stage reads of one action's views: the camera names (C, sorted), the 2D keypoints
    (F, C, 118, 3) of `frames` from keypoints2d chunk folders (<cam>/<frame:06d>.json, EasyMocap annots) and the
    cameras (C) of the calibration `cameras_path` in that order; a camera that the calibration lacks is named."""
    from smplxlite.io.cameras import read_cameras_json, select_cameras
    from smplxlite.io.keypoints import read_views

    names, keypoints2d = read_views(keypoints2d_dirs, frames)
    cameras = select_cameras(read_cameras_json(cameras_path), names, f"{cameras_path} for the body fit")
    return names, keypoints2d, cameras


def fit_subject_shape(
    keypoints3d_dirs: list,
    body_model_path,
    settings: BodyFitSettings,
    out_path,
    keypoints2d_dirs: list | None = None,
    cameras_paths: dict | None = None,
) -> np.ndarray:
    """The subject's shape: the mean of the betas (B,) that a fit (`fit_sequence`, every stage) finds on each of
    its actions' frames, from the 3D keypoint chunk folders `keypoints3d_dirs` (results/<subject>/<action>/
    triangulation/<chunk>, of several of the subject's actions); at most `settings.subject_shape_frames` frames in
    all, spread over them. With `keypoints2d_dirs` (the same actions' keypoints2d/<chunk> folders) and
    `cameras_paths` (each action's calibration, cameras.json by action name) each action's fit reads its own views
    and calibration, as `fit_action` does, and its refine stage fits the 2D keypoints too. Written to `out_path`
    (`smplxlite.io.body_fit.write_body_shape`).

    An action's few frames fix a shape only as well as the detector's errors in them allow (on the sweep, s03's legs
    came out 17 to 43 mm short from 3 frames), and those errors depend on the action's poses. The mean over actions
    averages them; one fit to all the frames pooled does not, since it finds the one shape that serves every pose
    under the detector's keypoint definition: on the sweep it lay 12.9 to 24.2 mm from the true shape where the mean
    of the actions' shapes lay 6.1 to 11.1, on four subjects of five (docs/body_fit.md, benchmarks/body_shape.py)."""
    from smplxlite.body.model import load_body_model
    from smplxlite.io.body_fit import BodyShapeFile, write_body_shape
    from smplxlite.io.keypoints import read_keypoints3d

    started = time.perf_counter()
    frames = sorted(
        (Path(folder).parent.parent.name, int(path.stem), path)
        for folder in keypoints3d_dirs
        for path in Path(folder).glob("[0-9]*.json")
    )
    if not frames:
        raise BodyFitError(f"no 3D keypoint file in {', '.join(map(str, keypoints3d_dirs))}: no shape to fit")
    if len(frames) > settings.subject_shape_frames:
        chosen = np.linspace(0, len(frames) - 1, settings.subject_shape_frames).round().astype(int)
        frames = [frames[index] for index in np.unique(chosen)]
    # a new segment wherever the action changes or a frame is not the one after the last: no smoothing across
    follows = [
        index > 0 and (action, number - 1) == frames[index - 1][:2] for index, (action, number, _) in enumerate(frames)
    ]
    segments = np.cumsum(np.logical_not(follows))
    actions = sorted({action for action, _, _ in frames})
    with_views = bool(keypoints2d_dirs and cameras_paths)
    if with_views and (missing := [action for action in actions if action not in cameras_paths]):
        raise BodyFitError(f"the subject's shape: no calibration given for action(s) {', '.join(missing)}")
    model = load_body_model(body_model_path)
    log.info(
        "fitting the subject's shape to %d frames of %s (%s)",
        len(frames),
        ", ".join(actions),
        "3D and 2D keypoints" if with_views else "3D keypoints",
    )
    keypoints3d = np.stack([read_keypoints3d(path) for _, _, path in frames])
    of_action = np.array([action for action, _, _ in frames])
    shapes = []
    for action in actions:
        use = of_action == action
        keypoints2d, cameras = None, None
        if with_views:
            folders = [folder for folder in keypoints2d_dirs if Path(folder).parent.parent.name == action]
            numbers = [number for name, number, _ in frames if name == action]
            _, keypoints2d, cameras = read_fit_views(folders, numbers, cameras_paths[action])
        fit = fit_sequence(model, keypoints3d[use], settings, keypoints2d, cameras, segments=segments[use])
        log.info("%s: shape from %d frames%s", action, use.sum(), f", {len(cameras)} views" if cameras else "")
        shapes.append(fit.betas)
    # rounded to the fits' float32, so that the file holds the very shape that every action's fit holds
    betas = np.mean(shapes, axis=0).astype(np.float32).astype(np.float64)
    model_name = str(model.meta.get("source", Path(body_model_path).name))
    write_body_shape(out_path, BodyShapeFile(model_name, betas, len(frames), actions))
    seconds = time.perf_counter() - started
    log.info("the subject's shape, the mean of %d actions' shapes, in %.1f s", len(actions), seconds)
    return betas


def _frame_file(folders: list, frame: int, subfolder: str) -> Path:
    """The file of `frame` in whichever of the chunk folders holds it."""
    for folder in folders:
        path = Path(folder) / subfolder / f"{frame:06d}.json"
        if path.is_file():
            return path
    raise BodyFitError(
        f"frame {frame}: no {subfolder or 'keypoints3d'} file {frame:06d}.json in {', '.join(map(str, folders))}"
    )
