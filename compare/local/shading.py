"""The shader: the reflection model at a point, and the three shading frequencies.

The shader knows nothing of triangles; it takes camera-space points, normals
and material indices and returns radiance terms. The frequencies decide where
it runs:

=========  ======================================================  =================================
shading    where the reflection model is evaluated                 what is interpolated (per sample)
=========  ======================================================  =================================
flat       once per triangle: face normal (v₂−v₁)×(v₃−v₁) at the   nothing: the colour is constant
           centroid, viewer and lights seen from the centroid
gouraud    once per vertex: vertex normal and position             the colours (perspective-correct)
phong      once per sample: interpolated, renormalised normal and  normal and position
           interpolated position
=========  ======================================================  =================================

Sidedness (Mitsuba's convention, the reference's ``diffuse``/``twosided``
and area emitters): with v the unit direction to the eye and n the normal
the shader gets, a point is *seen from the front* when n·v > 0. A one-sided
material seen from behind reflects nothing, ambient included: Mitsuba's
one-sided BSDFs return 0 for a back-facing ω_i, so the reference's constant
emitter leaves such points black too. A two-sided material flips n toward the
viewer. Emission (an ``area`` emitter) is seen from the front only, for both
kinds of material. A light contributes only where l·n > 0 with the (flipped)
normal, for the specular term too.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from types import ModuleType

import numpy as np

from ..lobes import ALBEDO_TABLE_SIZE, albedo_table
from ..scene import Scene
from . import arrays
from .arrays import Array, Namespace
from .lights import LocalLight, incident
from .reflection import diffuse_lobe, specular_lobe


@dataclass(frozen=True, eq=False)
class MaterialTable:
    """The scene's materials as arrays, one row per material used by an object.

    Attributes
    ----------
    names : tuple of str
    rho_a, rho_d, rho_s : ndarray, (M, 3)
        Ambient reflectance, diffuse albedo, specular albedo (per channel, [0, 1]).
    exponent : ndarray, (M,)
        Phong / Blinn-Phong exponent n.
    blinn : ndarray, (M,) bool
        Blinn-Phong (True) or Phong (False) lobe.
    two_sided : ndarray, (M,) bool
    emission : ndarray, (M, 3)
        Radiance of the front side [W·m⁻²·sr⁻¹] (0 for non-emissive materials).
    object_material : ndarray, (O,) int32
        Row of each object of the scene.
    albedo : ndarray, (M, T)
        The specular lobe's directional albedo A at T cosines evenly spaced in
        [0, 1] (:func:`compare.lobes.albedo_table`; zeros for a material
        without a specular term): what the exact sky term interpolates.
    """

    names: tuple[str, ...]
    rho_a: np.ndarray
    rho_d: np.ndarray
    rho_s: np.ndarray
    exponent: np.ndarray
    blinn: np.ndarray
    two_sided: np.ndarray
    emission: np.ndarray
    object_material: np.ndarray
    albedo: np.ndarray

    @property
    def models(self) -> frozenset:
        """The reflection models that some material with a specular term uses."""
        has_spec: np.ndarray = (self.rho_s > 0).any(axis=1)  # type: ignore[assignment]  # stubs: any(axis) may be bool
        return frozenset("blinn-phong" if b else "phong" for b, s in zip(self.blinn, has_spec, strict=True) if s)

    @classmethod
    def from_scene(cls, scene: Scene) -> MaterialTable:
        names = tuple(dict.fromkeys(o.material for o in scene.objects))
        mats = [scene.materials[n] for n in names]
        return cls(
            names=names,
            rho_a=np.array([m.rho_a for m in mats], dtype=np.float64).reshape(-1, 3),
            rho_d=np.array([m.rho_d for m in mats], dtype=np.float64).reshape(-1, 3),
            rho_s=np.array([m.rho_s for m in mats], dtype=np.float64).reshape(-1, 3),
            exponent=np.array([m.exponent for m in mats], dtype=np.float64),
            blinn=np.array([m.model == "blinn-phong" for m in mats], dtype=bool),
            two_sided=np.array([m.two_sided for m in mats], dtype=bool),
            emission=np.array([m.emission if m.is_emissive else (0.0, 0.0, 0.0) for m in mats],
                              dtype=np.float64).reshape(-1, 3),
            object_material=np.array([names.index(o.material) for o in scene.objects], dtype=np.int32),
            albedo=np.array([albedo_table(m.model, m.exponent) if m.has_specular else np.zeros(ALBEDO_TABLE_SIZE)
                             for m in mats], dtype=np.float64).reshape(-1, ALBEDO_TABLE_SIZE),
        )


@dataclass(eq=False)
class Shaded:
    """Radiance terms at shaded points (colours of the shader's array namespace).

    ``diffuse`` and ``specular`` hold one entry per light of ``lights`` (in
    that order) when the shader was asked for them per light, else a single
    entry summed over the lights; both are empty in a scene without lights.
    ``sky`` is what the ambient light, taken as a uniform sky of radiance L_a
    and unoccluded, reflects exactly: L_a·(ρ_d + ρ_s·A(θ_v)) in physical units
    (A the lobe's albedo toward the viewer at θ_v, :func:`compare.lobes.albedo_table`),
    against the local model's ρ_a·L_a (``ambient``); in classic units it is ``ambient``.
    """

    ambient_reflectance: object
    ambient: object
    emission: object
    sky: object = None
    diffuse: list = field(default_factory=list)
    specular: list = field(default_factory=list)


class Shader:
    """The reflection model of one scene, ready to run on arrays.

    Parameters
    ----------
    xp : namespace or module
        The array operations (:mod:`compare.local.arrays`): Dr.Jit arrays of
        a JIT variant or NumPy arrays; or ``mitsuba`` itself, for the
        namespace of its current variant.
    materials : MaterialTable
    lights : tuple of LocalLight
        The scene's non-ambient lights, camera space.
    ambient : ndarray, (3,)
        Total ambient radiance L_a [W·m⁻²·sr⁻¹].
    units : str
        ``"physical"`` or ``"classic"``.
    """

    def __init__(self, xp: Namespace | ModuleType, materials: MaterialTable, lights: tuple[LocalLight, ...],
                 ambient: np.ndarray, units: str) -> None:
        if not hasattr(xp, "gather"):  # the mitsuba module
            xp = arrays.for_variant(xp)
        self.xp = xp
        self.materials = materials
        self.lights = lights
        self.ambient_radiance = np.asarray(ambient, dtype=np.float64)
        self.units = units
        self.models = materials.models
        m = materials
        self._rho_a = xp.colours(m.rho_a)
        self._rho_d = xp.colours(m.rho_d)
        self._rho_s = xp.colours(m.rho_s)
        self._emission = xp.colours(m.emission)
        self._exponent = xp.floats(m.exponent)
        self._blinn = xp.bools(m.blinn)
        self._two_sided = xp.bools(m.two_sided)
        self._any_two_sided = bool(m.two_sided.any())
        self._any_emission = bool((m.emission > 0).any())
        self._albedo = xp.floats(m.albedo)
        self._albedo_size = int(m.albedo.shape[1])
        self._sky_lit = bool((self.ambient_radiance > 0).any()) and units == "physical"

    def shade(self, p: Array, n: Array, material: Array, active: Array, *, per_light: bool) -> Shaded:
        """Evaluate the reflection model at camera-space points.

        Parameters
        ----------
        p : vectors of ``xp``
            Shaded points, camera space [m] (the eye at the origin).
        n : vectors of ``xp``
            Unit normals, camera space, as the mesh orients them.
        material : unsigned integers of ``xp``
            Row of :class:`MaterialTable` of each point.
        active : booleans of ``xp``
            Points to shade; the others get 0.
        per_light : bool
            Keep the diffuse and specular terms of each light apart (to
            multiply them by a shadow test later).
        """
        xp = self.xp
        v = xp.normalize(-p)  # toward the eye, camera space
        cos_v = xp.dot(n, v)
        front = cos_v > 0
        if self._any_two_sided:
            two = xp.gather(self._two_sided, material, active)
            n = xp.select(two & ~front, -n, n)  # two-sided: the normal flipped toward the viewer
            seen = active & (front | two)
        else:
            seen = active & front
        zero = xp.zero_colour()
        rho_a = xp.gather(self._rho_a, material, seen)
        ambient = rho_a * xp.colour(self.ambient_radiance)
        out = Shaded(ambient_reflectance=rho_a, ambient=ambient,
                     emission=xp.gather(self._emission, material, active & front) if self._any_emission else zero,
                     sky=self._sky(material, seen, xp.abs(cos_v)) if self._sky_lit else
                     (ambient if self.units != "physical" else zero))
        if not self.lights:
            return out
        rho_d = xp.gather(self._rho_d, material, seen)
        has_spec = bool(self.models)
        if has_spec:
            rho_s = xp.gather(self._rho_s, material, seen)
            exponent = xp.gather(self._exponent, material, seen)
            blinn = xp.gather(self._blinn, material, seen)
        physical = self.units == "physical"
        kd = diffuse_lobe(self.units)
        diff_sum, spec_sum = zero, zero
        for light in self.lights:
            l_dir, value, _ = incident(xp, light, p, self.units)
            cos_l = xp.dot(n, l_dir)
            lit = seen & (cos_l > 0)  # no light from behind the surface
            # physical: f·E·(l·n); classic: k_d (l·n) L and k_s (·)ⁿ L
            diff = xp.select(lit, rho_d * (value * (kd * cos_l)), 0.0)
            if has_spec:
                lobe = specular_lobe(xp, n, l_dir, v, exponent, blinn, self.units, self.models)
                spec = xp.select(lit, rho_s * (value * (lobe * cos_l if physical else lobe)), 0.0)
            else:
                spec = zero
            if per_light:
                out.diffuse.append(diff)
                out.specular.append(spec)
            else:
                diff_sum = diff_sum + diff
                spec_sum = spec_sum + spec
        if not per_light:
            out.diffuse.append(diff_sum)
            out.specular.append(spec_sum)
        return out

    def _sky(self, material: Array, seen: Array, cos_v: Array) -> Array:
        """L_a·(ρ_d + ρ_s·A(θ_v)): the unoccluded uniform sky reflected exactly toward the viewer.

        ``cos_v`` = |n·v| (the normal flipped toward the viewer on two-sided
        materials); 0 where the point is not ``seen`` (a one-sided material
        from behind reflects nothing of the sky, as in the reference).
        """
        xp = self.xp
        albedo = xp.gather(self._rho_d, material, seen)
        if self.models:  # some material has a specular lobe
            a = xp.lookup(self._albedo, self._albedo_size, material, cos_v, seen)
            albedo = albedo + xp.gather(self._rho_s, material, seen) * a
        return xp.select(seen, albedo * xp.colour(self.ambient_radiance), 0.0)


def interpolate(values: Sequence[Array], lam: Sequence[Array]) -> Array:
    """Σ_i λ_i·values_i for three corner values and perspective-correct barycentrics λ."""
    return values[0] * lam[0] + values[1] * lam[1] + values[2] * lam[2]
