"""Local worker processes of the harness die with the process that dispatched them."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from fdi.bench import runner

pytestmark = pytest.mark.skipif(
    not sys.platform.startswith("linux"), reason="reads process states from /proc"
)

# A method and a data set whose loader blocks, importable by the workers (by module name).
_MODULE = """
import os
import time
from pathlib import Path

from fdi.bench.registry import register, register_dataset

DISPATCHER = str(os.getpid()) == os.environ["FDI_TEST_DISPATCHER"]


def load(*, seed, snr_db, condition):
    Path(os.environ["FDI_TEST_MARKERS"], f"{os.getpid()}").write_text(str(seed))
    time.sleep(120)  # far longer than the test: only the watchdog ends it early
    raise RuntimeError("unreachable")


class Sleepy:
    def fit(self, X, y):
        return self

    def predict(self, X):
        return X[:, 0, 0] * 0


if DISPATCHER:  # the workers get the factory itself, by reference to this module
    register("sleepy", Sleepy, family="user", overwrite=True)
register_dataset("sleepy-data", load, overwrite=True)
"""

_SUITE = """
[suite]
name = "sleepy"
[data]
presets = ["sleepy-data"]
snr_db = [30]
seeds = [0, 1]
[metrics]
latency = false
delay = false
[[methods]]
name = "sleepy"
"""

_MAIN = """
import os
import sys
os.environ["FDI_TEST_DISPATCHER"] = str(os.getpid())
import sleepy_bench  # registers the method and the data set
from fdi.cli import main
sys.exit(main(sys.argv[1:]))
"""


def _state(pid: int) -> str | None:
    """Return the state letter of process ``pid`` or None if it does not exist."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return None
    return text.rsplit(")", 1)[1].split()[0]


def _alive(pid: int) -> bool:
    return _state(pid) not in (None, "Z", "X")  # a zombie has stopped running


def _children(pid: int) -> list[int]:
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(entry.name))
    return out


def _wait(predicate: Callable[[], bool], timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.1)
    return bool(predicate())


@pytest.mark.slow
def test_sigkill_of_the_main_process_ends_its_workers(tmp_path: Path) -> None:
    (tmp_path / "sleepy_bench.py").write_text(_MODULE)
    (tmp_path / "main.py").write_text(_MAIN)
    (tmp_path / "sleepy.toml").write_text(_SUITE)
    markers = tmp_path / "markers"
    markers.mkdir()
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]),
        "FDI_TEST_MARKERS": str(markers),
    }
    cmd = [sys.executable, str(tmp_path / "main.py"), "bench", str(tmp_path / "sleepy.toml")]
    cmd += ["--out", str(tmp_path / "out"), "--jobs", "2", "--quiet"]
    proc = subprocess.Popen(
        cmd, env=env, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    workers: list[int] = []
    try:
        started = _wait(lambda: len(list(markers.iterdir())) == 2, timeout=60)
        assert started, f"the workers did not start: {proc.poll()=}"
        workers = [int(p.name) for p in markers.iterdir()]
        assert set(workers) <= set(_children(proc.pid))
        time.sleep(2 * runner.WATCHDOG_INTERVAL_S)  # the workers are in their job
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        gone = _wait(lambda: not any(_alive(w) for w in workers), timeout=10)
        assert gone, {w: _state(w) for w in workers}
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for w in workers:  # leave nothing running if the check failed
            if _alive(w):
                os.kill(w, signal.SIGKILL)
        if proc.stderr is not None:
            proc.stderr.close()


def test_watchdog_thread_exits_when_reparented(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[int] = []

    def fake_exit(code: int) -> None:
        calls.append(code)
        raise SystemExit(code)

    monkeypatch.setattr(os, "_exit", fake_exit)
    with pytest.raises(SystemExit):
        runner._watch_parent(os.getppid() + 10**7, 0.01)
    assert calls == [1]


def test_watchdog_only_in_children_of_the_dispatcher(monkeypatch: pytest.MonkeyPatch) -> None:
    started: list[tuple[object, ...]] = []

    class FakeThread:
        def __init__(self, *, target: object, args: tuple[object, ...], **kw: object) -> None:
            started.append(args)

        def start(self) -> None:
            pass

    def fake_exit(code: int) -> None:
        raise SystemExit(code)

    monkeypatch.setattr(runner, "_WATCHDOG", {})
    monkeypatch.setattr(threading, "Thread", FakeThread)
    monkeypatch.setattr(os, "_exit", fake_exit)
    runner._ensure_watchdog(None)  # serial run or a Dask worker
    runner._ensure_watchdog(os.getpid())  # the dispatcher itself
    assert started == []
    with pytest.raises(SystemExit, match="1"):  # the dispatcher is already gone
        runner._ensure_watchdog(os.getppid() + 10**7)
    assert started == []
    runner._ensure_watchdog(os.getppid())  # a child of the dispatcher: once per process
    runner._ensure_watchdog(os.getppid())
    assert started == [(os.getppid(), runner.WATCHDOG_INTERVAL_S)]
