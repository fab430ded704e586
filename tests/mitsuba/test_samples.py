"""The local renderer's copy of where Mitsuba's JIT render puts each sample (compare.mitsuba.samples)."""

from __future__ import annotations

import numpy as np
import pytest

from compare.mitsuba.samples import PassSamples, pass_positions, sampler_seed

W, H = 7, 5


def _scene(mi, base_seed: int, spp: int):
    """A camera looking at a huge quad: each pixel's mean hit point tells where its samples went."""
    t = mi.ScalarTransform4f()
    return mi.load_dict({
        "type": "scene", "integrator": {"type": "aov", "aovs": "pp:position"},
        "sensor": {"type": "perspective", "fov": 40,
                   "to_world": t.look_at(origin=[0, 0, 0], target=[0, 0, 1], up=[0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": W, "height": H, "rfilter": {"type": "box"},
                            "pixel_format": "rgb"},
                   "sampler": {"type": "independent", "sample_count": spp, "seed": base_seed}},
        "plane": {"type": "rectangle", "to_world": t.translate([0, 0, 5]).scale(100)}}, optimize=False)


def _hits(mi, scene, samples: PassSamples) -> np.ndarray:
    import drjit as dr

    index = dr.arange(mi.UInt32, W * H * samples.count)
    x, y = pass_positions(mi, W, H, samples, index)
    ray, _ = scene.sensors()[0].sample_ray(0.0, 0.0, mi.Point2f(x, y), mi.Point2f(0.5, 0.5))
    return np.array(scene.ray_intersect(ray).p).T.reshape(H, W, samples.count, 3)


@pytest.mark.parametrize("base_seed, seed", [(0, 12345), (5, 777), (3, (1 << 32) - 2)])
def test_one_sample_per_pixel_lands_exactly_where_mitsuba_put_it(mi, base_seed, seed):
    if not mi.variant().startswith(("llvm", "cuda")):
        pytest.skip("only a JIT variant's render can be reproduced sample by sample")
    import drjit as dr

    scene = _scene(mi, base_seed, 1)
    image = np.array(mi.render(scene, spp=1, seed=dr.opaque(mi.UInt32, seed)))[..., :3]
    hits = _hits(mi, scene, PassSamples(sampler_seed(seed, base_seed), 1))[:, :, 0]
    assert np.array_equal(hits, image)  # the same ray, the same hit, bit for bit


def test_many_samples_per_pixel_and_shares_of_them(mi):
    if not mi.variant().startswith(("llvm", "cuda")):
        pytest.skip("only a JIT variant's render can be reproduced sample by sample")
    spp, seed, base = 8, 4242, 9
    scene = _scene(mi, base, spp)
    image = np.array(mi.render(scene, spp=spp, seed=seed))[..., :3]
    whole = PassSamples(sampler_seed(seed, base), spp)
    hits = _hits(mi, scene, whole)
    # Mitsuba's box filter sums the spp hits in float32: within spp float32 roundings of the values
    bound = spp * np.finfo(np.float32).eps * np.abs(image).max()
    assert np.abs(hits.mean(axis=2) - image).max() <= bound
    # shares of a pass are the pass's own samples, in order
    shares = [_hits(mi, scene, part) for part in whole.split(3)]
    assert [s.shape[2] for s in shares] == [3, 3, 2]
    assert np.array_equal(np.concatenate(shares, axis=2), hits)


def test_a_share_outside_the_pass_is_refused():
    with pytest.raises(ValueError, match="not in a pass of 4"):
        PassSamples(1, 4, first=3, count=2)
