"""Scene files: TOML in, validated frozen dataclasses out.

A scene file is read by :func:`load_scene` (or a parsed dict by
:func:`scene_from_dict`). Every problem of a file is collected and raised at
once as a :class:`~compare.errors.SceneError` naming the file, the key path and
what was expected. The physical meaning of every field is in docs/design.md §1.
Command-line arguments become scene files through :func:`expand_scene_paths`;
the ``[render]`` settings' bounds are :data:`RENDER_LIMITS`, checked by
:func:`check_render_setting` for files and command-line flags alike.

Scene and mesh files are read as regular files only, with a size cap
(:data:`SCENE_FILE_MAX_BYTES`, :func:`compare.limits.mesh_file_max_bytes`),
and the memory the objects will need is estimated from their tessellation
parameters before any is tessellated (:mod:`compare.limits`).

The package's interface is what this module exports (``__all__``); its
modules are its own:

==================  ===========================================================
module              what it is for
==================  ===========================================================
``model``           the frozen dataclasses: Camera, Material, Object, the
                    lights, RenderSettings, Sweep, Scene
``bounds``          every bound a scene is checked against, with where it comes
                    from: coordinates, camera, ``[render]``, sweeps, file size
``messages``        how error messages write key paths, values and intervals
``reading``         the reading machinery: the checker that collects every
                    problem, the typed getters of a TOML table
``camera``          the ``[camera]`` table
``materials``       the ``[materials.NAME]`` tables
``energy``          the lobes' largest albedo and the materials' energy check
``transforms``      an object's ``transform`` table
``shapes``          objects: tessellation, mesh files, their memory estimate
``lights``          the ``[[lights]]`` tables
``settings``        the ``[render]`` table
``sweeps``          key paths, the ``[sweep]`` table and its labels
``validate``        :func:`scene_from_dict`, :func:`with_value`: a parsed
                    scene (or a sweep point) validated into a Scene
``files``           scene files: reading, loading, command-line arguments
==================  ===========================================================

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

from .bounds import (
    COORDINATE_LIMIT,
    FAR_CLIP_MAX,
    FLOAT32_EPS,
    MAX_SWEEP_POINTS,
    NEAR_CLIP_MIN,
    PIXEL_FOOTPRINT_MIN,
    RENDER_LIMITS,
    SCENE_FILE_MAX_BYTES,
    SettingRange,
    check_render_setting,
    fov_range,
    pixel_footprint,
)
from .energy import lobe_albedo_max
from .files import expand_scene_paths, load_scene, read_scene_file, scene_files
from .model import (
    IDENT_RE,
    LIGHT_TYPES,
    MODELS,
    NAME_RE,
    RGB,
    SHAPES,
    SPECULAR_MODELS,
    AmbientLight,
    AreaLight,
    Camera,
    DirectionalLight,
    Light,
    Material,
    Object,
    PointLight,
    RenderSettings,
    Scene,
    SpotLight,
    Sweep,
    Vec3,
)
from .sweeps import parse_key_path, set_key_path, sweep_label, sweep_value_text
from .validate import scene_from_dict, sweep_points, with_value

__all__ = [
    # the dataclasses (model)
    "Scene", "Camera", "Material", "Object", "Light", "PointLight", "SpotLight", "DirectionalLight",
    "AmbientLight", "AreaLight", "RenderSettings", "Sweep", "Vec3", "RGB",
    "NAME_RE", "IDENT_RE", "SHAPES", "MODELS", "SPECULAR_MODELS", "LIGHT_TYPES",
    # files and validation (files, validate)
    "load_scene", "read_scene_file", "scene_from_dict", "scene_files", "expand_scene_paths",
    # key paths and sweeps (sweeps, validate)
    "parse_key_path", "set_key_path", "sweep_points", "with_value", "sweep_label", "sweep_value_text",
    # bounds
    "COORDINATE_LIMIT", "FLOAT32_EPS", "FAR_CLIP_MAX", "NEAR_CLIP_MIN", "PIXEL_FOOTPRINT_MIN", "MAX_SWEEP_POINTS",
    "SCENE_FILE_MAX_BYTES", "SettingRange", "RENDER_LIMITS", "check_render_setting", "pixel_footprint", "fov_range",
    # energy
    "lobe_albedo_max",
]
