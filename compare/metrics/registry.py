"""One table of image metrics and one dispatcher, after colour-science's ``delta_E``.

:data:`METRICS` maps each name to a :class:`MetricSpec`: the function, its
domain (linear or display values), whether it has a per-pixel map, its
direction, and what the pipeline and the report need (title, help text,
shown range of its map, whether it is a key metric of the index, whether the
pipeline computes it).  :func:`register_metric` adds one.  :func:`compute`
validates the method name (naming the valid ones when it is unknown) and its
options; :func:`compute_all` computes many metrics on one pair, sharing the
difference image and the colour conversions.
"""

from __future__ import annotations

import inspect
import math
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from numpy.typing import ArrayLike

from . import _parallel
from . import display_metrics as _display_metrics
from . import linear as _linear
from .display import DisplayImage, DisplayModel
from .pair import DEFAULT_EPSILON, Pair
from .results import MetricResult

__all__ = ["DOMAINS", "METRICS", "MetricSpec", "check_options", "compute", "compute_all", "compute_on_pair",
           "map_ranges", "metric_spec", "pipeline_metrics", "register_metric", "unregister_metric"]

#: The values a metric works on: linear HDR radiance, or display values under a DisplayModel.
DOMAINS = ("linear", "display")

#: A metric's registry name: lower case, a letter first, then letters, digits and underscores.
_NAME = re.compile(r"[a-z][a-z0-9_]*")


