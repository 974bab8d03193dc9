"""What a job imports: the stages that need no torch must not import it (about 2 s per job, docs/architecture.md,
Imports), and the names that the packages import on first use resolve to the same objects."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest
import torch

# the library modules of the rule scripts whose stages compute without torch (workflow/scripts/)
TORCH_FREE = (
    "smplxlite.io.capture",
    "smplxlite.calibration",
    "smplxlite.segmentation",
    "smplxlite.stereo",
    "smplxlite.scan",
    "smplxlite.keypoints2d",
    "smplxlite.triangulation",
    "smplxlite.texture",  # the mean texture
    "smplxlite.evaluation",  # the dataset tables
    "smplxlite.avatar.tables",
)


def _probe(code: str) -> str:
    """What `code` prints, run in a fresh interpreter (whose modules are only those it imports)."""
    result = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, check=True)
    return result.stdout.strip()


def test_the_stages_without_torch_do_not_import_it():
    imports = "; ".join(f"import {module}" for module in TORCH_FREE)
    printed = _probe(f"{imports}; import sys; print(sorted(m for m in ('torch', 'torchvision') if m in sys.modules))")
    assert printed == "[]", printed


def test_the_names_imported_on_first_use_are_the_modules_own():
    from smplxlite import avatar, body, geometry, texture
    from smplxlite.avatar.data import load_dataset
    from smplxlite.body.lbs import LBS
    from smplxlite.geometry.projection import Projection
    from smplxlite.texture.refine import RefineOptions

    assert geometry.Projection is Projection and body.LBS is LBS
    assert texture.RefineOptions is RefineOptions and avatar.load_dataset is load_dataset
    assert set(avatar.__all__) <= set(dir(avatar)) | {"ActionInputs", "AvatarDataset", "build_dataset", "load_dataset"}
    assert set(texture.__all__) <= set(dir(texture)) | {"RefineOptions", "Refinement"}
    assert set(geometry.__all__) <= set(dir(geometry)) | {"Projection"}
    with pytest.raises(AttributeError, match="has no attribute 'Projector'"):
        geometry.Projector  # noqa: B018


def test_vertex_normals_of_numpy_arrays_are_those_of_tensors():
    from smplxlite.mesh import vertex_normals

    rng = np.random.default_rng(0)
    vertices, faces = rng.normal(size=(200, 3)), rng.integers(0, 200, (400, 3))
    faces[:10] = [0, 0, 1]  # degenerate faces add nothing
    from_numpy = vertex_normals(vertices, faces)
    from_torch = vertex_normals(torch.as_tensor(vertices), torch.as_tensor(faces)).numpy()
    assert from_numpy.dtype == np.float64 and vertex_normals(vertices.astype(np.float32), faces).dtype == np.float32
    np.testing.assert_allclose(from_numpy, from_torch, atol=1e-12)
    assert np.allclose(np.linalg.norm(from_numpy[np.unique(faces[10:])], axis=1), 1.0)


@pytest.mark.parametrize("optimiser", ["smplxlite.adam.Adam", "torch.optim.Adam"])
def test_only_torch_optim_imports_the_compiler_package(optimiser):
    """The reason for smplxlite.adam: if torch.optim stops importing torch._dynamo, the project can use it again."""
    module, name = optimiser.rsplit(".", 1)
    printed = _probe(f"""
        import sys, torch
        from {module} import {name}
        parameter = torch.nn.Parameter(torch.ones(2))
        optimiser = {name}([parameter], lr=0.1)
        parameter.sum().backward()
        optimiser.step()
        print("torch._dynamo" in sys.modules)
    """)
    assert printed == str(optimiser == "torch.optim.Adam"), printed


def test_a_texture_refinement_does_not_import_the_compiler_package():
    """torch.optim's first optimiser imports torch._dynamo (0.7 to 1.9 s, smplxlite.adam); a texture job must not."""
    printed = _probe("""
        import sys
        import numpy as np
        import open3d as o3d
        from smplxlite.geometry import camera_rays
        from smplxlite.mesh import per_triangle_atlas
        from smplxlite.render import RayScene
        from smplxlite.testing import camera_ring
        from smplxlite.texture import View
        from smplxlite.texture.refine import RefineOptions, refine

        sphere = o3d.geometry.TriangleMesh.create_sphere(0.3, 10)
        vertices, faces = np.asarray(sphere.vertices) + [0.0, 1.0, 0.0], np.asarray(sphere.triangles)
        camera = camera_ring(1)[0]
        scene = RayScene()
        scene.add(vertices, faces)
        hit = scene.cast(*camera_rays(camera)).hit.reshape(camera.height, camera.width)
        image = np.where(hit[..., None], 0.6, 0.0).astype(np.float32)
        uvs, uv_faces = per_triangle_atlas(faces, 64)
        options = RefineOptions(2, 0.01, 1e-4, 1.0, 1.0, 0.002, 1)
        grey = np.full((64, 64, 3), 0.5, np.float32)
        refine(vertices, faces, uvs, uv_faces, grey, [View("c", camera, image, hit)], options)
        print("torch._dynamo" in sys.modules)
    """)
    assert printed == "False", printed
