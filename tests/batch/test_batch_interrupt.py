"""Interrupting a batch (SIGINT, SIGKILL) keeps every finished point intact, and the rerun resumes."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from batch_helpers import (ROOT, assert_same_results, ctrl_c_able, fake_env, last_run, results, run, run_argv,  # noqa: E402
                     scene_dir, temporaries)

NAMES = ("a", "b", "c", "d")
DELAY = 1.2  # seconds per fake reference render: the window in which the batch is interrupted


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    """The same batch, never interrupted: what the resumed runs must reproduce exactly."""
    tmp = tmp_path_factory.mktemp("clean")
    scenes = scene_dir(tmp, NAMES)
    out = tmp / "out"
    r = run(scenes, out)
    assert r.returncode == 0, r.stderr
    return scenes, results(out)


def _interrupt(scenes: Path, out: Path, sig: int, log: Path) -> tuple[int, list[str]]:
    """Start a batch, wait until the third point is being rendered, send ``sig``; (exit code, log lines)."""
    proc = subprocess.Popen(run_argv(scenes, out), cwd=ROOT, env=fake_env(LIGHTGAP_FAKE_DELAY=DELAY, LIGHTGAP_FAKE_LOG=log),
                            stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, preexec_fn=ctrl_c_able)
    lines: list[str] = []
    third = threading.Event()

    def reader():
        for line in proc.stderr:
            lines.append(line.rstrip("\n"))
            if line.startswith(f"lightgap: rendering {NAMES[2]} "):
                third.set()

    t = threading.Thread(target=reader, daemon=True)
    t.start()
    try:
        assert third.wait(60), "the batch never started its third point:\n" + "\n".join(lines)
        time.sleep(0.3)  # well inside the third point's render
        proc.send_signal(sig)
        code = proc.wait(60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    t.join(10)
    return code, lines


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["SIGINT", "SIGKILL"])
def test_interrupted_batch_keeps_finished_points_and_resumes(tmp_path, clean, sig):
    scenes, expected = clean
    out = tmp_path / "out"
    log = tmp_path / "renders.log"
    code, lines = _interrupt(scenes, out, sig, log)

    if sig == signal.SIGINT:
        assert code == 130, "\n".join(lines)
        assert last_run(out)["interrupted"] is True
        assert (out / "index.html").is_file() and (out / "metrics.json").is_file()
    else:
        assert code == -signal.SIGKILL
    # the two finished points are intact and equal to the uninterrupted run's; nothing partial is left
    finished = results(out)
    assert sorted(finished) == ["a", "b"]
    assert_same_results(finished, {k: expected[k] for k in ("a", "b")})
    assert temporaries(out) == []
    assert not (out / "c" / "c.json").exists()
    for p in out.rglob("*.json"):
        json.loads(p.read_text())  # every JSON on disk parses: none is half-written

    # the rerun renders only what was not finished, and gives the uninterrupted run's results
    before = len(log.read_text().splitlines())
    r = run(scenes, out, env=fake_env(LIGHTGAP_FAKE_LOG=log))
    assert r.returncode == 0, r.stderr
    assert sorted(last_run(out)["rendered"]) == ["c/c", "d/d"]
    assert sorted(last_run(out)["cached"]) == ["a/a", "b/b"]
    assert len(log.read_text().splitlines()) - before == 2 * 2  # local + reference, for c and d
    assert_same_results(results(out), expected)
    assert temporaries(out) == []

    # and a rerun with nothing changed renders nothing
    before = len(log.read_text().splitlines())
    r = run(scenes, out, env=fake_env(LIGHTGAP_FAKE_LOG=log))
    assert r.returncode == 0, r.stderr
    assert last_run(out)["rendered"] == []
    assert len(log.read_text().splitlines()) == before
    assert "0 rendered, 4 cached, 0 failed" in r.stderr
