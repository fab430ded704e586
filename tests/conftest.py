"""Shared fixtures: one Mitsuba variant for the whole session, chosen by compare.mitsuba.variants.

What the suite needs
--------------------
Two things the tests need come from the system, not from ``.venv``: Debian's ``chromium`` (the
browser tests of the report) and a libLLVM ≥ 17 (Mitsuba's LLVM variant; on ``scalar_rgb`` the χ²,
weight = eval/pdf and vectorised-sampling tests cannot run).  ``tools/bootstrap.sh test`` installs
both where it can.  A session whose collected tests need one that is missing stops at once with a
message saying what is missing and how to get it, instead of skipping those tests and passing.

A deliberately reduced run names what it may go without::

    LIGHTGAP_ALLOW_MISSING=chromium,llvm   (any of: chromium, llvm; or "all")
    LIGHTGAP_REDUCED=1                     (the same as LIGHTGAP_ALLOW_MISSING=all)

e.g. ``make test LIGHTGAP_REDUCED=1``; the tests that need what is missing then skip, and the summary
says the run was reduced.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"

#: The headless browser of the report's browser tests (Debian's chromium package).
CHROMIUM = Path("/usr/bin/chromium")

#: What a reduced run may go without (LIGHTGAP_ALLOW_MISSING).
OPTIONAL = ("chromium", "llvm")

_HOW = {
    "chromium": f"no {CHROMIUM}: the browser tests of the report need Debian's chromium "
                "(apt-get install chromium; tools/bootstrap.sh test installs it when run as root)",
    "llvm": "the session's Mitsuba variant is {variant!r}, not a JIT one: the χ², eval/pdf and vectorised "
            "sampling tests need Mitsuba's LLVM variant and a libLLVM >= 17 (apt-get install libllvm19; "
            "tools/bootstrap.sh test installs it when run as root) (the variant was chosen because: {reason})",
}


def allowed_missing() -> set[str]:
    """What this session may go without: LIGHTGAP_ALLOW_MISSING (a comma list), LIGHTGAP_REDUCED=1 (all)."""
    out: set[str] = set()
    if os.environ.get("LIGHTGAP_REDUCED", "").strip() not in ("", "0"):
        out.update(OPTIONAL)
    for word in os.environ.get("LIGHTGAP_ALLOW_MISSING", "").replace(" ", "").split(","):
        if not word:
            continue
        if word == "all":
            out.update(OPTIONAL)
        elif word in OPTIONAL:
            out.add(word)
        else:
            raise pytest.UsageError(f"LIGHTGAP_ALLOW_MISSING: unknown name {word!r}; "
                                    f"expected a comma list of {', '.join(OPTIONAL)} (or 'all')")
    return out


def _session_variant(config):
    """The session's variant choice, made once (the ``variant_choice`` fixture returns the same)."""
    choice = getattr(config, "_lightgap_variant", None)
    if choice is None:
        from compare.mitsuba import variants

        choice = variants.activate(os.environ.get("LIGHTGAP_VARIANT", "auto"))
        config._lightgap_variant = choice
    return choice


def pytest_collection_modifyitems(session, config, items):
    """Stop the session when its tests need chromium or a JIT variant that this machine lacks (see above)."""
    allowed = allowed_missing()
    needs_browser = any("browser" in item.fixturenames for item in items)
    needs_mitsuba = any({"mi", "variant_choice"} & set(item.fixturenames) for item in items)
    missing: dict[str, str] = {}
    if needs_browser and not CHROMIUM.exists():
        missing["chromium"] = _HOW["chromium"]
    if needs_mitsuba:
        choice = _session_variant(config)
        if not choice.name.startswith(("llvm_", "cuda_")):
            missing["llvm"] = _HOW["llvm"].format(variant=choice.name, reason=choice.reason)
    config._lightgap_reduced = {k: v for k, v in missing.items() if k in allowed}
    refused = {k: v for k, v in missing.items() if k not in allowed}
    if refused:
        names = ",".join(refused)
        raise pytest.UsageError(
            "this machine lacks what the test suite needs, so some tests would be skipped:\n"
            + "".join(f"  - {k}: {v}\n" for k, v in refused.items())
            + f"Install it (make test runs tools/bootstrap.sh, which tries to), or run a deliberately reduced "
              f"suite: make test LIGHTGAP_ALLOW_MISSING={names} (or LIGHTGAP_REDUCED=1).")


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    reduced = getattr(config, "_lightgap_reduced", None)
    if reduced:
        terminalreporter.write_sep("=", "REDUCED RUN (LIGHTGAP_ALLOW_MISSING): the tests that need these skipped",
                                   yellow=True)
        for k, v in reduced.items():
            terminalreporter.write_line(f"  - {k}: {v}")


@pytest.fixture(scope="session")
def variant_choice(pytestconfig):
    return _session_variant(pytestconfig)


@pytest.fixture(scope="session")
def mi(variant_choice):
    """The ``mitsuba`` module with the session's variant set (LLVM where it works)."""
    import mitsuba

    mitsuba.set_variant(variant_choice.name)
    return mitsuba


@pytest.fixture
def scenes_dir() -> Path:
    return SCENES
