"""The avatar (stage 13): training step time against the tensor sizes, the time to drive one frame, and the scores of
the pipeline's own avatar evaluation. Prints TSV rows. Needs the pipeline's outputs for the subject (`make demo`, or
the avatar benchmark configuration for s02).

Rows:
- `step`: milliseconds per training step (median of `--steps` after 3 warm-up steps) at each UV size and channel
  width, texture supervision, batch 1, with the sizes that set the cost: parameters, UV texels, feature-map values
  per sample; and one row with image supervision (a render of the sample's captured view per step).
- `drive`: seconds to drive one frame at the CPU setting: decode (z = 0) + LBS + render one view, and its parts.
- `scores`: from results/<subject>/avatar_evaluation (the pipeline's own): PSNR, SSIM and CD (mm) per mode, on the
  test actions (every camera), the novel views (training actions, held-out cameras) and the training views.
- `relit_naive` (with `--relit-naive`): the naive avatar with its mean texture re-lit for each pose by the subject's
  light and no network (an untrained CVAE of a shaded rig, whose heads start at zero), evaluated like the modes
  above: what the re-lighting alone gives, apart from what the network learns.
- `headroom` (with `--headroom`): what the data leaves a network to learn. `offsets`: RMS per vertex (mm) of the
  test frames' rest-pose offsets on the subject's body (`AvatarRig`) about the training frames' mean (what the naive
  avatar's geometry misses), in the poses fitted with the clothed template (`clothed`, the default rig), fitted on
  the subject's body only (`fitted`) and the fit's angles (`angles`); its parts between
  and within actions over every frame; and that RMS after the best linear map from the pose (ridge regression of the
  offsets on every joint's `R - I`, fitted on the training frames, at a few ridge weights), and after the test
  offsets' projection on the span of the training frames' (what any encoder linear in them could pass on).
  `uv_floor`: that RMS about the template per frame, and what the best UV map of 16 to 256 texels leaves of it
  (least squares through the layout's taps, as the network's geometry is read back): what the UV representation
  alone cannot hold, and how fine the detail is that sets a frame apart. `texture_residual`: the PSNR in UV space of
  the re-lit mean texture to each frame's texture inside M_T, and the share of that error finer than 3 texels.
  `ceiling`: the evaluation with each frame's own Lite-D fit as the geometry (the dataset's offsets, aligned to the
  mean texture when `texture_alignment` is on) and the mean texture re-lit, the same with that geometry low-passed
  through the best UV map of 16, 32 and 64 texels, and with the frame's own texture on the naive geometry: what
  perfect geometry alone, its coarse part alone, or a perfect texture alone, would score.
- `latent` (with `--latent-variants`): the settings of VARIANTS (the KL term off, more latent dimensions, KL
  annealing, a local code of 4 numbers per 4 x 4 texels, without and with code dropout) trained on the pipeline's
  dataset and rig poses, and the RMS per vertex (mm) of the posed avatar to the frames' targets on the test and the
  training frames, naive (untrained), driving (z = 0) and reconstruction (z = mu), with the count of active latent
  dimensions: whether a freer code carries a frame's own geometry.
- `truth` (with `--truth`; reads the synthetic world's gt/, as a benchmark may): the RMS per vertex (mm) of the
  world's own pose-dependent rest-pose offsets (each frame's true surface un-posed by the body's skinning: the
  generator's folds, and the loose garments' own skinning) of the test frames about the training frames' mean, and
  after the best linear map from the true pose (as `headroom`'s, fitted on the training frames), beside the fits'
  (what the naive geometry misses); and the chamfer distance (mm) of the naive avatar and of each
  frame's Lite-D fit to the true clothed surface, test and training frames.

    python benchmarks/avatar.py [--subject s01] [--sizes 64 128 256] [--channels 16 32] [--relit-naive] [--headroom]
        [--truth] [--latent-variants] [--anny resources/body_models/anny/model.npz] [--captures captures.tsv]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from smplxlite.avatar import AvatarSettings
from smplxlite.avatar.data import AvatarDataset, load_dataset
from smplxlite.avatar.model import AvatarCVAE
from smplxlite.avatar.rig import AvatarRig
from smplxlite.avatar.train import ImageTerms, step_loss, training_views
from smplxlite.body.model import load_body_model
from smplxlite.io.tables import read_summary
from smplxlite.render import UNLIT, TexturedMesh, render
from smplxlite.texture import TextureSettings

# a camera centre (1, 3), metres, for what the view does not change: the geometry scored, the cost of a step timed
ANY_CAMERA_CENTRE = torch.tensor([[0.0, 1.5, 3.0]])

# `--latent-variants`: avatar settings that free the latent code, against the posterior collapse
VARIANTS = {
    "default": {},
    "KL annealing, 20 epochs": {"epochs": 20, "kl_warmup_steps": 1440},
    "no KL term": {"kl_weight": 0.0, "free_bits": 0.0},
    "no KL term, 128 dimensions": {"kl_weight": 0.0, "free_bits": 0.0, "latent_size": 128},
    "local code, no KL term": {"latent_texels": 4, "latent_size": 4, "kl_weight": 0.0, "free_bits": 0.0},
    "local code, no KL term, code dropout 0.2": {
        "latent_texels": 4,
        "latent_size": 4,
        "kl_weight": 0.0,
        "free_bits": 0.0,
        "code_dropout": 0.2,
    },
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--results", default="results")
    parser.add_argument("--subject", default="s01")
    parser.add_argument("--lite", default="resources/body_models/anny_lite/model.npz")
    parser.add_argument("--sizes", nargs="+", type=int, default=[64, 128, 256])
    parser.add_argument("--channels", nargs="+", type=int, default=[16, 32])
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--relit-naive", action="store_true", help="also evaluate the re-lit naive avatar")
    parser.add_argument("--headroom", action="store_true", help="also measure what the data leaves to learn")
    parser.add_argument("--truth", action="store_true", help="also measure the avatar against the world's truth")
    parser.add_argument(
        "--latent-variants",
        action="store_true",
        help="also train the latent code's variants (VARIANTS) and score their geometry",
    )
    parser.add_argument("--anny", default="resources/body_models/anny/model.npz")
    parser.add_argument("--captures", help="the run's captures sheet (default: the demo's and the avatar benchmark's)")
    arguments = parser.parse_args()
    torch.set_num_threads(2)
    results = Path(arguments.results)
    model = load_body_model(arguments.lite)
    dataset = load_dataset(results / arguments.subject / "avatar_data" / "dataset.npz")
    print("row\tuv_size\tchannels\tsupervision\tms_per_step\tparameters\ttexels\tfeature_values")
    for size in arguments.sizes:
        for channels in arguments.channels:
            settings = AvatarSettings(uv_size=size, channels=channels)
            ms, parameters = _step_time(model, _resized(dataset, size), settings, arguments.steps)
            print(f"step\t{size}\t{channels}\ttexture\t{ms:.1f}\t{parameters}\t{size * size}\t{size * size * 33}")
    actions = _actions(results, arguments.subject, arguments.captures)
    if actions:
        settings = AvatarSettings().for_supervision("image")
        views = training_views(actions, TextureSettings().holdout_views)
        ms, parameters = _step_time(model, _resized(dataset, settings.uv_size), settings, 5, views)
        print(f"step\t{settings.uv_size}\t{settings.channels}\timage\t{ms:.1f}\t{parameters}\t-\t-")
    print("row\tseconds\tdecode_s\tlbs_s\trender_s\tcamera")
    _drive_time(model, dataset, actions)
    print("row\tframes\tmode\tpsnr\tssim\tchamfer_mm")
    folder = results / arguments.subject / "avatar_evaluation"
    views = read_summary(folder, "avatar_views")
    geometry = read_summary(folder, "avatar_geometry")
    for name, (view_rows, geometry_rows) in _subsets(views, geometry).items():
        for mode in ("reconstruction", "driving", "naive", "oracle"):
            v = views[view_rows & (views["mode"] == mode)]
            g = geometry[geometry_rows & (geometry["mode"] == mode)]
            print(f"scores\t{name}\t{mode}\t{v.psnr.mean():.2f}\t{v.ssim.mean():.4f}\t{g.chamfer_mm.mean():.3f}")
    if arguments.relit_naive:
        views, geometry = _relit_naive(results, arguments.subject, arguments.lite, actions, model)
        for name, (view_rows, geometry_rows) in _subsets(views, geometry).items():
            v = views[view_rows & (views["mode"] == "reconstruction")]
            g = geometry[geometry_rows & (geometry["mode"] == "reconstruction")]
            scores = f"{v.psnr.mean():.2f}\t{v.ssim.mean():.4f}\t{g.chamfer_mm.mean():.3f}"
            print(f"relit_naive\t{name}\tnaive, re-lit\t{scores}")
    if arguments.truth:
        print("row\twhat\tframes\tmm")
        for what, frames, mm in _truth_headroom(results, arguments.subject, actions, model, dataset, arguments.anny):
            print(f"truth\t{what}\t{frames}\t{mm:.2f}")
    if arguments.headroom:
        print("row\tpose\tpart\tridge\trms_mm")
        rounds = AvatarSettings().clothed_pose_rounds
        # the default rig (clothed poses, shaded) also gives what a UV map can hold and what the texture leaves
        rigs = {
            "clothed": AvatarRig(model, dataset, shaded=True, refit_pose=True, clothed_pose_rounds=rounds),
            "fitted": AvatarRig(model, dataset, refit_pose=True),
            "angles": AvatarRig(model, dataset),
        }
        for name, rig in rigs.items():
            for part, ridge, rms in _offset_headroom(rig, dataset):
                print(f"headroom\t{name}\t{part}\t{ridge}\t{rms:.2f}")
        print("row\tuv_size\tframes\trms_mm\tleft_mm")
        for size, frames, rms, left in _uv_floor(rigs["clothed"], model, dataset):
            print(f"uv_floor\t{size}\t{frames}\t{rms:.2f}\t{left:.2f}")
        print("row\tframes\tpsnr_uv\tfine_share")
        for frames, psnr, fine in _texture_residual(rigs["clothed"], dataset):
            print(f"texture_residual\t{frames}\t{psnr:.2f}\t{fine:.3f}")
        print("row\tframes\tmode\tpsnr\tssim\tchamfer_mm")
        views, geometry = _relit_naive(results, arguments.subject, arguments.lite, actions, model, ceiling=True)
        for name, (view_rows, geometry_rows) in _subsets(views, geometry).items():
            low_passed = [f"fit geometry at {size}, mean texture re-lit" for size in LOW_PASS_SIZES]
            own = ("fit geometry, mean texture re-lit", "naive geometry, own texture")
            for mode in ("naive", *low_passed, *own, "oracle"):
                v = views[view_rows & (views["mode"] == mode)]
                g = geometry[geometry_rows & (geometry["mode"] == mode)]
                print(f"ceiling\t{name}\t{mode}\t{v.psnr.mean():.2f}\t{v.ssim.mean():.4f}\t{g.chamfer_mm.mean():.3f}")
    if arguments.latent_variants:
        print("row\tvariant\tmode\ttest_mm\ttrain_mm\tactive")
        views = training_views(actions, TextureSettings().holdout_views)
        for variant, overrides in VARIANTS.items():
            scored = _latent_variant(model, arguments.lite, dataset, results, arguments.subject, views, overrides)
            for mode, test_mm, train_mm, active in scored:
                print(f"latent\t{variant}\t{mode}\t{test_mm:.2f}\t{train_mm:.2f}\t{active}")


def _truth_headroom(
    results: Path, subject_name: str, actions: list[dict], model, dataset: AvatarDataset, anny_path: str
) -> list[tuple[str, str, float]]:
    """[(what, frames, mm)] against the synthetic world's truth (`--truth`; reads gt/, as a benchmark may): the RMS per
    vertex of the world's own pose-dependent rest-pose offsets (each frame's true clothed surface un-posed by the body's
    skinning in its true pose, less the garments' rest offsets: the generator's folds, and the loose garments' own
    skinning where `garment_slack` is set) of the test frames about the training frames' mean, the most that any
    geometry driven by the pose can learn; the same for the naive avatar's miss, the fits' rest-pose offsets on the
    rig's body (`_offset_headroom`), for comparison, and the same after the true pose's linear map; and the chamfer
    distance (mm) to the true clothed surface of the naive avatar's posed mesh and of each frame's Lite-D fit, the truth
    moved into the calibrated world by the rigid alignment of the camera centres, on the test and on the training
    frames."""
    from smplxlite.body.lbs import LBS, axis_angle_to_matrix
    from smplxlite.io.cameras import read_cameras_json
    from smplxlite.io.meshes import Mesh, read_mesh
    from smplxlite.mesh import vertex_normals
    from smplxlite.metrics import chamfer
    from smplxlite.scoring import world_alignment
    from smplxlite.synthetic.subjects import BOTTOM, TOP, dress, subject

    body = load_body_model(anny_path)
    person = subject(subject_name)
    lbs = LBS(body, dtype=torch.float64)
    betas = torch.as_tensor(person.betas(body.num_shape)[None])
    rest = lbs(betas=betas)
    vertices = rest.v_shaped[0].numpy()
    joints, normals = body.J_regressor @ vertices, vertex_normals(vertices, body.f)
    garments = dress(body, person, vertices, normals, joints)
    by_action = {a["action"]: a for a in actions}
    rig = AvatarRig.from_settings(model, dataset, AvatarSettings())
    folds, true_rotations, distances = [], [], {"naive": [], "Lite-D fit": []}
    materials = {"the dataset's Lite-D vertices": [], "the naive avatar's vertices": []}
    dressed = vertices + garments.offsets  # the true clothed mesh in the rest pose, where material points are taken
    for row in range(len(dataset.frames)):
        action, frame = by_action[str(dataset.actions[row])], int(dataset.frames[row])
        capture = Path(action["capture"])
        true_body = json.loads((capture / "gt" / "body" / f"{frame:06d}.json").read_text())[0]
        truth = read_mesh(capture / "gt" / "meshes" / f"{frame:06d}.ply")
        rotations = axis_angle_to_matrix(torch.as_tensor(true_body["pose"], dtype=torch.float64))
        output = lbs(
            betas=betas,
            expression=torch.as_tensor(true_body["expression"], dtype=torch.float64),
            pose=rotations[None],
            translation=torch.as_tensor(true_body["translation"], dtype=torch.float64)[None],
        )
        unposed = lbs.inverse(torch.as_tensor(truth.vertices, dtype=torch.float64)[None], output)[0].numpy()
        true_rotations.append(rotations.numpy())
        folds.append(unposed - output.v_shaped[0].numpy() - garments.offsets)  # v_shaped holds the expression
        alignment = world_alignment(
            read_cameras_json(action["cameras"]), read_cameras_json(capture / "gt" / "cameras.json")
        )
        truth.vertices = alignment.to_calibrated(truth.vertices)
        with torch.no_grad():
            naive = rig.posed(rig.template([row]), [row])[0].numpy()
        fit = read_mesh(next((results / subject_name / action["action"] / "lited_textured").glob(f"*/{frame:06d}.obj")))
        for name, mesh in (("naive", Mesh(naive, np.asarray(model.f))), ("Lite-D fit", fit)):
            distances[name].append(chamfer(mesh, truth, samples=20000)["chamfer_mm"])
        for name, points in zip(materials, (rig.target[row].numpy(), naive)):
            materials[name].append(_material_points(points, truth.vertices, truth.faces, dressed, garments.labels))
    folds = np.stack(folds)
    train, test = dataset.rows("train"), dataset.rows("test")
    rms = lambda error: 1000 * float(np.sqrt((error**2).sum(-1).mean()))  # noqa: E731
    rows = [
        ("the world's pose-dependent offsets about the training mean", "test", rms(folds[test] - folds[train].mean(0)))
    ]
    flat = folds.reshape(len(folds), -1)
    for ridge, mm in _linear_map_rms(flat, np.stack(true_rotations), train, test, (0.01, 0.1, 1.0, 10.0)):
        rows.append((f"the same after the true pose's linear map, ridge {ridge:g}", "test", mm))
    rows += [(part, "test", mm) for part, ridge, mm in _offset_headroom(rig, dataset)[:1]]
    # whether the true pose, where the rig's fitted poses do not, predicts the fits' offsets in the rig's poses
    fitted = rig.offsets.numpy().reshape(len(dataset.frames), -1)
    for ridge, mm in _linear_map_rms(fitted, np.stack(true_rotations), train, test, (1.0, 10.0, 100.0)):
        rows.append(
            (f"the fits' offsets in the rig's poses after the true pose's linear map, ridge {ridge:g}", "test", mm)
        )
    # where on the true cloth each vertex lies, frame by frame: its spread over the training frames is the slide
    for name, values in materials.items():
        points, labels = np.stack([v[0] for v in values])[train], values[0][1]
        slide = 1000 * np.linalg.norm(points - np.median(points, 0), axis=-1)
        for part, label in (("shirt", TOP), ("trousers", BOTTOM)):
            for statistic in (50, 90):
                value = float(np.percentile(slide[:, labels == label], statistic))
                rows.append((f"slide of {name} over the true {part}, percentile {statistic}", "train", value))
    for name, values in distances.items():
        for split, selected in (("test", test), ("train", train)):
            rows.append(
                (
                    f"chamfer of the {name} to the true clothed surface",
                    split,
                    float(np.mean(np.array(values)[selected])),
                )
            )
    return rows


def _material_points(points, truth_vertices, truth_faces, truth_rest, labels) -> tuple[np.ndarray, np.ndarray]:
    """((P, 3), (P,)) the material point of each of `points` (P, 3): its closest point on the true clothed mesh
    (vertices, faces) carried to the true mesh's rest pose (`truth_rest`, the dressed rest vertices), metres; and the
    garment label (`labels`, per true vertex) of the nearest corner."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.asarray(truth_vertices, np.float32)), o3d.core.Tensor(np.asarray(truth_faces, np.uint32))
    )
    closest = scene.compute_closest_points(o3d.core.Tensor(np.asarray(points, np.float32)))
    corners = np.asarray(truth_faces)[closest["primitive_ids"].numpy()]
    u, v = closest["primitive_uvs"].numpy().T
    weights = np.stack([1 - u - v, u, v], 1)
    nearest = corners[np.arange(len(corners)), weights.argmax(1)]
    return (truth_rest[corners] * weights[..., None]).sum(1), np.asarray(labels)[nearest]


