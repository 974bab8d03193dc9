"""The forward model of keypoint fitting: a body model's keypoints as a function of its parameters, and the joint
groups (body, hands, face) that the fit frees stage by stage.

Keypoints read only some vertices (a third of anny's, fewer of SMPL-X's), so the fit poses a reduced model: those
vertices plus one virtual vertex per joint that carries the joint's rest position (linear in shape and expression,
as J_regressor @ v_shaped is) and follows that joint alone. Its keypoints and joints equal the full model's exactly,
at a fraction of the skinning cost.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smplxlite.body.keypoints import FACE, KEYPOINT_NAMES
from smplxlite.body.model import BodyModel


def keypoint_body_model(model: BodyModel) -> BodyModel:
    """A body model whose LBS gives the same keypoints and joints as `model` from only the vertices its keypoint
    regressor reads (see the module docstring). Not a mesh: it has no faces and is never written to disk."""
    n, k = model.num_vertices, model.num_joints
    support = np.flatnonzero(np.abs(model.keypoint_regressor[:, :n]).sum(0) > 0)
    regressor = np.asarray(model.J_regressor, dtype=np.float64)
    joint_shapes = np.einsum("kn,ncb->kcb", regressor, model.shapedirs)
    joint_expressions = np.einsum("kn,ncb->kcb", regressor, model.exprdirs)
    count = len(support)
    posedirs = np.asarray(model.posedirs)
    if posedirs.shape[0]:
        posedirs = posedirs.reshape(len(posedirs), n, 3)[:, support]
        posedirs = np.concatenate([posedirs, np.zeros((len(posedirs), k, 3))], axis=1).reshape(len(posedirs), -1)
    else:
        posedirs = np.zeros((0, 3 * (count + k)))
    keypoint_regressor = np.concatenate(
        [
            model.keypoint_regressor[:, support],
            np.zeros((len(model.keypoint_regressor), k)),
            model.keypoint_regressor[:, n:],
        ],
        axis=1,
    )
    return BodyModel(
        v_template=np.concatenate([model.v_template[support], regressor @ model.v_template]),
        f=np.zeros((0, 3), dtype=np.int64),
        shapedirs=np.concatenate([model.shapedirs[support], joint_shapes]),
        exprdirs=np.concatenate([model.exprdirs[support], joint_expressions]),
        posedirs=posedirs,
        J_regressor=np.concatenate([np.zeros((k, count)), np.eye(k)], axis=1),
        parents=model.parents,
        weights=np.concatenate([model.weights[support], np.eye(k)]),
        vt=np.zeros((0, 2)),
        ft=np.zeros((0, 3), dtype=np.int64),
        keypoint_regressor=keypoint_regressor,
        joint_names=model.joint_names,
        keypoint_names=model.keypoint_names,
        regions=np.zeros(count + k, dtype=np.int64),
        region_names=model.region_names,
        meta={"source": "keypoint support of " + str(model.meta.get("source", "a body model"))},
    )


def descendants(parents: np.ndarray, joint: int) -> np.ndarray:
    """(D,) sorted ids of the joints below `joint` in the tree `parents` (K,), the joint itself excluded."""
    parents = np.asarray(parents)
    found, stack = [], list(np.flatnonzero(parents == joint))
    while stack:
        child = int(stack.pop())
        found.append(child)
        stack.extend(np.flatnonzero(parents == child))
    return np.array(sorted(found), dtype=np.int64)


@dataclass(frozen=True)
class JointGroups:
    """Joint indices per group (root excluded): body (torso, limbs, neck, head, feet and toes), left_hand and
    right_hand (the joints below each wrist), face (the joints below the head: eyes, jaw where the model has them)."""

    body: np.ndarray
    left_hand: np.ndarray
    right_hand: np.ndarray
    face: np.ndarray

    @property
    def hands(self) -> np.ndarray:
        return np.concatenate([self.left_hand, self.right_hand])


def joint_groups(model: BodyModel) -> JointGroups:
    """Groups found from the tree and the keypoints, so that any model file works: a wrist is the joint nearest
    to its hand's wrist keypoint in the rest pose; the head is the joint nearest to the face keypoints' centroid
    (its parent when that joint is a leaf, such as an eye)."""
    names = list(KEYPOINT_NAMES)
    joints = model.J_regressor @ model.v_template
    rest = model.keypoint_regressor @ np.concatenate([model.v_template, joints])
    parents = np.asarray(model.parents)

    def nearest(point: np.ndarray) -> int:
        return int(np.argmin(np.linalg.norm(joints - point, axis=1)))

    left = descendants(parents, nearest(rest[names.index("left_hand_wrist")]))
    right = descendants(parents, nearest(rest[names.index("right_hand_wrist")]))
    head = nearest(rest[FACE].mean(0))
    if not np.any(parents == head):
        head = int(parents[head])
    face = descendants(parents, head)
    taken = np.zeros(len(parents), dtype=bool)
    taken[0] = True
    for group in (left, right, face):
        taken[group] = True
    return JointGroups(body=np.flatnonzero(~taken), left_hand=left, right_hand=right, face=face)
