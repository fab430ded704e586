"""Scene files: TOML in, validated frozen dataclasses out.

A scene file is read by :func:`load_scene` (or a parsed dict by
:func:`scene_from_dict`). Every problem of a file is collected and raised at
once as a :class:`~compare.errors.SceneError` naming the file, the key path and
what was expected. The physical meaning of every field is in DESIGN.md §1.

Notes
-----
========================  =====================================================
field                     unit / domain
========================  =====================================================
camera.fov                degrees, in (0, 180), along ``fov_axis``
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
import re
import tomllib
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np

from . import geometry
from .errors import MeshError, SceneError, SceneIssue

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
class RenderSettings:
    """Defaults for rendering a scene.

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

    spp: int = 64
    passes: int = 4
    max_depth: int = -1
    bounces: int = 4
    local_spp: int = 16
    seed: int = 0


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

    def error(self, path: str, message: str) -> None:
        self.issues.append(SceneIssue(self.file, path, message))


def _any_none(*values) -> bool:
    return any(v is None for v in values)


def _join(path: str, key: str | int) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else key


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
            self.c.error(p, f"{v!r} is not one of: {', '.join(choices)}")
            return None
        if pattern is not None and not pattern.match(v):
            self.c.error(p, f"{v!r} is not a valid {what or 'name'}")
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
    near = t.number("near_clip", default=1e-2, lo=0.0, lo_open=True)
    far = t.number("far_clip", default=1e4, lo=0.0, lo_open=True)
    t.finish()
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


def _read_material(c: _Checker, name: str, data: Any) -> Material | None:
    path = _join("materials", name)
    if not IDENT_RE.match(name):
        c.error(path, f"{name!r} is not a valid material name (letters, digits, '_', '-')")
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


def _build_shape(c: _Checker, t: _Table, path: str, shape: str, smooth: bool, base_dir: Path):
    """Tessellate a built-in shape or read a mesh file; returns (mesh, file) or (None, None)."""
    params = {}
    for key, (default, lo, hi) in _TESSELLATION[shape].items():
        params[key] = t.integer(key, default=default, lo=lo, hi=hi)
    if any(v is None for v in params.values()):
        return None, None
    if shape == "mesh":
        fname = t.string("file", required=True)
        if fname is None:
            return None, None
        file = (base_dir / fname).resolve()
        if file.suffix.lower() not in (".obj", ".ply"):
            c.error(_join(path, "file"), f"{fname!r}: unsupported mesh format; expected a .obj or .ply file")
            return None, None
        if not file.is_file():
            c.error(_join(path, "file"), f"mesh file {fname!r} not found (looked for {file})")
            return None, None
        try:
            return geometry.load_mesh(file, smooth), file
        except MeshError as e:
            c.error(_join(path, "file"), f"{fname!r}: {e}")
            return None, None
    if t.has("file"):
        t.raw("file")
        c.error(_join(path, "file"), f"only shape = \"mesh\" takes a file (shape is {shape!r})")
    if shape == "sphere":
        return geometry.sphere(params["segments"], params["rings"], smooth), None
    if shape == "rectangle":
        return geometry.rectangle(params["subdivisions"]), None
    if shape == "cube":
        return geometry.cube(params["subdivisions"]), None
    return geometry.disk(params["segments"]), None


def _read_object(c: _Checker, path: str, data: Any, base_dir: Path, materials: dict, *, for_light: bool = False):
    """Read an object table (or an area light's own shape). Returns an Object or None."""
    t = _Table(c, data, path)
    name = t.string("name", required=not for_light, pattern=IDENT_RE, what="object name")
    shape = t.string("shape", required=True, choices=SHAPES)
    material = None
    if not for_light:
        material = t.string("material", required=True)
        if material is not None and material not in materials:
            c.error(_join(path, "material"), f"unknown material {material!r}; defined: {', '.join(sorted(materials)) or 'none'}")
            material = None
    smooth = t.boolean("smooth", default=(shape == "sphere" or shape == "mesh"))
    world = _read_transform(c, t.raw("transform", {}), _join(path, "transform"))
    mesh = file = None
    if shape is not None and smooth is not None:
        mesh, file = _build_shape(c, t, path, shape, smooth, base_dir)
    t.finish(("radiance", "type") if for_light else None)
    if _any_none(shape, smooth, world, mesh) or (not for_light and (name is None or material is None)):
        return None
    if np.linalg.det(world[:3, :3]) < 0:
        mesh = mesh.with_flipped_winding()  # a mirroring transform would turn face normals inward
    return Object(name or "", shape, material or "", smooth, mesh, world, file)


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
            c.error(_join(path, "object"), f"unknown object {oname!r}")
            return None
        mat = materials.get(match[0].material)
        if mat is None or not mat.is_emissive:
            c.error(_join(path, "object"), f"object {oname!r} has no emission (its material {match[0].material!r} needs emission > 0)")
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
    obj = Object(name, obj.shape, mat_name, obj.smooth, obj.mesh, obj.world_from_object, obj.file)
    objects.append(obj)
    return AreaLight(name, name, radiance)


