"""Scenes simulated with numpy for the metric tests: no renderer needed.

Each factory returns plain arrays as the renderers would hand them over: local
images (deterministic), and independent passes of direct and global
illumination (each pass an unbiased estimate, with known multiplicative noise).
"""

from __future__ import annotations

import numpy as np
import pytest


def noisy_passes(image: np.ndarray, sigma: float, passes: int, rng: np.random.Generator) -> np.ndarray:
    """``passes`` unbiased estimates image · (1 + σ·n), n standard normal per pixel, channel and pass."""
    noise = rng.standard_normal((passes,) + image.shape)
    return image[None] * (1.0 + sigma * noise)


def integrating_sphere(*, albedo: float = 0.5, size: int = 16, passes: int = 8, sigma: float = 0.2,
                       bounces: int = 0, seed: int = 0, direct: float = 1.0) -> dict:
    """The inside of a closed diffuse sphere of albedo ρ lit from its centre.

    An isotropic point source at the centre gives every point the same direct
    radiance D; every bounce reaches every point with form factor 1, so the
    radiance after at most k bounces is G_k = D (1 + ρ + … + ρ^(k−1)) and the
    global radiance is G = D / (1 − ρ) everywhere.  Local illumination equals
    D (the source sees every point: no shadows).  Passes carry multiplicative
    Gaussian noise of relative standard deviation σ (kept positive by taking
    σ small).
    """
    rng = np.random.default_rng(seed)
    D = np.full((size, size, 3), direct)
    G = D / (1.0 - albedo)
    out = {
        "local": D.copy(),
        "local_shadowed": D.copy(),
        "direct_passes": np.abs(noisy_passes(D, sigma, passes, rng)),
        "global_passes": np.abs(noisy_passes(G, sigma, passes, rng)),
    }
    if bounces:
        G_k = [D * sum(albedo ** j for j in range(k)) for k in range(1, bounces + 1)]
        out["bounce_passes"] = np.stack([np.abs(noisy_passes(g, sigma, passes, rng)) for g in G_k])
    return out


def sphere_above_plane(*, size: int = 48, passes: int = 8, sigma: float = 0.1, seed: int = 0) -> dict:
    """A sphere floating above a plane lit by a point light from above.

    The lower part of the image is the plane (object 1) with an inverse-square
    irradiance falloff; a disc in the upper part is the sphere (object 2); the
    sphere's shadow on the plane is a disc where the light is occluded: there
    Lv = D = 0 while the local model (no shadow rays) still lights it.  Global
    illumination adds a little indirect light everywhere (5 % of the direct
    light, plus a fill in the shadow).  Returned with the shadow mask.
    """
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:size, 0:size] / (size - 1.0)
    ids = np.where(y > 0.45, 1, 0)
    sphere = (x - 0.5) ** 2 + (y - 0.25) ** 2 < 0.15 ** 2
    ids = np.where(sphere, 2, ids)
    shadow = (ids == 1) & ((x - 0.55) ** 2 + ((y - 0.72) / 0.6) ** 2 < 0.12 ** 2)
    r2 = (x - 0.5) ** 2 + (y - 0.2) ** 2 + 0.5
    plane = np.array([0.7, 0.6, 0.5]) * (1.0 / r2)[..., None]
    ball = np.array([0.3, 0.5, 0.8]) * np.clip(1.0 - ((x - 0.5) ** 2 + (y - 0.25) ** 2) / 0.15 ** 2, 0, 1)[..., None]
    L = np.where((ids == 1)[..., None], plane, np.where((ids == 2)[..., None], ball, 0.0))
    Lv = np.where(shadow[..., None], 0.0, L)
    D = Lv
    G = D + 0.05 * L + np.where(shadow[..., None], 0.02, 0.0)
    return {
        "local": L,
        "local_shadowed": Lv,
        "direct_passes": np.abs(noisy_passes(D, sigma, passes, rng)),
        "global_passes": np.abs(noisy_passes(G, sigma, passes, rng)),
        "object_id": ids,
        "object_names": ["background", "plane", "sphere"],
        "shadow": shadow,
    }


def smooth_image(size: int, seed: int = 0, low: float = 0.05, high: float = 2.0) -> np.ndarray:
    """A smooth positive RGB image (sums of low-frequency sinusoids), radiance in [low, high]."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:size, 0:size] / float(size)
    channels = []
    for _ in range(3):
        a, b, c, d = rng.uniform(0.5, 3.0, 4)
        channels.append(np.sin(a * x * 6.28 + c) * np.cos(b * y * 6.28 + d))
    img = np.stack(channels, axis=-1)
    img = (img - img.min()) / (img.max() - img.min())
    return low + (high - low) * img


def replicate_moments(w: np.ndarray, counts: np.ndarray):
    """(mean, cov) of one replicate with pass ``counts``: its re-weighted mean of passes (P, ...) and
    Σ w·Cov'(x̄, ȳ), the covariance of its means from the paired passes, Σ_p n_p (x_p − x')(y_p − y') / ((k − 1) k)."""
    k = counts.sum()
    weights = counts / k

    def mean(x: np.ndarray) -> np.ndarray:
        return np.tensordot(weights, x, axes=1)

    def cov(x: np.ndarray, y: np.ndarray) -> float:
        return float(np.sum(w * np.tensordot(counts, (x - mean(x)) * (y - mean(y)), axes=1)) / ((k - 1) * k))

    return mean, cov


@pytest.fixture
def sims():
    """The simulation factories of this file, for tests that need them."""

    class _Sims:
        integrating_sphere = staticmethod(integrating_sphere)
        sphere_above_plane = staticmethod(sphere_above_plane)
        smooth_image = staticmethod(smooth_image)
        noisy_passes = staticmethod(noisy_passes)

    return _Sims
