"""The renderer: analytic sphere silhouettes and depth, lens distortion, texture lookup, gradients, IR stereo."""

from __future__ import annotations

import cv2
import numpy as np
import open3d as o3d
import pytest
import torch

from smplxlite.geometry import camera_rays, intrinsics, look_at
from smplxlite.render import (
    IRSensor,
    Lighting,
    Projector,
    RayScene,
    TexturedMesh,
    dot_pattern,
    render,
    render_ir,
    sample_texture,
)


def sphere(radius=0.3, resolution=120, centre=(0.0, 0.0, 0.0)):
    mesh = o3d.geometry.TriangleMesh.create_sphere(radius=radius, resolution=resolution)
    return np.asarray(mesh.vertices) + np.asarray(centre), np.asarray(mesh.triangles)


def flat_texture_mesh(vertices, faces, value=0.5):
    uvs = np.full((1, 2), 0.5)
    return TexturedMesh.from_arrays(
        vertices, faces, uvs, np.zeros_like(faces), np.full((2, 2, 3), value), dtype=torch.float64
    )


def test_sphere_silhouette_area_and_depth_match_the_analytic_sphere():
    radius, distance = 0.3, 2.0
    camera = look_at((0, 0, distance), (0, 0, 0), intrinsics(320, 320, 30.0), 320, 320)
    vertices, faces = sphere(radius)
    view = render([flat_texture_mesh(vertices, faces)], camera)
    # silhouette: a disc of angular radius asin(r / D), image radius f tan(asin(r / D))
    focal = camera.K[0, 0]
    expected_area = np.pi * (focal * np.tan(np.arcsin(radius / distance))) ** 2
    assert view.mask.sum() == pytest.approx(expected_area, rel=0.01)
    # depth: z of the analytic ray-sphere intersection, within 1 mm. The mesh is a polyhedron inscribed in the sphere;
    # along grazing rays in the outermost pixel ring its facets lie millimetres off the sphere, so that ring is left
    # out.
    origins, directions = camera_rays(camera)
    b = (origins * directions).sum(1)
    c = (origins * origins).sum(1) - radius**2
    along = -b - np.sqrt(np.clip(b * b - c, 0, None))
    analytic = (along * (directions @ camera.R[2])).reshape(camera.height, camera.width)
    interior = cv2.erode(view.mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    assert interior.sum() > 0.97 * view.mask.sum()
    assert np.abs(view.depth[interior] - analytic[interior]).max() < 1e-3


def test_distorted_camera_rays_project_back_to_their_pixels():
    K = intrinsics(640, 480, 70.0)
    camera = look_at((0.3, 1.5, 3.0), (0, 1, 0), K, 640, 480, dist=np.array([-0.28, 0.09, 0.001, -0.0015, -0.012]))
    pixels = np.random.default_rng(0).uniform([0, 0], [639, 479], size=(500, 2))
    origins, directions = camera_rays(camera, pixels)
    points = origins + directions * np.random.default_rng(1).uniform(1, 5, size=(500, 1))
    assert np.abs(camera.project(points) - pixels).max() < 1e-4


def test_texture_lookup_hits_texel_centres_in_the_opengl_convention():
    texture = torch.arange(12, dtype=torch.float64).reshape(3, 4, 1)
    uv = torch.tensor([[0.5 / 4, 1 - 0.5 / 3], [3.5 / 4, 0.5 / 3], [2 / 4, 1 - 1 / 3]], dtype=torch.float64)
    values = sample_texture(texture, uv)[:, 0]
    assert values.tolist() == pytest.approx([0.0, 11.0, (1 + 2 + 5 + 6) / 4])  # top-left, bottom-right, a corner


def test_a_textured_quad_facing_the_camera_shows_its_texture_upright():
    camera = look_at((0, 0, 1.0), (0, 0, 0), intrinsics(64, 64, 60.0), 64, 64)
    half = np.tan(np.radians(30)) * 1.2  # wider than the view
    vertices = np.array([[-half, -half, 0], [half, -half, 0], [half, half, 0], [-half, half, 0]])
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    uvs = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    texture = np.zeros((8, 8, 3))
    texture[:4, :, 0] = 1.0  # top half of the image file red
    mesh = TexturedMesh.from_arrays(vertices, faces, uvs, faces, texture)
    image = render([mesh], camera, Lighting(ambient=1.0)).image.numpy()
    assert image[5, 32, 0] == pytest.approx(1.0) and image[58, 32, 0] == pytest.approx(0.0)  # red at the top


def test_gradients_wrt_vertices_and_texture_pass_gradcheck():
    camera = look_at((0.05, 0.02, 1.0), (0, 0, 0), intrinsics(12, 10, 40.0), 12, 10)
    vertices = torch.tensor(
        [[-0.4, -0.3, 0.0], [0.35, -0.25, 0.05], [0.05, 0.4, -0.05]], dtype=torch.float64, requires_grad=True
    )
    faces = torch.tensor([[0, 1, 2]])
    uvs = torch.tensor([[0.1, 0.1], [0.9, 0.2], [0.4, 0.85]], dtype=torch.float64)
    texture = torch.rand(5, 5, 3, dtype=torch.float64, generator=torch.Generator().manual_seed(0), requires_grad=True)

    def image(vertices, texture):
        mesh = TexturedMesh(vertices, faces, uvs, faces, texture)
        return render([mesh], camera, Lighting(direction=np.array([0.3, 0.5, 1.0]), ambient=0.3)).image

    assert render([TexturedMesh(vertices, faces, uvs, faces, texture)], camera).mask.sum() > 20
    assert torch.autograd.gradcheck(image, (vertices, texture), eps=1e-6, atol=1e-5)


def test_projected_dots_give_stereo_matching_valid_disparity_on_the_foreground():
    width, height, baseline = 320, 240, 0.12
    K = intrinsics(width, height, 60.0)
    left = look_at((-baseline / 2, 0, 2.0), (-baseline / 2, 0, 0), K, width, height, role="ir")
    right = look_at((baseline / 2, 0, 2.0), (baseline / 2, 0, 0), K, width, height, role="ir")
    scene = RayScene()
    scene.add(*sphere(0.35))
    wall = np.array([[-3, -3, -1.0], [3, -3, -1.0], [3, 3, -1.0], [-3, 3, -1.0]])
    scene.add(wall, np.array([[0, 1, 2], [0, 2, 3]]))
    rng = np.random.default_rng(0)
    pattern_camera = look_at((0, 0.05, 2.0), (0, 0.05, 0), intrinsics(640, 480, 70.0), 640, 480)
    projector = Projector(pattern_camera, dot_pattern(rng, 640, 480))
    albedo = np.array([0.7, 0.5])
    images = [render_ir(scene, albedo, camera, [projector], IRSensor(), rng) for camera in (left, right)]
    matcher = cv2.StereoSGBM_create(
        minDisparity=0,
        numDisparities=64,
        blockSize=7,
        P1=8 * 49,
        P2=32 * 49,
        uniquenessRatio=10,
        speckleWindowSize=50,
        speckleRange=2,
    )
    disparity = matcher.compute(*(np.round(image * 255).astype(np.uint8) for image in images)).astype(np.float32) / 16
    view = render([flat_texture_mesh(*sphere(0.35))], left)
    foreground = view.mask
    valid = disparity > 0
    assert valid[foreground].mean() >= 0.8
    expected = K[0, 0] * baseline / view.depth[foreground & valid]
    assert np.median(np.abs(disparity[foreground & valid] - expected)) < 0.5
