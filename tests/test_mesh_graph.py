"""Mesh connectivity of triangle lists (smplxlite.mesh.graph)."""

from __future__ import annotations

import numpy as np

from smplxlite.mesh import boundary_edges, face_neighbours, half_edges


def test_face_neighbours_of_two_triangles_sharing_an_edge():
    faces = np.array([[0, 1, 2], [2, 1, 3]])
    # edges in half_edges' order: (0, 1), (1, 2), (2, 0) of each face
    np.testing.assert_array_equal(face_neighbours(faces), [[-1, 1, -1], [0, -1, -1]])
    assert face_neighbours(np.zeros((0, 3), dtype=np.int64)).shape == (0, 3)


def test_face_neighbours_agree_with_an_edge_lookup_on_meshes_with_shared_and_repeated_edges():
    """The lookup a dictionary from directed edge to its face gives, the last face winning where several have one
    edge (a non-manifold or doubly wound mesh)."""
    rng = np.random.default_rng(0)
    for _ in range(200):
        faces = rng.integers(0, rng.integers(3, 12), (rng.integers(1, 25), 3))
        repeats = faces[rng.integers(0, len(faces), 3)]
        faces = np.concatenate([faces, repeats[:, ::-1], repeats[:2]])
        owner = np.tile(np.arange(len(faces)), 3)
        lookup = {tuple(edge): face for edge, face in zip(half_edges(faces).tolist(), owner.tolist())}
        expected = np.array([lookup.get((b, a), -1) for a, b in half_edges(faces).tolist()]).reshape(3, -1).T
        np.testing.assert_array_equal(face_neighbours(faces), expected)


def test_boundary_edges_are_the_half_edges_whose_reverse_no_face_has():
    rng = np.random.default_rng(1)
    for _ in range(200):
        faces = rng.integers(0, rng.integers(3, 12), (rng.integers(1, 25), 3))
        edges = half_edges(faces).tolist()
        expected = [edge for edge in edges if (edge[1], edge[0]) not in set(map(tuple, edges))]
        assert boundary_edges(faces).tolist() == expected
    assert boundary_edges(np.zeros((0, 3), dtype=np.int64)).shape == (0, 2)
