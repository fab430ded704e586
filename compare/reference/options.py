"""The options of a reference run, checked in one place, and the rule that says when its passes stop."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..scene import Scene
from .results import ConvergenceStep
from .statistics import ERROR_MEASURES

if TYPE_CHECKING:
    from .results import ReferenceResult

__all__ = ["RunSettings", "check_max_depth", "run_settings"]

_MAX_SEED = (1 << 32) - 1


def _check_int(name: str, value: Any, lo: int, hi: int | None = None, extra: str = "") -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an integer, got {value!r} ({type(value).__name__})")
    value = int(value)
    if value < lo or (hi is not None and value > hi):
        rng = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
        raise ValueError(f"{name} = {value} is out of range; expected {rng}{extra}")
    return value


def _check_positive(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TypeError(f"{name} must be a number, got {value!r} ({type(value).__name__})")
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} = {value!r} must be a finite number > 0")
    return value


def check_max_depth(value: Any) -> int:
    """``value`` as a Mitsuba ``max_depth``: -1 (unbounded) or an integer >= 1, else TypeError / ValueError."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"max_depth must be an integer, got {value!r} ({type(value).__name__})")
    value = int(value)
    if value == 0 or value < -1:
        raise ValueError(f"max_depth = {value} is invalid; expected -1 (unbounded) or >= 1 "
                         "(Mitsuba's convention: 1 = emitters seen directly, 2 = direct illumination)")
    return value


@dataclass(frozen=True)
class RunSettings:
    """The checked options of one :meth:`~compare.reference.ReferenceRenderer.render` call.

    Attributes
    ----------
    spp : int
        Samples per pixel per pass.
    seed : int
        Seed of the run (pass p uses ``pass_seed(seed, p)``).
    max_depth : int
        Mitsuba ``max_depth`` of the global image.
    bounce_depths : tuple of int
        Mitsuba ``max_depth`` of G_1..G_K (k + 1).
    adaptive : bool
        Whether a target error or a time budget decides the number of passes.
    passes : int or None
        The number of passes of a fixed run (``None`` when adaptive).
    target_error, time_budget : float or None
    min_passes, max_passes : int
    error_name : str
        Name of the error measure (a callable's ``__name__``).
    error_fn : callable or None
        The callable measure; ``None`` for the built-in ones.
    progress : callable or None
    """

    spp: int
    seed: int
    max_depth: int
    bounce_depths: tuple[int, ...]
    adaptive: bool
    passes: int | None
    target_error: float | None
    time_budget: float | None
    min_passes: int
    max_passes: int
    error_name: str
    error_fn: Callable[[ReferenceResult], float] | None
    progress: Callable[[ConvergenceStep], None] | None

    def first_capacity(self) -> int:
        """How many passes the buffers hold at first (doubled as needed, up to ``max_passes``)."""
        if self.adaptive:
            return min(self.max_passes, max(8, self.min_passes))
        assert self.passes is not None  # a fixed run has its number of passes
        return self.passes

    def stop_reason(self, n: int, reached: float, elapsed: float, last_pass: float) -> str | None:
        """Why the run stops after its ``n``-th pass, or ``None`` to render another.

        ``reached`` is the error measure after it, ``elapsed`` the seconds since
        the run started, ``last_pass`` the seconds the pass took: a fixed run
        stops after ``passes`` (``"passes"``); an adaptive one, never before
        ``min_passes``, at the target (``"target"``), at ``max_passes``
        (``"max_passes"``), or when the next pass would end past the time
        budget (``"time_budget"``).
        """
        if not self.adaptive:
            assert self.passes is not None  # a fixed run has its number of passes
            return "passes" if n >= self.passes else None
        if n < self.min_passes:
            return None
        if self.target_error is not None and reached <= self.target_error:
            return "target"
        if n >= self.max_passes:
            return "max_passes"
        if self.time_budget is not None:
            if elapsed + last_pass > self.time_budget:  # the next pass would end past the budget
                return "time_budget"
        return None


def run_settings(scene: Scene, shape: tuple[int, int], *, spp: int | None = None, passes: int | None = None,
                 max_depth: int | None = None, bounces: int | None = None, seed: int | None = None,
                 target_error: float | None = None, time_budget: float | None = None, min_passes: int = 2,
                 max_passes: int = 256, error: str | Callable[[ReferenceResult], float] = "image-mean",
                 progress: Callable[[ConvergenceStep], None] | None = None) -> RunSettings:
    """Check the arguments of :meth:`~compare.reference.ReferenceRenderer.render` (same names, same meaning).

    ``None`` takes the scene's ``[render]`` value; ``shape`` is the film's
    (H, W).

    Raises
    ------
    TypeError, ValueError
        A bad argument; the message names it and what is valid.
    """
    spp = _check_int("spp", scene.render.spp if spp is None else spp, 1, 1 << 20)
    h, w = shape
    if w * h * spp >= 1 << 32:
        raise ValueError(f"spp = {spp} at {w}x{h} is {w * h * spp} samples per pass, more than Mitsuba's "
                         "2^32 limit; use more passes with fewer samples each")
    seed = _check_int("seed", scene.render.seed if seed is None else seed, 0, _MAX_SEED)
    max_depth = check_max_depth(scene.render.max_depth if max_depth is None else max_depth)
    k_count = _check_int("bounces", scene.render.bounces if bounces is None else bounces, 1, 64)
    bounce_depths = tuple(k + 1 for k in range(1, k_count + 1))
    adaptive = target_error is not None or time_budget is not None
    if adaptive and passes is not None:
        raise ValueError("passes fixes the number of passes; with target_error or time_budget give "
                         "min_passes / max_passes instead")
    if target_error is not None:
        target_error = _check_positive("target_error", target_error)
    if time_budget is not None:
        time_budget = _check_positive("time_budget", time_budget)
    min_passes = _check_int("min_passes", min_passes, 2, extra=" (a standard error needs 2 passes)")
    max_passes = _check_int("max_passes", max_passes, min_passes, extra=" (and >= min_passes)")
    if not adaptive:
        passes = _check_int("passes", scene.render.passes if passes is None else passes, 2,
                            extra=" (a standard error needs 2 passes)")
    error_name, error_fn = _error_measure(error)
    if progress is not None and not callable(progress):
        raise TypeError(f"progress must be callable, got {progress!r}")
    return RunSettings(spp, seed, max_depth, bounce_depths, adaptive, passes, target_error, time_budget, min_passes,
                       max_passes, error_name, error_fn, progress)


def _error_measure(error: Any) -> tuple[str, Callable[[ReferenceResult], float] | None]:
    """(name, callable or None for a built-in measure) of the ``error`` argument."""
    if isinstance(error, str):
        if error not in ERROR_MEASURES:
            raise ValueError(f"unknown error measure {error!r}; expected one of: {', '.join(ERROR_MEASURES)} "
                             "or a callable taking a ReferenceResult")
        return error, None
    if callable(error):
        return getattr(error, "__name__", type(error).__name__), error
    raise TypeError(f"error must be one of {ERROR_MEASURES} or a callable, got {error!r}")
