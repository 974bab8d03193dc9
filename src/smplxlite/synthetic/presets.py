"""Presets of the synthetic capture (docs/architecture.md): rig, clip length and image sizes for CI, the demo and
paper scale.

`tiny` keeps CI fast, `demo` is what `make demo` renders in a few minutes on 2 cores, and `paper` has the paper's
rig (24 standard and 8 telephoto RGB cameras, 24 IR stereo pairs with a projector each; 5 subjects x 15 actions x 200
frames) for dry-run scale tests. All lengths in metres, angles in degrees; the world is y up with the floor at y = 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace


@dataclass(frozen=True)
class Ring:
    """`count` cameras on a circle of `radius` around the capture centre at `height`, from `start` degrees (0 in
    front of the subject, +z): evenly around the whole circle when `span` is 360, else from start to start + span
    inclusive. All look at the target."""

    count: int
    height: float
    radius: float
    start: float = 0.0
    span: float = 360.0


@dataclass(frozen=True)
class Preset:
    """A synthetic rig and clip. rgb_rings / telephoto_rings / ir_rings: where cameras stand (an IR ring places stereo
    pairs, each with a projector); sizes (width, height) in pixels and horizontal fields of view; baseline: IR pair
    spacing; frames_per_action: clip length that motions are spread over; calibration_views: ChArUco board poses;
    texture_size: texels per side of each subject's texture; garment_slack: metres over which shirts, trousers and
    skirts are loose (their skinning weights averaged along the garment, `smplxlite.synthetic.subjects.garment_weights`;
    0: skinned as the body, every preset's default); board: ChArUco spec (squares, lengths, dictionary; the markers
    leave a margin of a fifth of the square on each side, so that the corner refinement of small views does not reach
    their edges); floor_board: the ChArUco spec of the board that lies on the floor at the studio's origin in one more
    view of the calibration session: a floor mat of 2.25 x 1.5 m, larger than the hand-held board, since the cameras see
    the floor at a grazing angle from 2.5 to 4 metres (the tiny rig found at most one corner of the hand-held board
    lying there, and 7 to 13 per camera of this one)."""

    name: str
    rgb_rings: tuple[Ring, ...]
    telephoto_rings: tuple[Ring, ...]
    ir_rings: tuple[Ring, ...]
    rgb_size: tuple[int, int]
    rgb_fov: float
    telephoto_fov: float
    ir_size: tuple[int, int]
    ir_fov: float
    baseline: float = 0.25
    projector_size: tuple[int, int] = (640, 480)
    projector_fov: float = 70.0
    target_height: float = 0.9
    distortion: float = 0.06
    frames_per_action: int = 4
    frame_rate: float = 30.0
    calibration_views: int = 12
    texture_size: int = 512
    subjects: int = 1
    garment_slack: float = 0.0
    board: dict = field(
        default_factory=lambda: {
            "squares_x": 5,
            "squares_y": 4,
            "square_length": 0.14,
            "marker_length": 0.09,
            "dictionary": "DICT_4X4_50",
        }
    )
    floor_board: dict = field(
        default_factory=lambda: {
            "squares_x": 9,
            "squares_y": 6,
            "square_length": 0.25,
            "marker_length": 0.2,
            "dictionary": "DICT_4X4_50",
        }
    )


PRESETS: dict[str, Preset] = {
    "tiny": Preset(
        name="tiny",
        rgb_rings=(Ring(4, 1.2, 2.9, -60.0, 120.0),),
        telephoto_rings=(),
        ir_rings=(Ring(2, 1.3, 2.4, -40.0, 80.0),),
        rgb_size=(400, 300),
        rgb_fov=56.0,
        telephoto_fov=30.0,
        ir_size=(400, 300),
        ir_fov=56.0,
        target_height=1.0,
        frames_per_action=3,
        calibration_views=48,
        texture_size=256,
    ),
    "demo": Preset(
        name="demo",
        rgb_rings=(Ring(6, 1.1, 2.8), Ring(2, 2.0, 2.6, 90.0)),
        telephoto_rings=(Ring(2, 1.6, 3.0, 30.0),),
        ir_rings=(Ring(4, 1.3, 2.5, 45.0),),
        rgb_size=(400, 300),
        rgb_fov=56.0,
        telephoto_fov=24.0,
        ir_size=(800, 600),
        ir_fov=56.0,
        baseline=0.3,
        projector_size=(800, 600),
        frames_per_action=4,
        calibration_views=96,
        texture_size=512,
        board={
            "squares_x": 7,
            "squares_y": 5,
            "square_length": 0.12,
            "marker_length": 0.075,
            "dictionary": "DICT_4X4_50",
        },
    ),
    "paper": Preset(
        name="paper",
        rgb_rings=(Ring(8, 0.6, 3.0), Ring(8, 1.3, 3.0, 22.5), Ring(8, 2.1, 2.8)),
        telephoto_rings=(Ring(8, 1.6, 3.2, 11.25),),
        ir_rings=(Ring(12, 1.0, 2.6, 15.0), Ring(12, 1.8, 2.6)),
        rgb_size=(2048, 1536),
        rgb_fov=50.0,
        telephoto_fov=20.0,
        ir_size=(1280, 1024),
        ir_fov=55.0,
        frames_per_action=200,
        calibration_views=256,
        texture_size=2048,
        subjects=5,
        board={
            "squares_x": 7,
            "squares_y": 5,
            "square_length": 0.12,
            "marker_length": 0.075,
            "dictionary": "DICT_5X5_100",
        },
    ),
}


def preset(name: str, **changes) -> Preset:
    """The named preset with fields replaced by `changes` (config overrides)."""
    if name not in PRESETS:
        raise ValueError(f"unknown synthetic preset '{name}'; known: {', '.join(PRESETS)}")
    return replace(PRESETS[name], **changes)
