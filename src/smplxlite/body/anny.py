"""Converter from the open `anny` body model (Apache-2.0, MakeHuman based) to the body model file of
docs/architecture.md.

anny's rest mesh is a linear function of blendshape coefficients, which are themselves a piecewise-linear function of
six phenotypes in [0, 1] (gender, age, muscle, weight, height, proportions). The converted model keeps what SMPL-X's
linear blend skinning can express:

- v_template: anny's rest mesh at the neutral phenotype (all 0.5), in the SMPL-X frame (y up, facing +z, the body's
  left at +x; anny itself is z up and faces -y), metres.
- shapedirs (N, 3, 6): one component per phenotype with betas = 2 (phenotype - 0.5), so that betas in [-1, 1] span
  anny's range; the least-squares linearisation of anny over random phenotypes (its error is measured and reported).
- exprdirs (N, 3, E): anny's facial actions (ARKit-like blendshapes, 0 to 1), unchanged since they are linear.
- J_regressor (K, N): reproduces anny's rest bone heads for every phenotype and facial action (see
  `fit_joint_regressor`); weights, parents and joint names from anny's rig; no pose correctives (P = 0).
- keypoint_regressor and regions from `smplxlite.body.anny_landmarks`.
"""

from __future__ import annotations

import json
import logging
import os
import time
from dataclasses import dataclass

import numpy as np

from smplxlite.body.anny_landmarks import anny_keypoint_regressor, anny_regions
from smplxlite.body.keypoints import KEYPOINT_NAMES
from smplxlite.body.model import BodyModel, save_body_model
from smplxlite.io.atomic import write_text_atomic
from smplxlite.settings import config_values, schema_defaults, schema_settings

log = logging.getLogger(__name__)

# Rows map anny's axes (z up, facing -y) to the body frame (y up, facing +z); x points to the body's left in both.
ANNY_TO_BODY = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
PHENOTYPES = ("gender", "age", "muscle", "weight", "height", "proportions")
# anny's age 0 is a newborn, 0.1875 a child, 0.5 a young adult and 1 an old adult: the default range keeps adults,
# whom a capture studio records and whom one linear shape space can describe to a few millimetres.
DEFAULT_PHENOTYPE_RANGE = {
    name: tuple(bounds) for name, bounds in schema_defaults("body_model/anny")["phenotype_range"].items()
}


@schema_settings("body_model/anny")
class AnnyConversionSettings:
    """How the anny model is converted (config section body_model.anny; every key is in config/README.md).

    phenotype_range: {phenotype: (low, high)} of the bodies the shape space is built for; shape_phenotypes: random
    phenotypes in that range the shape space is fitted on, with as many again held out to measure its error;
    residual_shape_components: principal components added to the 6 linear ones; regressor_phenotypes: random
    phenotypes over anny's whole range (half of them with random facial actions) the joint regressor is fitted on;
    held_out_phenotypes: as many, drawn anew, on which it is checked; regressor_support, regressor_locality (metres),
    regressor_ridge: see `fit_joint_regressor`; max_expressions: facial actions kept; visibility_directions: ray
    directions of the region labelling; seed: random seed of every sample.
    """

    phenotype_range: dict[str, tuple[float, float]]
    shape_phenotypes: int
    residual_shape_components: int
    regressor_phenotypes: int
    held_out_phenotypes: int
    regressor_support: int
    regressor_locality: float
    regressor_ridge: float
    max_expressions: int
    visibility_directions: int
    seed: int

    @classmethod
    def from_config(cls, section: dict, seed: int = 0) -> "AnnyConversionSettings":
        """Settings from the validated config section `body_model.anny`; phenotypes that `phenotype_range` leaves
        out keep their default range."""
        values = config_values(section)
        ranges = {**DEFAULT_PHENOTYPE_RANGE, **values.pop("phenotype_range", {})}
        return cls(phenotype_range=ranges, seed=seed, **values)

    def __post_init__(self):
        for name, (low, high) in self.phenotype_range.items():
            if name not in PHENOTYPES or not 0.0 <= low < high <= 1.0:
                raise ValueError(
                    f"body_model.anny.phenotype_range: '{name}' must be a phenotype with 0 <= low < high <= 1"
                )


