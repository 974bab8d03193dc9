"""Lite-D: the Lite model fitted to a scan vertex by vertex in two stages (stage 10, docs/architecture.md; App. C).

Start: the Lite model posed with the body fit's parameters (shape, pose, expression, translation).

Stage 1, embedded deformation (Li et al. 2009, Sumner et al. 2007), with the nodes of App. C: chosen on the rest
mesh by connectivity (a random vertex becomes a node and its k-ring, k = 2, leaves the candidates; repeat), each with
a base radius (the mean distance to its k-ring), weights max(0, 1 - d^2 / (alpha r)^2)^3 of the geodesic distance d
(alpha = 1.5) normalised per vertex, and node neighbours within twice the larger base radius. Each node carries an
affine map A_i and a translation t_i; a vertex moves to sum_i w_ij (A_i (v_j - g_i) + g_i + t_i). Gauss-Newton on
  w_fit |v' - c|^2 + w_plane (n . (v' - c))^2     closest scan points c (normal-compatible, near enough)
  + w_rigid Rot(A_i)                              columns of A_i orthonormal
  + w_smooth |A_i (g_k - g_i) + g_i + t_i - (g_k + t_k)|^2 over node neighbours,
each step one sparse linear solve; the rigid and smooth weights halve at each correspondence update down to a floor.

Stage 2, vertex shifts: per-vertex offsets delta minimising w |v + delta - c|^2 + lambda |L delta|^2 + mu |delta|^2,
L the Laplacian of the stage-1 mesh (so the shifts keep its details; the small mu keeps unmatched vertices near
stage 1), one sparse solve per correspondence update.

The displacements D of Eq. 4 are the rest-pose offsets that LBS carries onto the fitted mesh: D = LBS^-1(v) - v_shaped.
"""

from __future__ import annotations

import functools
import logging
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sparse
from scipy.sparse.csgraph import dijkstra
from scipy.sparse.linalg import splu

from smplxlite.errors import SmplxliteError
from smplxlite.logs import Progress
from smplxlite.mesh import (
    adjacency,
    boundary_edges,
    cotangent_adjacency,
    face_neighbours,
    grow,
    half_edges,
    harmonic,
    uniform_laplacian,
    vertex_normals,
)
from smplxlite.settings import schema_settings

if TYPE_CHECKING:
    import pandas

log = logging.getLogger(__name__)
# scan points that the scan-to-model term draws (a fixed draw; a demo scan has about 30 000 vertices; 8 000 and
# 20 000 fitted a sweep frame within 0.04 mm of each other, 20 000 at 5 s more per frame)
SCAN_SAMPLES = 10000


class LitedError(SmplxliteError):
    """A Lite-D fit that cannot proceed; the message says why."""


@schema_settings("lited")
class LitedSettings:
    """node_rings: k of the node selection; alpha: reach of a node's weights in base radii; correspondence_updates
    and gauss_newton_steps: of stage 1; weight_*: terms of stage 1 (rigid and smooth at their start values, halved
    per update down to `relax_floor` of them; weight_scan_to_model: scan points pulling the mesh, 0 off);
    max_distance: metres beyond which a closest scan point is no match;
    max_normal_angle: degrees between the vertex and scan normals beyond which it is no match; shift_updates,
    shift_laplacian, shift_max_distance: stage 2; shift_damping: weight of |delta|^2, which keeps vertices without a
    match near stage 1 (|L delta|^2 alone extrapolates a slope along an unmatched finger); min_matched: fewest
    scan points (fraction) within max_distance of the posed start that a frame needs (fewer: another frame);
    border_rings: rings of scan vertices along the scan's borders whose faces give no match (0: the border faces
    only); untangle_rounds: rounds of the repair of flipped faces (0 none);
    stages: which stages run ('both', 'embedded', 'shifts'); seed: of the node selection."""

    node_rings: int
    alpha: float
    correspondence_updates: int
    gauss_newton_steps: int
    weight_fit: float
    weight_plane: float
    weight_rigid: float
    weight_smooth: float
    weight_scan_to_model: float
    relax_floor: float
    max_distance: float
    max_normal_angle: float
    shift_updates: int
    shift_laplacian: float
    shift_max_distance: float
    shift_damping: float
    min_matched: float
    border_rings: int
    untangle_rounds: int
    stages: str
    seed: int

    def __post_init__(self) -> None:
        if self.stages not in ("both", "embedded", "shifts"):
            raise LitedError(f"lited.stages must be 'both', 'embedded' or 'shifts', got {self.stages!r}")