def _offset_headroom(rig: AvatarRig, dataset: AvatarDataset) -> list[tuple[str, str, float]]:
    """[(part, ridge weight or '-', RMS mm)] of the rest-pose offsets of `rig` (a rig of `dataset`, in its poses)
    about the training mean (`--headroom`)."""
    from smplxlite.body.lbs import axis_angle_to_matrix

    offsets = rig.offsets.numpy().reshape(len(dataset.frames), -1)
    train, test = dataset.rows("train"), dataset.rows("test")
    rms = lambda error: 1000 * float(np.sqrt((error.reshape(len(error), -1, 3) ** 2).sum(-1).mean()))  # noqa: E731
    mean = offsets[train].mean(0)
    deviation = offsets - offsets.mean(0)
    within = np.concatenate(
        [deviation[dataset.actions == a] - deviation[dataset.actions == a].mean(0) for a in np.unique(dataset.actions)]
    )
    # each frame's action mean, so that between and within add up over the frames whatever each action's count
    between = np.stack([deviation[dataset.actions == a].mean(0) for a in dataset.actions])
    rows = [
        ("test about the training mean", "-", rms(offsets[test] - mean)),
        ("every frame, between actions", "-", rms(between)),
        ("every frame, within actions", "-", rms(within)),
    ]
    for ridge, mm in _linear_map_rms(offsets, axis_angle_to_matrix(rig.pose).numpy(), train, test, (1.0, 10.0, 100.0)):
        rows.append(("test after the pose's linear map", f"{ridge:g}", mm))
    # the best any encoder linear in the offsets could pass on: the test offsets projected on the training span
    _, _, directions = np.linalg.svd(offsets[train] - mean, full_matrices=False)
    projected = (offsets[test] - mean) @ directions.T @ directions + mean
    rows.append(("test after projection on the training frames' span", "-", rms(offsets[test] - projected)))
    return rows


