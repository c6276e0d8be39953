"""Public faces and defaults: package imports, residual generators and PatternNet.

* ``baselines`` and ``fdi.bench`` hand on their public names;
* every generator of :mod:`fdi.residuals.luenberger` and
  :mod:`fdi.residuals.kalman` fits with its defaults given ``fs`` and gives
  finite residuals on a healthy record;
* ``PatternNet()`` fits any channel count, and keeps the measured channels of
  the DC-motor window layout.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import control
import numpy as np
import pytest

from fdi.data.record import Record
from fdi.exceptions import ParameterError
from fdi.plants import DCMotor, ThreeTank
from fdi.plants.base import Plant
from fdi.residuals import (
    ExtendedKalmanResidual,
    KalmanResidual,
    LuenbergerObserver,
    estimate_noise_variance,
    record_signals,
)
from fdi.residuals.kalman import DEFAULT_SNR_DB
from fdi.residuals.luenberger import DEFAULT_BANDWIDTH_FRACTION
from fdi.simulate import simulate

FS_MOTOR = 2000.0
FS_TANK = 1.0


@pytest.fixture(scope="module")
def motor_rec() -> Record:
    return simulate(DCMotor(), duration=0.5, fs=FS_MOTOR, snr_db=30, seed=0)


@pytest.fixture(scope="module")
def tank_rec() -> Record:
    return simulate(ThreeTank(), duration=60.0, fs=FS_TANK, snr_db=30, seed=0)


# ------------------------------------------------------------------ imports
def test_baselines_public_names() -> None:
    import baselines
    from baselines import LSTMFNN, KNNClassifier, PatternNet, SVMClassifier, WindowFeatures
    from baselines.features import WindowFeatures as WF
    from baselines.knn import KNNClassifier as KNN
    from baselines.lstm_fnn import LSTMFNN as LF
    from baselines.patternnet import PatternNet as PN
    from baselines.svm import SVMClassifier as SVM

    assert (SVMClassifier, KNNClassifier, PatternNet, LSTMFNN, WindowFeatures) == (
        SVM,
        KNN,
        PN,
        LF,
        WF,
    )
    for name in baselines.__all__:
        assert getattr(baselines, name) is not None
        assert name in dir(baselines)


def test_baselines_unknown_name() -> None:
    import baselines

    with pytest.raises(AttributeError, match="module 'baselines' has no attribute 'Nope'"):
        baselines.Nope  # noqa: B018


def test_import_baselines_is_lazy() -> None:
    code = (
        "import sys, baselines; "
        "assert 'torch' not in sys.modules and 'sklearn' not in sys.modules, "
        "sorted(m for m in ('torch', 'sklearn') if m in sys.modules)"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_bench_dataset_registry_names() -> None:
    import fdi.bench
    from fdi.bench import DatasetSpec, available_datasets, get_dataset, register_dataset, registry

    assert register_dataset is registry.register_dataset
    assert get_dataset is registry.get_dataset
    assert available_datasets is registry.available_datasets
    assert DatasetSpec is registry.DatasetSpec
    for name in ("DatasetSpec", "available_datasets", "get_dataset", "register_dataset"):
        assert name in fdi.bench.__all__


# ------------------------------------------------------------------ residual generators
MOTOR_DEFAULTS = [
    lambda: LuenbergerObserver(fs=FS_MOTOR),
    lambda: KalmanResidual(fs=FS_MOTOR),
    lambda: KalmanResidual(fs=FS_MOTOR, steady_state=False),
    lambda: KalmanResidual(fs=FS_MOTOR, whiten=True),
]
TANK_DEFAULTS = [
    lambda: LuenbergerObserver(fs=FS_TANK),
    lambda: KalmanResidual(fs=FS_TANK),
    lambda: ExtendedKalmanResidual(fs=FS_TANK),
]


@pytest.mark.parametrize("make", MOTOR_DEFAULTS)
def test_defaults_fit_motor(make: Callable[[], Any], motor_rec: Record) -> None:
    gen = make().fit(DCMotor())
    U, Y = record_signals(motor_rec, gen.model_)
    r = gen.residuals(U, Y)
    assert r.shape == (Y.shape[0], len(gen.residual_names_))
    assert np.all(np.isfinite(r))


@pytest.mark.parametrize("make", TANK_DEFAULTS)
def test_defaults_fit_tank(make: Callable[[], Any], tank_rec: Record) -> None:
    gen = make().fit(ThreeTank())
    U, Y = record_signals(tank_rec, gen.model_)
    r = gen.residuals(U, Y)
    assert r.shape == (Y.shape[0], 3)
    assert np.all(np.isfinite(r))


@pytest.mark.parametrize(("plant", "fs"), [(DCMotor(), FS_MOTOR), (ThreeTank(), FS_TANK)])
def test_luenberger_default_bandwidth(plant: Plant, fs: float) -> None:
    obs = LuenbergerObserver(fs=fs).fit(plant)
    assert DEFAULT_BANDWIDTH_FRACTION == 0.05
    assert obs.bandwidth_hz_ == pytest.approx(fs / 20.0)
    n = obs.model_.nx
    expected = np.exp(-2.0 * np.pi * (fs / 20.0) * (1.0 + 0.2 * np.arange(n)) / fs)
    np.testing.assert_allclose(np.sort(obs.poles_.real), np.sort(expected), rtol=1e-8)
    np.testing.assert_allclose(obs.poles_.imag, 0.0, atol=1e-10)
    same = LuenbergerObserver(fs=fs, bandwidth_hz=fs / 20.0).fit(plant)
    np.testing.assert_allclose(obs.L_, same.L_, rtol=1e-12)


def test_luenberger_default_on_discrete_statespace() -> None:
    sys_d = DCMotor().state_space(500.0)
    obs = LuenbergerObserver().fit(sys_d)
    assert obs.bandwidth_hz_ == pytest.approx(25.0)


def test_luenberger_explicit_poles_have_no_bandwidth() -> None:
    obs = LuenbergerObserver(fs=FS_MOTOR, poles=[-300.0, -400.0]).fit(DCMotor())
    assert obs.bandwidth_hz_ is None


@pytest.mark.parametrize(
    ("make", "plant", "outputs"),
    [
        (lambda: KalmanResidual(fs=FS_MOTOR), DCMotor(), ("current", "speed")),
        (lambda: KalmanResidual(fs=FS_TANK), ThreeTank(), ("h1", "h2", "h3")),
        (lambda: ExtendedKalmanResidual(fs=FS_TANK), ThreeTank(), ("h1", "h2", "h3")),
    ],
)
def test_kalman_default_R_from_rated(
    make: Callable[[], Any], plant: Plant, outputs: tuple[str, ...]
) -> None:
    gen = make().fit(plant)
    assert DEFAULT_SNR_DB == 30.0
    std = np.array([plant.rated[o] for o in outputs]) * 10.0 ** (-30.0 / 20.0)
    np.testing.assert_allclose(gen.R_, np.diag(std**2), rtol=1e-12)


def test_kalman_Y_still_estimates_R(motor_rec: Record) -> None:
    kf = KalmanResidual(fs=FS_MOTOR)
    U, Y = record_signals(motor_rec, kf.fit(DCMotor()).model_)
    kf.fit(DCMotor(), U, Y)
    np.testing.assert_allclose(kf.R_, np.diag(estimate_noise_variance(Y)), rtol=1e-12)


def test_kalman_statespace_without_R_or_Y() -> None:
    sys_d = DCMotor().state_space(FS_MOTOR)
    with pytest.raises(ParameterError, match=r"R is None .*no rated output values"):
        KalmanResidual(fs=FS_MOTOR).fit(sys_d)


def test_kalman_rated_missing_output() -> None:
    class NoSpeed(DCMotor):
        @property
        def rated(self) -> dict[str, float]:
            return {"current": 5.77}

    with pytest.raises(ParameterError, match=r"no rated value for output\(s\) speed"):
        KalmanResidual(fs=FS_MOTOR).fit(NoSpeed())


def test_ekf_rejects_linear_plant() -> None:
    with pytest.raises(TypeError, match=r"must be a ThreeTank .*found DCMotor; .*KalmanResidual"):
        ExtendedKalmanResidual(fs=FS_MOTOR).fit(DCMotor())


def test_continuous_statespace_still_needs_fs() -> None:
    sys_c = control.ss(DCMotor().state_space())
    with pytest.raises(ParameterError, match="fs is required"):
        LuenbergerObserver().fit(sys_c)


# ------------------------------------------------------------------ PatternNet
def _channels(net: Any) -> list[int]:
    """The window channels a fitted PatternNet's feature transformer selects."""
    assert net.transformer_ is not None
    return list(net.transformer_.channels_)


