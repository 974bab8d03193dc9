"""A subject's frames as tensors on one device, and what turns a network output into a posed, textured avatar.

Per frame i (a row of the dataset): the rest body v_shaped, the Lite-D offsets D_i (G_i = v_shaped + D_i), the body
fit's joint transforms and pose correctives, the face keypoints' displacement from the subject's mean, the Lite-D
texture and its mask M_T. The CVAE's template is G_T = v_shaped + mean_train(D); its output offsets are added to it
and posed by the Lite model's LBS (Eq. 5). A driven rig takes another sequence's poses and face keypoints and keeps
the subject's own body shape, template and textures.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from smplxlite.avatar.data import AvatarDataset, UVLayout
from smplxlite.avatar.model import AvatarCVAE
from smplxlite.body.lbs import LBS, LBSOutput
from smplxlite.body.model import BodyModel
from smplxlite.mesh import adjacency, uniform_laplacian


@dataclass
class Prediction:
    """A decoded batch: offsets (B, N, 3) metres added to the template; rest (B, N, 3) and posed (B, N, 3) vertices,
    world metres; texture (B, 3, S, S) the mean texture plus the residual (not clamped); residual (B, 3, S, S); mu,
    log_variance (B, L) when the encoder ran, else None; hidden: the decoder's last map, for other views' textures."""

    offsets: torch.Tensor
    rest: torch.Tensor
    posed: torch.Tensor
    texture: torch.Tensor
    residual: torch.Tensor
    mu: torch.Tensor | None
    log_variance: torch.Tensor | None
    hidden: torch.Tensor


class AvatarRig:
    """The frames of `dataset` (or, with `driver`, the poses and face keypoints of the driver dataset's `rows`, on this
    subject's body) on `device`, with the Lite model's UV layout at the dataset's UV size."""

    def __init__(
        self,
        model: BodyModel,
        dataset: AvatarDataset,
        device: str = "cpu",
        driver: AvatarDataset | None = None,
        rows: np.ndarray | None = None,
    ):
        self.device = torch.device(device)
        self.dataset = dataset
        tensor = lambda array: torch.as_tensor(np.asarray(array, np.float32), device=self.device)  # noqa: E731
        train = dataset.rows("train")
        self.template_offsets = tensor(dataset.mean_offsets())
        body = dataset.v_shaped[train[0]]
        self.layout = UVLayout(model, dataset.uv_size, body + dataset.mean_offsets()).to(self.device)
        self.lbs = LBS(model, torch.float32, self.device)
        self.faces = torch.as_tensor(np.asarray(model.f, np.int64), device=self.device)
        self.uvs = tensor(model.vt)
        self.uv_faces = torch.as_tensor(np.asarray(model.ft, np.int64), device=self.device)
        laplacian = uniform_laplacian(adjacency(np.asarray(model.f), model.num_vertices)).tocoo()
        self.laplacian = torch.sparse_coo_tensor(
            np.vstack([laplacian.row, laplacian.col]),
            laplacian.data.astype(np.float32),
            laplacian.shape,
            check_invariants=False,
        ).to(self.device)
        self.mean_texture = tensor(dataset.mean_texture).permute(2, 0, 1)
        if driver is None:
            source, rows = dataset, np.arange(len(dataset.frames)) if rows is None else rows
            betas = source.betas[rows]
            v_shaped = source.v_shaped[rows]
            face = (source.face[rows] - source.face_mean()) * source.face_valid[rows][..., None]
            self.offsets = tensor(source.offsets[rows])
            self.texture = tensor(source.texture[rows] / 255.0).permute(0, 3, 1, 2)
            self.texture_mask = torch.as_tensor(source.seen[rows] & source.uv_mask, device=self.device)
        else:  # another sequence's poses on this subject's body: no targets
            rows = np.arange(len(driver.frames)) if rows is None else rows
            source = driver
            betas = np.repeat(dataset.betas[train[:1]], len(rows), axis=0)
            v_shaped = None  # the subject's shape with the driver's expression, from the posing below
            face = (driver.face[rows] - driver.face_mean()) * driver.face_valid[rows][..., None]
            self.offsets = self.texture = self.texture_mask = None
        self.rows = rows
        self.count = len(rows)
        self.pose = tensor(source.pose[rows])
        self.face = tensor(face)
        self.transforms, self.pose_offsets, posed_v_shaped = self._posing(
            tensor(betas), tensor(source.expression[rows]), self.pose, tensor(source.transl[rows])
        )
        self.v_shaped = posed_v_shaped if v_shaped is None else tensor(v_shaped)
        self.target = None
        if self.offsets is not None:
            self.target = torch.cat(
                [
                    self.posed(self.v_shaped[part] + self.offsets[part], part)
                    for part in np.array_split(np.arange(self.count), max(1, int(np.ceil(self.count / 64))))
                ]
            )

    def _posing(self, betas, expression, pose, transl, chunk: int = 64):
        """(transforms (F, K, 4, 4), pose correctives (F, N, 3), v_shaped (F, N, 3)) of the frames' body fits, in
        chunks of frames."""
        transforms, correctives, shaped = [], [], []
        with torch.no_grad():
            for start in range(0, len(pose), chunk):
                part = slice(start, start + chunk)
                output = self.lbs(betas[part], expression[part], pose[part], transl[part])
                transforms.append(output.transforms)
                correctives.append(output.pose_offsets)
                shaped.append(output.v_shaped)
        return torch.cat(transforms), torch.cat(correctives), torch.cat(shaped)

    def posed(self, rest: torch.Tensor, index) -> torch.Tensor:
        """rest (B, N, 3) vertices of frames `index` (B positions of this rig's frames) posed by their body fit."""
        output = LBSOutput(rest, None, self.transforms[index], None, self.pose_offsets[index])
        return self.lbs.repose(rest, output)

    def template(self, index) -> torch.Tensor:
        """(B, N, 3) the CVAE's template G_T of frames `index`: v_shaped + the mean training offsets."""
        return self.v_shaped[index] + self.template_offsets

    def position_residual(self, index) -> torch.Tensor:
        """(B, 3, S, S) P(G_i) - P(G_T) in centimetres, the encoder's geometry input."""
        return (
            self.layout.position_map(self.v_shaped[index] + self.offsets[index])
            - self.layout.position_map(self.template(index))
        ) * 100.0

    def condition(self, index) -> torch.Tensor:
        """(B, 30, S, S) the pose and face maps of frames `index`."""
        pose = self.layout.pose_map(self.pose[index], self.transforms[index])
        return torch.cat([pose, self.layout.face_map(self.face[index])], dim=1)

    def view(self, index, centres: torch.Tensor) -> torch.Tensor:
        """(B, 3, S, S) the view maps of frames `index` seen from camera centres (B, 3), world metres."""
        rest = self.layout.position_map(self.template(index))
        return self.layout.view_map(rest, self.transforms[index], centres)

    def predict(
        self, network: AvatarCVAE, index, centres: torch.Tensor, z: torch.Tensor | None = None, generator=None
    ) -> Prediction:
        """Decode frames `index` seen from `centres` (B, 3). z None: reconstruction, z ~ N(mu, sigma^2) from the
        encoder (noise from `generator`; the mean when generator is None and the network is in eval mode); else
        the given latent codes (B, L), e.g. N(0, 1) samples for driving."""
        index = np.atleast_1d(index)
        mu = log_variance = None
        if z is None:
            mean = self.mean_texture.expand(len(index), -1, -1, -1)
            mu, log_variance = network.encode(mean, self.position_residual(index))
            if network.training or generator is not None:
                noise = (
                    torch.randn(mu.shape, generator=generator, device=mu.device)
                    if generator is not None
                    else (torch.randn_like(mu))
                )
                z = mu + (0.5 * log_variance).exp() * noise
            else:
                z = mu
        geometry, hidden = network.decode(z, self.condition(index))
        residual = network.texture(hidden, self.view(index, centres))
        offsets = self.layout.to_vertices(geometry) / 100.0
        rest = self.template(index) + offsets
        return Prediction(
            offsets=offsets,
            rest=rest,
            posed=self.posed(rest, index),
            texture=self.mean_texture + residual,
            residual=residual,
            mu=mu,
            log_variance=log_variance,
            hidden=hidden,
        )

    def residual_for(self, network: AvatarCVAE, prediction: Prediction, index, centres: torch.Tensor) -> torch.Tensor:
        """The texture residual (B, 3, S, S) of an already decoded batch seen from other camera centres (B, 3)."""
        return network.texture(prediction.hidden, self.view(np.atleast_1d(index), centres))
