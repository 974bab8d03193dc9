"""Scans (stage 4, docs/architecture.md): depth maps of all stereo pairs fused into a world point cloud, outliers
removed,
normals oriented to the camera that saw them, Poisson surface reconstruction (open3d, or pymeshlab's screened
Poisson), low-density trimming, the largest component, decimation."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from smplxlite.geometry import Camera, depth_to_points
from smplxlite.io.meshes import Mesh
from smplxlite.logs import Progress
from smplxlite.mesh import holes
from smplxlite.settings import schema_settings

log = logging.getLogger(__name__)


@schema_settings("scan")
class ScanSettings:
    """voxel: metres of the point cloud's downsampling grid (0: none); outlier_neighbours, outlier_std: statistical
    outlier removal; normal_neighbours: points per normal fit; method: 'open3d' or 'pymeshlab'; depth: Poisson octree
    depth; density_quantile: fraction of lowest-density vertices trimmed (open3d); trim_distance: metres from the
    nearest point beyond which the surface is trimmed; max_hole: metres, the radius of a hole (see `holes`) above
    which the scan summary and the log report it (trimming opens holes where no camera looked; they are reported,
    not made up);
    target_faces: decimation target (0: none); min_points: fewer fused points than this means nobody is in view."""

    voxel: float
    outlier_neighbours: int
    outlier_std: float
    normal_neighbours: int
    method: str
    depth: int
    density_quantile: float
    trim_distance: float
    max_hole: float
    target_faces: int
    min_points: int


def fuse(views: list[tuple[np.ndarray, Camera]], settings: ScanSettings):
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


@dataclass
class Reconstruction:
    """A scan and what its largest-component step dropped: dropped_components, the other connected components;
    dropped_area, their area in square metres (a large one is a part of the person cut off, not a floater)."""

    mesh: Mesh
    dropped_components: int
    dropped_area: float


def reconstruct(cloud, settings: ScanSettings) -> Reconstruction:
    """Poisson surface of an oriented point cloud, trimmed to where points support it, its largest component,
    decimated to settings.target_faces."""
    import open3d as o3d

    if settings.method == "open3d":
        # one thread: its parallel octree solve gives another surface each run (a hole's width moved by 1.1 mm
        # between two runs), and on a 30k-point scan is no faster on 2 cores (1.65 s against 1.70 s)
        mesh, densities = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(
            cloud, depth=settings.depth, n_threads=1
        )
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
    clusters, counts, areas = mesh.cluster_connected_triangles()
    clusters, counts, areas = np.asarray(clusters), np.asarray(counts), np.asarray(areas)
    dropped_components, dropped_area = max(len(counts) - 1, 0), 0.0
    if len(counts):
        largest = np.argmax(counts)
        dropped_area = float(areas.sum() - areas[largest])
        mesh.remove_triangles_by_mask(clusters != largest)
        mesh.remove_unreferenced_vertices()
    if settings.target_faces and len(mesh.triangles) > settings.target_faces:
        mesh = mesh.simplify_quadric_decimation(settings.target_faces)
    mesh.compute_vertex_normals()
    scan = Mesh(np.asarray(mesh.vertices), np.asarray(mesh.triangles), vertex_normals=np.asarray(mesh.vertex_normals))
    return Reconstruction(scan, dropped_components, dropped_area)


def _pymeshlab_poisson(cloud, settings: ScanSettings):
    """pymeshlab's screened Poisson on the same oriented points, returned as an open3d mesh."""
    import open3d as o3d
    import pymeshlab

    meshes = pymeshlab.MeshSet()
    meshes.add_mesh(pymeshlab.Mesh(vertex_matrix=np.asarray(cloud.points), v_normals_matrix=np.asarray(cloud.normals)))
    meshes.generate_surface_reconstruction_screened_poisson(depth=settings.depth, preclean=True)
    result = meshes.current_mesh()
    return o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(result.vertex_matrix()), o3d.utility.Vector3iVector(result.face_matrix())
    )


def scan_chunk(depth_dir, frames: list[int], settings: ScanSettings, out_dir) -> None:
    """Scans of `frames` from a depth folder of `smplxlite.stereo.depth_chunk` (read by `smplxlite.io.depth`; the
    scan uses the depth, whose invalid pixels are 0, and not the confidence): out_dir/<frame>.ply
    (`smplxlite.io.scans`) and out_dir/summary.tsv (`smplxlite.io.tables`, table 'scan': frame, points, vertices,
    faces, holes, largest_hole_mm, holes_over_max, dropped_components, dropped_area_cm2 (what the largest-component
    step dropped), status). A frame with too few points is reported as empty; holes larger than settings.max_hole
    are reported in the log."""
    from pathlib import Path

    from smplxlite.io.depth import read_depth, read_rectified_cameras
    from smplxlite.io.scans import write_scan
    from smplxlite.io.tables import write_summary

    depth_dir, out_dir = Path(depth_dir), Path(out_dir)
    cameras = read_rectified_cameras(depth_dir)
    rows = []
    out_dir.mkdir(parents=True, exist_ok=True)
    log.info("scanning %d frames from the depth of %d rectified IR pairs", len(frames), len(cameras))
    progress = Progress("scan frames", len(frames), log)
    for frame in frames:
        views = [(read_depth(depth_dir, name, frame)[0], camera) for name, camera in cameras.items()]
        cloud = fuse(views, settings)
        row = {
            "frame": frame,
            "points": len(cloud.points),
            "vertices": 0,
            "faces": 0,
            "holes": 0,
            "largest_hole_mm": 0.0,
            "holes_over_max": 0,
            "dropped_components": 0,
            "dropped_area_cm2": 0.0,
            "status": "empty",
        }
        if len(cloud.points) >= settings.min_points:
            reconstruction = reconstruct(cloud, settings)
            mesh = reconstruction.mesh
            write_scan(out_dir, frame, mesh)
            radii = holes(mesh.vertices, mesh.faces)
            over = int(np.sum(radii > settings.max_hole))
            row.update(
                vertices=len(mesh.vertices),
                faces=len(mesh.faces),
                holes=len(radii),
                largest_hole_mm=round(float(radii.max(initial=0.0)) * 1000, 1),
                holes_over_max=over,
                dropped_components=reconstruction.dropped_components,
                dropped_area_cm2=round(reconstruction.dropped_area * 1e4, 2),
                status="ok",
            )
            log.info(
                "frame %d: %d points -> %d faces, %d holes; %d other components dropped (%.1f cm^2)",
                frame,
                len(cloud.points),
                len(mesh.faces),
                len(radii),
                reconstruction.dropped_components,
                reconstruction.dropped_area * 1e4,
            )
            if over:
                log.warning(
                    "frame %d: %d holes wider than scan.max_hole = %.0f mm (largest %.0f mm): parts no IR pair saw",
                    frame,
                    over,
                    settings.max_hole * 1000,
                    radii.max() * 1000,
                )
        else:
            log.warning(
                "frame %d: only %d points fused (scan.min_points = %d): nobody in view; no scan written",
                frame,
                len(cloud.points),
                settings.min_points,
            )
        rows.append(row)
        progress.step()
    write_summary(out_dir, "scan", rows)
