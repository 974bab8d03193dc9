"""Vertex normals on the CPU: `smplxlite.mesh.vertex_normals` of numpy arrays and of torch tensors, and open3d's
`compute_vertex_normals` (the mesh built from the same arrays, included), on spheres of the sizes the stages use
(the Lite mesh's 13k vertices, a decimated scan's 30k, a raw scan's 80k), faces in a random order as a scan's are.

Prints TSV rows: implementation, vertices, faces, dtype, median milliseconds per call, largest difference from the
numpy result. Usage: python benchmarks/normals.py [--threads N] [--repeats R]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import open3d as o3d
import torch

from smplxlite.mesh import vertex_normals


def median_ms(function, repeats: int) -> float:
    function()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return float(np.median(times) * 1000)


def open3d_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(vertices), o3d.utility.Vector3iVector(faces))
    return np.asarray(mesh.compute_vertex_normals().vertex_normals)


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=40)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print("implementation\tvertices\tfaces\tdtype\tms_per_call\tmax_difference")
    for resolution in (81, 122, 200):  # 13k, 30k and 80k vertices
        sphere = o3d.geometry.TriangleMesh.create_sphere(radius=1.0, resolution=resolution)
        vertices = np.asarray(sphere.vertices)
        faces = np.asarray(sphere.triangles)[np.random.default_rng(0).permutation(len(sphere.triangles))]
        faces = faces.astype(np.int64)
        for dtype in (np.float64, np.float32):
            points = vertices.astype(dtype)
            reference = vertex_normals(points, faces)
            tensors = torch.as_tensor(points), torch.as_tensor(faces)
            candidates = {
                "numpy": lambda: vertex_normals(points, faces),
                "torch": lambda: vertex_normals(*tensors).numpy(),
            }
            if dtype == np.float64:
                candidates["open3d"] = lambda: open3d_normals(points, faces)
            for name, function in candidates.items():
                difference = float(np.abs(function() - reference).max())
                milliseconds = median_ms(function, args.repeats)
                print(
                    f"{name}\t{len(points)}\t{len(faces)}\t{np.dtype(dtype).name}\t{milliseconds:.2f}\t{difference:.1e}"
                )


if __name__ == "__main__":
    main()
