"""Variant selection: probed in a subprocess, so a broken libLLVM never takes this process down."""

from __future__ import annotations

import glob
import re

import pytest

from compare.mitsuba import variants
from compare.errors import VariantError


def _old_llvm():
    for p in sorted(glob.glob("/usr/lib/*/libLLVM-1[56].so*") + glob.glob("/usr/lib/llvm-1[56]/lib/libLLVM*.so*")):
        return p
    return None


@pytest.mark.skipif(_old_llvm() is None, reason="no libLLVM 15/16 on this machine to show the abort")
def test_probe_survives_an_llvm_that_aborts_the_jit():
    ok, detail = variants.probe_variant("llvm_ad_rgb", _old_llvm(), use_cache=False)
    assert not ok
    assert detail  # the reason is reported, and this process is still alive


def test_probe_reports_a_missing_library():
    ok, detail = variants.probe_variant("llvm_ad_rgb", "/nonexistent/libLLVM.so", use_cache=False)
    assert not ok and "LLVM" in detail


def test_find_libllvm_prefers_the_newest_usable(monkeypatch):
    monkeypatch.delenv("DRJIT_LIBLLVM_PATH", raising=False)
    best, found = variants.find_libllvm()
    versions = [v for v, _ in found]
    assert versions == sorted(versions, reverse=True)
    if best is not None:
        assert max(v for v, p in found if p == best) >= variants.MIN_LLVM


def test_unknown_variant_names_the_known_ones():
    with pytest.raises(VariantError, match="scalar_rgb"):
        variants.choose_variant("llvm_ad_rainbow")


def test_auto_choice_is_recorded_with_versions(variant_choice):
    v = variants.versions(variant_choice)
    assert v["variant"] == variant_choice.name
    assert re.match(r"\d+\.\d+", v["mitsuba"])
    assert v["lightgap"]
