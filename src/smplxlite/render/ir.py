"""Infrared views of an active stereo rig: projectors cast a random dot pattern that IR cameras see, with projector
shadows and sensor noise, so that stereo matching has texture to lock on even on plain skin and cloth."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from smplxlite.geometry import Camera, camera_rays
from smplxlite.render.raycast import RayScene
from smplxlite.settings import schema_settings


@dataclass
class Projector:
    """A dot projector modelled as a pinhole: `camera` maps world points to pattern pixels (its width and height are
    the pattern's); pattern: (H, W) float32 in [0, 1]; power: irradiance of a lit dot 1 m away on a surface facing it,
    in image intensity units."""

    camera: Camera
    pattern: np.ndarray
    power: float = 6.0


@schema_settings("synthetic/ir_sensor")
class IRSensor:
    """ambient: IR irradiance everywhere (room light) in intensity units; read_noise: standard deviation of the
    additive noise; shot_noise: standard deviation of the signal-dependent noise at intensity 1; bits: quantisation."""

    ambient: float
    read_noise: float
    shot_noise: float
    bits: int


def dot_pattern(
    rng: np.random.Generator, width: int, height: int, density: float = 0.12, blur: float = 0.6
) -> np.ndarray:
    """(height, width) float32 pattern of random dots in [0, 1]: each pattern pixel is a dot with probability
    `density`, dots blurred by a Gaussian of `blur` pixels (the projector optics) and normalised to peak 1."""
    dots = (rng.random((height, width)) < density).astype(np.float32)
    if blur > 0:
        dots = cv2.GaussianBlur(dots, (0, 0), blur)
    return dots / max(float(dots.max()), 1e-6)


def render_ir(
    scene: RayScene,
    albedo: np.ndarray,
    camera: Camera,
    projectors: list[Projector],
    sensor: IRSensor,
    rng: np.random.Generator,
    rays: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """IR image (H, W) float32 in [0, 1] of `camera`.

    scene: the meshes; albedo: (G,) IR reflectance of each geometry of the scene. Each pixel sees
    albedo * (ambient + sum over projectors not in shadow of power * pattern * cos(incidence) / distance^2), plus
    read and shot noise, quantised to `sensor.bits`. rays: the camera's rays when already computed."""
    origins, directions = camera_rays(camera) if rays is None else rays
    hits = scene.cast(origins, directions)
    radiance = np.zeros(len(origins))
    lit = hits.hit
    points = origins[lit] + directions[lit] * hits.distance[lit, None]
    normals = hits.normal[lit]
    normals = np.where((normals * directions[lit]).sum(1, keepdims=True) > 0, -normals, normals)
    irradiance = np.full(len(points), sensor.ambient)
    for projector in projectors:
        to_projector = projector.camera.centre - points
        distance = np.linalg.norm(to_projector, axis=1)
        towards = to_projector / distance[:, None]
        cosine = (normals * towards).sum(1)
        facing = cosine > 0
        # shadow rays start just off the surface so that they do not hit their own triangle
        shadowed = scene.occluded(points + normals * 1e-4, towards, distance - 2e-4)
        camera_space = projector.camera.world_to_camera(points)
        pixels = projector.camera.project(points)
        inside = (camera_space[:, 2] > 0) & facing & ~shadowed
        dots = _bilinear(projector.pattern, pixels) * inside
        irradiance += projector.power * dots * np.clip(cosine, 0, None) / np.maximum(distance, 0.1) ** 2
    radiance[lit] = albedo[hits.geometry[lit]] * irradiance
    noisy = radiance + rng.normal(size=radiance.shape) * np.hypot(
        sensor.read_noise, sensor.shot_noise * np.sqrt(np.clip(radiance, 0, None))
    )
    levels = 2**sensor.bits - 1
    return (
        (np.round(np.clip(noisy, 0.0, 1.0) * levels) / levels).astype(np.float32).reshape(camera.height, camera.width)
    )


def _bilinear(image: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """Values of image (H, W) at pixels (P, 2) (u, v; pixel centres at integers), zero outside the image."""
    height, width = image.shape
    u, v = pixels[:, 0], pixels[:, 1]
    inside = (u >= 0) & (u <= width - 1) & (v >= 0) & (v <= height - 1)
    u, v = np.clip(u, 0, width - 1), np.clip(v, 0, height - 1)
    u0, v0 = np.minimum(np.floor(u).astype(int), width - 2), np.minimum(np.floor(v).astype(int), height - 2)
    fu, fv = u - u0, v - v0
    top = image[v0, u0] * (1 - fu) + image[v0, u0 + 1] * fu
    bottom = image[v0 + 1, u0] * (1 - fu) + image[v0 + 1, u0 + 1] * fu
    return np.where(inside, top * (1 - fv) + bottom * fv, 0.0)