@dataclass
class EmbeddedGraph:
    """Nodes of the embedded deformation on a rest mesh: nodes (G,) vertex ids, radius (G,) metres, weights
    (N, G) sparse, rows summing to 1, edges (E, 2) node pairs."""

    nodes: np.ndarray
    radius: np.ndarray
    weights: sparse.csr_matrix
    edges: np.ndarray


@dataclass
class LiteDFit:
    """vertices: (N, 3) the Lite-D mesh; stage1: (N, 3) after stage 1 (the start where it did not run); matched:
    fraction of vertices with a scan match at the end; seconds per stage; nodes of the embedded graph."""

    vertices: np.ndarray
    stage1: np.ndarray
    matched: float
    seconds: dict = field(default_factory=dict)
    nodes: int = 0


def embedded_graph(
    rest_vertices: np.ndarray, faces: np.ndarray, rings: int = 2, alpha: float = 1.5, seed: int = 0
) -> EmbeddedGraph:
    """The nodes of App. C on a rest mesh (N, 3), faces (F, 3): selection by connectivity, base radii, geodesic
    weights (Dijkstra along edges) and node neighbours."""
    count = len(rest_vertices)
    edges = half_edges(faces)
    lengths = np.linalg.norm(rest_vertices[edges[:, 0]] - rest_vertices[edges[:, 1]], axis=1)
    graph = sparse.coo_matrix((lengths, (edges[:, 0], edges[:, 1])), shape=(count, count)).tocsr()
    graph = graph.maximum(graph.T)
    neighbours = adjacency(faces, count)
    rng = np.random.default_rng(seed)
    candidate = np.zeros(count, dtype=bool)
    used = np.zeros(count, dtype=bool)
    used[faces.ravel()] = True
    candidate[used] = True
    nodes, radius = [], []
    for vertex in rng.permutation(np.flatnonzero(candidate)):
        if not candidate[vertex]:
            continue
        seed_mask = np.zeros(count, dtype=bool)
        seed_mask[vertex] = True
        within = np.flatnonzero(grow(seed_mask, neighbours, rings))
        candidate[within] = False
        nodes.append(vertex)
        others = within[within != vertex]
        radius.append(
            np.linalg.norm(rest_vertices[others] - rest_vertices[vertex], axis=1).mean() if len(others) else 1e-3
        )
    nodes, radius = np.array(nodes), np.array(radius)
    reach = max(alpha, 2.0) * radius.max()
    distance = dijkstra(graph, indices=nodes, limit=reach)  # (G, N) geodesic distances, inf beyond reach
    influence = np.maximum(0.0, 1.0 - distance**2 / (alpha * radius[:, None]) ** 2) ** 3
    influence[~np.isfinite(distance)] = 0.0
    # no node within reach along the surface, or one at the very edge of its reach (an influence below 1e-12, which
    # the normalisation below would not bring to one): the geodesically nearest node takes the vertex
    orphans = np.flatnonzero((influence.sum(0) < 1e-12) & used)
    if len(orphans):
        nearest = np.argmin(np.where(np.isfinite(distance[:, orphans]), distance[:, orphans], np.inf), axis=0)
        influence[:, orphans] = 0.0
        influence[nearest, orphans] = 1.0
    influence /= np.maximum(influence.sum(0, keepdims=True), 1e-12)
    weights = sparse.csr_matrix(influence.T)
    between = distance[:, nodes]
    pairs = np.argwhere(between < 2 * np.maximum(radius[:, None], radius[None, :]))
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    return EmbeddedGraph(nodes=nodes, radius=radius, weights=weights, edges=pairs)


