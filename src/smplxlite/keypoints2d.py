"""2D keypoints of every RGB view (stage 6, docs/architecture.md), in the order of smplxlite.body.keypoints (118
keypoints).

Three backends, chosen by the config section `keypoints2d` (Keypoints2dSettings):

- `annots` (default): precomputed files of the capture. Per camera, `<capture>/annots/<cam>/<frame:06d>.json`
  (EasyMocap) is read when the folder `annots/<cam>` exists, else `<capture>/openpose/<cam>/<frame:06d>_keypoints.json`
  (OpenPose) when `openpose/<cam>` exists; `annots.source` can force one of the two layouts.
- `openpose`: OpenPose's body25 network, and its hand and face networks when given, run by cv2.dnn
  (OpenPoseDetector).
- `onnx`: a whole-body top-down model with SimCC outputs in COCO-WholeBody's 133 keypoints (RTMW, DWPose), run by
  onnxruntime (OnnxWholeBodyDetector).

The model backends implement KeypointDetector: `detect(image)` maps an (H, W, 3) float32 RGB image in [0, 1] to
(118, 3) keypoints, (x, y) pixels and confidence (0 = missing, with x = y = 0). One person per view.

Pixel convention of the crops (as mmpose's top-down affine): a crop of centre (cx, cy) and `scale` image pixels per
input pixel maps image pixel x to input pixel u = (x - cx) / scale + w / 2 (and likewise y), w x h the network's input
size; outside the image the crop is black.

COCO-WholeBody's 133 keypoints (mmpose's coco_wholebody dataset, used by RTMW and DWPose) and where ours come from:

- 0-16, body (nose, left/right eye, left/right ear, left/right shoulder, elbow, wrist, hip, knee, ankle; left
  first in each pair): body25 0, 2-7, 9-18;
- (5 + 6) / 2, mid-shoulder: body25 1 (neck); (11 + 12) / 2, mid-hip: body25 8 (mid_hip);
- 17-22, feet (left big toe, left small toe, left heel, right big toe, right small toe, right heel): body25 19-24,
  in the same order;
- 23-90, face, 68 points of the 300-W layout (0-16 contour, 17-21 right eyebrow, 22-26 left eyebrow, 27-30 nose
  bridge, 31-35 nose bottom, 36-41 right eye, 42-47 left eye, 48-59 outer lip, 60-67 inner lip): face 0-50 from
  40-90 (the contour, 23-39, is dropped);
- 91-111, left hand (wrist, then thumb, index, middle, ring, pinky from the palm outwards, 4 each: OpenPose's hand
  order): left hand 0-20; 112-132, right hand in the same order: right hand 0-20.

A midpoint's confidence is the lower of its two ends' (missing when either is).
"""

from __future__ import annotations

import logging
import os
from dataclasses import field
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np

from smplxlite.body.keypoints import BODY, FACE, LEFT_HAND, NUM_KEYPOINTS, RIGHT_HAND
from smplxlite.io.atomic import atomic_folder
from smplxlite.io.capture import read_capture
from smplxlite.io.images import read_image
from smplxlite.io.keypoints import FACE70_KEPT, KeypointsError, NoPersonError, read_annots, read_openpose, write_annots
from smplxlite.logs import Progress
from smplxlite.settings import schema_settings

log = logging.getLogger(__name__)

BACKENDS = ("annots", "openpose", "onnx")
ANNOTS_SOURCES = ("auto", "easymocap", "openpose")
COCO_WHOLEBODY_KEYPOINTS = 133
# body25 index -> COCO-WholeBody index, for the body25 keypoints that COCO-WholeBody has as such
_BODY25_FROM_WHOLEBODY = {
    0: 0,
    2: 6,
    3: 8,
    4: 10,
    5: 5,
    6: 7,
    7: 9,
    9: 12,
    10: 14,
    11: 16,
    12: 11,
    13: 13,
    14: 15,
    15: 2,
    16: 1,
    17: 4,
    18: 3,
    19: 17,
    20: 18,
    21: 19,
    22: 20,
    23: 21,
    24: 22,
}
_BODY25_MIDPOINTS = {1: (5, 6), 8: (11, 12)}  # neck: shoulders, mid_hip: hips
_WHOLEBODY_FACE = slice(23 + FACE70_KEPT.start, 23 + 68)
_WHOLEBODY_LEFT_HAND = slice(91, 112)
_WHOLEBODY_RIGHT_HAND = slice(112, 133)
# body25 indices used for the hand and face boxes
_NOSE, _NECK, _RIGHT_EYE, _LEFT_EYE, _RIGHT_EAR, _LEFT_EAR = 0, 1, 15, 16, 17, 18
_ARMS = {"left": (7, 6, 5), "right": (4, 3, 2)}  # wrist, elbow, shoulder


