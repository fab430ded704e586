"""Image metrics: errors on linear HDR values and on display values.

Every function takes ``reference`` first and ``test`` second, float arrays of
linear radiance of shape ``(..., 3)`` (Rec. 709 primaries, Mitsuba units,
channels last; float16/32/64 accepted, computed in float64, SSIM in
float32); options are
keyword-only; shapes are checked before anything else, then NaN/±inf and
negative values are refused (:class:`~compare.metrics._checks.ImageValueError`).
Each returns a :class:`~compare.metrics.results.MetricResult` with the value,
the per-pixel map (channels reduced by their mean; shape ``(...)``) and the
parameters used.

Linear metrics
==============

==============  ==========================================  ================================
name            per-element term (x: test, r: reference)     value
==============  ==========================================  ================================
mse             (x − r)²                                    mean, [radiance²]
rmse            —                                           √mse, [radiance]
mae             |x − r|                                     mean, [radiance]
relmse          (x − r)² / (r² + ε)                         mean (Rousselle et al. 2011)
mrse            (x − r)² / (r + ε)²                         mean (pbrt-v4 ``Image::MRSE``)
smape           |x − r| / (x + r + ε)                       mean, in [0, 1)
psnr            —                                           10 log10(peak² / mse) [dB]
energy_ratio    —                                           Σ Y(x) / Σ Y(r), Rec. 709 Y
==============  ==========================================  ================================

Means run over every pixel and channel.

Display metrics
===============

Computed on the picture a :class:`~compare.metrics.display.DisplayModel` shows
(recorded in the result's parameters): SSIM (scikit-image, on encoded sRGB
values, ``data_range=1``), LDR-FLIP (on encoded sRGB values), HDR-FLIP (on
exposed linear values; FLIP sweeps its own exposures with its own tone
mapper), ΔE 2000 (CIE L*a*b* from display-linear sRGB through XYZ) and ΔE ITP
(ICtCp with display white at the model's paper white).  SSIM and FLIP need
images of at least ``(H, W, 3)``; leading axes ``(..., H, W, 3)`` are treated
as a stack of images.

Speed: a :class:`Pair` computes the linear metrics' terms in one blockwise
sweep and each display conversion once; the work runs on the metric threads
(:mod:`compare.metrics._parallel`), FLIP on its own OpenMP threads.
"""

from __future__ import annotations

import numpy as np

from . import _parallel
from . import display as _display
from ._checks import ImageValueError, check_pair
from .display import DisplayImage, DisplayModel
from .results import MetricResult

#: Default ε of relMSE, MRSE and SMAPE (radiance units).
DEFAULT_EPSILON = 1e-2

#: FLIP's tone mappers for HDR-FLIP, by DisplayModel tone-mapper name.
_FLIP_TONE_MAPPERS = (("aces", "ACES"), ("reinhard", "Reinhard"))
_FLIP_VALID_TONE_MAPPERS = ("ACES", "Hable", "Reinhard")

#: SSIM settings of Wang et al. (2004): Gaussian window σ = 1.5, K1 = 0.01, K2 = 0.03.
_SSIM_SIGMA = 1.5


