"""The gap's vocabulary: one registry of components, their coefficients giving the decomposition's images."""

from __future__ import annotations

import json

import numpy as np
import pytest

from compare import metrics
from compare.metrics import components as comp
from compare.metrics.display import luminance


def _exact_scene(rng, shape=(9, 11), passes=4, bounces=3):
    """Inputs whose pass means are exact in float64 (multiples of 2⁻¹⁰, 4 passes): the means do not depend on
    the order in which the sweep sums the passes, so the registry's combinations of them can be compared bit
    for bit with the decomposition's images."""
    def q(x):
        return np.round(x * 1024.0) / 1024.0

    L = q(rng.uniform(0.0, 2.0, shape + (3,)))
    Lv = L * (rng.uniform(size=shape + (1,)) > 0.25)
    D = q(Lv * 1.05)
    G = q(D + 0.3 * rng.uniform(size=shape + (3,)))

    def noisy(image):
        return q(np.abs(image[None] * (1.0 + 0.2 * rng.standard_normal((passes,) + image.shape))))

    return {"local": L, "local_shadowed": Lv, "direct_passes": noisy(D), "global_passes": noisy(G),
            "bounce_passes": np.stack([noisy(D + f * (G - D)) for f in np.linspace(0.0, 0.9, bounces)]),
            "object_id": rng.integers(0, 3, size=shape), "object_names": {1: "a", 2: "b"}}


def _mean_images(scene) -> dict:
    images = {"local": scene["local"], "local_shadowed": scene["local_shadowed"],
              "direct": scene["direct_passes"].mean(axis=0), "global": scene["global_passes"].mean(axis=0)}
    for k, passes in enumerate(scene["bounce_passes"], start=1):
        images[comp.bounce_image(k)] = passes.mean(axis=0)
    return images


def test_the_registry_holds_the_components_in_report_order():
    assert list(metrics.COMPONENTS) == ["gap.total", "gap.shadowing", "gap.ambient", "gap.sky_occlusion",
                                        "gap.light_shape", "gap.reflection", "gap.probe_reflection",
                                        "gap.probe_error", "gap.indirect", "gap.bounce", "gap.bounces_beyond",
                                        "ambient_fit.residual", "gap.radiosity_recovers", "gap.radiosity_misses"]
    spec = metrics.COMPONENTS
    assert spec["gap.total"].coefficients == {"global": 1.0, "local": -1.0}
    # indirect beyond Whitted's mirror and glass rays: with W = Lv (no mirror or glass) it is G − D
    assert spec["gap.indirect"].coefficients == {"global": 1.0, "direct": -1.0, "whitted": -1.0,
                                                 "local_shadowed": 1.0, "whitted_emitted": 1.0}
    assert spec["gap.reflection"].coefficients == {"whitted": 1.0, "local_shadowed": -1.0, "whitted_emitted": -1.0}
    # the reflection probes' split of it: what they capture and what they miss, summing to it (not additive)
    assert spec["gap.probe_reflection"].coefficients == {"local_probe": 1.0, "local_shadowed": -1.0,
                                                         "whitted_emitted": -1.0}
    assert spec["gap.probe_error"].coefficients == {"whitted": 1.0, "local_probe": -1.0}
    assert comp.SPLITS == {"gap.reflection": ("gap.probe_reflection", "gap.probe_error")}
    assert spec["gap.bounce"].coefficients == {"global_k": 1.0, "global_k-1": -1.0}
    assert {n: s.layer for n, s in spec.items() if s.layer} == {
        "gap.total": "gap_total", "gap.shadowing": "gap_shadowing", "gap.ambient": "gap_ambient",
        "gap.sky_occlusion": "gap_sky_occlusion", "gap.light_shape": "gap_light_shape", "gap.reflection": "gap_reflection",
        "gap.probe_reflection": "gap_probe_reflection", "gap.probe_error": "gap_probe_error",
        "gap.indirect": "gap_indirect", "gap.radiosity_recovers": "gap_radiosity_recovers",
        "gap.radiosity_misses": "gap_radiosity_misses"}
    # the report's colours (compare/report/charts.py) and the total's black tick
    assert {n: spec[n].colour for n in ("gap.shadowing", "gap.light_shape", "gap.indirect", "gap.total")} == {
        "gap.shadowing": "#4477aa", "gap.light_shape": "#ccbb44", "gap.indirect": "#ee6677", "gap.total": "#000"}
    assert [n for n, s in spec.items() if s.additive] == ["gap.shadowing", "gap.ambient", "gap.sky_occlusion",
                                                          "gap.light_shape", "gap.reflection", "gap.indirect"]
    with pytest.raises(TypeError):
        metrics.COMPONENTS["gap.new"] = spec["gap.total"]  # type: ignore[index]


def test_the_additive_parts_sum_to_the_total_coefficient_by_coefficient():
    total: dict[str, float] = {}
    for spec in metrics.COMPONENTS.values():
        if spec.additive:
            for image, c in spec.terms:
                total[image] = total.get(image, 0.0) + c
    assert {k: v for k, v in total.items() if v} == metrics.COMPONENTS["gap.total"].coefficients