class KeypointDetector(Protocol):
    """A single-person 2D keypoint detector."""

    def detect(self, image: np.ndarray) -> np.ndarray:
        """(118, 3) keypoints, (x, y) pixels and confidence (0 = missing, x = y = 0), of the person in `image`
        (H, W, 3) float32 RGB in [0, 1]."""
        ...


@schema_settings("keypoints2d/annots")
class AnnotsSettings:
    """Backend `annots`. source: 'auto' (per camera: annots/<cam> if that folder exists, else openpose/<cam>),
    'easymocap' or 'openpose' (that layout only); person: EasyMocap personID or OpenPose people index to read, or
    None for the person with the highest mean body25 confidence."""

    source: str
    person: int | None


@schema_settings("keypoints2d/openpose")
class OpenPoseSettings:
    """Backend `openpose` (cv2.dnn). body_model, hand_model, face_model: network files (ONNX, or any format
    cv2.dnn.readNet reads, e.g. OpenPose's .prototxt where the OpenCV build has a Caffe importer); *_weights: the
    weights file where the format keeps them apart (.caffemodel), else None. Hands and face are left missing when
    their model is None. *_input_size: (width, height) network input in pixels; channels: 'bgr' (OpenPose's Caffe
    networks) or 'rgb'; input_mean, input_std: the network input is (value - mean) / std of pixel values in [0, 1]
    (OpenPose: value - 0.5); *_threshold: heatmap peak value below which a keypoint is missing; box_threshold: body
    keypoint confidence needed to place a hand or face box; hand_box_offset: box centre beyond the wrist, as a
    fraction of the forearm; hand_box_scale: box side as a multiple of max(forearm, 0.9 upper arm); face_box_scale:
    multiplier of the face box side (mean of 2 |neck - nose|, 3 |eye - eye|, 2 |ear - ear|, over those found);
    mirror_left_hand: flip the left hand's crop (OpenPose's hand network is trained on right hands)."""

    body_model: str | None
    body_weights: str | None
    hand_model: str | None
    hand_weights: str | None
    face_model: str | None
    face_weights: str | None
    body_input_size: tuple[int, int]
    hand_input_size: tuple[int, int]
    face_input_size: tuple[int, int]
    channels: str
    input_mean: float
    input_std: float
    body_threshold: float
    hand_threshold: float
    face_threshold: float
    box_threshold: float
    hand_box_offset: float
    hand_box_scale: float
    face_box_scale: float
    mirror_left_hand: bool


@schema_settings("keypoints2d/onnx")
class OnnxWholeBodySettings:
    """Backend `onnx` (onnxruntime). model: ONNX file with input (1, 3, h, w) and outputs simcc_x (1, 133, w * r),
    simcc_y (1, 133, h * r) in that order; input_size: (width, height) in pixels, None to take it from the model's
    input shape; simcc_split_ratio: r, SimCC bins per input pixel; mean, std: per channel (RGB), the input is
    (value - mean) / std of pixel values in [0, 1] (ImageNet's by default); channels: 'rgb' or 'bgr' order of the
    input; threshold: SimCC score below which a keypoint is missing; box: (x0, y0, x1, y1) pixels of the person crop,
    None for the whole image; box_padding: factor on the box's size (mmpose's 1.25 for detector boxes; the whole image
    is used unpadded)."""

    model: str | None
    input_size: tuple[int, int] | None
    simcc_split_ratio: float
    mean: tuple[float, float, float]
    std: tuple[float, float, float]
    channels: str
    threshold: float
    box: tuple[float, float, float, float] | None
    box_padding: float


