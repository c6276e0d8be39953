"""The ``fdi`` command: ``simulate`` and ``dataset``, their errors and their help."""

from __future__ import annotations

import contextlib
import io
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import fdi
import fdi.datasets.motor
from fdi.cli import main, parse_fault
from fdi.data.dataset import Dataset
from fdi.data.record import load_record
from fdi.exceptions import FaultSpecError, ParameterError
from fdi.faults import Fault
from fdi.plants.dc_motor import DCMotor
from fdi.simulate import simulate

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SHORT = ["--duration", "0.2", "--fs", "2000"]
SIMULATE_OPTIONS = (
    "--plant",
    "--motor",
    "--duration",
    "--fs",
    "--seed",
    "--snr-db",
    "--fault",
    "--closed-loop",
    "--max-memory",
    "--out",
    "--plot",
)
DATASET_OPTIONS = (
    "--preset",
    "--out",
    "--seed",
    "--snr-db",
    "--noiseless",
    "--condition",
    "--straddle",
    "--records",
    "--quiet",
)
DATASET_FILES = ["manifest.json", "test.npz", "train.npz", "val.npz"]


def _files(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir())


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    rc = main(argv)
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


def _assert_error_line(err: str, command: str, match: str) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"fdi {command}: error: "), err
    assert match in lines[0], err


# ------------------------------------------------------------ parse_fault
def test_parse_fault_full_spec() -> None:
    assert parse_fault("actuator/drive/loss=0.2@1.0") == Fault(
        kind="actuator", target="drive", mode="loss", magnitude=0.2, onset=1.0
    )


def test_parse_fault_with_extras() -> None:
    f = parse_fault("software/current/dropout=0.1@1,profile=intermittent,period=0.4")
    assert f == Fault(
        kind="software",
        target="current",
        mode="dropout",
        magnitude=0.1,
        onset=1.0,
        profile="intermittent",
        period=0.4,
    )
    assert isinstance(f.onset, float) and isinstance(f.period, float)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (
            "sensor/speed/bias=0.05@2",
            Fault(kind="sensor", target="speed", mode="bias", magnitude=0.05, onset=2.0),
        ),
        (
            "sensor/speed/bias=-0.05@2",
            Fault(kind="sensor", target="speed", mode="bias", magnitude=-0.05, onset=2.0),
        ),
        (
            "electrical/winding=0.5@1,profile=incipient,ramp_time=2",
            Fault(
                kind="electrical",
                target="winding",
                mode="resistance",
                magnitude=0.5,
                onset=1.0,
                profile="incipient",
                ramp_time=2.0,
            ),
        ),
        ("mechanical/friction=1", Fault(kind="mechanical", target="friction", magnitude=1.0)),
        (
            "software/speed/frozen@0.5",
            Fault(kind="software", target="speed", mode="frozen", onset=0.5),
        ),
        (
            "actuator/drive/stuck@0.1",
            Fault(kind="actuator", target="drive", mode="stuck", onset=0.1),
        ),
        (
            "software/speed/spike=0.3@0.1,rate=0.1,duration=0.5,duty=0.2",
            Fault(
                kind="software",
                target="speed",
                mode="spike",
                magnitude=0.3,
                onset=0.1,
                rate=0.1,
                duration=0.5,
                duty=0.2,
            ),
        ),
        (
            "mechanical/load/step=0.2@1e-1",
            Fault(kind="mechanical", target="load", magnitude=0.2, onset=0.1),
        ),
    ],
)
def test_parse_fault_examples(text: str, expected: Fault) -> None:
    assert parse_fault(text) == expected


