"""The memory budget and the SNR range of ``fdi.simulate.simulate`` and ``fdi simulate``."""

from __future__ import annotations

import math
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import fdi.simulate
from fdi.cli import main
from fdi.exceptions import ParameterError
from fdi.faults import Fault
from fdi.plants.dc_motor import DCMotor
from fdi.plants.three_tank import ThreeTank
from fdi.simulate import DEFAULT_MAX_BYTES, MIN_SNR_DB, estimate_bytes, simulate


def test_default_budget_is_two_gib() -> None:
    assert DEFAULT_MAX_BYTES == 2 * 2**30
    assert MIN_SNR_DB == -20.0


def test_huge_duration_is_refused_before_allocating() -> None:
    tracemalloc.start()
    try:
        with pytest.raises(
            ParameterError,
            match=r"duration \* fs = 1e\+06 s \* 2000 Hz = 2e\+09 samples needs about "
            r"[0-9.e+]+ GiB, above the memory budget of 2 GiB",
        ):
            simulate(DCMotor(), duration=1e6, fs=2000.0, snr_db=30.0)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 10 * 2**20  # nothing proportional to the 2e9 samples


def test_budget_keyword_overrides_the_default() -> None:
    motor = DCMotor()
    need = estimate_bytes(motor, duration=0.5, fs=2000.0)
    with pytest.raises(ParameterError, match="above the memory budget of"):
        simulate(motor, duration=0.5, fs=2000.0, max_bytes=need - 1)
    rec = simulate(motor, duration=0.5, fs=2000.0, max_bytes=need)
    assert rec.n_samples == 1000
    big = estimate_bytes(motor, duration=1e6, fs=2000.0)
    # The default, read at call time, can be raised for a whole program.
    assert big > DEFAULT_MAX_BYTES


def test_module_default_is_read_at_call_time(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(fdi.simulate, "DEFAULT_MAX_BYTES", 1000)
    with pytest.raises(ParameterError, match=r"above the memory budget of 9\.31e-07 GiB"):
        simulate(DCMotor(), duration=0.01, fs=2000.0)


@pytest.mark.parametrize(
    ("value", "exc", "match"),
    [
        (0, ParameterError, r"max_bytes must be > 0 \(inf: no limit\); found 0.0"),
        (-5.0, ParameterError, "max_bytes must be > 0"),
        (math.nan, ParameterError, "max_bytes must be > 0 .*found nan"),
        ("2GiB", TypeError, "max_bytes must be a number of bytes or None; found str '2GiB'"),
        (True, TypeError, "max_bytes must be a number of bytes or None; found bool"),
    ],
)
def test_bad_budget(value: object, exc: type[Exception], match: str) -> None:
    with pytest.raises(exc, match=match):
        simulate(DCMotor(), duration=0.1, fs=2000.0, max_bytes=value)  # type: ignore[arg-type]


def test_non_finite_sample_count() -> None:
    with pytest.raises(ParameterError, match=r"duration \* fs must be finite; found 1e\+200 s"):
        simulate(DCMotor(), duration=1e200, fs=1e200)


def test_normal_call_is_unaffected() -> None:
    motor = DCMotor()
    a = simulate(motor, duration=0.2, fs=2000.0, snr_db=30.0, seed=3)
    b = simulate(motor, duration=0.2, fs=2000.0, snr_db=30.0, seed=3, max_bytes=math.inf)
    np.testing.assert_array_equal(a.y, b.y)


@pytest.mark.parametrize(
    ("plant", "fs", "kwargs"),
    [
        (DCMotor(), 2000.0, {}),
        (DCMotor(), 2000.0, {"snr_db": 30.0, "oversample": 12}),
        (
            DCMotor(),
            2000.0,
            {
                "snr_db": 30.0,
                "faults": [
                    Fault(kind="sensor", target="speed", mode="bias", magnitude=0.05, onset=0.1),
                    Fault(kind="mechanical", target="bearing", magnitude=0.5, onset=0.1),
                ],
            },
        ),
        (ThreeTank(), 1.0, {"snr_db": 30.0}),
    ],
    ids=["motor", "motor-oversample-12", "motor-faults", "three-tank"],
)
def test_estimate_bounds_the_measured_peak(plant: object, fs: float, kwargs: dict) -> None:
    duration = 5.0 if fs > 1 else 200.0
    simulate(plant, duration=duration, fs=fs, **kwargs)  # type: ignore[arg-type]  # warm caches
    tracemalloc.start()
    try:
        simulate(plant, duration=duration, fs=fs, **kwargs)  # type: ignore[arg-type]
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    est = estimate_bytes(
        plant,  # type: ignore[arg-type]
        duration=duration,
        fs=fs,
        faults=kwargs.get("faults", ()),
        oversample=kwargs.get("oversample", 8),
    )
    assert peak <= est <= 2.0 * peak


@pytest.mark.parametrize(
    ("snr_db", "match"),
    [
        (
            -300.0,
            r"snr_db must be >= -20 dB \(noise at most ten times the signal's RMS\); "
            r"found -300",
        ),
        (-20.5, "snr_db must be >= -20 dB"),
        (math.nan, "snr_db must be finite; found nan"),
        (math.inf, "snr_db must be finite; found inf"),
        (-math.inf, "snr_db must be finite; found -inf"),
    ],
)
def test_snr_out_of_range(snr_db: float, match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        simulate(DCMotor(), duration=0.1, fs=2000.0, snr_db=snr_db)


def test_snr_at_the_bound_is_accepted() -> None:
    rec = simulate(DCMotor(), duration=0.1, fs=2000.0, snr_db=MIN_SNR_DB)
    assert np.all(np.isfinite(rec.y))


# -------------------------------------------------------------------- CLI
def test_cli_huge_duration_one_line_no_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "r.npz"
    rc = main(["simulate", "--duration", "1e6", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("fdi simulate: error: duration * fs = 1e+06 s * 2000 Hz"), err
    assert "above the memory budget of 2 GiB" in lines[0]
    assert not out.exists()


def test_cli_max_memory(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "r.npz"
    rc = main(["simulate", "--duration", "1", "--max-memory", "0.001", "--out", str(out)])
    assert rc == 2
    assert "above the memory budget of 0.001 GiB" in capsys.readouterr().err
    assert not out.exists()
    rc = main(["simulate", "--duration", "0.1", "--max-memory", "0.5", "--out", str(out)])
    assert rc == 0 and out.is_file()
    capsys.readouterr()


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf"])
def test_cli_bad_max_memory(
    value: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rc = main(["simulate", "--max-memory", value, "--out", str(tmp_path / "r.npz")])
    assert rc == 2
    assert f"--max-memory must be a number of GiB > 0; found {float(value)}" in (
        capsys.readouterr().err
    )


def test_cli_snr_out_of_range(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "r.npz"
    assert main(["simulate", "--snr-db", "-300", "--out", str(out)]) == 2
    assert "fdi simulate: error: snr_db must be >= -20 dB" in capsys.readouterr().err
    assert main(["simulate", "--snr-db", "nan", "--out", str(out)]) == 2
    assert "snr_db must be finite; found nan" in capsys.readouterr().err
    assert not out.exists()
