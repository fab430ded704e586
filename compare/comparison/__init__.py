"""One comparison of a scene point: its layers (:mod:`.layers`), measuring them (:mod:`.measure`), the result.

==============  ==============================================================
module          job
==============  ==============================================================
``layers``      the layer catalogue: every image's kind, group, title, help
``measure``     local frames and reference passes in, layers and metrics out
``result``      :class:`SceneResult`: what one scene point gives, as stored
==============  ==============================================================
"""

from .layers import LAYERS, LOCAL_MODES, LayerSpec, layer_group, layer_kind, layer_order, layer_spec, stderr_layer_of
from .measure import (
                     NO_REFERENCE_ENERGY,
                     PAIRED_MODES,
                     SIGNIFICANCE_ALPHA,
                     assemble_layers,
                     convergence_from_passes,
                     gap_layers,
                     measure,
                     significance_layers,
)
from .result import SceneResult

__all__ = [
    "LAYERS", "LOCAL_MODES", "LayerSpec", "NO_REFERENCE_ENERGY", "PAIRED_MODES", "SIGNIFICANCE_ALPHA", "SceneResult",
    "assemble_layers", "convergence_from_passes", "gap_layers", "layer_group", "layer_kind", "layer_order",
    "layer_spec", "measure", "significance_layers", "stderr_layer_of",
]