def _read_render(c: _Checker, data: Any) -> RenderSettings | None:
    t = _Table(c, data, "render")
    d = RenderSettings()
    spp = t.integer("spp", default=d.spp, lo=1, hi=1 << 20)
    passes = t.integer("passes", default=d.passes, lo=2, hi=1024)
    max_depth = t.integer("max_depth", default=d.max_depth, lo=-1, hi=1 << 16)
    bounces = t.integer("bounces", default=d.bounces, lo=1, hi=64)
    local_spp = t.integer("local_spp", default=d.local_spp, lo=1, hi=1024)
    seed = t.integer("seed", default=d.seed, lo=0, hi=(1 << 31) - 1)
    t.finish()
    if max_depth == 0:
        c.error("render.max_depth", "0 renders nothing; expected -1 (unbounded) or >= 1")
        return None
    if local_spp is not None and math.isqrt(local_spp) ** 2 != local_spp:
        c.error("render.local_spp", f"{local_spp} is not a perfect square (stratified sub-pixel samples: 1, 4, 9, 16, ...)")
        return None
    if _any_none(spp, passes, max_depth, bounces, local_spp, seed):
        return None
    return RenderSettings(spp, passes, max_depth, bounces, local_spp, seed)


# --------------------------------------------------------------------------- key paths and sweeps

_KEY_PATH_RE = re.compile(r"^[A-Za-z0-9_-]+(\[\d+\])*(\.[A-Za-z0-9_-]+(\[\d+\])*)*$")
_TOKEN_RE = re.compile(r"([A-Za-z0-9_-]+)|\[(\d+)\]")


def parse_key_path(path: str) -> list[str | int]:
    """``"lights[0].position"`` → ``["lights", 0, "position"]``; ValueError if malformed."""
    if not isinstance(path, str) or not _KEY_PATH_RE.match(path):
        raise ValueError(f"malformed key path {path!r}; expected e.g. 'lights[0].position'")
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
        c.error("sweep.key", f"{key!r} cannot be swept")
        return None
    if not isinstance(values, list) or not values:
        c.error("sweep.values", f"expected a non-empty array of values, found {_describe(values)}")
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

    materials: dict[str, Material] = {}
    mats_raw = top.raw("materials", {})
    if isinstance(mats_raw, dict):
        for mname, mdata in mats_raw.items():
            m = _read_material(c, str(mname), mdata)
            if m is not None:
                materials[str(mname)] = m
    else:
        c.error("materials", f"expected a table of materials ([materials.NAME]), found {_describe(mats_raw)}")
    known_materials = set(mats_raw) if isinstance(mats_raw, dict) else set()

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
    if not c.issues and not lights:
        c.error("lights", "the scene has no lights and no emissive objects: every image would be black")
    if not c.issues and not [o for o in objects if o is not None]:
        c.error("objects", "the scene has no objects")
    if c.issues:
        raise SceneError(c.issues)

    raw_json = json.dumps(data, sort_keys=True, default=str)
    h = hashlib.sha256(raw_json.encode())
    for o in objects:
        if o.file is not None:
            h.update(o.file.read_bytes())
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
    )
    if sweep is not None:
        # every sweep point must be a valid scene too: report the first problem of each
        issues = []
        for i, value in enumerate(sweep.values):
            try:
                with_value(scene, sweep.key, value)
            except SceneError as e:
                issues.append(SceneIssue(source, f"sweep.values[{i}]", f"makes the scene invalid: {e.issues[0].path}: {e.issues[0].message}"))
        if issues:
            raise SceneError(issues)
    return scene


def read_scene_file(path: str | Path) -> dict:
    """Parse a TOML scene file; syntax errors become a :class:`SceneError` with the line."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise SceneError.single(path, "", "file not found") from None
    except OSError as e:
        raise SceneError.single(path, "", f"cannot read the file: {e.strerror or e}") from None
    except UnicodeDecodeError as e:
        raise SceneError.single(path, "", f"not UTF-8 text (byte {e.start})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SceneError.single(path, "", f"TOML syntax error: {e}") from None


def load_scene(path: str | Path) -> Scene:
    """Read and validate a scene file."""
    path = Path(path)
    return scene_from_dict(read_scene_file(path), source=path, base_dir=path.parent)


def scene_files(directory: str | Path) -> list[Path]:
    """The scene files of a directory, sorted by name."""
    return sorted(Path(directory).glob("*.toml"))
