"""The one place that chooses Mitsuba's variant.

``auto`` picks ``cuda_ad_rgb`` when a GPU is usable, else ``llvm_ad_rgb`` when a
libLLVM ≥ 17 is present and works, else ``scalar_rgb`` (with a warning).
LLVM 15 and 16 abort the whole process inside Dr.Jit's JIT, so every candidate
is probed in a subprocess before this process commits to it. Probe results are
cached per machine (keyed by the library versions and the libLLVM found).
"""

from __future__ import annotations

import glob
import hashlib
import json
import os
import re
import subprocess
import sys
import warnings
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

from ..errors import VariantError

__all__ = ["MIN_LLVM", "VARIANTS", "VariantChoice", "activate", "choose_variant", "find_libllvm", "prepare",
           "probe_variant", "versions"]

VARIANTS = ("cuda_ad_rgb", "llvm_ad_rgb", "scalar_rgb")
MIN_LLVM = 17
_LLVM_GLOBS = (
    "/usr/lib/x86_64-linux-gnu/libLLVM*.so*",
    "/usr/lib/aarch64-linux-gnu/libLLVM*.so*",
    "/usr/lib/llvm-*/lib/libLLVM*.so*",
    "/usr/lib64/libLLVM*.so*",
    "/usr/local/lib/libLLVM*.so*",
    "/opt/homebrew/opt/llvm/lib/libLLVM*.dylib",
)


@dataclass(frozen=True)
class VariantChoice:
    """The variant in use and why it was chosen."""

    name: str
    reason: str
    libllvm: str | None = None
    warnings: tuple[str, ...] = field(default=())


def _llvm_version(path: str) -> int | None:
    m = re.search(r"libLLVM[-.]?(\d+)", os.path.basename(path))
    if m:
        return int(m.group(1))
    # an unversioned libLLVM.so: the real file's name usually carries the version
    real = os.path.realpath(path)
    m = re.search(r"libLLVM[-.]?(\d+)", os.path.basename(real)) or re.search(r"llvm-(\d+)", real)
    return int(m.group(1)) if m else None


def find_libllvm(min_version: int = MIN_LLVM) -> tuple[str | None, list[tuple[int, str]]]:
    """The newest libLLVM ≥ ``min_version`` on this machine, and every one found.

    ``DRJIT_LIBLLVM_PATH``, when set, is taken as the user's choice.
    """
    found: dict[str, int] = {}
    for pattern in _LLVM_GLOBS:
        for p in glob.glob(pattern):
            v = _llvm_version(p)
            if v is not None and os.path.isfile(p):
                found.setdefault(os.path.realpath(p), v)
    all_found = sorted(((v, p) for p, v in found.items()), reverse=True)
    env = os.environ.get("DRJIT_LIBLLVM_PATH")
    if env:
        return env, all_found
    usable = [p for v, p in all_found if v >= min_version]
    return (usable[0] if usable else None), all_found


def _has_gpu() -> bool:
    return any(os.path.exists(p) for p in ("/dev/nvidia0", "/dev/nvidiactl")) or bool(glob.glob("/dev/nvidia[0-9]*"))


_PROBE = r"""
import sys, mitsuba as mi
mi.set_variant(sys.argv[1])
s = mi.load_dict({'type': 'scene', 'integrator': {'type': 'path'},
    'sensor': {'type': 'perspective', 'film': {'type': 'hdrfilm', 'width': 4, 'height': 4}},
    'e': {'type': 'constant'}, 's': {'type': 'sphere', 'center': [0, 0, 3]}})
import numpy as np
img = np.asarray(mi.render(s, spp=4))
assert np.isfinite(img).all()
print('ok')
"""


def _probe_env(libllvm: str | None) -> dict:
    env = dict(os.environ)
    if libllvm:
        env["DRJIT_LIBLLVM_PATH"] = libllvm
    return env


def _cache_path() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "lightgap" / "variant-probe.json"


def _cache_key(variant: str, libllvm: str | None) -> str:
    parts = [variant, sys.executable, _version("mitsuba"), _version("drjit"), str(libllvm)]
    if libllvm and os.path.exists(libllvm):
        st = os.stat(libllvm)
        parts += [str(st.st_size), str(int(st.st_mtime))]
    if variant.startswith("cuda"):
        parts.append(str(_has_gpu()))
    return hashlib.sha256("|".join(parts).encode()).hexdigest()[:24]