def test_every_entry_has_its_texts_and_the_key_metrics_keep_their_order():
    for name, spec in {**metrics.COMPONENTS, **metrics.SUMMARIES, **metrics.METRICS}.items():
        for text in (spec.title, spec.help, spec.unit):
            assert text and "\n" not in text, (name, text)
    assert metrics.key_names() == ("gap.total", "gap.shadowing", "gap.ambient", "gap.sky_occlusion",
                                   "gap.light_shape", "gap.reflection", "gap.indirect", "ambient_fit", "relmse",
                                   "flip_hdr",
                                   "energy_ratio")
    titles = metrics.titles()
    assert titles["gap.total"] == "total gap" and titles["relmse"] == "relMSE" and titles["ambient_fit"] == "ambient fit"
    assert set(metrics.help_texts()) == set(titles)


@pytest.mark.parametrize("K", [0, 1, 2, 3, 4])
def test_components_of_a_decomposition_with_K_bounces(K):
    plain = metrics.components_for(K)
    names = [(c.name, c.bounce) for c in plain]
    expected = [("gap.total", None), ("gap.shadowing", None), ("gap.ambient", None), ("gap.sky_occlusion", None),
                ("gap.light_shape", None), ("gap.reflection", None), ("gap.probe_reflection", None),
                ("gap.probe_error", None), ("gap.indirect", None)]
    expected += [("gap.bounce", k) for k in range(2, K + 1)] + ([("gap.bounces_beyond", None)] if K else [])
    rungs = [("gap.radiosity_recovers", None), ("gap.radiosity_misses", None)]  # every image given: the rungs' too
    assert names == expected + rungs
    fitted = metrics.components_for(K, ambient_fit=True)
    assert [(c.name, c.bounce) for c in fitted] == expected + [("ambient_fit.residual", None)] + rungs
    for c in plain:
        if c.name == "gap.bounce":
            assert c.coefficients == {comp.bounce_image(c.bounce): 1.0, comp.bounce_image(c.bounce - 1): -1.0}
            assert c.title == f"bounce {c.bounce}"
        if c.name == "gap.bounces_beyond":
            assert c.coefficients == {"global": 1.0, comp.bounce_image(K): -1.0}


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_the_registry_coefficients_reproduce_the_decomposition_images(dtype):
    """Every component image is its coefficients over the mean images, bit for bit (in the passes' precision);
    the ambient residual is that of the total minus c·ρ; the energy fractions are those images' Σ Y over Σ Y(G)."""
    rng = np.random.default_rng(11)
    scene = _exact_scene(rng)
    rho = np.round(rng.uniform(size=scene["local"].shape) * 256) / 256
    cast = {k: (v.astype(dtype) if isinstance(v, np.ndarray) and v.dtype.kind == "f" else v) for k, v in scene.items()}
    d = metrics.decompose(**cast, ambient_reflectance=rho.astype(dtype))
    images = {k: v.astype(dtype) for k, v in _mean_images(scene).items()}
    listed = metrics.components_for(3, ambient_fit=True, images=("local", "local_shadowed", "direct", "global"))
    assert [(c.name, c.bounce) for c in d.components()] == [(c.name, c.bounce) for c in listed]
    G = images["global"].astype(np.float64)
    for c, got in zip(listed, d.components()):
        expected = c.evaluate(images)
        if c.fit is not None:
            expected = (expected - d.ambient_fit.radiance * rho.astype(dtype)).astype(dtype)
        assert got.image.dtype == dtype, c.name
        assert np.array_equal(got.image, expected), (c.name, c.bounce)
        if dtype is np.float64:
            fraction = luminance(expected).sum() / luminance(G).sum()
            assert got.energy_fraction.value == pytest.approx(fraction, rel=1e-12, abs=1e-15), (c.name, c.bounce)


def test_an_image_not_given_is_its_default_in_every_component():
    """Without the sky's images Lx is Lv and Ls, Ds are zero: the ambient term and sky occlusion have no terms
    (zero images) and light shape is D − Lv, so the additive parts still sum to the total."""
    without = {(c.name, c.bounce): c.terms for c in metrics.components_for(
        1, images=("local", "local_shadowed", "direct", "global"))}
    assert without[("gap.ambient", None)] == () and without[("gap.sky_occlusion", None)] == ()
    assert without[("gap.light_shape", None)] == (("direct", 1.0), ("local_shadowed", -1.0))
    full = {(c.name, c.bounce): c.terms for c in metrics.components_for(1)}
    assert full[("gap.light_shape", None)] == (("direct", 1.0), ("sky_direct", -1.0), ("local_exact_sky", -1.0),
                                               ("local_sky", 1.0))
    assert metrics.components_for(1, images=("local", "direct", "global")) and not [
        c for c in metrics.components_for(1, images=("local", "direct", "global")) if c.name == "gap.shadowing"]
    zero = comp.combine((), {"x": np.ones((2, 3), np.float32)})
    assert zero.dtype == np.float32 and not zero.any()


