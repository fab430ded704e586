"""What a validated scene is: the frozen dataclasses (camera, materials, objects, lights, settings, sweep)."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .. import geometry
from ..errors import SceneIssue
from ..textures import Texture
from .bounds import RENDER_LIMITS

if TYPE_CHECKING:
    from .textures import Resources

Vec3 = tuple[float, float, float]
RGB = tuple[float, float, float]

NAME_RE = re.compile(r"^[a-z0-9]+(-[a-z0-9]+)*$")
IDENT_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_-]*$")
SHAPES = ("sphere", "rectangle", "cube", "disk", "mesh")
MODELS = ("blinn-phong", "phong", "mirror", "dielectric")
#: The models of perfectly specular (delta) surfaces: no Phong terms, followed by Whitted's rays (docs/design.md §6).
SPECULAR_MODELS = ("mirror", "dielectric")
LIGHT_TYPES = ("point", "spot", "directional", "ambient", "area")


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

    Physical meaning (docs/design.md §1): ρ_d = k_diffuse·color_diffuse is the
    diffuse albedo (BRDF ρ_d/π), ρ_s = k_specular·color_specular the specular
    albedo of the energy-normalised lobe, ρ_a = k_ambient·color_ambient the
    ambient reflectance (default ρ_d + ρ_s).

    A colour may be a texture (``diffuse_texture``, ``specular_texture``;
    docs/design.md §8): then ρ_d(uv) = k_diffuse·texture(uv) (ρ_s likewise),
    ``color_diffuse`` (``color_specular``) holds the texture's mean value, so
    :attr:`rho_d` is the mean albedo over texels, and :attr:`rho_d_max` the
    largest (what the energy check uses). A textured ρ_a follows the textures
    (ρ_d(uv) + ρ_s(uv), or k_ambient·color_diffuse(uv) with ``k_ambient``
    alone).

    A ``mirror`` (reflectance R) or ``dielectric`` (smooth glass: ``ior``,
    ``transmittance``) has no Phong terms (ρ_d = ρ_s = ρ_a = 0): the local
    model leaves it black (but for its emission); Whitted ray tracing and the
    reference follow its delta lobes (:attr:`is_delta`).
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
    diffuse_texture: Texture | None = None
    specular_texture: Texture | None = None
    #: ``mirror``: the reflectance R (RGB) of the perfect specular reflector; None for the other models.
    reflectance: RGB | None = None
    #: ``dielectric``: the index of refraction inside (outside is vacuum, 1) and the transmittance applied
    #: at each crossing of the surface (Mitsuba's ``specular_transmittance``); exact unpolarised Fresnel.
    ior: float = 1.5
    transmittance: RGB = (1.0, 1.0, 1.0)

    @property
    def is_delta(self) -> bool:
        """A mirror or smooth dielectric (:data:`SPECULAR_MODELS`): no Phong terms, only delta lobes."""
        return self.model in SPECULAR_MODELS

    @property
    def rho_d(self) -> np.ndarray:
        return self.k_diffuse * np.asarray(self.color_diffuse)

    @property
    def rho_d_max(self) -> np.ndarray:
        """The largest diffuse albedo per channel (of the texture where it is one)."""
        t = self.diffuse_texture
        return self.rho_d if t is None else self.k_diffuse * t.maximum

    @property
    def rho_s_max(self) -> np.ndarray:
        """The largest specular albedo per channel (of the texture where it is one)."""
        t = self.specular_texture
        return self.rho_s if t is None else self.k_specular * t.maximum

    @property
    def is_textured(self) -> bool:
        return self.diffuse_texture is not None or self.specular_texture is not None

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
        return bool(np.any(self.rho_s_max > 0))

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

    def falloff(self, cos_theta: ArrayLike) -> np.ndarray:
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
    radiosity_patches : int
        The radiosity rung's patch count: at least this many (compare.radiosity).
    patch_size : float or None
        The radiosity rung's longest patch edge [m]; None: the largest that gives
        ``radiosity_patches``.
    """

    spp: int = RENDER_LIMITS["spp"].default
    passes: int = RENDER_LIMITS["passes"].default
    max_depth: int = RENDER_LIMITS["max_depth"].default
    bounces: int = RENDER_LIMITS["bounces"].default
    local_spp: int = RENDER_LIMITS["local_spp"].default
    seed: int = RENDER_LIMITS["seed"].default
    radiosity_patches: int = RENDER_LIMITS["radiosity_patches"].default
    patch_size: float | None = None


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
    #: Files the scene names that are held in memory (a glTF file's meshes and images), or None.
    resources: Resources | None = field(default=None, repr=False)

    def object_index(self, name: str) -> int:
        """The index in :attr:`objects` of the object named ``name``; KeyError if none is."""
        for i, o in enumerate(self.objects):
            if o.name == name:
                return i
        raise KeyError(name)

    def material_of(self, obj: Object) -> Material:
        """The material of ``obj``."""
        return self.materials[obj.material]