def probe_variant(variant: str, libllvm: str | None = None, *, timeout: float = 180.0,
                  use_cache: bool = True) -> tuple[bool, str]:
    """Whether ``variant`` renders in a fresh subprocess; (ok, detail)."""
    key = _cache_key(variant, libllvm)
    cache = _cache_path()
    data = {}
    if use_cache:
        try:
            data = json.loads(cache.read_text())
            if key in data:
                return bool(data[key][0]), str(data[key][1])
        except (OSError, ValueError, TypeError, KeyError, IndexError):
            data = {}
    try:
        r = subprocess.run([sys.executable, "-c", _PROBE, variant], env=_probe_env(libllvm),
                           capture_output=True, text=True, timeout=timeout)
        ok = r.returncode == 0 and "ok" in r.stdout
        detail = "works" if ok else (r.stderr.strip().splitlines() or [f"exit code {r.returncode}"])[-1][:300]
        if r.returncode < 0:
            detail = f"the process was killed by signal {-r.returncode} ({detail})"
    except subprocess.TimeoutExpired:
        ok, detail = False, f"the probe did not finish within {timeout:.0f} s"
    if use_cache:
        try:
            cache.parent.mkdir(parents=True, exist_ok=True)
            data[key] = [ok, detail]
            tmp = cache.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(json.dumps(data))
            os.replace(tmp, cache)
        except OSError:
            pass
    return ok, detail


def choose_variant(requested: str = "auto") -> VariantChoice:
    """Decide which Mitsuba variant to use (does not activate it).

    Parameters
    ----------
    requested : str
        ``"auto"`` or one of :data:`VARIANTS` (any variant Mitsuba was built with
        is accepted, e.g. ``llvm_ad_spectral``).

    Raises
    ------
    VariantError
        The requested variant is unknown to Mitsuba or does not work here.
    """
    import mitsuba as mi

    libllvm, found = find_libllvm()
    if requested != "auto":
        if requested not in mi.variants():
            raise VariantError(f"unknown variant {requested!r}; this Mitsuba has: {', '.join(mi.variants())}")
        lib = libllvm if requested.startswith("llvm") else None
        if requested.startswith("llvm") and lib is None:
            raise VariantError(_no_llvm_message(found))
        ok, detail = probe_variant(requested, lib) if not requested.startswith("scalar") else (True, "works")
        if not ok:
            raise VariantError(f"variant {requested!r} does not work on this machine: {detail}")
        return VariantChoice(requested, "requested", lib)
    notes: list[str] = []
    if _has_gpu() and "cuda_ad_rgb" in mi.variants():
        ok, detail = probe_variant("cuda_ad_rgb")
        if ok:
            return VariantChoice("cuda_ad_rgb", "a CUDA GPU is usable")
        notes.append(f"cuda_ad_rgb: {detail}")
    if libllvm is not None and "llvm_ad_rgb" in mi.variants():
        ok, detail = probe_variant("llvm_ad_rgb", libllvm)
        if ok:
            return VariantChoice("llvm_ad_rgb", f"libLLVM found at {libllvm}", libllvm, tuple(notes))
        notes.append(f"llvm_ad_rgb with {libllvm}: {detail}")
    else:
        notes.append(_no_llvm_message(found))
    msg = ("falling back to Mitsuba's scalar_rgb variant (much slower: Python BSDFs run ~130x slower there). "
           + " ".join(notes))
    warnings.warn(msg, RuntimeWarning, stacklevel=2)
    return VariantChoice("scalar_rgb", "no working GPU or libLLVM >= 17", None, tuple(notes) + (msg,))


def _no_llvm_message(found: list[tuple[int, str]]) -> str:
    have = ", ".join(f"LLVM {v} ({p})" for v, p in found) or "none"
    return (f"no libLLVM >= {MIN_LLVM} found (have: {have}); install one, e.g. on Debian/Ubuntu "
            "'apt-get install libllvm19', or set DRJIT_LIBLLVM_PATH")


def prepare(choice: VariantChoice) -> VariantChoice:
    """Make ``choice`` usable without making it current: point Dr.Jit at its libLLVM.

    Dr.Jit reads ``DRJIT_LIBLLVM_PATH`` when its LLVM backend starts, so it is set
    to the probed library before the first LLVM variant is used (a path the
    user set is left alone).
    """
    if choice.libllvm and "DRJIT_LIBLLVM_PATH" not in os.environ:
        os.environ["DRJIT_LIBLLVM_PATH"] = choice.libllvm
    return choice


def activate(requested: str = "auto") -> VariantChoice:
    """Choose a variant and make it Mitsuba's current one."""
    import mitsuba as mi

    choice = prepare(choose_variant(requested))
    mi.set_variant(choice.name)
    return choice


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "not installed"


def versions(choice: VariantChoice | None = None) -> dict[str, str]:
    """Every version that an output depends on, as strings (for EXR headers and JSON)."""
    import platform

    from .. import __version__

    out = {
        "lightgap": __version__,
        "python": platform.python_version(),
        "mitsuba": _version("mitsuba"),
        "drjit": _version("drjit"),
        "numpy": _version("numpy"),
        "OpenEXR": _version("OpenEXR"),
        "colour-science": _version("colour-science"),
        "scikit-image": _version("scikit-image"),
        "flip-evaluator": _version("flip-evaluator"),
        "platform": platform.platform(),
    }
    if choice is not None:
        out["variant"] = choice.name
        out["variant_reason"] = choice.reason
        if choice.libllvm:
            out["libllvm"] = choice.libllvm
    return out
