"""Training of a subject's CVAE (paper Sec. 3.2 and the appendix's settings), resumable and seeded.

One sample is a (training frame, training camera) pair: the camera gives the view map and, when the image terms are
on, the view whose captured image and mask supervise the render. An epoch visits every training frame with
`views_per_frame` of the training cameras (all when 0), in an order drawn from (seed, epoch), so that a resumed run
draws what the uninterrupted one would. The loss of a batch:

    lambda_G  mean |G_hat - G|^2          posed vertices against the Lite-D fit, centimetres
  + lambda_T  mean M_T |T_hat - T|^2      the texture at UV size S inside the frame's valid texels
  + lambda_lap mean |L G_hat - L G|^2     uniform Laplacian of the posed meshes, centimetres
  + lambda_KL sum_d max(KL_d, free_bits)  KL per latent dimension (batch mean), times a warm-up ramp when set
  + lambda_I  mean |I_hat - I|^2          render (unlit) inside the captured mask, when image supervision is on
  + lambda_M  silhouette                  the mask term in contour form (docs/avatar.md): the renderer's visibility
                                          has no gradient, so the rim vertices are pulled onto the mask's border

Distances are in centimetres so that the appendix's weights balance terms of comparable size.

A sample's code is zeroed with probability `code_dropout` before it is decoded (its KL still counts), so that the
decoder learns z = 0 as "no code": its pose-only prediction, which driving reads of a code trained without the KL term.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import time
from functools import lru_cache
from pathlib import Path

import numpy as np
import torch

from smplxlite.avatar import AvatarError, AvatarSettings
from smplxlite.avatar.data import check_uv_size, dataset_key, load_dataset, segmentation_folder
from smplxlite.avatar.model import AvatarCVAE, kl_per_dimension
from smplxlite.avatar.rig import RIG_POSES, AvatarRig, RigPoses
from smplxlite.body.model import load_body_model
from smplxlite.logs import Progress

log = logging.getLogger(__name__)

CHECKPOINT = "last.pt"
# a latent dimension is active when its posterior mean varies over the data by more than this (Burda et al.'s
# activity measure, nats scale)
ACTIVE_VARIANCE = 0.01


@dataclasses.dataclass
class TrainingViews:
    """Where the training cameras and, for image supervision, their captured views come from. cameras: {name:
    Camera} of the training cameras; views: (action, frame) -> list of `smplxlite.texture.View` (only called when the
    image terms are on)."""

    cameras: dict
    views: object = None


def training_views(actions: list[dict], holdout_views: tuple[str, ...]) -> TrainingViews:
    """The training cameras (the RGB cameras of the first training action's rig less `holdout_views`, calibrated by
    its cameras.json) and a loader of their captured views per (action, frame); actions: the rule's per-action
    dicts (split, capture, cameras, segmentation chunk folders)."""
    from smplxlite.io.cameras import read_cameras_json, select_cameras
    from smplxlite.io.capture import read_capture
    from smplxlite.texture import load_views, split_views

    by_name = {action["action"]: action for action in actions}
    first = next((action for action in actions if action["split"] == "train"), None)
    if first is None:
        raise AvatarError("no action with split 'train': the avatar has nothing to train on")
    rig = read_capture(first["capture"]).rig
    names, _ = split_views(rig.cameras_with_role("rgb"), holdout_views, first["capture"])
    cameras = dict(zip(names, select_cameras(read_cameras_json(first["cameras"]), names, first["cameras"])))
    captures, calibrations = {}, {}  # each action's capture and calibration read once, not once per frame

    def views(action: str, frame: int) -> list:
        entry = by_name[action]
        segmentation = segmentation_folder(entry["segmentation"], frame)
        if segmentation is None:
            raise AvatarError(f"{action} frame {frame}: no segmentation masks among the inputs")
        if action not in captures:
            captures[action] = read_capture(entry["capture"])
            calibrations[action] = read_cameras_json(entry["cameras"])
        return load_views(captures[action], segmentation, calibrations[action], names, frame, entry["cameras"])

    return TrainingViews(cameras, views)


def train_avatar(
    dataset_path,
    lite_model_path,
    training: TrainingViews,
    settings: AvatarSettings,
    out_dir,
    checkpoint_dir,
    rig_poses_path=None,
) -> dict:
    """Train the CVAE of one subject on the `train` frames of its dataset (`smplxlite.avatar.data`), its rig built from
    the poses in `rig_poses_path` (`RigPoses`, as the rule avatar_rig writes them; refused when they are of another
    dataset or other settings) or, when None, fitted here. Writes out_dir/model.pt (weights, sizes, settings, template),
    out_dir/training.tsv (per step: losses, learning rate, seconds), out_dir/latent.tsv (per epoch and latent dimension:
    KL in nats, posterior-mean variance, active) and out_dir/rig.npz (the poses that the rig fitted, `RigPoses`, which
    the evaluation and the driving read instead of fitting them again), atomically as one folder; checkpoints go to
    checkpoint_dir/last.pt every `checkpoint_every` steps and at each epoch's end, and a rerun resumes from there when
    the settings and the dataset are those of the checkpoint; the checkpoint is removed once the model is written. A
    non-finite loss stops training with the step and the last good checkpoint named. Returns the final row."""
    from smplxlite.io.atomic import atomic_folder, atomic_path
    from smplxlite.io.tables import write_summary

    torch.manual_seed(settings.seed)
    device = settings.torch_device()
    dataset = load_dataset(dataset_path)
    check_uv_size(dataset, dataset_path, settings.uv_size)
    model = load_body_model(lite_model_path)
    poses = None if rig_poses_path is None else RigPoses.load(rig_poses_path)
    rig = AvatarRig.from_settings(model, dataset, settings, device, poses=poses)
    train_rows = dataset.rows("train")
    names = sorted(training.cameras)
    if not names:
        raise AvatarError(f"{dataset_path}: no training camera; texture.holdout_views leaves none")
    centres = torch.as_tensor(
        np.array([training.cameras[name].centre for name in names]), dtype=torch.float32, device=device
    )
    network = AvatarCVAE.from_settings(settings).to(device)
    optimiser = torch.optim.AdamW(network.parameters(), lr=settings.learning_rate)
    scheduler = torch.optim.lr_scheduler.ExponentialLR(optimiser, gamma=settings.lr_gamma)
    per_frame = len(names) if settings.views_per_frame <= 0 else min(settings.views_per_frame, len(names))
    samples = len(train_rows) * per_frame
    steps_per_epoch = math.ceil(samples / settings.batch_size)
    total_steps = steps_per_epoch * settings.epochs
    # through JSON, as the checkpoint keeps it: tuples become lists on both sides of the comparison
    fingerprint = json.loads(
        json.dumps({"settings": settings.training_fingerprint(), "dataset": dataset_key(dataset), "cameras": names})
    )
    checkpoint_path = Path(checkpoint_dir) / CHECKPOINT
    _set_input_scales(network, rig, train_rows, centres)
    _set_condition_range(network, rig, train_rows)
    state = _resume(checkpoint_path, fingerprint, network, optimiser, scheduler)
    rows, latent_rows, step = state["rows"], state["latent_rows"], state["step"]
    image_terms = ImageTerms(rig, training, names) if settings.uses_images else None
    writer = _tensorboard(Path(checkpoint_dir) / "tensorboard")
    log.info(
        "training: %d frames x %d cameras = %d samples per epoch, %d epochs, %d steps (from step %d), UV %d, "
        "%d parameters, on %s (device %s; CUDA_VISIBLE_DEVICES=%s)",
        len(train_rows),
        per_frame,
        samples,
        settings.epochs,
        total_steps,
        step,
        settings.uv_size,
        sum(p.numel() for p in network.parameters()),
        device,
        settings.device,
        os.environ.get("CUDA_VISIBLE_DEVICES", "unset"),
    )
    progress = Progress("avatar training steps", total_steps - step, log)
    network.train()
    while step < total_steps:
        epoch = step // steps_per_epoch
        order = _epoch_samples(train_rows, len(names), per_frame, settings.seed, epoch)
        for position in range(step % steps_per_epoch, steps_per_epoch):
            batch = order[position * settings.batch_size : (position + 1) * settings.batch_size]
            started = time.perf_counter()
            generator = torch.Generator(device=device).manual_seed(settings.seed * 1_000_003 + step)
            index, cameras = batch[:, 0], batch[:, 1]
            loss, terms = step_loss(rig, network, settings, step, index, cameras, centres, generator, image_terms)
            if not torch.isfinite(loss):
                last = f"{checkpoint_path} (step {state['saved_step']})" if state["saved_step"] else "none yet"
                batch_names = ", ".join(
                    f"{dataset.actions[rig.rows[i]]} frame {dataset.frames[rig.rows[i]]} camera {names[c]}"
                    for i, c in zip(index, cameras)
                )
                raise AvatarError(
                    f"step {step} (epoch {epoch}, {batch_names}): the loss is not finite ("
                    + ", ".join(f"{name} {float(value.detach()):.4g}" for name, value in terms.items())
                    + f"); last good checkpoint: {last}"
                )
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            gradients = [p.grad for p in network.parameters() if p.grad is not None]
            grad_norm = torch.nn.utils.get_total_norm(gradients)
            if settings.max_grad_norm > 0:
                torch.nn.utils.clip_grads_with_norm_(network.parameters(), settings.max_grad_norm, grad_norm)
            optimiser.step()
            row = {"step": step, "epoch": epoch, "lr": scheduler.get_last_lr()[0], "loss": float(loss.detach())}
            row |= {name: float(value.detach()) for name, value in terms.items()}
            row["grad_norm"] = float(grad_norm)
            row["seconds"] = time.perf_counter() - started
            rows.append(row)
            if writer is not None:
                for name, value in row.items():
                    writer.add_scalar(f"train/{name}", value, step)
            step += 1
            progress.step()
            if step % steps_per_epoch == 0:
                scheduler.step()
                latent_rows += _latent_rows(epoch, network, rig, train_rows)
                log.info(
                    "epoch %d: loss %.4g, KL %.3g nats, %d of %d latent dimensions active",
                    epoch,
                    np.mean([r["loss"] for r in rows[-steps_per_epoch:]]),
                    np.mean([r["kl_raw"] for r in rows[-steps_per_epoch:]]),
                    sum(r["active"] for r in latent_rows if r["epoch"] == epoch),
                    network.code_size,
                )
            if step % max(settings.checkpoint_every, 1) == 0 or step % steps_per_epoch == 0 or step == total_steps:
                _save(checkpoint_path, network, optimiser, scheduler, step, rows, latent_rows, fingerprint)
                state["saved_step"] = step
    if writer is not None:
        writer.close()
    with atomic_folder(out_dir) as staging:
        with atomic_path(staging / "model.pt") as temporary:
            torch.save(
                {
                    "network": network.state_dict(),
                    "sizes": network.sizes(),
                    "settings": settings.training_fingerprint(),
                    "num_vertices": rig.lbs.v_template.shape[0],
                    "steps": step,
                },
                temporary,
            )
        rig.saved_poses().write(staging / RIG_POSES)
        write_summary(staging, "avatar_training", rows)
        write_summary(staging, "avatar_latent", latent_rows)
    # the model is written: a later rerun (changed code, say) trains again instead of returning this run's model
    checkpoint_path.unlink(missing_ok=True)
    final = rows[-1] if rows else {}
    log.info("trained: %d steps, final loss %.4g", step, final.get("loss", float("nan")))
    return final


# the settings that change what the rig feeds the network and adds to its output
RIG_SETTINGS = ("shading", "refit_pose", "clothed_pose_rounds")


def load_network(path, settings: AvatarSettings, num_vertices: int, device: str = "cpu") -> AvatarCVAE:
    """The trained network in model.pt of `avatar`; a file of another model size (or another body model) is refused
    with the sizes that differ, and one trained with other RIG_SETTINGS is loaded with a warning that names them."""
    path = Path(path)
    try:
        saved = torch.load(path, map_location=device, weights_only=True)
    except (OSError, RuntimeError, ValueError) as error:
        raise AvatarError(f"{path}: cannot read the avatar model ({error}); rerun the avatar rule") from error
    network = AvatarCVAE.from_settings(settings)
    expected = network.sizes() | {"num_vertices": num_vertices}
    # a model saved before local codes has a global one
    found = {"latent_texels": 0} | dict(saved.get("sizes", {})) | {"num_vertices": saved.get("num_vertices")}
    differ = [
        f"{key} {found.get(key)} (settings: {value})" for key, value in expected.items() if found.get(key) != value
    ]
    if differ:
        raise AvatarError(f"{path}: a model of another size: {', '.join(differ)}; retrain it or change the settings")
    trained = saved.get("settings", {})
    for key in RIG_SETTINGS:  # what the rig does to the network's inputs: a model trained otherwise still loads
        if key in trained and trained[key] != getattr(settings, key):
            log.warning("%s: trained with %s %s, used with %s", path, key, trained[key], getattr(settings, key))
    state = saved["network"]
    if "condition_low" not in state:  # trained before the driving signal's range was kept: it drives unclamped
        log.warning("%s: trained without the range of its pose and face maps; they are not clamped", path)
        state = state | {"condition_low": network.condition_low, "condition_high": network.condition_high}
    if "texture_scale" not in state:  # trained before the residual had a unit: its head speaks in colour values
        state = state | {"texture_scale": network.texture_scale}
    network.load_state_dict(state)
    return network.to(device).eval()


def step_loss(
    rig: AvatarRig,
    network: AvatarCVAE,
    settings: AvatarSettings,
    step: int,
    index,
    cameras,
    centres,
    generator,
    image_terms=None,
) -> tuple[torch.Tensor, dict]:
    """One training step's loss (weighted by `settings.weight`) and its unweighted terms: frames `index` (rig rows)
    seen from cameras `cameras` (positions in `centres` (C, 3)), the posterior's noise from `generator`, the image
    terms when `image_terms` (an `ImageTerms`) is given."""
    prediction = rig.predict(network, index, centres[cameras], generator=generator, code_dropout=settings.code_dropout)
    terms = step_losses(rig, prediction, index, settings, step)
    if image_terms is not None:
        terms.update(image_terms(prediction, index, cameras))
    loss = sum(settings.weight(name) * value for name, value in terms.items() if name != "kl_raw")
    return loss, terms


def step_losses(rig: AvatarRig, prediction, index, settings: AvatarSettings, step: int) -> dict:
    """The unweighted terms of one training step of frames `index` (module docstring): geometry, laplacian,
    texture, kl (with free bits and warm-up) and kl_raw (without, logged only); `settings.weight` weighs them."""
    target = rig.target[index]
    difference = (prediction.posed - target) * 100.0
    terms = {"geometry": (difference**2).sum(-1).mean()}
    laplacian = torch.stack([torch.sparse.mm(rig.laplacian, d) for d in difference])
    terms["laplacian"] = (laplacian**2).sum(-1).mean()
    mask = rig.texture_mask[index][:, None].float()
    error = ((prediction.texture - rig.texture[index]) ** 2 * mask).sum()
    terms["texture"] = error / (3 * mask.sum()).clamp(min=1)
    kl = kl_per_dimension(prediction.mu, prediction.log_variance).mean(0)
    ramp = min(1.0, (step + 1) / settings.kl_warmup_steps) if settings.kl_warmup_steps > 0 else 1.0
    terms["kl"] = ramp * kl.clamp(min=settings.free_bits).sum()
    terms["kl_raw"] = kl.sum().detach()
    return terms


class ImageTerms:
    """The image and mask terms: the predicted mesh rendered (unlit) into the sample's camera, against its captured
    image inside the captured mask, and its rim vertices pulled onto the mask's border (`smplxlite.texture.refine`)."""

    def __init__(self, rig: AvatarRig, training: TrainingViews, names: list[str]):
        from smplxlite.texture.refine import shared_edges

        self.rig, self.training, self.names = rig, training, names
        self.edges = shared_edges(np.asarray(rig.faces.cpu()))

    @lru_cache(maxsize=32)  # noqa: B019  (one rig per training run: the cache lives as long as the run)
    def _pixels(self, row: int) -> dict:
        """{camera: ViewPixels} of a dataset row's captured views, loaded once for all its cameras."""
        from smplxlite.texture.refine import ViewPixels

        dataset = self.rig.dataset
        views = self.training.views(str(dataset.actions[row]), int(dataset.frames[row]))
        return {view.name: ViewPixels(view, margin=8) for view in views}

    def __call__(self, prediction, index, cameras) -> dict:
        from smplxlite.geometry import Projection
        from smplxlite.render import UNLIT, TexturedMesh, shade_pixels
        from smplxlite.texture.refine import silhouette_loss, visible_batch

        device = prediction.posed.device
        image = mask = prediction.posed.new_zeros(())
        for b, (row, camera) in enumerate(zip(index, cameras)):
            pixels = self._pixels(int(self.rig.rows[row])).get(self.names[camera])
            if pixels is None:
                continue
            vertices = prediction.posed[b]
            batch, rims = visible_batch(
                vertices.detach().cpu().numpy(), self.rig.faces.cpu().numpy(), [pixels], self.edges, device
            )
            triangles, origins, directions, targets = batch
            mesh = TexturedMesh(
                vertices, self.rig.faces, self.rig.uvs, self.rig.uv_faces, prediction.texture[b].permute(1, 2, 0)
            )
            if len(triangles):
                rendered = shade_pixels(mesh, triangles, origins, directions, UNLIT)
                image = image + ((rendered - targets) ** 2).mean()
            if len(rims[0]):
                projection = Projection([pixels.view.camera], dtype=vertices.dtype, device=device)
                sdf = [torch.as_tensor(pixels.sdf, device=device)[None, None]]
                mask = mask + silhouette_loss(vertices, rims, projection, sdf, [pixels.view]) / 9.0
        return {"image": image / len(index), "mask": mask / len(index)}


