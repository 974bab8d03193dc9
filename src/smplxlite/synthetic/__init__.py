"""The synthetic capture with ground truth (docs/architecture.md): rigs from presets, subjects in garments, the
paper's 15 actions, ChArUco calibration sessions, RGB and IR views, simulated 2D detections."""

from smplxlite.synthetic.generate import SyntheticSettings, capture_motion, generate_calibration, generate_capture
from smplxlite.synthetic.motion import ACTIONS
from smplxlite.synthetic.presets import PRESETS, Preset, preset

__all__ = [
    "ACTIONS",
    "PRESETS",
    "Preset",
    "SyntheticSettings",
    "capture_motion",
    "generate_calibration",
    "generate_capture",
    "preset",
]