LOW_PASS_SIZES = (16, 32, 64)  # the UV maps through which `ceiling` low-passes each frame's own geometry


def _uv_floor(rig: AvatarRig, model, dataset: AvatarDataset, sizes=(16, 32, 64, 128, 256)):
    """[(UV size, frames, RMS mm, RMS mm left)] of each frame's rest-pose offsets about the template (`rig`'s poses),
    and what the best UV map of that size leaves of them (`_best_uv_offsets`, `--headroom`)."""
    rows = []
    for size in sizes:
        layout = _layout_at(rig, model, size)
        for frames in ("test", "train"):
            before, after = [], []
            for row in dataset.rows(frames):
                target = _frame_offsets(rig, row)
                before.append(float((target**2).sum(-1).mean()))
                after.append(float(((_best_uv_offsets(layout, target) - target) ** 2).sum(-1).mean()))
            rows.append((size, frames, 1000 * float(np.sqrt(np.mean(before))), 1000 * float(np.sqrt(np.mean(after)))))
    return rows


def _layout_at(rig: AvatarRig, model, size: int):
    """The UV layout of `size` texels on the rig's rest template, as the rig builds its own at the dataset's size."""
    from smplxlite.avatar.data import UVLayout

    return UVLayout(model, size, (rig.lbs(rig.subject_betas[None]).v_shaped[0] + rig.template_offsets).numpy())


