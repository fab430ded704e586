"""``lightgap run --scheduler tcp://…``: a real ``dask scheduler`` and ``dask worker`` processes on 127.0.0.1.

A batch completes; a worker SIGKILLed mid-point is replaced and the batch still completes with every point; the
client SIGKILLed leaves every written point intact and the rerun renders only the missing ones (counted from the
renders the fake backend logs); a wrong or dropped scheduler is one clear line, no traceback; a worker whose
lightgap code differs from the client's is refused. Every process is bound to 127.0.0.1, on free ports, with
timeouts, and killed (its whole process group) when the test ends.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from batch_helpers import (ROOT, assert_same_results, ctrl_c_able, fake_env, last_run, results, run, run_argv,  # noqa: E402
                           scene_dir, temporaries)
from fake_backend import FakeBackend  # noqa: E402

from compare.errors import VariantError  # noqa: E402

pytest.importorskip("distributed")
pytestmark = pytest.mark.slow  # real scheduler and worker processes: minutes, not seconds

HOST = "127.0.0.1"
DELAY = 0.8  # seconds per fake reference render on the workers


def _free_port() -> int:
    with socket.socket() as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


def _wait_until(check, timeout: float, what: str, step: float = 0.1):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = check()
        if value:
            return value
        time.sleep(step)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")


class Cluster:
    """A ``dask scheduler`` and its ``dask worker`` processes (each with its nanny), started and killed here."""

    def __init__(self, tmp: Path) -> None:
        self.port = _free_port()
        self.address = f"tcp://{HOST}:{self.port}"
        self.tmp = tmp
        self.procs: list[subprocess.Popen] = []
        self.log = tmp / "renders.log"
        self.scheduler = self._start("scheduler", [sys.executable, "-m", "distributed.cli.dask_scheduler",
                                                   "--host", HOST, "--port", str(self.port), "--no-dashboard"],
                                     fake_env())
        _wait_until(self._listening, 60, f"the scheduler on {self.address}")

    def _start(self, name: str, argv: list[str], env: dict) -> subprocess.Popen:
        log = open(self.tmp / f"{name}-{len(self.procs)}.log", "w")  # closed here, kept open by the process
        proc = subprocess.Popen(argv, cwd=self.tmp, env=env, stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True)
        log.close()
        self.procs.append(proc)
        return proc

    def _listening(self) -> bool:
        with contextlib.suppress(OSError), socket.create_connection((HOST, self.port), timeout=1):
            return True
        return False

    def worker(self, name: str, env: dict | None = None) -> subprocess.Popen:
        return self._start(name, [sys.executable, "-m", "distributed.cli.dask_worker", self.address,
                                  "--host", HOST, "--nthreads", "1", "--no-dashboard", "--memory-limit", "0",
                                  "--death-timeout", "30", "--name", name], env or fake_env())

    def wait_for_workers(self, n: int) -> None:
        from distributed import Client

        with Client(self.address, timeout=20) as c:
            c.wait_for_workers(n, timeout=90)

    def wait_until_quiet(self) -> None:
        """Until the scheduler holds no task (a killed client's last points have run out)."""
        from distributed import Client

        with Client(self.address, timeout=20) as c:
            _wait_until(lambda: c.run_on_scheduler(lambda dask_scheduler: not dask_scheduler.tasks), 60,
                        "the scheduler to forget the killed client's tasks", step=0.3)

    def close(self) -> None:
        for proc in reversed(self.procs):
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, signal.SIGKILL)
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(10)


def _renders(log: Path, since: int = 0) -> list[tuple[int, str]]:
    """(pid, scene) of every fake reference render logged after line ``since``."""
    if not log.exists():
        return []
    lines = log.read_text().splitlines()[since:]
    return [(int(pid), name) for pid, name, what in (line.split() for line in lines) if what == "reference"]


def _count(log: Path) -> int:
    return len(log.read_text().splitlines()) if log.exists() else 0


