"""Quality presets and render options of a batch: what ``preview`` and ``final`` do to a scene."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .limits import check_render_memory
from .scene import Scene, check_render_setting, scene_from_dict, set_key_path

#: Quality presets of a batch.
QUALITIES = ("preview", "final")

#: What ``preview`` does to a scene's own settings: caps, never raises them.
PREVIEW = {
    "max_long_side": 160,  # pixels; the camera's resolution is scaled down to this
    "spp": 64,             # reference samples per pixel, per pass
    "passes": 4,           # independent passes (>= 3: jackknife intervals)
    "bounces": 3,          # per-bounce images
    "local_spp": 16,       # sub-pixel samples of the local renderer (edges of bright emitters need them)
    "radiosity_patches": 1024,  # the radiosity rung's patch count (a scene's own patch_size is kept)
}

@dataclass(frozen=True)
class RenderOptions:
    """How a batch renders each scene.

    Parameters
    ----------
    quality : {"preview", "final"}
        ``preview`` caps resolution, samples, passes and bounces
        (:data:`PREVIEW`); ``final`` uses the scene's own ``[render]``.
    spp : int, optional
        Reference samples per pixel per pass; overrides the preset and the scene.
    target_error : float, optional
        Relative standard error at which the reference stops adding passes
        (passed to the reference renderer); mutually exclusive with ``spp``.
    variant : str
        Mitsuba variant requested (``"auto"``: see :mod:`compare.mitsuba.variants`).
    """

    quality: str = "preview"
    spp: int | None = None
    target_error: float | None = None
    variant: str = "auto"

    def __post_init__(self) -> None:
        if self.quality not in QUALITIES:
            raise ValueError(f"unknown quality {self.quality!r}; valid: {', '.join(QUALITIES)}")
        if self.spp is not None:  # the same limits as a scene file's render.spp
            problem = check_render_setting("spp", self.spp)
            if problem is not None:
                raise ValueError(f"--spp: {problem}")
        if self.target_error is not None:
            if not (isinstance(self.target_error, (int, float)) and math.isfinite(self.target_error)
                    and self.target_error > 0):
                raise ValueError(f"target_error must be a positive number, got {self.target_error!r}")
            if self.spp is not None:
                raise ValueError("give either spp or target_error, not both")

    def to_dict(self) -> dict:
        """Plain values (for cache keys, EXR headers and JSON)."""
        d: dict[str, Any] = {"quality": self.quality, "spp": self.spp, "target_error": self.target_error,
                             "variant": self.variant}
        if self.quality == "preview":
            d["preview"] = dict(PREVIEW)
        return d


def prepare_scene(scene: Scene, options: RenderOptions, *, fixed_keys: tuple[str, ...] = ()) -> Scene:
    """The scene as it is rendered under ``options``: the quality preset and ``spp`` applied.

    Parameters
    ----------
    scene : Scene
        One validated scene (one sweep point).
    options : RenderOptions
    fixed_keys : tuple of str
        Key paths being swept; the preset leaves them as they are (a sweep of
        ``render.spp`` in preview quality still sweeps).

    Returns
    -------
    Scene
        Re-validated through :func:`~compare.scene.scene_from_dict` (so its
        ``digest`` covers the settings actually used); ``scene`` itself when
        nothing changes.
    """
    changes: dict[str, Any] = {}
    fixed = set(fixed_keys)
    r = scene.render
    if options.quality == "preview":
        cam = scene.camera
        long_side = max(cam.width, cam.height)
        if long_side > PREVIEW["max_long_side"] and "camera.resolution" not in fixed and "camera" not in fixed:
            s = PREVIEW["max_long_side"] / long_side
            changes["camera.resolution"] = [max(1, round(cam.width * s)), max(1, round(cam.height * s))]
        for key in ("spp", "passes", "bounces", "local_spp", "radiosity_patches"):
            if f"render.{key}" not in fixed and "render" not in fixed and getattr(r, key) > PREVIEW[key]:
                changes[f"render.{key}"] = PREVIEW[key]
    if options.spp is not None and options.spp != r.spp:
        changes["render.spp"] = options.spp
    if not changes:
        return scene
    data = {k: v for k, v in scene.raw.items() if k != "sweep"}
    for key, value in changes.items():
        data = set_key_path(data, key, value)
    return scene_from_dict(data, source=scene.source, base_dir=scene.base_dir)


#: Fewest passes of a reference rendered to a target error (the jackknife of noise-corrected metrics needs 3).
MIN_ADAPTIVE_PASSES = 3
#: Most passes a reference rendered to a target error may take (every pass is kept in memory).
MAX_ADAPTIVE_PASSES = 256


def max_reference_passes(scene: Scene) -> int:
    """The most reference passes (≤ :data:`MAX_ADAPTIVE_PASSES`) whose buffers fit the memory limit.

    Every pass is kept (the intervals resample them), so a target error on a
    large image stops adding passes where memory ends rather than where the
    machine does (:func:`compare.limits.check_render_memory`).
    """
    lo, hi = MIN_ADAPTIVE_PASSES, MAX_ADAPTIVE_PASSES
    if check_render_memory(scene, passes=hi) is None:
        return hi
    while hi - lo > 1:  # the estimate grows with the passes: bisect for the last that fits
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if check_render_memory(scene, passes=mid) is None else (lo, mid)
    return lo
