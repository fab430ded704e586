"""The Phong-term → Mitsuba mapping (docs/design.md §1), in one place.

==============================  ==============================  =============================
lecture term (shader uniform)   physical meaning                Mitsuba counterpart
==============================  ==============================  =============================
kDiffuse·colorDiffuse           diffuse albedo ρ_d, BRDF ρ_d/π  ``diffuse`` (no specular) or
                                                                the ``lightgap_phong`` plugin
kSpecular·colorSpecular, n      specular albedo ρ_s of the      ``lightgap_phong`` plugin
                                energy-normalised lobe          (``lobe`` phong/blinn-phong)
kAmbient·colorAmbient           ambient reflectance ρ_a         — (scales the ambient light
                                                                only, in the local model)
point light at lightPos         radiant intensity I [W/sr]      ``point``, ``intensity``
spot light                      I times the spot falloff        ``spot`` (axis = +z of
                                                                ``to_world``)
directional light lightDir      irradiance E [W/m²]             ``directional``, ``irradiance``
ambient light                   uniform sky radiance L_a        ``constant``, ``radiance``
area light / emission           radiance L_e of the front side  ``area`` on the same shape
``mirror``, reflectance R       perfect specular reflector      ``conductor`` (``none``: F = 1)
                                                                × R, ``twosided`` if two-sided
``dielectric``, ior, T          smooth interface, unpolarised   ``dielectric`` (int_ior, ext_ior
                                Fresnel, T at each crossing     1, specular_transmittance T)
==============================  ==============================  =============================

A textured colour (docs/design.md §8) maps to a :mod:`compare.mitsuba.textures`
texture of the albedo texels k·texture, always through the ``lightgap_phong``
plugin (a diffuse-only instance when ρ_s is 0).

The functions here return plain dicts for ``mi.load_dict``. Only
:func:`emitter_dict` and the textures of a textured material need Mitsuba: a
spot light's ``to_world`` is an ``mi.ScalarTransform4f``, a texture an
``mi.Texture`` of the current variant; the others need no variant.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

import numpy as np
import numpy.typing as npt

from .. import geometry
from ..scene import AmbientLight, AreaLight, DirectionalLight, Light, Material, PointLight, SpotLight
from ..textures import Texture

__all__ = ["PLUGIN_NAME", "area_emitter_dict", "bsdf_dict", "delta_bsdf_dict", "emitter_dict", "rgb"]

#: Name under which :mod:`compare.mitsuba.bsdf` registers the Phong/Blinn-Phong BSDF.
PLUGIN_NAME = "lightgap_phong"


def rgb(value: npt.ArrayLike) -> dict[str, Any]:
    """An RGB spectrum dict; values are linear and may exceed 1 for emitters."""
    return {"type": "rgb", "value": [float(x) for x in np.asarray(value, dtype=np.float64).reshape(3)]}


def bsdf_dict(material: Material, *, force_plugin: bool = False) -> dict[str, Any]:
    """Mitsuba BSDF for a material.

    A material without a specular term maps to Mitsuba's ``diffuse`` (exact:
    ρ_d/π), wrapped in ``twosided`` when ``two_sided``; otherwise (or with
    ``force_plugin``) to the project's ``lightgap_phong`` plugin with parameters
    ``diffuse_reflectance`` (ρ_d), ``specular_reflectance`` (ρ_s), ``exponent``
    (n), ``lobe`` (``"phong"`` | ``"blinn-phong"``) and ``two_sided``. A
    textured ρ_d or ρ_s is a :func:`compare.mitsuba.textures.mitsuba_texture`
    of ``k_diffuse·texture`` (``k_specular·texture``) for Mitsuba's current
    variant, always through the plugin. A ``mirror`` or ``dielectric`` maps to Mitsuba's own delta BSDFs
    whatever ``force_plugin`` says (:func:`delta_bsdf_dict`).
    """
    if material.is_delta:
        return delta_bsdf_dict(material)
    if material.has_specular or force_plugin or material.is_textured:
        return {
            "type": PLUGIN_NAME,
            "diffuse_reflectance": _reflectance(material.diffuse_texture, material.k_diffuse, material.rho_d),
            "specular_reflectance": _reflectance(material.specular_texture, material.k_specular, material.rho_s),
            "exponent": float(material.exponent),
            "lobe": material.model,
            "two_sided": bool(material.two_sided),
        }
    d = {"type": "diffuse", "reflectance": rgb(material.rho_d)}
    return {"type": "twosided", "bsdf": d} if material.two_sided else d


def delta_bsdf_dict(material: Material) -> dict[str, Any]:
    """Mitsuba's exact counterpart of a ``mirror`` or ``dielectric`` material.

    A mirror is a ``conductor`` of material ``none`` (Fresnel factor exactly 1) times its reflectance R,
    one-sided as Mitsuba's conductor (black from behind) unless ``two_sided``; a dielectric is Mitsuba's
    ``dielectric`` with ``int_ior`` = ior, ``ext_ior`` = 1 (the scene is vacuum) and
    ``specular_transmittance`` T: exact unpolarised Fresnel, both sides.
    """
    if material.model == "mirror":
        assert material.reflectance is not None  # read with the mirror
        d: dict[str, Any] = {"type": "conductor", "material": "none",
                             "specular_reflectance": rgb(material.reflectance)}
        return {"type": "twosided", "bsdf": d} if material.two_sided else d
    if material.model == "dielectric":
        return {"type": "dielectric", "int_ior": float(material.ior), "ext_ior": 1.0,
                "specular_transmittance": rgb(material.transmittance)}
    raise ValueError(f"material {material.name!r} ({material.model}) has no delta lobes")


def _reflectance(texture: Texture | None, k: float, constant: np.ndarray) -> Any:
    """The plugin's value of a reflectance: the constant RGB, or the texture's albedo texels k·texture."""
    if texture is None:
        return rgb(constant)
    from .textures import mitsuba_texture

    return mitsuba_texture(texture, k)


def area_emitter_dict(radiance: npt.ArrayLike) -> dict[str, Any]:
    """Mitsuba ``area`` emitter (front side only, like the local model's emission)."""
    return {"type": "area", "radiance": rgb(radiance)}


def emitter_dict(light: Light, mi: ModuleType) -> dict[str, Any] | None:
    """Mitsuba emitter for a light; ``None`` for area lights (they live on their shape) and dark lights.

    A light whose intensity, irradiance or radiance is zero emits nothing and is
    left out: Mitsuba's emitter sampling would otherwise spend samples on it.
    ``mi`` is the ``mitsuba`` module with a variant set (for transforms).
    """
    power = getattr(light, "intensity", None) or getattr(light, "irradiance", None) or getattr(light, "radiance", None)
    if power is not None and not any(float(x) > 0 for x in power):
        return None
    if isinstance(light, PointLight):
        return {"type": "point", "position": [float(x) for x in light.position], "intensity": rgb(light.intensity)}
    if isinstance(light, SpotLight):
        up = geometry.any_perpendicular(light.axis)
        to_world = mi.ScalarTransform4f().look_at(origin=list(light.position), target=list(light.target), up=list(up))
        return {
            "type": "spot",
            "to_world": to_world,
            "intensity": rgb(light.intensity),
            "cutoff_angle": float(light.cutoff_angle),
            "beam_width": float(light.beam_width),
        }
    if isinstance(light, DirectionalLight):
        return {"type": "directional", "direction": [float(x) for x in light.direction],
                "irradiance": rgb(light.irradiance)}
    if isinstance(light, AmbientLight):
        return {"type": "constant", "radiance": rgb(light.radiance)}
    if isinstance(light, AreaLight):
        return None
    raise TypeError(f"unknown light type {type(light).__name__}")
