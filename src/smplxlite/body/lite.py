"""The SMPLX-Lite transfer (stage 9, docs/architecture.md; App. B of the paper): a body model made fit for vertex
fitting.

1. Remove the vertices of the configured regions (eyeballs, mouth cavity, nostrils, toe seams, ...: the model's
   `regions`, or, for a model without labels, the vertices hidden from every direction).
2. Close each opening by connecting its boundary vertices (no new vertices): the triangulation of the boundary
   polygon with the least area (dynamic programming over the polygon, as in Liepa's hole filling), never reusing an
   edge the mesh already has, so that the surface stays manifold.
3. Flatten the closed regions: constrained Laplacian smoothing of the boundary vertices and `flatten_rings` rings
   around them (each moved to the mean of its neighbours, everything else fixed), so that no deep depression stays.
4. Repeat deletion, re-meshing and flattening for `rounds` rounds where faces of the patched regions came out
   distorted (smallest angle below `min_angle`) or vertices clustered (edges shorter than `min_edge` of the source's
   edges there): a patched vertex of each such face is deleted and its opening closed again.

Then the model's arrays follow, as App. B describes: S, E, P and W row by row from the nearest source vertex of each
Lite vertex; J (and the vertex part of the keypoint regressor) by reverse nearest-neighbour aggregation: every
source vertex hands its column to its nearest Lite vertex, so that no joint loses regression weight (rows sum as
in the source). Each J row then takes the smallest change on its own support that makes the joints equal the
source's over the whole shape and expression space (`_matched_joint_regressor`). UVs of kept vertices are kept; new
faces take the UV of a wedge of each of their vertices.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sparse
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from smplxlite.body.model import BodyModel
from smplxlite.errors import SmplxliteError
from smplxlite.mesh import adjacency, boundary_edges, face_neighbours, grow, half_edges, harmonic
from smplxlite.settings import schema_settings

log = logging.getLogger(__name__)


class LiteError(SmplxliteError):
    """The transfer cannot proceed; the message says why."""


@schema_settings("lite")
class LiteSettings:
    """regions: region names whose vertices go; hidden_directions: rays per vertex when a model has no region
    labels (its hidden vertices go instead); flatten_rings: rings of kept vertices around each closed opening that
    flatten with it; rounds: deletion / re-meshing / flattening rounds; min_angle: degrees, the smallest angle a
    face of a patched region may have; min_edge: the shortest edge there, as a fraction of the source's mean edge
    length at its corners;
    min_component: components with fewer vertices (fraction of the mesh) are dropped as islands."""

    regions: tuple[str, ...]
    hidden_directions: int
    flatten_rings: int
    rounds: int
    min_angle: float
    min_edge: float
    min_component: float


@dataclass
class LiteReport:
    """What the transfer did: vertices and faces before and after, per-round deletions and fills."""

    source_vertices: int
    source_faces: int
    removed_by_region: dict
    rounds: list
    vertices: int = 0
    faces: int = 0

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def lite_model(model: BodyModel, settings: LiteSettings = LiteSettings()) -> tuple[BodyModel, LiteReport]:
    """The Lite model of `model` (same file format) and a report of the transfer."""
    remove, by_region = _vertices_to_remove(model, settings)
    report = LiteReport(model.num_vertices, len(model.f), by_region, [])
    source_boundary = _boundary_edges(model.f)
    vertices = np.asarray(model.v_template, dtype=np.float64).copy()
    faces = np.asarray(model.f, dtype=np.int64)
    alive = ~remove
    scale = _vertex_edge_scale(vertices, faces)
    patched = np.zeros(len(vertices), dtype=bool)  # boundary vertices of an opening, in any round
    changed = np.zeros(len(vertices), dtype=bool)  # patched or flattened
    new_faces = np.zeros((0, 3), dtype=np.int64)
    for round_index in range(settings.rounds + 1):
        alive = _manifold_boundary(faces, alive, len(vertices))
        alive = _drop_islands(faces, alive, len(vertices), settings.min_component)
        kept = faces[alive[faces].all(1)]
        loops = _boundary_loops(kept, source_boundary)
        fills = [_fill(loop, vertices, kept) for loop in loops]
        filled = np.concatenate([kept, *fills]) if fills else kept
        loop_vertices = np.unique(np.concatenate(loops)) if loops else np.zeros(0, dtype=np.int64)
        patched[loop_vertices] = True
        neighbours = adjacency(filled, len(vertices))
        seeds = np.zeros(len(vertices), dtype=bool)
        seeds[loop_vertices] = True
        free = grow(seeds, neighbours, settings.flatten_rings) & alive
        vertices = harmonic(vertices, neighbours, free)
        faces = filled
        new_faces = np.concatenate([new_faces, *fills]) if fills else new_faces
        changed |= patched | free
        bad = _bad_faces(
            vertices, faces[alive[faces].all(1)], changed & alive, settings.min_angle, settings.min_edge * scale
        )
        report.rounds.append(
            {
                "round": round_index,
                "openings": len(loops),
                "filled_faces": int(sum(len(f) for f in fills)),
                "flattened_vertices": int(free.sum()),
                "distorted_faces": int(len(bad)),
            }
        )
        log.info(
            "lite round %d: %d openings closed with %d faces, %d vertices flattened, %d distorted faces",
            round_index,
            len(loops),
            sum(len(f) for f in fills),
            free.sum(),
            len(bad),
        )
        if not len(bad) or round_index == settings.rounds:
            break
        alive = alive & ~_vertices_of_bad_faces(vertices, faces[alive[faces].all(1)][bad], changed)
    used = np.zeros(len(vertices), dtype=bool)
    used[faces.ravel()] = True
    index = np.full(len(vertices), -1, dtype=np.int64)
    index[used] = np.arange(used.sum())
    lite = _transfer(model, vertices[used], index[faces], np.flatnonzero(used), _new_face_mask(faces, new_faces))
    report.vertices, report.faces = lite.num_vertices, len(lite.f)
    return lite, report


# -- which vertices go ------------------------------------------------------------------------------------------


def _vertices_to_remove(model: BodyModel, settings: LiteSettings) -> tuple[np.ndarray, dict]:
    names = [str(name) for name in model.region_names]
    labelled = any(name in names and (model.regions == names.index(name)).any() for name in settings.regions)
    if labelled:
        remove = np.zeros(model.num_vertices, dtype=bool)
        counts = {}
        for name in settings.regions:
            mask = model.region_mask(name)
            counts[name] = int(mask.sum())
            remove |= mask
        return remove, counts
    from smplxlite.body.regions import hidden_vertices

    log.warning(
        "the model has no vertices in the regions %s: removing the vertices hidden from every direction "
        "(%d rays) instead",
        ", ".join(settings.regions),
        settings.hidden_directions,
    )
    hidden = hidden_vertices(model.v_template, model.f, settings.hidden_directions)
    return hidden, {"hidden (computed)": int(hidden.sum())}


# -- mesh operations ---------------------------------------------------------------------------------------------


def _boundary_edges(faces: np.ndarray) -> set:
    """Directed boundary half-edges (a, b) of a face list as a set of pairs (see `smplxlite.mesh.boundary_edges`)."""
    return set(map(tuple, boundary_edges(faces).tolist()))


def _manifold_boundary(faces: np.ndarray, alive: np.ndarray, count: int) -> np.ndarray:
    """Also remove vertices where two openings would touch (a vertex with more than one outgoing boundary
    half-edge), until every opening is a simple loop."""
    alive = alive.copy()
    while True:
        kept = faces[alive[faces].all(1)]
        boundary = np.array(sorted(_boundary_edges(kept)), dtype=np.int64).reshape(-1, 2)
        if not len(boundary):
            return alive
        outgoing = np.bincount(boundary[:, 0], minlength=count)
        pinched = outgoing > 1
        # a vertex left with no face also goes
        used = np.zeros(count, dtype=bool)
        used[kept.ravel()] = True
        lonely = alive & ~used
        if not pinched.any() and not lonely.any():
            return alive
        alive &= ~pinched & ~lonely


def _drop_islands(faces: np.ndarray, alive: np.ndarray, count: int, fraction: float) -> np.ndarray:
    kept = faces[alive[faces].all(1)]
    _, labels = connected_components(adjacency(kept, count), directed=False)
    sizes = np.bincount(labels[alive], minlength=labels.max() + 1)
    small = sizes[labels] < fraction * alive.sum()
    return alive & ~small


def _boundary_loops(faces: np.ndarray, source_boundary: set) -> list[np.ndarray]:
    """The openings to close: loops of boundary half-edges of `faces` that the source did not have, each in
    the order of its half-edges."""
    following = {a: b for a, b in _boundary_edges(faces) if (a, b) not in source_boundary}
    loops, seen = [], set()
    for start in list(following):
        if start in seen:
            continue
        loop, vertex = [], start
        while vertex not in seen and vertex in following:
            seen.add(vertex)
            loop.append(vertex)
            vertex = following[vertex]
        if vertex == start and len(loop) >= 3:
            loops.append(np.array(loop, dtype=np.int64))
        elif loop:
            raise LiteError(
                f"an opening of {len(loop)} boundary vertices does not close (vertex {start}); "
                "the source mesh is not manifold there"
            )
    return loops


def _fill(loop: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Faces (n - 2, 3) closing the opening `loop` (vertex ids in the order of its boundary half-edges): the
    least-area triangulation of the polygon, oriented with the mesh, never repeating an existing edge."""
    polygon = loop[::-1]  # the new faces run along the boundary half-edges reversed
    n = len(polygon)
    if n == 3:
        return polygon[None].copy()
    existing = set(map(tuple, np.sort(half_edges(faces), axis=1).tolist()))
    points = vertices[polygon]
    inner_edge_taken = np.zeros((n, n), dtype=bool)
    for i in range(n):
        for j in range(i + 2, n):
            if (i, j) != (0, n - 1):
                a, b = sorted((int(polygon[i]), int(polygon[j])))
                inner_edge_taken[i, j] = (a, b) in existing
    cost = np.full((n, n), np.inf)
    split = np.zeros((n, n), dtype=np.int64)
    cost[np.arange(n - 1), np.arange(1, n)] = 0.0
    for gap in range(2, n):
        i = np.arange(n - gap)
        j = i + gap
        k = i[:, None] + np.arange(1, gap)[None]
        area = 0.5 * np.linalg.norm(
            np.cross(points[k] - points[i][:, None], points[j][:, None] - points[i][:, None]), axis=-1
        )
        perimeter = (
            np.linalg.norm(points[k] - points[i][:, None], axis=-1)
            + np.linalg.norm(points[j][:, None] - points[k], axis=-1)
            + np.linalg.norm(points[j] - points[i], axis=-1)[:, None]
        )
        weight = area + 0.05 * perimeter**2  # area first; the small perimeter term breaks ties against slivers
        weight = np.where(inner_edge_taken[i[:, None], k] | inner_edge_taken[k, j[:, None]], np.inf, weight)
        total = cost[i[:, None], k] + cost[k, j[:, None]] + weight
        best = np.argmin(total, axis=1)
        cost[i, j] = total[np.arange(len(i)), best]
        split[i, j] = k[np.arange(len(i)), best]
    if not np.isfinite(cost[0, n - 1]):
        raise LiteError(f"an opening of {n} vertices cannot be closed without repeating an edge of the mesh")
    triangles, stack = [], [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        k = split[i, j]
        triangles.append((polygon[i], polygon[k], polygon[j]))
        stack += [(i, k), (k, j)]
    return np.array(triangles, dtype=np.int64)


def _bad_faces(
    vertices: np.ndarray, faces: np.ndarray, changed: np.ndarray, min_angle: float, min_edge: np.ndarray
) -> np.ndarray:
    """Ids of faces touching a changed vertex whose smallest angle is below min_angle (degrees) or whose
    shortest edge is below the mean of min_edge (metres, per vertex) over its corners."""
    touch = np.flatnonzero(changed[faces].any(1))
    corners = vertices[faces[touch]]
    edges = np.stack(
        [corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 1], corners[:, 0] - corners[:, 2]], axis=1
    )
    lengths = np.linalg.norm(edges, axis=-1)
    angles = []
    for a, b in ((0, 2), (1, 0), (2, 1)):  # the angle at each corner, between its two edges
        cosine = -(edges[:, a] * edges[:, b]).sum(-1) / np.maximum(lengths[:, a] * lengths[:, b], 1e-20)
        angles.append(np.degrees(np.arccos(np.clip(cosine, -1, 1))))
    smallest = np.min(angles, axis=0)
    return touch[(smallest < min_angle) | (lengths.min(1) < min_edge[faces[touch]].mean(1))]


