"""--jobs (parallel processes), the progress bar on a terminal and plain log lines otherwise."""

from __future__ import annotations

import io
import logging
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from batch_helpers import FAKE, HERE, assert_same_results, fake_env, last_run, results, run, scene_dir  # noqa: E402

from compare.batch import run_batch  # noqa: E402


def test_parallel_jobs_give_the_same_results(tmp_path):
    scenes = scene_dir(tmp_path, ("a", "b", "c"))
    serial, parallel = tmp_path / "serial", tmp_path / "parallel"
    assert run(scenes, serial).returncode == 0
    r = run(scenes, parallel, "--jobs", "2", env=fake_env(LIGHTGAP_FAKE_DELAY=0.2))
    assert r.returncode == 0, r.stderr
    assert sorted(last_run(parallel)["rendered"]) == ["a/a", "b/b", "c/c"]
    assert_same_results(results(serial), results(parallel))
    r = run(scenes, parallel, "--jobs", "2")
    assert last_run(parallel)["rendered"] == []


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_bar_on_a_terminal_and_log_lines_otherwise(tmp_path, caplog, monkeypatch):
    monkeypatch.syspath_prepend(str(HERE))
    scenes = scene_dir(tmp_path, ("a", "b"))
    term = _Terminal()
    run_batch([scenes], out=tmp_path / "t", backend=FAKE, stream=term)
    text = term.getvalue()
    assert "2/2" in text and "100%" in text
    caplog.set_level(logging.INFO, logger="compare.batch")
    plain = io.StringIO()
    run_batch([scenes], out=tmp_path / "p", backend=FAKE, stream=plain)
    assert plain.getvalue() == ""
    lines = [r.getMessage() for r in caplog.records]
    assert any(line.startswith("[1/2] a: rendered in") and "ETA" in line for line in lines)
    assert any(line.startswith("[2/2] b: rendered in") for line in lines)


def test_output_folder_in_use_is_refused(tmp_path):
    import fcntl

    from compare.batch import BatchError

    scenes = scene_dir(tmp_path, ("a",))
    out = tmp_path / "out"
    out.mkdir()
    with open(out / ".lightgap.lock", "w") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            run_batch([scenes], out=out, backend=FAKE)
        except BatchError as e:
            assert "being written by another lightgap run" in str(e)
        else:
            raise AssertionError("a locked output folder was written")
