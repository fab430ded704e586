"""Radiosity against Mitsuba on the Cornell box (diffuse only): per-object mean radiance, and its fall with patch size.

The radiosity rung renders the gathered image R at the reference passes' own
samples, so pass p of R and of G share their film samples and every object's
pixels; the per-object error mean(R − G)/mean(G) then has a standard error
from the paired passes' spread (both renderers' noise in it). At the finest
patch size each object's error must be within 1 % beyond 4 of those standard
errors; the RMS error over the objects must fall as the patches shrink.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from compare.backends import MitsubaBackend
from compare.radiosity.rung import RUNG
from compare.scene import load_scene, with_value

SCENES = Path(__file__).resolve().parents[2] / "scenes"
K_SIGMA = 4.0
#: Patch sizes of the sweep [m], coarse to fine (the box is 2 m wide).
SIZES = (0.5, 0.25, 0.1)


def cornell(resolution: int, spp: int, passes: int):
    scene = load_scene(SCENES / "cornell.toml")
    for key, value in (("camera.resolution", [resolution, resolution]), ("render.spp", spp),
                       ("render.passes", passes), ("render.bounces", 1)):
        scene = with_value(scene, key, value)
    return scene


@pytest.mark.slow
def test_radiosity_matches_mitsuba_per_object_within_one_percent_and_converges_with_patch_size(mi):
    scene = cornell(48, 256, 4)
    assert not any(scene.material_of(o).has_specular for o in scene.objects)  # diffuse only
    backend = MitsubaBackend()
    backend.activate("auto")
    ref = backend.render_reference(scene, target_error=None)
    local = backend.render_local(scene, {"local_shadowed": ("phong", True)}, reference=ref)
    object_id = np.asarray(local["local_shadowed"].object_id)
    g = np.asarray(ref.global_passes, dtype=np.float64)
    lamp = scene.object_index("light")
    objects = [k for k in range(len(scene.objects)) if k != lamp and (object_id == k + 1).any()]
    assert len(objects) == 7
    rms = []
    for size in SIZES:
        out = RUNG.render(with_value(scene, "render.patch_size", size), ref, local)
        assert out.metadata["converged"] and out.metadata["patch_size"] == size
        r = np.asarray(out.images["radiosity"], dtype=np.float64)
        errors = []
        for k in objects:
            mask = object_id == k + 1
            gk, rk = g[:, mask].mean(axis=(1, 2)), r[:, mask].mean(axis=(1, 2))  # per pass, over pixels and RGB
            d = rk - gk
            rel = d.mean() / gk.mean()
            se = d.std(ddof=1) / math.sqrt(len(d)) / gk.mean()
            errors.append((scene.objects[k].name, rel, se))
        if size == SIZES[-1]:
            for name, rel, se in errors:
                assert abs(rel) <= 0.01 + K_SIGMA * se, f"{name}: R − G = {rel:+.2%} of G (σ {se:.2%}) at {size} m"
        rms.append(math.sqrt(np.mean([rel**2 for _, rel, _ in errors])))
    assert all(a > b for a, b in zip(rms, rms[1:], strict=False)), dict(zip(SIZES, rms, strict=True))
    # the discretisation error of the coarsest patches is well above the noise: the fall is not noise
    assert rms[0] > K_SIGMA * max(se for _, _, se in errors)