@dataclass(frozen=True)
class MetricSpec:
    """Metadata of one metric.

    Parameters
    ----------
    name : str
        Registry name (lower case: ``[a-z][a-z0-9_]*``).
    function : callable
        Public function ``f(reference, test, **options) -> MetricResult``.
    kernel : callable
        ``k(pair, **options)`` on a checked :class:`~compare.metrics.pair.Pair`;
        its keyword-only parameters are the metric's options.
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
        Short definition, for reports (``"relative MSE, (x−r)²/(r²+ε)"``).
    title : str
        Short name for tables and plot titles (``"relMSE"``); default ``name``.
    help : str
        One line for tooltips: what it measures, its unit, which direction is
        better.
    map_range : (float, float) or None
        Shown range of its per-pixel map (value at the dark end, value at the
        bright end of the colour map), for a metric whose map the pipeline
        stores as a ``map_<name>`` layer; None: its map is not shown.
    key_rank : int or None
        Position among the key metrics of the index table (one order across
        the metrics, :data:`~compare.metrics.components.COMPONENTS` and
        :data:`~compare.metrics.components.SUMMARIES`); None: not a key metric.
    in_pipeline : bool
        Whether the pipeline computes it for the local images against the
        reference (the linear metrics for every local image, with noise-aware
        intervals; the display metrics for the Phong image).
    terms : tuple of str
        The :meth:`Pair.terms <compare.metrics.pair.Pair.terms>` the kernel
        reads (linear metrics; computed for all of them in one sweep).
    layers : tuple of str
        The :class:`~compare.metrics.display.DisplayImage` layers the kernel
        reads (display metrics; converted once per pair).
    own_threads : bool
        The kernel runs on threads of its own (FLIP's OpenMP): it is computed
        alone, after the others.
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
    title: str = ""
    help: str = ""
    map_range: tuple[float, float] | None = None
    key_rank: int | None = None
    in_pipeline: bool = False
    terms: tuple[str, ...] = ()
    layers: tuple[str, ...] = ()
    own_threads: bool = False

    def __post_init__(self) -> None:
        if not self.title:
            object.__setattr__(self, "title", self.name)
        for key in ("terms", "layers"):
            object.__setattr__(self, key, tuple(getattr(self, key)))
        if self.map_range is not None:
            object.__setattr__(self, "map_range", tuple(float(v) for v in self.map_range))

    @property
    def key(self) -> bool:
        """Whether it is a key metric of the index table."""
        return self.key_rank is not None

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


def _builtin() -> list[MetricSpec]:
    lin, dis = _linear, _display_metrics
    better_lower = "lower is better, 0 for identical images"

    def linear(name, unit, description, title, help, *, lower=True, identical=0.0, has_map=True, **more):
        return MetricSpec(name, getattr(lin, name), lin.KERNELS[name], "linear", has_map, lower, identical, unit,
                          description, title, help, **more)

    def display(name, lower, identical, unit, description, title, help, map_range, layers, **more):
        return MetricSpec(name, getattr(dis, name), dis.KERNELS[name], "display", True, lower, identical, unit,
                          description, title, help, map_range=map_range, in_pipeline=True, layers=layers, **more)

    return [
        linear("mse", "radiance²", "mean squared error", "MSE",
               f"mean squared error, mean (x − r)² [radiance²]; {better_lower}", in_pipeline=True, terms=("sq",)),
        linear("rmse", "radiance", "root mean squared error", "RMSE",
               f"root mean squared error, √MSE [radiance]; {better_lower}", terms=("sq",)),
        linear("mae", "radiance", "mean absolute error", "MAE",
               f"mean absolute error, mean |x − r| [radiance]; {better_lower}", terms=("abs",)),
        linear("relmse", "1", "relative MSE, (x−r)²/(r²+ε)", "relMSE",
               "relative MSE of the test image x against the reference r, mean (x − r)²/(r² + ε), noise-corrected "
               f"against passes [1]; {better_lower}", key_rank=60, in_pipeline=True, terms=("rel",)),
        linear("mrse", "1", "pbrt-v4 MRSE, (x−r)²/(r+ε)²", "MRSE",
               f"pbrt-v4's mean relative squared error, mean (x − r)²/(r + ε)² [1]; {better_lower}",
               terms=("mrse",)),
        linear("smape", "1", "symmetric mean absolute percentage error", "SMAPE",
               f"symmetric mean absolute percentage error, mean |x − r|/(x + r + ε), in [0, 1) [1]; {better_lower}",
               in_pipeline=True, terms=("smape",)),
        linear("psnr", "dB", "peak signal-to-noise ratio (explicit peak)", "PSNR",
               "peak signal-to-noise ratio 10 log10(peak²/MSE), with an explicit peak [dB]; higher is better, "
               "inf for identical images", lower=False, identical=float("inf"), has_map=False, terms=("sq",)),
        linear("energy_ratio", "1", "Σ luminance(test) / Σ luminance(reference)", "energy ratio",
               "Σ Y(test) / Σ Y(reference), Rec. 709 luminance Y [1]; 1 is best, below 1 the test image is too "
               "dark, above 1 too bright", lower=False, identical=1.0, has_map=False, key_rank=80, in_pipeline=True,
               terms=("energy",)),
        display("ssim", False, 1.0, "1", "structural similarity of the encoded display images", "SSIM",
                "structural similarity of the encoded display images, in [−1, 1] [1]; higher is better, 1 for "
                "identical images", (1.0, 0.0), ("encoded",)),
        display("flip_hdr", True, 0.0, "1", "HDR-FLIP", "HDR-FLIP",
                f"HDR-FLIP perceptual error of the exposed linear images, in [0, 1] [1]; {better_lower}",
                (0.0, 1.0), (), key_rank=70, own_threads=True),
        display("flip_ldr", True, 0.0, "1", "LDR-FLIP of the encoded display images", "LDR-FLIP",
                f"LDR-FLIP perceptual error of the encoded display images, in [0, 1] [1]; {better_lower}",
                (0.0, 1.0), ("encoded",), own_threads=True),
        display("delta_e_2000", True, 0.0, "ΔE00", "CIEDE2000 colour difference", "ΔE 2000",
                "mean CIEDE2000 colour difference of the display images [ΔE00, about 1 is just noticeable]; "
                f"{better_lower}", (0.0, 10.0), ("lab",)),
        display("delta_e_itp", True, 0.0, "ΔE ITP", "ITU-R BT.2124 colour difference", "ΔE ITP",
                "mean ITU-R BT.2124 colour difference ΔE ITP of the display images [ΔE ITP, about 1 is just "
                f"noticeable]; {better_lower}", (0.0, 20.0), ("ictcp",)),
    ]


_METRICS: dict[str, MetricSpec] = {}
_BUILTIN: frozenset[str] = frozenset()

#: Every image metric, by name, in report order.  Read-only: add one with :func:`register_metric`.
METRICS: Mapping[str, MetricSpec] = MappingProxyType(_METRICS)


def _one_line(what: str, text: object, *, empty: bool = False) -> None:
    if not isinstance(text, str) or (not text.strip() and not empty) or "\n" in text or "\r" in text:
        raise ValueError(f"{what} must be one line of text, got {text!r}")


def _check_spec(spec: MetricSpec) -> None:
    """Refuse an entry the dispatcher, the pipeline or the report could not use, saying why."""
    if not isinstance(spec, MetricSpec):
        raise TypeError(f"register_metric needs a MetricSpec, got {type(spec).__name__}")
    if not isinstance(spec.name, str) or not _NAME.fullmatch(spec.name):
        raise ValueError(f"metric name must match [a-z][a-z0-9_]* (lower case: names are looked up "
                         f"case-insensitively), got {spec.name!r}")
    if spec.name in _METRICS:
        raise ValueError(f"metric {spec.name!r} is already registered")
    name = spec.name
    if not callable(spec.function) or not callable(spec.kernel):
        raise TypeError(f"metric {name!r}: function and kernel must be callable")
    if spec.domain not in DOMAINS:
        raise ValueError(f"metric {name!r}: unknown domain {spec.domain!r}; valid: {', '.join(DOMAINS)}")
    for key in ("has_map", "lower_is_better", "in_pipeline", "own_threads"):
        if not isinstance(getattr(spec, key), bool):
            raise TypeError(f"metric {name!r}: {key} must be a bool, got {getattr(spec, key)!r}")
    if not isinstance(spec.identical_value, (int, float)) or isinstance(spec.identical_value, bool):
        raise TypeError(f"metric {name!r}: identical_value must be a number, got {spec.identical_value!r}")
    _one_line(f"metric {name!r}: title", spec.title)
    _one_line(f"metric {name!r}: help", spec.help)
    _one_line(f"metric {name!r}: unit", spec.unit)
    _one_line(f"metric {name!r}: description", spec.description, empty=True)
    if spec.map_range is not None:
        if not spec.has_map:
            raise ValueError(f"metric {name!r}: a map_range needs a per-pixel map (has_map)")
        low, high = spec.map_range if len(spec.map_range) == 2 else (math.nan, math.nan)
        if not (math.isfinite(low) and math.isfinite(high) and low != high):
            raise ValueError(f"metric {name!r}: map_range must be two distinct finite values, got {spec.map_range}")
    if spec.key_rank is not None and (not isinstance(spec.key_rank, int) or isinstance(spec.key_rank, bool)):
        raise TypeError(f"metric {name!r}: key_rank must be an int or None, got {spec.key_rank!r}")
    unknown_terms = [t for t in spec.terms if t not in Pair.TERMS]
    if unknown_terms or (spec.terms and spec.domain != "linear"):
        raise ValueError(f"metric {name!r}: terms are the linear terms of Pair.terms ({', '.join(Pair.TERMS)}), "
                         f"for a linear metric; got {spec.terms}")
    unknown_layers = [t for t in spec.layers if t not in DisplayImage.LAYERS]
    if unknown_layers or (spec.layers and spec.domain != "display"):
        raise ValueError(f"metric {name!r}: layers are DisplayImage layers ({', '.join(DisplayImage.LAYERS)}), "
                         f"for a display metric; got {spec.layers}")


def register_metric(spec: MetricSpec) -> MetricSpec:
    """Add a metric to :data:`METRICS` (at the end of the report order), after checking its entry.

    The dispatcher, the noise-aware metrics (a metric without a one-sweep
    formula gets its interval by recomputation on every replicate, as the
    display metrics do), the pipeline and the report then use it like the
    built-in ones.

    Parameters
    ----------
    spec : MetricSpec
        The new entry; its name must not be registered yet.

    Returns
    -------
    MetricSpec
        ``spec``.

    Raises
    ------
    ValueError, TypeError
        An entry that is incomplete or inconsistent (the message says which field).
    """
    _check_spec(spec)
    _METRICS[spec.name] = spec
    return spec


def unregister_metric(name: str) -> None:
    """Remove a metric added by :func:`register_metric` (the built-in ones cannot be removed)."""
    if name in _BUILTIN:
        raise ValueError(f"metric {name!r} is built in and cannot be removed")
    if name not in _METRICS:
        raise ValueError(f"metric {name!r} is not registered")
    del _METRICS[name]


for _spec in _builtin():
    register_metric(_spec)
_BUILTIN = frozenset(_METRICS)
del _spec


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


def pipeline_metrics(domain: str | None = None) -> tuple[str, ...]:
    """Names of the metrics the pipeline computes (:attr:`MetricSpec.in_pipeline`), of one domain or all."""
    return tuple(n for n, s in METRICS.items() if s.in_pipeline and domain in (None, s.domain))


def map_ranges() -> dict[str, tuple[float, float]]:
    """Shown range of each metric map the pipeline stores (:attr:`MetricSpec.map_range`), in registry order."""
    return {n: s.map_range for n, s in METRICS.items() if s.map_range is not None}


def check_options(specs: Sequence[MetricSpec], options: Mapping[str, object], *,
                  selection: bool = True) -> dict[str, dict]:
    """Check ``options`` for the selected metrics; each metric's own options, by name.

    An option that no selected metric takes, or a required option missing
    (``peak`` of PSNR), is an error.  ``selection``: the metrics are a
    selection (:func:`compute_all`); False: one metric asked for by name
    (:func:`compute`), which the message then names.

    Raises
    ------
    TypeError
        Naming the option, and the valid ones.
    """
    accepted = [k for s in specs for k in s.options]
    unknown = [k for k in options if k not in accepted]
    if unknown:
        if not selection:
            raise TypeError(f"metric {specs[0].name!r} takes no option {unknown[0]!r}; valid options: "
                            + (", ".join(accepted) if accepted else "none"))
        raise TypeError(f"no selected metric takes option {unknown[0]!r}; options of the selected "
                        f"metrics: {', '.join(sorted(set(accepted))) or 'none'}")
    own = {s.name: {k: v for k, v in options.items() if k in s.options} for s in specs}
    for spec in specs:
        missing = [k for k in spec.required_options if k not in options]
        if missing:
            raise TypeError(f"metric {spec.name!r} needs option {missing[0]!r}")
    return own


def compute(name: str, reference: ArrayLike, test: ArrayLike, **options: object) -> MetricResult:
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
    check_options([spec], options, selection=False)
    return spec.kernel(Pair(reference, test), **options)


def compute_all(reference: ArrayLike, test: ArrayLike, *, names: Iterable[str] | None = None,
                **options: object) -> dict[str, MetricResult]:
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
    check_options(specs, options)
    return compute_on_pair(Pair(reference, test), specs, options)


def compute_on_pair(pair: Pair, specs: Iterable[MetricSpec], options: Mapping[str, Any]) -> dict[str, MetricResult]:
    """:func:`compute_all` on a checked :class:`~compare.metrics.pair.Pair`, in the order of ``specs``.

    The linear metrics run as one task (one sweep of the pair gives every term
    they read), each other metric as a task of its own, side by side on the
    metric threads, each converting its display layers (nested work shared
    with idle workers); a metric on threads of its own (FLIP) runs alone,
    after them.
    """
    specs = list(specs)
    own = check_options(specs, options)
    model = options.get("display", DisplayModel())
    if any(s.layers for s in specs):
        pair.display(model, ["display_linear"])  # the tone-mapped images, shared by every display layer
    alone = [s for s in specs if s.own_threads]
    linear = [s for s in specs if s.domain == "linear" and not s.own_threads]
    others = [s for s in specs if s not in alone and s not in linear]

    def run_linear() -> dict:
        # every term the selected metrics read, from one sweep of the pair
        pair.terms(tuple(t for s in linear for t in s.terms), options.get("epsilon", DEFAULT_EPSILON))
        return {s.name: s.kernel(pair, **own[s.name]) for s in linear}

    def run_display(spec: MetricSpec) -> dict:
        pair.display(model, spec.layers)
        return {spec.name: spec.kernel(pair, **own[spec.name])}

    tasks = ([run_linear] if linear else []) + [(lambda s=s: run_display(s)) for s in others]
    done: dict[str, MetricResult] = {}
    for part in _parallel.run(tasks):
        done.update(part)
    for spec in alone:
        pair.display(model, spec.layers)
        done[spec.name] = spec.kernel(pair, **own[spec.name])
    return {spec.name: done[spec.name] for spec in specs}