class Pair:
    """A checked reference/test pair with shared intermediate results, computed once.

    Used by :func:`compare.metrics.compute_all` so that the difference image and
    the colour conversions are computed once for all metrics.
    """

    def __init__(self, reference, test, *, checked: bool = False):
        if checked:
            self.reference, self.test = reference, test
        else:
            self.reference, self.test = check_pair(reference, test)
        self._display: dict[DisplayModel, tuple[DisplayImage, DisplayImage]] = {}
        self._terms: dict[tuple, tuple] = {}  # (term, ε or None) → (mean, per-pixel map)

    #: The linear metrics' per-value terms (see :meth:`terms`).
    TERMS = ("sq", "abs", "rel", "mrse", "smape", "energy")

    def terms(self, names=TERMS, epsilon: float = DEFAULT_EPSILON) -> dict[str, tuple]:
        """Linear metrics' per-value terms: name → (mean over every value, per-pixel mean over channels).

        ``sq`` (x − r)², ``abs`` |x − r|, ``rel`` (x − r)²/(r² + ε), ``mrse``
        (x − r)²/(r + ε)², ``smape`` |x − r|/(x + r + ε); and ``energy`` →
        (Σ Y(r), Σ Y(x)).  The terms ``names`` not computed yet come from one
        blockwise sweep (on the metric threads); :func:`compare.metrics.compute_all`
        asks for all it needs at once.
        """
        def key(term):  # only relMSE's, MRSE's and SMAPE's terms depend on ε
            return (term, epsilon) if term in ("rel", "mrse", "smape") else (term, None)

        missing = [k for k in self.TERMS if k in names and key(k) not in self._terms]
        if missing:
            self._terms.update({key(k): v for k, v in self._sweep_terms(missing, epsilon).items()})
        return {k: self._terms[key(k)] for k in self.TERMS if key(k) in self._terms}

    def _sweep_terms(self, names, epsilon: float) -> dict:
        shape = self.reference.shape
        r_all, x_all = self.reference.reshape(-1, 3), self.test.reshape(-1, 3)
        n = r_all.shape[0]
        images = [k for k in names if k != "energy"]
        maps = {k: np.empty(n) for k in images}

        def block(b: slice) -> np.ndarray:
            r, x = r_all[b], x_all[b]
            d = x - r
            sums = np.empty(len(images) + 2)
            sq = d * d if {"sq", "rel", "mrse"} & set(images) else None
            ad = np.abs(d) if {"abs", "smape"} & set(images) else None
            for i, k in enumerate(images):
                if k == "sq":
                    term = sq
                elif k == "abs":
                    term = ad
                elif k == "rel":
                    term = sq / (r * r + epsilon)
                elif k == "mrse":
                    shifted = r + epsilon
                    term = sq / (shifted * shifted)
                else:
                    term = ad / (x + r + epsilon)
                per_pixel = _display.channel_mean(term)
                sums[i] = per_pixel.sum()
                maps[k][b] = per_pixel
            if "energy" in names:
                sums[-2], sums[-1] = (r @ _display.LUMINANCE_WEIGHTS).sum(), (x @ _display.LUMINANCE_WEIGHTS).sum()
            return sums

        total = np.sum(_parallel.for_blocks(block, n), axis=0)
        out: dict = {k: (float(total[i]) / n, maps[k].reshape(shape[:-1])) for i, k in enumerate(images)}
        if "energy" in names:
            out["energy"] = (float(total[-2]), float(total[-1]))
        return out

    @property
    def mse(self) -> float:
        return self.terms(("sq",))["sq"][0]

    def with_reference(self, reference: np.ndarray) -> "Pair":
        """The pair of another (checked) reference with this test image, sharing the test's display conversions."""
        other = Pair(reference, self.test, checked=True)
        other._display = {model: (DisplayImage(reference, model), images[1]) for model, images in self._display.items()}
        return other

    def display(self, model: DisplayModel, layers=()) -> tuple[DisplayImage, DisplayImage]:
        """The pair under ``model`` (conversions cached per model); ``layers`` are computed now, in one sweep."""
        if not isinstance(model, DisplayModel):
            raise TypeError(f"display must be a DisplayModel, got {type(model).__name__}")
        if model not in self._display:
            self._display[model] = (DisplayImage(self.reference, model), DisplayImage(self.test, model))
        for image in self._display[model]:
            image.prepare(layers)
        return self._display[model]


#: The terms (:meth:`Pair.terms`) each linear metric reads.
LINEAR_TERMS = {"mse": ("sq",), "rmse": ("sq",), "psnr": ("sq",), "mae": ("abs",), "relmse": ("rel",),
                "mrse": ("mrse",), "smape": ("smape",), "energy_ratio": ("energy",)}

#: The display layers (:class:`~compare.metrics.display.DisplayImage`) each display metric reads.
DISPLAY_LAYERS = {"ssim": ("encoded",), "flip_ldr": ("encoded",), "flip_hdr": (),
                  "delta_e_2000": ("lab",), "delta_e_itp": ("ictcp",)}


_LINEAR_DEFINITIONS = {
    "mse": "mean((test - reference)^2)",
    "rmse": "sqrt(mean((test - reference)^2))",
    "mae": "mean(|test - reference|)",
    "relmse": "mean((test - reference)^2 / (reference^2 + epsilon))",
    "mrse": "mean((test - reference)^2 / (reference + epsilon)^2)  (pbrt-v4 MRSE)",
    "smape": "mean(|test - reference| / (|test| + |reference| + epsilon))",
    "psnr": "10 log10(peak^2 / mse)",
    "energy_ratio": "sum(Y(test)) / sum(Y(reference)), Rec. 709 Y",
}


def linear_parameters(name: str, *, epsilon: float | None = None, peak: float | None = None) -> dict:
    """The ``parameters`` of linear metric ``name`` (its definition and the options it used)."""
    out: dict = {"domain": "linear"}
    if name in ("relmse", "mrse", "smape"):
        out["epsilon"] = DEFAULT_EPSILON if epsilon is None else epsilon
    if name == "psnr":
        out["peak"], out["unit"] = peak, "dB"
    if name == "energy_ratio":
        out["luminance_weights"] = _display.LUMINANCE_WEIGHTS.tolist()
    out["definition"] = _LINEAR_DEFINITIONS[name]
    return out