def _frame_offsets(rig: AvatarRig, row: int) -> torch.Tensor:
    """(N, 3) metres: frame `row`'s rest-pose geometry less the template, what the naive geometry misses of it."""
    return (rig.v_shaped[row] + rig.offsets[row] - rig.template(np.array([row]))[0]).detach()


def _best_uv_offsets(layout, target: torch.Tensor, steps: int = 300) -> torch.Tensor:
    """(N, 3) metres: the vertex offsets read back from the UV map of `layout`'s size that comes nearest `target`
    (N, 3) metres, by least squares (Adam, `steps`, in millimetres) through the layout's taps, as the network's
    geometry head is read back at the vertices."""
    target_mm = target * 1000
    uv_map = torch.zeros(1, 3, layout.size, layout.size, requires_grad=True)
    optimiser = torch.optim.Adam([uv_map], lr=1.0)
    with torch.enable_grad():
        for _ in range(steps):
            optimiser.zero_grad()
            loss = ((layout.to_vertices(uv_map)[0] - target_mm) ** 2).sum(-1).mean()
            loss.backward()
            optimiser.step()
    return layout.to_vertices(uv_map.detach())[0] / 1000


def _texture_residual(rig: AvatarRig, dataset: AvatarDataset, sigma: float = 3.0):
    """[(frames, PSNR dB, fine share)] of the re-lit mean texture (`rig` shaded) against each frame's texture inside
    its M_T, at the dataset's UV size, and the share of the residual's energy that a Gaussian of `sigma` texels
    (normalised within M_T) does not keep: detail finer than that (`--headroom`)."""
    from scipy.ndimage import gaussian_filter

    relight = rig.relight(np.arange(rig.count)).numpy()
    mean, textures, masks = rig.mean_texture.numpy(), rig.texture.numpy(), rig.texture_mask.numpy()
    rows = []
    for frames in ("test", "train"):
        squared = count = coarse = 0.0
        for row in dataset.rows(frames):
            mask = masks[row].astype(np.float64)
            residual = (textures[row] - np.clip(mean * relight[row], 0, 1)) * mask[None]
            weight = np.maximum(gaussian_filter(mask, sigma), 1e-3)
            low = np.stack([gaussian_filter(channel, sigma) for channel in residual]) / weight[None] * mask[None]
            squared, count, coarse = squared + (residual**2).sum(), count + 3 * mask.sum(), coarse + (low**2).sum()
        rows.append((frames, float(10 * np.log10(count / squared)), float(1 - coarse / squared)))
    return rows


