"""The ``[render]`` table: rendering defaults checked against :data:`RENDER_LIMITS`."""

from __future__ import annotations

from typing import Any

from .bounds import RENDER_LIMITS, check_patch_size, check_render_setting
from .messages import join_path
from .model import RenderSettings
from .reading import Checker, Table


def read_render(c: Checker, data: Any) -> RenderSettings | None:
    """The ``[render]`` table, each setting checked by :func:`check_render_setting`; None if any is invalid."""
    t = Table(c, data, "render")
    values = {}
    for key, r in RENDER_LIMITS.items():
        v = t.raw(key, r.default)
        message = check_render_setting(key, v)
        if message is not None:
            c.error(join_path("render", key), message)
        values[key] = v
    patch_size = t.raw("patch_size", None)
    if patch_size is not None:
        message = check_patch_size(patch_size)
        if message is not None:
            c.error(join_path("render", "patch_size"), message)
    t.finish()
    if len(c.issues_at("render.")) or not t.ok:
        return None
    return RenderSettings(**{k: int(v) for k, v in values.items()},
                          patch_size=None if patch_size is None else float(patch_size))
