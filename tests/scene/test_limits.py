"""Resource limits (compare.limits) as scenes meet them: the memory limit, the estimates, the render memory.

Scenes whose objects are refused before they are built: test_shapes.
"""

from __future__ import annotations

import pytest

from compare import geometry, limits
from compare.errors import ConfigError, SceneError
from compare.scene import scene_from_dict

from .helpers import base_scene


@pytest.fixture
def no_cgroup(monkeypatch, tmp_path):
    """Memory as /proc/meminfo-like files in tmp_path say (no cgroup limit unless a test writes one)."""
    meminfo = tmp_path / "meminfo"
    meminfo.write_text("MemTotal:       16000000 kB\nMemFree:         1000000 kB\nMemAvailable:    8000000 kB\n")
    monkeypatch.setattr(limits, "MEMINFO", str(meminfo))
    monkeypatch.setattr(limits, "CGROUP_FILES", ((str(tmp_path / "memory.max"), str(tmp_path / "memory.current")),))
    monkeypatch.delenv(limits.MEMORY_LIMIT_ENV, raising=False)
    return tmp_path


@pytest.mark.parametrize("text, expected", [
    ("8G", 8 << 30), ("512M", 512 << 20), ("1000000", 1000000), ("1.5GiB", 3 << 29), ("64k", 64 << 10),
    (" 2 T ", 2 << 40), ("100B", 100),
])
def test_parse_size(text, expected):
    assert limits.parse_size(text) == expected


@pytest.mark.parametrize("text", ["", "lots", "8X", "-1G", "0", "1e9", "G"])
def test_parse_size_rejects_malformed(text):
    with pytest.raises(ValueError, match="size"):
        limits.parse_size(text)


def test_memory_limit_is_a_fraction_of_available_memory(no_cgroup):
    assert limits.memory_limit() == int(8000000 * 1024 * limits.MEMORY_FRACTION)


def test_memory_limit_respects_the_cgroup(no_cgroup):
    (no_cgroup / "memory.max").write_text("2147483648\n")
    (no_cgroup / "memory.current").write_text("1073741824\n")
    assert limits.memory_limit() == int((1 << 30) * limits.MEMORY_FRACTION)
    (no_cgroup / "memory.max").write_text("max\n")  # no limit
    assert limits.memory_limit() == int(8000000 * 1024 * limits.MEMORY_FRACTION)


def test_memory_limit_env_overrides(no_cgroup, monkeypatch):
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "512M")
    assert limits.memory_limit() == 512 << 20
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "a lot")
    with pytest.raises(ConfigError, match=f"{limits.MEMORY_LIMIT_ENV}: 'a lot' is not a size"):
        limits.memory_limit()


@pytest.mark.parametrize("shape, params", [
    ("sphere", {"segments": 7, "rings": 5}), ("sphere", {"segments": 3, "rings": 2}),
    ("rectangle", {"subdivisions": 3}), ("cube", {"subdivisions": 2}), ("disk", {"segments": 9}),
])
def test_shape_counts_match_the_tessellation(shape, params):
    mesh = {"sphere": lambda: geometry.sphere(params.get("segments"), params.get("rings")),
            "rectangle": lambda: geometry.rectangle(params.get("subdivisions")),
            "cube": lambda: geometry.cube(params.get("subdivisions")),
            "disk": lambda: geometry.disk(params.get("segments"))}[shape]()
    assert geometry.shape_counts(shape, **params) == (mesh.vertex_count, mesh.face_count)


def test_mesh_file_size_cap_follows_the_memory_limit(monkeypatch):
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "1G")
    assert limits.mesh_file_max_bytes() == (1 << 30) // limits.PARSE_BYTES_PER_FILE_BYTE


# ----------------------------------------------------------------------------- rendering


def test_final_quality_at_16384_squared_is_refused_naming_the_resolution(monkeypatch):
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "64G")
    d = base_scene()
    d["camera"]["resolution"] = [16384, 16384]
    d["render"] = {"spp": 64, "passes": 4, "bounces": 4, "local_spp": 16}
    scene = scene_from_dict(d, source="big.toml")  # valid: preview quality would render it at 160 px
    message = limits.check_render_memory(scene)
    assert message is not None and "16384x16384" in message and "64.0 GiB" in message
    with pytest.raises(SceneError) as info:
        limits.require_render_memory(scene)
    assert info.value.paths == ("camera.resolution",) and info.value.file == "big.toml"


def test_a_small_render_passes_and_the_override_works_both_ways(monkeypatch):
    scene = scene_from_dict(base_scene())  # 32 x 24
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "2G")
    assert limits.check_render_memory(scene) is None
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "100M")  # below Mitsuba's own overhead alone
    message = limits.check_render_memory(scene)
    assert message is not None and "32x24" in message and "100M" in message


def test_render_memory_counts_the_reference_stacks():
    """P·(K+1)·H·W·3·4 bytes of passes: doubling the passes adds at least that much."""
    kw = dict(bounces=4, local_spp=16)
    a = limits.render_memory(512, 512, passes=4, **kw)
    b = limits.render_memory(512, 512, passes=8, **kw)
    assert b - a >= 4 * 5 * 512 * 512 * 12
    assert limits.render_memory(512, 512, passes=1, bounces=0, local_spp=0, local_frames=0, measure=False) < a


def test_mirrors_and_glass_count_whitteds_ray_tree_and_the_probes(monkeypatch):
    """A scene with a mirror adds W, We, Le pass by pass, their layers, the probes and Whitted's tree of rays
    (WHITTED_BYTES_PER_SAMPLE per pixel and sample of a share: measured 173-242 B on smallpt)."""
    d = base_scene()
    d["camera"]["resolution"] = [1024, 768]
    d["render"] = {"spp": 32, "passes": 4}
    plain = scene_from_dict(d)
    d["materials"]["shiny"] = {"model": "mirror", "reflectance": 0.9}
    mirror = scene_from_dict(d)
    kw = dict(passes=4, bounces=2, local_spp=16, spp=32)
    without = limits.render_memory_parts(1024, 768, **kw)
    parts = limits.render_memory_parts(1024, 768, specular_objects=1, **kw)
    tree = 1024 * 768 * 32 * limits.WHITTED_BYTES_PER_SAMPLE
    assert parts["Whitted ray tracing and the reflection probes"] >= tree + limits.PROBE_TEXELS * limits.RGB32
    assert parts["local rendering"] - without["local rendering"] == 4 * 3 * 1024 * 768 * limits.RGB32
    assert "Whitted ray tracing and the reflection probes" not in without
    # a limit the plain scene fits and the mirror scene does not: refused, naming the phase and the resolution
    peak_plain = limits.RENDER_OVERHEAD + limits.scene_geometry_memory(plain) + max(without.values())
    peak_mirror = limits.RENDER_OVERHEAD + limits.scene_geometry_memory(mirror) + max(parts.values())
    assert peak_mirror > peak_plain
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, str((peak_plain + peak_mirror) // 2))
    assert limits.check_render_memory(plain, passes=4, bounces=2, local_spp=16) is None
    message = limits.check_render_memory(mirror, passes=4, bounces=2, local_spp=16)
    assert message is not None and "1024x768" in message
