"""The ladder's rungs (compare/rungs.py, docs/design.md §6): what the pipeline does with them.

With the fake renderers: a rung that applies is rendered after the reference and the local frames,
with both in hand; its layers reach the result, its metadata the scene's, its time the timings; a
rung that does not apply is not rendered; a failing rung fails the point with its name; the
decomposition refuses an image no rung declares.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fake_backend import FakeBackend  # noqa: E402

from compare.errors import PipelineError  # noqa: E402
from compare.metrics import decompose  # noqa: E402
from compare.pipeline import render_scene  # noqa: E402
from compare.rungs import RungRender, register_rung, render_rungs, unregister_rung  # noqa: E402
from compare.scene import scene_from_dict  # noqa: E402
from tests.scene.helpers import base_scene  # noqa: E402


class RungBackend(FakeBackend):
    """The fake renderers, with the rungs of :mod:`compare.rungs`."""

    def render_rungs(self, scene, reference, local):
        return render_rungs(scene, reference, local)


class HalfLocal:
    """A rung whose layer is half the shadowed local frame (it checks that it was handed the frames)."""

    name = "test_half"

    def __init__(self, applies: bool = True, fail: bool = False):
        self.calls = 0
        self._applies, self._fail = applies, fail

    def applies(self, scene):
        return self._applies

    def render(self, scene, reference, local):
        self.calls += 1
        if self._fail:
            raise ValueError("no convergence")
        assert reference.global_passes.shape[1:3] == (scene.camera.height, scene.camera.width)
        return RungRender(layers={"test_half": 0.5 * local["local_shadowed"].total},
                          metadata={"iterations": 3})


@pytest.fixture
def rung(request):
    r = register_rung(HalfLocal(**getattr(request, "param", {})))
    yield r
    unregister_rung(r.name)


def _scene():
    s = base_scene()
    s["camera"]["resolution"] = [24, 16]
    return scene_from_dict(s)


def test_a_rung_that_applies_is_rendered_with_the_frames_and_its_layer_kept(rung):
    result = render_scene(_scene(), backend=RungBackend())
    assert rung.calls == 1
    np.testing.assert_array_equal(result.layers["test_half"], 0.5 * result.layers["local_shadowed"])
    assert result.metadata["rungs"]["test_half"] == {"iterations": 3}  # beside the built-in rungs' own
    assert "rung.test_half" in result.metadata["timings"]


@pytest.mark.parametrize("rung", [{"applies": False}], indirect=True)
def test_a_rung_that_does_not_apply_is_not_rendered(rung):
    result = render_scene(_scene(), backend=RungBackend())
    assert rung.calls == 0 and "test_half" not in result.layers and "test_half" not in result.metadata["rungs"]


@pytest.mark.parametrize("rung", [{"fail": True}], indirect=True)
def test_a_failing_rung_fails_the_point_naming_the_rung(rung):
    with pytest.raises(PipelineError, match=r"test_half renderer failed: ValueError: no convergence"):
        render_scene(_scene(), backend=RungBackend())


def test_a_backend_without_rungs_renders_none(rung):
    result = render_scene(_scene(), backend=FakeBackend())
    assert rung.calls == 0 and result.metadata["rungs"] == {}


def test_a_rung_name_is_registered_once(rung):
    with pytest.raises(ValueError, match="already registered"):
        register_rung(HalfLocal())


def test_the_decomposition_refuses_an_image_no_rung_declares():
    g = np.ones((3, 2, 2, 3))
    with pytest.raises(ValueError, match=r"rungs: unknown image 'nope'"):
        decompose(local=g[0], local_shadowed=g[0], direct_passes=g, global_passes=g, rungs={"nope": g[0]})