@contextlib.contextmanager
def _client(scenes: Path, out: Path, address: str):
    """``lightgap run --scheduler ADDRESS`` started in the background (its stderr piped); killed if still running."""
    proc = subprocess.Popen(run_argv(scenes, out, "--scheduler", address, "--no-report"), cwd=ROOT, env=fake_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, preexec_fn=ctrl_c_able)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A scheduler and two workers whose fake renders take DELAY seconds each and are logged."""
    tmp = tmp_path_factory.mktemp("cluster")
    c = Cluster(tmp)
    try:
        env = fake_env(LIGHTGAP_FAKE_DELAY=DELAY, LIGHTGAP_FAKE_LOG=c.log)
        c.worker("w1", env)
        c.worker("w2", env)
        c.wait_for_workers(2)
        yield c
    finally:
        c.close()


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    """Six tiny scenes rendered with --jobs 1: what every cluster run must reproduce bit for bit."""
    tmp = tmp_path_factory.mktemp("clean")
    scenes = scene_dir(tmp, ("a", "b", "c", "d", "e", "f"))
    r = run(scenes, tmp / "out", "--no-report")
    assert r.returncode == 0, r.stderr
    return scenes, results(tmp / "out")


def test_a_batch_on_a_scheduler_completes_bit_identical_to_one_job(tmp_path, cluster, clean):
    scenes, expected = clean
    out = tmp_path / "out"
    r = run(scenes, out, "--scheduler", cluster.address, "--no-report", timeout=180)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    assert f"the Dask scheduler at {cluster.address}: 2 worker(s) ready (fake ×2)" in r.stderr
    # the progress of one machine, from the futures: each point's start (a worker's event) and its end
    for n in expected:
        assert f"lightgap: rendering {n} (" in r.stderr, r.stderr
    assert [f"[{i}/6]" in r.stderr for i in range(1, 7)] == [True] * 6, r.stderr
    assert_same_results(results(out), expected)
    assert len({d["worker"] for d in last_run(out)["entry_seconds"].values()}) == 2


def test_a_worker_killed_mid_point_is_replaced_and_the_batch_completes(tmp_path, cluster, clean):
    scenes, expected = clean
    out = tmp_path / "out"
    since = _count(cluster.log)
    with _client(scenes, out, cluster.address) as proc:
        pid, victim = _wait_until(lambda: next(iter(_renders(cluster.log, since)), None), 60, "a first render")
        time.sleep(DELAY / 3)  # mid-point
        os.kill(pid, signal.SIGKILL)  # the worker process (its nanny starts a new one)
        _, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err
    assert "Traceback" not in err
    assert sorted(last_run(out)["rendered"]) == sorted(f"{n}/{n}" for n in expected)
    assert_same_results(results(out), expected)
    renders = [name for _, name in _renders(cluster.log, since)]
    assert renders.count(victim) == 2, renders  # the killed point was rendered again, elsewhere
    cluster.wait_for_workers(2)  # the nanny's new worker is back for the next tests


def test_the_client_killed_keeps_every_written_point_and_the_rerun_renders_only_the_rest(tmp_path, cluster, clean):
    scenes, expected = clean
    out = tmp_path / "out"
    with _client(scenes, out, cluster.address) as proc:
        _wait_until(lambda: len(list(out.glob("*/*.json"))) >= 2, 90, "two finished points")
        proc.kill()
        proc.communicate(timeout=30)
    cluster.wait_until_quiet()
    finished = results(out)  # every written point is whole: its EXR matches its JSON's key and hash
    assert 2 <= len(finished) < len(expected)
    assert_same_results(finished, {k: expected[k] for k in finished})
    for p in out.rglob("*.json"):
        json.loads(p.read_text())  # at most a hidden temporary (the next run removes it), no half-written file

    since = _count(cluster.log)
    r = run(scenes, out, "--scheduler", cluster.address, "--no-report", timeout=180)
    assert r.returncode == 0, r.stderr
    missing = sorted(set(expected) - set(finished))
    assert sorted(last_run(out)["rendered"]) == [f"{n}/{n}" for n in missing]
    assert sorted(name for _, name in _renders(cluster.log, since)) == missing  # counted, not timed
    assert_same_results(results(out), expected)
    assert temporaries(out) == []


def test_a_wrong_scheduler_address_is_one_clear_error_and_the_folder_is_untouched(tmp_path, clean):
    scenes, expected = clean
    out = tmp_path / "out"
    assert run(scenes, out, "--no-report").returncode == 0
    before = (out / "batch.json").read_text()
    address = f"tcp://{HOST}:{_free_port()}"
    r = run(scenes, out, "--scheduler", address, "--no-report", env=fake_env(LIGHTGAP_DASK_TIMEOUT=2), timeout=60)
    assert r.returncode == 1, r.stderr
    assert f"cannot reach the Dask scheduler at {address}" in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert (out / "batch.json").read_text() == before
    assert_same_results(results(out), expected)


def test_a_scheduler_lost_mid_run_fails_the_rest_with_its_address_and_keeps_the_finished(tmp_path, clean):
    scenes, expected = clean
    out = tmp_path / "out"
    c = Cluster(tmp_path)
    try:
        c.worker("w1", fake_env(LIGHTGAP_FAKE_DELAY=1.0))
        c.wait_for_workers(1)
        with _client(scenes, out, c.address) as proc:
            _wait_until(lambda: list(out.glob("*/*.json")), 90, "a first finished point")
            os.killpg(c.scheduler.pid, signal.SIGKILL)
            _, err = proc.communicate(timeout=90)
    finally:
        c.close()
    assert proc.returncode == 1, err
    assert "Traceback" not in err
    assert f"lost the connection to the Dask scheduler at {c.address} mid-run" in err
    finished = results(out)
    assert finished and len(finished) < len(expected)
    assert_same_results(finished, {k: expected[k] for k in finished})
    tables = json.loads((out / "metrics.json").read_text())
    assert len(tables["failures"]) == len(expected) - len(finished)
    assert all(c.address in f["reason"] for f in tables["failures"])
    assert temporaries(out) == []


def test_a_worker_with_other_lightgap_code_is_refused(tmp_path, clean):
    scenes, expected = clean
    other = tmp_path / "other"
    shutil.copytree(ROOT / "compare", other / "compare", ignore=shutil.ignore_patterns("__pycache__"))
    with open(other / "compare" / "lobes.py", "a") as f:
        f.write("\n# another lightgap: its results would not be this code's\n")
    skewed = fake_env()
    skewed["PYTHONPATH"] = os.pathsep.join([str(other), skewed["PYTHONPATH"]])
    c = Cluster(tmp_path)
    try:
        c.worker("skewed", skewed)
        c.wait_for_workers(1)
        r = run(scenes, tmp_path / "alone", "--scheduler", c.address, "--no-report", timeout=120)
        assert r.returncode == 1, r.stderr
        assert f"no worker of the Dask scheduler at {c.address} can render this batch" in r.stderr
        assert "its lightgap code (the cache keys' fingerprint)" in r.stderr and "Traceback" not in r.stderr
        assert not list((tmp_path / "alone").glob("*/*.json"))

        c.worker("good")
        c.wait_for_workers(2)
        out = tmp_path / "out"
        r = run(scenes, out, "--scheduler", c.address, "--no-report", timeout=120)
        assert r.returncode == 0, r.stderr
        assert "is refused: its lightgap code" in r.stderr
        assert len({d["worker"] for d in last_run(out)["entry_seconds"].values()}) == 1
        assert_same_results(results(out), expected)
    finally:
        c.close()


def test_ctrl_c_cancels_the_outstanding_points_and_keeps_the_finished(tmp_path, cluster, clean):
    scenes, expected = clean
    out = tmp_path / "out"
    since = _count(cluster.log)
    with _client(scenes, out, cluster.address) as proc:
        _wait_until(lambda: len(list(out.glob("*/*.json"))) >= 2, 90, "two finished points")
        time.sleep(DELAY / 3)  # inside the next points' renders
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "interrupted: the finished scene points are kept" in err
    assert last_run(out)["interrupted"] is True
    finished = results(out)
    assert 2 <= len(finished) < len(expected)
    assert_same_results(finished, {k: expected[k] for k in finished})
    cluster.wait_until_quiet()  # the client's tasks are gone from the scheduler
    time.sleep(2 * DELAY)       # and no worker starts another of them
    rendered = [name for _, name in _renders(cluster.log, since)]
    assert len(rendered) < len(expected), rendered  # the points not yet started were never rendered
    assert set(finished) <= set(rendered)

    since = _count(cluster.log)
    r = run(scenes, out, "--scheduler", cluster.address, "--no-report", timeout=180)
    assert r.returncode == 0, r.stderr
    missing = sorted(set(expected) - set(finished))
    assert sorted(name for _, name in _renders(cluster.log, since)) == missing
    assert_same_results(results(out), expected)


class VariantBackend(FakeBackend):
    """The fake renderers with Mitsuba's variant choice: ``LIGHTGAP_TEST_VARIANTS`` are those this worker can run
    (the first is ``auto``'s; without libLLVM a worker has only ``scalar_rgb``); the variant is the point's."""

    variant = ""

    def activate(self, variant: str) -> dict[str, str]:
        can = os.environ.get("LIGHTGAP_TEST_VARIANTS", "llvm_ad_rgb,scalar_rgb").split(",")
        chosen = can[0] if variant == "auto" else variant
        if chosen not in can:
            raise VariantError(f"the variant {chosen} does not work on this machine")
        self.variant = chosen
        return {**super().activate(variant), "variant": chosen}

    def render_reference(self, scene, *, target_error=None):
        return dataclasses.replace(super().render_reference(scene, target_error=target_error), variant=self.variant)


def test_each_worker_renders_with_its_own_variant_and_variant_applies_to_every_worker(tmp_path, clean):
    scenes, expected = clean
    backend = "test_dask_cluster:VariantBackend"
    c = Cluster(tmp_path)
    try:
        c.worker("llvm", fake_env(LIGHTGAP_FAKE_DELAY=0.3))
        c.worker("scalar", fake_env(LIGHTGAP_FAKE_DELAY=0.3, LIGHTGAP_TEST_VARIANTS="scalar_rgb"))  # no libLLVM
        c.wait_for_workers(2)
        out = tmp_path / "auto"
        r = run(scenes, out, "--scheduler", c.address, "--no-report", "--backend", backend, timeout=120)
        assert r.returncode == 0, r.stderr
        assert "2 worker(s) ready (" in r.stderr and "llvm_ad_rgb ×1" in r.stderr and "scalar_rgb ×1" in r.stderr
        assert "renders with Mitsuba's scalar_rgb variant (much slower)" in r.stderr
        details = last_run(out)["entry_seconds"]
        by_worker: dict[str, set] = {}
        for eid, d in details.items():
            name, _, stem = eid.partition("/")
            meta = json.loads((out / name / f"{stem}.json").read_text())["metadata"]
            assert meta["variant"] == d["variant"]  # each point says which variant made it
            by_worker.setdefault(d["worker"], set()).add(d["variant"])
        assert sorted(map(sorted, by_worker.values())) == [["llvm_ad_rgb"], ["scalar_rgb"]]  # one per worker
        # both variants' keys are this run's cache: a rerun renders nothing
        r = run(scenes, out, "--scheduler", c.address, "--no-report", "--backend", backend, timeout=120)
        assert r.returncode == 0 and last_run(out)["rendered"] == [], r.stderr

        # --variant applies cluster-wide: the worker that cannot run it is refused, the other renders everything
        out = tmp_path / "llvm"
        r = run(scenes, out, "--scheduler", c.address, "--no-report", "--backend", backend,
                "--variant", "llvm_ad_rgb", timeout=120)
        assert r.returncode == 0, r.stderr
        assert "is refused: it cannot render: VariantError: the variant llvm_ad_rgb does not work" in r.stderr
        details = last_run(out)["entry_seconds"]
        assert len(details) == len(expected) and {d["variant"] for d in details.values()} == {"llvm_ad_rgb"}
        assert len({d["worker"] for d in details.values()}) == 1
    finally:
        c.close()
