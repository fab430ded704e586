"""decompose(object_groups=…): energy fractions over named unions of objects, with their intervals; without the
option the decomposition is exactly as before."""

from __future__ import annotations

import json

import numpy as np
import pytest

from compare import metrics


def _three_objects(sims, seed=3):
    scene = sims.sphere_above_plane(size=24, seed=seed)
    scene.pop("shadow")
    ids = np.asarray(scene["object_id"]).copy()
    ids[:, :6][ids[:, :6] == 1] = 3  # a third object: the left of the plane
    scene["object_id"] = ids
    scene["object_names"] = {1: "plane", 2: "sphere", 3: "left"}
    return scene


def test_without_groups_the_decomposition_is_unchanged(sims):
    scene = _three_objects(sims)
    plain = metrics.decompose(**scene).to_dict()
    grouped = metrics.decompose(**scene, object_groups={"two": [1, 3]}).to_dict()
    assert "per_group" not in plain
    extra = grouped.pop("per_group")
    assert json.dumps(grouped, sort_keys=True) == json.dumps(plain, sort_keys=True)  # every other value identical
    assert extra["two"]["objects"] == [1, 3]


def test_a_group_of_one_object_is_that_objects_fraction(sims):
    scene = _three_objects(sims)
    d = metrics.decompose(**scene, object_groups={"only sphere": [2]})
    for c in d.parts:
        assert c.per_group["only sphere"] == c.per_object["sphere"], c.name
    assert d.groups["only sphere"].pixels == d.objects["sphere"].pixels
    assert d.groups["only sphere"].energy_share == pytest.approx(d.objects["sphere"].energy_share, rel=1e-12)


def test_a_group_is_the_ratio_of_its_objects_sums_with_an_interval(sims):
    scene = _three_objects(sims)
    d = metrics.decompose(**scene, object_groups={"plane": [1, 3, 99]})  # 99 is not in the image: ignored
    ids = scene["object_id"]
    mask = np.isin(ids, [1, 3])
    w = metrics.LUMINANCE_WEIGHTS
    G = np.mean(scene["global_passes"], axis=0) @ w
    L = np.asarray(scene["local"]) @ w
    expected = (G[mask].sum() - L[mask].sum()) / G[mask].sum()
    est = d.total.per_group["plane"]
    assert est.value == pytest.approx(expected, rel=1e-10)
    assert est.ci_low < est.value < est.ci_high and est.standard_error > 0
    info = d.groups["plane"]
    assert info.objects == (1, 3) and info.pixels == int(mask.sum())
    assert info.energy_share == pytest.approx(G[mask].sum() / G.sum(), rel=1e-10)
    # the group lies between its objects' fractions (a weighted mean of them)
    a, b = d.total.per_object["plane"].value, d.total.per_object["left"].value
    assert min(a, b) - 1e-12 <= est.value <= max(a, b) + 1e-12
    entry = d.to_dict()["per_group"]["plane"]
    assert entry["gap.total"]["value"] == est.value and entry["pixels"] == info.pixels


def test_groups_need_object_ids_and_valid_names(sims):
    scene = _three_objects(sims)
    ids, names = scene.pop("object_id"), scene.pop("object_names")
    with pytest.raises(ValueError, match="without object_id"):
        metrics.decompose(**scene, object_groups={"g": [1]})
    with pytest.raises(ValueError, match="ids must be"):
        metrics.decompose(**scene, object_id=ids, object_names=names, object_groups={"g": [0, 1]})
    empty = metrics.decompose(**scene, object_id=ids, object_names=names, object_groups={"none": []})
    assert np.isnan(empty.total.per_group["none"].value) and empty.groups["none"].pixels == 0
