"""The paper's 15 actions as joint-angle motions of the anny body model, with finger and facial motion.

Angles are local joint rotations about the body's rest axes (x to the body's left, y up, z forward), as LBS takes
them: a positive x rotation turns a hanging limb backwards (knees bend) and a negative one forwards (arms and thighs
swing forward); a positive z rotation raises the left arm sideways. Terms are written for the left side: a right
joint's y and z angles are mirrored. A term replaces the base pose (arms lowered from anny's A-pose) on its channel,
so its angle is measured from the A-pose. Each term is a sine over the clip,
angle(t) = offset + amplitude sin(2 pi (cycles t + phase)) with t in [0, 1) from the first frame to the last, so that
a clip of three frames and one of 200 show the same motion at different sampling.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

ACTIONS = (
    "discussion",
    "debating",
    "presentation",
    "eating",
    "directions",
    "greeting",
    "purchasing",
    "posing",
    "waiting",
    "walking",
    "walking_dog",
    "phoning",
    "taking_photo",
    "turning_around",
    "stretching",
)
_AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class Term:
    """A sinusoidal channel: degrees (joint angles) or 0-1 values (finger curl, facial actions)."""

    offset: float
    amplitude: float = 0.0
    cycles: float = 1.0
    phase: float = 0.0

    def at(self, t: np.ndarray) -> np.ndarray:
        return self.offset + self.amplitude * np.sin(2 * np.pi * (self.cycles * t + self.phase))


@dataclass(frozen=True)
class Action:
    """joints: {(joint, axis): Term} in degrees, paired joints named with '.L' (mirrored to '.R' unless the '.R' joint
    has its own term) or given per side; fingers: {'L' | 'R': Term} curl 0 (open) to 1 (fist); face: {facial action:
    Term} clipped to [0, 1]; walk: metres forward over the clip; turn: degrees of yaw over the clip."""

    joints: dict[tuple[str, str], Term] = field(default_factory=dict)
    fingers: dict[str, Term] = field(default_factory=dict)
    face: dict[str, Term] = field(default_factory=dict)
    walk: float = 0.0
    turn: float = 0.0
    mirror: bool = True


_TALK = {"jawOpen": Term(0.15, 0.15, 6.0)}
_BASE = {("upperarm01.L", "z"): Term(-38.0), ("lowerarm01.L", "x"): Term(-10.0)}  # from anny's A-pose to arms down


def _gait(cycles: float, swing: float) -> dict[tuple[str, str], Term]:
    """Alternating leg and arm swing of walking (left leg forward at phase 0)."""
    return {
        ("upperleg01.L", "x"): Term(-5.0, -swing, cycles),
        ("upperleg01.R", "x"): Term(-5.0, -swing, cycles, 0.5),
        ("lowerleg01.L", "x"): Term(20.0, 18.0, cycles, 0.25),
        ("lowerleg01.R", "x"): Term(20.0, 18.0, cycles, 0.75),
        ("upperarm01.L", "x"): Term(0.0, 0.7 * swing, cycles),
        ("upperarm01.R", "x"): Term(0.0, 0.7 * swing, cycles, 0.5),
        ("spine01", "y"): Term(0.0, 5.0, cycles),
    }


LIBRARY: dict[str, Action] = {
    "discussion": Action(
        joints={
            ("upperarm01.L", "x"): Term(-20, 15, 2),
            ("lowerarm01.L", "x"): Term(-50, 20, 2),
            ("upperarm01.R", "x"): Term(-20, 15, 2, 0.5),
            ("lowerarm01.R", "x"): Term(-50, 20, 2, 0.5),
            ("head", "y"): Term(0, 15, 1),
            ("spine01", "y"): Term(0, 8, 1, 0.25),
        },
        fingers={"L": Term(0.3, 0.2, 2), "R": Term(0.3, 0.2, 2, 0.5)},
        face=_TALK,
    ),
    "debating": Action(
        joints={
            ("upperarm01.R", "x"): Term(-60, 20, 3),
            ("lowerarm01.R", "x"): Term(-30, 20, 3),
            ("upperarm01.L", "z"): Term(-20),
            ("lowerarm01.L", "x"): Term(-85),
            ("head", "x"): Term(-5, 8, 3),
        },
        fingers={"L": Term(0.8), "R": Term(0.2, 0.2, 3)},
        face={"jawOpen": Term(0.25, 0.25, 8), "browDownLeft": Term(0.6), "browDownRight": Term(0.6)},
        mirror=False,
    ),
    "presentation": Action(
        joints={
            ("upperarm01.L", "z"): Term(25, 10, 1),
            ("lowerarm01.L", "x"): Term(-5),
            ("lowerarm01.R", "x"): Term(-70),
            ("spine01", "y"): Term(15, 10, 1),
            ("head", "y"): Term(20, 10, 1),
        },
        fingers={"L": Term(0.1), "R": Term(0.7)},
        face=_TALK,
        mirror=False,
    ),
    "eating": Action(
        joints={
            ("upperarm01.R", "x"): Term(-40, 5, 3),
            ("lowerarm01.R", "x"): Term(-105, 20, 3),
            ("lowerarm01.L", "x"): Term(-80),
            ("head", "x"): Term(8),
        },
        fingers={"L": Term(0.5), "R": Term(0.7)},
        face={"jawOpen": Term(0.3, 0.3, 3, 0.25)},
        mirror=False,
    ),
    "directions": Action(
        joints={
            ("upperarm01.R", "x"): Term(-75, 5, 1),
            ("upperarm01.R", "z"): Term(-20),
            ("lowerarm01.R", "x"): Term(-5),
            ("head", "y"): Term(-15, 20, 1),
        },
        fingers={"L": Term(0.3), "R": Term(0.9)},
        face=_TALK,
        mirror=False,
    ),
    "greeting": Action(
        joints={
            ("upperarm01.R", "z"): Term(115),
            ("lowerarm01.R", "z"): Term(0, 25, 3),
            ("lowerarm01.R", "x"): Term(-30),
            ("head", "x"): Term(5, 5, 2),
        },
        fingers={"L": Term(0.3), "R": Term(0.05)},
        face={"mouthSmileLeft": Term(0.7), "mouthSmileRight": Term(0.7)},
        mirror=False,
    ),
    "purchasing": Action(
        joints={
            ("upperarm01.L", "x"): Term(-45, 10, 1),
            ("lowerarm01.L", "x"): Term(-60, 10, 1),
            ("spine01", "x"): Term(15),
            ("head", "x"): Term(20, 5, 1),
        },
        fingers={"L": Term(0.6, 0.2, 1), "R": Term(0.6, 0.2, 1, 0.5)},
    ),
    "posing": Action(
        joints={
            ("upperarm01.L", "z"): Term(15),
            ("lowerarm01.L", "x"): Term(-100),
            ("spine01", "y"): Term(0, 10, 1),
            ("head", "y"): Term(0, 15, 1, 0.25),
        },
        fingers={"L": Term(0.5), "R": Term(0.5)},
        face={"mouthSmileLeft": Term(0.5), "mouthSmileRight": Term(0.5)},
    ),
    "waiting": Action(
        joints={
            ("upperarm01.L", "x"): Term(-20),
            ("lowerarm01.L", "x"): Term(-90),
            ("spine01", "z"): Term(0, 3, 1),
            ("head", "y"): Term(0, 25, 1),
        },
        fingers={"L": Term(0.4), "R": Term(0.4)},
        face={"eyeBlinkLeft": Term(0.0, 1.0, 2), "eyeBlinkRight": Term(0.0, 1.0, 2)},
    ),
    "walking": Action(joints=_gait(2, 25), fingers={"L": Term(0.3), "R": Term(0.3)}, walk=1.4, mirror=False),
    "walking_dog": Action(
        joints={
            **_gait(2, 18),
            ("upperarm01.R", "x"): Term(-30),
            ("lowerarm01.R", "x"): Term(-40),
            ("head", "x"): Term(15),
        },
        fingers={"L": Term(0.3), "R": Term(1.0)},
        walk=0.9,
        mirror=False,
    ),
    "phoning": Action(
        joints={
            ("upperarm01.R", "x"): Term(-65),
            ("upperarm01.R", "z"): Term(60),
            ("upperarm01.R", "y"): Term(-30),
            ("lowerarm01.R", "x"): Term(-110),
            ("head", "z"): Term(-10),
            ("upperarm01.L", "x"): Term(-15, 10, 2),
            ("lowerarm01.L", "x"): Term(-40, 15, 2),
        },
        fingers={"L": Term(0.3, 0.2, 2), "R": Term(0.8)},
        face=_TALK,
        mirror=False,
    ),
    "taking_photo": Action(
        joints={
            ("upperarm01.L", "x"): Term(-65, 5, 1),
            ("upperarm01.L", "y"): Term(-20),
            ("lowerarm01.L", "x"): Term(-95),
            ("head", "x"): Term(-5),
        },
        fingers={"L": Term(0.6), "R": Term(0.6)},
        face={"eyeSquintLeft": Term(0.6), "eyeSquintRight": Term(0.2)},
    ),
    "turning_around": Action(
        joints={**_gait(3, 12), ("upperarm01.L", "x"): Term(0, 8, 3), ("upperarm01.R", "x"): Term(0, 8, 3, 0.5)},
        fingers={"L": Term(0.3), "R": Term(0.3)},
        turn=360.0,
        mirror=False,
    ),
    "stretching": Action(
        joints={
            ("upperarm01.L", "z"): Term(115, 10, 1),
            ("lowerarm01.L", "x"): Term(0),
            ("spine01", "x"): Term(-8, 8, 1),
            ("head", "x"): Term(-15, 5, 1),
        },
        fingers={"L": Term(0.1, 0.1, 1), "R": Term(0.1, 0.1, 1)},
        face={"jawOpen": Term(0.3, 0.3, 1, -0.25)},
    ),
}


@dataclass
class Motion:
    """Per-frame body parameters of a clip. rotations: (T, K, 3, 3) local joint rotations (joint 0 the global
    orientation); translation: (T, 3) metres added to the posed body; expression: (T, E) facial actions."""

    rotations: np.ndarray
    translation: np.ndarray
    expression: np.ndarray


def action_motion(
    action: str, joint_names, joints_rest: np.ndarray, expression_names, frames: int, rng: np.random.Generator
) -> Motion:
    """The motion of `action` over `frames` frames for a body with rest joints (K, 3) in the body frame.

    A subject-specific variation (amplitudes within +-15 %, phases within +-0.05 of the clip) comes from `rng`."""
    if action not in LIBRARY:
        raise ValueError(f"unknown action '{action}'; known: {', '.join(ACTIONS)}")
    spec = LIBRARY[action]
    names = list(joint_names)
    t = np.arange(frames) / max(frames, 1)
    scale, shift = rng.uniform(0.85, 1.15), rng.uniform(-0.05, 0.05)
    euler = np.zeros((frames, len(names), 3))
    for (joint, axis), term in _with_mirror({**_BASE, **spec.joints}, spec.mirror).items():
        varied = Term(term.offset, term.amplitude * scale, term.cycles, term.phase + shift)
        euler[:, names.index(joint), _AXES[axis]] += varied.at(t) * (-1.0 if _mirrored_axis(joint, axis) else 1.0)
    rotations = (
        Rotation.from_euler("XYZ", euler.reshape(-1, 3), degrees=True).as_matrix().reshape(frames, len(names), 3, 3)
    )
    for side in ("L", "R"):
        # the elbow's local rotation acts before the upper arm's, in the A-pose where the upper arm hangs out at an
        # angle: turn the terms' axes with it, so that x is the elbow's flexion axis
        upper = joints_rest[names.index(f"lowerarm01.{side}")] - joints_rest[names.index(f"upperarm01.{side}")]
        hang = Rotation.from_euler("z", np.arctan2(upper[0], -upper[1])).as_matrix()
        elbow = names.index(f"lowerarm01.{side}")
        rotations[:, elbow] = hang @ rotations[:, elbow] @ hang.T
    for side in ("L", "R"):
        curl = np.clip(spec.fingers.get(side, Term(0.3)).at(t + shift), 0.0, 1.0)
        rotations = _curl_fingers(rotations, names, joints_rest, side, curl)
    yaw = np.radians(spec.turn) * t
    rotations[:, 0] = Rotation.from_euler("y", yaw[:, None]).as_matrix() @ rotations[:, 0]
    translation = np.zeros((frames, 3))
    translation[:, 2] = spec.walk * (t - 0.5)
    expression_names = list(expression_names)
    expression = np.zeros((frames, len(expression_names)))
    for name, term in spec.face.items():
        if name in expression_names:
            expression[:, expression_names.index(name)] = np.clip(term.at(t + shift), 0.0, 1.0)
    return Motion(rotations, translation, expression)


def _with_mirror(joints: dict, mirror: bool) -> dict:
    """Terms of '.L' joints copied to '.R' where the action mirrors and the right side has no term of its own.

    Axis signs are handled at evaluation: the right side's y and z rotations are the mirror images of the left's."""
    terms = dict(joints)
    for (joint, axis), term in joints.items():
        if joint.endswith(".L"):
            right = (joint[:-2] + ".R", axis)
            if right not in joints and (mirror or (joint, axis) in _BASE):
                terms[right] = term
    return terms


def _mirrored_axis(joint: str, axis: str) -> bool:
    """A right-side joint's y and z angles flip sign: mirroring x -> -x maps a rotation vector (a, b, c) to (a, -b,
    -c)."""
    return joint.endswith(".R") and axis in ("y", "z")


_FINGER_MAX = {"finger1": (25.0, 30.0, 40.0), "default": (60.0, 75.0, 55.0)}  # degrees at a full fist, per bone


def _curl_fingers(
    rotations: np.ndarray, names: list[str], joints: np.ndarray, side: str, curl: np.ndarray
) -> np.ndarray:
    """Flex each finger of one hand by `curl` (T,) of its full-fist angles, about the axis across the finger that
    turns the fingertip towards the palm (the side of the thumb's base)."""
    rotations = rotations.copy()
    palm_side = joints[names.index(f"finger1-1.{side}")]
    for finger in ("finger1", "finger2", "finger3", "finger4", "finger5"):
        maxima = _FINGER_MAX.get(finger, _FINGER_MAX["default"])
        base, tip = joints[names.index(f"{finger}-1.{side}")], joints[names.index(f"{finger}-3.{side}")]
        direction = (tip - base) / np.linalg.norm(tip - base)
        towards_palm = palm_side - base if finger != "finger1" else joints[names.index(f"finger2-1.{side}")] - base
        towards_palm -= direction * (towards_palm @ direction)
        axis = np.cross(towards_palm, direction)
        axis /= np.linalg.norm(axis)
        # rotating `direction` about `axis` by a positive angle moves it towards `towards_palm` when axis = d x p;
        # axis = p x d gives the opposite, hence the minus sign
        for bone, maximum in zip((1, 2, 3), maxima):
            k = names.index(f"{finger}-{bone}.{side}")
            rotvec = -np.radians(maximum) * curl[:, None] * axis
            rotations[:, k] = Rotation.from_rotvec(rotvec).as_matrix() @ rotations[:, k]
    return rotations