@dataclass
class AnnyArrays:
    """What the conversion reads from anny, in the body frame, float64. S phenotype and E facial-action blendshapes.

    template: (N, 3) anny's template mesh; phenotype_blendshapes: (S, N, 3); facial_blendshapes: (E, N, 3);
    template_heads: (K, 3) and phenotype_head_blendshapes: (S, K, 3), facial_head_blendshapes: (E, K, 3) the same
    for the bone heads; faces (F, 3); vt (T, 2), ft (F, 3); weights (N, K); parents (K,); bone_names (K,);
    facial_action_names (E,); face_labels (F,) anny's segmentation label of each face ('' where none);
    coco_regressor: {name: (N,) weights} of anny's COCO keypoints.
    """

    template: np.ndarray
    phenotype_blendshapes: np.ndarray
    facial_blendshapes: np.ndarray
    template_heads: np.ndarray
    phenotype_head_blendshapes: np.ndarray
    facial_head_blendshapes: np.ndarray
    faces: np.ndarray
    vt: np.ndarray
    ft: np.ndarray
    weights: np.ndarray
    parents: np.ndarray
    bone_names: tuple[str, ...]
    facial_action_names: tuple[str, ...]
    face_labels: np.ndarray
    coco_regressor: dict[str, np.ndarray]