@schema_settings("keypoints2d")
class Keypoints2dSettings:
    """Config section `keypoints2d`: backend ('annots', 'openpose' or 'onnx') and each backend's settings."""

    backend: str
    annots: AnnotsSettings = field(default_factory=AnnotsSettings)
    openpose: OpenPoseSettings = field(default_factory=OpenPoseSettings)
    onnx: OnnxWholeBodySettings = field(default_factory=OnnxWholeBodySettings)

    def __post_init__(self):
        if self.backend not in BACKENDS:
            raise ValueError(f"keypoints2d.backend is '{self.backend}', expected one of {', '.join(BACKENDS)}")
        if self.annots.source not in ANNOTS_SOURCES:
            raise ValueError(
                f"keypoints2d.annots.source is '{self.annots.source}', expected one of {', '.join(ANNOTS_SOURCES)}"
            )
        for name, channels in (("openpose", self.openpose.channels), ("onnx", self.onnx.channels)):
            if channels not in ("rgb", "bgr"):
                raise ValueError(f"keypoints2d.{name}.channels is '{channels}', expected rgb or bgr")


def detector_from_settings(settings: Keypoints2dSettings) -> KeypointDetector:
    """The image detector of a model backend ('openpose' or 'onnx'). Raises ValueError for backend 'annots',
    which reads files instead of images (PrecomputedKeypoints), and for a model path that is not set or not found."""
    if settings.backend == "openpose":
        return OpenPoseDetector(settings.openpose)
    if settings.backend == "onnx":
        return OnnxWholeBodyDetector(settings.onnx)
    raise ValueError(
        "keypoints2d.backend 'annots' reads precomputed files and has no image detector (see PrecomputedKeypoints)"
    )


class PrecomputedKeypoints:
    """Precomputed 2D keypoints of a capture (backend `annots`), EasyMocap or OpenPose layout per camera (see the
    module docstring for the choice rule)."""

    def __init__(self, capture_root: str | os.PathLike, settings: AnnotsSettings = AnnotsSettings()):
        self.root = Path(capture_root)
        self.settings = settings

    def layout(self, camera: str) -> str:
        """'easymocap' or 'openpose': the layout read for `camera`; raises KeypointsError when neither folder exists."""
        easymocap, openpose = self.root / "annots" / camera, self.root / "openpose" / camera
        source = self.settings.source
        if source in ("auto", "easymocap") and easymocap.is_dir():
            return "easymocap"
        if source in ("auto", "openpose") and openpose.is_dir():
            return "openpose"
        wanted = {"auto": f"{easymocap} or {openpose}", "easymocap": str(easymocap), "openpose": str(openpose)}[source]
        raise KeypointsError(f"camera '{camera}': no precomputed keypoints: folder {wanted} not found")

    def path(self, camera: str, frame: int) -> Path:
        """The keypoint file of `camera` at `frame`."""
        if self.layout(camera) == "easymocap":
            return self.root / "annots" / camera / f"{frame:06d}.json"
        return self.root / "openpose" / camera / f"{frame:06d}_keypoints.json"

    def check(self, cameras: list[str], frames: list[int]) -> None:
        """Raise KeypointsError listing every camera without a keypoint folder and every missing file."""
        problems = []
        for camera in cameras:
            try:
                missing = [path for path in (self.path(camera, frame) for frame in frames) if not path.is_file()]
            except KeypointsError as error:
                problems.append(str(error))
                continue
            if missing:
                listed = ", ".join(str(path) for path in missing[:5]) + (
                    f" and {len(missing) - 5} more" if len(missing) > 5 else ""
                )
                problems.append(f"camera '{camera}': {len(missing)} of {len(frames)} keypoint files missing: {listed}")
        if problems:
            raise KeypointsError(f"{self.root}: precomputed keypoints incomplete:\n  " + "\n  ".join(problems))

    def read(self, camera: str, frame: int) -> np.ndarray:
        """(118, 3) keypoints of `camera` at `frame` (see smplxlite.io.keypoints for the reading rules)."""
        path = self.path(camera, frame)
        reader = read_annots if self.layout(camera) == "easymocap" else read_openpose
        return reader(path, self.settings.person)


