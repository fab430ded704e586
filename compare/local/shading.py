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

Textures (docs/design.md §8) modulate per fragment, in every frequency, as a
real-time pipeline's texture stage does (OpenGL's ``GL_MODULATE`` with the
specular term textured separately): the reflection model runs with a
textured ρ set to 1 (per triangle, vertex or sample), and
:meth:`Shader.fragment_terms` multiplies each interpolated term by the
texture's value at the fragment's texture coordinates, looked up with
:func:`compare.filtering.lookup` in the same float32 texels as the reference.
In Phong shading that is the physical BRDF at the point, as Mitsuba
evaluates it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

import numpy as np

from .. import filtering
from ..lobes import ALBEDO_TABLE_SIZE, albedo_table
from ..scene import Scene
from ..textures import Texture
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
    diffuse_texture, specular_texture, ambient_texture : ndarray, (M,) int32
        Index into ``textures`` of the material's ρ_d, ρ_s and ρ_a texels,
        −1 for a constant one (whose row above holds it; a textured row holds
        1). A textured material without its own ρ_a has ρ_a(uv) = ρ_d(uv) +
        ρ_s(uv) (``ambient_sum``), or k_a·color_diffuse(uv) (``ambient_texture``).
    ambient_sum : ndarray, (M,) bool
    textures : tuple of (texels, wrap_u, wrap_v, filter)
        The albedo texels (float32 (H, W, 3)) and how they are sampled.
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
    diffuse_texture: np.ndarray | None = None
    specular_texture: np.ndarray | None = None
    ambient_texture: np.ndarray | None = None
    ambient_sum: np.ndarray | None = None
    textures: tuple[tuple[np.ndarray, str, str, str], ...] = ()

    @property
    def models(self) -> frozenset:
        """The reflection models that some material with a specular term uses."""
        has_spec: np.ndarray = (self.rho_s > 0).any(axis=1)  # type: ignore[assignment]  # stubs: any(axis) may be bool
        return frozenset("blinn-phong" if b else "phong" for b, s in zip(self.blinn, has_spec, strict=True) if s)

    @property
    def textured(self) -> bool:
        return bool(self.textures)

    @classmethod
    def from_scene(cls, scene: Scene) -> MaterialTable:
        names = tuple(dict.fromkeys(o.material for o in scene.objects))
        mats = [scene.materials[n] for n in names]
        textures: list[tuple[np.ndarray, str, str, str]] = []

        def entry(texture: Texture | None, k: float | None) -> int:
            if texture is None or k is None:
                return -1
            textures.append((texture.texels(k), texture.wrap[0], texture.wrap[1], texture.filter))
            return len(textures) - 1

        tex_d = [entry(m.diffuse_texture, m.k_diffuse) for m in mats]
        tex_s = [entry(m.specular_texture, m.k_specular) for m in mats]
        own_ambient = [m.k_ambient is not None or m.color_ambient is not None for m in mats]
        # ρ_a = k_a·color_diffuse(uv) with k_ambient alone; ρ_d(uv) + ρ_s(uv) without either
        tex_a = [entry(m.diffuse_texture, m.k_ambient) if m.color_ambient is None else -1 for m in mats]
        a_sum = [m.is_textured and not own for m, own in zip(mats, own_ambient, strict=True)]

        def rows(values: list[np.ndarray], textured: list[bool]) -> np.ndarray:
            return np.array([np.ones(3) if t else v for v, t in zip(values, textured, strict=True)],
                            dtype=np.float64).reshape(-1, 3)

        return cls(
            names=names,
            rho_a=rows([m.rho_a for m in mats], [t >= 0 or s for t, s in zip(tex_a, a_sum, strict=True)]),
            rho_d=rows([m.rho_d for m in mats], [t >= 0 for t in tex_d]),
            rho_s=rows([m.rho_s for m in mats], [t >= 0 for t in tex_s]),
            exponent=np.array([m.exponent for m in mats], dtype=np.float64),
            blinn=np.array([m.model == "blinn-phong" for m in mats], dtype=bool),
            two_sided=np.array([m.two_sided for m in mats], dtype=bool),
            emission=np.array([m.emission if m.is_emissive else (0.0, 0.0, 0.0) for m in mats],
                              dtype=np.float64).reshape(-1, 3),
            object_material=np.array([names.index(o.material) for o in scene.objects], dtype=np.int32),
            albedo=np.array([albedo_table(m.model, m.exponent) if m.has_specular else np.zeros(ALBEDO_TABLE_SIZE)
                             for m in mats], dtype=np.float64).reshape(-1, ALBEDO_TABLE_SIZE),
            diffuse_texture=np.array(tex_d, dtype=np.int32),
            specular_texture=np.array(tex_s, dtype=np.int32),
            ambient_texture=np.array(tex_a, dtype=np.int32),
            ambient_sum=np.array(a_sum, dtype=bool),
            textures=tuple(textures),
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
    In a textured scene ``sky_diffuse`` and ``sky_specular`` hold its two
    parts L_a·ρ_d and L_a·ρ_s·A(θ_v) (each textured part modulated on its own).
    """

    ambient_reflectance: object
    ambient: object
    emission: object
    sky: object = None
    diffuse: list = field(default_factory=list)
    specular: list = field(default_factory=list)
    sky_diffuse: object = None
    sky_specular: object = None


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
        self._textures = _TextureArrays(xp, materials) if materials.textured else None

    def shade(self, p: Array, n: Array, material: Array, active: Array, *, per_light: bool,
              view: Array | None = None) -> Shaded:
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
        view : vectors of ``xp``, optional
            Unit directions toward the viewer, camera space; by default toward the eye, −p/|p| (a ray
            tracer's secondary hits give the reversed ray direction, :mod:`compare.whitted`).
        """
        xp = self.xp
        v = xp.normalize(-p) if view is None else view  # toward the eye (or the ray's origin), camera space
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
        if self._textures is not None and self._sky_lit:
            out.sky_diffuse, out.sky_specular = self._sky_parts(material, seen, xp.abs(cos_v))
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


    def _sky_parts(self, material: Array, seen: Array, cos_v: Array) -> tuple[Array, Array]:
        """(L_a·ρ_d, L_a·ρ_s·A(θ_v)): the sky term's diffuse and specular parts (textured scenes)."""
        xp = self.xp
        la = xp.colour(self.ambient_radiance)
        diffuse = xp.select(seen, xp.gather(self._rho_d, material, seen) * la, 0.0)
        if not self.models:
            return diffuse, xp.zero_colour()
        a = xp.lookup(self._albedo, self._albedo_size, material, cos_v, seen)
        return diffuse, xp.select(seen, xp.gather(self._rho_s, material, seen) * a * la, 0.0)

    def fragment_terms(self, shaded: Shaded, at: Callable[[Array], Array], frag: dict[str, Any],
                       valid: Array) -> dict[str, Any]:
        """The radiance terms at fragments: each term of ``shaded`` taken there by ``at`` (the frequency's
        interpolation), then modulated by the textures at the fragments' texture coordinates (module notes).

        Returns a dict: ``ambient``, ``emission``, ``rho_a``, ``sky`` (colours) and ``diffuse``,
        ``specular`` (lists of colours, as in ``shaded``).
        """
        out = {"ambient": at(shaded.ambient), "emission": at(shaded.emission),
               "rho_a": at(shaded.ambient_reflectance), "sky": at(shaded.sky),
               "diffuse": [at(x) for x in shaded.diffuse], "specular": [at(x) for x in shaded.specular]}
        if self._textures is None:
            return out
        xp, tex = self.xp, self._textures
        material = frag["material"]
        d = tex.value(tex.diffuse, material, frag["u"], frag["v"], valid)
        s = tex.value(tex.specular, material, frag["u"], frag["v"], valid)
        a = tex.value(tex.ambient, material, frag["u"], frag["v"], valid)
        rho_d = xp.select(d[0], d[1], xp.gather(self._rho_d, material, valid))
        rho_s = xp.select(s[0], s[1], xp.gather(self._rho_s, material, valid))
        summed = xp.gather(tex.ambient_sum, material, valid)
        rho_a = xp.select(summed, rho_d + rho_s, a[1])
        modulated = summed | a[0]
        out["diffuse"] = [xp.select(d[0], d[1] * x, x) for x in out["diffuse"]]
        out["specular"] = [xp.select(s[0], s[1] * x, x) for x in out["specular"]]
        out["ambient"] = xp.select(modulated, rho_a * out["ambient"], out["ambient"])
        out["rho_a"] = xp.select(modulated, rho_a * out["rho_a"], out["rho_a"])
        if shaded.sky_diffuse is not None:  # physical units, the sky lit
            sky = xp.select(d[0], d[1], 1.0) * at(shaded.sky_diffuse) + \
                xp.select(s[0], s[1], 1.0) * at(shaded.sky_specular)
            out["sky"] = xp.select(d[0] | s[0], sky, out["sky"])
        elif self.units != "physical":  # classic units: the sky term is the ambient term
            out["sky"] = out["ambient"]
        return out


class _TextureArrays:
    """The materials' texel atlas and texture indices as arrays of the variant (:mod:`compare.filtering`)."""

    def __init__(self, xp: Namespace, materials: MaterialTable) -> None:
        import mitsuba as mi

        self.xp = xp
        self.ops = filtering.DrJitOps(mi) if xp.jit else filtering.NumPyOps()
        atlas = filtering.pack(list(materials.textures))
        ops = self.ops
        self.table = ops.table(atlas["table"])
        self.width, self.height, self.base = (ops.ints(atlas[k]) for k in ("width", "height", "base"))
        self.wrap_u, self.wrap_v = ops.ints(atlas["wrap_u"]), ops.ints(atlas["wrap_v"])
        self.nearest = ops.ints(atlas["nearest"])
        assert materials.diffuse_texture is not None and materials.specular_texture is not None
        assert materials.ambient_texture is not None and materials.ambient_sum is not None
        self.diffuse, self.specular = ops.ints(materials.diffuse_texture), ops.ints(materials.specular_texture)
        self.ambient = ops.ints(materials.ambient_texture)
        self.ambient_sum = xp.bools(materials.ambient_sum)

    def value(self, index_table: Any, material: Array, u: Array, v: Array, active: Array) -> tuple[Array, Array]:
        """(whether the fragment's material has this texture, its value there) per fragment."""
        ops = self.ops
        k = ops.gather_int(index_table, material, active)
        has = active & (k >= 0)
        k = ops.select(has, k, 0)
        # sizes of 1 where no texture is looked up: an integer remainder by 0 traps
        width = ops.select(has, ops.gather_int(self.width, k, has), 1)
        height = ops.select(has, ops.gather_int(self.height, k, has), 1)
        value = filtering.lookup(ops, self.table, u, v, width=width, height=height,
                                 base=ops.gather_int(self.base, k, has),
                                 wrap_u=ops.gather_int(self.wrap_u, k, has), wrap_v=ops.gather_int(self.wrap_v, k, has),
                                 nearest=ops.gather_int(self.nearest, k, has) != 0, active=has)
        return has, value


def interpolate(values: Sequence[Array], lam: Sequence[Array]) -> Array:
    """Σ_i λ_i·values_i for three corner values and perspective-correct barycentrics λ."""
    return values[0] * lam[0] + values[1] * lam[1] + values[2] * lam[2]