def _latent_variant(model, lite_path, dataset: AvatarDataset, results: Path, subject: str, views, overrides: dict):
    """[(mode, test mm, train mm, active dimensions)]: the default settings with `overrides` trained on the subject's
    dataset and rig poses (the pipeline's files, in a temporary folder), then the RMS per vertex of the posed avatar
    to each frame's target (the Lite-D fit, aligned when `texture_alignment` is on) for the untrained network (the
    naive geometry), driving (z = 0) and reconstruction (z = mu)."""
    import tempfile

    from smplxlite.avatar.rig import RIG_POSES, RigPoses
    from smplxlite.avatar.train import load_network, train_avatar

    settings = dataclasses.replace(AvatarSettings(), **overrides)
    poses_path = results / subject / "avatar" / RIG_POSES
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder)
        dataset_path = results / subject / "avatar_data" / "dataset.npz"
        train_avatar(dataset_path, lite_path, views, settings, out / "avatar", out / "checkpoints", poses_path)
        rig = AvatarRig.from_settings(model, dataset, settings, poses=RigPoses.load(poses_path))
        network = load_network(out / "avatar" / "model.pt", settings, rig.lbs.v_template.shape[0])
        latent = read_summary(out / "avatar", "avatar_latent")
    active = int(latent[latent.epoch == latent.epoch.max()].active.sum())
    untrained = AvatarCVAE.from_settings(settings).eval()
    rows = []
    for mode, net, encode in (
        ("naive", untrained, False),
        ("driving", network, False),
        ("reconstruction", network, True),
    ):
        rms = {}
        for frames in ("test", "train"):
            squared = []
            with torch.no_grad():
                for row in dataset.rows(frames):
                    code = None if encode else torch.zeros(1, net.code_size)
                    prediction = rig.predict(net, np.array([row]), ANY_CAMERA_CENTRE, z=code)
                    squared.append(float(((prediction.posed - rig.target[[row]]) ** 2).sum(-1).mean()))
            rms[frames] = 1000 * float(np.sqrt(np.mean(squared)))
        rows.append((mode, rms["test"], rms["train"], active if net is network else 0))
    return rows


