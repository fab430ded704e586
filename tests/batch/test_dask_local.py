"""``lightgap run --scheduler local:N``: a LocalCluster of worker processes (real Dask, bound to 127.0.0.1).

The same promises as ``--jobs``: bit-identical results, the cache (shared with the single-machine path), one
crashing point failing alone, Ctrl-C keeping every finished point; and nothing of Dask imported without
``--scheduler``.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from batch_helpers import (FAKE, ROOT, assert_same_results, ctrl_c_able, fake_env, last_run, results, run,  # noqa: E402
                           run_argv, scene_dir, temporaries, tiny_scene, write_scene)

pytest.importorskip("distributed")

from compare.batch.cluster import SchedulerSpec, parse_scheduler  # noqa: E402
from compare.presets import RenderOptions  # noqa: E402

NAMES = ("a", "b", "c", "d")
CRASH = "crash_backend:CrashBackend"


def _scenes(tmp: Path) -> Path:
    """Four tiny scenes, one of them a sweep (two points), one with a mesh file beside it."""
    folder = scene_dir(tmp, NAMES[:3])
    swept = tiny_scene("d")
    swept["sweep"] = {"key": "materials.red.k_diffuse", "values": [0.3, 0.6], "labels": ["k=0.3", "k=0.6"]}
    write_scene(folder / "d.toml", swept)
    (folder / "meshes").mkdir()
    (folder / "meshes" / "tri.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\n")
    write_scene(folder / "m.toml", _mesh_scene())
    return folder


#: ``lightgap run`` (``compare.cli``'s main) in a process that then says which modules of Dask it imported
_CLI_NAMING_DASK = ("import sys; from compare.cli import main; code = main(sys.argv[1:]); "
                    "print('dask modules:', sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')));"
                    " sys.exit(code)")


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    """The batch with --jobs 1: what every distributed run must reproduce bit for bit."""
    tmp = tmp_path_factory.mktemp("clean")
    scenes = _scenes(tmp)
    r = run(scenes, tmp / "out", "--no-report", timeout=300)
    assert r.returncode == 0, r.stderr
    return scenes, results(tmp / "out")


@pytest.mark.slow  # a cluster's start and two batches: over the default suite's budget on a shared 2-core machine
def test_local_cluster_results_are_bit_identical_to_one_job_and_share_its_cache(tmp_path, clean):
    scenes, expected = clean
    out = tmp_path / "out"
    r = run(scenes, out, "--scheduler", "local:2", "--no-report")
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    assert "2 worker(s) ready (fake ×2)" in r.stderr
    assert_same_results(results(out), expected)
    run1 = last_run(out)
    assert sorted(run1["rendered"]) == ["a/a", "b/b", "c/c", "d/d@k=0.3", "d/d@k=0.6", "m/m"]
    details = run1["entry_seconds"].values()
    assert all(d["bytes"] > 0 and d["variant"] == "fake" and d["worker"].startswith("tcp://127.0.0.1:")
               for d in details)
    assert len({d["worker"] for d in details}) == 2, "both workers rendered"
    assert temporaries(out) == [] and not (out / ".lightgap-staging").exists()
    # the cache is the single machine's both ways: see the next test


@pytest.mark.slow
def test_shared_file_system_staging_gives_the_same_files_and_the_cache_is_shared_both_ways(tmp_path, clean):
    scenes, expected = clean
    out = tmp_path / "out"
    r = run(scenes, out, "--scheduler", "local:2", "--shared-fs", "--no-report")
    assert r.returncode == 0, r.stderr
    assert_same_results(results(out), expected)
    assert all(d["bytes"] == 0 for d in last_run(out)["entry_seconds"].values()), "only names travelled"
    assert not (out / ".lightgap-staging").exists() and temporaries(out) == []
    # a rerun on one machine, of a folder that the cluster wrote: nothing to render
    r = run(scenes, out, "--no-report")
    assert r.returncode == 0 and last_run(out)["rendered"] == [], r.stderr
    assert "0 rendered, 6 cached, 0 failed" in r.stderr
    # a rerun on the cluster, of a folder that one machine wrote: nothing to render
    one = tmp_path / "one"
    r = run(scenes, one, "--no-report")
    assert r.returncode == 0 and len(last_run(one)["rendered"]) == 6, r.stderr
    r = run(scenes, one, "--scheduler", "local:1", "--no-report")
    assert r.returncode == 0 and last_run(one)["rendered"] == [], r.stderr
    assert "0 rendered, 6 cached, 0 failed" in r.stderr


@pytest.mark.slow
def test_a_point_that_kills_its_workers_fails_alone_after_the_allowed_tries(tmp_path):
    scenes = scene_dir(tmp_path, ("a", "b", "c"))
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "compare", "run", str(scenes), "--out", str(out), "--backend", CRASH,
            "--scheduler", "local:2", "--no-report"]
    # the LocalCluster's scheduler runs in the client's process and reads Dask's configuration from it
    env = fake_env(LIGHTGAP_CRASH="b:kill", DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES=1)
    r = subprocess.run(argv, cwd=ROOT, env=env, capture_output=True, text=True, timeout=180)
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr
    run1 = last_run(out)
    assert sorted(run1["rendered"]) == ["a/a", "c/c"]
    assert list(run1["failed"]) == ["b/b"]
    assert "the Dask workers died while rendering it (2 tries" in run1["failed"]["b/b"]


@pytest.mark.slow
def test_ctrl_c_stops_the_local_cluster_and_keeps_the_finished_points(tmp_path):
    scenes = scene_dir(tmp_path, NAMES)
    out = tmp_path / "out"
    log = tmp_path / "renders.log"
    proc = subprocess.Popen(run_argv(scenes, out, "--scheduler", "local:2", "--no-report"), cwd=ROOT,
                            env=fake_env(LIGHTGAP_FAKE_DELAY=1.5, LIGHTGAP_FAKE_LOG=log),
                            stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, preexec_fn=ctrl_c_able)
    lines: list[str] = []
    try:
        deadline = time.monotonic() + 90
        assert proc.stderr is not None
        for line in proc.stderr:
            lines.append(line)
            if "[2/4]" in line or time.monotonic() > deadline:
                break
        workers = {int(x.split()[0]) for x in log.read_text().splitlines()}
        time.sleep(0.3)  # inside the next two points' renders
        t = time.monotonic()
        proc.send_signal(signal.SIGINT)
        code = proc.wait(60)
        assert time.monotonic() - t < 30
        lines += proc.stderr.readlines()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    text = "".join(lines)
    assert code == 130, text
    assert "Traceback" not in text
    assert last_run(out)["interrupted"] is True
    finished = results(out)
    assert len(finished) >= 2 and temporaries(out) == []
    for p in out.rglob("*.json"):
        json.loads(p.read_text())
    time.sleep(1.0)
    assert not [pid for pid in workers if Path(f"/proc/{pid}").exists()], "a worker process outlived the batch"
    # the rerun renders only the rest
    r = run(scenes, out, "--no-report")
    assert r.returncode == 0, r.stderr
    assert len(last_run(out)["rendered"]) == 4 - len(finished)


def test_without_scheduler_dask_is_not_imported(tmp_path):
    scenes = scene_dir(tmp_path, ("a",))
    argv = [sys.executable, "-c", _CLI_NAMING_DASK, *run_argv(scenes, tmp_path / "out", "--no-report")[3:]]
    r = subprocess.run(argv, cwd=ROOT, env=fake_env(), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr  # lightgap run rendered its point, and loaded no module of Dask
    assert last_run(tmp_path / "out")["rendered"] == ["a/a"] and "dask modules: []" in r.stdout, r.stdout


@pytest.mark.parametrize("text, spec", [
    ("local:3", SchedulerSpec(local=3)),
    (" local:1 ", SchedulerSpec(local=1)),
    ("tcp://127.0.0.1:8786", SchedulerSpec(address="tcp://127.0.0.1:8786")),
    ("127.0.0.1:8786", SchedulerSpec(address="tcp://127.0.0.1:8786")),
    ("tls://node-7.lab:9000", SchedulerSpec(address="tls://node-7.lab:9000")),
    ("tcp://[::1]:8786", SchedulerSpec(address="tcp://[::1]:8786")),
])
def test_scheduler_values_parse(text, spec):
    assert parse_scheduler(text) == spec
    assert str(spec) == (f"local:{spec.local}" if spec.local else spec.address)


@pytest.mark.parametrize("more, says", [
    (("--scheduler", "local:0"), "--scheduler: 'local:0'"),
    (("--scheduler", "local:x"), "local:N needs a worker count N from 1 to 1024"),
    (("--scheduler", "nowhere"), "neither local:N nor a scheduler address"),
    (("--scheduler", "http://127.0.0.1:8786"), "neither local:N nor a scheduler address"),
    (("--scheduler", "tcp://127.0.0.1"), "neither local:N nor a scheduler address"),
    (("--scheduler", "local:2", "--jobs", "2"), "--jobs: not with --scheduler"),
    (("--shared-fs",), "--shared-fs: needs --scheduler"),
])
def test_bad_cluster_options_are_usage_errors(tmp_path, capsys, more, says):
    from compare.batch.command import EXIT_USAGE, main

    code = main([str(scene_dir(tmp_path, ("a",))), "--out", str(tmp_path / "out"), "--backend", FAKE, *more])
    err = capsys.readouterr().err
    assert code == EXIT_USAGE, err
    assert says in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("field, value, says", [
    ("mitsuba", "0.0.1", "its Mitsuba version {mine} here, 0.0.1 on the client"),
    ("drjit", "0.0.2", "its Dr.Jit version {mine} here, 0.0.2 on the client"),
    ("lightgap", "0.0.3", "its lightgap version {mine} here, 0.0.3 on the client"),
    ("protocol", 0, "its batch protocol {mine} here, 0 on the client"),
    ("code", "f" * 64, "its lightgap code (the cache keys' fingerprint) {mine:.12}… here, ffffffffffff… on the client"),
])
def test_a_worker_whose_versions_differ_from_the_clients_is_refused_with_the_reason(tmp_path, field, value, says):
    from compare.batch.remote import Identity, Job, prepare_worker

    here = Identity.here()
    state = prepare_worker(Job("t1", dataclasses.replace(here, **{field: value}), FAKE, RenderOptions()),
                           gpu=False, local_directory=str(tmp_path))
    assert state.refused.startswith(says.format(mine=getattr(here, field))), state.refused
    assert "must not enter the cache" in state.refused
    assert state.renderer is None and not state.scratch  # it renders nothing

    same = prepare_worker(Job("t2", here, FAKE, RenderOptions()), gpu=False, local_directory=str(tmp_path))
    try:
        assert same.refused == "" and same.variant == "fake" and same.renderer is not None
    finally:
        shutil.rmtree(same.scratch, ignore_errors=True)


class _Probe:
    """A renderer that can activate the ``can`` variants, and records what it was asked."""

    def __init__(self, *can: str) -> None:
        self.can, self.asked = can, []

    def activate(self, variant: str) -> dict[str, str]:
        from compare.errors import VariantError

        self.asked.append(variant)
        chosen = self.can[0] if variant == "auto" else variant
        if chosen not in self.can:
            raise VariantError(f"{variant} does not work here")
        return {"variant": chosen}


@pytest.mark.parametrize("requested, gpu, can, asked, variant", [
    # a GPU in the machine, but the worker was not started with a GPU resource: not CUDA
    ("auto", False, ("cuda_ad_rgb", "llvm_ad_rgb", "scalar_rgb"), ["llvm_ad_rgb"], "llvm_ad_rgb"),
    ("auto", False, ("cuda_ad_rgb", "scalar_rgb"), ["llvm_ad_rgb", "scalar_rgb"], "scalar_rgb"),  # no libLLVM
    ("auto", True, ("cuda_ad_rgb", "llvm_ad_rgb"), ["auto"], "cuda_ad_rgb"),  # --resources GPU=1
    ("cuda_ad_rgb", False, ("cuda_ad_rgb",), ["cuda_ad_rgb"], "cuda_ad_rgb"),  # --variant applies as given
])
def test_a_worker_takes_the_gpu_only_with_a_gpu_resource(monkeypatch, requested, gpu, can, asked, variant):
    from compare.batch import remote

    monkeypatch.setattr(remote, "_machine_has_gpu", lambda: True)
    probe = _Probe(*can)
    assert remote._activate(probe, requested, gpu)["variant"] == variant  # type: ignore[arg-type]
    assert probe.asked == asked


@pytest.mark.slow
def test_real_renderers_on_a_local_cluster_are_bit_identical_to_one_job(tmp_path, mi):
    """The one test with the real renderers: each worker probes its variant once and renders what --jobs 1 does."""
    scenes = scene_dir(tmp_path, ("a", "b"))

    def batch(out: Path, *more: str) -> subprocess.CompletedProcess:
        argv = [sys.executable, "-m", "compare", "run", str(scenes), "--out", str(out), "--no-report", *more]
        return subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=300)

    one, cluster = tmp_path / "one", tmp_path / "cluster"
    r = batch(one)
    assert r.returncode == 0, r.stderr
    r = batch(cluster, "--scheduler", "local:2")
    assert r.returncode == 0, r.stderr
    assert f"2 worker(s) ready ({mi.variant()} ×2)" in r.stderr
    assert_same_results(results(cluster), results(one))
    for js in cluster.glob("*/*.json"):
        assert json.loads(js.read_text())["metadata"]["variant"] == mi.variant()


def test_a_worker_without_the_scene_files_rebuilds_the_scene_from_the_task(tmp_path):
    """The task carries the scene as parsed and its mesh files: a worker lacking them writes them into its scratch
    folder, laid out as the scene names them (``../`` included), and gets the client's digest."""
    from compare.batch.cluster import _mesh_files, _thaw
    from compare.batch.planning import Entry
    from compare.batch.remote import PointTask, task_scene
    from compare.scene import load_scene

    folder = _scenes(tmp_path)
    sub = folder / "sub"
    mesh = json.loads(json.dumps(tiny_scene("n")))
    mesh["objects"][0] = {"name": "ball", "shape": "mesh", "file": "../meshes/tri.obj", "material": "red"}
    for path in (write_scene(folder / "m.toml", _mesh_scene()), write_scene(sub / "n.toml", mesh)):
        scene = load_scene(path)
        files = _mesh_files(scene)
        assert [f.name for f in files] == [scene.raw["objects"][0]["file"]]
        task = PointTask(Entry(scene.name, str(path), stem=scene.name, digest=scene.digest), _thaw(scene.raw),
                         str(scene.source), str(tmp_path / "not-on-this-worker"), scene.digest, files)
        scratch = tmp_path / f"scratch-{scene.name}"
        rebuilt = task_scene(task, str(scratch))
        assert rebuilt.digest == scene.digest and rebuilt.source == scene.source
        assert list(scratch.rglob("tri.obj")), "the mesh file was written into the scratch folder"
        # a worker that has the files (a shared or copied tree) reads them where they are
        here = PointTask(task.entry, task.raw, task.source, str(scene.base_dir), scene.digest, files)
        assert task_scene(here, str(tmp_path / "unused")).digest == scene.digest
        assert not (tmp_path / "unused").exists()


def _mesh_scene() -> dict:
    mesh = tiny_scene("m")
    mesh["objects"][0] = {"name": "ball", "shape": "mesh", "file": "meshes/tri.obj", "material": "red"}
    return mesh
