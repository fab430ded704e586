"""Scene files: TOML in, validated frozen dataclasses out.

A scene file is read by :func:`load_scene` (or a parsed dict by
:func:`scene_from_dict`). Every problem of a file is collected and raised at
once as a :class:`~compare.errors.SceneError` naming the file, the key path and
what was expected. The physical meaning of every field is in DESIGN.md §1.
Command-line arguments become scene files through :func:`expand_scene_paths`;
the ``[render]`` settings' bounds are :data:`RENDER_LIMITS`, checked by
:func:`check_render_setting` for files and command-line flags alike.

Scene and mesh files are read as regular files only, with a size cap
(:data:`SCENE_FILE_MAX_BYTES`, :func:`compare.limits.mesh_file_max_bytes`),
and the memory the objects will need is estimated from their tessellation
parameters before any is tessellated (:mod:`compare.limits`).

Notes
-----
========================  =====================================================
field                     unit / domain
========================  =====================================================
camera.fov                degrees, in (0, 180), along ``fov_axis``; every pixel
                          spans >= :data:`PIXEL_FOOTPRINT_MIN` radians
camera.near_clip          in [:data:`NEAR_CLIP_MIN`, far_clip)
camera.far_clip           at most :data:`FAR_CLIP_MAX`
materials.*.k_*, color_*  reflectance, per channel in [0, 1]
materials.*.exponent      Phong / Blinn-Phong exponent n > 0
materials.*.emission      radiance, W·m⁻²·sr⁻¹ per channel, >= 0
lights point/spot         ``intensity``: radiant intensity, W·sr⁻¹, >= 0
lights spot               ``cutoff_angle``, ``beam_width``: degrees
lights directional        ``direction`` the light travels; ``irradiance`` W·m⁻²
lights ambient            ``radiance`` of a uniform sky, W·m⁻²·sr⁻¹
lights area               ``radiance`` W·m⁻²·sr⁻¹ of its front side
========================  =====================================================
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import stat
import tomllib
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from types import MappingProxyType
from typing import Any, Iterable, Mapping

import numpy as np

from .. import geometry, limits
from ..errors import InputFileError, MeshError, SceneError, SceneIssue

Vec3 = tuple[float, float, float]
RGB = tuple[float, float, float]

NAME_RE = re.compile(r"^[a-z0-9]+(-[a-z0-9]+)*$")
IDENT_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_-]*$")
SHAPES = ("sphere", "rectangle", "cube", "disk", "mesh")
MODELS = ("blinn-phong", "phong")
LIGHT_TYPES = ("point", "spot", "directional", "ambient", "area")
#: Largest magnitude of a vector component (positions, directions, scales) or of a colour (intensity,
#: radiance): both renderers work in 32-bit floats, where the squared distance of two points 1e19 apart
#: already overflows, and an intensity of 1e38 is infinite.
COORDINATE_LIMIT = 1e15

#: float32's machine epsilon: the spacing of float32 numbers just above 1.
FLOAT32_EPS = 2.0**-23
#: The far clip plane is a distance: like every coordinate, within COORDINATE_LIMIT. Mitsuba builds
#: its perspective matrix in float32 from far/(far − near) and near·far/(far − near): a far_clip of
#: 1e39 is infinite there and every ray is lost (measured: a black image from 1e39 on).
FAR_CLIP_MAX = COORDINATE_LIMIT
#: Mitsuba's camera normalises the point on the near plane it maps a sample to; that point has
#: length ≈ near_clip, so its squared length near_clip² must be a normal float32 (≥ 2⁻¹²⁶): near_clip
#: ≥ 2⁻⁶³ ≈ 1.1e-19 (measured: 1e-18 renders, 1e-19 gives an image of the sky alone). 1e-12 keeps
#: seven orders of magnitude for the other products with near_clip (tan(fov/2), the pixel size).
#: No bound on far/near is needed: Mitsuba traces rays, there is no depth buffer to quantise (near
#: 1e-12 with far 1e15 renders exactly as the defaults do).
NEAR_CLIP_MIN = 1e-12
#: Smallest angle a pixel may span, in radians. Ray directions are unit float32 vectors; once rotated
#: into world space their components are quantised in steps of up to FLOAT32_EPS (the spacing next to
#: 1). A pixel must span well over one step, or neighbouring pixels (and the up to 32 × 32 strata of
#: the local renderer's sub-pixel samples) get the same direction: 64 steps. This bounds fov from
#: both sides: with half-extents t_x, t_y = tan(fov/2) of the image plane at distance 1 and the pixel
#: pitch p = 2·t/N there, the smallest pixel (in a corner) spans about p / (1 + t_x² + t_y²) radians,
#: which vanishes as fov → 0 (p → 0) and as fov → 180° (t → ∞). A fov of 1e-300 degrees used to give
#: a gap of −185 %.
PIXEL_FOOTPRINT_MIN = 64 * FLOAT32_EPS
#: Most values a sweep may have: each is a whole scene validated (and, in a batch, rendered).
MAX_SWEEP_POINTS = 4096
#: Size cap of a scene file. The bundled scenes are 1-4 KiB; tomllib (pure Python) parses ~1 MiB/s of
#: object-dense TOML, so 4 MiB (tens of thousands of objects) is read in seconds, never minutes.
SCENE_FILE_MAX_BYTES = 4 << 20


# --------------------------------------------------------------------------- dataclasses


@dataclass(frozen=True)
class Camera:
    """A perspective pinhole camera, Mitsuba's ``perspective`` sensor with a box filter.

    ``fov`` is in degrees along ``fov_axis``; ``resolution`` is (width, height).
    """

    origin: Vec3
    target: Vec3
    up: Vec3
    fov: float
    fov_axis: str
    resolution: tuple[int, int]
    near_clip: float = 1e-2
    far_clip: float = 1e4

    @property
    def width(self) -> int:
        return self.resolution[0]

    @property
    def height(self) -> int:
        return self.resolution[1]

    @property
    def world_from_camera(self) -> np.ndarray:
        """4×4 camera-to-world matrix (Mitsuba's look-at: +z forward, +x left)."""
        return geometry.look_at(self.origin, self.target, self.up)

    @property
    def tan_half_fov_x(self) -> float:
        t = math.tan(math.radians(self.fov) / 2)
        return t if self.fov_axis == "x" else t * self.width / self.height


@dataclass(frozen=True)
class Material:
    """A Phong or Blinn-Phong material with the lecture's uniforms.

    Physical meaning (DESIGN.md §1): ρ_d = k_diffuse·color_diffuse is the
    diffuse albedo (BRDF ρ_d/π), ρ_s = k_specular·color_specular the specular
    albedo of the energy-normalised lobe, ρ_a = k_ambient·color_ambient the
    ambient reflectance (default ρ_d + ρ_s).
    """

    name: str
    model: str
    k_ambient: float | None
    color_ambient: RGB | None
    k_diffuse: float
    color_diffuse: RGB
    k_specular: float
    color_specular: RGB
    exponent: float
    emission: RGB | None = None
    two_sided: bool = False

    @property
    def rho_d(self) -> np.ndarray:
        return self.k_diffuse * np.asarray(self.color_diffuse)

    @property
    def rho_s(self) -> np.ndarray:
        return self.k_specular * np.asarray(self.color_specular)

    @property
    def rho_a(self) -> np.ndarray:
        if self.k_ambient is None and self.color_ambient is None:
            return self.rho_d + self.rho_s
        k = 1.0 if self.k_ambient is None else self.k_ambient
        c = self.color_diffuse if self.color_ambient is None else self.color_ambient
        return k * np.asarray(c)

    @property
    def has_specular(self) -> bool:
        return bool(np.any(self.rho_s > 0))

    @property
    def is_emissive(self) -> bool:
        return self.emission is not None and any(c > 0 for c in self.emission)


@dataclass(frozen=True)
class Object:
    """One object: an object-space triangle mesh and where it stands in the world.

    ``mesh`` already has its winding flipped when ``world_from_object`` mirrors
    (negative determinant), so face normals stay outward in world space.
    """

    name: str
    shape: str
    material: str
    smooth: bool
    mesh: geometry.TriangleMesh
    world_from_object: np.ndarray
    file: Path | None = None
    #: SHA-256 of the mesh file's bytes as read (the scene's digest covers them; empty without a file)
    file_sha256: str = field(default="", repr=False)

    def world_mesh(self) -> geometry.TriangleMesh:
        """The mesh in world space, normals carried by the normal matrix."""
        return self.mesh.transformed(self.world_from_object)


@dataclass(frozen=True)
class PointLight:
    """Isotropic point light; ``intensity`` is radiant intensity I in W/sr (irradiance I·cosθ/r²)."""

    name: str
    position: Vec3
    intensity: RGB
    type: str = "point"


@dataclass(frozen=True)
class SpotLight:
    """Point light times Mitsuba's spot falloff (1 inside ``beam_width``, linear in angle to 0 at ``cutoff_angle``)."""

    name: str
    position: Vec3
    target: Vec3
    intensity: RGB
    cutoff_angle: float
    beam_width: float
    type: str = "spot"

    @property
    def axis(self) -> np.ndarray:
        d = np.subtract(self.target, self.position)
        return d / np.linalg.norm(d)

    def falloff(self, cos_theta):
        """Mitsuba's spot profile at the angle θ from the axis (array in, array out)."""
        cos_theta = np.asarray(cos_theta, dtype=np.float64)
        theta = np.arccos(np.clip(cos_theta, -1.0, 1.0))
        cutoff, beam = math.radians(self.cutoff_angle), math.radians(self.beam_width)
        ramp = (cutoff - theta) / (cutoff - beam) if cutoff > beam else np.ones_like(theta)
        inside = np.where(cos_theta >= math.cos(beam), 1.0, ramp)
        return np.where(cos_theta > math.cos(cutoff), inside, 0.0)


@dataclass(frozen=True)
class DirectionalLight:
    """Light from infinitely far away travelling along ``direction``; ``irradiance`` E in W/m² on a facing surface."""

    name: str
    direction: Vec3
    irradiance: RGB
    type: str = "directional"


@dataclass(frozen=True)
class AmbientLight:
    """A uniform sky of ``radiance`` L_a (Mitsuba ``constant``); the local model adds ρ_a·L_a everywhere."""

    name: str
    radiance: RGB
    type: str = "ambient"


@dataclass(frozen=True)
class AreaLight:
    """The emissive object ``object`` of front-side ``radiance`` L_e (Mitsuba ``area``)."""

    name: str
    object: str
    radiance: RGB
    type: str = "area"


Light = PointLight | SpotLight | DirectionalLight | AmbientLight | AreaLight


@dataclass(frozen=True)
class SettingRange:
    """The valid values of one integer ``[render]`` setting: [lo, hi], less ``excluded``.

    Attributes
    ----------
    default : int
    lo, hi : int
        Inclusive bounds.
    why : str
        What the bounds protect (for the documentation).
    """

    default: int
    lo: int
    hi: int
    why: str


#: The ``[render]`` settings: key → default and bounds. The scene file's ``[render]`` table and the
#: command-line flags of ``lightgap render`` and ``lightgap run`` are all checked against it
#: (:func:`check_render_setting`).
RENDER_LIMITS: Mapping[str, SettingRange] = MappingProxyType({
    "spp": SettingRange(64, 1, 1 << 20, "reference samples per pixel and pass; Mitsuba also caps "
                                          "width·height·spp below 2³² per render"),
    "passes": SettingRange(4, 2, 1024, "a standard error needs 2 passes; each pass is kept in memory"),
    "max_depth": SettingRange(-1, -1, 1 << 16, "Mitsuba's path length; -1 = unbounded, 0 renders nothing"),
    "bounces": SettingRange(4, 1, 64, "per-bounce images G_1..G_K, each a stack of passes in memory"),
    "local_spp": SettingRange(16, 1, 1024, "a perfect square: stratified n × n sub-pixel samples"),
    "seed": SettingRange(0, 0, (1 << 31) - 1, "the first pass's seed; later passes derive theirs from it"),
})


def check_render_setting(key: str, value: Any) -> str | None:
    """Check one ``[render]`` setting: None if ``value`` is valid, else what is wrong with it.

    The message names the value and what was valid, not the key (the caller
    knows where it came from: ``render.spp`` in a file, ``--spp`` on the command line).

    >>> check_render_setting("spp", -5)
    '-5 is out of range; expected [1, 1048576]'

    Raises
    ------
    KeyError
        ``key`` is not a ``[render]`` setting.
    """
    if key not in RENDER_LIMITS:
        raise KeyError(f"{key!r} is not a [render] setting; known: {', '.join(RENDER_LIMITS)}")
    r = RENDER_LIMITS[key]
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        return f"expected an integer, found {_describe(value)}"
    value = int(value)
    if not r.lo <= value <= r.hi:
        return f"{value} is out of range; expected {_range_text(r.lo, r.hi)}"
    if key == "max_depth" and value == 0:
        return "0 renders nothing; expected -1 (unbounded) or >= 1"
    if key == "local_spp" and math.isqrt(value) ** 2 != value:
        return f"{value} is not a perfect square (stratified sub-pixel samples: 1, 4, 9, 16, ...)"
    return None


@dataclass(frozen=True)
class RenderSettings:
    """Defaults for rendering a scene (bounds: :data:`RENDER_LIMITS`).

    Attributes
    ----------
    spp : int
        Reference samples per pixel, per pass.
    passes : int
        Independent reference passes (their spread gives the standard error).
    max_depth : int
        Mitsuba's ``max_depth`` for global illumination; -1 = unbounded.
    bounces : int
        How many per-bounce images G_1..G_K to render.
    local_spp : int
        Sub-pixel samples of the local renderer (a perfect square, stratified).
    seed : int
        Seed of the first pass.
    """

    spp: int = RENDER_LIMITS["spp"].default
    passes: int = RENDER_LIMITS["passes"].default
    max_depth: int = RENDER_LIMITS["max_depth"].default
    bounces: int = RENDER_LIMITS["bounces"].default
    local_spp: int = RENDER_LIMITS["local_spp"].default
    seed: int = RENDER_LIMITS["seed"].default


@dataclass(frozen=True)
class Sweep:
    """A parameter sweep: the scene rendered once per value of the key path ``key``.

    ``key`` is a key path as in error messages (``materials.shiny.exponent``,
    ``lights[0].position``, ``lights``); each value replaces what is there (any
    TOML value, tables and arrays of tables included); ``labels`` name the points.
    """

    key: str
    values: tuple[Any, ...]
    labels: tuple[str, ...]


@dataclass(frozen=True)
class Scene:
    """A validated scene. Build it with :func:`load_scene` or :func:`scene_from_dict`."""

    name: str
    description: str
    camera: Camera
    materials: Mapping[str, Material]
    objects: tuple[Object, ...]
    lights: tuple[Light, ...]
    render: RenderSettings
    source: str = "<scene>"
    raw: Mapping[str, Any] = field(default_factory=dict, repr=False)
    digest: str = ""
    sweep: Sweep | None = None
    base_dir: Path = field(default_factory=Path.cwd, repr=False)
    #: What is valid but probably not meant (no lights, no objects): shown by ``validate`` and the batch.
    warnings: tuple[SceneIssue, ...] = ()

    def object_index(self, name: str) -> int:
        for i, o in enumerate(self.objects):
            if o.name == name:
                return i
        raise KeyError(name)

    def material_of(self, obj: Object) -> Material:
        return self.materials[obj.material]

    def sweep_points(self) -> list[tuple[str, "Scene"]]:
        """Every point of the scene's sweep as (label, scene); ``[("", self)]`` without one."""
        if self.sweep is None:
            return [("", self)]
        return [(label, with_value(self, self.sweep.key, value))
                for label, value in zip(self.sweep.labels, self.sweep.values)]


# --------------------------------------------------------------------------- energy of the lobes


@lru_cache(maxsize=256)
def lobe_albedo_max(model: str, exponent: float) -> float:
    """Largest directional albedo over incidence angles of the normalised lobe with ρ_s = 1.

    Phong's (n+2)/(2π)·(r·v)ⁿ reflects exactly 1 at normal incidence and less
    elsewhere; Blinn-Phong's (n+8)/(8π)·(n·h)ⁿ is an approximation that
    reflects slightly more than 1 at some angles (DESIGN.md §1).

    Notes
    -----
    Quadrature around the lobe axis a (the mirror direction for Phong, the
    normal for the half vector of Blinn-Phong) in s = cosⁿ⁺¹(α), where
    cosⁿα d(cos α) = ds/(n+1) turns the peak into a smooth integrand:
    Gauss-Legendre in s, midpoints in φ.
    """
    n = float(exponent)
    s, ws = np.polynomial.legendre.leggauss(96)
    s, ws = 0.5 * (s + 1.0), 0.5 * ws
    m_phi = 192
    phi = 2 * np.pi * (np.arange(m_phi) + 0.5) / m_phi
    cos_a = s ** (1.0 / (n + 1.0))
    sin_a = np.sqrt(np.maximum(0.0, 1.0 - cos_a**2))
    z = np.array([0.0, 0.0, 1.0])
    best = 0.0
    for theta_i in np.radians([0, 5, 10, 20, 30, 40, 50, 60, 70, 80, 85, 89]):
        wi = np.array([math.sin(theta_i), 0.0, math.cos(theta_i)])
        axis = np.array([-wi[0], -wi[1], wi[2]]) if model == "phong" else z
        t = geometry.any_perpendicular(axis)
        b = np.cross(axis, t)
        d = (sin_a[:, None, None] * (np.cos(phi)[None, :, None] * t + np.sin(phi)[None, :, None] * b)
             + cos_a[:, None, None] * axis)  # (S, Φ, 3) directions around the axis
        weight = ws[:, None] * (2 * np.pi / m_phi) / (n + 1.0)
        if model == "phong":
            cos_o = d[..., 2]  # d is ω_o
            integrand = (n + 2) / (2 * np.pi) * np.maximum(cos_o, 0.0)
        else:
            h_dot_i = d @ wi  # d is the half vector h
            wo = 2 * h_dot_i[..., None] * d - wi
            cos_o = wo[..., 2]
            ok = (cos_o > 0) & (h_dot_i > 0)
            integrand = np.where(ok, (n + 8) / (8 * np.pi) * cos_o * 4 * h_dot_i, 0.0)  # dω_o = 4(ω_i·h) dω_h
        best = max(best, float(np.sum(integrand * weight)))
    return best


# --------------------------------------------------------------------------- reading


_MISSING = object()


class _Checker:
    """Collects the problems of one scene file."""

    def __init__(self, file: str):
        self.file = file
        self.issues: list[SceneIssue] = []
        #: the objects would need more memory than the limit: nothing is tessellated or read
        self.geometry_refused = False

    def error(self, path: str, message: str) -> None:
        self.issues.append(SceneIssue(self.file, path, message))

    def issues_at(self, prefix: str) -> list[SceneIssue]:
        """The issues recorded so far whose key path starts with ``prefix``."""
        return [i for i in self.issues if i.path.startswith(prefix)]


def _any_none(*values) -> bool:
    return any(v is None for v in values)


def _join(path: str, key: str | int) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else key


def _quote(text: Any, limit: int = 80) -> str:
    """``repr(text)``, shortened to about ``limit`` characters (a hostile file may hold megabyte-long names)."""
    r = repr(text)
    return r if len(r) <= limit else r[: limit - 4] + "..." + r[-1]


def _describe(value: Any) -> str:
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{text} ({type(value).__name__})"


class _Table:
    """One TOML table being read: typed getters that record errors, and unknown-key detection."""

    def __init__(self, checker: _Checker, data: Any, path: str):
        self.c = checker
        self.path = path
        self.ok = isinstance(data, dict)
        self.data = data if self.ok else {}
        self.read: set[str] = set()
        if not self.ok:
            checker.error(path, f"expected a table, found {_describe(data)}")

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = _MISSING, required: bool = False) -> Any:
        self.read.add(key)
        if key in self.data:
            return self.data[key]
        if required and self.ok:
            self.c.error(_join(self.path, key), "required key is missing")
        return _MISSING if default is _MISSING else default

    def finish(self, known: tuple[str, ...] | None = None) -> None:
        known = tuple(sorted(self.read)) if known is None else known
        for key in self.data:
            if key not in self.read and key not in known:
                self.c.error(_join(self.path, str(key)), f"unknown key; known keys here: {', '.join(sorted(set(known) | self.read))}")

    # typed getters: return None on error (already recorded)

    def string(self, key, *, default=_MISSING, required=False, choices=None, pattern=None, what=""):
        v = self.raw(key, default, required)
        if v is _MISSING:
            return None
        p = _join(self.path, key)
        if not isinstance(v, str):
            self.c.error(p, f"expected a string, found {_describe(v)}")
            return None
        if choices is not None and v not in choices:
            self.c.error(p, f"{_quote(v)} is not one of: {', '.join(choices)}")
            return None
        if pattern is not None and not pattern.match(v):
            self.c.error(p, f"{_quote(v)} is not a valid {what or 'name'}")
            return None
        return v

    def boolean(self, key, *, default):
        v = self.raw(key, default)
        if not isinstance(v, bool):
            self.c.error(_join(self.path, key), f"expected true or false, found {_describe(v)}")
            return None
        return v

    def integer(self, key, *, default=_MISSING, required=False, lo=None, hi=None):
        v = self.raw(key, default, required)
        if v is _MISSING:
            return None
        p = _join(self.path, key)
        if isinstance(v, bool) or not isinstance(v, int):
            self.c.error(p, f"expected an integer, found {_describe(v)}")
            return None
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            self.c.error(p, f"{v} is out of range; expected {_range_text(lo, hi)}")
            return None
        return v

    def number(self, key, *, default=_MISSING, required=False, lo=None, hi=None, lo_open=False, hi_open=False):
        v = self.raw(key, default, required)
        if v is _MISSING:
            return None
        return _check_number(self.c, _join(self.path, key), v, lo, hi, lo_open, hi_open)

    def vec3(self, key, *, default=_MISSING, required=False, nonzero=False):
        v = self.raw(key, default, required)
        if v is _MISSING:
            return None
        p = _join(self.path, key)
        if not isinstance(v, (list, tuple)) or len(v) != 3:
            self.c.error(p, f"expected an array of 3 numbers, found {_describe(v)}")
            return None
        out = [_check_number(self.c, _join(p, i), x) for i, x in enumerate(v)]
        if any(x is None for x in out):
            return None
        for i, x in enumerate(out):
            if abs(x) > COORDINATE_LIMIT:
                self.c.error(_join(p, i), f"{x:g} is too large: the renderers work in 32-bit floats; "
                                          f"keep vector components within ±{COORDINATE_LIMIT:g}")
                return None
        if nonzero and math.hypot(*out) <= 1e-12:
            self.c.error(p, f"{list(out)} has zero length; expected a direction")
            return None
        return tuple(out)

    def color(self, key, *, default=_MISSING, required=False, hi=None, what="value"):
        """RGB triple or a scalar (grey); finite and >= 0, optionally <= ``hi``."""
        v = self.raw(key, default, required)
        if v is _MISSING:
            return None
        p = _join(self.path, key)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            items = [v, v, v]
            paths = [p] * 3
        elif isinstance(v, (list, tuple)) and len(v) == 3:
            items = list(v)
            paths = [_join(p, i) for i in range(3)]
        else:
            self.c.error(p, f"expected a number or an array of 3 numbers (RGB), found {_describe(v)}")
            return None
        out = []
        for x, pp in zip(items, paths):
            y = _check_number(self.c, pp, x)
            if y is None:
                return None
            if y < 0:
                self.c.error(pp, f"{what} {y} is negative; expected >= 0")
                return None
            if hi is not None and y > hi:
                self.c.error(pp, f"{what} {y} is above {hi}")
                return None
            if y > COORDINATE_LIMIT:
                self.c.error(pp, f"{what} {y:g} is too large: the renderers work in 32-bit floats; "
                                 f"keep it within {COORDINATE_LIMIT:g}")
                return None
            out.append(y)
        return tuple(out)


