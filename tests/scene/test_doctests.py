"""The examples in the docstrings of compare.scene's modules run and give what they show."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import compare.scene

MODULES = ["compare.scene"] + [f"compare.scene.{m.name}" for m in pkgutil.iter_modules(compare.scene.__path__)]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples of {name} failed (see the output)"
