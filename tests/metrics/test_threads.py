"""compare.threads: the thread-count policy, importable without the metrics' heavy dependencies."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from compare import threads
from compare.metrics import _parallel


def test_bad_thread_count_is_refused_naming_the_variable(monkeypatch):
    monkeypatch.setenv(threads.THREADS_VARIABLE, "zero")
    with pytest.raises(ValueError, match="LIGHTGAP_THREADS"):
        threads.thread_count()
    monkeypatch.setenv(threads.THREADS_VARIABLE, "0")
    with pytest.raises(ValueError, match="positive integer"):
        threads.thread_count()


def test_thread_count_is_the_variable_or_the_cpus_available(monkeypatch):
    monkeypatch.setenv(threads.THREADS_VARIABLE, " 3 ")
    assert threads.thread_count() == 3
    monkeypatch.delenv(threads.THREADS_VARIABLE)
    expected = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    assert threads.thread_count() == max(1, expected or 1)


def test_the_metric_threads_use_the_policy(monkeypatch):
    monkeypatch.setenv(threads.THREADS_VARIABLE, "2")
    assert _parallel.thread_count is threads.thread_count
    assert _parallel.THREADS_VARIABLE == threads.THREADS_VARIABLE


def test_importing_the_policy_imports_nothing_heavy():
    """The batch's parent process asks for the thread count without loading numpy or colour-science."""
    code = ("import sys; import compare.threads as t; t.thread_count(); "
            "heavy = [m for m in ('numpy', 'colour', 'scipy', 'compare.metrics') if m in sys.modules]; "
            "print(','.join(heavy))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
    assert out.stdout.strip() == ""