def test_combine_is_the_left_to_right_sum_of_the_terms():
    x, y, z = np.array([1.5, -2.0]), np.array([0.25, 4.0]), np.array([3.0, 1.0])
    values = {"x": x, "y": y, "z": z}
    assert np.array_equal(comp.combine((("x", 1.0), ("y", -1.0)), values), x - y)
    assert np.array_equal(comp.combine((("x", -1.0), ("y", 1.0), ("z", 0.5)), values), -x + y + 0.5 * z)
    assert np.array_equal(comp.combine((("x", 2.0),), values), 2.0 * x)
    out = np.empty(2)
    assert comp.combine((("x", 1.0),), values, out) is out and np.array_equal(out, x)


@pytest.fixture
def registered():
    """Register components for one test; every one is removed afterwards."""
    names = []

    def register(spec):
        names.append(spec.name)
        return metrics.register_component(spec)

    yield register
    for name in names:
        if name in metrics.COMPONENTS:
            metrics.unregister_component(name)


def test_a_component_over_existing_images_is_one_registry_entry(registered, sims):
    """D − L (everything but the indirect light) registered once: the decomposition computes its image, its
    energy fraction (the sum of shadowing's and light shape's), its share, per object, and reports it."""
    registered(metrics.ComponentSpec("gap.direct_gap", {"direct": 1.0, "local": -1.0}, "direct gap", "D − L",
                                     "Σ Y(D − L) / Σ Y(G): what local illumination misses of the direct light", "#777"))
    scene = sims.sphere_above_plane(size=24)
    scene.pop("shadow")
    d = metrics.decompose(**scene)
    new = d.component("gap.direct_gap")
    # the sweep's mean of the passes and numpy's differ by the rounding of their sums: a few ε of the largest value
    expected = scene["direct_passes"].mean(axis=0) - scene["local"]
    atol = 8 * np.finfo(np.float64).eps * float(np.abs(scene["direct_passes"]).max())
    np.testing.assert_allclose(new.image, expected, rtol=0, atol=atol)
    parts = d.shadowing.energy_fraction.value + d.light_shape.energy_fraction.value
    assert new.energy_fraction.value == pytest.approx(parts, rel=1e-9)
    assert new.relmse_share == pytest.approx(d.shadowing.relmse_share + d.light_shape.relmse_share, rel=1e-9)
    out = json.loads(json.dumps(d.to_dict()))
    assert out["gap.direct_gap"]["value"] == new.energy_fraction.value
    assert set(out["per_object"]["plane"]) >= {"gap.direct_gap", "gap.total"}
    assert list(out)[:11] == ["reference_energy", "relmse", "gap.total", "gap.shadowing", "gap.ambient",
                              "gap.sky_occlusion", "gap.light_shape", "gap.reflection", "gap.probe_reflection",
                              "gap.probe_error", "gap.indirect"]
    assert "gap.direct_gap" in metrics.titles() and metrics.components_for()[-1].name == "gap.direct_gap"


def test_a_per_bounce_component_has_one_instance_per_bounce(registered, sims):
    registered(metrics.ComponentSpec("gap.bounce_over_direct", {"global_k": 1.0, "direct": -1.0}, "over direct",
                                     "G_k − D", "Σ Y(G_k − D) / Σ Y(G)", "#abc", list_name="gap.bounces_over_direct"))
    assert [c.bounce for c in metrics.components_for(3) if c.name == "gap.bounce_over_direct"] == [1, 2, 3]
    scene = sims.integrating_sphere(bounces=2, size=6)
    out = metrics.decompose(**scene).to_dict()
    assert [b["bounce"] for b in out["gap.bounces_over_direct"]] == [1, 2]


@pytest.mark.parametrize("change, message", [
    ({"name": "gap.total"}, "already registered"),
    ({"name": "relmse.x", "terms": {"glow": 1.0}}, "unknown image 'glow'"),
    ({"terms": {"global": 0.0}}, "finite and non-zero"),
    ({"colour": "red"}, "colour"),
    ({"layer": "gap_total"}, "another component's"),
    ({"title": "two\nlines"}, "one line"),
    ({"additive": True}, "no longer sum"),
    ({"terms": {"global_k": 1.0}}, "list_name"),
    ({"fit": "ambient_reflectance"}, "fitted by another component|must be gap.total's"),
    ({"name": "Gap.Upper"}, "dotted lower case"),
])
def test_register_component_refuses_an_inconsistent_entry(change, message):
    fields = dict(name="gap.test_entry", terms={"global": 1.0, "direct": -1.0}, title="test", formula="G − D",
                  help="a test entry", colour="#123456")
    fields.update(change)
    with pytest.raises((ValueError, TypeError), match=message):
        metrics.register_component(metrics.ComponentSpec(**fields))
    assert "gap.test_entry" not in metrics.COMPONENTS


def test_built_in_components_cannot_be_removed():
    with pytest.raises(ValueError, match="built in"):
        metrics.unregister_component("gap.total")
    with pytest.raises(ValueError, match="not registered"):
        metrics.unregister_component("gap.nothing")
