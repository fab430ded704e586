"""The metric threads: results in order, errors raised, nested work serial, the thread count from the environment."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from compare import metrics
from compare.metrics import _parallel, gap, noise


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


def test_bad_thread_count_is_refused_naming_the_variable(monkeypatch):
    monkeypatch.setenv(_parallel.THREADS_VARIABLE, "zero")
    with pytest.raises(ValueError, match="LIGHTGAP_THREADS"):
        _parallel.thread_count()
    monkeypatch.setenv(_parallel.THREADS_VARIABLE, "0")
    with pytest.raises(ValueError, match="positive integer"):
        _parallel.thread_count()


def test_metrics_do_not_depend_on_the_number_of_threads(monkeypatch, sims):
    """Blocks and tasks only split the work: one thread and three give the same numbers."""
    scene = sims.sphere_above_plane(size=70, passes=4)  # 4900 pixels: several blocks of the display sweeps
    scene.pop("shadow")
    ref, test = scene["global_passes"].mean(axis=0), scene["local"]
    results = {}
    for threads in ("1", "3"):
        monkeypatch.setenv(_parallel.THREADS_VARIABLE, threads)
        monkeypatch.setattr(_parallel, "BLOCK_PIXELS", 512)
        monkeypatch.setattr(gap, "_BLOCK_PIXELS", 700)
        monkeypatch.setattr(noise, "_BLOCK_PIXELS", 600)
        values = {k: r.value for k, r in metrics.compute_all(ref, test, peak=2.0).items()}
        values.update({f"noise.{k}": r.ci_high for k, r in
                       metrics.compute_all_with_noise(scene["global_passes"], test).items()})
        d = metrics.decompose(**scene)
        values.update({c.name: c.energy_fraction.ci_low for c in d.components()})
        results[threads] = values
    for k, v in results["1"].items():
        assert results["3"][k] == pytest.approx(v, rel=1e-12, abs=1e-15), k
    assert np.isfinite(list(results["1"].values())).all()


def test_blockwise_sums_do_not_depend_on_the_block_size(monkeypatch, sims):
    """One block or many: the sweeps give the same decomposition and intervals (to float64 rounding)."""
    scene = sims.sphere_above_plane(size=40, passes=5)
    scene.pop("shadow")
    rho = np.where((scene["object_id"] > 0)[..., None], 0.4, 0.0) * np.ones(3)
    out = []
    for size in (1 << 20, 97):
        monkeypatch.setattr(gap, "_BLOCK_PIXELS", size)
        monkeypatch.setattr(noise, "_BLOCK_PIXELS", size)
        d = metrics.decompose(**scene, ambient_reflectance=rho)
        n = metrics.compute_all_with_noise(scene["global_passes"], scene["local"])
        out.append([x for c in d.components() for x in (c.energy_fraction.value, c.energy_fraction.standard_error,
                                                         c.relmse_share, c.relmse_share_interval.standard_error)]
                   + [x for r in n.values() for x in (r.value, r.ci_low, r.ci_high)])
    np.testing.assert_allclose(out[1], out[0], rtol=1e-10, atol=1e-15)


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