def fit_lited(
    vertices: np.ndarray,
    faces: np.ndarray,
    graph: EmbeddedGraph,
    scan_vertices: np.ndarray,
    scan_faces: np.ndarray,
    settings: LitedSettings = LitedSettings(),
) -> LiteDFit:
    """Fit the posed Lite mesh vertices (N, 3), faces (F, 3) to the scan (M, 3), (S, 3) with the two stages."""
    scan = _Scan(scan_vertices, scan_faces, settings.border_rings)
    near = _near_fraction(np.asarray(scan_vertices), np.asarray(vertices), faces, settings.max_distance)
    if near < settings.min_matched:
        raise LitedError(
            f"only {near:.0%} of the scan lies within {settings.max_distance * 1000:.0f} mm of the posed "
            "body fit: the scan is far from the fit (wrong frame, somebody else?)"
        )
    seconds = {}
    start = time.perf_counter()
    current = np.asarray(vertices, dtype=np.float64)
    if settings.stages in ("both", "embedded"):
        current = _embedded_deformation(current, faces, graph, scan, settings)
    seconds["stage1"] = time.perf_counter() - start
    stage1 = current.copy()
    start = time.perf_counter()
    if settings.stages in ("both", "shifts"):
        current = _vertex_shifts(current, faces, scan, settings)
    current = _untangle(np.asarray(vertices, dtype=np.float64), current, faces, settings.untangle_rounds)
    seconds["stage2"] = time.perf_counter() - start
    matched = scan.match(
        current, vertex_normals(current, faces), settings.shift_max_distance, settings.max_normal_angle
    )[2].mean()
    return LiteDFit(vertices=current, stage1=stage1, matched=float(matched), seconds=seconds, nodes=len(graph.nodes))


def _near_fraction(
    points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, distance: float, samples: int = 20000
) -> float:
    """Fraction of (up to `samples` of) the scan's points within `distance` metres of the mesh: a scan of the
    right frame lies on the body, however little of it the cameras saw."""
    from smplxlite.io.meshes import Mesh
    from smplxlite.metrics import point_to_surface

    if len(points) > samples:
        points = points[np.random.default_rng(0).choice(len(points), samples, replace=False)]
    return float((point_to_surface(points, Mesh(np.asarray(vertices), np.asarray(faces))) < distance).mean())


# -- stage 1 -----------------------------------------------------------------------------------------------------


def _embedded_deformation(vertices, faces, graph: EmbeddedGraph, scan: "_Scan", settings: LitedSettings) -> np.ndarray:
    count, nodes = len(vertices), len(graph.nodes)
    g = vertices[graph.nodes]
    weights = graph.weights.tocoo()
    rows, cols, w = weights.row, weights.col, weights.data
    offset = vertices[rows] - g[cols]  # (nnz, 3): v_j - g_i per weight entry
    # v'_j[r] = sum_i w_ij (sum_c A_i[r, c] offset[c] + g_i[r] + t_i[r]): linear map F (3N x 12G) and constant b
    entries_r, entries_c, entries_v = [], [], []
    for r in range(3):
        for c in range(3):
            entries_r.append(3 * rows + r)
            entries_c.append(12 * cols + 3 * r + c)
            entries_v.append(w * offset[:, c])
        entries_r.append(3 * rows + r)
        entries_c.append(12 * cols + 9 + r)
        entries_v.append(w)
    warp = sparse.csr_matrix(
        (np.concatenate(entries_v), (np.concatenate(entries_r), np.concatenate(entries_c))),
        shape=(3 * count, 12 * nodes),
    )
    base = (graph.weights @ g).reshape(-1)  # sum_i w_ij g_i
    identity = np.zeros(12 * nodes)
    identity[(12 * np.arange(nodes)[:, None] + np.array([0, 4, 8])).ravel()] = 1.0
    x = identity.copy()
    smooth, smooth_rhs = _smoothness(graph, g)
    factor = 1.0
    for update in range(settings.correspondence_updates):
        warped = (warp @ x + base).reshape(-1, 3)
        targets, normals, good = scan.match(
            warped, vertex_normals(warped, faces), settings.max_distance, settings.max_normal_angle
        )
        index = np.flatnonzero(good)
        select = sparse.csr_matrix(
            (np.ones(3 * len(index)), (np.arange(3 * len(index)), (3 * index[:, None] + np.arange(3)).ravel())),
            shape=(3 * len(index), 3 * count),
        )
        fit_matrix = select @ warp
        fit_rhs = targets[index].reshape(-1) - select @ base
        w_rigid, w_smooth = settings.weight_rigid * factor, settings.weight_smooth * factor
        linear = w_smooth * (smooth.T @ smooth)
        linear_rhs = w_smooth * (smooth.T @ smooth_rhs)
        for matrix, rhs, target_normals, weight in [
            (fit_matrix, fit_rhs, normals[index], 1.0),
            *_scan_to_model(warped, faces, scan, warp, base, settings),
        ]:
            rows = np.repeat(np.arange(len(target_normals)), 3)
            plane = sparse.csr_matrix(
                (target_normals.reshape(-1), (rows, np.arange(matrix.shape[0]))),
                shape=(len(target_normals), matrix.shape[0]),
            )
            plane_matrix, plane_rhs = plane @ matrix, plane @ rhs
            linear = linear + weight * (
                settings.weight_fit * (matrix.T @ matrix) + settings.weight_plane * (plane_matrix.T @ plane_matrix)
            )
            linear_rhs = linear_rhs + weight * (
                settings.weight_fit * (matrix.T @ rhs) + settings.weight_plane * (plane_matrix.T @ plane_rhs)
            )
        linear = linear.tocsc()

        def energy(values: np.ndarray) -> float:  # up to a constant
            return float(
                values @ (linear @ values)
                - 2 * linear_rhs @ values
                + w_rigid * np.sum(_rotation_terms(values, nodes)[1] ** 2)
            )

        for _ in range(settings.gauss_newton_steps):
            rot_jacobian, rot_residual = _rotation_terms(x, nodes)
            hessian = linear + w_rigid * (rot_jacobian.T @ rot_jacobian)
            gradient = linear @ x - linear_rhs + w_rigid * (rot_jacobian.T @ rot_residual)
            # Levenberg-Marquardt damping on the diagonal, and a step halved until the energy falls: the rotation
            # term is not quadratic, and a node with few matches can otherwise overshoot
            step = _solve_positive_definite(_damped(hessian), -gradient)
            before, scale = energy(x), 1.0
            while scale > 1e-3 and energy(x + scale * step) > before:
                scale *= 0.5
            x = x + scale * step
        log.debug(
            "embedded update %d: %.0f%% matched, rigid %.3g, smooth %.3g", update, 100 * good.mean(), w_rigid, w_smooth
        )
        factor = max(factor * 0.5, settings.relax_floor)
    return (warp @ x + base).reshape(-1, 3)


