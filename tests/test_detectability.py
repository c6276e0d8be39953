"""The detectability index against closed forms and its invariances."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fdi.data import Record
from fdi.datasets.motor_nuisance import motor_detectability, motor_paired_run
from fdi.detectability import (
    D2_LIMIT,
    Nuisance,
    detection_probability,
    window_detectability,
)
from fdi.exceptions import ParameterError, ShapeError
from fdi.faults import Fault
from fdi.plants import DCMotor
from fdi.simulate import simulate

FS = 1000.0


def _pair(
    n: int = 400, sigma: float = 0.5, bias: float = 0.2, onset: int = 100, seed: int = 0
) -> tuple[Record, Record]:
    """A two-channel paired run: a bias on channel 0 from ``onset``; white noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS
    clean = np.column_stack([np.sin(2 * np.pi * 3 * t), np.cos(2 * np.pi * 5 * t)])
    fault = Fault(kind="sensor", target="a", mode="bias", magnitude=0.1, onset=onset / FS)
    d = np.zeros_like(clean)
    d[onset:, 0] = bias
    noise = sigma * rng.standard_normal(clean.shape)
    meta = {"seed": seed, "noise_std": [sigma, sigma]}
    common = dict(t=t, u=np.zeros((n, 1)), fs=FS, channels=("a", "b"), inputs=("u",))
    healthy = Record(
        y=clean + noise, y_clean=clean, labels=np.zeros(n, np.int64), meta=meta, **common
    )
    labels = np.where(np.arange(n) >= onset, 2, 0).astype(np.int64)
    faulty = Record(
        y=clean + d + noise,
        y_clean=clean + d,
        labels=labels,
        faults=(fault,),
        meta=meta,
        **common,
    )
    return faulty, healthy


def test_limit_is_z_squared() -> None:
    assert pytest.approx(3.090232306167813**2, rel=1e-12) == D2_LIMIT
    np.testing.assert_allclose(detection_probability([0.0, 1.0, math.inf]), [1e-3, 0.5, 1.0])


def test_pure_bias_on_white_noise_channel_closed_form() -> None:
    faulty, healthy = _pair(sigma=0.5, bias=0.2, onset=100)
    starts = np.array([0, 50, 100, 300])
    got = window_detectability(faulty, healthy, starts=starts, length=100)
    # d^2 = (samples after the onset) * b^2 / sigma^2, in multiples of the limit.
    expect = np.array([0, 50, 100, 100]) * 0.2**2 / 0.5**2 / D2_LIMIT
    np.testing.assert_allclose(got, expect, rtol=1e-12)


def test_unbounded_offset_nuisance_removes_a_constant_bias() -> None:
    faulty, healthy = _pair(bias=0.3, onset=0)
    offset = np.zeros((faulty.n_samples, 2))
    offset[:, 0] = 1.0
    got = window_detectability(
        faulty, healthy, starts=[0, 200], length=100, nuisances=[Nuisance("offset", offset)]
    )
    np.testing.assert_allclose(got, 0.0, atol=1e-20)


def test_bounded_nuisance_leaves_what_its_range_cannot_explain() -> None:
    faulty, healthy = _pair(sigma=0.5, bias=0.3, onset=0)
    offset = np.zeros((faulty.n_samples, 2))
    offset[:, 0] = 1.0
    got = window_detectability(
        faulty,
        healthy,
        starts=[0],
        length=100,
        nuisances=[Nuisance("offset", offset, low=-0.1, high=0.1)],
    )
    np.testing.assert_allclose(got, 100 * 0.2**2 / 0.5**2 / D2_LIMIT, rtol=1e-9)


def test_noiseless_channel_gives_infinity() -> None:
    faulty, healthy = _pair()
    var = np.array([0.0, 0.25])
    got = window_detectability(faulty, healthy, starts=[0, 200], length=50, noise_var=var)
    assert got[0] == 0.0 and got[1] == math.inf


def test_dropout_is_its_own_evidence() -> None:
    faulty, healthy = _pair()
    yc = faulty.y_clean.copy()
    yc[250, 1] = np.nan
    faulty = dataclasses.replace(faulty, y_clean=yc, y=yc)
    got = window_detectability(faulty, healthy, starts=[0, 200], length=100)
    assert np.isfinite(got[0]) and got[1] == math.inf


def test_healthy_record_needs_no_pair_and_scores_zero() -> None:
    _, healthy = _pair()
    got = window_detectability(healthy, None, starts=[0, 100], length=100)
    np.testing.assert_array_equal(got, 0.0)