class AnnyRest:
    """anny's own rest mesh and bone heads for given phenotypes and facial actions, in the body frame.

    Wraps the anny torch model; `__call__(phenotypes (B, 6) in [0, 1], facial (B, E) or None)` returns
    (vertices (B, N, 3), heads (B, K, 3)) in metres, float64.
    """

    def __init__(self, model):
        self.model = model

    def __call__(self, phenotypes: np.ndarray, facial: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        import torch

        phenotypes = torch.as_tensor(np.atleast_2d(phenotypes), dtype=torch.float64)
        facial_actions = None if facial is None else torch.as_tensor(np.atleast_2d(facial), dtype=torch.float64)
        with torch.no_grad():
            output = self.model(phenotype_kwargs=phenotypes, facial_actions=facial_actions)
        vertices = output["rest_vertices"].numpy() @ ANNY_TO_BODY.T
        heads = output["rest_bone_heads"].numpy() @ ANNY_TO_BODY.T
        return np.broadcast_to(vertices, (len(phenotypes), *vertices.shape[1:])), np.broadcast_to(
            heads, (len(phenotypes), *heads.shape[1:])
        )

    def posed(self, phenotypes: np.ndarray, delta_rotations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pose anny with bone rotations in its default (local) parameterisation.

        phenotypes: (6,); delta_rotations: (B, K, 3, 3). Returns (vertices (B, N, 3), transforms (B, K, 4, 4)), the
        rigid transforms from rest to posed of each bone, both in the body frame."""
        import torch

        batch, bones = delta_rotations.shape[:2]
        deltas = np.tile(np.eye(4), (batch, bones, 1, 1))
        deltas[..., :3, :3] = delta_rotations
        phenotypes = torch.as_tensor(np.tile(phenotypes, (batch, 1)), dtype=torch.float64)
        with torch.no_grad():
            output = self.model(pose_parameters=torch.as_tensor(deltas), phenotype_kwargs=phenotypes)
        transforms = output["bone_poses"] @ torch.linalg.inv(output["rest_bone_poses"])
        change = np.eye(4)
        change[:3, :3] = ANNY_TO_BODY
        return output["vertices"].numpy() @ ANNY_TO_BODY.T, change @ transforms.numpy() @ change.T


def load_anny():
    """anny's default full-body model with its facial actions, skinned by linear blend skinning (float64).

    The first call builds anny's cache (about a minute); later calls load it in well under a second."""
    import anny

    return anny.Anny(facial_actions="all", skinning_method="lbs")


def read_anny(model) -> AnnyArrays:
    """Pull the arrays of the conversion out of an anny model, rotated into the body frame."""
    import anny
    import torch
    import yaml
    from anny.face_segmentation import get_face_segmentation_mask
    from anny.skinning.skinning import dense_bone_weights

    labels = list(model.blendshape_labels)
    facial = np.array([label.startswith("facial_action:") for label in labels])
    facial_names = tuple(label.split(":", 1)[1] for label in labels if label.startswith("facial_action:"))
    if tuple(model.phenotype_labels) != PHENOTYPES:
        raise ValueError(f"anny's phenotypes are {model.phenotype_labels}, expected {PHENOTYPES}")
    rotate = lambda array: array.detach().double().numpy() @ ANNY_TO_BODY.T  # noqa: E731
    blendshapes, head_blendshapes = rotate(model.blendshapes), rotate(model.bone_heads_blendshapes)
    segmentation = anny.paths.get_anny_root_dir() / "data/segmentation/body_parts_segmentation.yaml"
    face_labels = np.full(len(model.faces), "", dtype=object)
    for name in yaml.safe_load(segmentation.read_text())["colors"]:
        face_labels[np.asarray(get_face_segmentation_mask(model, [name]), dtype=bool)] = name
    coco = anny.KeypointsRegressor.coco(model)
    bones = len(model.bone_labels)
    return AnnyArrays(
        template=rotate(model.template_vertices),
        phenotype_blendshapes=blendshapes[~facial],
        facial_blendshapes=blendshapes[facial],
        template_heads=rotate(model.template_bone_heads),
        phenotype_head_blendshapes=head_blendshapes[~facial],
        facial_head_blendshapes=head_blendshapes[facial],
        faces=model.faces.numpy().astype(np.int64),
        vt=model.texture_coordinates.double().numpy(),
        ft=model.face_texture_coordinate_indices.numpy().astype(np.int64),
        weights=dense_bone_weights(model.vertex_bone_weights, model.vertex_bone_indices, bones).double().numpy(),
        parents=np.array(model.bone_parents, dtype=np.int64),
        bone_names=tuple(model.bone_labels),
        facial_action_names=facial_names,
        face_labels=face_labels.astype(str),
        coco_regressor={
            label: weights.double().numpy()
            for label, weights in zip(coco.labels, torch.unbind(coco.regression_weights))
        },
    )


def sample_phenotypes(
    rng: np.random.Generator, count: int, phenotype_range: dict[str, tuple[float, float]] | None = None
) -> np.ndarray:
    """(count, 6) phenotypes drawn uniformly from phenotype_range (None: anny's whole range [0, 1])."""
    bounds = np.array([(phenotype_range or {}).get(name, (0.0, 1.0)) for name in PHENOTYPES])
    return bounds[:, 0] + rng.random((count, len(PHENOTYPES))) * (bounds[:, 1] - bounds[:, 0])


def phenotypes_to_betas(phenotypes: np.ndarray) -> np.ndarray:
    """(..., 6) anny phenotypes in [0, 1] -> (..., 6) betas of the converted model, 2 (phenotype - 0.5)."""
    return 2.0 * (np.asarray(phenotypes) - 0.5)


def linearise_shape(
    rest: AnnyRest, neutral: np.ndarray, phenotypes: np.ndarray, residual_components: int
) -> np.ndarray:
    """Shape components (N, 3, 6 + R) of anny around its neutral body, from rest meshes at `phenotypes` (S, 6).

    The first 6 are the least-squares linearisation, betas[:6] = 2 (phenotype - 0.5): the shapedirs minimising
    sum_s |neutral + shapedirs betas_s - anny(p_s)|^2. anny's blendshape weights are products of phenotype weights,
    which no linear map reproduces; the next R are the principal components of what the linearisation misses over
    the samples, scaled so that their coefficients have unit standard deviation over them (as SMPL's betas)."""
    vertices, _ = rest(phenotypes)
    offsets = (vertices - neutral).reshape(len(phenotypes), -1)
    betas = phenotypes_to_betas(phenotypes)
    linear, *_ = np.linalg.lstsq(betas, offsets, rcond=None)
    residual = offsets - betas @ linear
    _, singular, directions = np.linalg.svd(residual, full_matrices=False)
    scaled = directions[:residual_components] * (singular[:residual_components, None] / np.sqrt(len(phenotypes)))
    return np.concatenate([linear, scaled]).T.reshape(len(neutral), 3, -1)


def shape_betas(neutral: np.ndarray, shapedirs: np.ndarray, vertices: np.ndarray, phenotypes: np.ndarray) -> np.ndarray:
    """Betas (S, 6 + R) of the converted model closest to anny's rest meshes `vertices` (S, N, 3) at `phenotypes`
    (S, 6): the first 6 are 2 (phenotype - 0.5), the rest the least-squares fit of what those leave over."""
    linear = phenotypes_to_betas(phenotypes)
    basis = shapedirs.reshape(-1, shapedirs.shape[2])
    residual = (vertices - neutral).reshape(len(vertices), -1) - linear @ basis[:, :6].T
    if basis.shape[1] == 6:
        return linear
    extra, *_ = np.linalg.lstsq(basis[:, 6:], residual.T, rcond=None)
    return np.concatenate([linear, extra.T], axis=1)


def linearisation_error(rest: AnnyRest, neutral: np.ndarray, shapedirs: np.ndarray, phenotypes: np.ndarray) -> dict:
    """Per-vertex distance (mm) between anny's rest meshes at `phenotypes` (S, 6) and the converted shape space:
    'linear' with betas[:6] from the phenotypes alone (the others zero), 'full' with all betas fitted to each mesh
    (`shape_betas`). Each: mean, median, 95th percentile and max over vertices and samples."""
    vertices, _ = rest(phenotypes)
    betas = shape_betas(neutral, shapedirs, vertices, phenotypes)
    report = {"samples": len(phenotypes)}
    for name, used in (("linear", 6), ("full", shapedirs.shape[2])):
        model = neutral + np.einsum("nci,si->snc", shapedirs[:, :, :used], betas[:, :used])
        error = np.linalg.norm(vertices - model, axis=2) * 1000.0
        report[name] = {
            "mean_mm": float(error.mean()),
            "median_mm": float(np.median(error)),
            "p95_mm": float(np.percentile(error, 95)),
            "max_mm": float(error.max()),
        }
    return report


def fit_joint_regressor(
    rest: AnnyRest,
    neutral: np.ndarray,
    phenotypes: np.ndarray,
    facial: np.ndarray,
    support: int = 1200,
    locality: float = 0.05,
    ridge: float = 1e-9,
) -> np.ndarray:
    """J_regressor (K, N) mapping anny's rest meshes to its rest bone heads, fitted on `phenotypes` (S, 6) with
    facial actions `facial` (S, E).

    MakeHuman places bone heads at means of helper vertices that the mesh does not keep, so the row must be learnt.
    Each row is a ridge fit over the `support` vertices nearest to the neutral head: it minimises
    sum_s |w V_s - h_s|^2 + ridge * tr(V^T V) / support * sum_n (1 + (d_n / locality)^2) w_n^2 subject to
    sum(w) = 1 (so a translated body translates its joints), with d_n the distance (metres) of vertex n from the head
    beyond that of the nearest vertex: bones deep inside the body (spine, hips) draw on a wide support at no cost."""
    from scipy.spatial import cKDTree

    vertices, heads = rest(phenotypes, facial)
    neutral_heads = heads.mean(axis=0)
    support = min(support, len(neutral))
    _, nearest = cKDTree(neutral).query(neutral_heads, k=support)
    regressor = np.zeros((len(neutral_heads), len(neutral)))
    for bone, ids in enumerate(nearest):
        design = vertices[:, ids, :].transpose(0, 2, 1).reshape(-1, support)
        target = heads[:, bone, :].reshape(-1)
        distance = np.linalg.norm(neutral[ids] - neutral_heads[bone], axis=1)
        penalty = 1.0 + ((distance - distance.min()) / locality) ** 2
        normal = design.T @ design
        scale = np.trace(normal) / support
        unity = 1e3 * scale  # weight of the sum(w) = 1 row, enough to hold it to 1e-9
        normal += ridge * scale * np.diag(penalty) + unity
        regressor[bone, ids] = np.linalg.solve(normal, design.T @ target + unity)
    return regressor


def joint_regressor_error(rest: AnnyRest, regressor: np.ndarray, phenotypes: np.ndarray, facial: np.ndarray) -> dict:
    """Distance (mm) between J_regressor applied to anny's rest mesh and anny's rest bone heads, over phenotypes
    (S, 6) with facial actions (S, E): median and max over bones and samples, and the worst bone by name index."""
    vertices, heads = rest(phenotypes, facial)
    error = np.linalg.norm(np.einsum("kn,snc->skc", regressor, vertices) - heads, axis=2) * 1000.0
    return {
        "median_mm": float(np.median(error)),
        "max_mm": float(error.max()),
        "worst_bone": int(np.argmax(error.max(axis=0))),
        "samples": len(phenotypes),
    }


def posing_error(
    rest: AnnyRest, body: BodyModel, rng: np.random.Generator, count: int = 4, angle: float = 0.5
) -> float:
    """Max distance (mm) between anny posed by random bone rotations (up to `angle` radians) at the neutral phenotype
    and the converted model posed by SMPL-X linear blend skinning with the same bone transforms."""
    import torch
    from scipy.spatial.transform import Rotation

    from smplxlite.body.lbs import LBS

    bones = body.num_joints
    deltas = Rotation.from_rotvec((rng.random((count * bones, 3)) - 0.5) * 2.0 * angle / np.sqrt(3.0)).as_matrix()
    anny_vertices, transforms = rest.posed(np.full(len(PHENOTYPES), 0.5), deltas.reshape(count, bones, 3, 3))
    world = transforms[..., :3, :3]
    local = world.copy()
    local[:, 1:] = np.einsum("bkji,bkjl->bkil", world[:, body.parents[1:]], world[:, 1:])
    root_joint = body.J_regressor[0] @ body.v_template
    translation = transforms[:, 0, :3, 3] + np.einsum("bij,j->bi", world[:, 0], root_joint) - root_joint
    lbs = LBS(body, dtype=torch.float64)
    output = lbs(pose=torch.as_tensor(local), translation=torch.as_tensor(translation))
    return float(np.linalg.norm(output.vertices.numpy() - anny_vertices, axis=2).max() * 1000.0)


def convert_anny(settings: AnnyConversionSettings, model=None) -> tuple[BodyModel, dict]:
    """Convert anny to a body model; returns it with a report of the checks (JSON-ready dict)."""
    import anny

    started = time.perf_counter()
    model = load_anny() if model is None else model
    rest = AnnyRest(model)
    arrays = read_anny(model)
    rng = np.random.default_rng(settings.seed)
    log.info(
        "anny %s: %d vertices, %d faces, %d bones, %d facial actions",
        anny.__version__,
        len(arrays.template),
        len(arrays.faces),
        len(arrays.bone_names),
        len(arrays.facial_action_names),
    )
    neutral, _ = rest(np.full((1, len(PHENOTYPES)), 0.5))
    neutral = np.array(neutral[0])

    fit_samples = sample_phenotypes(rng, settings.shape_phenotypes, settings.phenotype_range)
    shapedirs = linearise_shape(rest, neutral, fit_samples, settings.residual_shape_components)
    held_out_shapes = sample_phenotypes(rng, settings.shape_phenotypes, settings.phenotype_range)
    shape_space = linearisation_error(rest, neutral, shapedirs, held_out_shapes)
    log.info(
        "shape space fitted on %d phenotypes; held-out vertex error: linear (6 components) mean %.2f mm, "
        "max %.2f mm; with %d components mean %.3f mm, max %.3f mm",
        len(fit_samples),
        shape_space["linear"]["mean_mm"],
        shape_space["linear"]["max_mm"],
        shapedirs.shape[2],
        shape_space["full"]["mean_mm"],
        shape_space["full"]["max_mm"],
    )

    facial_count = len(arrays.facial_action_names)
    fit_phenotypes = sample_phenotypes(rng, settings.regressor_phenotypes)
    fit_facial = rng.random((settings.regressor_phenotypes, facial_count)) * (
        rng.random((settings.regressor_phenotypes, 1)) < 0.5
    )
    regressor = fit_joint_regressor(
        rest,
        neutral,
        fit_phenotypes,
        fit_facial,
        settings.regressor_support,
        settings.regressor_locality,
        settings.regressor_ridge,
    )
    held_out = sample_phenotypes(rng, settings.held_out_phenotypes)
    held_out_facial = rng.random((settings.held_out_phenotypes, facial_count))
    joints = joint_regressor_error(rest, regressor, held_out, held_out_facial)
    joints["worst_bone"] = arrays.bone_names[joints["worst_bone"]]
    log.info(
        "joint regressor on %d held-out phenotypes: median %.4f mm, max %.4f mm (%s)",
        joints["samples"],
        joints["median_mm"],
        joints["max_mm"],
        joints["worst_bone"],
    )

    expressions = min(settings.max_expressions, len(arrays.facial_action_names))
    regions, region_names = anny_regions(arrays, neutral, settings.visibility_directions)
    keypoints = anny_keypoint_regressor(arrays, neutral, regressor @ neutral, regions)
    body = BodyModel(
        v_template=neutral,
        f=arrays.faces,
        shapedirs=shapedirs,
        exprdirs=arrays.facial_blendshapes[:expressions].transpose(1, 2, 0),
        posedirs=np.zeros((0, 3 * len(neutral))),
        J_regressor=regressor,
        parents=arrays.parents,
        weights=arrays.weights,
        vt=arrays.vt,
        ft=arrays.ft,
        keypoint_regressor=keypoints,
        joint_names=np.array(arrays.bone_names),
        keypoint_names=np.array(KEYPOINT_NAMES),
        regions=regions,
        region_names=region_names,
        meta={
            "source": f"anny {anny.__version__}",
            "licence": "Apache-2.0 (anny, NAVER Corp.; MakeHuman assets CC0)",
            "frame": "y up, facing +z, body's left at +x, metres",
            "shape_components": [f"2 * ({name} - 0.5)" for name in PHENOTYPES]
            + [f"residual principal component {k}" for k in range(settings.residual_shape_components)],
            "expression_components": list(arrays.facial_action_names[:expressions]),
        },
    )
    posing = posing_error(rest, body, rng)
    log.info("posing check: converted model and anny differ by at most %.5f mm", posing)
    counts = {str(name): int(np.sum(regions == k)) for k, name in enumerate(region_names)}
    report = {
        "source": body.meta["source"],
        "vertices": body.num_vertices,
        "faces": len(body.f),
        "joints": body.num_joints,
        "shape_components": body.num_shape,
        "expression_components": body.num_expression,
        "phenotype_range": {name: list(bounds) for name, bounds in settings.phenotype_range.items()},
        "shape_space": shape_space,
        "joint_regressor": {
            "held_out_median_mm": joints["median_mm"],
            "held_out_max_mm": joints["max_mm"],
            "worst_bone": joints["worst_bone"],
            "held_out_phenotypes": joints["samples"],
            "max_row_l1": float(np.abs(regressor).sum(axis=1).max()),
        },
        "posing_max_mm": posing,
        "region_vertices": counts,
        "seconds": time.perf_counter() - started,
    }
    return body, report


def convert_anny_to_file(
    settings: AnnyConversionSettings, model_path: str | os.PathLike, report_path: str | os.PathLike
) -> dict:
    """Convert anny and write the body model file and its conversion report (JSON), each atomically."""
    body, report = convert_anny(settings)
    save_body_model(model_path, body)
    write_text_atomic(report_path, json.dumps(report, indent=2) + "\n")
    log.info("wrote %s and %s in %.1f s", model_path, report_path, report["seconds"])
    return report