def _check_epsilon(epsilon: float) -> float:
    epsilon = float(epsilon)
    if not (np.isfinite(epsilon) and epsilon > 0.0):
        raise ValueError(f"epsilon must be a positive finite radiance, got {epsilon}")
    return epsilon


# --------------------------------------------------------------------------- linear kernels


def _mse(pair: Pair) -> MetricResult:
    value, per_pixel = pair.terms(("sq",))["sq"]
    return MetricResult("mse", value, per_pixel, linear_parameters("mse"))


def _rmse(pair: Pair) -> MetricResult:
    value, per_pixel = pair.terms(("sq",))["sq"]
    return MetricResult("rmse", np.sqrt(value), np.sqrt(per_pixel), linear_parameters("rmse"))


def _mae(pair: Pair) -> MetricResult:
    value, per_pixel = pair.terms(("abs",))["abs"]
    return MetricResult("mae", value, per_pixel, linear_parameters("mae"))


def _relmse(pair: Pair, *, epsilon: float = DEFAULT_EPSILON) -> MetricResult:
    epsilon = _check_epsilon(epsilon)
    value, per_pixel = pair.terms(("rel",), epsilon)["rel"]
    return MetricResult("relmse", value, per_pixel, linear_parameters("relmse", epsilon=epsilon))


def _mrse(pair: Pair, *, epsilon: float = DEFAULT_EPSILON) -> MetricResult:
    epsilon = _check_epsilon(epsilon)
    value, per_pixel = pair.terms(("mrse",), epsilon)["mrse"]
    return MetricResult("mrse", value, per_pixel, linear_parameters("mrse", epsilon=epsilon))


def _smape(pair: Pair, *, epsilon: float = DEFAULT_EPSILON) -> MetricResult:
    epsilon = _check_epsilon(epsilon)
    value, per_pixel = pair.terms(("smape",), epsilon)["smape"]
    return MetricResult("smape", value, per_pixel, linear_parameters("smape", epsilon=epsilon))


def _check_peak(peak) -> float:
    peak = float(peak)
    if not (np.isfinite(peak) and peak > 0.0):
        raise ValueError(f"peak must be a positive finite radiance, got {peak}")
    return peak


def _psnr_from_mse(mse: float, peak: float) -> float:
    if mse <= 0.0:
        return float("inf")
    return float(10.0 * np.log10(peak * peak / mse))


def _psnr(pair: Pair, *, peak: float) -> MetricResult:
    peak = _check_peak(peak)
    return MetricResult("psnr", _psnr_from_mse(pair.mse, peak), None, linear_parameters("psnr", peak=peak))


def _energy_ratio_value(reference_energy: float, test_energy: float) -> float:
    if reference_energy == 0.0:
        return float("nan") if test_energy == 0.0 else float("inf")
    return test_energy / reference_energy


#: Why the energy ratio of a black reference is undefined (recorded as the result's ``undefined`` parameter).
NO_REFERENCE_ENERGY = "the reference has no energy (Σ Y = 0): a ratio to it is undefined"


def _energy_ratio(pair: Pair) -> MetricResult:
    reference_energy, test_energy = pair.terms(("energy",))["energy"]
    params = linear_parameters("energy_ratio")
    if reference_energy == 0.0:
        params["undefined"] = NO_REFERENCE_ENERGY
    return MetricResult("energy_ratio", _energy_ratio_value(reference_energy, test_energy), None, params)


# --------------------------------------------------------------------------- display kernels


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


def _flip_parameters(ppd, tone_mapper, start_exposure, stop_exposure, num_exposures) -> dict:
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
    if start_exposure is not None:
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


def _run_flip(ref: np.ndarray, tst: np.ndarray, dynamic_range: str, parameters: dict):
    import flip_evaluator

    maps, used = [], {}
    for r, t in zip(ref, tst):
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


# --------------------------------------------------------------------------- public functions


def mse(reference, test) -> MetricResult:
    """Mean squared error, mean over pixels and channels of (test − reference)².

    Parameters
    ----------
    reference, test : array_like, shape (..., 3)
        Linear radiance [W·m⁻²·sr⁻¹], non-negative, finite.

    Returns
    -------
    MetricResult
        ``value`` in radiance²; ``map`` the per-pixel mean over channels.
    """
    return _mse(Pair(reference, test))


