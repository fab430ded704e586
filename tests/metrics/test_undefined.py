"""Metrics of a black reference are undefined, say why, and never reach a native routine that aborts on them."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from compare import metrics

# flip-evaluator's automatic exposures: start = log2(x/max Y), stop = log2(x/max(median Y, ε)), ε = 2⁻²³,
# and exit(-1) when start > stop; a reference brighter than 2ε is handed to it, a darker one is not.
EPS32 = float(np.finfo(np.float32).eps)


def _run_isolated(code: str) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter: if a guard is wrong, FLIP's exit takes only that process down."""
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("peak", [0.0, 1e-30, 0.5 * EPS32, 1.9 * EPS32])
def test_hdr_flip_of_a_black_reference_is_undefined_and_says_why(peak):
    r = _run_isolated(
        "import numpy as np, math; from compare.metrics import flip_hdr\n"
        f"ref = np.zeros((16, 16, 3)); ref[3, 4, 1] = {peak!r} / 0.7152\n"
        "r = flip_hdr(ref, np.full((16, 16, 3), 0.2))\n"
        "print(math.isnan(r.value), r.map is None, r.parameters['undefined'])\n")
    assert r.returncode == 0, r.stdout + r.stderr
    nan, no_map, why = r.stdout.strip().split(" ", 2)
    assert nan == "True" and no_map == "True"
    assert "reference is black" in why


def test_hdr_flip_just_above_the_guard_is_evaluated_by_flip():
    r = _run_isolated(
        "import numpy as np; from compare.metrics import flip_hdr\n"
        f"ref = np.zeros((16, 16, 3)); ref[3, 4, 1] = {2.5 * EPS32!r} / 0.7152\n"
        "r = flip_hdr(ref, np.zeros((16, 16, 3)))\n"
        "print(r.value, 'undefined' in r.parameters, r.parameters['start_exposure'] <= r.parameters['stop_exposure'])\n")
    assert r.returncode == 0, r.stdout + r.stderr
    value, undefined, ordered = r.stdout.split()
    assert float(value) >= 0.0 and undefined == "False" and ordered == "True"


def test_one_exposure_is_refused_before_flip_divides_by_zero():
    ref = np.full((16, 16, 3), 0.5)
    with pytest.raises(ValueError, match="num_exposures"):
        metrics.flip_hdr(ref, ref, start_exposure=0.0, stop_exposure=1.0, num_exposures=1)


def test_energy_ratio_of_a_black_reference_is_undefined_with_and_without_noise():
    black = np.zeros((8, 8, 3))
    plain = metrics.energy_ratio(black, np.full((8, 8, 3), 0.1))
    assert math.isinf(plain.value) and "no energy" in plain.parameters["undefined"]
    noisy = metrics.compute_all_with_noise(np.zeros((4, 8, 8, 3)), np.zeros((8, 8, 3)), names=["energy_ratio"])
    r = noisy["energy_ratio"]
    assert math.isnan(r.value) and "no energy" in r.parameters["undefined"]
    assert r.explained_by_noise is None  # no verdict on an undefined value
    # the other linear metrics of a black pair are defined: identical images, no error
    assert metrics.compute_all_with_noise(np.zeros((4, 8, 8, 3)), np.zeros((8, 8, 3)), names=["mse"])["mse"].value == 0.0
