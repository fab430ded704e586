"""compare.jsonable.plain: the one converter to plain JSON values (NaN kept, or None with finite=True)."""

from __future__ import annotations

import json
import math

import numpy as np

from compare.jsonable import plain
from compare.metrics import Estimate


class _WithDict:
    def to_dict(self):
        return {"a": np.float32(0.5), 1: (np.int64(2), float("inf"))}


def test_plain_turns_numpy_and_containers_into_python_values():
    value = {1: np.array([[1.0, 2.0]]), "t": (np.int64(3), np.bool_(True)), "s": np.str_("x"), "n": None}
    out = plain(value)
    assert out == {"1": [[1.0, 2.0]], "t": [3, True], "s": "x", "n": None}
    assert type(out["t"][0]) is int and type(out["t"][1]) is bool and type(out["s"]) is str


def test_non_finite_floats_are_kept_or_become_none():
    value = {"nan": float("nan"), "inf": np.float64(np.inf), "list": [np.array([-np.inf, 1.0])]}
    kept = plain(value)
    assert math.isnan(kept["nan"]) and kept["inf"] == math.inf and kept["list"] == [[-math.inf, 1.0]]
    strict = plain(value, finite=True)
    assert strict == {"nan": None, "inf": None, "list": [[None, 1.0]]}
    json.dumps(strict, allow_nan=False)


def test_objects_go_through_to_dict_and_others_become_text():
    assert plain(_WithDict(), finite=True) == {"a": 0.5, "1": [2, None]}
    assert plain({"e": Estimate(1.0, 0.5, 1.5, 0.25, 0.95, "jackknife")})["e"]["explained_by_noise"] is False
    assert plain(object).startswith("<class")


def test_the_input_is_not_modified():
    value = {"x": [1.0, float("nan")]}
    plain(value, finite=True)
    assert math.isnan(value["x"][1])
