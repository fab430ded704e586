"""A texel-exact lookup at pixel centres: a quad that fills the image with one pixel per texel.

The camera at distance 2 with tan(fov/2) = ½ sees exactly the rectangle [-1, 1]²; with one sample per pixel (at
its centre) pixel (i, j) looks up texture coordinates ((i + ½)/W, (j + ½)/H), the centre of texel (j, i). The
nearest texel is then the texel itself, bit for bit (the coordinates' rounding, a few ε, is far from a texel
edge); bilinear filtering gives the texel plus at most W·δuv of its neighbours' difference.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from compare.local import LocalRenderer
from compare.scene import scene_from_dict

from .helpers import EPS, checker, write_png


def _scene(folder, filt, n):
    write_png(folder, "t.png", checker(n))
    return scene_from_dict({
        "name": "texel-exact",
        "camera": {"origin": [0.0, 0.0, 2.0], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0],
                   "fov": math.degrees(2 * math.atan(0.5)), "resolution": [n, n]},
        "materials": {"m": {"color_diffuse": {"texture": "t.png", "filter": filt}}},
        "objects": [{"name": "quad", "shape": "rectangle", "material": "m"}],
        "lights": [{"type": "ambient", "radiance": 1.0}],
        "render": {"local_spp": 1},
    }, source=folder / "s.toml")


@pytest.mark.parametrize("filt", ["nearest", "bilinear"])
def test_each_pixel_centre_looks_up_its_own_texel(mi, tmp_path, filt):
    n = 8
    scene = _scene(tmp_path, filt, n)
    texels = scene.materials["m"].diffuse_texture.texels(1.0)
    image = LocalRenderer(scene, mi=mi).render()
    rho = image.rho_a  # ρ_a = ρ_d(uv) (no specular term): the texture's value at each pixel's sample
    if filt == "nearest":
        assert np.array_equal(rho, texels)
    else:
        step = np.abs(np.diff(texels, axis=0)).max()
        assert np.abs(rho - texels).max() <= n * 16 * EPS * step
    # and the ambient term is that reflectance times the sky's radiance 1
    assert np.allclose(image.ambient, rho, rtol=4 * EPS, atol=0)