def _damped(hessian: sparse.spmatrix) -> sparse.spmatrix:
    """The Gauss-Newton matrix (n, n) with Levenberg-Marquardt damping: 1e-4 of each diagonal entry, and a floor of
    1e-6 of the mean diagonal entry wherever an entry is below it. The paper's neighbour rule leaves some nodes joined
    to none (fingertips, toes: a small base radius) and a hand, a foot, fingers and toes apart from the rest, so no
    smoothness term holds them; a node of those whose vertices find only a match or two has a translation that the
    data barely fix, and the least-squares step along it can be metres (the sweep's s02 eating, frame 118: a node
    thrown 58 m, Lite-D 63 mm from the scan). The floor keeps such a node where it is; a node that its data or
    neighbours fix has entries far above it and is damped as before."""
    diagonal = hessian.diagonal()
    floor = 1e-6 * diagonal.mean()
    return hessian + sparse.diags(1e-4 * diagonal + np.where(diagonal < floor, floor, 0.0) + 1e-9)


def _solve_positive_definite(matrix: sparse.spmatrix, rhs: np.ndarray) -> np.ndarray:
    """x (n,) with matrix @ x = rhs, for a sparse symmetric positive definite matrix (n, n): a sparse Cholesky
    factorisation (cholespy's CHOLMOD), twice as fast as SuperLU's LU on stage 1's normal equations (12 unknowns per
    node, about 70 entries per row)."""
    from cholespy import CholeskySolverD, MatrixType

    matrix = sparse.csr_matrix(matrix)
    matrix.sum_duplicates()
    solver = CholeskySolverD(
        matrix.shape[0],
        matrix.indptr.astype(np.int32),
        matrix.indices.astype(np.int32),
        matrix.data.astype(np.float64),
        MatrixType.CSR,
    )
    solution = np.zeros(len(rhs))
    solver.solve(np.ascontiguousarray(rhs, dtype=np.float64), solution)
    return solution


