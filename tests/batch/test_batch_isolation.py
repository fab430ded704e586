"""A scene point whose worker process crashes, aborts or is killed fails alone; nothing hangs."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from batch_helpers import ROOT, ctrl_c_able, fake_env, last_run, scene_dir  # noqa: E402

CRASH = "crash_backend:CrashBackend"
NAMES = ("a", "b", "c", "d")


def _run(scenes: Path, out: Path, *more: str, timeout: float = 120, **env) -> subprocess.CompletedProcess:
    argv = [sys.executable, "-m", "compare", "run", str(scenes), "--out", str(out), "--backend", CRASH, *more]
    return subprocess.run(argv, cwd=ROOT, env=fake_env(**env), capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize("how, says, jobs", [
    # each signal once in the default suite, with --jobs 1 and 2 between them; the other pairs are slow
    ("abort", "killed by SIGABRT", 1),                                     # a C++ terminate()
    pytest.param("abort", "killed by SIGABRT", 2, marks=pytest.mark.slow),
    pytest.param("kill", "killed by SIGKILL", 1, marks=pytest.mark.slow),
    ("kill", "killed by SIGKILL", 2),                                      # the out-of-memory killer
    pytest.param("exit", "exited with status 255", 2, marks=pytest.mark.slow),  # a library's exit(-1)
    ("raise", "RuntimeError", 1),                                          # a Python exception
])
def test_a_crashing_point_fails_alone_and_the_batch_goes_on(tmp_path, jobs, how, says):
    scenes = scene_dir(tmp_path, NAMES)
    out = tmp_path / "out"
    r = _run(scenes, out, "--jobs", str(jobs), LIGHTGAP_CRASH=f"b:{how}")
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr
    run = last_run(out)
    assert sorted(run["rendered"]) == ["a/a", "c/c", "d/d"], r.stderr
    assert list(run["failed"]) == ["b/b"]
    reason = run["failed"]["b/b"]
    assert says in reason
    if how != "raise":  # what the dying process printed is quoted
        assert f"crash_backend: {how} while rendering b" in reason
    # the report and the tables were written, and say what failed and why
    tables = json.loads((out / "metrics.json").read_text())
    assert sorted(s["scene"] for s in tables["scenes"]) == ["a", "c", "d"]
    assert [f["scene"] for f in tables["failures"]] == ["b"] and says in tables["failures"][0]["reason"]
    index = (out / "index.html").read_text()
    assert "SIG" in index or "status 255" in index or "RuntimeError" in index
    assert "1 failed" in r.stderr.splitlines()[-1]


def test_every_point_crashing_still_writes_the_report(tmp_path):
    scenes = scene_dir(tmp_path, ("a", "b"))
    out = tmp_path / "out"
    r = _run(scenes, out, "--jobs", "2", LIGHTGAP_CRASH="a:abort,b:kill")
    assert r.returncode == 1, r.stderr
    assert sorted(last_run(out)["failed"]) == ["a/a", "b/b"]
    assert (out / "index.html").is_file()


def test_the_rerun_renders_only_the_point_that_crashed(tmp_path):
    scenes = scene_dir(tmp_path, ("a", "b", "c"))
    out = tmp_path / "out"
    assert _run(scenes, out, LIGHTGAP_CRASH="b:abort").returncode == 1
    r = _run(scenes, out)
    assert r.returncode == 0, r.stderr
    assert last_run(out)["rendered"] == ["b/b"]
    assert sorted(last_run(out)["cached"]) == ["a/a", "c/c"]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_an_interrupted_parallel_batch_stops_promptly_and_leaves_no_worker(tmp_path, sig):
    scenes = scene_dir(tmp_path, NAMES)
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "compare", "run", str(scenes), "--out", str(out), "--backend", CRASH,
            "--jobs", "2"]
    proc = subprocess.Popen(argv, cwd=ROOT, env=fake_env(LIGHTGAP_FAKE_DELAY=30), stderr=subprocess.PIPE,
                            stdout=subprocess.DEVNULL, text=True, preexec_fn=ctrl_c_able)
    try:
        deadline = time.monotonic() + 60
        for line in proc.stderr:  # wait until both workers render
            if "rendering b " in line or time.monotonic() > deadline:
                break
        children = _children(proc.pid)
        assert children, "the batch started no worker process"
        t = time.monotonic()
        proc.send_signal(sig)
        code = proc.wait(30)
        assert time.monotonic() - t < 20
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert code == 130
    time.sleep(0.5)
    assert not [pid for pid in children if Path(f"/proc/{pid}").exists() and _state(pid) != "Z"]
    assert last_run(out)["interrupted"] is True


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        text = (task / "children").read_text().split()
        out += [int(x) for x in text]
    return out


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "Z"