def _linear_map_rms(
    offsets: np.ndarray, rotations: np.ndarray, train: np.ndarray, test: np.ndarray, ridges: tuple[float, ...]
) -> list[tuple[float, float]]:
    """[(ridge weight, RMS mm)] of the test frames' offsets (F, 3V) after the best linear map from the pose, a ridge
    regression on every joint's R - I but the root's (rotations (F, K, 3, 3)) fitted on the training frames."""
    features = (rotations[:, 1:] - np.eye(3)).reshape(len(offsets), -1)
    centred, mean = features[train] - features[train].mean(0), offsets[train].mean(0)
    rows = []
    for ridge in ridges:
        weights = np.linalg.solve(
            centred.T @ centred + ridge * np.eye(centred.shape[1]), centred.T @ (offsets[train] - mean)
        )
        error = offsets[test] - (features[test] - features[train].mean(0)) @ weights - mean
        rows.append((ridge, 1000 * float(np.sqrt((error.reshape(len(error), -1, 3) ** 2).sum(-1).mean()))))
    return rows


def _subsets(views, geometry) -> dict:
    """{subset: (view rows, geometry rows)}: the test actions, the novel views, the training views."""
    return {
        "test": (views.actions == "test", geometry.actions == "test"),
        "novel_view": ((views.actions == "train") & (views.split == "holdout"), geometry.actions == "train"),
        "train_views": ((views.actions == "train") & (views.split == "train"), geometry.actions == "train"),
    }


