"""Errors of ``fdi bench``, ``fdi reproduce`` and ``fdi figures``: one line, a status, no debris.

Unwritable output folders, an unreachable Dask scheduler, a user's method that
fails inside a job, and ``--debug``, which shows the traceback instead.
"""

from __future__ import annotations

import pickle
import tempfile
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

import fdi.bench.reproduce
from fdi.bench import runner
from fdi.bench.jobs import Job, describe_job
from fdi.bench.registry import register, register_dataset, unregister
from fdi.cli import main
from fdi.exceptions import JobError, ParameterError, SchedulerError


def _split(rng: np.random.Generator, n_records: int) -> SimpleNamespace:
    g = np.repeat(np.arange(n_records), 4)
    y = np.repeat(np.arange(n_records) % 2, 4)
    X = rng.standard_normal((g.size, 8, 2)) + y[:, None, None]
    return SimpleNamespace(X=X, y=y, groups=g, records=[])


def _tiny(*, seed: int, snr_db: Any, condition: str) -> SimpleNamespace:
    """A two-class data set of random windows, instant to build."""
    rng = np.random.default_rng([seed, 99])
    return SimpleNamespace(
        train=_split(rng, 6),
        val=_split(rng, 2),
        test=_split(rng, 4),
        class_names=("healthy", "fault"),
        snr_db=snr_db,
        fs=100.0,
        window_len=8,
    )


class Mean:
    """Class 1 when the window mean exceeds ``cut``; ``mode`` makes it misbehave."""

    def __init__(self, mode: str = "ok") -> None:
        self.mode = mode

    def fit(self, X: np.ndarray, y: np.ndarray) -> Mean:
        if self.mode == "fit-raises":
            raise RuntimeError("singular matrix in my detector")
        return self

    def predict(self, X: np.ndarray) -> np.ndarray:
        score = X.mean(axis=(1, 2))
        if self.mode == "predict-nan":
            return np.full(len(X), np.nan)
        if self.mode == "predict-str":
            return np.where(score > 0.5, "fault", "healthy")
        if self.mode == "predict-short":
            return (score[:-1] > 0.5).astype(int)
        if self.mode == "predict-raises":
            raise KeyError("channel 'speed'")
        return (score > 0.5).astype(int)


@pytest.fixture(autouse=True)
def _tiny_registry() -> Any:
    register("err-mean", Mean, family="user", overwrite=True)
    register_dataset("err-tiny", _tiny, overwrite=True)
    yield
    unregister("err-mean")


def _suite(tmp_path: Path, mode: str = "ok") -> Path:
    path = tmp_path / "s.toml"
    path.write_text(
        '[suite]\nname = "errs"\n[data]\npresets = ["err-tiny"]\nsnr_db = [30]\nseeds = [3]\n'
        "[metrics]\nlatency = false\ndelay = false\n"
        f'[[methods]]\nname = "err-mean"\nparams = {{ mode = "{mode}" }}\n',
        encoding="utf-8",
    )
    return path


def _one_line(err: str, command: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"fdi {command}: error: "), err
    return lines[0]


