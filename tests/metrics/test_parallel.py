"""The metric threads: results in order, errors raised, nested work serial; results independent of the threads."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from compare import metrics
from compare.metrics import _gap_sweep, _noise_sweep, _parallel


def test_blocks_cover_the_range_once_in_order():
    parts = _parallel.blocks(10, 4)
    assert parts == [slice(0, 4), slice(4, 8), slice(8, 10)]
    assert _parallel.blocks(0, 4) == []


@pytest.mark.parametrize("threads", ["1", "2", "3"])
def test_for_blocks_returns_every_blocks_result_in_order(monkeypatch, threads):
    monkeypatch.setenv(_parallel.THREADS_VARIABLE, threads)
    seen = set()
    out = _parallel.for_blocks(lambda b: (seen.add(threading.get_ident()), b.start)[1], 100, 7)
    assert out == list(range(0, 100, 7))
    assert len(seen) <= int(threads)


def test_the_first_error_of_a_task_is_raised_after_all_tasks_ran(monkeypatch):
    monkeypatch.setenv(_parallel.THREADS_VARIABLE, "2")
    done = []

    def fail():
        raise KeyError("boom")

    with pytest.raises(KeyError, match="boom"):
        _parallel.run([lambda: done.append(1), fail, lambda: done.append(3)])
    assert sorted(done) == [1, 3]


def _within(seconds, function):
    """function() in a thread, its result, or a failure if it has not returned after ``seconds`` (a hang)."""
    out = {}

    def target():
        try:
            out["result"] = function()
        except BaseException as error:
            out["error"] = error

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), "nested parallel work hung"
    if "error" in out:
        raise out["error"]
    return out["result"]


def test_nested_parallel_work_never_waits_on_the_busy_pool(monkeypatch):
    """Every worker busy with a task that asks for parallel work itself: it runs that work, nothing hangs."""
    monkeypatch.setenv(_parallel.THREADS_VARIABLE, "2")

    def outer(k):
        return _parallel.for_blocks(lambda b: (time.sleep(0.001), (k, b.start))[1], 50, 5)

    inner = _within(20, lambda: _parallel.run([lambda k=k: outer(k) for k in range(4)]))
    assert inner == [[(k, s) for s in range(0, 50, 5)] for k in range(4)]


def test_an_idle_worker_helps_with_the_nested_work_of_another(monkeypatch):
    """A long task with nested blocks beside a short one: the worker that finished the short one takes
    some of the long one's blocks, so the long task's blocks ran on two threads, still in order."""
    monkeypatch.setenv(_parallel.THREADS_VARIABLE, "2")

    def long_task():
        return _parallel.for_blocks(lambda b: (time.sleep(0.01), (threading.get_ident(), b.start))[1], 40, 2)

    blocks, _ = _within(20, lambda: _parallel.run([long_task, lambda: None]))
    assert [start for _, start in blocks] == list(range(0, 40, 2))
    assert len({ident for ident, _ in blocks}) == 2


def test_the_first_error_of_nested_work_is_raised_after_all_of_it_ran(monkeypatch):
    monkeypatch.setenv(_parallel.THREADS_VARIABLE, "2")
    done = []

    def block(b):
        time.sleep(0.001)
        if b.start in (6, 12):
            raise KeyError(f"block {b.start}")
        done.append(b.start)

    with pytest.raises(KeyError, match="block 6"):
        _within(20, lambda: _parallel.run([lambda: _parallel.for_blocks(block, 30, 2), lambda: None]))
    assert sorted(done) == [s for s in range(0, 30, 2) if s not in (6, 12)]


# --------------------------------------------------------------------------- rounding bounds
#
# Splitting the work differently (more blocks, other threads) changes only the order in which float64
# sums are added, and which SIMD lanes of a BLAS kernel take which terms.  A sum of N terms rounds by at
# most γ_N = N·u/(1 − N·u) times Σ|term| (Higham, Accuracy and Stability, §4.2), in any order; two
# orders differ by at most twice that.  Each result below is compared within 2·γ_N times the
# magnitude M of the terms its sums add (in the result's own units), times the amplification A of the
# interval arithmetic after the sums: the jackknife's standard error √((r − 1)/r Σ (x_i − x̄)²) of r
# replicates moves by at most 2√(r − 1)·δ when each replicate moves by δ, and a bound value ± t·SE by
# (1 + 2t√(r − 1))·δ.

U64 = float(np.finfo(np.float64).eps) / 2.0


def gamma(n: int) -> float:
    return n * U64 / (1.0 - n * U64)


def amplification(passes: int) -> dict:
    """A of a value, a jackknife standard error and an interval bound (delete-one over ``passes``)."""
    from scipy.special import stdtrit

    t = float(stdtrit(passes - 1, 0.975))
    return {"value": 1.0, "se": 2.0 * np.sqrt(passes - 1), "bound": 1.0 + 2.0 * t * np.sqrt(passes - 1)}


def decomposition_magnitudes(scene: dict, d, rho=None) -> dict:
    """M of each component's energy fraction and relMSE share (see above), from the inputs' magnitudes.

    Energy fraction: the numerators are differences of Σ Y of Ḡ, D̄, L, Lv and c·ρ, divided by Σ Y(Ḡ).
    Share: (Σ w C T − α·Σ w s²) / (Σ w T² − Σ w s²), w = 1/(Ḡ² + ε), s the standard error of Ḡ;
    its terms have magnitudes Σ w |C||T| + |share|·Σ w T² + (1 + |share|)·Σ w s², over the denominator.
    """
    from compare.metrics.display import luminance
    from compare.metrics.images import DEFAULT_EPSILON

    G, se = d.reference, d.reference_standard_error
    images = [G, scene["direct_passes"].mean(axis=0), scene["local"], scene["local_shadowed"]]
    if rho is not None:
        images.append(np.abs(d.ambient_fit.radiance) * rho)
    energy = sum(float(luminance(np.abs(x)).sum()) for x in images) / float(luminance(G).sum())
    w = 1.0 / (G * G + DEFAULT_EPSILON)
    T = d.total.image.astype(np.float64)
    tt, bias = float((w * T * T).sum()), float((w * se * se).sum())
    denominator = tt - bias
    out = {}
    for c in d.components():
        share = abs(c.relmse_share)
        terms = float((w * np.abs(c.image) * np.abs(T)).sum()) + share * tt + (1.0 + share) * bias
        out[c.name] = {"energy": energy, "share": terms / denominator}
    return out


def noise_magnitudes(passes, test, names=None) -> dict:
    """M of each noise-aware metric: its uncorrected terms plus the noise correction it subtracts.

    RMSE = √MSE moves by δ/(2·RMSE); the energy ratio, a ratio of two sums, by 2·ratio (relative γ each).
    """
    corrected = metrics.compute_all_with_noise(passes, test, names=names)
    raw = metrics.compute_all_with_noise(passes, test, names=names, noise_corrected=False)
    out = {}
    for name, r in corrected.items():
        out[name] = abs(raw[name].value) + abs(raw[name].value - r.value)
    if "rmse" in out:
        mse_raw = raw["rmse"].value ** 2
        out["rmse"] = (mse_raw + abs(mse_raw - corrected["rmse"].value ** 2)) / (2.0 * corrected["rmse"].value)
    if "energy_ratio" in out:
        out["energy_ratio"] = 2.0 * abs(corrected["energy_ratio"].value)
    return out


def assert_within_rounding(got: dict, expected: dict, bounds: dict) -> None:
    """Every ``got[k]`` within ``bounds[k]`` of ``expected[k]``, naming both numbers and the bound."""
    bad = {k: (got[k], expected[k], bounds[k]) for k in expected if not abs(got[k] - expected[k]) <= bounds[k]}
    assert not bad, "\n".join(f"{k}: {a!r} vs {b!r} (bound {t:.3g})" for k, (a, b, t) in bad.items())


def test_metrics_do_not_depend_on_the_number_of_threads(monkeypatch, sims):
    """Blocks and tasks only split the work: one thread and three give the same numbers, within the
    rounding of the sums' order (:func:`gamma`; BLAS runs single-threaded in both, so in practice they
    are bit-identical).  The display metrics are means of per-pixel terms of magnitude ≤ max(|value|, 1)
    (SSIM's within [−1, 1]; PSNR moves by (10/ln 10)·δ(MSE)/MSE ≤ its value)."""
    scene = sims.sphere_above_plane(size=70, passes=4)  # 4900 pixels: several blocks of the display sweeps
    scene.pop("shadow")
    ref, test = scene["global_passes"].mean(axis=0), scene["local"]
    results = {}
    for threads in ("1", "3"):
        monkeypatch.setenv(_parallel.THREADS_VARIABLE, threads)
        monkeypatch.setattr(_parallel, "BLOCK_PIXELS", 512)
        monkeypatch.setattr(_gap_sweep, "_BLOCK_PIXELS", 700)
        monkeypatch.setattr(_noise_sweep, "_BLOCK_PIXELS", 600)
        values = {k: r.value for k, r in metrics.compute_all(ref, test, peak=2.0).items()}
        values.update({f"noise.{k}": r.ci_high for k, r in
                       metrics.compute_all_with_noise(scene["global_passes"], test).items()})
        d = metrics.decompose(**scene)
        values.update({c.name: c.energy_fraction.ci_low for c in d.components()})
        results[threads] = values
    n, amp = 3 * ref.shape[0] * ref.shape[1], amplification(4)
    bound = {k: 2 * gamma(n) * max(abs(v), 1.0) for k, v in results["1"].items()}
    bound.update({f"noise.{k}": 2 * gamma(n) * m * amp["bound"]
                  for k, m in noise_magnitudes(scene["global_passes"], test).items()})
    bound.update({k: 2 * gamma(n) * m["energy"] * amp["bound"] for k, m in decomposition_magnitudes(scene, d).items()})
    assert_within_rounding(results["3"], results["1"], bound)
    assert np.isfinite(list(results["1"].values())).all()


def test_blockwise_sums_do_not_depend_on_the_block_size(monkeypatch, sims):
    """One block or many: the sweeps give the same decomposition and intervals, within the rounding of the
    sums' order (see above: the ambient fit's residual is 0 up to that rounding, so only an absolute bound
    scaled to the sums' terms can compare it)."""
    scene = sims.sphere_above_plane(size=40, passes=5)
    scene.pop("shadow")
    rho = np.where((scene["object_id"] > 0)[..., None], 0.4, 0.0) * np.ones(3)
    out = []
    for size in (1 << 20, 97):
        monkeypatch.setattr(_gap_sweep, "_BLOCK_PIXELS", size)
        monkeypatch.setattr(_noise_sweep, "_BLOCK_PIXELS", size)
        d = metrics.decompose(**scene, ambient_reflectance=rho)
        n = metrics.compute_all_with_noise(scene["global_passes"], scene["local"])
        values = {}
        for c in d.components():
            values.update({(c.name, "energy"): c.energy_fraction.value,
                           (c.name, "energy_se"): c.energy_fraction.standard_error,
                           (c.name, "share"): c.relmse_share,
                           (c.name, "share_se"): c.relmse_share_interval.standard_error})
        for k, r in n.items():
            values.update({(k, "value"): r.value, (k, "ci_low"): r.ci_low, (k, "ci_high"): r.ci_high})
        out.append(values)
    g, amp = 2 * gamma(3 * 40 * 40), amplification(5)
    bound = {}
    for name, m in decomposition_magnitudes(scene, d, rho).items():
        bound.update({(name, "energy"): g * m["energy"], (name, "energy_se"): g * m["energy"] * amp["se"],
                      (name, "share"): g * m["share"], (name, "share_se"): g * m["share"] * amp["se"]})
    for name, m in noise_magnitudes(scene["global_passes"], scene["local"]).items():
        bound.update({(name, "value"): g * m, (name, "ci_low"): g * m * amp["bound"],
                      (name, "ci_high"): g * m * amp["bound"]})
    assert_within_rounding(out[1], out[0], bound)


def test_a_forked_child_process_gets_a_pool_of_its_own(monkeypatch, sims):
    """The parent's worker threads do not exist in a forked child: metrics there must still finish."""
    import multiprocessing as mp

    monkeypatch.setenv(_parallel.THREADS_VARIABLE, "2")
    scene = sims.sphere_above_plane(size=40, passes=4)
    ref, test = scene["global_passes"].mean(axis=0), scene["local"]
    expected = metrics.compute_all(ref, test, names=["relmse", "delta_e_2000"])  # the pool now exists here
    ctx = mp.get_context("fork")
    with ctx.Pool(1) as pool:
        got = pool.apply_async(_child_metrics, (ref, test)).get(timeout=30)
    assert got == pytest.approx([expected["relmse"].value, expected["delta_e_2000"].value], rel=1e-12)


def _child_metrics(ref, test):
    r = metrics.compute_all(ref, test, names=["relmse", "delta_e_2000"])
    return [r["relmse"].value, r["delta_e_2000"].value]
