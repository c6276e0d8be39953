"""Estimators of fdi.reconfiguration: observer state in half-steps, augmented model, RLS."""

from __future__ import annotations

import control
import numpy as np
import pytest

from fdi.control import EffectivenessRLS, StateEstimate, augmented_motor_model, speed_controller
from fdi.exceptions import ParameterError, ShapeError
from fdi.faults import Fault
from fdi.plants import DCMotor
from fdi.residuals import LuenbergerObserver
from fdi.simulate import simulate

FS = 2000.0
MOTOR = DCMotor()
P = MOTOR.params


def _record(faults=(), seed=1, duration=0.6):
    return simulate(
        MOTOR,
        duration=duration,
        fs=FS,
        snr_db=30.0,
        controller=speed_controller(MOTOR, FS),
        setpoint=0.5 * P.w_rated,
        load=0.2 * P.T_rated,
        faults=list(faults),
        seed=seed,
    )


def test_augmented_model_matches_python_control_zoh_of_the_augmented_continuous_model():
    aug = augmented_motor_model(MOTOR, FS)
    ss = MOTOR.state_space()
    A = np.block([[ss.A, ss.B[:, [1]]], [np.zeros((1, 3))]])  # load: constant in continuous time
    B = np.vstack([ss.B[:, [0]], [[0.0]]])
    ref = control.c2d(control.ss(A, B, np.eye(3)[:2], np.zeros((2, 1))), 1.0 / FS, "zoh")
    np.testing.assert_allclose(aug.A, ref.A, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(aug.B, ref.B, rtol=1e-10, atol=1e-12)
    assert list(aug.state_labels) == ["current", "speed", "load"]


def test_state_estimate_gives_the_observer_residuals_and_a_virtual_speed_sensor():
    aug = augmented_motor_model(MOTOR, FS)
    obs = LuenbergerObserver(fs=FS, bandwidth_hz=50.0, outputs=("current",)).fit(aug)
    rec = _record()
    U, Y = rec.u[:, [0]], rec.y[:, [0]]
    est = StateEstimate(obs)
    x0 = obs.rest_state(U[0])
    est.reset(x0)
    res, speed = [], []
    for u, y in zip(U, Y, strict=True):
        est.correct(y)
        res.append(est.residual_.copy())
        speed.append(est.state("speed"))
        est.predict(u)
    obs.reset(x0)
    ref = np.array([obs.update(u, y) for u, y in zip(U, Y, strict=True)])
    np.testing.assert_allclose(np.array(res), ref, rtol=1e-9, atol=1e-12)
    # From the current alone the speed is known far better than the speed sensor reads it.
    err = np.array(speed)[200:] - rec.x[200:, 1]
    noise = rec.y[200:, 2] - rec.x[200:, 1]
    assert np.std(err) < 0.1 * np.std(noise)
    assert abs(np.mean(err)) < 0.5


def test_state_estimate_skips_the_update_of_a_lost_sample_and_errors():
    aug = augmented_motor_model(MOTOR, FS)
    obs = LuenbergerObserver(fs=FS, bandwidth_hz=50.0, outputs=("current", "speed")).fit(aug)
    est = StateEstimate(obs).reset([1.0, 300.0, 0.03])
    x = est.correct([np.nan, 300.0]).copy()
    np.testing.assert_array_equal(x, [1.0, 300.0, 0.03])
    assert np.all(np.isnan(est.residual_))
    with pytest.raises(ShapeError, match="Incompatible dimensions of y"):
        est.correct([1.0])
    with pytest.raises(ShapeError, match="Incompatible dimensions of u"):
        est.predict([1.0, 2.0])
    with pytest.raises(ShapeError, match="x0 must have shape"):
        est.reset([1.0])
    with pytest.raises(ParameterError, match="Unknown state 'torque'"):
        est.state("torque")
    with pytest.raises(TypeError, match="observer must be a fitted LuenbergerObserver"):
        StateEstimate(LuenbergerObserver(fs=FS, bandwidth_hz=50.0))
    with pytest.raises(TypeError, match="motor must have state_space"):
        augmented_motor_model(object(), FS)


def test_rls_matches_least_squares_without_forgetting():
    rng = np.random.default_rng(0)
    rls = EffectivenessRLS(MOTOR, FS, forgetting=1.0)
    phi11, phi12 = rls._phi11, rls._phi12
    g11, g12 = rls._g11, rls._g12
    eta = 0.7
    i, w = 1.0, 300.0
    rows = []
    for _ in range(200):
        v = rng.uniform(5.0, 15.0)
        i_next = phi11 * i + phi12 * w + eta * g11 * v + g12 * 0.03 + rng.normal(0, 0.05)
        rls.measure(i, w, 0.03)
        rls.hold(v)
        rows.append((g11 * v, i_next - phi11 * i - phi12 * w - g12 * 0.03))
        i, w = i_next, w + rng.normal(0, 1.0)
    rls.measure(i, w, 0.03)
    phi = np.array([r[0] for r in rows])
    z = np.array([r[1] for r in rows])
    # Prior eta = 1 with P = 1: the RLS is the regularised least squares.
    expected = (phi @ z + 1.0) / (phi @ phi + 1.0)
    assert rls.eta_ == pytest.approx(expected, rel=1e-9)
    assert rls.eta_ == pytest.approx(eta, abs=0.01)


def test_rls_tracks_an_actuator_loss_in_closed_loop_and_restarts_at_the_onset():
    loss = Fault(kind="actuator", target="drive", mode="loss", magnitude=0.4, onset=0.3)
    rec = _record([loss])
    rls = EffectivenessRLS(MOTOR, FS)
    k0 = round(0.3 * FS)
    eta = []
    for k in range(rec.n_samples):
        if k == k0 + 2:
            rls.restart(k0)
        eta.append(rls.measure(rec.y[k, 0], rec.y[k, 2]))
        rls.hold(rec.u[k, 0])
    eta = np.array(eta)
    assert np.median(eta[200:k0]) == pytest.approx(1.0, abs=0.01)
    assert eta[k0 + 3] == pytest.approx(0.6, abs=0.05)  # two faulty pairs after the restart
    assert np.median(eta[k0 + 100 :]) == pytest.approx(0.6, abs=0.01)


def test_rls_errors():
    with pytest.raises(ParameterError, match="forgetting must lie in"):
        EffectivenessRLS(MOTOR, FS, forgetting=1.5)
    with pytest.raises(ParameterError, match="memory must be an int >= 1"):
        EffectivenessRLS(MOTOR, FS, memory=0)
    with pytest.raises(ParameterError, match="bounds must satisfy"):
        EffectivenessRLS(MOTOR, FS, bounds=(1.0, 0.5))
    with pytest.raises(ParameterError, match="hold\\(\\) needs measure\\(\\)"):
        EffectivenessRLS(MOTOR, FS).hold(1.0)


def test_restart_refines_an_early_onset_by_the_glr_change_time():
    """Noise-free pairs from the exact ZOH current equation: eta = 1 for 10 samples, then
    0.6.  From an onset 10 samples early, the GLR change time recovers 0.6; plain least
    squares over every kept pair is pulled towards 1."""
    fs = 2000.0
    est = EffectivenessRLS(DCMotor(), fs)
    A = np.asarray(DCMotor().state_space(fs).A)
    B = np.asarray(DCMotor().state_space(fs).B)
    rng = np.random.default_rng(5)
    i, w = 1.0, 300.0
    for k in range(30):
        eta = 1.0 if k < 10 else 0.6
        v = 10.0 + rng.uniform(-2.0, 2.0)
        est.measure(i, w)
        est.hold(v)
        i = A[0, 0] * i + A[0, 1] * w + eta * B[0, 0] * v
        w = w + rng.normal(0.0, 1.0)  # the speed is an input of the current equation here
    est.measure(i, w)
    refined = est.restart(0)
    assert refined == pytest.approx(0.6, rel=1e-9)
    plain = est.restart(0, refine=False)
    assert 0.7 < plain < 0.95
