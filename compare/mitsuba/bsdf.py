"""The ``lightgap_phong`` Mitsuba BSDF: the local renderer's physical BRDF, importance-sampled.

The BRDF is exactly the one of docs/design.md §1 (and of :mod:`compare.mitsuba.mapping`):

.. math::

    f(ω_i, ω_o) = ρ_d/π + ρ_s · D(ω_i, ω_o),

    D_{phong} = (n+2)/(2π) · max(0, r·ω_o)ⁿ,   r = mirror of ω_i about the normal,

    D_{blinn-phong} = (n+8)/(8π) · max(0, n·h)ⁿ,   h = (ω_i + ω_o)/‖ω_i + ω_o‖.

``eval`` returns f·cos θ_o (Mitsuba's convention). Directions are in the
shading frame (the interpolated normal for smooth objects). The Phong
normalisation (n+2)/(2π) makes the albedo exactly ρ_s at normal incidence
(Lafortune & Willems 1994, "Using the modified Phong reflectance model for
physically based rendering"); Blinn-Phong's (n+8)/(8π) is the usual
approximation (Akenine-Möller et al., *Real-Time Rendering*, 3rd ed., §7.6),
whose albedo at normal incidence is 1.0243 (n = 1), 1.0748 (n = 10), 1.0181
(n = 100).

Sides
    One-sided: black when ω_i or ω_o is below the horizon, which includes the
    local renderer's light-below-surface rule (no diffuse *and* no specular
    light from a light behind the surface). Two-sided: both directions are
    mirrored to the front side (z → −z when ω_i is below), exactly like
    Mitsuba's ``twosided`` wrapper; reflection only, never transmission.

Sampling
    A lobe is chosen with probability proportional to its albedo (the mean over
    colour channels of ρ_d and ρ_s at the shading point); the diffuse lobe is
    sampled cosine-weighted, the Phong lobe ∝ cosⁿ α around r, the Blinn-Phong
    lobe by a half vector h ∝ cosⁿ θ_h around the normal (p(ω_o) = p(h)/(4 ω_o·h)).
    ``pdf`` is the mixture pdf of both strategies, so a sample's weight is
    always ``eval/pdf`` (samples that fall below the horizon have weight 0).

Parameters (the dict of :func:`compare.mitsuba.mapping.bsdf_dict`)

==========================  =========================================  ===============
name                        meaning                                    default
==========================  =========================================  ===============
``diffuse_reflectance``     ρ_d, per channel in [0, 1] (texture)       0.5
``specular_reflectance``    ρ_s, per channel in [0, 1] (texture)       0
``exponent``                n > 0 (float)                              32
``lobe``                    ``"phong"`` or ``"blinn-phong"``           ``"blinn-phong"``
``two_sided``               bool                                       false
==========================  =========================================  ===============

A material whose ρ_s is the constant 0 gets a diffuse-only plugin instance
(flags without the glossy component; the specular code is not traced into the
kernel at all), so forcing every material through the plugin costs nothing for
purely diffuse objects.

The plugin is written in Python: in the JIT variants (``llvm_ad_rgb``,
``cuda_ad_rgb``) it is traced into the rendering kernel; in ``scalar_rgb`` it is
called per sample (correct but about two orders of magnitude slower).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from .mapping import PLUGIN_NAME

__all__ = ["LOBES", "brdf_cos", "is_registered", "register"]

#: The lobes the plugin implements (the scene's ``model`` values).
LOBES = ("phong", "blinn-phong")

# The variants in which the plugin has been registered. The only module-level
# state of the Mitsuba layer: it makes register() idempotent per variant
# (mi.register_bsdf registers for the current variant only).
_REGISTERED_VARIANTS: set[str] = set()


def register() -> None:
    """Register ``lightgap_phong`` with Mitsuba for the current variant (idempotent).

    Raises
    ------
    RuntimeError
        No Mitsuba variant is set.
    """
    import mitsuba as mi

    variant = mi.variant()
    if variant is None:
        raise RuntimeError("no Mitsuba variant is set; call compare.mitsuba.variants.activate() before registering "
                           f"the {PLUGIN_NAME!r} BSDF")
    if variant in _REGISTERED_VARIANTS:
        return
    cls = _plugin_class()
    mi.register_bsdf(PLUGIN_NAME, lambda props: cls(props))
    _REGISTERED_VARIANTS.add(variant)


def is_registered(variant: str | None = None) -> bool:
    """Whether :func:`register` has run for ``variant`` (default: the current one)."""
    if variant is None:
        import mitsuba as mi

        variant = mi.variant()
    return variant in _REGISTERED_VARIANTS


# --------------------------------------------------------------------------- numpy reference


def brdf_cos(model: str, rho_d: npt.ArrayLike, rho_s: npt.ArrayLike, exponent: float, wi: npt.ArrayLike,
             wo: npt.ArrayLike, *, two_sided: bool = False) -> np.ndarray:
    """The plugin's ``eval`` in NumPy: f(ω_i, ω_o)·cos θ_o in the shading frame (normal = +z).

    Parameters
    ----------
    model : {"phong", "blinn-phong"}
    rho_d, rho_s : array_like, (3,)
        Diffuse and specular albedo per channel, in [0, 1].
    exponent : float
        n > 0.
    wi, wo : array_like, (..., 3)
        Unit directions towards the viewer and towards the light.
    two_sided : bool
        Mirror both directions to the front side when ω_i is below the horizon.

    Returns
    -------
    ndarray, (..., 3) float64
        Per channel, in sr⁻¹.
    """
    if model not in LOBES:
        raise ValueError(f"unknown lobe {model!r}; expected one of: {', '.join(LOBES)}")
    w_i = np.asarray(wi, dtype=np.float64)
    w_o = np.asarray(wo, dtype=np.float64)
    if two_sided:
        s = np.where(w_i[..., 2:3] < 0, -1.0, 1.0)
        w_i = w_i * np.concatenate([np.ones_like(s), np.ones_like(s), s], axis=-1)
        w_o = w_o * np.concatenate([np.ones_like(s), np.ones_like(s), s], axis=-1)
    n = float(exponent)
    cos_i, cos_o = w_i[..., 2], w_o[..., 2]
    if model == "phong":
        r = w_i * np.array([-1.0, -1.0, 1.0])
        c = np.sum(r * w_o, axis=-1)
        d = (n + 2) / (2 * np.pi) * np.maximum(c, 0.0) ** n
    else:
        h = w_i + w_o
        length = np.linalg.norm(h, axis=-1)
        c = np.where(length > 0, h[..., 2] / np.where(length > 0, length, 1.0), 0.0)
        d = (n + 8) / (8 * np.pi) * np.maximum(c, 0.0) ** n
    f = np.asarray(rho_d, dtype=np.float64) / np.pi + np.asarray(rho_s, dtype=np.float64) * d[..., None]
    ok = (cos_i > 0) & (cos_o > 0)
    return np.where(ok[..., None], f * cos_o[..., None], 0.0)


# --------------------------------------------------------------------------- the plugin


INV_PI = 1.0 / math.pi
INV_2PI = 0.5 / math.pi


def _parameters(props: Any) -> tuple[str, float, bool]:
    """The plugin's ``lobe``, ``exponent`` and ``two_sided`` from its ``mi.Properties``, checked.

    Raises
    ------
    ValueError
        A parameter is not one the plugin takes (the message names it).
    """
    lobe = props["lobe"] if "lobe" in props else "blinn-phong"
    if lobe not in LOBES:
        raise ValueError(f"{PLUGIN_NAME}: lobe {lobe!r} is not one of: {', '.join(LOBES)}")
    exponent = props["exponent"] if "exponent" in props else 32.0
    if isinstance(exponent, bool) or not isinstance(exponent, (int, float)) or not (
            math.isfinite(exponent) and exponent > 0):
        raise ValueError(f"{PLUGIN_NAME}: exponent {exponent!r} must be a finite number > 0")
    two_sided = props["two_sided"] if "two_sided" in props else False
    if not isinstance(two_sided, bool):
        raise ValueError(f"{PLUGIN_NAME}: two_sided {two_sided!r} must be true or false")
    return str(lobe), float(exponent), two_sided


def _lobe_constants(lobe: str, n: float) -> tuple[float, float, float]:
    """(normalisation of the lobe, of its sampling density (n+1)/(2π), 1/(n+1)) for exponent ``n``."""
    norm = (n + 2.0) * INV_2PI if lobe == "phong" else (n + 8.0) / (8.0 * math.pi)
    return norm, (n + 1.0) * INV_2PI, 1.0 / (n + 1.0)


def _plugin_class() -> type:
    """The plugin class for the current Mitsuba variant (``mi.BSDF`` differs per variant).

    The class is defined inside this function on purpose, which makes the
    function long: its base class ``mi.BSDF`` is the current variant's, so
    each variant needs a class of its own, made when :func:`register` runs
    for it. Its methods are the plugin's Dr.Jit code (traced into the
    rendering kernel in the JIT variants); the checks of its parameters and
    its constants are the module-level :func:`_parameters` and
    :func:`_lobe_constants`.
    """
    import drjit as dr
    import mitsuba as mi

    Flags = mi.BSDFFlags
    jit = not mi.variant().startswith("scalar")

    def _opaque(value: float) -> mi.Float | float:
        return dr.opaque(mi.Float, value) if jit else float(value)

    # long: the class is defined here, not at module level, for its base class is the current variant's
    # mi.BSDF (see the docstring); its methods are the plugin's kernel code
    class LightgapPhongBSDF(mi.BSDF):
        """Lambert + energy-normalised Phong / Blinn-Phong; see :mod:`compare.mitsuba.bsdf`."""

        def __init__(self, props: mi.Properties) -> None:
            mi.BSDF.__init__(self, props)
            self.m_lobe, self.m_exponent, self.m_two_sided = _parameters(props)
            two_sided = self.m_two_sided
            self.m_diffuse = props.get_texture("diffuse_reflectance", 0.5)
            self.m_specular = props.get_texture("specular_reflectance", 0.0)
            self.m_has_specular = bool(self.m_specular.is_spatially_varying() or self.m_specular.mean() > 0.0)
            sides = Flags.FrontSide | (Flags.BackSide if two_sided else Flags.Empty)
            components = [Flags.DiffuseReflection | sides]
            if self.m_has_specular:
                components.append(Flags.GlossyReflection | sides)
            self.m_components = components
            flags = components[0]
            for c in components[1:]:
                flags = flags | c
            self.m_flags = flags
            norm, pdf_norm, inv_n1 = _lobe_constants(self.m_lobe, self.m_exponent)
            # opaque in the JIT variants: materials that differ only in n share one compiled kernel
            self.m_n = _opaque(self.m_exponent)
            self.m_norm = _opaque(norm)
            self.m_pdf_norm = _opaque(pdf_norm)
            self.m_inv_n1 = _opaque(inv_n1)

        # ---- frames and lobes (all in the front-side shading frame)

        def _front(self, si_wi: mi.Vector3f,
                   wo: mi.Vector3f | None = None) -> tuple[mi.Vector3f, mi.Vector3f | None]:
            """(ω_i, ω_o) mirrored to the front side when two-sided."""
            if not self.m_two_sided:
                return si_wi, wo
            wi = mi.Vector3f(si_wi.x, si_wi.y, dr.abs(si_wi.z))
            if wo is not None:
                wo = mi.Vector3f(wo.x, wo.y, dr.mulsign(wo.z, si_wi.z))
            return wi, wo

        def _enabled(self, ctx: mi.BSDFContext) -> tuple[bool, bool]:
            has_d = ctx.is_enabled(Flags.DiffuseReflection, 0)
            has_s = self.m_has_specular and ctx.is_enabled(Flags.GlossyReflection, 1)
            return has_d, has_s

        def _spec_probability(self, rho_d: mi.Spectrum, rho_s: mi.Spectrum | None, has_d: bool,
                              has_s: bool) -> mi.Float:
            if not has_s:
                return mi.Float(0.0)
            if not has_d:
                return mi.Float(1.0)
            w_d = dr.mean(rho_d, axis=0)
            w_s = dr.mean(rho_s, axis=0)
            total = w_d + w_s
            return dr.select(total > 0, w_s / dr.maximum(total, 1e-30), 0.0)

        def _lobe_cos(self, wi: mi.Vector3f, wo: mi.Vector3f) -> tuple[mi.Float, mi.Float | None]:
            """cos of the lobe angle: r·ω_o (Phong) or n·h (Blinn-Phong), and ω_o·h for the pdf."""
            if self.m_lobe == "phong":
                r = mi.Vector3f(-wi.x, -wi.y, wi.z)
                return dr.dot(r, wo), None
            h = wi + wo
            len2 = dr.squared_norm(h)
            inv = dr.rsqrt(dr.maximum(len2, 1e-30))
            h = h * inv
            return dr.select(len2 > 0, h.z, 0.0), dr.dot(wo, h)

        def _eval_pdf_local(self, si: mi.SurfaceInteraction3f, wi: mi.Vector3f, wo: mi.Vector3f, has_d: bool,
                            has_s: bool, active: mi.Bool,
                            rho: tuple[mi.Spectrum, mi.Spectrum | None] | None = None) -> tuple[mi.Spectrum, mi.Float]:
            """(f·cos θ_o, mixture pdf) for front-side ω_i, ω_o; ``rho`` = (ρ_d, ρ_s) if already evaluated."""
            cos_o = mi.Frame3f.cos_theta(wo)
            active = active & (mi.Frame3f.cos_theta(wi) > 0) & (cos_o > 0)
            if rho is None:
                rho_d = self.m_diffuse.eval(si, active)
                rho_s = self.m_specular.eval(si, active) if has_s else None
            else:
                rho_d, rho_s = rho
            p_s = self._spec_probability(rho_d, rho_s, has_d, has_s)
            value = dr.zeros(mi.Spectrum)
            pdf = mi.Float(0.0)
            if has_d:
                value = rho_d * (cos_o * INV_PI)
                pdf = (1.0 - p_s) * (cos_o * INV_PI)
            if has_s:
                c, o_dot_h = self._lobe_cos(wi, wo)
                c = dr.maximum(c, 0.0)
                c_n = dr.select(c > 0, dr.exp2(self.m_n * dr.log2(dr.maximum(c, 1e-30))), 0.0)  # cⁿ
                value = value + rho_s * (self.m_norm * c_n * cos_o)
                lobe_pdf = self.m_pdf_norm * c_n
                if o_dot_h is not None:  # Blinn-Phong: p(ω_o) = p(h) / (4 ω_o·h)
                    lobe_pdf = dr.select(o_dot_h > 0, lobe_pdf / (4.0 * dr.maximum(o_dot_h, 1e-30)), 0.0)
                pdf = pdf + p_s * lobe_pdf
            return dr.select(active, value, 0.0), dr.select(active, pdf, 0.0)

        def _sample_cos_power(self, u: mi.Point2f) -> mi.Vector3f:
            """Direction about +z with density (n+1)/(2π)·cosⁿθ (inverse CDF cos θ = u^{1/(n+1)})."""
            t = dr.log(1.0 - u.x) * self.m_inv_n1  # log cos θ, <= 0
            cos_t = dr.exp(t)
            # 1 - cos θ = -expm1(t), accurate for the narrow lobes of large n
            one_minus = dr.select(t > -0.03, -t * (1.0 + t * (0.5 + t * (1.0 / 6.0 + t * (1.0 / 24.0)))), 1.0 - cos_t)
            sin_t = dr.safe_sqrt(one_minus * (1.0 + cos_t))
            s, c = dr.sincos(2.0 * math.pi * u.y)
            return mi.Vector3f(sin_t * c, sin_t * s, cos_t)

        # ---- the BSDF interface

        def sample(self, ctx: mi.BSDFContext, si: mi.SurfaceInteraction3f, sample1: mi.Float, sample2: mi.Point2f,
                   active: mi.Bool = True) -> tuple[mi.BSDFSample3f, mi.Spectrum]:
            has_d, has_s = self._enabled(ctx)
            bs = dr.zeros(mi.BSDFSample3f)
            if not (has_d or has_s):
                return bs, dr.zeros(mi.Spectrum)
            wi, _ = self._front(si.wi)
            active = active & (mi.Frame3f.cos_theta(wi) > 0)
            rho_d = self.m_diffuse.eval(si, active)
            rho_s = self.m_specular.eval(si, active) if has_s else None
            if has_s:
                choose_s = active & (sample1 < self._spec_probability(rho_d, rho_s, has_d, has_s))
                local = self._sample_cos_power(sample2)
                if self.m_lobe == "phong":
                    wo_s = mi.Frame3f(mi.Vector3f(-wi.x, -wi.y, wi.z)).to_world(local)
                else:
                    wo_s = mi.reflect(wi, local)
            else:
                choose_s = active & False
                wo_s = None
            if has_d:
                wo_d = mi.warp.square_to_cosine_hemisphere(sample2)
                wo = dr.select(choose_s, wo_s, wo_d) if has_s else wo_d
            else:
                wo = wo_s
            value, pdf = self._eval_pdf_local(si, wi, wo, has_d, has_s, active, (rho_d, rho_s))
            ok = active & (pdf > 0)
            if self.m_two_sided:
                wo = mi.Vector3f(wo.x, wo.y, dr.mulsign(wo.z, si.wi.z))
            bs.wo = wo
            bs.pdf = dr.select(ok, pdf, 0.0)
            bs.eta = 1.0
            bs.sampled_component = dr.select(choose_s, mi.UInt32(1), mi.UInt32(0))
            bs.sampled_type = dr.select(choose_s, mi.UInt32(+Flags.GlossyReflection),
                                        mi.UInt32(+Flags.DiffuseReflection))
            weight = dr.select(ok, value / dr.select(ok, pdf, 1.0), 0.0)
            return bs, weight

        def eval(self, ctx: mi.BSDFContext, si: mi.SurfaceInteraction3f, wo: mi.Vector3f,
                 active: mi.Bool = True) -> mi.Spectrum:
            has_d, has_s = self._enabled(ctx)
            if not (has_d or has_s):
                return dr.zeros(mi.Spectrum)
            wi, wo = self._front(si.wi, wo)
            return self._eval_pdf_local(si, wi, wo, has_d, has_s, active)[0]

        def pdf(self, ctx: mi.BSDFContext, si: mi.SurfaceInteraction3f, wo: mi.Vector3f,
                active: mi.Bool = True) -> mi.Float:
            has_d, has_s = self._enabled(ctx)
            if not (has_d or has_s):
                return mi.Float(0.0)
            wi, wo = self._front(si.wi, wo)
            return self._eval_pdf_local(si, wi, wo, has_d, has_s, active)[1]

        def eval_pdf(self, ctx: mi.BSDFContext, si: mi.SurfaceInteraction3f, wo: mi.Vector3f,
                     active: mi.Bool = True) -> tuple[mi.Spectrum, mi.Float]:
            has_d, has_s = self._enabled(ctx)
            if not (has_d or has_s):
                return dr.zeros(mi.Spectrum), mi.Float(0.0)
            wi, wo = self._front(si.wi, wo)
            return self._eval_pdf_local(si, wi, wo, has_d, has_s, active)

        def eval_diffuse_reflectance(self, si: mi.SurfaceInteraction3f, active: mi.Bool = True) -> mi.Spectrum:
            return self.m_diffuse.eval(si, active)

        def traverse(self, callback: mi.TraversalCallback) -> None:
            callback.put("diffuse_reflectance", self.m_diffuse, mi.ParamFlags.Differentiable)
            if self.m_has_specular:
                callback.put("specular_reflectance", self.m_specular, mi.ParamFlags.Differentiable)

        def to_string(self) -> str:
            return (f"LightgapPhongBSDF[lobe={self.m_lobe!r}, exponent={self.m_exponent:g}, "
                    f"two_sided={self.m_two_sided}, diffuse_reflectance={self.m_diffuse}, "
                    f"specular_reflectance={self.m_specular}]")

    return LightgapPhongBSDF
