"""The synthetic capture generator (docs/architecture.md): one capture folder per (subject, action), one per calibration
session, in the layout of docs/architecture.md, with ground truth under gt/ that no stage reads.

Capture folder: rig.yaml; rgb/<cam>/<frame>.png; ir/<cam>/<frame>.png; background/{rgb,ir}/<cam>.png;
annots/<cam>/<frame>.json (simulated detector, RGB cameras); contact_sheet.png; gt/cameras.json,
gt/meshes/<frame>.ply (posed clothed surface), gt/body/<frame>.json (body parameters), gt/keypoints3d/<frame>.json
(the body model's keypoints), gt/detector_keypoints3d/<frame>.json (the simulated detector's, biased from those),
gt/masks/<cam>/<frame>.png, gt/texture.png, gt/clothed_rest.obj (the clothed rest mesh with its texture),
gt/subject.json. Calibration folder: rig.yaml, floor.yaml, charuco/<cam>/<k>.png, gt/cameras.json, gt/board_poses.json,
gt/floor_pose.json.
"""

from __future__ import annotations

import json
import logging
import os
from dataclasses import field, fields
from pathlib import Path

import cv2
import numpy as np
import torch
import yaml

from smplxlite.body import LBS, BodyModel, load_body_model, matrix_to_axis_angle
from smplxlite.geometry import Camera, camera_rays
from smplxlite.io.atomic import atomic_folder, write_text_atomic
from smplxlite.io.cameras import write_cameras_json
from smplxlite.io.images import write_image
from smplxlite.io.meshes import Mesh, write_mesh
from smplxlite.logs import Progress
from smplxlite.mesh import vertex_normals
from smplxlite.render import IRSensor, Lighting, RayScene, TexturedMesh, render, render_ir
from smplxlite.settings import config_values, schema_defaults, schema_settings
from smplxlite.synthetic.calibration import (
    board_in_view,
    board_poses,
    board_surface,
    board_world_vertices,
    floor_pose,
)
from smplxlite.synthetic.detector import (
    DetectorNoise,
    detect,
    detector_bias,
    detector_keypoints,
    keypoint_carriers,
    keypoint_visibility,
    write_annots,
)
from smplxlite.synthetic.environment import studio
from smplxlite.synthetic.motion import action_motion
from smplxlite.synthetic.presets import Preset, preset
from smplxlite.synthetic.rig import SyntheticRig, build_rig
from smplxlite.synthetic.subjects import LABEL_NAMES, dress, garment_weights, subject, wrinkles
from smplxlite.synthetic.textures import subject_texture

log = logging.getLogger(__name__)
PERSON_IR_ALBEDO = 0.65
_CALIBRATION_ROOM_GREY = 0.35
_SHEET_VIEWS = {"rgb": 4, "ir": 2}  # views per role on the contact sheet
# how far (metres) a ray may stop short of a keypoint and the keypoint still count as seen (keypoint_visibility):
# a surface keypoint by `surface`; a joint inside the body by `surface` plus `joint_depth` times its depth under the
# clothes, since a detector places a hip or a shoulder whose outside it sees (OpenPose reports hips from the front,
# the back and the near side)
_KEYPOINT_TOLERANCE = {"surface": 0.02, "joint_depth": 2.5}


@schema_settings("synthetic", required=("preset",))
class SyntheticSettings:
    """Config section `synthetic`: the preset (its name and overrides), detector noise, IR sensor, RGB noise,
    lighting, seed. The section's `root` is the workflow's (where captures go), not the generator's."""

    preset: Preset
    detector: DetectorNoise = field(default_factory=DetectorNoise)
    ir_sensor: IRSensor = field(default_factory=IRSensor)
    rgb_noise: float
    ambient: float
    seed: int

    @classmethod
    def from_config(cls, section: dict, seed: int = 0) -> "SyntheticSettings":
        """Settings from the validated config section `synthetic` and the top-level seed."""
        section = {**schema_defaults("synthetic"), **section}
        overrides = config_values(section["overrides"])
        known = {f.name for f in fields(Preset)}
        unknown = set(overrides) - known
        if unknown:
            raise ValueError(f"synthetic.overrides: unknown preset fields {', '.join(sorted(unknown))}")
        return cls(
            preset=preset(section["preset"], **overrides),
            detector=DetectorNoise.from_config(section["detector"]),
            ir_sensor=IRSensor.from_config(section["ir_sensor"]),
            rgb_noise=section["rgb_noise"],
            ambient=section["ambient"],
            seed=seed,
        )

    def rig(self) -> SyntheticRig:
        """The rig, the same for every capture and calibration session of these settings."""
        return build_rig(self.preset, np.random.default_rng([self.seed, 1]))