class OpenPoseDetector:
    """OpenPose through cv2.dnn, single person: the body network on the whole image (letterboxed to
    body_input_size), then the hand and face networks on square crops placed from the body's wrists, elbows and
    shoulders, and from its nose, neck, eyes and ears (OpenPose's rules, see OpenPoseSettings). Each part's keypoint
    is its heatmap's peak, refined to a fraction of a cell by a parabola through the log values of the peak and its
    neighbours (exact for Gaussian peaks), with the (refined) peak value as confidence. Heatmap cell i covers input
    pixels
    i * stride .. (i + 1) * stride, stride = input size / heatmap size."""

    def __init__(self, settings: OpenPoseSettings):
        if not settings.body_model:
            raise ValueError("keypoints2d.backend is 'openpose' but keypoints2d.openpose.body_model is not set")
        self.settings = settings
        self.body = _dnn_network(settings.body_model, settings.body_weights)
        self.hand = _dnn_network(settings.hand_model, settings.hand_weights) if settings.hand_model else None
        self.face = _dnn_network(settings.face_model, settings.face_weights) if settings.face_model else None

    def detect(self, image: np.ndarray) -> np.ndarray:
        """(118, 3) keypoints (pixels, confidence) of `image` (H, W, 3) float32 RGB in [0, 1]."""
        s = self.settings
        height, width = image.shape[:2]
        keypoints = np.zeros((NUM_KEYPOINTS, 3))
        keypoints[BODY] = self._parts(
            self.body,
            s.body_model,
            image,
            (width / 2, height / 2),
            (width, height),
            s.body_input_size,
            25,
            s.body_threshold,
        )
        if self.hand is not None:
            for side, part in (("left", LEFT_HAND), ("right", RIGHT_HAND)):
                box = hand_box(keypoints[BODY], side, s)
                if box is not None:
                    keypoints[part] = self._parts(
                        self.hand,
                        s.hand_model,
                        image,
                        box[:2],
                        (box[2], box[2]),
                        s.hand_input_size,
                        21,
                        s.hand_threshold,
                        mirror=side == "left" and s.mirror_left_hand,
                    )
        if self.face is not None:
            box = face_box(keypoints[BODY], s)
            if box is not None:
                face70 = self._parts(
                    self.face, s.face_model, image, box[:2], (box[2], box[2]), s.face_input_size, 70, s.face_threshold
                )
                keypoints[FACE] = face70[FACE70_KEPT]
        return keypoints

    def _parts(
        self,
        network,
        name: str,
        image: np.ndarray,
        centre,
        size,
        input_size,
        count: int,
        threshold: float,
        mirror: bool = False,
    ) -> np.ndarray:
        s = self.settings
        crop, scale = crop_view(image, centre, size, input_size, mirror)
        network.setInput(_blob(crop, s.channels, s.input_mean, s.input_std))
        heatmaps = np.asarray(network.forward())
        if heatmaps.ndim != 4 or heatmaps.shape[1] < count:
            raise ValueError(
                f"{name}: the network gives an output of shape {heatmaps.shape}, "
                f"expected (1, >= {count}, h, w) heatmaps"
            )
        peaks = heatmap_peaks(heatmaps[0, :count])
        stride = np.array(input_size, dtype=float) / np.array(heatmaps.shape[:1:-1], dtype=float)
        pixels = (peaks[:, :2] + 0.5) * stride - 0.5
        points = np.c_[from_crop(pixels, centre, scale, input_size, mirror), peaks[:, 2]]
        return _threshold(points, threshold)


