"""The display image metrics: SSIM, HDR-/LDR-FLIP, ΔE 2000 and ΔE ITP, on what a DisplayModel shows.

Each has a kernel on a checked :class:`~compare.metrics.pair.Pair` (in
:data:`KERNELS`, for the registry) and a public function on two images.  The
pair converts each display layer once (:meth:`~compare.metrics.pair.Pair.display`);
SSIM and ΔE run on the metric threads, FLIP on its own OpenMP threads.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from . import _parallel
from . import display as _display
from ._checks import ImageValueError
from .display import DisplayModel
from .pair import Pair
from .results import MetricResult

__all__ = ["KERNELS", "delta_e_2000", "delta_e_itp", "flip_hdr", "flip_ldr", "ssim"]

#: FLIP's tone mappers for HDR-FLIP, by DisplayModel tone-mapper name.
_FLIP_TONE_MAPPERS = (("aces", "ACES"), ("reinhard", "Reinhard"))
_FLIP_VALID_TONE_MAPPERS = ("ACES", "Hable", "Reinhard")

#: SSIM settings of Wang et al. (2004): Gaussian window σ = 1.5, K1 = 0.01, K2 = 0.03.
_SSIM_SIGMA = 1.5


# --------------------------------------------------------------------------- kernels


def _images(a: np.ndarray) -> tuple[np.ndarray, tuple[int, ...]]:
    """View ``(..., H, W, 3)`` as a stack ``(N, H, W, 3)``; refuse fewer than 2 pixel axes."""
    if a.ndim < 3:
        raise ImageValueError(f"this metric needs images of shape (..., H, W, 3), got shape {a.shape}")
    return a.reshape((-1,) + a.shape[-3:]), a.shape[:-1]


def _ssim(pair: Pair, *, display: DisplayModel = DisplayModel()) -> MetricResult:
    from skimage.metrics import structural_similarity

    ref_image, test_image = pair.display(display)
    ref, shape = _images(ref_image.encoded)
    tst, _ = _images(test_image.encoded)
    win = 2 * int(3.5 * _SSIM_SIGMA + 0.5) + 1
    if min(ref.shape[1:3]) < win:
        raise ImageValueError(f"SSIM with a Gaussian window of σ = {_SSIM_SIGMA} needs images of at "
                              f"least {win}×{win} pixels, got {ref.shape[1]}×{ref.shape[2]}")
    # scikit-image's multichannel SSIM is the mean over channels of the per-channel SSIM;
    # here each (image, channel) is one task on the metric threads, in float32 (scikit-image
    # keeps float32: the value agrees with float64 to ~1e-7, the map to ~1e-4).
    ref32, tst32 = ref.astype(np.float32), tst.astype(np.float32)

    def one(i: int, c: int):
        return structural_similarity(np.ascontiguousarray(ref32[i, ..., c]), np.ascontiguousarray(tst32[i, ..., c]),
                                     data_range=1.0, gaussian_weights=True, sigma=_SSIM_SIGMA,
                                     use_sample_covariance=False, full=True)

    tasks = [lambda i=i, c=c: one(i, c) for i in range(ref.shape[0]) for c in range(3)]
    results = _parallel.run(tasks)
    values = np.array([v for v, _ in results], dtype=np.float64).reshape(ref.shape[0], 3)
    maps = np.stack([m for _, m in results]).astype(np.float64).reshape(ref.shape[0], 3, *ref.shape[1:3])
    return MetricResult("ssim", float(values.mean()), maps.mean(axis=1).reshape(shape),
                        {"domain": "display", "display": display.to_dict(), "input": "encoded",
                         "data_range": 1.0, "channel_axis": -1, "gaussian_weights": True,
                         "sigma": _SSIM_SIGMA, "use_sample_covariance": False, "K1": 0.01, "K2": 0.03,
                         "dtype": "float32"})


def _flip_parameters(ppd: float | None, tone_mapper: str | None, start_exposure: float | None,
                     stop_exposure: float | None, num_exposures: int | None) -> dict:
    """Validate FLIP options here: flip_evaluator prints and exits on bad ones."""
    out: dict = {}
    if ppd is not None:
        ppd = float(ppd)
        if not (np.isfinite(ppd) and ppd > 0):
            raise ValueError(f"ppd (pixels per degree) must be positive and finite, got {ppd}")
        out["ppd"] = ppd
    if tone_mapper is not None:
        if tone_mapper not in _FLIP_VALID_TONE_MAPPERS:
            raise ValueError(f"unknown FLIP tone mapper {tone_mapper!r}; valid: "
                             + ", ".join(repr(t) for t in _FLIP_VALID_TONE_MAPPERS))
        out["tonemapper"] = tone_mapper
    if (start_exposure is None) != (stop_exposure is None):
        raise ValueError("give both start_exposure and stop_exposure, or neither")
    if start_exposure is not None and stop_exposure is not None:  # both or neither (checked above)
        start_exposure, stop_exposure = float(start_exposure), float(stop_exposure)
        if not (np.isfinite(start_exposure) and np.isfinite(stop_exposure) and start_exposure <= stop_exposure):
            raise ValueError(f"need finite start_exposure <= stop_exposure, got {start_exposure}, {stop_exposure}")
        out["startExposure"], out["stopExposure"] = start_exposure, stop_exposure
    if num_exposures is not None:
        # FLIP divides the exposure range by num_exposures − 1: one exposure would be a division by zero
        if int(num_exposures) != num_exposures or num_exposures < 2:
            raise ValueError(f"num_exposures must be an integer >= 2, got {num_exposures}")
        out["numExposures"] = int(num_exposures)
    return out


#: Smallest luminance FLIP's automatic exposure range can start from: flip-evaluator takes the stop
#: exposure from the median luminance floored at float32's ε (2⁻²³) and the start exposure from the
#: maximum, unfloored, and exits the process when start > stop, i.e. when max Y < ε. Twice ε leaves a
#: margin for its float32 luminance rounding differently from ours.
_FLIP_MIN_LUMINANCE = 2.0 * float(np.finfo(np.float32).eps)


def _flip_black_reference(ref: np.ndarray) -> str | None:
    """Why HDR-FLIP's automatic exposures are undefined for a stack of exposed references, or None.

    flip-evaluator calls ``exit(-1)`` (taking the whole process down) on a
    reference whose brightest pixel is darker than about float32's ε, an
    all-black one included: such input is never handed to it.
    """
    y_max = np.max(ref @ _display.LUMINANCE_WEIGHTS, axis=(1, 2)) if ref.size else np.zeros(1)
    if np.all(y_max >= _FLIP_MIN_LUMINANCE):
        return None
    return (f"the reference is black (its brightest pixel has luminance {float(np.min(y_max)):.3g} after the "
            f"exposure, below {_FLIP_MIN_LUMINANCE:.3g}): HDR-FLIP has no exposure range to sweep")


def _run_flip(ref: np.ndarray, tst: np.ndarray, dynamic_range: str,
              parameters: dict) -> tuple[float, np.ndarray, dict]:
    import flip_evaluator

    maps, used = [], {}
    for r, t in zip(ref, tst, strict=True):
        error_map, _, used = flip_evaluator.evaluate(
            np.ascontiguousarray(r, dtype=np.float32), np.ascontiguousarray(t, dtype=np.float32),
            dynamic_range, inputsRGB=(dynamic_range == "LDR"), applyMagma=False,
            computeMeanError=False, parameters=dict(parameters))
        maps.append(np.asarray(error_map, dtype=np.float64).reshape(r.shape[:2]))
    stack = np.stack(maps)
    return float(stack.mean()), stack, {str(k): (v.item() if isinstance(v, np.generic) else v)
                                         for k, v in dict(used).items()}


def _flip_ldr(pair: Pair, *, display: DisplayModel = DisplayModel(), ppd: float | None = None) -> MetricResult:
    ref_image, test_image = pair.display(display)
    ref, shape = _images(ref_image.encoded)
    tst, _ = _images(test_image.encoded)
    value, stack, used = _run_flip(ref, tst, "LDR", _flip_parameters(ppd, None, None, None, None))
    return MetricResult("flip_ldr", value, stack.reshape(shape),
                        {"domain": "display", "display": display.to_dict(), "input": "encoded",
                         "ppd": used.get("ppd")})


def _flip_hdr(pair: Pair, *, display: DisplayModel = DisplayModel(), ppd: float | None = None,
              tone_mapper: str | None = None, start_exposure: float | None = None,
              stop_exposure: float | None = None, num_exposures: int | None = None) -> MetricResult:
    if tone_mapper is None:
        tone_mapper = dict(_FLIP_TONE_MAPPERS).get(display.tone_mapper, "ACES")
    options = _flip_parameters(ppd, tone_mapper, start_exposure, stop_exposure, num_exposures)
    ref, shape = _images(pair.reference * display.scale)
    tst, _ = _images(pair.test * display.scale)
    if start_exposure is None:
        black = _flip_black_reference(ref)
        if black is not None:
            return MetricResult("flip_hdr", float("nan"), None,
                                {"domain": "display", "display": display.to_dict(), "input": "exposed linear",
                                 "tone_mapper": tone_mapper, "undefined": black})
    value, stack, used = _run_flip(ref, tst, "HDR", options)
    return MetricResult("flip_hdr", value, stack.reshape(shape),
                        {"domain": "display", "display": display.to_dict(), "input": "exposed linear",
                         "ppd": used.get("ppd"), "tone_mapper": used.get("tonemapper"),
                         "start_exposure": used.get("startExposure"), "stop_exposure": used.get("stopExposure"),
                         "num_exposures": used.get("numExposures")})


def _blockwise_delta_e(reference: np.ndarray, test: np.ndarray, method: str) -> np.ndarray:
    """``colour.delta_E`` of two (..., 3) layers, block by block of pixels on the metric threads."""
    import colour

    ref, tst = reference.reshape(-1, 3), test.reshape(-1, 3)
    out = np.empty(ref.shape[0], dtype=np.float64)

    def block(b: slice) -> None:
        out[b] = colour.delta_E(ref[b], tst[b], method=method)

    with colour.domain_range_scale("reference"):
        _parallel.for_blocks(block, ref.shape[0])
    return out.reshape(reference.shape[:-1])


def _delta_e_2000(pair: Pair, *, display: DisplayModel = DisplayModel()) -> MetricResult:
    ref_image, test_image = pair.display(display)
    d = _blockwise_delta_e(ref_image.lab, test_image.lab, "CIE 2000")
    return MetricResult("delta_e_2000", d.mean(), d,
                        {"domain": "display", "display": display.to_dict(),
                         "colour_space": "CIE L*a*b* (D65) from display-linear sRGB via XYZ",
                         "method": "CIE 2000"})


def _delta_e_itp(pair: Pair, *, display: DisplayModel = DisplayModel()) -> MetricResult:
    ref_image, test_image = pair.display(display)
    d = _blockwise_delta_e(ref_image.ictcp, test_image.ictcp, "ITP")
    return MetricResult("delta_e_itp", d.mean(), d,
                        {"domain": "display", "display": display.to_dict(),
                         "colour_space": "ICtCp (ITU-R BT.2100-2 PQ), display white = paper_white cd/m²",
                         "method": "ITP (ITU-R BT.2124)"})


#: The kernels ``k(pair, **options)`` of the display metrics, by registry name.
KERNELS: dict[str, Callable[..., MetricResult]] = {
    "ssim": _ssim, "flip_hdr": _flip_hdr, "flip_ldr": _flip_ldr, "delta_e_2000": _delta_e_2000,
    "delta_e_itp": _delta_e_itp,
}


# --------------------------------------------------------------------------- public functions


def ssim(reference: ArrayLike, test: ArrayLike, *, display: DisplayModel = DisplayModel()) -> MetricResult:
    """Structural similarity (scikit-image) of the encoded display images.

    Parameters
    ----------
    reference, test : array_like, shape (..., H, W, 3)
        Linear radiance, non-negative, finite; H, W ≥ 11.
    display : DisplayModel
        How radiance is shown; SSIM runs on its encoded values with
        ``data_range=1``, ``channel_axis=-1``, a Gaussian window σ = 1.5 and
        population covariances (Wang et al. 2004).

    Returns
    -------
    MetricResult
        ``value`` in [-1, 1], 1 for identical images; ``map`` the per-pixel SSIM
        (mean over channels).
    """
    return _ssim(Pair(reference, test), display=display)


def flip_ldr(reference: ArrayLike, test: ArrayLike, *, display: DisplayModel = DisplayModel(),
             ppd: float | None = None) -> MetricResult:
    """LDR-FLIP (NVIDIA ``flip-evaluator``) of the encoded sRGB display images.

    Parameters
    ----------
    reference, test : array_like, shape (..., H, W, 3)
        Linear radiance, non-negative, finite.
    display : DisplayModel
        How radiance is shown; FLIP receives its encoded sRGB values.
    ppd : float, optional
        Pixels per degree of visual angle; FLIP's default (≈ 67, a 0.7 m wide
        4K display at 0.7 m) when None.

    Returns
    -------
    MetricResult
        Mean FLIP error in [0, 1], 0 for identical images; ``map`` FLIP's error map.
    """
    return _flip_ldr(Pair(reference, test), display=display, ppd=ppd)


def flip_hdr(reference: ArrayLike, test: ArrayLike, *, display: DisplayModel = DisplayModel(), ppd: float | None = None,
             tone_mapper: str | None = None, start_exposure: float | None = None,
             stop_exposure: float | None = None, num_exposures: int | None = None) -> MetricResult:
    """HDR-FLIP (NVIDIA ``flip-evaluator``) of the exposed linear images.

    Parameters
    ----------
    reference, test : array_like, shape (..., H, W, 3)
        Linear radiance, non-negative, finite; multiplied by ``display.scale``.
    display : DisplayModel
        Exposure of the input; its tone mapper is passed to FLIP when FLIP has
        it (``aces`` → ``"ACES"``, ``reinhard`` → ``"Reinhard"``; ``clip`` →
        FLIP's default ``"ACES"``).
    ppd : float, optional
        Pixels per degree (FLIP's default when None).
    tone_mapper : {"ACES", "Hable", "Reinhard"}, optional
        Overrides the tone mapper taken from ``display``.
    start_exposure, stop_exposure : float, optional
        FLIP's exposure range in stops (computed by FLIP from the reference when
        None).
    num_exposures : int, optional
        Number of exposures (computed by FLIP when None).

    Returns
    -------
    MetricResult
        Mean HDR-FLIP error, 0 for identical images; ``parameters`` hold the
        exposures FLIP used.
    """
    return _flip_hdr(Pair(reference, test), display=display, ppd=ppd, tone_mapper=tone_mapper,
                     start_exposure=start_exposure, stop_exposure=stop_exposure,
                     num_exposures=num_exposures)


def delta_e_2000(reference: ArrayLike, test: ArrayLike, *, display: DisplayModel = DisplayModel()) -> MetricResult:
    """CIEDE2000 colour difference of the display images, mean over pixels.

    Display-linear sRGB → CIE XYZ (``colour.RGB_to_XYZ``) → CIE L*a*b* with the
    D65 white (``colour.XYZ_to_Lab``) → ``colour.delta_E(..., method="CIE 2000")``.

    Returns
    -------
    MetricResult
        Mean ΔE₀₀ (about 1 is a just-noticeable difference); ``map`` per pixel.
    """
    return _delta_e_2000(Pair(reference, test), display=display)


def delta_e_itp(reference: ArrayLike, test: ArrayLike, *, display: DisplayModel = DisplayModel()) -> MetricResult:
    """ΔE ITP (ITU-R BT.2124) of the display images, mean over pixels.

    Display-linear sRGB → BT.2020 RGB × ``display.paper_white`` [cd/m²] → ICtCp
    (``colour.RGB_to_ICtCp``, BT.2100-2 PQ) → ``colour.delta_E(..., method="ITP")``.

    Returns
    -------
    MetricResult
        Mean ΔE ITP (1 ≈ a just-noticeable difference); ``map`` per pixel.
    """
    return _delta_e_itp(Pair(reference, test), display=display)
