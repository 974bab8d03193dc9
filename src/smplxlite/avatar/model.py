"""The CVAE of the avatar (paper Sec. 3, Fig. 4): an encoder E(mean texture, P(G_i)) -> mu, sigma and a decoder
D(W(F_theta, F_f, F_v), z) -> T-pose offsets and a view-dependent texture, both convolutional in the Lite model's
UV space. Sizes (UV resolution S, channel width C, latent size L) come from `avatar` settings.

Encoder: (3 + 3, S, S) -> four stride-2 convolutions (C, 2C, 4C, 4C) -> (4C, S/16, S/16) -> linear -> mu, log sigma^2
(L each). The position map enters as P(G_i) - P(template), in centimetres: the template is constant per subject, so
only the frame's own shape carries information. With a local code (`latent_texels` t > 0) the code is instead L
numbers per cell of a (S/t, S/t) grid: the encoder stops at its stage at S/t, a 1x1 convolution of which gives mu
and log sigma^2 per cell, and a 1x1 convolution adds the code to the decoder where it reaches S/t, so that both
sides of the code are convolutional and a cell's code describes its own part of the surface (docs/avatar.md, A local
latent code).
Decoder: z -> linear -> (4C, S/16, S/16), four upsampling stages (4C, 2C, C, C/2 channels), each concatenated with
the conditioning W(F) pooled to its resolution (W: a 1x1 convolution of the 33 feature channels to `condition`
channels); two 3x3 heads: T-pose offsets (3 channels, centimetres) and a texture residual (3 channels, in units of
the training frames' own residual, `set_texture_scale`) added to the subject's mean texture. The view map's part
of W joins at the texture head only, so that a frame's geometry is the same from every camera and the trunk is
decoded once per frame, not once per view. Both heads and the latent's projection start at zero, so an untrained
avatar is the naive avatar exactly. The pose and face maps are clamped, texel by texel, into the range the
training frames span: a pose or a face that no training frame showed is driven as the nearest one it did, not
extrapolated (docs/avatar.md, Network).
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional

POSE_FACE_CHANNELS = 27 + 3  # pose map and face map (smplxlite.avatar.data.UVLayout)
VIEW_CHANNELS = 3
LATENT_TEXELS = (0, 2, 4, 8, 16)  # texels per side of a local code's cell: the encoder's stages; 0: a global code


class AvatarCVAE(nn.Module):
    """uv_size: S (a multiple of 16); channels: C; latent_size: L, the code's numbers (per cell with a local code);
    condition: channels of W's output; latent_texels: t, texels per side of a local code's cell (LATENT_TEXELS; 0: one
    global code)."""

    def __init__(self, uv_size: int, channels: int, latent_size: int, condition: int, latent_texels: int = 0):
        super().__init__()
        if uv_size % 16:
            raise ValueError(f"avatar.uv_size {uv_size} must be a multiple of 16 (four stride-2 stages)")
        if latent_texels not in LATENT_TEXELS:
            raise ValueError(f"avatar.latent_texels {latent_texels}: expected one of {LATENT_TEXELS}")
        self.uv_size, self.channels, self.latent_size, self.condition = uv_size, channels, latent_size, condition
        self.latent_texels = latent_texels
        widths = [channels, 2 * channels, 4 * channels, 4 * channels]
        up_widths = [4 * channels, 2 * channels, channels, max(channels // 2, 8)]
        # a local code reads the encoder where it reaches S / t, after `level` stages: the encoder ends there
        level = latent_texels.bit_length() - 1 if latent_texels else len(widths)
        layers, previous = [], 6
        for width in widths[:level]:
            layers += [nn.Conv2d(previous, width, 4, stride=2, padding=1), nn.LeakyReLU(0.2)]
            previous = width
        self.encoder = nn.Sequential(*layers)
        bottom = uv_size // 16
        if latent_texels:
            # the decoder reaches S / t after `code_stage` upsamplings
            self.code_grid, self.code_stage = uv_size // latent_texels, 4 - level
            # channels after k upsamplings: the start's until the first stage has run, then the last stage's
            joined = ([widths[-1], widths[-1]] + up_widths)[self.code_stage]
            self.to_latent = nn.Conv2d(widths[level - 1], 2 * latent_size, 1)
            self.from_latent = nn.Conv2d(latent_size, joined, 1)
        else:
            self.code_grid, self.code_stage = 1, None
            self.to_latent = nn.Linear(widths[-1] * bottom * bottom, 2 * latent_size)
            self.from_latent = nn.Linear(latent_size, widths[-1] * bottom * bottom)
        # W of the paper, a 1x1 convolution of the pose, face and view maps, split by the maps it reads
        self.condition_conv = nn.Conv2d(POSE_FACE_CHANNELS, condition, 1)
        self.view_conv = nn.Conv2d(VIEW_CHANNELS, condition, 1, bias=False)
        self.up = nn.ModuleList()
        previous = widths[-1]
        for width in up_widths:
            self.up.append(nn.Conv2d(previous + condition, width, 3, padding=1))
            previous = width
        self.geometry_head = nn.Conv2d(previous + condition, 3, 3, padding=1)
        self.texture_head = nn.Conv2d(previous + condition, 3, 3, padding=1)
        # zero at the start: the heads, so an untrained avatar is the naive one; the latent's projection, so that a
        # code that carries nothing yet (sigma near 1) adds no noise that would drown the pose signal, and grows only
        # as far as the encoder's code helps
        for layer in (self.geometry_head, self.texture_head, self.from_latent):
            nn.init.zeros_(layer.weight)
            nn.init.zeros_(layer.bias)
        # the inputs' scales (root mean square over the training frames' texels, `set_input_scales`): rotations
        # of a few degrees and offsets of millimetres would otherwise reach the layers as values of 0.01
        self.register_buffer("condition_scale", torch.ones(POSE_FACE_CHANNELS))
        self.register_buffer("view_scale", torch.ones(VIEW_CHANNELS))
        self.register_buffer("position_scale", torch.ones(3))
        # the unit of the texture head's output, per colour channel (`set_texture_scale`): Adam moves every weight by
        # about the learning rate whatever the output's scale, so the head speaks in units of a typical residual
        # (about 0.02 of the colour range), as the geometry head speaks in centimetres
        self.register_buffer("texture_scale", torch.ones(3))
        # the range of the pose and face maps over the training frames, per texel and channel (`set_condition_range`):
        # the decoder sees a driving signal clamped into it, so that it never extrapolates beyond what it was trained on
        self.register_buffer("condition_low", torch.full((POSE_FACE_CHANNELS, uv_size, uv_size), -torch.inf))
        self.register_buffer("condition_high", torch.full((POSE_FACE_CHANNELS, uv_size, uv_size), torch.inf))

    @classmethod
    def from_settings(cls, settings) -> "AvatarCVAE":
        """The untrained network of the sizes in `settings` (`AvatarSettings`)."""
        sizes = (settings.uv_size, settings.channels, settings.latent_size, settings.condition, settings.latent_texels)
        return cls(*sizes)

    @property
    def code_size(self) -> int:
        """The numbers in one frame's latent code: L, or L per cell of a local code."""
        return self.latent_size * self.code_grid * self.code_grid

    def sizes(self) -> dict:
        """What a checkpoint must match to load into this model."""
        return {
            "uv_size": self.uv_size,
            "channels": self.channels,
            "latent_size": self.latent_size,
            "condition": self.condition,
            "latent_texels": self.latent_texels,
        }

    def set_input_scales(self, condition: torch.Tensor, view: torch.Tensor, position: torch.Tensor) -> None:
        """Set the scale of each input channel from training samples: condition (B, 30, S, S), view (B, 3, S, S),
        position (B, 3, S, S) maps; each channel is divided by its root mean square (1 where it is 0), so that every
        input reaches the first layers at a scale of about 1. Saved with the weights."""
        for buffer, maps in (
            (self.condition_scale, condition),
            (self.view_scale, view),
            (self.position_scale, position),
        ):
            buffer.copy_(_unit(maps.detach().pow(2).mean(dim=(0, 2, 3)).sqrt()))

    def set_texture_scale(self, residual: torch.Tensor, mask: torch.Tensor) -> None:
        """Set the unit of the texture residual from training samples: residual (B, 3, S, S), their textures less the
        (re-lit) mean texture, mask (B, S, S) the texels that count; per channel, the root mean square over those
        texels (1 where it is 0). Saved with the weights."""
        weight = mask[:, None].to(residual.dtype)
        count = weight.sum(dim=(0, 2, 3)).clamp(min=1.0)
        self.texture_scale.copy_(_unit(((residual.detach() * weight).pow(2).sum(dim=(0, 2, 3)) / count).sqrt()))

    def set_condition_range(self, low: torch.Tensor, high: torch.Tensor) -> None:
        """Set the range of the decoder's driving signal: low, high (30, S, S), the least and greatest value of each
        channel of the pose and face maps at each texel over the training frames. Saved with the weights."""
        self.condition_low.copy_(low)
        self.condition_high.copy_(high)

    def encode(self, mean_texture: torch.Tensor, position: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """mean_texture (B, 3, S, S) in [0, 1], position (B, 3, S, S) centimetres -> mu, log_variance (B, code_size);
        a local code's cells flattened channel by channel, row by row."""
        position = position / self.position_scale[:, None, None]
        hidden = self.encoder(torch.cat([mean_texture, position], dim=1))
        if not self.latent_texels:
            hidden = hidden.flatten(1)
        mu, log_variance = self.to_latent(hidden).chunk(2, dim=1)
        return mu.flatten(1), log_variance.clamp(-12.0, 8.0).flatten(1)

    def decode(self, z: torch.Tensor, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """z (B, code_size), features (B, 30, S, S) pose and face maps -> (T-pose offsets (B, 3, S, S) in centimetres,
        the last hidden map with the conditioning map for `texture`). The view map does not enter here: the geometry
        of a frame is the same from every camera. The features are clamped into the training frames' range
        (`set_condition_range`), which leaves a training frame's as they are."""
        features = torch.clamp(features, self.condition_low, self.condition_high)
        condition = self.condition_conv(features / self.condition_scale[:, None, None])
        bottom = self.uv_size // 16
        if self.latent_texels:
            code = self.from_latent(z.reshape(z.shape[0], self.latent_size, self.code_grid, self.code_grid))
            # the code's cells join where the decoder reaches their resolution; before that, only the pose drives it
            hidden = code if self.code_stage == 0 else code.new_zeros(z.shape[0], 4 * self.channels, bottom, bottom)
        else:
            hidden = self.from_latent(z).reshape(z.shape[0], -1, bottom, bottom)
        for index, stage in enumerate(self.up):
            hidden = functional.interpolate(hidden, scale_factor=2, mode="bilinear", align_corners=False)
            if index + 1 == self.code_stage:
                hidden = hidden + code
            pooled = functional.adaptive_avg_pool2d(condition, hidden.shape[-2:])
            hidden = functional.leaky_relu(stage(torch.cat([hidden, pooled], dim=1)), 0.2)
        hidden = torch.cat([hidden, condition], dim=1)
        return self.geometry_head(hidden), hidden

    def texture(self, hidden: torch.Tensor, view: torch.Tensor) -> torch.Tensor:
        """The view-dependent texture residual (B, 3, S, S) from `decode`'s hidden map and the view map (B, 3, S, S).
        W is one 1x1 convolution of all 33 feature channels; applied to a concatenation it is the sum of its parts,
        so the view's part is added here, where only the texture reads it."""
        trunk, condition = hidden[:, : -self.condition], hidden[:, -self.condition :]
        view = view / self.view_scale[:, None, None]
        residual = self.texture_head(torch.cat([trunk, condition + self.view_conv(view)], dim=1))
        return residual * self.texture_scale[:, None, None]


def _unit(rms: torch.Tensor) -> torch.Tensor:
    """A channel's unit from its root mean square: the value itself, 1 where it is 0 (a channel that is empty)."""
    return torch.where(rms > 1e-6, rms, torch.ones_like(rms))


def kl_per_dimension(mu: torch.Tensor, log_variance: torch.Tensor) -> torch.Tensor:
    """(B, L) KL(N(mu, sigma^2) || N(0, 1)) of each latent dimension, nats."""
    return 0.5 * (mu**2 + log_variance.exp() - 1.0 - log_variance)