def _relit_naive(results: Path, subject: str, lite_path: str, actions: list[dict], model, ceiling: bool = False):
    """The avatar evaluation's tables for an untrained CVAE on a shaded rig: its reconstruction is the naive
    geometry with the re-lit mean texture. ceiling: with two more modes, each frame's Lite-D fit with the re-lit
    mean texture and the naive geometry with the frame's own Lite-D texture (`--headroom`)."""
    import tempfile
    from unittest import mock

    import smplxlite.avatar.evaluate as evaluation
    from smplxlite.avatar.evaluate import EvaluationAction, evaluate_avatar

    modes = evaluation._mode_meshes

    layouts = {}

    def with_ceiling(rig, network, row, centres, mean_full, oracle, seed):
        meshes = modes(rig, network, row, centres, mean_full, oracle, seed)
        relit, own = meshes["reconstruction"][1], meshes["oracle"][1]
        meshes["fit geometry, mean texture re-lit"] = (rig.target[row].cpu().numpy(), relit)
        meshes["naive geometry, own texture"] = (meshes["naive"][0], own)
        template, target = rig.template([row])[0], _frame_offsets(rig, row)
        for size in LOW_PASS_SIZES:
            if size not in layouts:
                layouts[size] = _layout_at(rig, model, size)
            with torch.no_grad():
                posed = rig.posed((template + _best_uv_offsets(layouts[size], target))[None], [row])[0]
            meshes[f"fit geometry at {size}, mean texture re-lit"] = (posed.cpu().numpy(), relit)
        return meshes

    settings = AvatarSettings(shading=True)
    network = AvatarCVAE.from_settings(settings)
    data = results / subject / "avatar_data"
    evaluation_actions = [
        EvaluationAction(
            a["action"],
            a["split"],
            a["capture"],
            a["cameras"],
            a["segmentation"],
            sorted(str(p) for p in (results / subject / a["action"] / "lited_textured").iterdir()),
        )
        for a in actions
    ]
    with (
        tempfile.TemporaryDirectory() as temporary,
        mock.patch.object(evaluation, "_mode_meshes", with_ceiling if ceiling else modes),
    ):
        (Path(temporary) / "avatar").mkdir()
        saved = {"network": network.state_dict(), "sizes": network.sizes(), "num_vertices": model.num_vertices}
        torch.save(saved, Path(temporary) / "avatar" / "model.pt")
        return evaluate_avatar(
            data / "dataset.npz",
            Path(temporary) / "avatar",
            lite_path,
            evaluation_actions,
            tuple(TextureSettings().holdout_views),
            settings,
            Path(temporary) / "evaluation",
        )


