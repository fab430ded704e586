"""The fake renderers, plus a metric and a gap component registered by this module alone: that is all it takes.

The batch's parent and each of its worker processes make the backend through
``--backend extra_metric_backend:ExtraMetricBackend``, and making it registers
the two entries there (importing this module registers nothing: a test reads
its names without changing the registries of its own process).
"""

from __future__ import annotations

import numpy as np
from fake_backend import FakeBackend

from compare.metrics import COMPONENTS, METRICS, ComponentSpec, MetricResult, MetricSpec, register_component, register_metric
from compare.metrics.pair import Pair

NAME = "log_rmse"
TITLE = "log RMSE"
HELP = "RMS difference of log(1 + radiance), mean over pixels and channels [1]; lower is better, 0 if identical"


def _log_rmse(pair: Pair) -> MetricResult:
    d = np.log1p(np.asarray(pair.test, dtype=np.float64)) - np.log1p(np.asarray(pair.reference, dtype=np.float64))
    per_pixel = (d * d).mean(axis=-1)
    return MetricResult(NAME, float(np.sqrt(per_pixel.mean())), per_pixel, {"domain": "linear",
                                                                        "definition": "sqrt(mean((log1p x - log1p r)^2))"})


def log_rmse(reference, test) -> MetricResult:
    """The metric as a function of two images (the registry's public form)."""
    return _log_rmse(Pair(reference, test))




COMPONENT, LAYER = "gap.direct_light", "gap_direct_light"
COMPONENT_HELP = "Σ Y(D − L) / Σ Y(G): what the local model misses of the direct light alone (shadows and light shape)"
def register() -> None:
    """Add the metric and the component to the registries of this process (once)."""
    if NAME not in METRICS:
        register_metric(MetricSpec(NAME, log_rmse, _log_rmse, "linear", True, True, 0.0, "1", "log-radiance RMSE",
                                   title=TITLE, help=HELP, key_rank=95, in_pipeline=True))
    if COMPONENT not in COMPONENTS:
        register_component(ComponentSpec(COMPONENT, {"direct": 1.0, "local": -1.0}, "direct-light gap", "D − L",
                                         COMPONENT_HELP, "#994455", layer=LAYER))


class ExtraMetricBackend(FakeBackend):
    name = "fake"

    def __init__(self) -> None:
        register()
