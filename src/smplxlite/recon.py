"""Scans (DESIGN §1, stage 4): depth maps of all stereo pairs fused into a world point cloud, outliers removed,
normals oriented to the camera that saw them, Poisson surface reconstruction (open3d, or pymeshlab's screened
Poisson), low-density trimming, the largest component, decimation."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from smplxlite.io.cameras import Camera
from smplxlite.io.meshes import Mesh
from smplxlite.render.rays import pixel_grid

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ReconSettings:
    """voxel: metres of the point cloud's downsampling grid (0: none); outlier_neighbours, outlier_std: statistical
    outlier removal; normal_neighbours: points per normal fit; method: 'open3d' or 'pymeshlab'; depth: Poisson octree
    depth; density_quantile: fraction of lowest-density vertices trimmed (open3d); trim_distance: metres from the
    nearest point beyond which the surface is trimmed; max_hole: metres, the radius of a hole (see `holes`) above
    which the scan summary and the log report it (trimming opens holes where no camera looked; they are reported,
    not made up);
    target_faces: decimation target (0: none); min_points: fewer fused points than this means nobody is in view."""

    voxel: float = 0.004
    outlier_neighbours: int = 20
    outlier_std: float = 2.0
    normal_neighbours: int = 30
    method: str = "open3d"
    depth: int = 8
    density_quantile: float = 0.03
    trim_distance: float = 0.015
    max_hole: float = 0.05
    target_faces: int = 60000
    min_points: int = 2000


def depth_to_points(depth: np.ndarray, camera: Camera) -> np.ndarray:
    """World points (P, 3) of the valid (> 0) pixels of a depth map (H, W) along the axis of a pinhole camera
    without distortion (a rectified camera)."""
    pixels = pixel_grid(camera.width, camera.height)
    z = depth.reshape(-1).astype(np.float64)
    valid = z > 0
    normalised = (pixels[valid] - camera.K[:2, 2]) / np.diag(camera.K)[:2]
    local = np.c_[normalised * z[valid, None], z[valid]]
    return (local - camera.t) @ camera.R


def fuse(views: list[tuple[np.ndarray, Camera]], settings: ReconSettings):
    """An open3d point cloud with normals from (depth, rectified camera) views: each view's points get normals
    turned towards its camera, then all are merged, downsampled and cleaned of outliers."""
    import open3d as o3d

    merged = o3d.geometry.PointCloud()
    for depth, camera in views:
        points = depth_to_points(depth, camera)
        if len(points) < 10:
            continue
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
        cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(settings.normal_neighbours))
        cloud.orient_normals_towards_camera_location(camera.centre)
        merged += cloud
    if settings.voxel > 0 and len(merged.points):
        merged = merged.voxel_down_sample(settings.voxel)
    if len(merged.points) > settings.outlier_neighbours:
        merged, _ = merged.remove_statistical_outlier(settings.outlier_neighbours, settings.outlier_std)
    return merged


def reconstruct(cloud, settings: ReconSettings) -> Mesh:
    """Poisson surface of an oriented point cloud, trimmed to where points support it, its largest component,
    decimated to settings.target_faces."""
    import open3d as o3d

    if settings.method == "open3d":
        mesh, densities = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(cloud, depth=settings.depth)
        densities = np.asarray(densities)
        mesh.remove_vertices_by_mask(densities < np.quantile(densities, settings.density_quantile))
    elif settings.method == "pymeshlab":
        mesh = _pymeshlab_poisson(cloud, settings)
    else:
        raise ValueError(f"scan.method must be 'open3d' or 'pymeshlab', got '{settings.method}'")
    if settings.trim_distance > 0:
        from scipy.spatial import cKDTree

        distance, _ = cKDTree(np.asarray(cloud.points)).query(np.asarray(mesh.vertices))
        mesh.remove_vertices_by_mask(distance > settings.trim_distance)
    clusters, counts, _ = mesh.cluster_connected_triangles()
    clusters, counts = np.asarray(clusters), np.asarray(counts)
    if len(counts):
        mesh.remove_triangles_by_mask(clusters != np.argmax(counts))
        mesh.remove_unreferenced_vertices()
    if settings.target_faces and len(mesh.triangles) > settings.target_faces:
        mesh = mesh.simplify_quadric_decimation(settings.target_faces)
    mesh.compute_vertex_normals()
    return Mesh(np.asarray(mesh.vertices), np.asarray(mesh.triangles), vertex_normals=np.asarray(mesh.vertex_normals))


def holes(mesh: Mesh) -> np.ndarray:
    """Radii (metres, largest first) of the mesh's holes: each connected set of boundary edges (edges of one face),
    measured as the largest distance of its vertices from their centroid, the size that `max_hole` bounds."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from smplxlite.fit.surface import half_edges

    edges = half_edges(mesh.faces)
    count = len(mesh.vertices)
    boundary = edges[~np.isin(edges[:, 0] * count + edges[:, 1], edges[:, 1] * count + edges[:, 0])]
    if not len(boundary):
        return np.zeros(0)
    graph = coo_matrix((np.ones(len(boundary)), (boundary[:, 0], boundary[:, 1])), shape=(count, count))
    _, labels = connected_components(graph, directed=False)
    on_boundary = np.unique(boundary)
    radii = []
    for label in np.unique(labels[on_boundary]):
        points = mesh.vertices[on_boundary[labels[on_boundary] == label]]
        radii.append(np.linalg.norm(points - points.mean(0), axis=1).max())
    return np.sort(radii)[::-1]