def generate_capture(
    settings: SyntheticSettings,
    body_model_path: str | os.PathLike,
    subject_name: str,
    action: str,
    frames: list[int],
    out_dir: str | os.PathLike,
) -> None:
    """Render the capture of `subject_name` performing `action` at `frames` into out_dir (replaced atomically)."""
    body = load_body_model(body_model_path)
    with atomic_folder(out_dir) as root:
        _Capture(settings, body, subject_name, action, frames, root).run()


def capture_motion(
    settings: SyntheticSettings,
    body: BodyModel,
    subject_name: str,
    action: str,
    clip: int,
    rest_joints: np.ndarray | None = None,
):
    """The motion (smplxlite.synthetic.motion.Motion) that generate_capture poses `subject_name` with for `action`,
    over a clip of `clip` frames; rest_joints (K, 3): the subject's shaped rest joints, computed when not given."""
    if rest_joints is None:
        betas = subject(subject_name).betas(body.num_shape)
        rest = LBS(body, dtype=torch.float64)(betas=torch.as_tensor(betas[None]))
        rest_joints = body.J_regressor @ rest.v_shaped[0].numpy()
    return action_motion(
        action,
        body.joint_names,
        rest_joints,
        body.meta.get("expression_components", []),
        clip,
        np.random.default_rng([settings.seed, 6, *map(ord, subject_name)]),
    )


def clip_length(settings: SyntheticSettings, frames: list[int]) -> int:
    """Frames that an action's motion is spread over in a capture of `frames`: the preset's clip, or longer to reach
    the last frame asked for."""
    return max(settings.preset.frames_per_action, max(frames) + 1)


def generate_calibration(settings: SyntheticSettings, out_dir: str | os.PathLike) -> None:
    """Render a ChArUco calibration session of the rig into out_dir (replaced atomically): the hand-held board's
    poses as views 0 to calibration_views - 1, then one view of the floor board lying at the studio's origin,
    named by the session's floor.yaml."""
    with atomic_folder(out_dir) as root:
        rig = settings.rig()
        rng = np.random.default_rng([settings.seed, 2])
        spec = settings.preset.board
        poses = board_poses(list(rig.cameras.values()), settings.preset.calibration_views, rng)
        views = [(spec, pose) for pose in poses] + [(settings.preset.floor_board, floor_pose())]
        progress = Progress("board poses", len(views), log)
        fine = {name: _finer(camera) for name, camera in rig.cameras.items()}
        rays = {name: camera_rays(camera) for name, camera in fine.items()}
        surfaces = {}
        for k, (board_spec, pose) in enumerate(views):
            key = json.dumps(board_spec, sort_keys=True)
            if key not in surfaces:
                surfaces[key] = board_surface(board_spec)
            _, faces, uvs, texture = surfaces[key]
            board = TexturedMesh.from_arrays(board_world_vertices(board_spec, pose), faces, uvs, faces, texture)
            for name, camera in rig.cameras.items():
                # a plain grey room behind the board: only the board's pixels need shading, and only views that
                # can see the board need rendering
                if board_in_view(board_spec, pose, camera):
                    grey = torch.full(
                        (fine[name].height, fine[name].width, 3), _CALIBRATION_ROOM_GREY, dtype=board.texture.dtype
                    )
                    lighting = rgb_lighting(settings)
                    image = render([board], fine[name], lighting, background=grey, rays=rays[name]).image.numpy()
                    image = cv2.resize(image, (camera.width, camera.height), interpolation=cv2.INTER_AREA).reshape(
                        camera.height, camera.width, -1
                    )
                else:
                    image = np.full((camera.height, camera.width, 3), _CALIBRATION_ROOM_GREY, dtype=np.float32)
                if camera.role == "ir":  # IR calibration views are flood-lit: the board's grey levels, IR noise
                    image = image.mean(axis=2, keepdims=True)
                image = np.clip(image + rng.normal(0, settings.rgb_noise, image.shape), 0, 1)
                write_image(root / "charuco" / name / f"{k:06d}.png", image)
            progress.step()
        _write_rig(root, rig, settings.preset)
        floor = {"view": len(poses), "board": dict(settings.preset.floor_board)}
        write_text_atomic(root / "floor.yaml", yaml.safe_dump(floor, sort_keys=False))
        write_text_atomic(
            root / "gt" / "board_poses.json",
            json.dumps([{"rotation": p.rotation.tolist(), "centre": p.centre.tolist()} for p in poses], indent=1)
            + "\n",
        )
        pose = floor_pose()
        write_text_atomic(
            root / "gt" / "floor_pose.json",
            json.dumps({"rotation": pose.rotation.tolist(), "centre": pose.centre.tolist()}, indent=1) + "\n",
        )