def _set_input_scales(network: AvatarCVAE, rig: AvatarRig, train_rows: np.ndarray, centres: torch.Tensor) -> None:
    """The network's input scales and the unit of its texture residual from up to 64 training frames, each seen from
    one of the training cameras."""
    rows = train_rows[np.linspace(0, len(train_rows) - 1, min(64, len(train_rows))).round().astype(int)]
    cameras = centres[torch.arange(len(rows)) % len(centres)]
    with torch.no_grad():
        network.set_input_scales(rig.condition(rows), rig.view(rows, cameras), rig.position_residual(rows))
        residual = rig.texture[rows] - rig.mean_texture * rig.relight(rows)
        network.set_texture_scale(residual, rig.texture_mask[rows])


def _set_condition_range(network: AvatarCVAE, rig: AvatarRig, train_rows: np.ndarray, chunk: int = 16) -> None:
    """The range of the pose and face maps over every training frame, per texel and channel (`AvatarCVAE.decode`
    clamps into it), taken `chunk` frames at a time. Values that are not numbers are left out, so that such a frame
    stops training at its own step, named, and not every frame at the first."""
    low = high = None
    with torch.no_grad():
        for start in range(0, len(train_rows), chunk):
            maps = rig.condition(train_rows[start : start + chunk])
            valid = ~maps.isnan()
            chunk_low = torch.where(valid, maps, torch.inf).amin(dim=0)
            chunk_high = torch.where(valid, maps, -torch.inf).amax(dim=0)
            low = chunk_low if low is None else torch.minimum(low, chunk_low)
            high = chunk_high if high is None else torch.maximum(high, chunk_high)
    network.set_condition_range(low, high)