def rmse(reference, test) -> MetricResult:
    """Root mean squared error √MSE, in radiance units; map: per-pixel √(mean over channels)."""
    return _rmse(Pair(reference, test))


def mae(reference, test) -> MetricResult:
    """Mean absolute error, mean over pixels and channels of |test − reference|, in radiance units."""
    return _mae(Pair(reference, test))


def relmse(reference, test, *, epsilon: float = DEFAULT_EPSILON) -> MetricResult:
    """Relative MSE: mean of (test − reference)² / (reference² + ε) over pixels and channels.

    Parameters
    ----------
    reference, test : array_like, shape (..., 3)
        Linear radiance, non-negative, finite.
    epsilon : float
        ε > 0 in radiance² units (default 1e-2), keeps dark pixels from dominating.

    Returns
    -------
    MetricResult
        Dimensionless value; ``map`` per pixel (mean over channels).

    Notes
    -----
    The definition of Rousselle, Knaus and Zwicker (2011); see :func:`mrse` for
    pbrt-v4's variant.
    """
    return _relmse(Pair(reference, test), epsilon=epsilon)


def mrse(reference, test, *, epsilon: float = DEFAULT_EPSILON) -> MetricResult:
    """pbrt-v4's mean relative squared error: mean of (test − reference)² / (reference + ε)².

    Parameters
    ----------
    reference, test : array_like, shape (..., 3)
        Linear radiance, non-negative, finite.
    epsilon : float
        ε > 0 in radiance units (default 1e-2, pbrt's 0.01).
    """
    return _mrse(Pair(reference, test), epsilon=epsilon)


def smape(reference, test, *, epsilon: float = DEFAULT_EPSILON) -> MetricResult:
    """Symmetric mean absolute percentage error: mean of |x − r| / (|x| + |r| + ε), in [0, 1).

    Parameters
    ----------
    reference, test : array_like, shape (..., 3)
        Linear radiance, non-negative, finite.
    epsilon : float
        ε > 0 in radiance units (default 1e-2).
    """
    return _smape(Pair(reference, test), epsilon=epsilon)


def psnr(reference, test, *, peak: float) -> MetricResult:
    """Peak signal-to-noise ratio 10·log10(peak² / MSE) in dB, with an explicit peak.

    Parameters
    ----------
    reference, test : array_like, shape (..., 3)
        Linear radiance, non-negative, finite.
    peak : float
        Peak radiance (required: an HDR image has no natural peak).

    Returns
    -------
    MetricResult
        ``value`` in dB, ``inf`` for identical images; no map.
    """
    return _psnr(Pair(reference, test), peak=peak)


def energy_ratio(reference, test) -> MetricResult:
    """Energy ratio Σ Y(test) / Σ Y(reference), Y the Rec. 709 luminance.

    Returns
    -------
    MetricResult
        Dimensionless; 1 when the test image carries the reference's energy;
        ``nan`` when both are black, ``inf`` when only the reference is.
    """
    return _energy_ratio(Pair(reference, test))


def ssim(reference, test, *, display: DisplayModel = DisplayModel()) -> MetricResult:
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


def flip_ldr(reference, test, *, display: DisplayModel = DisplayModel(), ppd: float | None = None) -> MetricResult:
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


def flip_hdr(reference, test, *, display: DisplayModel = DisplayModel(), ppd: float | None = None,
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


def delta_e_2000(reference, test, *, display: DisplayModel = DisplayModel()) -> MetricResult:
    """CIEDE2000 colour difference of the display images, mean over pixels.

    Display-linear sRGB → CIE XYZ (``colour.RGB_to_XYZ``) → CIE L*a*b* with the
    D65 white (``colour.XYZ_to_Lab``) → ``colour.delta_E(..., method="CIE 2000")``.

    Returns
    -------
    MetricResult
        Mean ΔE₀₀ (about 1 is a just-noticeable difference); ``map`` per pixel.
    """
    return _delta_e_2000(Pair(reference, test), display=display)


def delta_e_itp(reference, test, *, display: DisplayModel = DisplayModel()) -> MetricResult:
    """ΔE ITP (ITU-R BT.2124) of the display images, mean over pixels.

    Display-linear sRGB → BT.2020 RGB × ``display.paper_white`` [cd/m²] → ICtCp
    (``colour.RGB_to_ICtCp``, BT.2100-2 PQ) → ``colour.delta_E(..., method="ITP")``.

    Returns
    -------
    MetricResult
        Mean ΔE ITP (1 ≈ a just-noticeable difference); ``map`` per pixel.
    """
    return _delta_e_itp(Pair(reference, test), display=display)
