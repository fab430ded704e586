"""What one comparison gives: a scene point's layers, metrics, per-object table and metadata."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..jsonable import plain


@dataclass
class SceneResult:
    """Everything rendered and measured for one scene (one sweep point).

    Attributes
    ----------
    scene : str
        Scene name.
    label : str
        Sweep label (``""`` without a sweep).
    layers : dict of str to ndarray
        float32 images (see the module notes), ``stderr_*`` included; AOVs
        ``object_id`` as uint32, ``depth`` (H, W), ``normal`` (H, W, 3).
    metrics : dict
        JSON-ready: ``gap.*`` and ``ambient_fit`` as ``{"value", "ci_low",
        "ci_high", ...}``, every image metric as ``{"value", ..., "parameters"}``.
    objects : list of dict
        Per object: ``id``, ``name``, ``material``, ``pixels`` and its gap values.
    convergence : list of dict
        The reference's convergence history: ``{"spp", "seconds", "rel_stderr"}``.
    metadata : dict
        Settings, variant, versions, seeds, spp, timings, digest, sweep point.
    """

    scene: str
    label: str
    layers: dict[str, np.ndarray]
    metrics: dict[str, Any] = field(default_factory=dict)
    objects: list[dict] = field(default_factory=list)
    convergence: list[dict] = field(default_factory=list)
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def render_seconds(self) -> float:
        """Seconds spent rendering and measuring (``metadata["timings"]["total"]``)."""
        return float(self.metadata.get("timings", {}).get("total", 0.0))

    def exr_attributes(self) -> dict[str, str]:
        """EXR header attributes: every metadata entry as an exact string (JSON for structures)."""
        attrs = {}
        for key, value in self.metadata.items():
            text = value if isinstance(value, str) else json.dumps(plain(value, finite=True), sort_keys=True)
            attrs[f"lightgap.{key}"] = text
        attrs["lightgap.scene"] = self.scene
        attrs["lightgap.label"] = self.label
        return attrs

    def summary(self) -> dict:
        """The JSON document of this result without the images (what ``SCENE.json`` holds)."""
        return plain({"scene": self.scene, "label": self.label, "metrics": self.metrics,
                        "objects": self.objects, "convergence": self.convergence, "metadata": self.metadata,
                      "layers": {n: list(np.shape(a)) for n, a in self.layers.items()}}, finite=True)

    @classmethod
    def from_files(cls, layers: dict[str, np.ndarray], summary: Mapping[str, Any]) -> SceneResult:
        """Rebuild a result from its EXR layers and its JSON summary."""
        return cls(scene=summary["scene"], label=summary.get("label", ""), layers=dict(layers),
                   metrics=dict(summary.get("metrics", {})), objects=list(summary.get("objects", [])),
                   convergence=list(summary.get("convergence", [])), metadata=dict(summary.get("metadata", {})))
