"""Objects (compare.scene.shapes): shapes, mesh files, and geometry refused before it is built.

Every bad object, mesh file or hostile path gives an issue naming the file and
the key path; nothing hangs or crashes.
"""

from __future__ import annotations

import hashlib
import os

import pytest

from compare import geometry, limits
from compare.errors import SceneError
from compare.scene import load_scene, scene_from_dict

from .helpers import (
    assert_rejected, base_scene, issue_at, malformed_ids, mesh_scene, run_python, symlink_loop, write_scene,
)

# (key path to change, new value, key path the error must name, words the message must contain)
MALFORMED = [
    ("objects[0].material", "gold", "objects[0].material", "unknown material"),
    ("objects[0].shape", "teapot", "objects[0].shape", "one of"),
    ("objects[0].segments", 2, "objects[0].segments", "range"),
    ("objects[1].name", "ball", "objects[1].name", "duplicate"),
    ("objects[1].shape", "mesh", "objects[1].file", "missing"),
]


@pytest.mark.parametrize("path, value, where, words", MALFORMED, ids=malformed_ids(MALFORMED))
def test_malformed_object_names_key_path(path, value, where, words):
    assert_rejected(path, value, where, words)


# ----------------------------------------------------------------------------- mesh files


@pytest.mark.parametrize("setup, file, words", [
    (lambda d: None, "missing.obj", "not found"),
    (lambda d: symlink_loop(d, "loop.obj"), "loop.obj", "symbolic links"),
    (lambda d: None, "x" * 300 + ".obj", "too long"),
    (lambda d: (d / "x.obj").mkdir(), "x.obj", "a directory"),
    (lambda d: (d / "zero.obj").symlink_to("/dev/zero"), "zero.obj", "character device"),
    (lambda d: None, "nul\0.obj", "NUL"),
])
def test_unreadable_mesh_file_names_the_key(tmp_path, setup, file, words):
    setup(tmp_path)
    scene = mesh_scene(tmp_path, file)
    with pytest.raises(SceneError) as info:
        load_scene(scene)
    issue = issue_at(info, "objects[1].file")
    assert issue.file == str(scene)
    assert words.lower() in issue.message.lower(), issue.message


def test_mesh_permission_denied_names_the_key(tmp_path, monkeypatch):
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    scene = mesh_scene(tmp_path, "m.obj")
    real_open = os.open

    def refuse(path, *args, **kwargs):
        if str(path).endswith("m.obj"):
            raise PermissionError(13, "Permission denied", str(path))
        return real_open(path, *args, **kwargs)

    monkeypatch.setattr(limits.os, "open", refuse)
    with pytest.raises(SceneError) as info:
        load_scene(scene)
    assert "permission denied" in issue_at(info, "objects[1].file").message


def test_mesh_fifo_never_blocks(tmp_path):
    os.mkfifo(tmp_path / "pipe.obj")
    scene = mesh_scene(tmp_path, "pipe.obj")
    r = run_python(f"""
        from compare.scene import load_scene
        from compare.errors import SceneError
        try:
            load_scene({str(scene)!r})
        except SceneError as e:
            print(e)
    """)
    assert r.returncode == 0, r.stderr
    assert f"{scene}: objects[1].file: mesh file 'pipe.obj': a FIFO" in r.stdout


def test_mesh_coordinate_beyond_float32_names_line_and_vertex(tmp_path):
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1e39 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(SceneError) as info:
        load_scene(mesh_scene(tmp_path, "m.obj"))
    message = issue_at(info, "objects[1].file").message
    assert "line 2" in message and "vertex 2" in message and "1e+39" in message


def test_ply_coordinate_beyond_float32_names_the_vertex(tmp_path):
    (tmp_path / "m.ply").write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty double x\nproperty double y\n"
                                    "property double z\nelement face 1\nproperty list uchar int vertex_indices\n"
                                    "end_header\n0 0 0\n1 0 0\n0 -2e20 0\n3 0 1 2\n")
    with pytest.raises(SceneError) as info:
        load_scene(mesh_scene(tmp_path, "m.ply"))
    message = issue_at(info, "objects[1].file").message
    assert "vertex 2" in message and "-2e+20" in message


def test_mesh_beyond_the_limit_in_world_space_names_the_file(tmp_path):
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1e14 0 0\nv 0 1 0\nf 1 2 3\n")
    d = base_scene()
    d["objects"][1] = {"name": "floor", "shape": "mesh", "file": "m.obj", "material": "white",
                       "transform": {"scale": 100.0}}
    with pytest.raises(SceneError) as info:
        load_scene(write_scene(tmp_path / "scene.toml", d))
    message = issue_at(info, "objects[1].file").message
    assert "world space" in message and "1e+16" in message


def test_builtin_shape_beyond_the_limit_in_world_space_names_the_transform():
    d = base_scene()
    d["objects"][0]["transform"] = {"scale": 1e15, "translate": [1e15, 0.0, 0.0]}
    with pytest.raises(SceneError) as info:
        scene_from_dict(d, source="far.toml")
    assert "world space" in issue_at(info, "objects[0].transform").message


def test_binary_ply_is_read_from_the_bytes_read(tmp_path):
    geometry.write_ply(tmp_path / "m.ply", geometry.sphere(8, 5))
    scene = load_scene(mesh_scene(tmp_path, "m.ply"))
    assert scene.objects[1].mesh.face_count == 2 * 8 * 4


