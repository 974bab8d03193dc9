"""The drivable avatar (stage 13, docs/avatar.md): a CVAE per subject trained on its textured Lite-D frames (paper
Sec. 3), evaluated in reconstruction (z from the encoder) and driving (z ~ N(0, 1)) against the oracle (the frame's
own textured Lite-D) and the naive avatar (mean offsets and mean texture posed by LBS), and driven by one sequence.

Modules: `data` (the dataset file and the UV layout's feature maps), `model` (the network), `rig` (a subject's frames
on its one body as tensors: posing, re-lighting and feature maps), `shading` (the subject's light), `train` (training
with checkpoints), `evaluate` (scores, pictures, driving), `tables` (the run's tables from the evaluations' TSVs). The
package loads the torch modules on first use, so that the tables job does not import torch (docs/architecture.md,
Imports).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from smplxlite.errors import SmplxliteError
from smplxlite.lazy import lazy_attributes
from smplxlite.settings import schema_settings

if TYPE_CHECKING:
    from smplxlite.avatar.data import ActionInputs, AvatarDataset, build_dataset, load_dataset

_DATA_NAMES = ("ActionInputs", "AvatarDataset", "build_dataset", "load_dataset")
__getattr__ = lazy_attributes(__name__, dict.fromkeys(_DATA_NAMES, "smplxlite.avatar.data"))

__all__ = [
    "ActionInputs",
    "AvatarDataset",
    "AvatarError",
    "AvatarSettings",
    "DRIVING_KEYS",
    "MODES",
    "SUPERVISIONS",
    "build_dataset",
    "load_dataset",
]


class AvatarError(SmplxliteError):
    """An avatar input, checkpoint or setting is wrong: the message names the subject, file or step and the fix."""


# the evaluation's modes, in the order of its tables and pictures (smplxlite.avatar.evaluate)
MODES = ("reconstruction", "driving", "naive", "oracle")

# avatar settings that choose what the run drives and whether the ablation runs: they change no training or evaluation
DRIVING_KEYS = ("drive_subject", "drive_action", "drive_camera", "drive_frames", "ablation")

# the appendix's ablation: which terms supervise the texture, with its weights (lambda_G stays 0.5)
SUPERVISIONS = {
    "texture": {"texture_weight": 5.0, "image_weight": 0.0, "mask_weight": 0.0},
    "image": {"texture_weight": 0.0, "image_weight": 5.0, "mask_weight": 5.0},
    "both": {"texture_weight": 2.5, "image_weight": 2.5, "mask_weight": 2.5},
}


@schema_settings("avatar")
class AvatarSettings:
    """uv_size, channels, latent_size, condition, latent_texels: the network's sizes (`AvatarCVAE`; latent_texels 0:
    one global code of latent_size numbers, t: latent_size numbers per t x t texels of UV space); epochs, learning_rate,
    lr_gamma (ExponentialLR per epoch), batch_size: AdamW training; views_per_frame: training cameras drawn per frame
    and epoch (0: all); supervision: 'texture', 'image' or 'both', the terms that supervise the texture;
    geometry_weight, texture_weight, laplacian_weight, kl_weight, image_weight, mask_weight: the loss weights;
    free_bits (nats per latent dimension) and kl_warmup_steps: the remedies for posterior collapse (0: off);
    code_dropout: the fraction of training samples decoded with the code zeroed, so that z = 0 is the decoder's
    pose-only prediction (0: off); max_grad_norm: the bound on the gradient's global L2 norm per step, larger ones
    scaled down to it (0: off);
    shading: whether the mean texture is re-lit per pose by the subject's light (`smplxlite.avatar.shading`);
    refit_pose: whether each frame's pose is fitted on the subject's one body (`smplxlite.avatar.rig`);
    clothed_pose_rounds: rounds of fitting each of the subject's frames' pose with its clothed template to the frame's
    Lite-D fit, the template recomputed after each (0: the body fit's pose); texture_alignment: rounds of aligning
    each frame's texture and offsets to the mean texture when the dataset is built (`smplxlite.avatar.align`, 0: off);
    checkpoint_every: steps between checkpoints; drive_subject, drive_action, drive_camera, drive_frames: the
    sequence that drives every avatar ('' : the first test action, the first camera; 0: all frames); ablation:
    whether the run trains the supervision ablation; device: 'auto', 'cpu' or 'cuda'; seed."""

    uv_size: int
    channels: int
    latent_size: int
    condition: int
    latent_texels: int
    epochs: int
    learning_rate: float
    lr_gamma: float
    batch_size: int
    views_per_frame: int
    supervision: str
    geometry_weight: float
    texture_weight: float
    laplacian_weight: float
    kl_weight: float
    image_weight: float
    mask_weight: float
    free_bits: float
    kl_warmup_steps: int
    code_dropout: float
    max_grad_norm: float
    shading: bool
    refit_pose: bool
    clothed_pose_rounds: int
    texture_alignment: int
    checkpoint_every: int
    drive_subject: str
    drive_action: str
    drive_camera: str
    drive_frames: int
    ablation: bool
    device: str
    seed: int

    def for_supervision(self, supervision: str) -> "AvatarSettings":
        """These settings with the appendix's weights of `supervision` (SUPERVISIONS), as the ablation trains."""
        if supervision not in SUPERVISIONS:
            raise AvatarError(f"avatar supervision '{supervision}': expected one of {', '.join(SUPERVISIONS)}")
        return dataclasses.replace(self, supervision=supervision, **SUPERVISIONS[supervision])

    @property
    def uses_images(self) -> bool:
        """Whether training renders the captured views (supervision 'image' or 'both')."""
        return self.supervision != "texture" and (self.image_weight > 0 or self.mask_weight > 0)

    def weight(self, term: str) -> float:
        """The weight of a loss term: 'geometry', 'laplacian', 'kl', and those that `supervision` selects ('texture'
        for texture and both, 'image' and 'mask' for image and both; the others weigh 0)."""
        if term == "texture" and self.supervision == "image":
            return 0.0
        if term in ("image", "mask") and self.supervision == "texture":
            return 0.0
        return float(getattr(self, f"{term}_weight"))

    def training_fingerprint(self) -> dict:
        """The settings a checkpoint must share to be resumed: all but those that do not change training (where the
        sequence is driven, whether the ablation runs, the checkpoint interval, the device)."""
        skip = {
            "drive_subject",
            "drive_action",
            "drive_camera",
            "drive_frames",
            "ablation",
            "device",
            "checkpoint_every",
        }
        return {key: value for key, value in dataclasses.asdict(self).items() if key not in skip}

    def torch_device(self) -> str:
        import torch

        if self.device == "auto":
            return "cuda" if torch.cuda.is_available() else "cpu"
        return self.device