def _step_time(model, dataset: AvatarDataset, settings: AvatarSettings, steps: int, views=None) -> tuple[float, int]:
    rig = AvatarRig.from_settings(model, dataset, settings)
    network = AvatarCVAE.from_settings(settings)
    optimiser = torch.optim.AdamW(network.parameters(), lr=settings.learning_rate)
    image_terms = ImageTerms(rig, views, sorted(views.cameras)) if views is not None else None
    train = dataset.rows("train")
    times = []
    for step in range(steps + 3):
        started = time.perf_counter()
        index = train[step % len(train) : step % len(train) + 1]
        generator = torch.Generator().manual_seed(step)
        loss, _ = step_loss(
            rig, network, settings, step, index, np.array([0]), ANY_CAMERA_CENTRE, generator, image_terms
        )
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        times.append(time.perf_counter() - started)
    return 1000 * float(np.median(times[3:])), sum(p.numel() for p in network.parameters())


def _drive_time(model, dataset: AvatarDataset, actions) -> None:
    from smplxlite.io.cameras import read_cameras_json

    settings = AvatarSettings()
    rig = AvatarRig.from_settings(model, dataset, settings)
    network = AvatarCVAE.from_settings(settings).eval()
    cameras = read_cameras_json(actions[0]["cameras"]) if actions else None
    name = next(iter(cameras)) if cameras else None
    camera = cameras[name]
    centre = torch.as_tensor(camera.centre[None], dtype=torch.float32)
    row = int(dataset.rows("test")[0]) if len(dataset.rows("test")) else 0
    timings = []
    for _ in range(5):
        with torch.no_grad():
            started = time.perf_counter()
            z = torch.zeros(1, network.code_size)
            geometry, hidden = network.decode(z, rig.condition([row]))
            residual = network.texture(hidden, rig.view([row], centre))
            decoded = time.perf_counter()
            rest = rig.template([row]) + rig.layout.to_vertices(geometry) / 100.0
            posed = rig.posed(rest, [row])
            posed_at = time.perf_counter()
            texture = (rig.mean_texture * rig.relight([row]) + residual)[0].permute(1, 2, 0)
            mesh = TexturedMesh(posed[0], rig.faces, rig.uvs, rig.uv_faces, texture)
            render([mesh], camera, UNLIT)
            done = time.perf_counter()
        timings.append((done - started, decoded - started, posed_at - decoded, done - posed_at))
    total, decode, lbs, shade = np.median(np.array(timings), axis=0)
    print(f"drive\t{total:.3f}\t{decode:.3f}\t{lbs:.3f}\t{shade:.3f}\t{name} {camera.width}x{camera.height}")


def _resized(dataset: AvatarDataset, size: int) -> AvatarDataset:
    """The dataset's UV maps at `size` (step timing at other UV sizes than the pipeline's)."""
    import cv2

    if dataset.uv_size == size:
        return dataset

    def resize(image, interpolation=cv2.INTER_LINEAR):
        return cv2.resize(np.asarray(image, np.float32), (size, size), interpolation=interpolation)

    return dataclasses.replace(
        dataset,
        texture=np.stack([resize(t) for t in dataset.texture]).astype(np.uint8),
        seen=np.stack([resize(s, cv2.INTER_NEAREST) > 0.5 for s in dataset.seen]),
        mean_texture=resize(dataset.mean_texture),
        uv_mask=resize(dataset.uv_mask, cv2.INTER_NEAREST) > 0.5,
    )


def _actions(results: Path, subject: str, captures: str | None = None) -> list[dict]:
    """The per-action dicts of the avatar rules for the subject's actions that have results, from the run's captures
    sheet `captures`, or by default from the demo's and the avatar benchmark's."""
    if captures:
        sheet = pd.read_csv(captures, sep="\t", dtype=str)
    else:
        sheet = pd.read_csv("config/captures.tsv", sep="\t", dtype=str)
        for candidate in ("config/avatar_benchmark/captures.tsv",):
            if Path(candidate).is_file():
                sheet = pd.concat([sheet, pd.read_csv(candidate, sep="\t", dtype=str)])
    actions = []
    for row in sheet[sheet.subject == subject].itertuples():
        folder = results / subject / row.action
        if not folder.is_dir():
            continue
        calibration = "_".join(Path(row.calibration).parts[-2:])
        actions.append(
            {
                "action": row.action,
                "split": row.split,
                "capture": row.capture,
                "cameras": str(results / "calibration" / calibration / "cameras.json"),
                "segmentation": sorted(str(p) for p in (folder / "segmentation").iterdir()),
            }
        )
    return actions


if __name__ == "__main__":
    main()
