"""What the local renderer returns: :class:`LocalImage`, a frame's radiance terms and geometric buffers."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import frozen_array
from ..scene import Camera

__all__ = ["LocalImage", "sky_image"]


@dataclass(frozen=True, eq=False)
class LocalImage:
    """One local-illumination frame and its buffers.

    Every image is H × W, float32, linear, in Mitsuba's units (W·m⁻²·sr⁻¹ per
    RGB channel in ``physical`` units), and box-filtered like the reference:
    each pixel is the mean over its ``spp`` sub-pixel samples, a sample that
    sees the background counting 0 (except in ``emission``, where it sees the
    ambient sky). The geometric buffers (``object_id``, ``depth``,
    ``normal``, ``alpha``) do not depend on the shading options: frames of
    one :class:`LocalRenderer` share the same arrays.

    Attributes
    ----------
    total : ndarray, (H, W, 3)
        ambient + diffuse + specular + emission.
    ambient : ndarray, (H, W, 3)
        ρ_a·L_a (unshadowed, even with ``shadows``), equal to
        ``rho_a * L_a`` per channel.
    diffuse, specular : ndarray, (H, W, 3)
        The diffuse and specular terms summed over the lights.
    emission : ndarray, (H, W, 3)
        Emitters seen directly: emissive surfaces from their front side,
        and the ambient sky L_a where a sample sees no surface (the
        reference's ``constant`` emitter is visible to the camera too).
    object_id : ndarray, (H, W) int32
        0 for the background, i + 1 for ``scene.objects[i]``: the object
        most of the pixel's samples see (ties: an object before the
        background, then the smaller id).
    depth : ndarray, (H, W) float32
        Distance from the eye to the visible surface [m], the mean over the
        pixel's samples with 0 for those that see no surface, like
        Mitsuba's ``depth`` AOV, which measures from the near plane instead
        (subtract near_clip/d_z per sample, d the camera-space ray).
    normal : ndarray, (H, W, 3) float32
        Shading normal (interpolated vertex normal, the face normal on
        faceted meshes), camera space (+x left, +y up, +z forward), not
        flipped toward the viewer; the mean of unit vectors, so shorter than
        1 on silhouettes.
    rho_a : ndarray, (H, W, 3) float32
        Ambient reflectance ρ_a where the ambient term applies (0 on the
        background and on one-sided surfaces seen from behind), filtered
        and, for Gouraud, interpolated like the ambient term itself.
    alpha : ndarray, (H, W) float32
        Fraction of the pixel's samples that see a surface.
    sky : ndarray, (H, W, 3) float32
        What the ambient light, a uniform sky of radiance L_a, would reflect
        exactly if nothing occluded it: L_a·(ρ_d + ρ_s·A(θ_v)) on the surfaces
        seen (A the specular lobe's albedo toward the viewer; 0 on the
        background and one-sided surfaces seen from behind), in physical units;
        the ambient term in classic units. Unshadowed, like ``ambient``: the
        exact counterpart of ρ_a·L_a (docs/design.md §4).
    shading, units : str
    shadows : bool
    spp : int
        Sub-pixel samples per pixel.
    """

    total: np.ndarray
    ambient: np.ndarray
    diffuse: np.ndarray
    specular: np.ndarray
    emission: np.ndarray
    object_id: np.ndarray
    depth: np.ndarray
    normal: np.ndarray
    rho_a: np.ndarray
    alpha: np.ndarray
    sky: np.ndarray
    shading: str
    units: str
    shadows: bool
    spp: int

    def layers(self) -> dict[str, np.ndarray]:
        """Every image by name (for an EXR writer): the radiance terms and the buffers."""
        names = ("total", "ambient", "diffuse", "specular", "emission",
                 "object_id", "depth", "normal", "rho_a", "alpha", "sky")
        return {n: getattr(self, n) for n in names}


def sky_image(camera: Camera, ambient: np.ndarray, *, shading: str, units: str, shadows: bool, spp: int) -> LocalImage:
    """The frame of a scene without objects: every sample sees the ambient sky L_a, nothing is shaded."""
    h, w = camera.height, camera.width
    zero = frozen_array(np.zeros((h, w, 3), np.float32))
    sky = frozen_array(np.broadcast_to(np.asarray(ambient, np.float32), (h, w, 3)).copy())
    flat = frozen_array(np.zeros((h, w), np.float32))
    return LocalImage(total=sky, ambient=zero, diffuse=zero, specular=zero, emission=sky,
                      object_id=frozen_array(np.zeros((h, w), np.int32)), depth=flat, normal=zero, rho_a=zero,
                      alpha=flat, sky=zero, shading=shading, units=units, shadows=shadows, spp=spp)