@pytest.mark.parametrize(
    ("text", "exc", "match"),
    [
        (
            "",
            ValueError,
            r"--fault must look like KIND/TARGET\[/MODE\]\[=MAGNITUDE\]\[@ONSET\]; "
            r"found ''",
        ),
        ("actuator", ValueError, r"--fault must look like .*; found 'actuator'"),
        ("actuator=0.2@1", ValueError, r"--fault must look like .*; found 'actuator=0\.2@1'"),
        (
            "actuator/drive/loss/more=0.2",
            ValueError,
            r"--fault must look like .*; found "
            r"'actuator/drive/loss/more=0\.2'",
        ),
        ("/drive/loss=0.2", ValueError, r"--fault must look like .*; found '/drive/loss=0\.2'"),
        ("actuator//loss=0.2", ValueError, r"--fault must look like .*; found 'actuator//loss"),
        (
            "actuator/drive/loss=abc@1",
            ValueError,
            r"--fault magnitude must be a number; found 'abc' in 'actuator/drive/loss=abc@1'",
        ),
        ("actuator/drive/loss=@1", ValueError, r"--fault magnitude must be a number; found ''"),
        (
            "actuator/drive/loss=0.2@soon",
            ValueError,
            r"--fault onset must be a number; found 'soon' in 'actuator/drive/loss=0\.2@soon'",
        ),
        (
            "actuator/drive/loss=0.2@1@2",
            ValueError,
            r"--fault magnitude must be a number; found '0\.2@1'",
        ),
        (
            "actuator/drive/loss=0.2@1,profile",
            ValueError,
            r"--fault extra must be key=value; found 'profile' in",
        ),
        ("actuator/drive/loss=0.2@1,", ValueError, r"--fault extra must be key=value; found ''"),
        (
            "actuator/drive/loss=0.2@1,colour=red",
            ValueError,
            r"--fault extra key must be one of profile, duration, ramp_time, period, duty, rate; "
            r"found 'colour'",
        ),
        (
            "actuator/drive/loss=0.2@1,onset=2",
            ValueError,
            r"--fault extra key must be one of .*; found 'onset'",
        ),
        (
            "actuator/drive/loss=0.2@1,period=long",
            ValueError,
            r"--fault period must be a number; found 'long'",
        ),
        (
            "actuator/drive/loss=1.5@1",
            FaultSpecError,
            r"magnitude of fault actuator/drive/loss must lie in \[0, 1\]; found 1\.5",
        ),
        ("actuator/drive/loss@1", FaultSpecError, r"magnitude is required for fault \w+/\w+/loss"),
        ("actuator/drive/loss=nan@1", ParameterError, r"magnitude must be finite; found nan"),
        ("actuator/drive/loss=0.2@-1", ParameterError, r"onset must be >= 0; found -1\.0"),
        (
            "actuator/drive/loss=0.2@1,profile=sudden",
            FaultSpecError,
            r"profile must be one of abrupt, incipient, intermittent; found 'sudden'",
        ),
        ("thermal/winding=0.2", FaultSpecError, r"Unknown fault kind 'thermal'"),
        (
            "actuator/motor=0.2",
            FaultSpecError,
            r"Unknown target 'motor' for fault kind 'actuator'",
        ),
        ("actuator/drive/melt=0.2", FaultSpecError, r"Unknown mode 'melt'"),
        (
            "software/speed/frozen=0@1",
            FaultSpecError,
            r"magnitude of fault software/\w+/frozen must be None",
        ),
    ],
)
def test_parse_fault_rejects(text: str, exc: type[Exception], match: str) -> None:
    assert issubclass(exc, ValueError)
    with pytest.raises(exc, match=match):
        parse_fault(text)