class _Capture:
    """One capture being generated: subject set-up once, then frame by frame."""

    def __init__(
        self,
        settings: SyntheticSettings,
        body: BodyModel,
        subject_name: str,
        action: str,
        frames: list[int],
        root: Path,
    ):
        self.settings, self.body, self.frames, self.root = settings, body, list(frames), root
        self.rig = settings.rig()
        seed = [settings.seed, 3, *map(ord, subject_name), 0, *map(ord, action)]
        self.rng = np.random.default_rng(seed)
        self.person = subject(subject_name)
        self.action = action
        self.lbs = LBS(body, dtype=torch.float64)
        self.betas = self.person.betas(body.num_shape)
        rest = self.lbs(betas=torch.as_tensor(self.betas[None]))
        self.rest_vertices = rest.v_shaped[0].numpy()
        self.rest_joints = body.J_regressor @ self.rest_vertices
        self.rest_normals = vertex_normals(self.rest_vertices, body.f)
        self.garments = dress(body, self.person, self.rest_vertices, self.rest_normals, self.rest_joints)
        slack = settings.preset.garment_slack
        self.garment_weights = (
            torch.as_tensor(garment_weights(body, self.garments, self.rest_vertices, slack)) if slack > 0 else None
        )
        self.lift = -self.rest_vertices[:, 1].min() + 0.005  # stand on the floor
        rest_keypoints = self.lbs.keypoints(rest)[0].numpy()
        texture_rng = np.random.default_rng([settings.seed, 4, *map(ord, subject_name)])
        self.texture = subject_texture(
            body,
            self.person,
            self.garments,
            self.rest_vertices,
            self.rest_joints,
            rest_keypoints,
            settings.preset.texture_size,
            texture_rng,
        )
        self.surfaces = studio(np.random.default_rng([settings.seed, 5]), 512)
        self.surroundings = [
            TexturedMesh.from_arrays(s.vertices, s.faces, s.uvs, s.uv_faces, s.texture) for s in self.surfaces
        ]
        self.rays = {name: camera_rays(camera) for name, camera in self.rig.cameras.items()}
        self.tolerance = _keypoint_tolerance(body, self.rest_vertices + self.garments.offsets)
        self.carriers = keypoint_carriers(np.asarray(body.keypoint_regressor), np.asarray(body.weights))
        self.detector_bias = detector_bias(settings.detector, np.random.default_rng([settings.seed, 9]))
        self.motion = capture_motion(
            settings, body, subject_name, action, clip_length(settings, self.frames), self.rest_joints
        )

    def run(self) -> None:
        self._write_static()
        progress = Progress(f"frames of {self.person.name}/{self.action}", len(self.frames), log)
        sheet = []
        for frame in self.frames:
            views = self._frame(frame)
            if frame == self.frames[0]:
                sheet = views
            progress.step()
        write_image(self.root / "contact_sheet.png", _contact_sheet(sheet))

    def _write_static(self) -> None:
        _write_rig(self.root, self.rig, self.settings.preset)
        write_image(self.root / "gt" / "texture.png", self.texture)
        write_mesh(
            self.root / "gt" / "clothed_rest.obj",
            Mesh(
                self.rest_vertices + self.garments.offsets,
                self.body.f,
                uvs=self.body.vt,
                uv_faces=self.body.ft,
                texture=self.texture,
            ),
        )
        info = {
            "subject": self.person.name,
            "phenotypes": list(self.person.phenotypes),
            "betas": self.betas.tolist(),
            "top": self.person.top,
            "pattern": self.person.pattern,
            "bottom": self.person.bottom,
            "garment_labels": {name: int(np.sum(self.garments.labels == k)) for k, name in enumerate(LABEL_NAMES)},
            "lift": self.lift,
            "garment_slack": self.settings.preset.garment_slack,
            "body_model": self.body.meta.get("source", ""),
        }
        write_text_atomic(self.root / "gt" / "subject.json", json.dumps(info, indent=1) + "\n")
        np.save(self.root / "gt" / "garment_offsets.npy", self.garments.offsets.astype(np.float32))
        rng = np.random.default_rng([self.settings.seed, 7])
        scene, albedo = self._scene(None)
        for name, camera in self.rig.cameras.items():
            if camera.role == "rgb":
                image = render(
                    self.surroundings, camera, self._lighting(), rays=self.rays[name], scene=scene
                ).image.numpy()
                write_image(self.root / "background" / "rgb" / f"{name}.png", self._noisy(image, rng))
            else:
                image = self._ir_view(scene, albedo, name, rng)
                write_image(self.root / "background" / "ir" / f"{name}.png", image)

    def _ir_view(self, scene, albedo, name: str, rng: np.random.Generator) -> np.ndarray:
        """The IR image of camera `name` of the scene, lit by every projector of the rig, with sensor noise."""
        projectors = list(self.rig.projectors.values())
        camera = self.rig.cameras[name]
        return render_ir(scene, albedo, camera, projectors, self.settings.ir_sensor, rng, self.rays[name])

    def _frame(self, frame: int) -> list[tuple[str, np.ndarray, np.ndarray]]:
        motion = self.motion
        translation = motion.translation[frame] + [0.0, self.lift, 0.0]
        output = self.lbs(
            betas=torch.as_tensor(self.betas[None]),
            expression=torch.as_tensor(motion.expression[frame][None]),
            pose=torch.as_tensor(motion.rotations[frame][None]),
            translation=torch.as_tensor(translation[None]),
        )
        folds = wrinkles(
            self.body, self.garments, self.rest_vertices, self.rest_normals, self.rest_joints, motion.rotations[frame]
        )
        clothed = self.lbs.repose(
            output.v_shaped + torch.as_tensor(self.garments.offsets + folds)[None], output, self.garment_weights
        )[0].numpy()
        keypoints = self.lbs.keypoints(output)[0].numpy()
        aimed = detector_keypoints(keypoints, output.transforms[0].numpy(), self.carriers, self.detector_bias)
        person = TexturedMesh.from_arrays(clothed, self.body.f, self.body.vt, self.body.ft, self.texture)
        scene, albedo = self._scene(clothed)
        rng = np.random.default_rng([self.settings.seed, 8, frame, *map(ord, self.person.name + self.action)])
        stem = f"{frame:06d}"
        views = []
        for name, camera in self.rig.cameras.items():
            if camera.role == "rgb":
                view = render([person, *self.surroundings], camera, self._lighting(), rays=self.rays[name], scene=scene)
                image = self._noisy(view.image.numpy(), rng)
                write_image(self.root / "rgb" / name / f"{stem}.png", image)
                mask = view.geometry == 0
                visible = keypoint_visibility(scene, camera, aimed, self.tolerance)
                detections = detect(aimed, visible, camera, self.settings.detector, rng)
                write_annots(self.root / "annots" / name / f"{stem}.json", detections, camera, f"rgb/{name}/{stem}.png")
            else:
                image = self._ir_view(scene, albedo, name, rng)
                write_image(self.root / "ir" / name / f"{stem}.png", image)
                origins, directions = self.rays[name]
                mask = (scene.cast(origins, directions).geometry == 0).reshape(camera.height, camera.width)
            write_image(self.root / "gt" / "masks" / name / f"{stem}.png", mask.astype(np.float32))
            if sum(role == camera.role for role, _, _ in views) < _SHEET_VIEWS[camera.role]:
                views.append((camera.role, image, mask))
        write_mesh(self.root / "gt" / "meshes" / f"{stem}.ply", Mesh(clothed, self.body.f))
        for folder, points in (("keypoints3d", keypoints), ("detector_keypoints3d", aimed)):
            write_text_atomic(
                self.root / "gt" / folder / f"{stem}.json",
                json.dumps([{"id": 0, "keypoints3d": np.c_[points, np.ones(len(points))].round(6).tolist()}]) + "\n",
            )
        write_text_atomic(
            self.root / "gt" / "body" / f"{stem}.json",
            json.dumps(self._body_parameters(frame, output, translation)) + "\n",
        )
        return views

    def _body_parameters(self, frame: int, output, translation: np.ndarray) -> list[dict]:
        """EasyMocap's smpl layout (Rh, Th about the body frame's origin, poses without the root) plus this model's
        own parameters (pose with the root rotating about the root joint, translation added after posing)."""
        pose = matrix_to_axis_angle(torch.as_tensor(self.motion.rotations[frame])).numpy()
        root_joint = self.body.J_regressor[0] @ output.v_shaped[0].numpy()
        rotation = self.motion.rotations[frame][0]
        th = translation + root_joint - rotation @ root_joint
        poses = pose.copy()
        poses[0] = 0.0
        return [
            {
                "id": 0,
                "Rh": [pose[0].round(8).tolist()],
                "Th": [th.round(8).tolist()],
                "poses": [poses.reshape(-1).round(8).tolist()],
                "shapes": [self.betas.round(8).tolist()],
                "expression": [self.motion.expression[frame].round(6).tolist()],
                "pose": pose.round(8).tolist(),
                "translation": np.asarray(translation).round(8).tolist(),
            }
        ]

    def _scene(self, person_vertices: np.ndarray | None) -> tuple[RayScene, np.ndarray]:
        """Embree scene of the person (geometry 0, when given) and the studio, with their IR albedos."""
        scene = RayScene()
        albedo = []
        if person_vertices is not None:
            scene.add(person_vertices, self.body.f)
            albedo.append(PERSON_IR_ALBEDO)
        for surface in self.surfaces:
            scene.add(surface.vertices, surface.faces)
            albedo.append(surface.ir_albedo)
        return scene, np.array(albedo)

    def _lighting(self) -> Lighting:
        return rgb_lighting(self.settings)

    def _noisy(self, image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return np.clip(image + rng.normal(0, self.settings.rgb_noise, image.shape), 0, 1)


def _finer(camera: Camera, factor: int = 2) -> Camera:
    """The camera at `factor` times the resolution (the lens model is unchanged: distortion acts on normalised
    coordinates). Rendering through it and averaging down integrates light over each pixel as a sensor does, which
    keeps board corners free of aliasing."""
    K = camera.K.copy()
    K[:2, :2] *= factor
    K[:2, 2] = (K[:2, 2] + 0.5) * factor - 0.5
    return Camera(
        K=K,
        R=camera.R,
        t=camera.t,
        dist=camera.dist,
        width=camera.width * factor,
        height=camera.height * factor,
        role=camera.role,
    )


def _keypoint_tolerance(body: BodyModel, rest_vertices: np.ndarray) -> np.ndarray:
    """(118,) visibility tolerance in metres: keypoints regressed from joints sit inside the body, as deep as their
    distance to the nearest vertex of the subject's clothed rest mesh (N, 3); surface ones on the skin."""
    from scipy.spatial import cKDTree

    from_joints = np.abs(body.keypoint_regressor[:, body.num_vertices :]).sum(1) > 0
    joints = body.J_regressor @ rest_vertices
    keypoints = body.keypoint_regressor @ np.concatenate([rest_vertices, joints])
    depth, _ = cKDTree(rest_vertices).query(keypoints)
    return _KEYPOINT_TOLERANCE["surface"] + np.where(from_joints, _KEYPOINT_TOLERANCE["joint_depth"] * depth, 0.0)


def _light_direction() -> np.ndarray:
    return np.array([0.3, 1.0, 0.6])


def rgb_lighting(settings: SyntheticSettings) -> Lighting:
    """The light of the RGB views: what the oracle of the dataset evaluation renders the truth under."""
    return Lighting(_light_direction(), settings.ambient)


def _write_rig(root: Path, rig: SyntheticRig, preset_: Preset) -> None:
    write_text_atomic(root / "rig.yaml", yaml.safe_dump(rig.rig_yaml(preset_), sort_keys=False))
    write_cameras_json(root / "gt" / "cameras.json", rig.cameras)


def _contact_sheet(views: list[tuple[str, np.ndarray, np.ndarray]], height: int = 240) -> np.ndarray:
    """A row of images (RGB and IR views) above a row of their masks, each scaled to `height` pixels."""
    import cv2

    tiles_top, tiles_bottom = [], []
    for _, image, mask in views:
        colour = (
            image
            if image.ndim == 3 and image.shape[2] == 3
            else np.repeat(image.reshape(*image.shape[:2], 1), 3, axis=2)
        )
        width = int(round(colour.shape[1] * height / colour.shape[0]))
        tiles_top.append(cv2.resize(colour.astype(np.float32), (width, height), interpolation=cv2.INTER_AREA))
        tiles_bottom.append(np.repeat(cv2.resize(mask.astype(np.float32), (width, height))[..., None], 3, axis=2))
    return np.concatenate([np.concatenate(tiles_top, axis=1), np.concatenate(tiles_bottom, axis=1)], axis=0)
