"""A lightgap texture as a Mitsuba texture: the texels and the lookup of :mod:`compare.filtering`.

:func:`mitsuba_texture` makes an ``mi.Texture`` (a Python subclass, traced
into the rendering kernel of a JIT variant like the ``lightgap_phong``
BSDF) that evaluates ρ(uv) = lookup(texels, si.uv) with exactly the local
renderer's formula and texels: ``Texture.texels(k)``, the albedo texels of
a material's ``k_diffuse`` or ``k_specular`` (docs/design.md §8). In a scalar
variant the same lookup runs through NumPy, one shading point at a time.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

import numpy as np

from .. import filtering
from ..textures import Texture

__all__ = ["mitsuba_texture"]


def mitsuba_texture(texture: Texture, scale: float = 1.0, mi: ModuleType | None = None) -> Any:
    """An ``mi.Texture`` of the current variant giving ``scale·texture`` at ``si.uv`` (an RGB reflectance).

    Parameters
    ----------
    texture : Texture
    scale : float
        The material's ``k_diffuse`` or ``k_specular``
        (:meth:`compare.textures.Texture.texels`).
    mi : module, optional
        ``mitsuba`` with a variant set (default: the module, its current variant).
    """
    if mi is None:
        import mitsuba

        mi = mitsuba
    return _texture_class(mi)(texture, float(scale))


def _texture_class(mi: ModuleType) -> type:  # long: the class is defined here, for its base is the variant's
    """The texture class for the current variant (``mi.Texture`` differs per variant, as ``mi.BSDF`` does)."""
    jit = not mi.variant().startswith("scalar")

    class LightgapTexture(mi.Texture):  # type: ignore[name-defined]  # the variant's base class
        """Texels filtered by :func:`compare.filtering.lookup` at the interaction's texture coordinates."""

        def __init__(self, texture: Texture, scale: float) -> None:
            mi.Texture.__init__(self, mi.Properties())
            texels = texture.texels(scale)
            self.m_width, self.m_height = texture.width, texture.height
            self.m_wrap = tuple(filtering.WRAP_CODES[w] for w in texture.wrap)
            self.m_nearest = texture.filter == "nearest"
            self.m_mean = float(texels.reshape(-1, 3).mean(dtype=np.float64))
            self.m_max = float(texels.max())
            self.m_name = f"{texture.file or 'image'} ({texture.width}x{texture.height}, {texture.filter}, " \
                          f"wrap {'/'.join(texture.wrap)}, x{scale:g})"
            self.m_ops = filtering.DrJitOps(mi) if jit else filtering.NumPyOps()
            self.m_table = self.m_ops.table(texels)

        def _lookup(self, u: Any, v: Any, active: Any) -> Any:
            return filtering.lookup(self.m_ops, self.m_table, u, v, width=self.m_width, height=self.m_height,
                                    wrap_u=self.m_wrap[0], wrap_v=self.m_wrap[1], nearest=self.m_nearest,
                                    active=active)

        def eval(self, si: Any, active: Any = True) -> Any:
            if jit:
                return self._lookup(si.uv.x, si.uv.y, active)
            rgb = self._lookup(np.array([si.uv.x], np.float32), np.array([si.uv.y], np.float32), bool(active))
            return mi.Color3f(float(rgb[0, 0]), float(rgb[1, 0]), float(rgb[2, 0]))

        def eval_3(self, si: Any, active: Any = True) -> Any:
            return self.eval(si, active)

        def eval_1(self, si: Any, active: Any = True) -> Any:
            c = self.eval(si, active)
            return (c[0] + c[1] + c[2]) * (1.0 / 3.0)

        def mean(self) -> float:
            return self.m_mean

        def max(self) -> float:
            return self.m_max

        def is_spatially_varying(self) -> bool:
            return True

        def traverse(self, callback: Any) -> None:
            pass

        def to_string(self) -> str:
            return f"LightgapTexture[{self.m_name}]"

    return LightgapTexture