def test_errors_name_the_argument() -> None:
    faulty, healthy = _pair()
    with pytest.raises(ParameterError, match="healthy must be the paired fault-free run"):
        window_detectability(faulty, None, starts=[0], length=10)
    other = dataclasses.replace(healthy, meta={**healthy.meta, "seed": 99})
    with pytest.raises(ParameterError, match="healthy must be the paired run of faulty"):
        window_detectability(faulty, other, starts=[0], length=10)
    with pytest.raises(ParameterError, match="starts must keep every window inside"):
        window_detectability(faulty, healthy, starts=[395], length=10)
    with pytest.raises(ShapeError, match=r"noise_var must have shape \(2,\)"):
        window_detectability(faulty, healthy, starts=[0], length=10, noise_var=np.ones(3))
    with pytest.raises(ParameterError, match="range must contain 0"):
        window_detectability(
            faulty,
            healthy,
            starts=[0],
            length=10,
            nuisances=[Nuisance("x", np.ones((400, 2)), low=0.1, high=1.0)],
        )
    with pytest.raises(ParameterError, match="channels must be measured channels"):
        window_detectability(faulty, healthy, starts=[0], length=10, channels=["zz"])
    with pytest.raises(ParameterError, match="index must be >= 0"):
        detection_probability(-1.0)


def _motor_index(fault: Fault, seed: int, *, t0: float = 40.0) -> np.ndarray:
    motor = DCMotor(initial_temperature=t0)
    n = 1000
    t = np.arange(n) / 2000.0
    command = np.where(t < 0.25, 10.0, 14.0)
    rec = simulate(
        motor,
        duration=0.5,
        fs=2000,
        faults=[fault],
        snr_db=30,
        seed=seed,
        command=command,
        load=np.full(n, 0.02),
    )
    twin = motor_paired_run(motor, rec, duration=0.5, fs=2000)
    starts = np.arange(0, n - 199, 200)
    return motor_detectability(
        motor, rec, twin, starts, 200, load_max=0.3, temperature=(25.0, 70.0)
    )


def test_temperature_offset_inside_the_initial_range_is_undetectable() -> None:
    # A +5 °C temperature-sensor bias looks exactly like a 5 °C warmer start.
    fault = Fault(kind="sensor", target="temperature", mode="bias", magnitude=0.05, onset=0.0)
    got = _motor_index(fault, seed=3)
    assert np.all(got < 1e-3)


def test_motor_index_is_invariant_to_the_record_seed() -> None:
    # The signature and the noise variance do not depend on the noise realisation.
    fault = Fault(kind="actuator", target="drive", mode="loss", magnitude=0.1, onset=0.25)
    a, b = _motor_index(fault, seed=1), _motor_index(fault, seed=2)
    assert a[0] == 0.0 and a[-1] > 10
    np.testing.assert_allclose(a, b, rtol=0.05)


@pytest.mark.parametrize("bad", [0, -1.0, math.nan, math.inf, True, "3"])
def test_severity_must_be_a_positive_multiple(bad: object) -> None:
    from fdi.datasets import make_dataset

    with pytest.raises(ParameterError, match="severity must be a finite number > 0"):
        make_dataset("limit", severity=bad)  # type: ignore[arg-type]


def test_unknown_preset_is_refused() -> None:
    from fdi.datasets import make_dataset

    with pytest.raises(ParameterError, match="preset must be one of 'paper', 'paper-small'"):
        make_dataset("papr")


def test_split_detectability_shape_is_checked() -> None:
    from fdi.data import Split

    z = np.zeros(3, np.int64)
    with pytest.raises(ShapeError, match=r"detectability must have shape \(3,\)"):
        Split(
            np.zeros((3, 2, 1)),
            z,
            np.zeros((3, 4), bool),
            z,
            z,
            np.zeros(3, bool),
            ("a",),
            detectability=np.zeros(2),
        )
    s = Split(np.zeros((3, 2, 1)), z, np.zeros((3, 4), bool), z, z, np.zeros(3, bool), ("a",))
    assert s.detectability is not None and np.isnan(s.detectability).all()


@pytest.fixture(scope="module")
def paper_small() -> object:
    from fdi.datasets import make_dataset

    # A design seed, apart from the benchmark's 0-2.
    return make_dataset("paper-small", seed=100)


def test_paper_regime_puts_the_fault_in_the_signal(paper_small: object) -> None:
    from fdi.data import Dataset

    assert isinstance(paper_small, Dataset)
    after, straddle = [], []
    for split in (paper_small.train, paper_small.val, paper_small.test):
        assert split.detectability is not None
        assert split.detectability.shape == split.y.shape
        np.testing.assert_array_equal(split.detectability[split.y == 0], 0.0)
        ids = list(np.unique(split.groups))
        for r, rec in zip(ids, split.records, strict=True):
            if not rec.faults:
                continue
            k0 = math.ceil(rec.faults[0].onset * rec.fs - 1e-9)
            sel = split.groups == r
            start, det = split.start[sel], split.detectability[sel]
            after.append(det[start >= k0])
            straddle.append(det[(start < k0) & (split.y[sel] != 0)])
    a = np.concatenate(after)
    # Every mode's range starts where its windows after the onset sit >= 10x the limit.
    assert np.mean(a >= 10.0) >= 0.9
    assert np.mean(a >= 1.0) >= 0.98
    # The straddling window is kept (labelled by its last sample).
    assert sum(s.size for s in straddle) > 0


def test_paper_preset_test_split_is_large_enough() -> None:
    from fdi.datasets import PRESETS

    spec = PRESETS["paper"]
    n_test = sum(round(spec.split[2] * c) for c in spec.records_per_class.values())
    assert sum(spec.records_per_class.values()) == 240 and n_test >= 70
