"""UnknownInputEstimator: the load torque reconstructed from current and speed."""

from __future__ import annotations

import numpy as np
import pytest

from fdi.exceptions import ParameterError
from fdi.faults import Fault
from fdi.plants import DCMotor
from fdi.profiles import steps
from fdi.residuals import UnknownInputEstimator, record_signals
from fdi.residuals.kalman import DEFAULT_SNR_DB
from fdi.simulate import simulate

FS = 2000.0


@pytest.fixture(scope="module")
def setup():
    motor = DCMotor()
    t = np.arange(int(1.5 * FS)) / FS
    load = steps(t, [0.5, 1.0], [0.01, 0.04, 0.02])
    rec = simulate(motor, duration=1.5, fs=FS, snr_db=30.0, seed=2, load=load)
    est = UnknownInputEstimator(fs=FS, outputs=("current", "speed"), input_std=1.7e-3)
    est.fit(motor, Y=rec.y[:, [0, 2]])
    return motor, rec, est


def test_estimate_tracks_the_true_load(setup):
    _, rec, est = setup
    U, Y = record_signals(rec, est.model_)
    assert est.model_.inputs == ("voltage",)  # the load is not a known input
    d = est.residuals(U, Y)[:, 0]
    for k0, k1 in ((200, 1000), (1300, 2000), (2300, 3000)):
        true = rec.u[k0:k1, 1].mean()
        assert d[k0:k1].mean() == pytest.approx(true, abs=0.003)  # 2 % of rated torque
    np.testing.assert_allclose(d[:5], rec.u[0, 1], atol=0.01)  # starts from the first sample


def test_streaming_equals_batch_and_load_fault_shows(setup):
    motor, rec, est = setup
    U, Y = record_signals(rec, est.model_)
    batch = est.residuals(U, Y)
    est.reset()
    stream = np.array([est.update(u, y) for u, y in zip(U, Y, strict=True)])
    np.testing.assert_allclose(stream, batch, rtol=1e-9, atol=1e-12)
    f = Fault(kind="mechanical", target="load", magnitude=0.2, onset=0.7)
    faulty = simulate(
        motor, duration=1.5, fs=FS, snr_db=30.0, seed=2, faults=[f], load=rec.u[:, 1]
    )
    d = est.residuals(*record_signals(faulty, est.model_))[:, 0] - batch[:, 0]
    assert d[1600:2000].mean() == pytest.approx(0.2 * motor.params.T_rated, rel=0.1)


def test_errors(setup):
    motor, _, _ = setup
    with pytest.raises(ParameterError, match="unknown_input 'torque' is not an input"):
        UnknownInputEstimator(fs=FS, unknown_input="torque").fit(motor, Y=np.ones((20, 2)))
    with pytest.raises(ParameterError, match=r"R is None .*no rated output values"):
        UnknownInputEstimator().fit(motor.state_space(FS))
    with pytest.raises(ParameterError, match=r"R must have shape \(2, 2\)"):
        UnknownInputEstimator(fs=FS, R=np.eye(3)).fit(motor)


def test_default_R_is_the_rated_noise(setup):
    motor, _, _ = setup
    est = UnknownInputEstimator(fs=FS).fit(motor)
    rated = np.array([motor.rated[o] for o in est.model_.outputs])
    expected = np.diag((rated * 10.0 ** (-DEFAULT_SNR_DB / 20.0)) ** 2)
    np.testing.assert_allclose(est.R_, expected)