def _scan_to_model(warped, faces, scan: "_Scan", warp, base, settings: LitedSettings) -> list:
    """The scan-to-model terms of stage 1: each (sampled, off-border) scan point pulls the closest point of the
    warped mesh, a barycentric mix of three vertices, onto itself. The model-to-scan terms alone leave a vertex
    whose closest scan point is the wrong surface where it is: a thigh under a skirt, whose closest scan point is
    the knee below the hem, not the skirt 10 cm out. Returns [] when the weight is 0, else one (matrix (3P, 12G),
    rhs (3P,), scan normals (P, 3), weight) entry, the weight scaled by vertices / matched points so that the term
    weighs as the model-to-scan one."""
    import open3d as o3d

    if settings.weight_scan_to_model <= 0:
        return []
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.asarray(warped, dtype=np.float32)), o3d.core.Tensor(np.asarray(faces, dtype=np.uint32))
    )
    points, scan_normals = scan.samples
    answer = scene.compute_closest_points(o3d.core.Tensor(points.astype(np.float32)))
    closest = answer["points"].numpy().astype(np.float64)
    triangle = answer["primitive_ids"].numpy().astype(np.int64)
    model_normals = answer["primitive_normals"].numpy().astype(np.float64)
    good = (np.linalg.norm(closest - points, axis=1) < settings.max_distance) & (
        (model_normals * scan_normals).sum(1) > np.cos(np.radians(settings.max_normal_angle))
    )
    if not good.any():
        return []
    uv = answer["primitive_uvs"].numpy().astype(np.float64)[good]
    barycentrics = np.stack([1.0 - uv[:, 0] - uv[:, 1], uv[:, 0], uv[:, 1]], axis=1)  # (P, 3)
    corners = faces[triangle[good]]  # (P, 3)
    count = len(corners)
    rows = (3 * np.arange(count)[:, None, None] + np.arange(3)[None, None, :]).repeat(3, axis=1)  # (P, corner, axis)
    columns = 3 * corners[:, :, None] + np.arange(3)[None, None, :]
    values = np.broadcast_to(barycentrics[:, :, None], rows.shape)
    mix = sparse.csr_matrix((values.ravel(), (rows.ravel(), columns.ravel())), shape=(3 * count, 3 * len(warped)))
    weight = settings.weight_scan_to_model * len(warped) / count
    return [(mix @ warp, points[good].reshape(-1) - mix @ base, scan_normals[good], weight)]


def _smoothness(graph: EmbeddedGraph, g: np.ndarray) -> tuple[sparse.csr_matrix, np.ndarray]:
    """Rows of A_i (g_k - g_i) + t_i - t_k = g_k - g_i for every node edge (i, k): (3E x 12G) and (3E,)."""
    i, k = graph.edges[:, 0], graph.edges[:, 1]
    difference = g[k] - g[i]
    count = len(i)
    entries_r, entries_c, entries_v = [], [], []
    for r in range(3):
        row = 3 * np.arange(count) + r
        for c in range(3):
            entries_r.append(row)
            entries_c.append(12 * i + 3 * r + c)
            entries_v.append(difference[:, c])
        entries_r += [row, row]
        entries_c += [12 * i + 9 + r, 12 * k + 9 + r]
        entries_v += [np.ones(count), -np.ones(count)]
    matrix = sparse.csr_matrix(
        (np.concatenate(entries_v), (np.concatenate(entries_r), np.concatenate(entries_c))),
        shape=(3 * count, 12 * len(g)),
    )
    return matrix, difference.reshape(-1)


def _rotation_terms(x: np.ndarray, nodes: int) -> tuple[sparse.csr_matrix, np.ndarray]:
    """Residuals (6G,) of Rot(A) (columns' dot products, and their squared norms minus 1) and their Jacobian."""
    A = x.reshape(nodes, 12)[:, :9].reshape(nodes, 3, 3)
    columns = A.transpose(0, 2, 1)  # columns[:, c] is column c of A
    pairs = ((0, 1), (0, 2), (1, 2))
    residual = [np.einsum("ni,ni->n", columns[:, a], columns[:, b]) for a, b in pairs]
    residual += [np.einsum("ni,ni->n", columns[:, a], columns[:, a]) - 1.0 for a in range(3)]
    entries_r, entries_c, entries_v = [], [], []
    base = 12 * np.arange(nodes)
    for index, (a, b) in enumerate(pairs):
        for r in range(3):  # d (ca . cb) / d A[r, a] = A[r, b], and the reverse
            entries_r += [6 * np.arange(nodes) + index] * 2
            entries_c += [base + 3 * r + a, base + 3 * r + b]
            entries_v += [A[:, r, b], A[:, r, a]]
    for a in range(3):
        for r in range(3):
            entries_r.append(6 * np.arange(nodes) + 3 + a)
            entries_c.append(base + 3 * r + a)
            entries_v.append(2 * A[:, r, a])
    jacobian = sparse.csr_matrix(
        (np.concatenate(entries_v), (np.concatenate(entries_r), np.concatenate(entries_c))),
        shape=(6 * nodes, 12 * nodes),
    )
    return jacobian, np.stack(residual, axis=1).reshape(-1)


# -- stage 2 -----------------------------------------------------------------------------------------------------