def _range_text(lo, hi, lo_open=False, hi_open=False) -> str:
    lo, hi = (f"{x:g}" if isinstance(x, float) else x for x in (lo, hi))
    if lo is not None and hi is not None:
        return f"{'(' if lo_open else '['}{lo}, {hi}{')' if hi_open else ']'}"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {lo}"
    return f"{'<' if hi_open else '<='} {hi}"


def _check_number(c: _Checker, path: str, v: Any, lo=None, hi=None, lo_open=False, hi_open=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        c.error(path, f"expected a number, found {_describe(v)}")
        return None
    v = float(v)
    if not math.isfinite(v):
        c.error(path, f"{v} is not a finite number")
        return None
    bad_lo = lo is not None and (v <= lo if lo_open else v < lo)
    bad_hi = hi is not None and (v >= hi if hi_open else v > hi)
    if bad_lo or bad_hi:
        c.error(path, f"{v:g} is out of range; expected {_range_text(lo, hi, lo_open, hi_open)}")
        return None
    return v


def _array_of_tables(t: _Table, key: str) -> list[tuple[str, Any]]:
    v = t.raw(key, [])
    p = _join(t.path, key)
    if not isinstance(v, list):
        t.c.error(p, f"expected an array of tables ([[{key}]]), found {_describe(v)}")
        return []
    return [(_join(p, i), item) for i, item in enumerate(v)]


# --------------------------------------------------------------------------- sections


def _read_camera(c: _Checker, data: Any) -> Camera | None:
    t = _Table(c, data, "camera")
    origin = t.vec3("origin", required=True)
    target = t.vec3("target", required=True)
    up = t.vec3("up", default=[0.0, 1.0, 0.0], nonzero=True)
    fov = t.number("fov", default=40.0, lo=0.0, hi=180.0, lo_open=True, hi_open=True)
    fov_axis = t.string("fov_axis", default="x", choices=("x", "y"))
    res = t.raw("resolution", [256, 256])
    resolution = None
    if isinstance(res, list) and len(res) == 2 and all(isinstance(r, int) and not isinstance(r, bool) for r in res):
        if all(1 <= r <= 16384 for r in res):
            resolution = (int(res[0]), int(res[1]))
        else:
            c.error("camera.resolution", f"{res} is out of range; expected [width, height] with each in [1, 16384]")
    else:
        c.error("camera.resolution", f"expected [width, height] (2 integers), found {_describe(res)}")
    near = t.number("near_clip", default=1e-2, lo=NEAR_CLIP_MIN, hi=FAR_CLIP_MAX)
    far = t.number("far_clip", default=1e4, lo=0.0, lo_open=True, hi=FAR_CLIP_MAX)
    t.finish()
    if fov is not None and fov_axis is not None and resolution is not None:
        _check_pixel_footprint(c, fov, fov_axis, resolution)
    if origin and target:
        fwd = np.subtract(target, origin)
        if np.linalg.norm(fwd) <= 1e-12:
            c.error("camera.target", "target equals origin; the view direction has zero length")
            return None
        if up and np.linalg.norm(np.cross(fwd / np.linalg.norm(fwd), np.asarray(up) / np.linalg.norm(up))) < 1e-6:
            c.error("camera.up", f"up {list(up)} is parallel to the view direction {list(fwd)}")
            return None
    if near is not None and far is not None and near >= far:
        c.error("camera.far_clip", f"far_clip {far} must be greater than near_clip {near}")
        return None
    if _any_none(origin, target, up, fov, fov_axis, resolution, near, far):
        return None
    return Camera(origin, target, up, fov, fov_axis, resolution, near, far)


def pixel_footprint(fov: float, fov_axis: str, resolution: tuple[int, int]) -> float:
    """The smallest angle, in radians, one pixel of the camera spans (in a corner of the image).

    See :data:`PIXEL_FOOTPRINT_MIN`: p / (1 + t_x² + t_y²), with p = 2·tan(fov/2)/N
    the pixel pitch on the image plane at distance 1 and t_x, t_y its half-extents.
    """
    width, height = resolution
    t = math.tan(math.radians(fov) / 2)
    pitch = 2 * t / (width if fov_axis == "x" else height)
    tx, ty = pitch * width / 2, pitch * height / 2
    return pitch / (1 + tx * tx + ty * ty)


def _fov_range(fov_axis: str, resolution: tuple[int, int]) -> tuple[float, float] | None:
    """The fov interval (degrees) whose pixels all span >= PIXEL_FOOTPRINT_MIN, by bisection; None if none."""
    def ok(f):
        return pixel_footprint(f, fov_axis, resolution) >= PIXEL_FOOTPRINT_MIN

    best = max(range(1, 180), key=lambda f: pixel_footprint(f, fov_axis, resolution))  # the widest pixels
    if not ok(best):
        return None
    ends = []
    for bad in (0.0, 180.0):  # the footprint rises with fov, then falls: one boundary on each side
        good = float(best)
        for _ in range(60):
            mid = 0.5 * (good + bad)
            good, bad = (mid, bad) if ok(mid) else (good, mid)
        ends.append(good)
    return ends[0], ends[1]


def _check_pixel_footprint(c: _Checker, fov: float, fov_axis: str, resolution: tuple[int, int]) -> None:
    if pixel_footprint(fov, fov_axis, resolution) >= PIXEL_FOOTPRINT_MIN:
        return
    width, height = resolution
    span = _fov_range(fov_axis, resolution)
    valid = (f"at {width}x{height} pixels expected fov in [{span[0]:.4g}, {span[1]:.6g}] degrees" if span
             else f"no fov works at {width}x{height} pixels; lower the resolution")
    c.error("camera.fov", f"{fov:g}° makes the smallest pixel span {pixel_footprint(fov, fov_axis, resolution):.3g} rad, "
                          f"less than {PIXEL_FOOTPRINT_MIN:.3g} (64 float32 steps of a unit ray direction): "
                          f"neighbouring pixels would see the same ray; {valid}")


def _read_material(c: _Checker, name: str, data: Any) -> Material | None:
    path = _join("materials", name)
    if not IDENT_RE.match(name):
        c.error(path, f"{_quote(name)} is not a valid material name (letters, digits, '_', '-')")
    t = _Table(c, data, path)
    model = t.string("model", default="blinn-phong", choices=MODELS)
    k_a = t.number("k_ambient", default=None, lo=0.0, hi=1.0) if t.has("k_ambient") else None
    c_a = t.color("color_ambient", hi=1.0, what="reflectance") if t.has("color_ambient") else None
    k_d = t.number("k_diffuse", default=1.0, lo=0.0, hi=1.0)
    c_d = t.color("color_diffuse", default=[0.5, 0.5, 0.5], hi=1.0, what="reflectance")
    k_s = t.number("k_specular", default=0.0, lo=0.0, hi=1.0)
    c_s = t.color("color_specular", default=[1.0, 1.0, 1.0], hi=1.0, what="reflectance")
    n = t.number("exponent", default=32.0, lo=0.0, lo_open=True, hi=1e5)
    emission = t.color("emission", what="radiance") if t.has("emission") else None
    two_sided = t.boolean("two_sided", default=False)
    t.finish()
    if t.has("k_ambient") and k_a is None or t.has("color_ambient") and c_a is None:
        return None
    if t.has("emission") and emission is None:
        return None
    if _any_none(model, k_d, c_d, k_s, c_s, n, two_sided):
        return None
    m = Material(name, model, k_a, c_a, k_d, c_d, k_s, c_s, n, emission, two_sided)
    # energy: ρ_d + A_max(n)·ρ_s <= 1 per channel (A_max = largest directional albedo of the lobe)
    if m.has_specular:
        a_max = lobe_albedo_max(model, n)
        total = m.rho_d + a_max * m.rho_s
        worst = int(np.argmax(total))
        if total[worst] > 1.0 + 1e-4:  # quadrature accuracy of lobe_albedo_max
            c.error(
                _join(path, "k_specular"),
                f"reflects more than it receives: ρ_d + {a_max:.4f}·ρ_s = {total[worst]:.4f} > 1 in channel "
                f"{'RGB'[worst]} (the {model} lobe with n = {n:g} has directional albedo up to {a_max:.4f}·ρ_s); "
                "lower k_diffuse or k_specular",
            )
            return None
    else:
        if (m.rho_d > 1.0 + 1e-12).any():
            c.error(_join(path, "k_diffuse"), f"diffuse albedo {list(m.rho_d)} is above 1")
            return None
    return m


def _read_transform(c: _Checker, data: Any, path: str) -> np.ndarray | None:
    t = _Table(c, data, path)
    translate = t.vec3("translate", default=[0.0, 0.0, 0.0])
    rot_raw = t.raw("rotate", [])
    rotations: list[tuple[Vec3, float]] | None = []
    rpath = _join(path, "rotate")
    if isinstance(rot_raw, dict):
        rot_items = [(rpath, rot_raw)]
    elif isinstance(rot_raw, list):
        rot_items = [(_join(rpath, i), r) for i, r in enumerate(rot_raw)]
    else:
        c.error(rpath, f"expected a table {{axis = [x, y, z], angle = degrees}} or an array of them, found {_describe(rot_raw)}")
        rot_items, rotations = [], None
    for rp, r in rot_items:
        rt = _Table(c, r, rp)
        axis = rt.vec3("axis", required=True, nonzero=True)
        angle = rt.number("angle", required=True)
        rt.finish()
        if axis is None or angle is None:
            rotations = None
        elif rotations is not None:
            rotations.append((axis, angle))
    s_raw = t.raw("scale", 1.0)
    spath = _join(path, "scale")
    scale = None
    if isinstance(s_raw, (int, float)) and not isinstance(s_raw, bool):
        v = _check_number(c, spath, s_raw)
        scale = None if v is None else (v, v, v)
    elif isinstance(s_raw, list) and len(s_raw) == 3:
        vs = [_check_number(c, _join(spath, i), x) for i, x in enumerate(s_raw)]
        scale = None if None in vs else tuple(vs)
    else:
        c.error(spath, f"expected a number or an array of 3 numbers, found {_describe(s_raw)}")
    if scale is not None and any(abs(s) < 1e-12 for s in scale):
        c.error(spath, f"scale {list(scale)} is degenerate (a zero factor flattens the object)")
        scale = None
    if scale is not None and any(abs(s) > COORDINATE_LIMIT for s in scale):
        c.error(spath, f"scale {list(scale)} is too large: the renderers work in 32-bit floats; "
                       f"keep each factor within ±{COORDINATE_LIMIT:g}")
        scale = None
    t.finish()
    if translate is None or rotations is None or scale is None:
        return None
    return geometry.world_from_object(translate, rotations, scale)


_TESSELLATION = {
    "sphere": {"segments": (32, 3, 4096), "rings": (16, 2, 4096)},
    "rectangle": {"subdivisions": (1, 1, 1024)},
    "cube": {"subdivisions": (1, 1, 1024)},
    "disk": {"segments": (64, 3, 65536)},
    "mesh": {},
}


#: Stands in for the objects of a scene whose geometry was refused (too much memory): the rest of the
#: file is still checked, and the scene is never built from it.
_PLACEHOLDER = geometry.TriangleMesh([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], [[0, 1, 2]])


def _mesh_path(base_dir: Path, fname: str) -> Path | None:
    """Where a mesh file named in a scene lies (symbolic links resolved), or None for an impossible path."""
    try:
        return Path(os.path.realpath(os.path.join(base_dir, fname)))
    except (OSError, ValueError):  # a NUL, an unencodable name
        return None


def _read_mesh_file(c: _Checker, t: _Table, path: str, smooth: bool, base_dir: Path):
    """The mesh of a ``shape = "mesh"`` object: (mesh, file, sha256) or (None, None, "")."""
    fname = t.string("file", required=True)
    key = _join(path, "file")
    if fname is None:
        return None, None, ""
    file = None if "\0" in fname else _mesh_path(base_dir, fname)
    if file is None:
        c.error(key, f"{_describe(fname)}: the path contains a NUL character or cannot be encoded")
        return None, None, ""
    named = Path(base_dir) / fname  # the format is the name's, even through a symbolic link
    if named.suffix.lower() not in (".obj", ".ply"):
        c.error(key, f"{_quote(fname)}: unsupported mesh format; expected a .obj or .ply file")
        return None, None, ""
    if c.geometry_refused:
        return _PLACEHOLDER, file, ""
    try:
        data = limits.read_regular_file(file, limits.mesh_file_max_bytes(), what="a mesh file")
    except InputFileError as e:
        where = f" (looked for {file})" if e.reason == "file not found" else ""
        c.error(key, f"mesh file {_quote(fname)}: {e.reason}{where}")
        return None, None, ""
    try:
        mesh = geometry.load_mesh(named, smooth, data=data, coordinate_limit=COORDINATE_LIMIT)
    except MeshError as e:
        c.error(key, f"{_quote(fname)}: {e}")
        return None, None, ""
    return mesh, file, hashlib.sha256(data).hexdigest()


def _build_shape(c: _Checker, t: _Table, path: str, shape: str, smooth: bool, base_dir: Path):
    """Tessellate a built-in shape or read a mesh file; returns (mesh, file, sha256) or (None, None, "")."""
    params = {}
    for key, (default, lo, hi) in _TESSELLATION[shape].items():
        params[key] = t.integer(key, default=default, lo=lo, hi=hi)
    if any(v is None for v in params.values()):
        return None, None, ""
    if shape == "mesh":
        return _read_mesh_file(c, t, path, smooth, base_dir)
    if t.has("file"):
        t.raw("file")
        c.error(_join(path, "file"), f"only shape = \"mesh\" takes a file (shape is {shape!r})")
    if c.geometry_refused:
        return _PLACEHOLDER, None, ""
    if shape == "sphere":
        return geometry.sphere(params["segments"], params["rings"], smooth), None, ""
    if shape == "rectangle":
        return geometry.rectangle(params["subdivisions"]), None, ""
    if shape == "cube":
        return geometry.cube(params["subdivisions"]), None, ""
    return geometry.disk(params["segments"]), None, ""


def _check_world_extent(c: _Checker, path: str, t: _Table, mesh: geometry.TriangleMesh, world: np.ndarray) -> bool:
    """False (and an issue) if a vertex lands beyond ±COORDINATE_LIMIT in world space."""
    lo, hi = mesh.positions.min(axis=0), mesh.positions.max(axis=0)
    corners = np.array([[(lo, hi)[(k >> i) & 1][i] for i in range(3)] for k in range(8)])
    if np.abs(corners @ world[:3, :3].T + world[:3, 3]).max() <= COORDINATE_LIMIT:
        return True  # the box around the mesh stays inside: so does every vertex
    placed = mesh.positions @ world[:3, :3].T + world[:3, 3]
    bad = np.abs(placed).max(axis=1) > COORDINATE_LIMIT
    if not bad.any():
        return True
    i = int(np.argmax(bad))
    here = ", ".join(f"{x:g}" for x in mesh.positions[i])
    there = ", ".join(f"{x:g}" for x in placed[i])
    if t.has("file"):
        key, what = _join(path, "file"), f"{_quote(t.data['file'])}: the vertex at ({here})"
    else:
        key, what = _join(path, "transform"), f"the {t.data.get('shape')}'s vertex at ({here})"
    c.error(key, f"{what} lands at ({there}) in world space after the transform, beyond ±{COORDINATE_LIMIT:g} "
                 "(the renderers work in 32-bit floats); scale or move the object less")
    return False


def _shape_tables(data: dict) -> list[tuple[str, dict]]:
    """(key path, table) of every table that will be tessellated: the objects, and area lights with a shape."""
    out = []
    objects, lights = data.get("objects"), data.get("lights")
    for i, o in enumerate(objects if isinstance(objects, list) else []):
        if isinstance(o, dict):
            out.append((f"objects[{i}]", o))
    for i, light in enumerate(lights if isinstance(lights, list) else []):
        if isinstance(light, dict) and light.get("type") == "area" and "object" not in light:
            out.append((f"lights[{i}]", light))
    return out


def _estimate_shape(table: dict, base_dir: Path) -> tuple[str, int, str] | None:
    """(key to blame, bytes, what it is) for one shape table, from its raw values; None if unknown.

    Invalid values count as their defaults: validation reports them anyway.
    """
    shape = table.get("shape")
    if shape not in SHAPES:
        return None
    smooth = table.get("smooth", shape in ("sphere", "mesh"))
    smooth = smooth if isinstance(smooth, bool) else True
    params = {}
    for key, (default, lo, hi) in _TESSELLATION[shape].items():
        v = table.get(key, default)
        params[key] = v if isinstance(v, int) and not isinstance(v, bool) and lo <= v <= hi else default
    if shape != "mesh":
        vertices, faces = geometry.shape_counts(shape, **params)
        settings = ", ".join(f"{k} = {v}" for k, v in params.items())
        return next(iter(params)), limits.mesh_memory(vertices, faces, smooth), f"a {shape} of {faces:,} triangles ({settings})"
    fname = table.get("file")
    file = _mesh_path(base_dir, fname) if isinstance(fname, str) and "\0" not in fname else None
    size = None if file is None else limits.regular_file_size(file)
    if size is None:
        return None  # reading it reports why
    counts = None
    if fname.lower().endswith(".ply"):
        try:
            counts = limits.ply_header_counts(limits.read_head(file, 1 << 16))
        except InputFileError:
            return None
    what = f"mesh file {_quote(fname)} ({limits.format_size(size)}" + (f", {counts[1]:,} faces)" if counts else ")")
    return "file", limits.mesh_file_memory(size, smooth, counts), what


def _check_geometry_memory(c: _Checker, data: dict, base_dir: Path) -> None:
    """Refuse (one issue, and ``c.geometry_refused``) objects whose estimated memory exceeds the limit.

    Runs before anything is tessellated or read: a sphere of 4096 × 4096
    segments is 33 million triangles, 2.4 GB to validate and ~16 GB to render.
    """
    estimates = [(path, e) for path, table in _shape_tables(data) if (e := _estimate_shape(table, base_dir))]
    total = sum(e[1] for _, e in estimates)
    over = limits.over_limit_text(total, "to tessellate and render") if estimates else None
    if over is None:
        return
    path, (key, size, what) = max(estimates, key=lambda pe: pe[1][1])
    if len(estimates) > 1:
        what = (f"{what}, the largest ({limits.format_size(size)}) of the scene's {len(estimates)} objects: "
                "together they")
    c.error(_join(path, key), f"{what} would need {over}; use fewer triangles, or raise {limits.MEMORY_LIMIT_ENV}")
    c.geometry_refused = True


def _read_object(c: _Checker, path: str, data: Any, base_dir: Path, materials: dict, *, for_light: bool = False):
    """Read an object table (or an area light's own shape). Returns an Object or None."""
    t = _Table(c, data, path)
    name = t.string("name", required=not for_light, pattern=IDENT_RE, what="object name")
    shape = t.string("shape", required=True, choices=SHAPES)
    material = None
    if not for_light:
        material = t.string("material", required=True)
        if material is not None and material not in materials:
            c.error(_join(path, "material"), f"unknown material {_quote(material)}; defined: {', '.join(sorted(materials)) or 'none'}")
            material = None
    smooth = t.boolean("smooth", default=(shape == "sphere" or shape == "mesh"))
    world = _read_transform(c, t.raw("transform", {}), _join(path, "transform"))
    mesh = file = None
    digest = ""
    if shape is not None and smooth is not None:
        mesh, file, digest = _build_shape(c, t, path, shape, smooth, base_dir)
    t.finish(("radiance", "type") if for_light else None)
    if _any_none(shape, smooth, world, mesh) or (not for_light and (name is None or material is None)):
        return None
    if not _check_world_extent(c, path, t, mesh, world):
        return None
    if np.linalg.det(world[:3, :3]) < 0:
        mesh = mesh.with_flipped_winding()  # a mirroring transform would turn face normals inward
    return Object(name or "", shape, material or "", smooth, mesh, world, file, digest)


def _read_light(c: _Checker, path: str, data: Any, index: int, base_dir: Path, materials: dict, objects: list):
    t = _Table(c, data, path)
    ltype = t.string("type", required=True, choices=LIGHT_TYPES)
    name = t.string("name", default=f"light{index}", pattern=IDENT_RE, what="light name")
    if ltype is None or name is None:
        return None
    if ltype == "point":
        pos = t.vec3("position", required=True)
        inten = t.color("intensity", required=True, what="intensity")
        t.finish()
        return None if _any_none(pos, inten) else PointLight(name, pos, inten)
    if ltype == "spot":
        pos = t.vec3("position", required=True)
        target = t.vec3("target", required=True)
        inten = t.color("intensity", required=True, what="intensity")
        cutoff = t.number("cutoff_angle", default=20.0, lo=0.0, hi=90.0, lo_open=True)
        beam = t.number("beam_width", default=None, lo=0.0, hi=90.0) if t.has("beam_width") else (
            None if cutoff is None else 0.75 * cutoff)
        t.finish()
        if _any_none(pos, target, inten, cutoff, beam):
            return None
        if beam > cutoff:
            c.error(_join(path, "beam_width"), f"beam_width {beam:g}° is wider than cutoff_angle {cutoff:g}°")
            return None
        if np.linalg.norm(np.subtract(target, pos)) <= 1e-12:
            c.error(_join(path, "target"), "target equals position; the spot has no direction")
            return None
        return SpotLight(name, pos, target, inten, cutoff, beam)
    if ltype == "directional":
        d = t.vec3("direction", required=True, nonzero=True)
        e = t.color("irradiance", required=True, what="irradiance")
        t.finish()
        return None if _any_none(d, e) else DirectionalLight(name, tuple(np.asarray(d) / np.linalg.norm(d)), e)
    if ltype == "ambient":
        r = t.color("radiance", required=True, what="radiance")
        t.finish()
        return None if r is None else AmbientLight(name, r)
    # area: an existing emissive object, or a shape of its own with a radiance
    if t.has("object"):
        oname = t.string("object")
        t.finish()
        if oname is None:
            return None
        match = [o for o in objects if o is not None and o.name == oname]
        if not match:
            c.error(_join(path, "object"), f"unknown object {_quote(oname)}")
            return None
        mat = materials.get(match[0].material)
        if mat is None or not mat.is_emissive:
            c.error(_join(path, "object"), f"object {_quote(oname)} has no emission (its material {match[0].material!r} needs emission > 0)")
            return None
        return AreaLight(name, oname, mat.emission)
    radiance = t.color("radiance", required=True, what="radiance")
    t.raw("type")
    t.raw("name")
    obj = _read_object(c, path, data, base_dir, materials, for_light=True)
    if obj is None or radiance is None:
        return None
    mat_name = f"light:{name}"
    materials[mat_name] = Material(mat_name, "blinn-phong", None, None, 0.0, (0.0, 0.0, 0.0), 0.0, (1.0, 1.0, 1.0), 1.0, radiance, False)
    obj = Object(name, obj.shape, mat_name, obj.smooth, obj.mesh, obj.world_from_object, obj.file, obj.file_sha256)
    objects.append(obj)
    return AreaLight(name, name, radiance)


def _read_render(c: _Checker, data: Any) -> RenderSettings | None:
    t = _Table(c, data, "render")
    values = {}
    for key, r in RENDER_LIMITS.items():
        v = t.raw(key, r.default)
        message = check_render_setting(key, v)
        if message is not None:
            c.error(_join("render", key), message)
        values[key] = v
    t.finish()
    if len(c.issues_at("render.")) or not t.ok:
        return None
    return RenderSettings(**{k: int(v) for k, v in values.items()})


# --------------------------------------------------------------------------- key paths and sweeps

_KEY_PATH_RE = re.compile(r"^[A-Za-z0-9_-]+(\[\d+\])*(\.[A-Za-z0-9_-]+(\[\d+\])*)*$")
_TOKEN_RE = re.compile(r"([A-Za-z0-9_-]+)|\[(\d+)\]")


def parse_key_path(path: str) -> list[str | int]:
    """``"lights[0].position"`` → ``["lights", 0, "position"]``; ValueError if malformed."""
    if not isinstance(path, str) or not _KEY_PATH_RE.match(path):
        raise ValueError(f"malformed key path {_quote(path)}; expected e.g. 'lights[0].position'")
    return [m.group(1) if m.group(1) is not None else int(m.group(2)) for m in _TOKEN_RE.finditer(path)]


def set_key_path(data: dict, path: str, value: Any) -> dict:
    """A deep copy of ``data`` with the value at key path ``path`` replaced (or added).

    Raises ``KeyError`` naming the first missing part (arrays must hold the
    index; a table may get a new key, which validation then judges).
    """
    out = json.loads(json.dumps(data))
    tokens = parse_key_path(path)
    target = out
    for i, tok in enumerate(tokens[:-1]):
        where = "".join(f"[{t}]" if isinstance(t, int) else ("." if j else "") + t for j, t in enumerate(tokens[: i + 1]))
        if isinstance(tok, int):
            if not isinstance(target, list) or not 0 <= tok < len(target):
                raise KeyError(f"{where}: no such array element")
        elif not isinstance(target, dict) or tok not in target:
            if isinstance(target, dict):
                target[tok] = {}
            else:
                raise KeyError(f"{where}: not a table")
        target = target[tok]
    last = tokens[-1]
    if isinstance(last, int):
        if not isinstance(target, list) or not 0 <= last < len(target):
            raise KeyError(f"{path}: no such array element")
    elif not isinstance(target, dict):
        raise KeyError(f"{path}: the parent is not a table")
    target[last] = json.loads(json.dumps(value))
    return out


def with_value(scene: "Scene", key: str, value: Any) -> "Scene":
    """The scene re-validated with the value at ``key`` replaced (no sweep of its own)."""
    data = {k: v for k, v in scene.raw.items() if k != "sweep"}
    try:
        data = set_key_path(data, key, value)
    except (KeyError, ValueError) as e:
        raise SceneError.single(scene.source, "sweep.key", str(e).strip("'\"")) from None
    return scene_from_dict(data, source=scene.source, base_dir=scene.base_dir)


def _read_sweep(c: _Checker, data: Any) -> Sweep | None:
    t = _Table(c, data, "sweep")
    key = t.string("key", required=True)
    values = t.raw("values", required=True)
    labels = t.raw("labels", None)
    t.finish()
    if key is None or values is _MISSING:
        return None
    try:
        tokens = parse_key_path(key)
    except ValueError as e:
        c.error("sweep.key", str(e))
        return None
    if tokens[0] in ("name", "sweep"):
        c.error("sweep.key", f"{_quote(key)} cannot be swept")
        return None
    if not isinstance(values, list) or not values:
        c.error("sweep.values", f"expected a non-empty array of values, found {_describe(values)}")
        return None
    if len(values) > MAX_SWEEP_POINTS:
        c.error("sweep.values", f"{len(values)} values; a sweep may have at most {MAX_SWEEP_POINTS} "
                                "(each is a scene validated and rendered)")
        return None
    if labels is None:
        labels = [_label(key, v) for v in values]
    elif not (isinstance(labels, list) and len(labels) == len(values) and all(isinstance(x, str) for x in labels)):
        c.error("sweep.labels", f"expected {len(values)} strings, one per value, found {_describe(labels)}")
        return None
    if len(set(labels)) != len(labels):
        c.error("sweep.labels", "labels must be distinct")
        return None
    return Sweep(key, tuple(values), tuple(labels))


def _label(key: str, value: Any) -> str:
    last = parse_key_path(key)[-1]
    text = json.dumps(value, separators=(",", ":")) if not isinstance(value, str) else value
    return f"{last}={text}" if len(text) <= 24 else f"{last}#{hashlib.sha256(text.encode()).hexdigest()[:6]}"


# --------------------------------------------------------------------------- entry points


def scene_from_dict(data: Any, *, source: str | Path = "<scene>", base_dir: Path | None = None,
                    extra_digest: bytes = b"") -> Scene:
    """Validate a parsed scene (the dict a TOML file gives) into a :class:`Scene`.

    Raises
    ------
    SceneError
        With every problem found, each naming ``source`` and its key path.
    """
    source = str(source)
    c = _Checker(source)
    base_dir = Path(base_dir) if base_dir is not None else (Path(source).parent if source != "<scene>" else Path.cwd())
    top = _Table(c, data, "")
    if not top.ok:
        raise SceneError(c.issues)
    name = top.string("name", required=True, pattern=NAME_RE, what="scene name (lowercase letters, digits, dashes)")
    description = top.string("description", default="")
    camera_raw = top.raw("camera", required=True)
    camera = None if camera_raw is _MISSING else _read_camera(c, camera_raw)

    materials, known_materials = _read_materials(c, top)
    _check_geometry_memory(c, data, base_dir)
    objects: list[Object | None] = []
    seen: dict[str, str] = {}
    for opath, odata in _array_of_tables(top, "objects"):
        # an object whose material failed validation is not reported twice
        o = _read_object(c, opath, odata, base_dir, {k: None for k in known_materials})
        if o is not None:
            if o.name in seen:
                c.error(_join(opath, "name"), f"duplicate object name {o.name!r} (first at {seen[o.name]})")
            seen[o.name] = opath
            if o.material not in materials:
                o = None  # its material is invalid, reported already
        objects.append(o)

    lights: list[Light] = []
    lseen: dict[str, str] = {}
    for i, (lpath, ldata) in enumerate(_array_of_tables(top, "lights")):
        light = _read_light(c, lpath, ldata, i, base_dir, materials, objects)
        if light is not None:
            if light.name in lseen:
                c.error(_join(lpath, "name"), f"duplicate light name {light.name!r} (first at {lseen[light.name]})")
            if light.type == "area" and light.name in seen and light.object == light.name:
                c.error(_join(lpath, "name"), f"light name {light.name!r} is also an object's name")
            lseen[light.name] = lpath
            lights.append(light)
    # every emissive object is an area light, listed or not
    listed = {l.object for l in lights if isinstance(l, AreaLight)}
    for o in objects:
        if o is not None and o.name not in listed and o.material in materials and materials[o.material].is_emissive:
            lights.append(AreaLight(f"emitter:{o.name}", o.name, materials[o.material].emission))

    render = _read_render(c, top.raw("render", {}))
    sweep = _read_sweep(c, top.raw("sweep")) if top.has("sweep") else None
    top.finish()
    if c.issues:
        raise SceneError(c.issues)
    # a black or empty scene is valid (its metrics say what is undefined), but rarely what was meant
    warnings = []
    if not lights:
        warnings.append(SceneIssue(source, "lights", "the scene has no lights and no emissive objects: "
                                                     "every image is black"))
    if not objects:
        warnings.append(SceneIssue(source, "objects", "the scene has no objects: the images show only the sky"))

    raw_json = json.dumps(data, sort_keys=True, default=str)
    h = hashlib.sha256(raw_json.encode())
    for o in objects:
        if o.file is not None:
            h.update(o.file_sha256.encode())  # the bytes read, not the file as it may be now
    h.update(extra_digest)
    scene = Scene(
        name=name,
        description=description,
        camera=camera,
        materials=MappingProxyType(materials),
        objects=tuple(objects),
        lights=tuple(lights),
        render=render,
        source=source,
        raw=MappingProxyType(json.loads(raw_json)),
        digest=h.hexdigest(),
        sweep=sweep,
        base_dir=base_dir,
        warnings=tuple(warnings),
    )
    if sweep is not None:
        _check_sweep_points(scene, sweep)
    return scene


def _read_materials(c: _Checker, top: _Table) -> tuple[dict[str, Material], set[str]]:
    """The valid materials, and the names of all (an object naming an invalid one is not reported twice)."""
    materials: dict[str, Material] = {}
    mats_raw = top.raw("materials", {})
    if not isinstance(mats_raw, dict):
        c.error("materials", f"expected a table of materials ([materials.NAME]), found {_describe(mats_raw)}")
        return materials, set()
    for mname, mdata in mats_raw.items():
        m = _read_material(c, str(mname), mdata)
        if m is not None:
            materials[str(mname)] = m
    return materials, set(mats_raw)


def _check_sweep_points(scene: Scene, sweep: Sweep) -> None:
    """Every sweep point must be a valid scene too: a SceneError with the first problem of each that is not."""
    issues = []
    for i, value in enumerate(sweep.values):
        try:
            with_value(scene, sweep.key, value)
        except SceneError as e:
            issues.append(SceneIssue(scene.source, f"sweep.values[{i}]",
                                     f"makes the scene invalid: {e.issues[0].path}: {e.issues[0].message}"))
    if issues:
        raise SceneError(issues)


def read_scene_file(path: str | Path) -> dict:
    """Parse a TOML scene file; every problem becomes a :class:`SceneError` naming the file.

    The file must be a regular file of at most :data:`SCENE_FILE_MAX_BYTES`
    (:func:`compare.limits.read_regular_file`: a FIFO, a device, a directory,
    a symlink loop or a NUL in the path is refused, never opened or read
    without end), UTF-8, and TOML (a syntax error names its line).
    """
    try:
        data = limits.read_regular_file(path, SCENE_FILE_MAX_BYTES, what="a scene file")
    except InputFileError as e:
        raise SceneError.single(_path_text(path), "", e.reason) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise SceneError.single(_path_text(path), "", f"not UTF-8 text (byte {e.start})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SceneError.single(_path_text(path), "", f"TOML syntax error: {e}") from None
    except RecursionError:
        raise SceneError.single(_path_text(path), "", "TOML syntax error: nesting too deep "
                                                      "(arrays or tables nested hundreds of levels)") from None


def _path_text(path: str | os.PathLike) -> str:
    return os.fsdecode(path)


def load_scene(path: str | Path) -> Scene:
    """Read and validate a scene file (see :func:`read_scene_file` for what a file must be)."""
    data = read_scene_file(path)
    path = Path(_path_text(path))
    return scene_from_dict(data, source=path, base_dir=path.parent)


def scene_files(directory: str | Path) -> list[Path]:
    """The scene files of a directory, sorted by name (see :func:`expand_scene_paths` for arguments)."""
    return sorted(Path(directory).glob("*.toml"))


def expand_scene_paths(args: Iterable[str | os.PathLike]) -> tuple[list[Path], list[SceneIssue]]:
    """Scene files from command-line arguments, and a :class:`SceneIssue` for each that is not one.

    A directory gives its ``*.toml`` files sorted by name (not its hidden
    ones: editors' lock files such as ``.#x.toml`` are dangling links), a
    regular file itself. A missing path, a NUL in the path, a symlink loop,
    a name too long, a FIFO, a device, an unreadable or empty directory becomes
    an issue (``path`` empty, ``file`` the argument) instead of an exception;
    the same file given twice (by another name, a link, or in a directory
    also given) is listed once, where it first appears.

    Parameters
    ----------
    args : iterable of str or path-like
        What the user gave; nothing is read but directory listings.

    Returns
    -------
    files : list of Path
        Regular files, in the order given.
    issues : list of SceneIssue
        One per argument (or directory entry) that cannot be a scene file.
    """
    files: list[Path] = []
    issues: list[SceneIssue] = []
    seen: set[tuple[int, int]] = set()

    def add(path: str, st: os.stat_result) -> None:
        if (st.st_dev, st.st_ino) in seen:
            return
        seen.add((st.st_dev, st.st_ino))
        if stat.S_ISREG(st.st_mode):
            files.append(Path(path))
        else:
            issues.append(SceneIssue(path, "", f"{limits.file_kind(st.st_mode)}, not a regular file"))

    for arg in args:
        text = _path_text(arg)
        st = _stat_or_issue(text, issues)
        if st is not None and stat.S_ISDIR(st.st_mode):
            for entry in _directory_scene_files(text, issues):
                est = _stat_or_issue(entry, issues)
                if est is not None:
                    add(entry, est)  # a directory named x.toml is not a scene file either
        elif st is not None:
            add(text, st)
    return files, issues


def _stat_or_issue(path: str, issues: list[SceneIssue]) -> os.stat_result | None:
    if "\0" in path:
        issues.append(SceneIssue(path, "", "the path contains a NUL character"))
        return None
    try:
        return os.stat(path)
    except (OSError, ValueError) as e:
        issues.append(SceneIssue(path, "", limits.describe_os_error(e)))
        return None


def _directory_scene_files(directory: str, issues: list[SceneIssue]) -> list[str]:
    try:
        with os.scandir(directory) as it:
            names = sorted(e.name for e in it if e.name.endswith(".toml") and not e.name.startswith("."))
    except OSError as e:
        issues.append(SceneIssue(directory, "", f"cannot list the directory: {limits.describe_os_error(e)}"))
        return []
    if not names:
        issues.append(SceneIssue(directory, "", "no scene files (*.toml) in this directory"))
    return [os.path.join(directory, n) for n in names]
