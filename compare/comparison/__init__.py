"""One comparison of a scene point: its layers (:mod:`.layers`), measuring them (:mod:`.measure`), the result.

==============  ==============================================================
module          job
==============  ==============================================================
``layers``      the layer catalogue: every image's kind, group, title, help
``measure``     local frames and reference passes in, layers and metrics out
``result``      :class:`SceneResult`: what one scene point gives, as stored
==============  ==============================================================
"""

from .layers import (LAYERS, LOCAL_MODES, LayerSpec, layer_group, layer_kind, layer_order, layer_spec,
                     stderr_layer_of)
from .measure import (DISPLAY_METRICS, GAP_COMPONENTS, GAP_NAMES, KEY_METRICS, LINEAR_METRICS, METRIC_MAP_RANGES,
                      NO_REFERENCE_ENERGY, SIGNIFICANCE_ALPHA, assemble_layers, convergence_from_passes, measure)
from .result import SceneResult, to_json

__all__ = [
    "DISPLAY_METRICS", "GAP_COMPONENTS", "GAP_NAMES", "KEY_METRICS", "LAYERS", "LINEAR_METRICS", "LOCAL_MODES",
    "LayerSpec", "METRIC_MAP_RANGES", "NO_REFERENCE_ENERGY", "SIGNIFICANCE_ALPHA", "SceneResult",
    "assemble_layers", "convergence_from_passes", "layer_group", "layer_kind", "layer_order", "layer_spec",
    "measure", "stderr_layer_of", "to_json",
]
