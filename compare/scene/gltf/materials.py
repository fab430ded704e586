"""glTF ``pbrMetallicRoughness`` materials as the lecture's Blinn-Phong materials (docs/design.md §8).

With base colour b (``baseColorFactor`` × ``baseColorTexture``, linear),
metallic m, roughness r:

==========================  ===============================================================
lightgap                    from glTF
==========================  ===============================================================
ρ_d = k_diffuse·color_d     (1 − m)·b·s_d
ρ_s = k_specular·color_s    F0·s_s, F0 = mix(0.04, b, m) = 0.04·(1 − m) + m·b (the
                            spec's dielectric F0, its metal's base colour)
exponent n                  2/α² − 2 with α = r² (the Blinn-Phong lobe whose Beckmann
                            slope distribution has roughness α: Walter et al. 2007,
                            "Microfacet models for refraction", eq. 30), in [1, 10⁴]
s_s, s_d                    the largest factors ≤ 1 with max ρ_d + A_max(n)·max ρ_s ≤ 1 in
                            every channel (the energy check; a texture taken at its
                            largest possible texel, 1): s_s first, then s_d
emission                    emissiveFactor × KHR_materials_emissive_strength, times
                            ``emission_scale`` (nits → W·m⁻²·sr⁻¹: 1/683 by default)
two_sided                   doubleSided
==========================  ===============================================================

Not modelled, each with a warning naming the material: ``metallicRoughnessTexture``
(the factors are used), ``normalTexture``, ``occlusionTexture`` (ambient
occlusion is part of what the gap measures), ``emissiveTexture`` (the factor
alone), ``alphaMode`` MASK and BLEND (drawn opaque: both renderers see every
triangle), ``KHR_texture_transform``. A primitive without a material gets
glTF's default material (white, metallic 1, roughness 1).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ...errors import SceneIssue
from ...lobes import lobe_albedo_max
from .container import GltfFile
from .schema import pointer

__all__ = ["EXPONENT_RANGE", "F0_DIELECTRIC", "exponent_from_roughness", "lecture_material"]

#: The dielectric Fresnel reflectance at normal incidence glTF's BRDF uses (an index of refraction of 1.5).
F0_DIELECTRIC = 0.04
#: The Blinn-Phong exponents a roughness maps to (r = 0 would be a mirror: n infinite).
EXPONENT_RANGE = (1.0, 1e4)
#: glTF sampler filters and wraps → lightgap's.
_WRAP = {10497: "repeat", 33648: "mirror", 33071: "clamp"}
_FILTER = {9728: "nearest", 9729: "bilinear"}


def exponent_from_roughness(roughness: float) -> float:
    """n = 2/α² − 2, α = roughness², clamped to :data:`EXPONENT_RANGE`."""
    alpha = max(float(roughness), 1e-6) ** 2
    return float(np.clip(2.0 / alpha**2 - 2.0, *EXPONENT_RANGE))


def _energy_scales(diffuse_max: np.ndarray, f0_max: np.ndarray, n: float) -> tuple[float, float]:
    """(s_d, s_s): the largest scales ≤ 1 with s_d·D + A_max(n)·s_s·S ≤ 1 per channel (module notes)."""
    a = lobe_albedo_max("blinn-phong", n) * (1 + 1e-6)  # a hair under the bound, never over
    s_s = min(1.0, 1.0 / float(a * f0_max.max())) if f0_max.max() > 0 else 1.0
    room = 1.0 - a * s_s * f0_max
    with np.errstate(divide="ignore", invalid="ignore"):
        s_d = float(np.min(np.where(diffuse_max > 0, room / diffuse_max, np.inf)))
    return min(1.0, max(s_d, 0.0)), s_s


def _texture(g: GltfFile, info: dict, ptr: str, image_name: Callable[[int], dict[str, Any]]) -> dict[str, Any]:
    """A lightgap texture table for a glTF textureInfo (the image, its sampler's wraps and filter)."""
    tex = g.doc["textures"][info["index"]]
    tptr = pointer("textures", info["index"])
    if "source" not in tex:
        raise g.error(tptr, "the texture has no source image (an extension's image format is not read)")
    sampler = g.doc["samplers"][tex["sampler"]] if "sampler" in tex else {}
    return {**image_name(tex["source"]), "color_space": "srgb",
            "wrap": [_WRAP[sampler.get("wrapS", 10497)], _WRAP[sampler.get("wrapT", 10497)]],
            "filter": _FILTER[sampler.get("magFilter", 9729)]}


def _warn_unmodelled(g: GltfFile, mat: dict, ptr: str, name: str, warnings: list[SceneIssue]) -> None:
    pbr = mat.get("pbrMetallicRoughness", {})
    notes = [("metallicRoughnessTexture", pbr, "is not modelled: the metallic and roughness factors are used"),
             ("normalTexture", mat, "is not modelled: the meshes' normals are used"),
             ("occlusionTexture", mat, "is not modelled (ambient occlusion is part of what the gap measures)"),
             ("emissiveTexture", mat, "is not modelled: emissiveFactor alone is the emission")]
    for key, where, text in notes:
        if key in where:
            at = ptr + ("/pbrMetallicRoughness/" if where is pbr else "/") + key
            warnings.append(SceneIssue(g.file, at, f"material {name!r}: {key} {text}"))
    if mat.get("alphaMode", "OPAQUE") != "OPAQUE":
        warnings.append(SceneIssue(g.file, ptr + "/alphaMode", f"material {name!r}: alphaMode {mat['alphaMode']} is "
                                                               "drawn opaque (both renderers see every triangle)"))
    for info_key in ("baseColorTexture",):
        ext = pbr.get(info_key, {}).get("extensions", {})
        if "KHR_texture_transform" in ext:
            warnings.append(SceneIssue(g.file, ptr + f"/pbrMetallicRoughness/{info_key}/extensions",
                                       f"material {name!r}: KHR_texture_transform is not applied"))


def lecture_material(g: GltfFile, index: int | None, name: str, image_name: Callable[[int], dict[str, Any]],
                     emission_scale: float, warnings: list[SceneIssue]) -> tuple[dict[str, Any], int | None]:
    """The ``[materials.NAME]`` table of glTF material ``index`` (None: glTF's default material), and the
    texture coordinate set its base-colour texture reads (None without one).

    ``image_name(i)`` is how the scene names image ``i`` (``{"texture": FILE}``, with ``"image"`` for a
    glTF file's image).
    """
    mat = {} if index is None else g.doc["materials"][index]
    ptr = "" if index is None else pointer("materials", index)
    pbr = mat.get("pbrMetallicRoughness", {})
    base = np.asarray(pbr.get("baseColorFactor", [1.0, 1.0, 1.0, 1.0])[:3], dtype=np.float64)
    if (base < 0).any() or (base > 1).any():
        raise g.error(ptr + "/pbrMetallicRoughness/baseColorFactor", f"{base.tolist()}: factors lie in [0, 1]")
    m, r = float(pbr.get("metallicFactor", 1.0)), float(pbr.get("roughnessFactor", 1.0))
    n = exponent_from_roughness(r)
    info = pbr.get("baseColorTexture")
    f0_max = F0_DIELECTRIC * (1 - m) + m * base  # a texel is at most 1
    s_d, s_s = _energy_scales((1 - m) * base, f0_max, n)
    out: dict[str, Any] = {"model": "blinn-phong", "k_diffuse": (1 - m) * s_d, "k_specular": s_s, "exponent": n,
                           "two_sided": bool(mat.get("doubleSided", False))}
    texcoord = None
    if info is None:
        out["color_diffuse"] = base.tolist()
        out["color_specular"] = f0_max.tolist()
    else:
        texcoord = int(info.get("texCoord", 0))
        tex = _texture(g, info, ptr + "/pbrMetallicRoughness/baseColorTexture", image_name)
        out["color_diffuse"] = {**tex, "factor": base.tolist()}
        if m > 0:  # F0 = 0.04·(1 − m) + m·b(uv): the texture, scaled and offset
            out["color_specular"] = {**tex, "factor": (m * base).tolist(),
                                     "offset": [F0_DIELECTRIC * (1 - m)] * 3}
        else:
            out["color_specular"] = [F0_DIELECTRIC] * 3
    emissive = np.asarray(mat.get("emissiveFactor", [0.0, 0.0, 0.0]), dtype=np.float64)
    strength = float(mat.get("extensions", {}).get("KHR_materials_emissive_strength", {}).get("emissiveStrength", 1))
    if (emissive < 0).any():
        raise g.error(ptr + "/emissiveFactor", f"{emissive.tolist()}: emission is not negative")
    if (emissive > 0).any():
        out["emission"] = (emissive * strength * emission_scale).tolist()
    _warn_unmodelled(g, mat, ptr, name, warnings)
    return out, texcoord