def scan(views: list[tuple[np.ndarray, Camera]], settings: ReconSettings) -> Mesh | None:
    """The scan of one frame from its pairs' depth maps; None (with a warning) when too few points were found."""
    cloud = fuse(views, settings)
    if len(cloud.points) < settings.min_points:
        log.warning("only %d points fused (fewer than scan.min_points = %d): nobody in view; no scan written",
                    len(cloud.points), settings.min_points)
        return None
    return reconstruct(cloud, settings)


def _pymeshlab_poisson(cloud, settings: ReconSettings):
    """pymeshlab's screened Poisson on the same oriented points, returned as an open3d mesh."""
    import open3d as o3d
    import pymeshlab

    meshes = pymeshlab.MeshSet()
    meshes.add_mesh(pymeshlab.Mesh(vertex_matrix=np.asarray(cloud.points), v_normals_matrix=np.asarray(cloud.normals)))
    meshes.generate_surface_reconstruction_screened_poisson(depth=settings.depth, preclean=True)
    result = meshes.current_mesh()
    return o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(result.vertex_matrix()),
                                     o3d.utility.Vector3iVector(result.face_matrix()))


def scan_chunk(depth_dir, frames: list[int], settings: ReconSettings, out_dir) -> None:
    """Scans of `frames` from a depth folder of `smplxlite.stereo.depth_chunk`: out_dir/<frame>.ply, and
    out_dir/summary.tsv (frame, points, vertices, faces, holes, largest_hole_mm, holes_over_max, status). A frame
    with too few points is reported as empty; holes larger than settings.max_hole are reported in the log."""
    from pathlib import Path

    import pandas as pd

    from smplxlite.io.atomic import write_text_atomic
    from smplxlite.io.cameras import read_cameras_json
    from smplxlite.io.images import read_image
    from smplxlite.io.meshes import write_mesh

    depth_dir, out_dir = Path(depth_dir), Path(out_dir)
    cameras = read_cameras_json(depth_dir / "rectified.json")
    rows = []
    out_dir.mkdir(parents=True, exist_ok=True)
    for frame in frames:
        views = [(read_image(depth_dir / name / f"{frame:06d}_depth.exr")[..., 0], camera) for name, camera in cameras.items()]
        cloud = fuse(views, settings)
        row = {"frame": frame, "points": len(cloud.points), "vertices": 0, "faces": 0, "holes": 0, "largest_hole_mm": 0.0,
               "holes_over_max": 0, "status": "empty"}
        if len(cloud.points) >= settings.min_points:
            mesh = reconstruct(cloud, settings)
            write_mesh(out_dir / f"{frame:06d}.ply", mesh)
            radii = holes(mesh)
            over = int(np.sum(radii > settings.max_hole))
            row.update(vertices=len(mesh.vertices), faces=len(mesh.faces), holes=len(radii),
                       largest_hole_mm=round(float(radii.max(initial=0.0)) * 1000, 1), holes_over_max=over, status="ok")
            log.info("frame %d: %d points -> %d faces, %d holes", frame, len(cloud.points), len(mesh.faces), len(radii))
            if over:
                log.warning("frame %d: %d holes wider than scan.max_hole = %.0f mm (largest %.0f mm): parts no IR pair saw",
                            frame, over, settings.max_hole * 1000, radii.max() * 1000)
        else:
            log.warning("frame %d: only %d points fused (scan.min_points = %d): nobody in view; no scan written",
                        frame, len(cloud.points), settings.min_points)
        rows.append(row)
    write_text_atomic(out_dir / "summary.tsv", pd.DataFrame(rows).to_csv(sep="\t", index=False))
