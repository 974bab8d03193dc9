"""Camera rigs of the synthetic capture: rings of RGB and telephoto cameras and of IR stereo pairs with projectors,
all looking at the capture volume, with small random lens distortion; and their rig.yaml (docs/architecture.md)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smplxlite.geometry import Camera, intrinsics, look_at
from smplxlite.render import Projector, dot_pattern
from smplxlite.synthetic.presets import Preset, Ring


@dataclass
class SyntheticRig:
    """cameras: by name (RGB first, then IR); stereo_pairs: (left, right) IR names; projectors: by name."""

    cameras: dict[str, Camera]
    stereo_pairs: list[tuple[str, str]]
    projectors: dict[str, Projector]
    lens: dict[str, str]

    def rig_yaml(self, preset: Preset) -> dict:
        """The rig.yaml contents of a capture or calibration session made with this rig."""
        return {
            "name": f"synthetic-{preset.name}",
            "frame_rate": preset.frame_rate,
            "cameras": [
                {
                    "name": name,
                    "role": camera.role,
                    "width": camera.width,
                    "height": camera.height,
                    "lens": self.lens[name],
                }
                for name, camera in self.cameras.items()
            ],
            "stereo_pairs": [list(pair) for pair in self.stereo_pairs],
            "projectors": [
                {"name": name, "position": projector.camera.centre.round(6).tolist()}
                for name, projector in self.projectors.items()
            ],
            "board": dict(preset.board),
        }


def build_rig(preset: Preset, rng: np.random.Generator) -> SyntheticRig:
    """Cameras of the preset's rings; distortion and small pose jitter drawn from `rng` (the same seed gives the same
    rig for every capture and calibration session)."""
    target = np.array([0.0, preset.target_height, 0.0])
    cameras, lens = {}, {}
    for prefix, rings, fov, kind in (
        ("rgb", preset.rgb_rings, preset.rgb_fov, "standard"),
        ("tele", preset.telephoto_rings, preset.telephoto_fov, "telephoto"),
    ):
        width, height = preset.rgb_size
        for k, position in enumerate(_ring_positions(rings)):
            aim = target + (
                np.array([0.0, 0.55, 0.0]) if kind == "telephoto" else 0.0
            )  # telephotos frame the upper body
            cameras[f"{prefix}{k:02d}"] = look_at(
                position + rng.normal(0, 0.01, 3),
                aim + rng.normal(0, 0.03, 3),
                intrinsics(width, height, fov),
                width,
                height,
                dist=_distortion(rng, preset.distortion),
                role="rgb",
            )
            lens[f"{prefix}{k:02d}"] = kind
    stereo_pairs, projectors = [], {}
    width, height = preset.ir_size
    for k, centre in enumerate(_ring_positions(preset.ir_rings)):
        pair = look_at(centre, target, intrinsics(width, height, preset.ir_fov), width, height, role="ir")
        right_axis = pair.R[0]
        names = (f"ir{k:02d}a", f"ir{k:02d}b")
        for name, side in zip(names, (-0.5, 0.5)):
            position = centre + side * preset.baseline * right_axis
            cameras[name] = Camera(
                K=pair.K,
                R=pair.R,
                t=-pair.R @ position,
                dist=_distortion(rng, preset.distortion / 2),
                width=width,
                height=height,
                role="ir",
            )
            lens[name] = "ir"
        stereo_pairs.append(names)
        pattern_width, pattern_height = preset.projector_size
        projector_camera = look_at(
            centre - 0.06 * pair.R[1],
            target,
            intrinsics(pattern_width, pattern_height, preset.projector_fov),
            pattern_width,
            pattern_height,
        )
        projectors[f"projector{k:02d}"] = Projector(projector_camera, dot_pattern(rng, pattern_width, pattern_height))
    return SyntheticRig(cameras, stereo_pairs, projectors, lens)


def _ring_positions(rings: tuple[Ring, ...]) -> list[np.ndarray]:
    positions = []
    for ring in rings:
        for j in range(ring.count):
            step = ring.span / ring.count if ring.span >= 360.0 else ring.span / max(ring.count - 1, 1)
            angle = np.radians(ring.start + step * j)
            positions.append(np.array([ring.radius * np.sin(angle), ring.height, ring.radius * np.cos(angle)]))
    return positions


def _distortion(rng: np.random.Generator, strength: float) -> np.ndarray:
    """OpenCV (k1, k2, p1, p2, k3) of a modest lens: barrel k1 within -strength..0."""
    return np.array(
        [-rng.uniform(0, strength), rng.uniform(-0.2, 0.2) * strength, rng.normal(0, 2e-4), rng.normal(0, 2e-4), 0.0]
    )