class OnnxWholeBodyDetector:
    """A whole-body top-down model in COCO-WholeBody's 133 keypoints with SimCC outputs (RTMW, DWPose) run by
    onnxruntime: the person crop (settings.box padded by box_padding, or the whole image) is resampled to the input
    size at the input's aspect ratio, normalised, and each keypoint is at the argmax bins of its x and y logits
    divided by simcc_split_ratio, with the lower of the two maxima as its score; then mapped to our 118
    (coco_wholebody_to_ours)."""

    def __init__(self, settings: OnnxWholeBodySettings):
        if not settings.model:
            raise ValueError("keypoints2d.backend is 'onnx' but keypoints2d.onnx.model is not set")
        if not Path(settings.model).is_file():
            raise ValueError(f"{settings.model}: keypoints2d.onnx.model not found")
        from smplxlite.onnx_models import onnx_session

        self.settings = settings
        self.session = onnx_session(str(settings.model), 1)
        entry = self.session.get_inputs()[0]
        self.input_name = entry.name
        if settings.input_size is not None:
            self.input_size = tuple(int(v) for v in settings.input_size)
        elif len(entry.shape) == 4 and all(isinstance(v, int) for v in entry.shape[2:]):
            self.input_size = (entry.shape[3], entry.shape[2])
        else:
            raise ValueError(
                f"{settings.model}: the input shape {entry.shape} does not fix the size; "
                "set keypoints2d.onnx.input_size"
            )

    def detect(self, image: np.ndarray) -> np.ndarray:
        """(118, 3) keypoints (pixels, confidence) of `image` (H, W, 3) float32 RGB in [0, 1]."""
        return coco_wholebody_to_ours(self.detect_wholebody(image))

    def detect_wholebody(self, image: np.ndarray) -> np.ndarray:
        """(133, 3) COCO-WholeBody keypoints (pixels, score; missing below the threshold) of `image`."""
        s = self.settings
        height, width = image.shape[:2]
        if s.box is None:
            centre, size = (width / 2, height / 2), (width, height)
        else:
            x0, y0, x1, y1 = s.box
            centre, size = ((x0 + x1) / 2, (y0 + y1) / 2), ((x1 - x0) * s.box_padding, (y1 - y0) * s.box_padding)
        crop, scale = crop_view(image, centre, size, self.input_size)
        outputs = self.session.run(None, {self.input_name: _blob(crop, s.channels, np.array(s.mean), np.array(s.std))})
        if len(outputs) < 2:
            raise ValueError(f"{s.model}: expected two outputs (simcc_x, simcc_y), the model has {len(outputs)}")
        simcc_x, simcc_y = (np.asarray(output) for output in outputs[:2])
        for axis, output in (("simcc_x", simcc_x), ("simcc_y", simcc_y)):
            if output.ndim != 3 or output.shape[1] != COCO_WHOLEBODY_KEYPOINTS:
                raise ValueError(f"{s.model}: output {axis} has shape {output.shape}, expected (1, 133, bins)")
        peaks = simcc_peaks(simcc_x[0], simcc_y[0], s.simcc_split_ratio)
        points = np.c_[from_crop(peaks[:, :2], centre, scale, self.input_size), peaks[:, 2]]
        return _threshold(points, s.threshold)


def coco_wholebody_to_ours(wholebody: np.ndarray) -> np.ndarray:
    """(118, 3) keypoints in our order from (133, 3) COCO-WholeBody keypoints (pixels, confidence), by the table in
    the module docstring."""
    wholebody = np.asarray(wholebody, dtype=float)
    if wholebody.shape != (COCO_WHOLEBODY_KEYPOINTS, 3):
        raise ValueError(f"expected COCO-WholeBody keypoints of shape (133, 3), got {wholebody.shape}")
    ours = np.zeros((NUM_KEYPOINTS, 3))
    for body25, index in _BODY25_FROM_WHOLEBODY.items():
        ours[body25] = wholebody[index]
    for body25, (a, b) in _BODY25_MIDPOINTS.items():
        confidence = min(wholebody[a, 2], wholebody[b, 2])
        if confidence > 0:
            ours[body25] = [*((wholebody[a, :2] + wholebody[b, :2]) / 2), confidence]
    ours[LEFT_HAND] = wholebody[_WHOLEBODY_LEFT_HAND]
    ours[RIGHT_HAND] = wholebody[_WHOLEBODY_RIGHT_HAND]
    ours[FACE] = wholebody[_WHOLEBODY_FACE]
    ours[~(ours[:, 2] > 0)] = 0.0
    return ours