def _vertex_shifts(vertices: np.ndarray, faces: np.ndarray, scan: "_Scan", settings: LitedSettings) -> np.ndarray:
    laplacian = uniform_laplacian(adjacency(faces, len(vertices)))
    regulariser = settings.shift_laplacian * (laplacian.T @ laplacian)
    current = vertices.copy()
    for _ in range(settings.shift_updates):
        targets, normals, good = scan.match(
            current, vertex_normals(current, faces), settings.shift_max_distance, settings.max_normal_angle
        )
        data = sparse.diags(good.astype(np.float64))
        solver = splu((data + regulariser + settings.shift_damping * sparse.identity(len(vertices))).tocsc())
        # shifts of the stage-1 mesh: the data pulls matched vertices onto the scan, |L delta|^2 keeps its details
        rhs = data @ (np.where(good[:, None], targets, current) - vertices)
        current = vertices + np.column_stack([solver.solve(rhs[:, axis]) for axis in range(3)])
    return current


def _untangle(start: np.ndarray, end: np.ndarray, faces: np.ndarray, rounds: int) -> np.ndarray:
    """Repair local inversions: where faces flipped from start to end (see surface_changes), the displacement
    end - start of their vertices and one ring around is replaced by its harmonic interpolation from the vertices
    around (constrained Laplacian smoothing of the displacement, cotangent weights of the start mesh), for up to
    `rounds` rounds, the patch one ring
    wider each round. The start mesh is
    smooth there, so the repaired patch follows its neighbours' motion without folding."""
    neighbours = adjacency(faces, len(start))
    weights = cotangent_adjacency(start, faces)
    for round_index in range(rounds):
        flipped = _flipped_faces(start, end, faces)
        if not flipped.any():
            break
        free = np.zeros(len(start), dtype=bool)
        free[faces[flipped].ravel()] = True
        free = grow(free, neighbours, round_index + 1)  # a wider patch each round, for folds one ring does not undo
        end = start + harmonic(end - start, weights, free)
    return end


# -- scan queries ------------------------------------------------------------------------------------------------