def _epoch_samples(train_rows: np.ndarray, cameras: int, per_frame: int, seed: int, epoch: int) -> np.ndarray:
    """(samples, 2) positions of (frame row, camera) in the order of `epoch`, drawn from (seed, epoch)."""
    rng = np.random.default_rng([seed, epoch])
    pairs = [(row, camera) for row in train_rows for camera in rng.permutation(cameras)[:per_frame]]
    return np.asarray(pairs, dtype=np.int64)[rng.permutation(len(pairs))]


def _latent_rows(epoch: int, network: AvatarCVAE, rig: AvatarRig, train_rows: np.ndarray) -> list[dict]:
    """Per latent dimension over the training frames (posterior means, in eval mode): KL in nats, the variance of
    mu over the frames, and whether the dimension is active."""
    network.eval()
    with torch.no_grad():
        mus, kls = [], []
        for start in range(0, len(train_rows), 32):  # in chunks: a paper-scale subject has thousands of frames
            part = train_rows[start : start + 32]
            mean = rig.mean_texture.expand(len(part), -1, -1, -1)
            mu, log_variance = network.encode(mean, rig.position_residual(part))
            mus.append(mu)
            kls.append(kl_per_dimension(mu, log_variance))
        kl = torch.cat(kls).mean(0).cpu().numpy()
        variance = torch.cat(mus).var(0, unbiased=False).cpu().numpy()
    network.train()
    return [
        {
            "epoch": epoch,
            "dimension": d,
            "kl": float(kl[d]),
            "mu_variance": float(variance[d]),
            "active": bool(variance[d] > ACTIVE_VARIANCE),
        }
        for d in range(len(kl))
    ]