# ------------------------------------------------------------ output folders
def test_bench_runs_with_the_tiny_method(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "r"
    assert main(["bench", str(_suite(tmp_path)), "--out", str(out), "--quiet", "--jobs", "1"]) == 0
    assert (out / "results.csv").is_file()
    assert capsys.readouterr().err == ""


def _blocker(tmp_path: Path) -> Path:
    f = tmp_path / "a-file"
    f.write_text("not a folder", encoding="utf-8")
    return f / "sub"


@pytest.mark.parametrize(
    "argv",
    [
        lambda s, out: ["bench", s, "--out", out, "--quiet", "--jobs", "1"],
        lambda s, out: ["reproduce", "--out", out, "--quiet", "--jobs", "1"],
        lambda s, out: ["figures", str(Path(s).parent), "--out", out],
    ],
    ids=["bench", "reproduce", "figures"],
)
def test_out_under_a_file(argv: Any, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = _blocker(tmp_path)
    args = argv(str(_suite(tmp_path)), str(out))
    assert main(args) == 2
    line = _one_line(capsys.readouterr().err, args[0])
    assert f"--out: cannot create directory {str(out)!r}: Not a directory" in line


@pytest.mark.parametrize("command", ["bench", "reproduce"])
def test_out_not_writable_leaves_nothing(
    command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: Any
) -> None:
    def refuse(*args: Any, **kwargs: Any) -> Any:
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(tempfile, "TemporaryFile", refuse)
    out = tmp_path / "new" / "r"
    args = [command, "--out", str(out), "--quiet", "--jobs", "1"]
    if command == "bench":
        args.insert(1, str(_suite(tmp_path)))
    assert main(args) == 2
    line = _one_line(capsys.readouterr().err, command)
    assert f"--out: directory {str(out)!r} is not writable: Permission denied" in line
    assert not (tmp_path / "new").exists()


def test_os_error_while_writing_names_the_path(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: Any
) -> None:
    target = tmp_path / "res" / "figures" / "table3.png"

    def fail(results: Any, dest: Any) -> Any:
        raise PermissionError(13, "Permission denied", str(target))

    monkeypatch.setattr(fdi.bench.reproduce, "make_figures", fail)
    (tmp_path / "res").mkdir()
    assert main(["figures", str(tmp_path / "res")]) == 1
    line = _one_line(capsys.readouterr().err, "figures")
    assert line == f"fdi figures: error: Permission denied: {str(target)!r}"
    assert not (tmp_path / "res" / "figures").exists()  # the empty folder it made is gone
    with pytest.raises(PermissionError, match="Permission denied"):
        main(["--debug", "figures", str(tmp_path / "res")])


def test_figures_parameter_error_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: Any
) -> None:
    def truncated(results: Any, dest: Any) -> Any:
        raise ParameterError("results.csv in 'res' is truncated\n(line 7 of 12)")

    monkeypatch.setattr(fdi.bench.reproduce, "make_figures", truncated)
    (tmp_path / "res").mkdir()
    assert main(["figures", str(tmp_path / "res")]) == 2
    line = _one_line(capsys.readouterr().err, "figures")
    assert line.endswith("results.csv in 'res' is truncated (line 7 of 12)")


# ------------------------------------------------------------------ scheduler
def test_unreachable_scheduler(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: Any
) -> None:
    pytest.importorskip("distributed")
    monkeypatch.setattr(runner, "SCHEDULER_TIMEOUT_S", 0.5)
    out = tmp_path / "r"
    suite = str(_suite(tmp_path))
    argv = ["bench", suite, "--out", str(out), "--quiet", "--scheduler", "tcp://127.0.0.1:1"]
    rc = main(argv)
    assert rc == 2
    line = _one_line(capsys.readouterr().err, "bench")
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:1 within 0.5 s" in line
    assert not out.exists()


def test_unreachable_scheduler_api(tmp_path: Path, monkeypatch: Any) -> None:
    pytest.importorskip("distributed")
    from fdi.bench.suite import load_suite

    monkeypatch.setattr(runner, "SCHEDULER_TIMEOUT_S", 0.5)
    jobs = load_suite(_suite(tmp_path)).jobs()
    with pytest.raises(SchedulerError, match=r"at tcp://127\.0\.0\.1:1 within 0\.5 s"):
        runner.run_jobs(jobs, tmp_path / "r", scheduler="tcp://127.0.0.1:1", progress=False)
    assert not (tmp_path / "r" / "cache").exists()


# ---------------------------------------------------------------- method errors
@pytest.mark.parametrize(
    ("mode", "what"),
    [
        ("fit-raises", "fit raised RuntimeError: singular matrix in my detector"),
        ("predict-raises", "predict raised KeyError: \"channel 'speed'\""),
        ("predict-nan", "predict returned 16 non-finite value(s) (NaN or inf)"),
        ("predict-str", "predict returned dtype <U7, expected integer class labels"),
        ("predict-short", "predict returned shape (15,), expected (16,)"),
    ],
)
def test_method_error_names_method_and_job(
    mode: str, what: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "r"
    assert (
        main(["bench", str(_suite(tmp_path, mode)), "--out", str(out), "--quiet", "--jobs", "1"])
        == 2
    )
    line = _one_line(capsys.readouterr().err, "bench")
    assert "method 'err-mean' in job " in line
    assert "(suite 'errs', preset 'err-tiny', condition 'nominal', seed 3, snr_db 30" in line
    assert what in line
    assert not out.exists()  # nothing finished: no folder left behind


def test_method_error_with_debug_shows_the_original(tmp_path: Path) -> None:
    argv = ["--debug", "bench", str(_suite(tmp_path, "fit-raises")), "--out", str(tmp_path / "r")]
    with pytest.raises(JobError, match="method 'err-mean' in job") as info:
        main([*argv, "--quiet", "--jobs", "1"])
    assert isinstance(info.value.__cause__, RuntimeError)


def test_job_error_survives_pickling() -> None:
    job = Job(suite="s", study="t", method="m", label="M", seed=2, snr_db=10.0)
    err = JobError(f"{describe_job(job)}: fit raised ValueError: x")
    back = pickle.loads(pickle.dumps(err))
    assert isinstance(back, JobError) and isinstance(back, ValueError)
    assert str(back) == str(err)
    assert describe_job(job).startswith(f"method 'm' in job {job.key} (suite 's', preset")


def test_job_error_in_api_keeps_the_cause(tmp_path: Path) -> None:
    from fdi.bench.suite import load_suite

    jobs = load_suite(_suite(tmp_path, "predict-raises")).jobs()
    with pytest.raises(JobError, match="predict raised KeyError") as info:
        runner.run_jobs(jobs, tmp_path / "r", progress=False)
    assert isinstance(info.value.__cause__, KeyError)
