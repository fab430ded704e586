"""The fake renderers of fake_backend.py, with a native-style crash on demand (for the isolation tests).

Environment
-----------
LIGHTGAP_CRASH : ``NAME:HOW`` — while rendering the scene NAME's reference, the worker process
    ``abort`` (SIGABRT, as a C++ ``terminate()``), ``kill`` (SIGKILL, as the out-of-memory killer),
    ``exit`` (``os._exit(255)``, as flip-evaluator's ``exit(-1)``) or ``raise`` (a Python exception).
    Several, comma-separated.
"""

from __future__ import annotations

import os
import signal
import sys

from fake_backend import FakeBackend


class CrashBackend(FakeBackend):
    name = "fake"  # the same cache keys as the fake backend

    def render_reference(self, scene, *, target_error=None):
        for item in filter(None, os.environ.get("LIGHTGAP_CRASH", "").split(",")):
            name, _, how = item.partition(":")
            if name != scene.name:
                continue
            print(f"crash_backend: {how} while rendering {name}", file=sys.stderr, flush=True)
            if how == "abort":
                os.abort()
            if how == "kill":
                os.kill(os.getpid(), signal.SIGKILL)
            if how == "exit":
                os._exit(255)
            raise RuntimeError(f"crash_backend: a Python error in {name}")
        return super().render_reference(scene, target_error=target_error)