def _vertices_of_bad_faces(vertices: np.ndarray, bad: np.ndarray, patched: np.ndarray) -> np.ndarray:
    """One changed vertex (patched or flattened) per bad face (faces (n, 3)) to delete: an end of its shortest
    edge where it can."""
    remove = np.zeros(len(vertices), dtype=bool)
    for face in bad:
        corners = vertices[face]
        lengths = np.linalg.norm(corners[[1, 2, 0]] - corners, axis=1)
        shortest = int(np.argmin(lengths))
        for vertex in (face[shortest], face[(shortest + 1) % 3], face[(shortest + 2) % 3]):
            if patched[vertex]:
                remove[vertex] = True
                break
    return remove


def _vertex_edge_scale(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(N,) mean length (metres) of the source edges at each vertex: the local scale that clustering is judged by
    (a face's edges are naturally short around the eyes and fingers)."""
    lengths = np.linalg.norm(vertices[faces] - vertices[faces[:, [1, 2, 0]]], axis=-1).ravel()
    ends = np.concatenate([faces.ravel(), faces[:, [1, 2, 0]].ravel()])
    total = np.bincount(ends, weights=np.concatenate([lengths, lengths]), minlength=len(vertices))
    count = np.bincount(ends, minlength=len(vertices))
    return total / np.maximum(count, 1)


def _new_face_mask(faces: np.ndarray, new_faces: np.ndarray) -> np.ndarray:
    created = set(map(tuple, np.sort(new_faces, axis=1).tolist()))
    return np.array([tuple(face) in created for face in np.sort(faces, axis=1).tolist()], dtype=bool)


# -- the model's arrays ------------------------------------------------------------------------------------------


def _transfer(
    model: BodyModel, vertices: np.ndarray, faces: np.ndarray, source_ids: np.ndarray, created: np.ndarray
) -> BodyModel:
    """Arrays of the Lite model with vertices (M, 3) (source vertex `source_ids` (M,) before flattening), faces
    (F', 3) and the mask of faces that the transfer created."""
    n = model.num_vertices
    _, nearest = cKDTree(model.v_template).query(vertices)  # each Lite vertex's nearest source vertex
    _, reverse = cKDTree(vertices).query(model.v_template)  # each source vertex's nearest Lite vertex
    gather = sparse.coo_matrix((np.ones(n), (np.arange(n), reverse)), shape=(n, len(vertices))).tocsr()
    posedirs = np.asarray(model.posedirs)
    if len(posedirs):
        posedirs = posedirs.reshape(len(posedirs), n, 3)[:, nearest].reshape(len(posedirs), -1)
    else:
        posedirs = np.zeros((0, 3 * len(vertices)))
    keypoints = np.asarray(model.keypoint_regressor)
    keypoint_vertices = np.asarray(keypoints[:, :n] @ gather)
    uv_of_vertex = _a_uv_per_vertex(model, source_ids)
    ft = np.zeros((len(faces), 3), dtype=np.int64)
    kept_uv = _kept_face_uvs(model, faces, source_ids, created)
    ft[~created] = kept_uv
    ft[created] = uv_of_vertex[faces[created]]
    meta = dict(model.meta)
    meta.update(
        {
            "source": f"SMPLX-Lite transfer of {model.meta.get('source', 'a body model')}",
            "lite": {"source_vertices": n, "vertices": len(vertices), "faces": len(faces)},
        }
    )
    return BodyModel(
        v_template=vertices,
        f=faces,
        shapedirs=np.asarray(model.shapedirs)[nearest],
        exprdirs=np.asarray(model.exprdirs)[nearest],
        posedirs=posedirs,
        J_regressor=_matched_joint_regressor(
            model, np.asarray(np.asarray(model.J_regressor) @ gather), vertices, nearest
        ),
        parents=model.parents,
        weights=np.asarray(model.weights)[nearest],
        vt=model.vt,
        ft=ft,
        keypoint_regressor=np.concatenate([keypoint_vertices, keypoints[:, n:]], axis=1),
        joint_names=model.joint_names,
        keypoint_names=model.keypoint_names,
        regions=np.asarray(model.regions)[source_ids],
        region_names=model.region_names,
        meta=meta,
    )


def _matched_joint_regressor(
    model: BodyModel, aggregated: np.ndarray, vertices: np.ndarray, nearest: np.ndarray
) -> np.ndarray:
    """The aggregated regressor (K, M), each row changed by the least (minimum norm, on the row's own support)
    that makes the Lite joints equal the source's for every shape and expression: J' T' = J T, J' S'_b = J S_b
    and J' E'_e = J E_e, with the row sums kept. Linear in the coefficients, so it holds for any of them, and the
    posed joints follow from the rest joints alone. Needed where a regressor leans on removed vertices (anny's
    reaches into the mouth cavity and the eyeballs: aggregation alone moves its head joint by up to 7 cm)."""
    lite_basis = np.concatenate(
        [vertices[:, :, None], np.asarray(model.shapedirs)[nearest], np.asarray(model.exprdirs)[nearest]], axis=2
    )
    source_basis = np.concatenate([np.asarray(model.v_template)[:, :, None], model.shapedirs, model.exprdirs], axis=2)
    regressor = np.asarray(model.J_regressor, dtype=np.float64)
    target = np.einsum("kn,ncb->kcb", regressor, source_basis).reshape(len(regressor), -1)  # (K, 3 (1 + B + E))
    lite_rows = lite_basis.reshape(len(vertices), -1)  # (M, 3 (1 + B + E))
    corrected = aggregated.copy()
    for joint in range(len(regressor)):
        support = np.flatnonzero(np.abs(aggregated[joint]) > 0)
        constraints = np.concatenate([lite_rows[support].T, np.ones((1, len(support)))])  # (3 (1 + B + E) + 1, s)
        residual = np.concatenate([target[joint] - aggregated[joint, support] @ lite_rows[support], [0.0]])
        change, *_ = np.linalg.lstsq(constraints, residual, rcond=None)  # minimum norm where underdetermined
        corrected[joint, support] += change
    return corrected


def _a_uv_per_vertex(model: BodyModel, source_ids: np.ndarray) -> np.ndarray:
    """(M,) one UV index per Lite vertex: that of a wedge of the source vertex in any source face."""
    table = np.zeros(model.num_vertices, dtype=np.int64)
    table[np.asarray(model.f).ravel()] = np.asarray(model.ft).ravel()
    return table[source_ids]


def _kept_face_uvs(model: BodyModel, faces: np.ndarray, source_ids: np.ndarray, created: np.ndarray) -> np.ndarray:
    """UV indices of the faces kept from the source, looked up by their source vertex triple."""
    lookup = {tuple(face): uv for face, uv in zip(np.asarray(model.f).tolist(), np.asarray(model.ft).tolist())}
    source_faces = source_ids[faces[~created]]
    return np.array([lookup[tuple(face)] for face in source_faces.tolist()], dtype=np.int64).reshape(-1, 3)


def lite_model_to_file(model_path, settings: LiteSettings, out_model, out_report) -> LiteReport:
    """Read a body model file, write its Lite model (same format) and a JSON report of the transfer, with the
    checks of App. B measured: joint error against the source over random shapes, expressions and poses, and
    the mesh's boundary, fold and small-angle counts beside the source's."""
    import json

    from smplxlite.body.model import load_body_model, save_body_model
    from smplxlite.io.atomic import write_text_atomic

    model = load_body_model(model_path)
    lite, report = lite_model(model, settings)
    checks = lite_checks(model, lite)
    save_body_model(out_model, lite)
    write_text_atomic(out_report, json.dumps({**report.as_dict(), "checks": checks}, indent=1) + "\n")
    log.info(
        "Lite model: %d -> %d vertices, %d -> %d faces; joints within %.3f mm of the source",
        model.num_vertices,
        lite.num_vertices,
        len(model.f),
        len(lite.f),
        checks["joint_error_max_mm"],
    )
    return report


def lite_checks(source: BodyModel, lite: BodyModel, samples: int = 50, seed: int = 0) -> dict:
    """The transfer's checks as numbers: joint error (mm, max and mean) against the source over `samples` random
    shapes (standard normal coefficients), expressions (uniform in [0, 1]) and poses (0.3 rad per axis); J row sums'
    largest difference; boundary edges, folded edges (adjacent normals more than 120 degrees apart) and faces with an
    angle below 10 degrees, each for the source and the Lite mesh."""
    import torch

    from smplxlite.body.lbs import LBS

    rng = np.random.default_rng(seed)
    arguments = dict(
        betas=torch.tensor(rng.normal(size=(samples, source.num_shape))),
        expression=torch.tensor(rng.uniform(0, 1, size=(samples, source.num_expression))),
        pose=torch.tensor(rng.normal(scale=0.3, size=(samples, source.num_joints, 3))),
    )
    with torch.no_grad():
        error = (LBS(source, torch.float64)(**arguments).joints - LBS(lite, torch.float64)(**arguments).joints).norm(
            dim=-1
        ) * 1000
    quality = lambda model: {  # noqa: E731
        "boundary_edges": len(_boundary_edges(np.asarray(model.f))),
        "folded_edges": _folded_edges(np.asarray(model.v_template, np.float64), np.asarray(model.f)),
        "faces_below_10_degrees": len(
            _bad_faces(
                np.asarray(model.v_template, np.float64),
                np.asarray(model.f),
                np.ones(model.num_vertices, bool),
                10.0,
                np.zeros(model.num_vertices),
            )
        ),
    }
    return {
        "joint_error_max_mm": float(error.max()),
        "joint_error_mean_mm": float(error.mean()),
        "joint_regressor_row_sum_difference": float(
            np.abs(np.asarray(lite.J_regressor).sum(1) - np.asarray(source.J_regressor).sum(1)).max()
        ),
        "source": quality(source),
        "lite": quality(lite),
    }


def _folded_edges(vertices: np.ndarray, faces: np.ndarray) -> int:
    """Interior edges whose two faces' normals are more than 120 degrees apart (a fold or a flipped face)."""
    normals = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-20)
    across = face_neighbours(faces)
    face = np.repeat(np.arange(len(faces)), 3)
    pairs = np.stack([face, across.ravel()], axis=1)
    pairs = pairs[pairs[:, 1] > pairs[:, 0]]  # each interior edge once
    return int(((normals[pairs[:, 0]] * normals[pairs[:, 1]]).sum(1) < -0.5).sum())
