"""Worker threads for the metrics.

NumPy's ufuncs and reductions, SciPy's filters and scikit-image's SSIM release
the GIL while they loop over arrays, so the metrics split their work over
threads: per-pixel conversions and colour differences by blocks of pixels
(each block's temporaries then stay in cache, which is faster even on one
thread), SSIM by channel, the jackknife by block.  FLIP is not run here: it
uses its own OpenMP threads.

The number of threads is :func:`compare.threads.thread_count`: the number of
CPUs this process may run on, or ``LIGHTGAP_THREADS`` when set (the batch sets
it for its worker processes so that ``--jobs`` processes share the machine
instead of oversubscribing it).
With one thread everything runs in the calling thread, in the same order.
A task that itself asks for parallel work runs that work itself, and the
workers that fall idle help it (caller-runs sharing: nested calls never wait
on the pool they occupy); a forked child process starts a pool of its own.
"""

from __future__ import annotations

import functools
import os
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

from ..threads import THREADS_VARIABLE, thread_count

__all__ = ["BLOCK_PIXELS", "THREADS_VARIABLE", "blocks", "for_blocks", "run", "thread_count"]

T = TypeVar("T")

#: Pixels per block of a blockwise computation: 65536 pixels × 3 channels × 8 bytes = 1.5 MiB per float64
#: layer (measured on 512² images: 16384 and 262144 are both slower for the colour conversions).
BLOCK_PIXELS = 65536

_lock = threading.Lock()
_executor: ThreadPoolExecutor | None = None
_executor_threads = 0
_inside = threading.local()


def _pool(threads: int) -> ThreadPoolExecutor:
    global _executor, _executor_threads
    with _lock:
        if _executor is None or _executor_threads != threads:
            if _executor is not None:
                _executor.shutdown(wait=False)
            _executor = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="lightgap-metrics",
                                           initializer=_mark_worker)
            _executor_threads = threads
        return _executor


def _mark_worker() -> None:
    _inside.worker = True


def _forget_pool_after_fork() -> None:
    """A forked child has none of the parent's threads: it must not wait on the parent's pool."""
    global _executor, _executor_threads, _lock, _blas_controller
    _executor, _executor_threads, _lock, _blas_controller = None, 0, threading.Lock(), None


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool_after_fork)


_blas_controller = None


def _one_blas_thread():
    """A context in which BLAS (OpenBLAS, MKL…) runs single-threaded (threadpoolctl).

    Our threads already use the cores; a multi-threaded BLAS called from each of
    them oversubscribes the machine, and OpenBLAS's spinning threads then slow
    everything down, FLIP's OpenMP threads included (measured: the blockwise
    decomposition 1.5× slower on 2 cores).
    """
    global _blas_controller
    from threadpoolctl import ThreadpoolController

    with _lock:
        if _blas_controller is None:
            _blas_controller = ThreadpoolController()
        controller = _blas_controller
    return controller.limit(limits=1, user_api="blas")


def run(tasks: Sequence[Callable[[], T]]) -> list[T]:
    """Run independent callables, on the worker threads when there are several; results in order.

    The first exception raised by a task is raised here (after every task has
    finished, so that none still writes into shared outputs).  Called from a
    worker (nested work), the worker runs the tasks itself, and the other
    workers take some of them if they fall idle (see :func:`_share`).
    """
    tasks = list(tasks)
    if getattr(_inside, "worker", False):
        return _share(tasks) if len(tasks) > 1 and thread_count() > 1 else [task() for task in tasks]
    if len(tasks) <= 1 or thread_count() == 1:
        with _one_blas_thread():
            return [task() for task in tasks]
    with _one_blas_thread():
        futures = [_pool(thread_count()).submit(task) for task in tasks]
        errors = [f.exception() for f in futures]
    for error in errors:
        if error is not None:
            raise error
    return [f.result() for f in futures]


def _share(tasks: list[Callable[[], T]]) -> list[T]:
    """Nested work: the calling worker runs the tasks in order; idle workers may take the next ones.

    Helpers are queued behind the work already waiting for the pool, so they
    only start on a worker that has nothing else to do, and one that starts
    after every task was taken returns at once.  The caller waits only for
    tasks a running helper has taken: it never waits on the pool it occupies.
    Results do not depend on which thread ran a task.
    """
    n = len(tasks)
    results: list = [None] * n
    errors: list = [None] * n
    state = {"next": 0, "finished": 0}
    condition = threading.Condition()

    def work() -> None:
        while True:
            with condition:
                i = state["next"]
                if i >= n:
                    return
                state["next"] = i + 1
            try:
                results[i] = tasks[i]()
            except BaseException as error:  # raised by the caller, in task order
                errors[i] = error
            with condition:
                state["finished"] += 1
                condition.notify_all()

    pool = _pool(thread_count())
    for _ in range(min(thread_count(), n) - 1):
        pool.submit(work)
    work()
    with condition:
        condition.wait_for(lambda: state["finished"] == n)
    for error in errors:
        if error is not None:
            raise error
    return results


def blocks(count: int, size: int | None = None) -> list[slice]:
    """Consecutive slices of at most ``size`` items (default :data:`BLOCK_PIXELS`) covering ``range(count)``."""
    size = size or BLOCK_PIXELS
    return [slice(start, min(start + size, count)) for start in range(0, count, size)]


def _each(function: Callable[[slice], T], group: list[slice]) -> list[T]:
    """``function(block)`` for every block of ``group``, in order (one thread's share of :func:`for_blocks`)."""
    return [function(b) for b in group]


def for_blocks(function: Callable[[slice], T], count: int, size: int | None = None) -> list[T]:
    """``function(block)`` for every block of ``range(count)`` (see :func:`blocks`), threads sharing the blocks.

    ``function`` typically reads its inputs and writes its outputs at the
    block's slice of preallocated arrays, so blocks never overlap.
    """
    parts = blocks(count, size)
    if len(parts) <= 1 or thread_count() == 1:
        return run([lambda: [function(b) for b in parts]])[0]
    if getattr(_inside, "worker", False):  # nested: block by block, idle workers helping
        return run([functools.partial(function, b) for b in parts])
    threads = min(thread_count(), len(parts))
    # Each thread takes every threads-th block: blocks of one thread are evenly spread over the image.
    groups = [parts[i::threads] for i in range(threads)]
    results = run([functools.partial(_each, function, group) for group in groups])
    ordered: list = [None] * len(parts)
    for i, group in enumerate(results):
        ordered[i::threads] = group
    return ordered
