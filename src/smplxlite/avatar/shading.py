"""The studio's light as the avatar's textures hold it: one low-frequency irradiance, a function of the surface's
world normal shared by every texel, estimated from a subject's training frames, so that a new pose's texture can be
re-lit instead of keeping the training frames' shading (docs/avatar.md, "Shading").

A Lite-D texture is the captured colour: albedo times the irradiance that reached the surface from the studio's
fixed lights. Of the same texel, a limb turned towards the light in one frame and away in another gives two colours,
and the mean texture of the training frames holds their mean shading. A diffuse surface's irradiance under distant
light is, to within a few per cent, a polynomial of degree 2 in the unit normal (the first 9 spherical harmonics:
Ramamoorthi and Hanrahan 2001), so 9 numbers describe it for the whole subject; with them, a texel's colour in a
new pose is its mean colour times the ratio of the irradiance at its new normal to its mean training irradiance.

Written here because it is a few lines of least squares on arrays the avatar already has; no package fits an
irradiance to a texture atlas.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np

# the irradiance is floored here, relative to its mean: no surface of a lit studio is black, and a ratio of two
# irradiances must not divide by a value near zero where the polynomial dips below the true floor
MIN_IRRADIANCE = 0.05
# a re-lit texel's colour changes by at most this factor either way
MAX_RATIO = 4.0


def irradiance_basis(normals):
    """(..., 3) unit normals (numpy or torch) -> (..., 9) the polynomials of degree up to 2 on the sphere (the span
    of the spherical harmonics of bands 0 to 2): 1, x, y, z, xy, xz, yz, x^2 - y^2, 3 z^2 - 1."""
    x, y, z = normals[..., 0], normals[..., 1], normals[..., 2]
    terms = [x * 0 + 1, x, y, z, x * y, x * z, y * z, x * x - y * y, 3 * z * z - 1]
    return np.stack(terms, -1) if isinstance(normals, np.ndarray) else sys.modules["torch"].stack(terms, -1)


@dataclass
class Irradiance:
    """A subject's light: coefficients (9,) of `irradiance_basis`, scaled so that the training texels' mean
    irradiance is 1; fit_error: the root mean square of colour minus albedo times irradiance over the fitted texels
    (colour units, 0 to 1); spread: the standard deviation of the fitted irradiance over those texels, 0 for a light
    that shades every normal alike."""

    coefficients: np.ndarray
    fit_error: float
    spread: float

    def __call__(self, normals):
        """(..., 3) unit world normals (numpy or torch) -> (...,) irradiance, floored at MIN_IRRADIANCE."""
        basis = irradiance_basis(normals)
        if isinstance(normals, np.ndarray):
            return np.maximum(basis @ self.coefficients, MIN_IRRADIANCE)
        coefficients = sys.modules["torch"].as_tensor(self.coefficients, dtype=normals.dtype, device=normals.device)
        return (basis @ coefficients).clamp(min=MIN_IRRADIANCE)


def fit_irradiance(
    colours: np.ndarray, normals: np.ndarray, weights: np.ndarray, iterations: int = 30, ridge: float = 1e-3
) -> Irradiance:
    """The irradiance shared by every texel from F frames of P texels: colours (F, P, 3) in [0, 1], normals (F, P, 3)
    unit world normals of the texels' surface, weights (F, P) >= 0 (0: the frame did not see the texel).

    Alternating least squares of colour = albedo (P, 3) x irradiance(normal): the albedo of each texel given the
    light in closed form, then the light's 9 coefficients given the albedos by a linear solve (with a ridge of
    `ridge` times the system's mean diagonal towards a uniform light, which holds directions that no texel's normal
    moves along). Only texels seen in two frames or more carry information on the light; the others fit any light."""
    colours, normals = np.asarray(colours, np.float64), np.asarray(normals, np.float64)
    weights = np.asarray(weights, np.float64)
    basis = irradiance_basis(normals)  # (F, P, 9)
    seen = weights.sum(0)
    albedo = (weights[..., None] * colours).sum(0) / np.maximum(seen, 1e-12)[:, None]
    coefficients = np.eye(9)[0]
    for _ in range(iterations):
        # light given albedo: sum over frames, texels and channels of w (c - a * (Y . k))^2
        shade_rows = basis * (weights * (albedo**2).sum(-1)[None])[..., None]
        system = np.einsum("fpi,fpj->ij", shade_rows, basis)
        target = np.einsum("fpi,fp->i", basis, weights * (colours * albedo[None]).sum(-1))
        damping = ridge * np.trace(system) / 9.0
        uniform = coefficients[0] * np.eye(9)[0]
        coefficients = np.linalg.solve(system + damping * np.eye(9), target + damping * uniform)
        irradiance = np.maximum(basis @ coefficients, MIN_IRRADIANCE * abs(coefficients[0]))
        scale = (weights * irradiance).sum() / max(weights.sum(), 1e-12)
        coefficients, irradiance = coefficients / scale, irradiance / scale
        # albedo given light
        albedo = (weights[..., None] * irradiance[..., None] * colours).sum(0) / np.maximum(
            (weights * irradiance**2).sum(0), 1e-12
        )[:, None]
    light = Irradiance(coefficients, 0.0, 0.0)
    irradiance = light(normals)
    residual = colours - albedo[None] * irradiance[..., None]
    total = max(weights.sum(), 1e-12)
    error = float(np.sqrt((weights[..., None] * residual**2).sum() / (3 * total)))
    mean = (weights * irradiance).sum() / total
    spread = float(np.sqrt((weights * (irradiance - mean) ** 2).sum() / total))
    return Irradiance(coefficients, error, spread)


def relight_ratio(light: Irradiance, normals, mean_irradiance):
    """(...,) the factor that takes a texel's mean training colour to its colour at new world normals (..., 3):
    irradiance(normal) / the texel's mean training irradiance (...,), within 1 / MAX_RATIO and MAX_RATIO (numpy
    or torch, as the inputs)."""
    if isinstance(normals, np.ndarray):
        return np.clip(light(normals) / np.maximum(mean_irradiance, MIN_IRRADIANCE), 1.0 / MAX_RATIO, MAX_RATIO)
    return (light(normals) / mean_irradiance.clamp(min=MIN_IRRADIANCE)).clamp(1.0 / MAX_RATIO, MAX_RATIO)
