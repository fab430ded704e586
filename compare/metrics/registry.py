"""One table of image metrics and one dispatcher, after colour-science's ``delta_E``.

:data:`METRICS` maps each name to a :class:`MetricSpec` (the function, whether
it works on linear or display values, whether it has a per-pixel map, whether
lower is better).  :func:`compute` validates the method name (naming the valid
ones when it is unknown) and its options; :func:`compute_all` computes many
metrics on one pair, sharing the difference image and the colour conversions.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from types import MappingProxyType
from typing import Callable, Iterable, Mapping

from . import _parallel
from . import images as _images
from .results import MetricResult


@dataclass(frozen=True)
class MetricSpec:
    """Metadata of one metric.

    Parameters
    ----------
    name : str
        Registry name.
    function : callable
        Public function ``f(reference, test, **options) -> MetricResult``.
    kernel : callable
        ``k(pair, **options)`` on a checked :class:`~compare.metrics.images.Pair`.
    domain : {"linear", "display"}
        Linear HDR values, or display values under a DisplayModel.
    has_map : bool
        Whether the result carries a per-pixel map.
    lower_is_better : bool
        Direction of improvement.
    identical_value : float
        Value for two identical images (0 for errors, 1 for SSIM and the energy
        ratio, inf for PSNR).
    unit : str
        Unit of the value.
    description : str
        One line for reports.
    """

    name: str
    function: Callable[..., MetricResult]
    kernel: Callable[..., MetricResult]
    domain: str
    has_map: bool
    lower_is_better: bool
    identical_value: float
    unit: str
    description: str

    @property
    def options(self) -> tuple[str, ...]:
        """Names of the keyword options the metric accepts."""
        params = inspect.signature(self.kernel).parameters
        return tuple(n for n, p in params.items() if p.kind is inspect.Parameter.KEYWORD_ONLY)

    @property
    def required_options(self) -> tuple[str, ...]:
        """Options without a default (``peak`` of PSNR)."""
        params = inspect.signature(self.kernel).parameters
        return tuple(n for n, p in params.items()
                     if p.kind is inspect.Parameter.KEYWORD_ONLY and p.default is inspect.Parameter.empty)


def _spec(name, function, kernel, domain, has_map, lower, identical, unit, description) -> tuple[str, MetricSpec]:
    return name, MetricSpec(name, function, kernel, domain, has_map, lower, identical, unit, description)


#: Every image metric, by name, in report order.  Read-only.
METRICS: Mapping[str, MetricSpec] = MappingProxyType(dict([
    _spec("mse", _images.mse, _images._mse, "linear", True, True, 0.0, "radiance²",
          "mean squared error"),
    _spec("rmse", _images.rmse, _images._rmse, "linear", True, True, 0.0, "radiance",
          "root mean squared error"),
    _spec("mae", _images.mae, _images._mae, "linear", True, True, 0.0, "radiance",
          "mean absolute error"),
    _spec("relmse", _images.relmse, _images._relmse, "linear", True, True, 0.0, "1",
          "relative MSE, (x−r)²/(r²+ε)"),
    _spec("mrse", _images.mrse, _images._mrse, "linear", True, True, 0.0, "1",
          "pbrt-v4 MRSE, (x−r)²/(r+ε)²"),
    _spec("smape", _images.smape, _images._smape, "linear", True, True, 0.0, "1",
          "symmetric mean absolute percentage error"),
    _spec("psnr", _images.psnr, _images._psnr, "linear", False, False, float("inf"), "dB",
          "peak signal-to-noise ratio (explicit peak)"),
    _spec("energy_ratio", _images.energy_ratio, _images._energy_ratio, "linear", False, False, 1.0, "1",
          "Σ luminance(test) / Σ luminance(reference)"),
    _spec("ssim", _images.ssim, _images._ssim, "display", True, False, 1.0, "1",
          "structural similarity of the encoded display images"),
    _spec("flip_hdr", _images.flip_hdr, _images._flip_hdr, "display", True, True, 0.0, "1",
          "HDR-FLIP"),
    _spec("flip_ldr", _images.flip_ldr, _images._flip_ldr, "display", True, True, 0.0, "1",
          "LDR-FLIP of the encoded display images"),
    _spec("delta_e_2000", _images.delta_e_2000, _images._delta_e_2000, "display", True, True, 0.0, "ΔE00",
          "CIEDE2000 colour difference"),
    _spec("delta_e_itp", _images.delta_e_itp, _images._delta_e_itp, "display", True, True, 0.0, "ΔE ITP",
          "ITU-R BT.2124 colour difference"),
]))


def metric_spec(name: str) -> MetricSpec:
    """The :class:`MetricSpec` of ``name`` (case-insensitive, as colour-science's methods are).

    Raises
    ------
    ValueError
        Unknown name; the message lists the valid ones.
    """
    spec = METRICS.get(name.lower()) if isinstance(name, str) else None
    if spec is None:
        raise ValueError(f"unknown metric {name!r}; valid: {', '.join(METRICS)}")
    return spec


def _check_options(spec: MetricSpec, options: Mapping) -> None:
    accepted = spec.options
    unknown = [k for k in options if k not in accepted]
    if unknown:
        raise TypeError(f"metric {spec.name!r} takes no option {unknown[0]!r}; valid options: "
                        + (", ".join(accepted) if accepted else "none"))
    missing = [k for k in spec.required_options if k not in options]
    if missing:
        raise TypeError(f"metric {spec.name!r} needs option {missing[0]!r}")


def compute(name: str, reference, test, **options) -> MetricResult:
    """Compute the metric ``name`` on a reference/test pair.

    Parameters
    ----------
    name : str
        One of :data:`METRICS` (``"mse"``, ``"relmse"``, ``"flip_hdr"``, …).
    reference, test : array_like, shape (..., 3)
        Linear radiance, non-negative, finite.
    **options
        The metric's keyword options (``epsilon``, ``peak``, ``display``, …).

    Returns
    -------
    MetricResult

    Raises
    ------
    ValueError
        Unknown metric name (the message lists the valid ones) or bad input.
    TypeError
        An option the metric does not take, or a missing required one.
    """
    spec = metric_spec(name)
    _check_options(spec, options)
    return spec.kernel(_images.Pair(reference, test), **options)


def compute_all(reference, test, *, names: Iterable[str] | None = None, **options) -> dict[str, MetricResult]:
    """Compute many metrics on one pair, sharing the checks, differences and colour conversions.

    Parameters
    ----------
    reference, test : array_like, shape (..., 3)
        Linear radiance, non-negative, finite.  SSIM and FLIP need
        ``(..., H, W, 3)``.
    names : iterable of str, optional
        Metrics to compute.  Default: every metric of :data:`METRICS` whose
        required options are given (PSNR only when ``peak`` is given).
    **options
        Options, each passed to every selected metric that takes it (e.g.
        ``display=DisplayModel(...)`` for all display metrics, ``epsilon`` for
        relMSE, MRSE and SMAPE).  An option that no selected metric takes is an
        error.

    Returns
    -------
    dict of str to MetricResult
        In registry order.
    """
    if names is None:
        specs = [s for s in METRICS.values() if all(k in options for k in s.required_options)]
    else:
        specs = [metric_spec(n) for n in names]
    accepted = {k for s in specs for k in s.options}
    unknown = [k for k in options if k not in accepted]
    if unknown:
        raise TypeError(f"no selected metric takes option {unknown[0]!r}; options of the selected "
                        f"metrics: {', '.join(sorted(accepted)) or 'none'}")
    return compute_on_pair(_images.Pair(reference, test), specs, options)


def compute_on_pair(pair: _images.Pair, specs: Iterable[MetricSpec], options: Mapping) -> dict[str, MetricResult]:
    """:func:`compute_all` on a checked :class:`~compare.metrics.images.Pair` (options already validated)."""
    specs = list(specs)
    own = {}
    for spec in specs:
        own[spec.name] = {k: v for k, v in options.items() if k in spec.options}
        _check_options(spec, own[spec.name])
    model = options.get("display", _images.DisplayModel())
    if any(_images.DISPLAY_LAYERS.get(s.name) for s in specs):
        pair.display(model, ["display_linear"])  # the tone-mapped images, shared by every display layer
    # FLIP runs alone, on its own OpenMP threads; the others run side by side on the metric
    # threads, each task converting its display layers (nested work shared with idle workers):
    # the linear metrics as one task (they share one sweep of the pair), SSIM, ΔE 2000, ΔE ITP.
    flips = [s for s in specs if s.name.startswith("flip_")]
    linear = [s for s in specs if s.domain == "linear"]
    others = [s for s in specs if s not in flips and s not in linear]

    def run_linear() -> dict:
        # every term the selected metrics read, from one sweep of the pair
        pair.terms(tuple(t for s in linear for t in _images.LINEAR_TERMS[s.name]),
                   options.get("epsilon", _images.DEFAULT_EPSILON))
        return {s.name: s.kernel(pair, **own[s.name]) for s in linear}

    def run_display(spec: MetricSpec) -> dict:
        pair.display(model, _images.DISPLAY_LAYERS[spec.name])
        return {spec.name: spec.kernel(pair, **own[spec.name])}

    tasks = ([run_linear] if linear else []) + [(lambda s=s: run_display(s)) for s in others]
    done: dict[str, MetricResult] = {}
    for part in _parallel.run(tasks):
        done.update(part)
    for spec in flips:
        pair.display(model, _images.DISPLAY_LAYERS[spec.name])
        done[spec.name] = spec.kernel(pair, **own[spec.name])
    return {spec.name: done[spec.name] for spec in specs}