def heatmap_peaks(heatmaps: np.ndarray) -> np.ndarray:
    """(K, 3): per heatmap of (K, h, w), the peak's (column, row) in cells and its value. The maximum cell is refined
    by a parabola through the log values of it and its two neighbours along each axis (raw values where one is not
    positive; no refinement at the border), and the value is that of the fitted peak (exact for a Gaussian)."""
    count, height, width = heatmaps.shape
    flat = heatmaps.reshape(count, -1)
    index = flat.argmax(axis=1)
    rows, cols = np.divmod(index, width)
    k = np.arange(count)
    value = flat[k, index]
    dx, gain_x = _parabola_peak(
        heatmaps[k, rows, np.maximum(cols - 1, 0)], value, heatmaps[k, rows, np.minimum(cols + 1, width - 1)]
    )
    dy, gain_y = _parabola_peak(
        heatmaps[k, np.maximum(rows - 1, 0), cols], value, heatmaps[k, np.minimum(rows + 1, height - 1), cols]
    )
    inner_x, inner_y = (cols > 0) & (cols < width - 1), (rows > 0) & (rows < height - 1)
    refined = value * np.where(inner_x, gain_x, 1.0) * np.where(inner_y, gain_y, 1.0)
    return np.c_[cols + np.where(inner_x, dx, 0.0), rows + np.where(inner_y, dy, 0.0), refined]


def simcc_peaks(simcc_x: np.ndarray, simcc_y: np.ndarray, split_ratio: float) -> np.ndarray:
    """(K, 3): input pixel (u, v) = argmax bin / split_ratio of the x logits (K, Lx) and y logits (K, Ly), and
    the score min(max x logit, max y logit)."""
    u = simcc_x.argmax(axis=1) / split_ratio
    v = simcc_y.argmax(axis=1) / split_ratio
    return np.c_[u, v, np.minimum(simcc_x.max(axis=1), simcc_y.max(axis=1))]


