"""Texture-guided correspondence (smplxlite.avatar.align): a frame whose fit slid its vertices over the material is
brought back, texture and vertices, onto the reference's correspondence."""

import numpy as np

from smplxlite.avatar.align import UVFlowAligner

SIZE = 128
SLIDE = np.array([3.0, -2.0]) / SIZE  # the frame's fit: the vertex at UV u lies on the material of UV u + SLIDE


def _surface(uv: np.ndarray) -> np.ndarray:
    """(P, 3) the point of a curved sheet at material coordinates uv (P, 2), metres."""
    return np.c_[uv, 0.05 * np.sin(3 * uv[:, 0]) * np.cos(2 * uv[:, 1])]


def _material(uv: np.ndarray) -> np.ndarray:
    """(P, 3) colours of the sheet's material at uv (P, 2): blobs that fix the flow in both directions."""
    x, y = uv[:, 0], uv[:, 1]
    pattern = 0.5 + 0.2 * np.sin(2 * np.pi * 7 * x) * np.cos(2 * np.pi * 5 * y) + 0.2 * np.sin(2 * np.pi * 3 * (x + y))
    return np.stack([pattern, 0.8 * pattern, 1 - 0.5 * pattern], -1)


def _sheet(n: int = 41):
    """The sheet as a grid mesh whose UVs fill [0.1, 0.9]^2: vertices' UVs (V, 2) and faces (F, 3)."""
    grid = np.linspace(0.1, 0.9, n)
    uv = np.stack(np.meshgrid(grid, grid), -1).reshape(-1, 2)
    index = np.arange(n * n).reshape(n, n)
    a, b, c, d = index[:-1, :-1].ravel(), index[:-1, 1:].ravel(), index[1:, :-1].ravel(), index[1:, 1:].ravel()
    return uv, np.concatenate([np.c_[a, b, d], np.c_[a, d, c]])


def _texture(slide: np.ndarray) -> np.ndarray:
    """(S, S, 3) the texture made on a fit whose vertices slid by `slide` (UV units): texel u shows material u+slide."""
    rows, columns = np.meshgrid(np.arange(SIZE), np.arange(SIZE), indexing="ij")
    uv = np.c_[(columns.ravel() + 0.5) / SIZE, 1 - (rows.ravel() + 0.5) / SIZE]
    return _material(uv + slide).reshape(SIZE, SIZE, 3).astype(np.float32)


def test_a_slid_frame_is_brought_back_onto_the_references_material_texture_and_vertices():
    uv, faces = _sheet()
    aligner = UVFlowAligner(uv, faces, faces, SIZE, max_shift=SIZE / 16)
    reference, slid = _texture(np.zeros(2)), _texture(SLIDE)
    fit = _surface(uv + SLIDE)  # each vertex on the frame's surface, at the material of its UV plus the slide
    flow = aligner.flow(reference, slid)
    inner = aligner.covered & (np.abs(np.indices((SIZE, SIZE)) - SIZE / 2).max(0) < 0.4 * SIZE - 8)
    # content of the reference at texel (x, y) lies in the slid texture at x - 3, y - 2 (rows grow as v falls)
    assert np.abs(np.median(flow[inner], 0) - [-3.0, -2.0]).max() < 0.3
    warped, seen = aligner.warp(slid, np.ones((SIZE, SIZE), bool), flow)
    before, after = np.abs(slid - reference)[inner].mean(), np.abs(warped - reference)[inner].mean()
    assert after < 0.25 * before, (before, after)
    assert seen[inner].all()

    moved = aligner.move_vertices(fit, flow)
    truth = _surface(uv)  # where the material of each vertex's UV lies on the frame's surface
    interior = (np.abs(uv - 0.5) < 0.4 - 8 / SIZE).all(1)
    slid_mm = 1000 * np.linalg.norm(fit - truth, axis=1)[interior]
    moved_mm = 1000 * np.linalg.norm(moved - truth, axis=1)[interior]
    assert np.median(slid_mm) > 25  # 3.6 texels of a 1 m sheet
    assert np.median(moved_mm) < 3, np.median(moved_mm)
    # the vertices stay on the frame's own surface
    height = moved[:, 2] - _surface(moved[:, :2])[:, 2]
    assert np.abs(height[interior]).max() < 1e-3


def test_a_flow_that_would_leave_its_island_or_exceed_the_bound_is_dropped():
    uv, faces = _sheet()
    aligner = UVFlowAligner(uv, faces, faces, SIZE, max_shift=1.0)  # the slide is 3.6 texels
    flow = aligner.flow(_texture(np.zeros(2)), _texture(SLIDE))
    assert not flow[~aligner.covered].any()
    assert (np.linalg.norm(flow, axis=-1) <= 1.0).all()
    fit = _surface(uv + SLIDE)
    moved = aligner.move_vertices(fit, np.zeros((SIZE, SIZE, 2), np.float32))
    np.testing.assert_allclose(moved, fit, atol=1e-9)  # no flow: every vertex where it was