def test_mesh_file_digest_is_that_of_the_bytes_read(tmp_path):
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    scene = load_scene(mesh_scene(tmp_path, "m.obj"))
    assert scene.objects[1].file_sha256 == hashlib.sha256((tmp_path / "m.obj").read_bytes()).hexdigest()


@pytest.mark.parametrize("content, words", [
    (None, "not found"),
    ("# nothing here\nv 0 0 0\nv 1 0 0\n", "no faces"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n", "out of range"),
    ("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "NaN"),
    ("v 0 0 0\nv 1 0 x\nv 0 1 0\nf 1 2 3\n", "line 2"),
])
def test_bad_obj_mesh_is_rejected(tmp_path, content, words):
    if content is not None:
        (tmp_path / "m.obj").write_text(content)
    f = mesh_scene(tmp_path, "m.obj", index=0)
    with pytest.raises(SceneError) as info:
        load_scene(f)
    issue = [i for i in info.value.issues if i.path == "objects[0].file"]
    assert issue and words.lower() in issue[0].message.lower(), str(info.value)


def test_unsupported_mesh_format_is_rejected(tmp_path):
    (tmp_path / "m.stl").write_text("solid x\n")
    with pytest.raises(SceneError, match=r"objects\[0\]\.file.*\.obj, \.ply, \.gltf or \.glb"):
        load_scene(mesh_scene(tmp_path, "m.stl", index=0))


def test_bad_ply_mesh_is_rejected(tmp_path):
    (tmp_path / "m.ply").write_bytes(b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n0\n1\n")
    with pytest.raises(SceneError) as info:
        load_scene(mesh_scene(tmp_path, "m.ply", index=0))
    assert "objects[0].file" in info.value.paths


def test_mesh_file_changes_the_digest(tmp_path):
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    f = mesh_scene(tmp_path, "m.obj", index=0)
    a = load_scene(f).digest
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 2 0 0\nv 0 1 0\nf 1 2 3\n")
    assert load_scene(f).digest != a



# ----------------------------------------------------------------------------- the memory objects need


def _huge_sphere() -> dict:
    d = base_scene()
    d["objects"][0].update(segments=4096, rings=4096)
    return d


def test_huge_sphere_is_refused_without_tessellating(monkeypatch):
    def never(*args, **kwargs):
        raise AssertionError("geometry.sphere was called")

    monkeypatch.setattr(geometry, "sphere", never)
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "1G")
    with pytest.raises(SceneError) as info:
        scene_from_dict(_huge_sphere(), source="huge.toml")
    issues = [i for i in info.value.issues if i.path == "objects[0].segments"]
    assert issues, str(info.value)
    message = issues[0].message
    assert "33,546,240 triangles" in message and "1.0 GiB" in message and limits.MEMORY_LIMIT_ENV in message
    assert all(i.file == "huge.toml" for i in info.value.issues)


def test_other_problems_are_still_reported_when_geometry_is_refused(monkeypatch):
    monkeypatch.setattr(geometry, "sphere", lambda *a, **k: pytest.fail("tessellated"))
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "1G")
    d = _huge_sphere()
    d["camera"]["fov"] = -3.0
    d["lights"].append({"type": "area", "object": "ball"})  # ball is not emissive: a real error, not a spurious one
    with pytest.raises(SceneError) as info:
        scene_from_dict(d, source="huge.toml")
    assert {"objects[0].segments", "camera.fov", "lights[2].object"} <= set(info.value.paths)


def test_memory_limit_override_works_both_ways(monkeypatch):
    d = base_scene()
    d["objects"][0].update(segments=256, rings=256)  # 130 560 triangles, ~64 MiB estimated
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "16M")
    with pytest.raises(SceneError) as info:
        scene_from_dict(d, source="s.toml")
    assert "objects[0].segments" in info.value.paths
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "1G")
    assert scene_from_dict(d, source="s.toml").objects[0].mesh.face_count == 130560


def test_the_sum_over_objects_counts(monkeypatch):
    d = base_scene()
    d["objects"][0].update(segments=128, rings=128)
    one = limits.mesh_memory(*geometry.shape_counts("sphere", segments=128, rings=128), True)
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, str(int(one * 2.5)))
    scene_from_dict(d)  # one sphere fits
    d["objects"] += [dict(d["objects"][0], name=f"ball{i}") for i in range(2)]
    with pytest.raises(SceneError, match=r"of the scene's 4 objects: together they would need") as info:
        scene_from_dict(d)
    assert info.value.paths[0].endswith(".segments")


def test_ply_header_counts_refuse_before_reading(tmp_path, monkeypatch):
    (tmp_path / "m.ply").write_text("ply\nformat binary_little_endian 1.0\nelement vertex 500000000\n"
                                    "property float x\nproperty float y\nproperty float z\nelement face 1000000000\n"
                                    "property list uchar int vertex_indices\nend_header\n")
    d = base_scene()
    d["objects"][1] = {"name": "floor", "shape": "mesh", "file": "m.ply", "material": "white"}
    write_scene(tmp_path / "s.toml", d)
    monkeypatch.setattr(geometry, "load_mesh", lambda *a, **k: pytest.fail("the mesh file was read"))
    monkeypatch.setenv(limits.MEMORY_LIMIT_ENV, "64G")
    with pytest.raises(SceneError) as info:
        load_scene(tmp_path / "s.toml")
    message = [i for i in info.value.issues if i.path == "objects[1].file"][0].message
    assert "1,000,000,000 faces" in message