def crop_view(image: np.ndarray, centre, size, input_size, mirror: bool = False) -> tuple[np.ndarray, float]:
    """(h, w, C) crop of `image` (H, W, C) about `centre` (x, y) pixels covering at least `size` (width, height)
    pixels at the aspect ratio of `input_size` (w, h); returns the crop and its scale (image pixels per input
    pixel). Image pixel x goes to input pixel u = (x - cx) / scale + w / 2 (mirrored: w - 1 - u). A crop that
    shrinks the image is resampled by area (cv2.INTER_AREA) first, so that it does not alias."""
    w, h = (int(v) for v in input_size)
    scale = max(size[0] / w, size[1] / h)
    if not scale > 0:
        raise ValueError(f"crop of size {size} is empty")
    cx, cy = centre
    image = np.asarray(image, dtype=np.float32)
    fx = fy = 1.0
    if scale > 1:
        small = (max(1, round(image.shape[1] / scale)), max(1, round(image.shape[0] / scale)))
        fx, fy = image.shape[1] / small[0], image.shape[0] / small[1]
        image = cv2.resize(image, small, interpolation=cv2.INTER_AREA)
    # source pixel of the (possibly shrunk) image -> full-resolution pixel: x = (xs + 0.5) fx - 0.5
    matrix = np.array(
        [
            [fx / scale, 0.0, ((0.5 * fx - 0.5) - cx) / scale + w / 2],
            [0.0, fy / scale, ((0.5 * fy - 0.5) - cy) / scale + h / 2],
        ]
    )
    if mirror:
        matrix[0] = [-matrix[0, 0], 0.0, w - 1 - matrix[0, 2]]
    crop = cv2.warpAffine(image, matrix, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return crop.reshape(h, w, -1), scale


def from_crop(points: np.ndarray, centre, scale: float, input_size, mirror: bool = False) -> np.ndarray:
    """(M, 2) image pixels of input pixels `points` (M, 2) of a crop made by crop_view."""
    points = np.array(points, dtype=float)
    w, h = input_size
    if mirror:
        points[:, 0] = w - 1 - points[:, 0]
    return (points - np.array([w / 2, h / 2])) * scale + np.asarray(centre, dtype=float)


def hand_box(body25: np.ndarray, side: str, settings: OpenPoseSettings) -> np.ndarray | None:
    """(cx, cy, side) pixels of the square hand crop of `side` ('left' or 'right') from body25 keypoints (25, 3):
    centred hand_box_offset of the forearm beyond the wrist, hand_box_scale x max(forearm, 0.9 upper arm) wide;
    None unless wrist, elbow and shoulder have a confidence above box_threshold."""
    wrist, elbow, shoulder = (body25[index] for index in _ARMS[side])
    if min(wrist[2], elbow[2], shoulder[2]) <= settings.box_threshold:
        return None
    centre = wrist[:2] + settings.hand_box_offset * (wrist[:2] - elbow[:2])
    width = settings.hand_box_scale * max(
        np.linalg.norm(wrist[:2] - elbow[:2]), 0.9 * np.linalg.norm(elbow[:2] - shoulder[:2])
    )
    return np.array([*centre, width]) if width > 1 else None


def face_box(body25: np.ndarray, settings: OpenPoseSettings) -> np.ndarray | None:
    """(cx, cy, side) pixels of the square face crop from body25 keypoints (25, 3): the mean of the estimates
    (mid neck-nose, 2 |neck - nose|), (mid eyes, 3 |eye - eye|), (mid ears, 2 |ear - ear|) whose keypoints have a
    confidence above box_threshold, the side times face_box_scale; None when there is no estimate."""
    found = body25[:, 2] > settings.box_threshold
    estimates = []
    for a, b, factor in ((_NECK, _NOSE, 2.0), (_LEFT_EYE, _RIGHT_EYE, 3.0), (_LEFT_EAR, _RIGHT_EAR, 2.0)):
        if found[a] and found[b]:
            estimates.append(
                [*((body25[a, :2] + body25[b, :2]) / 2), factor * np.linalg.norm(body25[a, :2] - body25[b, :2])]
            )
    if not estimates:
        return None
    box = np.mean(estimates, axis=0)
    box[2] *= settings.face_box_scale
    return box if box[2] > 1 else None


def detect_chunk(
    capture_root: str | os.PathLike,
    cameras: list[str] | None,
    frames: list[int],
    settings: Keypoints2dSettings,
    out_dir: str | os.PathLike,
    logger: logging.Logger | None = None,
) -> dict[str, dict[int, int]]:
    """2D keypoints of `frames` of every RGB camera of the capture (or of `cameras`, RGB cameras of its rig.yaml),
    written as EasyMocap annots out_dir/<cam>/<frame:06d>.json (one person, our order, the image size of rig.yaml).

    The whole folder is written under a temporary name and renamed when complete. Before anything is written it
    stops with KeypointsError when a camera is not an RGB camera of the rig, has no keypoint folder or files (backend
    annots), or an image is missing (model backends); a keypoint file with a wrong count stops it too. A view whose
    file holds nobody, or in which nothing is found, is logged as a warning and written with every keypoint missing;
    so is a frame without keypoints in any view. Returns {camera: {frame: keypoints found}}."""
    logger = logger or log
    capture = read_capture(capture_root)
    rgb = capture.rig.cameras_with_role("rgb")
    cameras = rgb if cameras is None else list(cameras)
    unknown = [camera for camera in cameras if camera not in rgb]
    if unknown:
        raise KeypointsError(
            f"{capture.root / 'rig.yaml'}: {', '.join(unknown)} not RGB cameras of the rig (RGB: {', '.join(rgb)})"
        )
    if settings.backend == "annots":
        source = PrecomputedKeypoints(capture.root, settings.annots)
        source.check(cameras, frames)
        keypoints_of = source.read
        logger.info(
            "keypoints of %d cameras x %d frames from precomputed files (%s)",
            len(cameras),
            len(frames),
            ", ".join(f"{camera}: {source.layout(camera)}" for camera in cameras),
        )
    else:
        missing = [
            str(capture.view_path("rgb", camera, frame))
            for camera in cameras
            for frame in frames
            if not capture.view_path("rgb", camera, frame).is_file()
        ]
        if missing:
            raise KeypointsError(
                f"{capture.root}: {len(missing)} RGB image(s) missing: "
                + ", ".join(missing[:5])
                + (f" and {len(missing) - 5} more" if len(missing) > 5 else "")
            )
        detector = detector_from_settings(settings)

        def keypoints_of(camera: str, frame: int) -> np.ndarray:
            path = capture.view_path("rgb", camera, frame)
            image = read_image(path)
            if image.shape[2] < 3:
                raise KeypointsError(
                    f"{path}: camera '{camera}' frame {frame}: expected an RGB image, "
                    f"it has {image.shape[2]} channel(s)"
                )
            return detector.detect(image[..., :3])

        logger.info("keypoints of %d cameras x %d frames by backend %s", len(cameras), len(frames), settings.backend)
    found: dict[str, dict[int, int]] = {camera: {} for camera in cameras}
    progress = Progress("keypoints: views", len(cameras) * len(frames), logger)
    with atomic_folder(out_dir) as staging:
        for camera in cameras:
            spec = capture.rig.cameras[camera]
            for frame in frames:
                try:
                    keypoints = keypoints_of(camera, frame)
                except NoPersonError as error:
                    logger.warning(
                        "camera '%s' frame %d: %s; written with every keypoint missing", camera, frame, error
                    )
                    keypoints = np.zeros((NUM_KEYPOINTS, 3))
                found[camera][frame] = int(np.count_nonzero(keypoints[:, 2] > 0))
                if not found[camera][frame]:
                    logger.warning("camera '%s' frame %d: no keypoint found", camera, frame)
                image_name = capture.view_path("rgb", camera, frame).relative_to(capture.root).as_posix()
                write_annots(staging / camera / f"{frame:06d}.json", keypoints, spec.width, spec.height, image_name)
                progress.step()
    for frame in frames:
        if not any(found[camera][frame] for camera in cameras):
            logger.warning(
                "frame %d: no keypoint found in any RGB view; later stages have nothing to triangulate", frame
            )
    logger.info("keypoints written to %s", out_dir)
    return found


def _dnn_network(model: str, weights: str | None):
    for path in (model, weights):
        if path and not Path(path).is_file():
            raise ValueError(f"{path}: OpenPose network file not found")
    try:
        return cv2.dnn.readNet(str(weights), str(model)) if weights else cv2.dnn.readNet(str(model))
    except cv2.error as error:
        raise ValueError(
            f"{model}{' + ' + str(weights) if weights else ''}: cv2.dnn (OpenCV {cv2.__version__}) "
            "cannot read the network "
            f"(OpenCV 5 reads ONNX but no Caffe files: convert the .prototxt/.caffemodel to ONNX): {error}"
        ) from error


def _blob(crop: np.ndarray, channels: str, mean, std) -> np.ndarray:
    """(1, 3, h, w) float32 network input of an RGB crop (h, w, 3) in [0, 1]."""
    pixels = crop[..., :3] if channels == "rgb" else crop[..., 2::-1]
    mean, std = np.asarray(mean, dtype=np.float32), np.asarray(std, dtype=np.float32)
    if channels == "bgr":
        mean, std = (np.broadcast_to(v, 3)[::-1] for v in (mean, std))
    return np.ascontiguousarray(((pixels - mean) / std).transpose(2, 0, 1)[None], dtype=np.float32)


def _parabola_peak(before: np.ndarray, peak: np.ndarray, after: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Offset (-0.5 .. 0.5 cells) of the vertex of the parabola through (-1, before), (0, peak), (1, after), in
    log values where all three are positive, and the vertex value as a factor of `peak`."""
    positive = (before > 0) & (peak > 0) & (after > 0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        a, b, c = (np.where(positive, np.log(np.where(positive, v, 1.0)), v) for v in (before, peak, after))
        curvature = a - 2 * b + c
        offset = np.clip(np.nan_to_num(np.where(curvature < 0, 0.5 * (a - c) / curvature, 0.0)), -0.5, 0.5)
        rise = -0.25 * offset * (a - c)  # vertex value minus b (zero offset: zero rise)
        gain = np.where(positive, np.exp(rise), np.where(b > 0, (b + rise) / np.where(b > 0, b, 1.0), 1.0))
    return offset, np.nan_to_num(gain, nan=1.0)


def _threshold(points: np.ndarray, threshold: float) -> np.ndarray:
    points = points.copy()
    points[~(points[:, 2] >= threshold) | ~(points[:, 2] > 0)] = 0.0
    return points