def _resume(path: Path, fingerprint: dict, network, optimiser, scheduler) -> dict:
    fresh = {"rows": [], "latent_rows": [], "step": 0, "saved_step": 0}
    if not path.is_file():
        return fresh
    try:
        saved = torch.load(path, map_location="cpu", weights_only=False)
    except (OSError, RuntimeError, EOFError, ValueError) as error:
        log.warning("%s: unreadable checkpoint (%s); training from the start", path, error)
        return fresh
    if saved.get("fingerprint") != fingerprint:
        changed = sorted(
            key
            for key in fingerprint["settings"]
            if saved.get("fingerprint", {}).get("settings", {}).get(key) != fingerprint["settings"][key]
        )
        log.warning(
            "%s: a checkpoint of other %s; training from the start",
            path,
            f"settings ({', '.join(changed)})" if changed else "data or cameras",
        )
        return fresh
    try:
        network.load_state_dict(saved["network"])
        optimiser.load_state_dict(saved["optimiser"])
        scheduler.load_state_dict(saved["scheduler"])
    except (RuntimeError, KeyError, ValueError) as error:  # a network of another architecture
        log.warning("%s: does not fit this network (%s); training from the start", path, error)
        return fresh
    log.info("resuming from %s at step %d", path, saved["step"])
    return {
        "rows": saved["rows"],
        "latent_rows": saved["latent_rows"],
        "step": saved["step"],
        "saved_step": saved["step"],
    }


def _save(path: Path, network, optimiser, scheduler, step, rows, latent_rows, fingerprint) -> None:
    from smplxlite.io.atomic import atomic_path

    with atomic_path(path) as temporary:
        torch.save(
            {
                "network": network.state_dict(),
                "optimiser": optimiser.state_dict(),
                "scheduler": scheduler.state_dict(),
                "step": step,
                "rows": rows,
                "latent_rows": latent_rows,
                "fingerprint": fingerprint,
            },
            temporary,
        )


def _tensorboard(folder: Path):
    """A TensorBoard writer when the tensorboard package is installed, else None."""
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        return None
    return SummaryWriter(str(folder))