class _Scan:
    """Closest points on a scan surface (Embree through open3d), with the normals of the faces they lie on. A
    closest point on a face at the scan's border is no match (Turk and Levoy): a part the scan lacks would
    otherwise be pulled onto the edge of the part it has."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, border_rings: int = 1):
        import open3d as o3d

        if len(faces) == 0:
            raise LitedError("the scan has no faces")
        faces = np.asarray(faces, dtype=np.int64)
        band = np.zeros(len(vertices), dtype=bool)
        band[boundary_edges(faces).ravel()] = True
        band = grow(band, adjacency(faces, len(vertices)), border_rings)  # its faces too are where the scan ends
        self.border_face = band[faces].any(1)
        self._vertices, self._faces, self._band = np.asarray(vertices, dtype=np.float64), faces, band
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(
            o3d.core.Tensor(np.asarray(vertices, dtype=np.float32)), o3d.core.Tensor(np.asarray(faces, dtype=np.uint32))
        )

    @functools.cached_property
    def samples(self) -> tuple[np.ndarray, np.ndarray]:
        """Up to SCAN_SAMPLES scan vertices off the border band (a fixed draw) and their normals: (P, 3), (P, 3)."""
        inner = np.flatnonzero(~self._band)
        if len(inner) > SCAN_SAMPLES:
            inner = np.sort(np.random.default_rng(0).choice(inner, SCAN_SAMPLES, replace=False))
        return self._vertices[inner], vertex_normals(self._vertices, self._faces)[inner]

    def match(self, points: np.ndarray, normals: np.ndarray, max_distance: float, max_angle: float):
        """Closest scan points (N, 3), their face normals (N, 3), and which are matches (N,) bool: within
        max_distance metres and with normals less than max_angle degrees apart."""
        import open3d as o3d

        answer = self.scene.compute_closest_points(o3d.core.Tensor(np.asarray(points, dtype=np.float32)))
        closest = answer["points"].numpy().astype(np.float64)
        scan_normals = answer["primitive_normals"].numpy().astype(np.float64)
        on_border = self.border_face[answer["primitive_ids"].numpy().astype(np.int64)]
        distance = np.linalg.norm(closest - points, axis=1)
        agree = (scan_normals * normals).sum(1) > np.cos(np.radians(max_angle))
        return closest, scan_normals, (distance < max_distance) & agree & ~on_border


# -- checks ------------------------------------------------------------------------------------------------------


def part_masks(model) -> dict[str, np.ndarray]:
    """(N,) bool masks of the parts whose faces the checks report: 'face' (skinned mostly to the head or a joint
    below it), 'hands' (to a finger joint), 'feet' (to the ankle joint or below); 'body' the rest."""
    from smplxlite.body.keypoints import KEYPOINT_NAMES
    from smplxlite.body_fit.keypoint_model import descendants, joint_groups

    groups = joint_groups(model)
    dominant = np.argmax(np.asarray(model.weights), axis=1)
    parents = np.asarray(model.parents)
    joints = np.asarray(model.J_regressor) @ np.asarray(model.v_template)
    rest_keypoints = np.asarray(model.keypoint_regressor) @ np.concatenate([model.v_template, joints])
    head = (
        int(parents[groups.face[0]])
        if len(groups.face)
        else int(np.argmin(np.linalg.norm(joints - rest_keypoints[0], axis=1)))
    )

    feet = []
    for name in ("left_ankle", "right_ankle"):
        ankle = int(np.argmin(np.linalg.norm(joints - rest_keypoints[KEYPOINT_NAMES.index(name)], axis=1)))
        feet += [ankle, *descendants(parents, ankle)]
    masks = {
        "face": np.isin(dominant, [head, *descendants(parents, head)]),
        "hands": np.isin(dominant, groups.hands),
        "feet": np.isin(dominant, feet),
    }
    masks["body"] = ~(masks["face"] | masks["hands"] | masks["feet"])
    return masks


def surface_changes(start: np.ndarray, end: np.ndarray, faces: np.ndarray, masks: dict[str, np.ndarray]) -> dict:
    """Per part: flipped faces and distortion from `start` to `end` (vertices (N, 3), faces (F, 3)). A face is
    flipped when its normal, turned by the best rotation of its neighbourhood (the face and the three across its
    edges, Kabsch), points against its normal at the end: a local inversion, where a finger that only bends is none.
    Distortion: the mean relative change of edge lengths |l / l0 - 1|. A face or edge belongs to a part when all its
    vertices do."""
    flipped = _flipped_faces(start, end, faces)
    edges = np.unique(np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1), axis=0)
    before = np.linalg.norm(start[edges[:, 0]] - start[edges[:, 1]], axis=1)
    after = np.linalg.norm(end[edges[:, 0]] - end[edges[:, 1]], axis=1)
    distortion = np.abs(after / np.maximum(before, 1e-12) - 1.0)
    result = {}
    for name, mask in masks.items():
        result[f"{name}_flipped"] = int(flipped[mask[faces].all(1)].sum())
        in_part = mask[edges].all(1)
        result[f"{name}_distortion"] = float(distortion[in_part].mean()) if in_part.any() else float("nan")
    return result


def _flipped_faces(start: np.ndarray, end: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) bool: faces whose start normal, turned by the best rotation (Kabsch) of the face and its three edge
    neighbours from start to end, points against the end normal."""
    neighbours = face_neighbours(faces)
    around = np.concatenate([faces, faces[np.maximum(neighbours, 0)].reshape(len(faces), -1)], axis=1)  # (F, 12)
    p, q = start[around], end[around]
    p, q = p - p.mean(1, keepdims=True), q - q.mean(1, keepdims=True)
    u, _, vt = np.linalg.svd(np.einsum("fki,fkj->fij", q, p))
    u[:, :, 2] *= np.sign(np.linalg.det(u @ vt))[:, None]
    rotation = u @ vt
    normals = lambda v: np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])  # noqa: E731
    return (np.einsum("fij,fj->fi", rotation, normals(start)) * normals(end)).sum(1) < 0


# -- the stage ---------------------------------------------------------------------------------------------------


