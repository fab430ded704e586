"""How many worker threads lightgap's number crunching may use: ``LIGHTGAP_THREADS`` or the CPUs available.

The policy lives here, apart from the metrics, so that a process that only
needs the number (the batch's parent, sharing the CPUs among its worker
processes) imports nothing heavy: this module imports only :mod:`os`.  The
metrics' threads (:mod:`compare.metrics._parallel`) read it on every call,
so a change of the variable takes effect at once.
"""

from __future__ import annotations

import os

__all__ = ["THREADS_VARIABLE", "thread_count"]

#: Environment variable that sets the number of metric threads (a positive integer).
THREADS_VARIABLE = "LIGHTGAP_THREADS"


def thread_count() -> int:
    """Threads the metrics use: ``LIGHTGAP_THREADS`` if set, else the CPUs available to this process.

    The CPUs available are those of the process's affinity mask
    (``os.sched_getaffinity``, Linux), else ``os.cpu_count()``; at least 1.

    Returns
    -------
    int
        A positive thread count.

    Raises
    ------
    ValueError
        ``LIGHTGAP_THREADS`` is set to something other than a positive integer.
    """
    value = os.environ.get(THREADS_VARIABLE, "").strip()
    if value:
        try:
            count = int(value)
        except ValueError:
            count = 0
        if count < 1:
            raise ValueError(f"{THREADS_VARIABLE} must be a positive integer, got {value!r}")
        return count
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)
