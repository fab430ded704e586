"""The ``[materials.NAME]`` tables: the lecture's uniforms, checked for energy."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .energy import energy_problem
from .messages import describe, join_path, quote
from .model import IDENT_RE, MODELS, SPECULAR_MODELS, Material
from .reading import Checker, Table
from .textures import Resources, read_colour_or_texture


def _read_material(c: Checker, name: str, data: Any, base_dir: Path,  # long: one getter per key of the table
                   resources: Resources | None) -> Material | None:
    """One ``[materials.NAME]`` table; None if it is invalid (recorded in ``c``).

    ``color_diffuse`` and ``color_specular`` may be textures (:mod:`~compare.scene.textures`).
    """
    path = join_path("materials", name)
    if not IDENT_RE.match(name):
        c.error(path, f"{quote(name)} is not a valid material name (letters, digits, '_', '-')")
    t = Table(c, data, path)
    model = t.string("model", default="blinn-phong", choices=MODELS)
    if model in SPECULAR_MODELS:
        return _read_delta_material(c, t, name, model)
    k_a = t.number("k_ambient", default=None, lo=0.0, hi=1.0) if t.has("k_ambient") else None
    if isinstance(t.data.get("color_ambient"), dict):
        t.raw("color_ambient")
        c.error(join_path(path, "color_ambient"), "color_ambient cannot be a texture; without it the ambient "
                                                  "reflectance follows the textured ρ_d + ρ_s")
        return None
    c_a = t.color("color_ambient", hi=1.0, what="reflectance") if t.has("color_ambient") else None
    k_d = t.number("k_diffuse", default=1.0, lo=0.0, hi=1.0)
    c_d, tex_d, ok_d = read_colour_or_texture(c, t, "color_diffuse", [0.5, 0.5, 0.5], base_dir, resources)
    k_s = t.number("k_specular", default=0.0, lo=0.0, hi=1.0)
    c_s, tex_s, ok_s = read_colour_or_texture(c, t, "color_specular", [1.0, 1.0, 1.0], base_dir, resources)
    n = t.number("exponent", default=32.0, lo=0.0, lo_open=True, hi=1e5)
    emission = t.color("emission", what="radiance") if t.has("emission") else None
    two_sided = t.boolean("two_sided", default=False)
    t.finish()
    if t.has("k_ambient") and k_a is None or t.has("color_ambient") and c_a is None:
        return None
    if t.has("emission") and emission is None:
        return None
    if model is None or k_d is None or c_d is None or k_s is None or c_s is None or n is None or two_sided is None \
            or not ok_d or not ok_s:
        return None
    m = Material(name, model, k_a, c_a, k_d, c_d, k_s, c_s, n, emission, two_sided, tex_d, tex_s)
    problem = energy_problem(m)  # ρ_d + A_max(n)·ρ_s <= 1 per channel
    if problem is not None:
        c.error(join_path(path, problem[0]), problem[1])
        return None
    return m


#: The Phong terms' keys, which a mirror or dielectric does not take.
_PHONG_KEYS = ("k_ambient", "color_ambient", "k_diffuse", "color_diffuse", "k_specular", "color_specular",
               "exponent")
#: Refractive indices a dielectric may have (vacuum outside; 1 is an invisible interface).
IOR_RANGE = (1.0, 10.0)


def _read_delta_material(c: Checker, t: Table, name: str, model: str) -> Material | None:
    """A ``mirror`` (``reflectance``) or ``dielectric`` (``ior``, ``transmittance``) table: delta lobes only.

    Both take ``emission`` and ``two_sided`` as the Phong models do (a one-sided mirror is black from behind,
    as Mitsuba's ``conductor``; a dielectric is an interface, seen from both sides); the Phong terms' keys are
    refused by name.
    """
    for key in _PHONG_KEYS:
        if t.has(key):
            t.raw(key)
            c.error(join_path(t.path, key), f"a {model} material has no Phong terms (the local model shows it "
                                            f"black); its keys are: {_delta_keys(model)}")
    reflectance = transmittance = None
    ior = 1.5
    if model == "mirror":
        reflectance = t.color("reflectance", default=1.0, hi=1.0, what="reflectance")
        ok = reflectance is not None
    else:
        number = t.number("ior", default=1.5, lo=IOR_RANGE[0], hi=IOR_RANGE[1])
        transmittance = t.color("transmittance", default=1.0, hi=1.0, what="transmittance")
        ok = number is not None and transmittance is not None
        ior = 1.5 if number is None else number
    emission = t.color("emission", what="radiance") if t.has("emission") else None
    two_sided = t.boolean("two_sided", default=False)
    t.finish(tuple(sorted(("model", "emission", "two_sided") + (("reflectance",) if model == "mirror"
                                                                 else ("ior", "transmittance")))))
    if not ok or two_sided is None or (t.has("emission") and emission is None) or any(map(t.has, _PHONG_KEYS)):
        return None
    return Material(name, model, None, None, 0.0, (0.0, 0.0, 0.0), 0.0, (0.0, 0.0, 0.0), 1.0, emission, two_sided,
                    reflectance=reflectance, ior=ior, transmittance=transmittance or (1.0, 1.0, 1.0))


def _delta_keys(model: str) -> str:
    return "reflectance, emission, two_sided" if model == "mirror" else "ior, transmittance, emission, two_sided"


def read_materials(c: Checker, top: Table, base_dir: Path,
                   resources: Resources | None = None) -> tuple[dict[str, Material], set[str]]:
    """The valid materials, and the names of all (an object naming an invalid one is not reported twice)."""
    materials: dict[str, Material] = {}
    mats_raw = top.raw("materials", {})
    if not isinstance(mats_raw, dict):
        c.error("materials", f"expected a table of materials ([materials.NAME]), found {describe(mats_raw)}")
        return materials, set()
    for mname, mdata in mats_raw.items():
        m = _read_material(c, str(mname), mdata, base_dir, resources)
        if m is not None:
            materials[str(mname)] = m
    return materials, set(mats_raw)
