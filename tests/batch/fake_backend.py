"""A fast, deterministic stand-in for the renderers, for tests of the batch machinery and the report.

Selected with ``--backend fake_backend:FakeBackend`` (this folder on ``PYTHONPATH``).
The images depend only on the scene's content (its digest), so a changed scene
gives changed images and an unchanged one bit-identical images.

Environment
-----------
LIGHTGAP_FAKE_DELAY : seconds to sleep in each reference render (to interrupt a batch mid-render)
LIGHTGAP_FAKE_FAIL : a scene name whose reference render raises RuntimeError
LIGHTGAP_FAKE_LOG : a file that gets one line per render (an independent render counter)
"""

from __future__ import annotations

import os
import time

import numpy as np

from compare.backends import LocalRender, ReferenceRender


def _seed(scene) -> int:
    return int(scene.digest[:12], 16)


class FakeBackend:
    name = "fake"

    def activate(self, variant: str) -> dict[str, str]:
        from compare import __version__

        return {"lightgap": __version__, "variant": "fake", "numpy": np.__version__}

    def _base(self, scene):
        h, w = scene.camera.height, scene.camera.width
        rng = np.random.default_rng(_seed(scene))
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
        u, v = (xx + 0.5) / w, (yy + 0.5) / h
        ids = np.zeros((h, w), np.int64)
        n = len(scene.objects)
        disk = (u - 0.5) ** 2 + (v - 0.45) ** 2 < 0.08
        if n >= 2:
            ids[v > 0.7] = 2
        ids[disk] = 1
        albedo = rng.uniform(0.2, 0.9, size=(n + 1, 3))
        albedo[0] = 0.0
        shade = (0.4 + 0.6 * u)[..., None] * albedo[ids]
        scale = 1.0 + (_seed(scene) % 97) / 97.0
        return ids, (shade * scale).astype(np.float64), albedo

    def render_local(self, scene, modes, *, reference=None, paired=()):
        _log(scene, "local")
        ids, L, albedo = self._base(scene)
        h, w = ids.shape
        shadow = np.ones((h, w, 1))
        shadow[(ids == 2) & (np.arange(w)[None, :] < w // 2)] = 0.55
        out = {}
        for name, (shading, shadows) in modes.items():
            img = L * {"phong": 1.0, "gouraud": 0.97, "flat": 0.93}[shading]
            if shadows:
                img = img * shadow
            depth = np.where(ids > 0, 2.0 + ids, 0.0)
            normal = np.zeros((h, w, 3))
            normal[..., 2] = (ids > 0)
            out[name] = LocalRender(total=img.astype(np.float32), object_id=ids, depth=depth.astype(np.float32),
                                    normal=normal.astype(np.float32),
                                    ambient_reflectance=albedo[ids].astype(np.float32), seconds=0.001)
        return out

    def render_reference(self, scene, *, target_error=None):
        _log(scene, "reference")
        if os.environ.get("LIGHTGAP_FAKE_FAIL") == scene.name:
            raise RuntimeError(f"fake renderer failure for {scene.name}")
        delay = float(os.environ.get("LIGHTGAP_FAKE_DELAY", "0") or 0)
        if delay:
            time.sleep(delay)
        ids, L, _ = self._base(scene)
        h, w = ids.shape
        shadow = np.ones((h, w, 1))
        shadow[(ids == 2) & (np.arange(w)[None, :] < w // 2)] = 0.55
        direct = L * shadow * 0.98
        glob = direct + 0.25 * L + 0.02
        r = scene.render
        p, k = r.passes, r.bounces
        rng = np.random.default_rng(_seed(scene) + 1)
        noise = rng.normal(0.0, 0.01, size=(p, h, w, 3))
        gp = np.maximum(glob[None] + noise, 0.0)
        cumulative = np.stack([np.maximum(direct + (glob - direct) * (1 - 0.5 ** j) + noise, 0.0) for j in range(k)])
        return ReferenceRender(global_passes=gp.astype(np.float32), direct_passes=cumulative[0].astype(np.float32),
                               bounce_passes=cumulative.astype(np.float32), seeds=list(range(p)), spp=r.spp,
                               variant="fake", timings={"render": delay})


def _log(scene, what: str) -> None:
    path = os.environ.get("LIGHTGAP_FAKE_LOG")
    if path:
        with open(path, "a", encoding="utf-8") as f:
            f.write(f"{os.getpid()} {scene.name} {what}\n")