def _three_channel(seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(60, 40, 3))
    y = np.repeat([0, 1, 2], 20)
    X[y == 1, :, 0] += 2.0
    X[y == 2, :, 1] -= 2.0
    return X, y


def test_patternnet_default_three_channels() -> None:
    from baselines import PatternNet

    X, y = _three_channel(0)
    net = PatternNet(epochs=20, random_state=0).fit(X, y)
    assert net.channels is None
    assert _channels(net) == [0, 1, 2]
    pred = net.predict(X)
    assert pred.shape == (60,)
    assert set(pred) <= {0, 1, 2}
    assert np.all(np.isfinite(net.predict_proba(X)))


def test_patternnet_default_window_features_three_channels() -> None:
    from baselines import PatternNet

    X, y = _three_channel(1)
    net = PatternNet(features="window", epochs=5, random_state=0).fit(X, y)
    assert _channels(net) == [0, 1, 2]
    assert net.predict(X).shape == (60,)


def test_patternnet_default_keeps_motor_measured_channels() -> None:
    from baselines import PatternNet
    from baselines.features import DC_MOTOR_CHANNELS

    rng = np.random.default_rng(2)
    X = rng.normal(size=(40, 20, len(DC_MOTOR_CHANNELS)))
    y = np.repeat([0, 1], 20)
    X[y == 1, :, 2] += 1.5
    default = PatternNet(epochs=10, random_state=0).fit(X, y)
    explicit = PatternNet(channels=(0, 1, 2, 3, 4), epochs=10, random_state=0).fit(X, y)
    assert _channels(default) == [0, 1, 2, 3, 4]
    np.testing.assert_array_equal(default.W1_, explicit.W1_)
    np.testing.assert_array_equal(default.predict_proba(X), explicit.predict_proba(X))


def test_patternnet_default_save_load(tmp_path: Path) -> None:
    from baselines import PatternNet

    X, y = _three_channel(3)
    net = PatternNet(epochs=5, random_state=0).fit(X, y)
    path = tmp_path / "net"
    net.save(path)
    back = PatternNet.load(path)
    assert back.channels is None
    np.testing.assert_array_equal(back.predict_proba(X), net.predict_proba(X))
