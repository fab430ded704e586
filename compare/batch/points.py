"""One way to render a scene point: its scene, the pipeline, and the cache key of what was rendered.

Every worker of a batch renders through :class:`PointRenderer` — a process of
the supervised pool (:mod:`compare.batch.workers`, which then writes the point
with :func:`compare.batch.store.write_result`) and a Dask worker
(:mod:`compare.batch.remote`, which writes it the same way into a staging
folder and hands the files to the client). The key is recomputed from the
scene that was rendered and the variant this process renders with, so a scene
file changed since planning, or a cluster worker on another variant, never
files its result under the planned key.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

from ..backends import load_backend
from ..comparison import SceneResult
from ..errors import PipelineError, SceneError
from ..pipeline import render_scene
from ..presets import RenderOptions
from ..rows import Status
from ..scene import Scene
from .planning import Entry, cache_key, load_base, point_scene

log = logging.getLogger("compare.batch")


@dataclass
class Rendered:
    """A point rendered (``result`` and the ``key`` it is filed under) or failed (``reason``)."""

    status: Status
    seconds: float = 0.0
    reason: str = ""
    key: str = ""
    result: SceneResult | None = None


def entry_scene(entry: Entry) -> Scene:
    """The scene of ``entry``, read from its file (a glTF file with ``entry.gltf``; its sweep point applied).

    Raises SceneError.
    """
    if entry.assignments:
        return point_scene(entry.source, entry.assignments, entry.label, gltf=entry.gltf)
    return load_base(entry.source, entry.gltf)


class PointRenderer:
    """Renders entries in this process: one backend, activated once (its variant and versions)."""

    def __init__(self, backend_spec: str | None, options: RenderOptions) -> None:
        self.backend = load_backend(backend_spec)
        self.options = options
        self.versions: dict[str, str] | None = None

    def activate(self, variant: str | None = None) -> dict[str, str]:
        """The backend's versions (``variant`` among them), activating it on the first call."""
        if self.versions is None:
            self.versions = self.backend.activate(self.options.variant if variant is None else variant)
        return self.versions

    @property
    def variant(self) -> str:
        return self.activate().get("variant", self.options.variant)

    def render(self, entry: Entry, scene: Scene | None = None) -> Rendered:
        """Render and measure ``entry`` (its ``scene`` when given, else read from its file); nothing is written."""
        versions = self.activate()
        try:
            if scene is None:
                scene = entry_scene(entry)
            result = render_scene(scene, self.options, backend=self.backend, label=entry.label,
                                  sweep=entry.sweep, versions=versions,
                                  fixed_keys=tuple(k for k, _ in entry.assignments))
        except SceneError as e:
            return Rendered(Status.FAILED, reason=str(e))
        except PipelineError as e:
            log.debug("%s failed", entry.id, exc_info=True)
            return Rendered(Status.FAILED, reason=str(e))
        except (KeyboardInterrupt, SystemExit):
            raise
        except Exception as e:  # one failing scene must not stop the others
            log.debug("%s failed", entry.id, exc_info=True)
            return Rendered(Status.FAILED, reason=f"{type(e).__name__}: {e}")
        # the key of what was rendered: the scene as rendered, the variant of this process
        key = cache_key(scene, self.options, entry.label, self.variant, self.backend.name)
        return Rendered(Status.RENDERED, result.render_seconds, key=key, result=result)