# ---------------------------------------------------------------- simulate
def test_simulate_writes_requested_record(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "rec.npz"
    specs = [
        "actuator/drive/loss=0.2@0.05",
        "software/current/dropout=0.1@0.1,profile=intermittent,period=0.04",
    ]
    argv = ["simulate", *SHORT, "--seed", "3", "--snr-db", "30", "--out", str(out)]
    for s in specs:
        argv += ["--fault", s]
    rc, stdout, err = _run(argv, capsys)
    assert rc == 0, err
    assert err == ""
    assert f"wrote {out} (400 samples, 5 channels)" in stdout
    rec = load_record(out)
    assert rec.n_samples == 400
    assert rec.fs == 2000.0
    assert rec.meta["duration"] == 0.2
    assert rec.meta["seed"] == 3
    assert rec.meta["snr_db"] == 30.0
    assert rec.meta["loop"] == "open"
    assert rec.meta["plant"] == "dc_motor"
    assert rec.faults == tuple(parse_fault(s) for s in specs)
    assert rec.labels[:100].max() == 0 and rec.labels[100:].min() == 1
    assert np.isnan(rec.channel("current")).any()
    # The command gives the same record as the library call with the same arguments.
    ref = simulate(DCMotor(), duration=0.2, fs=2000.0, faults=rec.faults, snr_db=30.0, seed=3)
    assert rec.y.tobytes() == ref.y.tobytes()
    assert rec.u.tobytes() == ref.u.tobytes()
    assert _files(tmp_path) == ["rec.npz"]


def test_simulate_plot_writes_png(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out, png = tmp_path / "rec.npz", tmp_path / "rec.png"
    rc, stdout, err = _run(
        [
            "simulate",
            *SHORT,
            "--fault",
            "sensor/speed/bias=0.05@0.1",
            "--out",
            str(out),
            "--plot",
            str(png),
        ],
        capsys,
    )
    assert rc == 0, err
    assert png.read_bytes()[:8] == PNG_MAGIC
    assert png.stat().st_size > 1000
    assert f"wrote {png}" in stdout
    assert _files(tmp_path) == ["rec.npz", "rec.png"]


def test_simulate_closed_loop(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cl.npz"
    rc, _, err = _run(["simulate", *SHORT, "--closed-loop", "--out", str(out)], capsys)
    assert rc == 0, err
    rec = load_record(out)
    assert rec.meta["loop"] == "closed"
    assert rec.meta["controller"].startswith("PIDController(")
    assert rec.reference is not None and rec.reference.shape == (400,)
    assert rec.faults == ()


def test_simulate_defaults(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "d.npz"
    rc, _, err = _run(["simulate", "--duration", "0.1", "--out", str(out)], capsys)
    assert rc == 0, err
    rec = load_record(out)
    assert rec.fs == 2000.0
    assert rec.n_samples == 200
    assert rec.meta["seed"] == 0
    assert rec.meta["snr_db"] is None
    np.testing.assert_array_equal(rec.y, rec.y_clean)  # no noise by default


def test_simulate_motor_preset(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "ctms.npz"
    rc, _, err = _run(["simulate", *SHORT, "--motor", "ctms", "--out", str(out)], capsys)
    assert rc == 0, err
    params = load_record(out).meta["params"]
    assert (params["R"], params["L"], params["J"]) == (1.0, 0.5, 0.01)


def test_simulate_three_tank(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "tank.npz"
    rc, stdout, err = _run(
        [
            "simulate",
            "--plant",
            "three_tank",
            "--duration",
            "30",
            "--fault",
            "mechanical/leak1=0.3@10",
            "--out",
            str(out),
        ],
        capsys,
    )
    assert rc == 0, err
    assert "(30 samples, 3 channels)" in stdout
    rec = load_record(out)
    assert rec.fs == 1.0
    assert rec.channels == ("h1", "h2", "h3")
    assert rec.faults == (Fault(kind="mechanical", target="leak1", magnitude=0.3, onset=10.0),)


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--duration", "-1"], "duration must be > 0; found -1.0"),
        (["--duration", "nan"], "duration must be finite; found nan"),
        (["--duration", "0.0001"], "duration * fs must give at least 2 samples"),
        (["--fs", "0"], "fs must be > 0; found 0.0"),
        (["--fs", "0", "--closed-loop"], "fs must be > 0; found 0.0"),
        (["--fs", "-5"], "fs must be > 0; found -5.0"),
        (["--seed", "-1"], "seed must be a non-negative int; found -1"),
        (["--snr-db", "inf"], "snr_db must be finite; found inf"),
        (["--snr-db", "nan"], "snr_db must be finite; found nan"),
        (["--fault", "actuator"], "--fault must look like KIND/TARGET"),
        (
            ["--fault", "actuator/drive/loss=1.5@0.05"],
            "magnitude of fault actuator/drive/loss must lie in [0, 1]; found 1.5",
        ),
        (
            ["--fault", "sensor/sped/bias=0.1"],
            "Unknown target 'sped' for fault kind 'sensor' on dc_motor",
        ),
        (
            ["--fault", "actuator/drive/loss=0.2@5"],
            "fault onset must lie inside the record [0, 0.1995] s (the last sample); found 5 s",
        ),
        (
            ["--fault", "mechanical/leak1=0.2"],
            "dc_motor does not support fault kind 'mechanical' on target 'leak1'",
        ),
        (["--motor", "re50"], "Unknown DC motor preset 're50'"),
        (["--plant", "three_tank", "--motor", "ctms"], "--motor applies to --plant dc_motor only"),
        (
            ["--plant", "three_tank", "--closed-loop"],
            "--closed-loop applies to --plant dc_motor only",
        ),
        (
            ["--plant", "three_tank", "--fault", "mechanical/friction=0.5"],
            "three_tank does not support fault kind 'mechanical' on target 'friction'",
        ),
        (
            ["--fs", "200", "--duration", "0.5", "--fault", "mechanical/bearing=0.5@0.1"],
            "fs = 200 Hz violates eq. (11)",
        ),
    ],
)
def test_simulate_bad_arguments(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], match: str
) -> None:
    out = tmp_path / "rec.npz"
    argv = ["simulate", *SHORT, "--out", str(out), *extra]
    rc, stdout, err = _run(argv, capsys)
    assert rc == 2
    _assert_error_line(err, "simulate", match)
    assert stdout == ""
    assert _files(tmp_path) == []


@pytest.mark.parametrize("name", ["rec.txt", "rec", "rec.npz.tmp"])
def test_simulate_out_must_be_npz(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str
) -> None:
    rc, _, err = _run(["simulate", *SHORT, "--out", str(tmp_path / name)], capsys)
    assert rc == 2
    _assert_error_line(err, "simulate", f"--out must end in .npz; found '{tmp_path / name}'")
    assert _files(tmp_path) == []


def test_simulate_out_in_missing_directory(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "nowhere" / "rec.npz"
    rc, _, err = _run(["simulate", *SHORT, "--out", str(out)], capsys)
    assert rc == 2
    _assert_error_line(err, "simulate", f"directory '{tmp_path / 'nowhere'}' does not exist")
    assert _files(tmp_path) == []


def test_simulate_bad_plot_suffix_leaves_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A bad --plot is a bad argument: the command must fail without leaving the record."""
    out, plot = tmp_path / "rec.npz", tmp_path / "rec.txt"
    rc, _, err = _run(["simulate", *SHORT, "--out", str(out), "--plot", str(plot)], capsys)
    assert rc == 2
    _assert_error_line(err, "simulate", "--plot must end in .png or .pdf")
    assert _files(tmp_path) == []


def test_simulate_plot_in_missing_directory_leaves_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, plot = tmp_path / "rec.npz", tmp_path / "figs" / "rec.png"
    rc, _, err = _run(["simulate", *SHORT, "--out", str(out), "--plot", str(plot)], capsys)
    assert rc == 2
    _assert_error_line(err, "simulate", f"directory '{tmp_path / 'figs'}' does not exist")
    assert _files(tmp_path) == []


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (
            ["simulate", "--duration", "abc", "--out", "x.npz"],
            "error: argument --duration: invalid float value: 'abc'",
        ),
        (
            ["simulate", "--seed", "1.5", "--out", "x.npz"],
            "error: argument --seed: invalid int value: '1.5'",
        ),
        (
            ["simulate", "--plant", "pendulum", "--out", "x.npz"],
            "error: argument --plant: invalid choice: 'pendulum'",
        ),
        (["simulate", "--duration", "1"], "error: the following arguments are required: --out"),
        (
            ["simulate", "--out", "x.npz", "--speed", "3"],
            "error: unrecognized arguments: --speed 3",
        ),
        (
            ["dataset", "--preset", "tep", "--out", "d"],
            "error: argument --preset: invalid choice: 'tep'",
        ),
        (["dataset", "--out", "d"], "error: the following arguments are required: --preset"),
        (
            ["dataset", "--preset", "limit", "--out", "d", "--condition", "drifted"],
            "error: argument --condition: invalid choice: 'drifted'",
        ),
        (
            ["dataset", "--preset", "limit", "--out", "d", "--straddle", "first"],
            "error: argument --straddle: invalid choice: 'first'",
        ),
        (["dataset", "--preset", "limit"], "error: the following arguments are required: --out"),
        (["train"], "error: argument COMMAND: invalid choice: 'train'"),
        ([], "error: the following arguments are required: COMMAND"),
    ],
)
def test_argparse_errors_exit_2(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    argv: list[str],
    match: str,
) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert match in err
    assert _files(tmp_path) == []


# ------------------------------------------------------------------- help
@pytest.mark.parametrize(
    ("command", "options"), [("simulate", SIMULATE_OPTIONS), ("dataset", DATASET_OPTIONS)]
)
def test_subcommand_help(
    capsys: pytest.CaptureFixture[str], command: str, options: tuple[str, ...]
) -> None:
    with pytest.raises(SystemExit) as info:
        main([command, "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: fdi {command}")
    for option in options:
        assert option in out, option


def test_simulate_help_documents_fault_syntax(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    out = capsys.readouterr().out
    assert "KIND/TARGET[/MODE][=MAGNITUDE][@ONSET]" in out
    for kind in ("actuator", "sensor", "mechanical", "electrical", "software"):
        assert kind in out
    assert "any measured channel" in out
    for example in (
        "actuator/drive/loss=0.2@1.0",
        "software/current/dropout=0.1@1,profile=intermittent,period=0.4",
    ):
        assert example in out
        assert isinstance(parse_fault(example), Fault)


def test_top_level_help_and_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert "simulate" in out and "dataset" in out
    assert "--debug" in out and "full traceback" in out
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.strip() == f"fdi-lab {fdi.__version__}"


def test_module_help_in_subprocess() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "fdi.cli", "--help"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: fdi")
    assert "simulate" in proc.stdout and "dataset" in proc.stdout


def test_module_exit_status_in_subprocess(tmp_path: Path) -> None:
    out = tmp_path / "rec.npz"
    proc = subprocess.run(
        [sys.executable, "-m", "fdi.cli", "simulate", "--duration", "-1", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip() == "fdi simulate: error: duration must be > 0; found -1.0"
    assert not out.exists()


# ---------------------------------------------------------------- dataset
@pytest.fixture(scope="module")
def dataset_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """One real ``fdi dataset --preset paper`` run, without --quiet, keeping the Dataset."""
    out = tmp_path_factory.mktemp("cli") / "paper"
    made: list[Dataset] = []
    real = fdi.datasets.motor.make_dataset

    def capture(*args: Any, **kwargs: Any) -> Dataset:
        ds = real(*args, **kwargs)
        made.append(ds)
        return ds

    stdout, stderr = io.StringIO(), io.StringIO()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(fdi.datasets.motor, "make_dataset", capture)
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            rc = main(["dataset", "--preset", "limit", "--out", str(out)])
    assert len(made) == 1
    return {
        "rc": rc,
        "out": out,
        "stdout": stdout.getvalue(),
        "stderr": stderr.getvalue(),
        "dataset": made[0],
    }


@pytest.fixture
def fake_make_dataset(
    dataset_run: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> list[dict[str, Any]]:
    """Replace make_dataset by one that returns the module's Dataset and records its arguments."""
    calls: list[dict[str, Any]] = []

    def fake(preset: str, **kwargs: Any) -> Dataset:
        calls.append({"preset": preset, **kwargs})
        return dataset_run["dataset"]

    monkeypatch.setattr(fdi.datasets.motor, "make_dataset", fake)
    return calls


def test_dataset_writes_four_files(dataset_run: dict[str, Any]) -> None:
    assert dataset_run["rc"] == 0, dataset_run["stderr"]
    assert _files(dataset_run["out"]) == DATASET_FILES
    man = json.loads((dataset_run["out"] / "manifest.json").read_text())
    assert man["preset"] == "limit"
    assert man["seed"] == 0
    assert man["snr_db"] == 30.0
    assert man["versions"]["fdi-lab"] == fdi.__version__
    with np.load(dataset_run["out"] / "train.npz", allow_pickle=False) as data:
        assert data["X"].shape == (man["sizes"]["train"], 200, len(man["channels"]))
        assert data["y"].shape == (man["sizes"]["train"],)


def test_dataset_prints_summary(dataset_run: dict[str, Any]) -> None:
    out = dataset_run["stdout"]
    man = json.loads((dataset_run["out"] / "manifest.json").read_text())
    lines = out.splitlines()
    assert lines[0].startswith(
        f"wrote {dataset_run['out']}/{{train,val,test}}.npz and manifest.json in "
    )
    assert "windows 200 samples x 7 channels" in lines[1]
    assert "SNR 30.0 dB" in lines[1]
    for name in ("train", "val", "test"):
        (line,) = [ln for ln in lines if ln.split()[:1] == [name]]
        words = line.split()
        assert int(words[1]) == man["sizes"][name]
        assert int(words[4]) == man["records"][name]
        for cls, count in man["class_counts"][name].items():
            assert f"{cls} {count}" in line
    assert len(lines) == 5


def test_dataset_shows_progress(dataset_run: dict[str, Any]) -> None:
    assert "limit records" in dataset_run["stderr"]
    assert "60/60" in dataset_run["stderr"]
    assert "error" not in dataset_run["stderr"]


def test_dataset_quiet(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    fake_make_dataset: list[dict[str, Any]],
    dataset_run: dict[str, Any],
) -> None:
    out = tmp_path / "q"
    rc, stdout, err = _run(["dataset", "--preset", "limit", "--out", str(out), "--quiet"], capsys)
    assert rc == 0, err
    assert stdout == "" and err == ""
    assert fake_make_dataset[0]["progress"] is False
    assert _files(out) == DATASET_FILES
    for name in ("train.npz", "val.npz", "test.npz"):
        with np.load(out / name) as got, np.load(dataset_run["out"] / name) as want:
            assert got.files == want.files
            for key in got.files:
                np.testing.assert_array_equal(got[key], want[key])


@pytest.mark.parametrize(
    ("extra", "expected"),
    [
        ([], {"seed": 0, "snr_db": "default", "condition": "nominal", "straddle": "last"}),
        (["--noiseless"], {"snr_db": None}),
        (["--snr-db", "20"], {"snr_db": 20.0}),
        (
            ["--seed", "7", "--condition", "shifted", "--straddle", "drop"],
            {"seed": 7, "condition": "shifted", "straddle": "drop"},
        ),
    ],
)
def test_dataset_passes_options(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    fake_make_dataset: list[dict[str, Any]],
    extra: list[str],
    expected: dict[str, Any],
) -> None:
    rc, _, err = _run(
        ["dataset", "--preset", "limit", "--out", str(tmp_path / "o"), "--quiet", *extra], capsys
    )
    assert rc == 0, err
    (call,) = fake_make_dataset
    assert call["preset"] == "limit"
    for key, value in expected.items():
        assert call[key] == value, key


def test_dataset_noiseless_with_snr_is_an_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], fake_make_dataset: list[dict[str, Any]]
) -> None:
    out = tmp_path / "o"
    rc, stdout, err = _run(
        ["dataset", "--preset", "limit", "--out", str(out), "--noiseless", "--snr-db", "20"],
        capsys,
    )
    assert rc == 2
    _assert_error_line(err, "dataset", "--noiseless and --snr-db exclude each other")
    assert stdout == ""
    assert fake_make_dataset == []  # refused before any simulation
    assert not out.exists()


def test_dataset_negative_seed(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "o"
    rc, _, err = _run(
        ["dataset", "--preset", "limit", "--out", str(out), "--seed", "-1", "--quiet"], capsys
    )
    assert rc == 2
    _assert_error_line(err, "dataset", "seed must be a non-negative int; found -1")
    assert not out.exists()


def test_dataset_snr_nan(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "o"
    rc, _, err = _run(
        ["dataset", "--preset", "limit", "--out", str(out), "--snr-db", "nan", "--quiet"], capsys
    )
    assert rc == 2
    _assert_error_line(err, "dataset", "snr_db must be finite; found nan")
    assert not out.exists()


def test_dataset_out_under_a_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], fake_make_dataset: list[dict[str, Any]]
) -> None:
    blocker = tmp_path / "blocker"
    blocker.write_text("x")
    rc, _, err = _run(
        ["dataset", "--preset", "limit", "--out", str(blocker / "ds"), "--quiet"], capsys
    )
    assert rc == 2
    _assert_error_line(err, "dataset", f"--out: cannot create directory '{blocker / 'ds'}'")
    assert _files(tmp_path) == ["blocker"]


def test_dataset_interrupt(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    def interrupted(*args: Any, **kwargs: Any) -> Dataset:
        raise KeyboardInterrupt

    monkeypatch.setattr(fdi.datasets.motor, "make_dataset", interrupted)
    out = tmp_path / "o"
    rc, _, err = _run(["dataset", "--preset", "limit", "--out", str(out), "--quiet"], capsys)
    assert rc == 130
    assert err.strip() == "fdi dataset: interrupted; no partial output was left"
    assert not out.exists()


def test_import_of_the_command_line_loads_no_heavy_stack() -> None:
    """``fdi --help`` and usage errors must not wait for numba, python-control or matplotlib."""
    code = (
        "import sys, fdi.cli; "
        "heavy = sorted(m for m in ('numba', 'control', 'matplotlib', 'fdi.bench') "
        "if m in sys.modules); "
        "assert not heavy, heavy"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