def lited_chunk(
    scans_dir, body_fit_dir, lite_model_path, frames: list[int], settings: LitedSettings, out_dir
) -> "pandas.DataFrame":
    """Lite-D fits of `frames`: scans from scans_dir/<frame:06d>.ply (stage 4), the body fit's parameters from
    body_fit_dir/fit.npz (stage 8), the Lite model file (stage 9). Writes, through `smplxlite.io.lited`,
    out_dir/<frame:06d>.obj (the Lite-D mesh, posed, world metres, with the Lite model's UVs),
    out_dir/<frame:06d>_offsets.npy (D of Eq. 4: (N, 3) float32 rest-pose offsets, so that LBS(v_shaped + D) is the
    Lite-D mesh) and out_dir/summary.tsv (per frame: chamfer to the scan, matched
    fraction, seconds per stage, flipped faces and edge distortion per part). A frame without a scan (nobody in
    view) is reported in the log and the table and gets no mesh; a scan that does not match the fit stops the job
    with the frame named."""
    from pathlib import Path

    import torch

    from smplxlite.body.lbs import LBS
    from smplxlite.body.model import load_body_model
    from smplxlite.io.body_fit import read_body_fit
    from smplxlite.io.lited import write_lited
    from smplxlite.io.meshes import Mesh
    from smplxlite.io.scans import has_scan, read_scan, scan_path
    from smplxlite.io.tables import write_summary
    from smplxlite.metrics import chamfer

    model = load_body_model(lite_model_path)
    faces = np.asarray(model.f, dtype=np.int64)
    fit_path = Path(body_fit_dir) / "fit.npz"
    fitted = read_body_fit(fit_path)
    index = {int(frame): position for position, frame in enumerate(fitted.frames)}
    missing = [frame for frame in frames if frame not in index]
    if missing:
        raise LitedError(f"{fit_path} has no body fit for frame(s) {missing}")
    if [str(name) for name in fitted.joint_names] != [str(name) for name in model.joint_names]:
        raise LitedError(
            f"{fit_path} is a fit of {fitted.model} ({len(fitted.joint_names)} joints), not of the joints of the Lite "
            f"model {lite_model_path} ({model.meta.get('source', '?')}, {model.num_joints} joints)"
        )
    lbs = LBS(model, torch.float64)
    tensor = lambda array: torch.as_tensor(np.asarray(array)[None], dtype=torch.float64)  # noqa: E731
    rest = lbs(betas=tensor(fitted.betas))
    graph = embedded_graph(rest.v_shaped[0].numpy(), faces, settings.node_rings, settings.alpha, settings.seed)
    masks = part_masks(model)
    log.info(
        "embedded graph: %d nodes, %d node edges on %d vertices", len(graph.nodes), len(graph.edges), model.num_vertices
    )
    out_dir = Path(out_dir)
    rows = []
    progress = Progress("Lite-D frames", len(frames), log)
    for count, frame in enumerate(frames, start=1):
        if not has_scan(scans_dir, frame):
            log.warning("frame %d: no scan (%s); no Lite-D fit", frame, scan_path(scans_dir, frame))
            rows.append({"frame": frame, "fitted": False})
            progress.step()
            continue
        scan = read_scan(scans_dir, frame)
        at = index[frame]
        posed = lbs(
            betas=tensor(fitted.betas),
            expression=tensor(fitted.expression[at]),
            pose=tensor(fitted.pose[at]),
            translation=tensor(fitted.transl[at]),
        )
        start = posed.vertices[0].numpy()
        try:
            result = fit_lited(start, faces, graph, scan.vertices, scan.faces, settings)
        except LitedError as error:
            raise LitedError(f"frame {frame} ({scan_path(scans_dir, frame)}): {error}") from error
        offsets = (lbs.inverse(torch.as_tensor(result.vertices[None]), posed) - posed.v_shaped)[0].numpy()
        write_lited(out_dir, frame, Mesh(result.vertices, faces, uvs=model.vt, uv_faces=model.ft), offsets)
        distance = chamfer(Mesh(result.vertices, faces), scan)
        row = {
            "frame": frame,
            "fitted": True,
            "chamfer_mm": distance["chamfer_mm"],
            "accuracy_mm": distance["accuracy_mm"],
            "completeness_mm": distance["completeness_mm"],
            "fscore_5mm": distance["fscore_5mm"],
            "start_chamfer_mm": chamfer(Mesh(start, faces), scan)["chamfer_mm"],
            "matched": result.matched,
            "stage1_s": result.seconds["stage1"],
            "stage2_s": result.seconds["stage2"],
            **surface_changes(start, result.vertices, faces, masks),
        }
        rows.append(row)
        log.info(
            "frame %d (%d of %d): chamfer %.2f mm (from %.2f), %.0f%% matched, %.1f + %.1f s",
            frame,
            count,
            len(frames),
            row["chamfer_mm"],
            row["start_chamfer_mm"],
            100 * result.matched,
            result.seconds["stage1"],
            result.seconds["stage2"],
        )
        if row["chamfer_mm"] > row["start_chamfer_mm"]:
            log.warning(
                "frame %d: Lite-D ended %.2f mm from the scan, further than the body fit it started from (%.2f mm)",
                frame,
                row["chamfer_mm"],
                row["start_chamfer_mm"],
            )
        progress.step()
    return write_summary(out_dir, "lited", rows)
