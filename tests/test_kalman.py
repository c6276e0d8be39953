"""Kalman-filter residuals: oracles (python-control, filterpy, scipy), consistency, errors."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.linalg
from filterpy.kalman import KalmanFilter
from sklearn.base import clone
from sklearn.exceptions import NotFittedError

from fdi.exceptions import ParameterError, ShapeError
from fdi.faults import Fault
from fdi.plants.dc_motor import DCMotor
from fdi.plants.three_tank import ThreeTank
from fdi.residuals.base import record_signals
from fdi.residuals.ekf import ExtendedKalmanResidual
from fdi.residuals.kalman import KalmanResidual, estimate_noise_variance
from fdi.simulate import simulate

FS = 2000.0
OUTS = ["current", "speed"]


def _noise_var(rec, names):
    std = np.asarray(rec.meta["noise_std"])
    return std[[rec.channels.index(n) for n in names]] ** 2


@pytest.fixture(scope="module")
def motor():
    return DCMotor()


@pytest.fixture(scope="module")
def short_rec(motor):
    return simulate(motor, duration=0.5, fs=FS, snr_db=30, seed=1)


@pytest.fixture(scope="module")
def long_rec(motor):
    return simulate(motor, duration=10.0, fs=FS, snr_db=30, seed=3)


def _filterpy_innovations(kr, U, Y, x0, P0):
    """Innovations and S of filterpy's KalmanFilter: update(y[k]) then predict(u[k])."""
    m = kr.model_
    nx, ny, nu = m.nx, len(m.outputs), len(m.inputs)
    kf = KalmanFilter(dim_x=nx, dim_z=ny, dim_u=nu)
    kf.F, kf.B, kf.H = m.A.copy(), m.B.copy(), m.C.copy()
    kf.Q, kf.R = kr.Q_.copy(), kr.R_.copy()
    kf.x = np.asarray(x0, dtype=float).reshape(nx, 1)  # x_prior: x[0|-1]
    kf.P = np.asarray(P0, dtype=float).copy()
    E = np.full((len(U), ny), np.nan)
    S = np.empty((len(U), ny, ny))
    for k in range(len(U)):
        S[k] = m.C @ kf.P @ m.C.T + kf.R
        if np.all(np.isfinite(Y[k])):
            kf.update(Y[k].reshape(ny, 1))  # filterpy's y = z - H x_prior: our e
            E[k] = kf.y.ravel()
            np.testing.assert_allclose(kf.S, S[k], rtol=1e-12)
        kf.predict(u=U[k].reshape(nu, 1))  # x_prior of the next step
    return E, S


def _close_innovations(actual, expected, rtol=1e-9):
    """rtol on every sample, with atol 1e-10 of each channel's spread for innovations near 0."""
    for j in range(expected.shape[1]):
        atol = 1e-10 * float(np.nanstd(expected[:, j]))
        np.testing.assert_allclose(actual[:, j], expected[:, j], rtol=rtol, atol=atol)


# ------------------------------------------------------------- steady-state design
def test_dlqe_returns_the_predictor_gain_not_the_measurement_gain(motor, short_rec):
    kr = KalmanResidual(fs=FS, outputs=OUTS, R=_noise_var(short_rec, OUTS)).fit(motor)
    m = kr.model_
    L, P, E = control.dlqe(m.A, np.eye(m.nx), m.C, kr.Q_, kr.R_)
    np.testing.assert_allclose(kr.predictor_gain_, L, rtol=1e-9)
    np.testing.assert_allclose(kr.predictor_gain_, m.A @ kr.K_, rtol=1e-12)
    assert not np.allclose(kr.K_, L, rtol=1e-3)  # dlqe's L is A K, not K
    np.testing.assert_allclose(kr.P_, P, rtol=1e-9)
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(kr.form_.F)), np.sort_complex(E), rtol=1e-9
    )


def test_steady_P_solves_the_dare_and_is_the_limit_of_the_time_varying_P(motor, short_rec):
    R = _noise_var(short_rec, OUTS)
    kr = KalmanResidual(fs=FS, outputs=OUTS, R=R, steady_state=False).fit(motor)
    A, C, Q = kr.model_.A, kr.model_.C, kr.Q_
    P = kr.P_
    rhs = A @ P @ A.T - A @ P @ C.T @ np.linalg.solve(C @ P @ C.T + kr.R_, C @ P @ A.T) + Q
    np.testing.assert_allclose(P, rhs, rtol=1e-9, atol=1e-12 * np.abs(P).max())
    np.testing.assert_allclose(kr.S_, C @ P @ C.T + kr.R_, rtol=1e-12)
    np.testing.assert_allclose(kr.P0_, 10.0 * P, rtol=1e-12)
    Ps, Ks, Ss = kr.gain_schedule(100_000)
    assert len(Ps) < 100_000  # converged
    np.testing.assert_allclose(Ps[0], kr.P0_, rtol=1e-12)
    np.testing.assert_allclose(Ps[-1], P, rtol=1e-9)
    np.testing.assert_allclose(Ks[-1], kr.K_, rtol=1e-9)
    np.testing.assert_allclose(Ss[-1], kr.S_, rtol=1e-9)
    # The start is less certain than the stationary filter and converges monotonically.
    tr = np.trace(Ps, axis1=1, axis2=2)
    assert np.all(np.diff(tr) <= 0.0)


def test_default_Q_is_tiny_and_per_state(motor, short_rec):
    R = _noise_var(short_rec, OUTS)
    kr = KalmanResidual(fs=FS, outputs=OUTS, R=R).fit(motor)
    np.testing.assert_allclose(kr.Q_, 1e-6 * np.diag(R), rtol=1e-12)  # C = I
    # Only the speed measured: the current state gets the trace-scaled value.
    k1 = KalmanResidual(fs=FS, outputs=["speed"], R=[R[1]]).fit(motor)
    np.testing.assert_allclose(np.diag(k1.Q_), [0.5e-6 * R[1], 1e-6 * R[1]], rtol=1e-12)


def test_steady_filter_equals_filterpy_started_at_the_dare_covariance(motor, short_rec):
    kr = KalmanResidual(fs=FS, outputs=OUTS, R=_noise_var(short_rec, OUTS)).fit(motor)
    U, Y = record_signals(short_rec, kr.model_)
    e = kr.residuals(U, Y)
    E, S = _filterpy_innovations(kr, U, Y, kr.rest_state(U[0]), kr.P_)
    _close_innovations(e, E)
    np.testing.assert_allclose(S, np.broadcast_to(kr.S_, S.shape), rtol=1e-9)


# ------------------------------------------------------------- time-varying oracle
def test_time_varying_innovations_equal_filterpy(motor, short_rec):
    kr = KalmanResidual(
        fs=FS,
        outputs=OUTS,
        inputs=["voltage", "load"],
        steady_state=False,
        R=_noise_var(short_rec, OUTS),
    ).fit(motor)
    U, Y = record_signals(short_rec, kr.model_)
    e = kr.residuals(U, Y)
    E, S = _filterpy_innovations(kr, U, Y, kr.rest_state(U[0]), kr.P0_)
    _close_innovations(e, E)
    _, _, Ss = kr.gain_schedule(len(U))
    np.testing.assert_allclose(Ss, S[: len(Ss)], rtol=1e-9)
    kr.reset()
    S_stream = []
    for u, y in zip(U, Y, strict=True):
        kr.update(u, y)
        S_stream.append(kr.S_k_)
    np.testing.assert_allclose(np.array(S_stream), S, rtol=1e-9)


def test_lost_samples_are_time_updates_only_as_in_filterpy(motor, short_rec):
    kr = KalmanResidual(
        fs=FS, outputs=OUTS, steady_state=False, R=_noise_var(short_rec, OUTS)
    ).fit(motor)
    U, Y = record_signals(short_rec, kr.model_)
    Y = Y.copy()
    lost = [3, 4, 200, 201, 202, 650]
    Y[lost, 0] = np.nan  # one channel lost: the whole sample is dropped
    e = kr.residuals(U, Y)
    assert np.all(np.isnan(e[lost]))
    keep = np.setdiff1d(np.arange(len(U)), lost)
    assert np.all(np.isfinite(e[keep]))
    E, S = _filterpy_innovations(kr, U, Y, kr.rest_state(U[0]), kr.P0_)
    _close_innovations(e[keep], E[keep])
    # Streaming: the flag, and P grows at a lost sample then re-converges.
    kr.reset()
    flags, traces = [], []
    for u, y in zip(U, Y, strict=True):
        kr.update(u, y)
        flags.append(kr.missing_)
        traces.append(np.trace(kr.S_k_))
    assert np.flatnonzero(flags).tolist() == lost
    assert traces[650] == pytest.approx(np.trace(kr.S_), rel=1e-9)  # re-converged before
    assert traces[651] > traces[650] * (1 + 1e-9)  # after the lost sample P has grown
    np.testing.assert_allclose(np.array(traces), np.trace(S, axis1=1, axis2=2), rtol=1e-9)


def test_steady_filter_lost_sample_predicts_with_the_model(motor, short_rec):
    kr = KalmanResidual(fs=FS, outputs=OUTS, R=_noise_var(short_rec, OUTS)).fit(motor)
    U, Y = record_signals(short_rec, kr.model_)
    Y = Y.copy()
    Y[10, 1] = np.nan
    e = kr.residuals(U, Y)
    m = kr.model_
    x = kr.rest_state(U[0])
    ref = np.empty_like(e)
    for k in range(len(U)):
        if k == 10:
            ref[k] = np.nan
            x = m.A @ x + m.B @ U[k]
            continue
        ref[k] = Y[k] - m.C @ x
        x = m.A @ x + m.B @ U[k] + kr.predictor_gain_ @ ref[k]
    np.testing.assert_allclose(e, ref, rtol=1e-9, atol=1e-12)
    assert np.isnan(e[10]).all()


# ---------------------------------------------------------------- batch/streaming
@pytest.mark.parametrize("steady", [True, False])
@pytest.mark.parametrize("whiten", [False, True])
def test_batch_equals_streaming(motor, short_rec, steady, whiten):
    kr = KalmanResidual(
        fs=FS, outputs=OUTS, steady_state=steady, whiten=whiten, R=_noise_var(short_rec, OUTS)
    ).fit(motor)
    U, Y = record_signals(short_rec, kr.model_)
    batch = kr.residuals(U, Y)
    kr.reset()
    stream = np.array([kr.update(u, y) for u, y in zip(U, Y, strict=True)])
    assert batch.shape == (len(U), 2)
    scale = float(np.abs(stream).max())
    np.testing.assert_allclose(batch, stream, rtol=1e-9, atol=1e-11 * scale)
    if not steady:  # the transient is the same loop, so bit-for-bit
        N = len(kr.gain_schedule(len(U))[0])
        assert 0 < N < len(U)
        np.testing.assert_array_equal(batch[:N], stream[:N])


def test_time_varying_switches_to_the_steady_filter(motor, short_rec):
    R = _noise_var(short_rec, OUTS)
    tv = KalmanResidual(fs=FS, outputs=OUTS, steady_state=False, R=R).fit(motor)
    ss = KalmanResidual(fs=FS, outputs=OUTS, R=R).fit(motor)
    U, Y = record_signals(short_rec, tv.model_)
    a, b = tv.residuals(U, Y), ss.residuals(U, Y)
    # Both start from the same estimate; the larger P0 gives a larger first gain.
    assert not np.allclose(a[1:20], b[1:20], rtol=1e-6)
    np.testing.assert_allclose(a[-200:], b[-200:], rtol=1e-6, atol=1e-9 * np.abs(b).max())


# ---------------------------------------------------------------- consistency
@pytest.mark.parametrize("steady", [True, False])
def test_nis_consistency_on_a_long_healthy_record(motor, long_rec, steady):
    R = _noise_var(long_rec, OUTS)
    kr = KalmanResidual(fs=FS, outputs=OUTS, R=R, whiten=True, steady_state=steady).fit(motor)
    U, Y = record_signals(long_rec, kr.model_)
    w = kr.residuals(U, Y)
    nis = np.sum(w**2, axis=1)
    assert abs(nis.mean() - 2.0) < 0.1 * 2.0
    np.testing.assert_allclose(np.cov(w.T), np.eye(2), atol=0.1)


def test_whitening_uses_the_cholesky_factor(motor, short_rec):
    R = _noise_var(short_rec, OUTS)
    raw = KalmanResidual(fs=FS, outputs=OUTS, R=R).fit(motor)
    wht = KalmanResidual(fs=FS, outputs=OUTS, R=R, whiten=True).fit(motor)
    U, Y = record_signals(short_rec, raw.model_)
    e, w = raw.residuals(U, Y), wht.residuals(U, Y)
    Lc = np.linalg.cholesky(raw.S_)
    _close_innovations(w, scipy.linalg.solve_triangular(Lc, e.T, lower=True).T)
    nis = np.einsum("ki,ij,kj->k", e, np.linalg.inv(raw.S_), e)
    np.testing.assert_allclose(np.sum(w**2, axis=1), nis, rtol=1e-8, atol=1e-10)
    assert wht.residual_names_ == ("white_current", "white_speed")
    assert raw.residual_names_ == ("innovation_current", "innovation_speed")


def test_R_estimated_from_healthy_Y(motor, long_rec):
    cols = [long_rec.channels.index(c) for c in OUTS]
    kr = KalmanResidual(fs=FS, outputs=OUTS).fit(motor, Y=long_rec.y[:, cols])
    # Against the sample variance of the noise actually drawn.  Sampling spread of the
    # MAD estimate (n = 2e4): ~2 % on sigma^2; the current's fast transients after the
    # ~30 voltage and load steps add a few per cent upward (measured: +6.6 %, speed -1 %).
    noise = long_rec.y[:, cols] - long_rec.y_clean[:, cols]
    np.testing.assert_allclose(np.diag(kr.R_), noise.var(axis=0), rtol=0.1)
    assert kr.R_[0, 1] == 0.0


def test_estimate_noise_variance_ignores_steps_and_lost_samples():
    rng = np.random.default_rng(0)
    n = 20_000
    t = np.arange(n)
    signal = np.where((t // 1000) % 2 == 0, 0.0, 50.0) + np.sin(2 * np.pi * t / 5000)
    sigma = np.array([0.3, 2.0])
    Y = signal[:, None] + sigma * rng.standard_normal((n, 2))
    Y[::97, 1] = np.nan
    # Sampling spread of the MAD estimate with n = 2e4: a few per cent on sigma^2.
    np.testing.assert_allclose(estimate_noise_variance(Y), sigma**2, rtol=0.05)


def test_disturbance_input_is_dropped_and_sets_Q(motor, short_rec):
    std = 0.01
    kr = KalmanResidual(
        fs=FS,
        outputs=OUTS,
        R=_noise_var(short_rec, OUTS),
        disturbance="load",
        disturbance_std=std,
    ).fit(motor)
    assert kr.model_.inputs == ("voltage",)
    bd = np.asarray(control.c2d(motor.state_space(), 1 / FS, "zoh").B)[:, [1]]
    np.testing.assert_allclose(kr.Q_, std**2 * bd @ bd.T, rtol=1e-9)
    U, Y = record_signals(short_rec, kr.model_)
    assert kr.residuals(U, Y).shape == (len(U), 2)


def test_fit_on_a_discrete_statespace_and_clone(motor, short_rec):
    sys = motor.state_space(FS)
    R = _noise_var(short_rec, OUTS)
    a = KalmanResidual(R=R, outputs=OUTS).fit(sys)
    b = KalmanResidual(fs=FS, R=R, outputs=OUTS).fit(motor)
    np.testing.assert_allclose(a.P_, b.P_, rtol=1e-12)
    c = clone(KalmanResidual(fs=FS, Q="not checked until fit", steady_state=False))
    assert c.get_params()["Q"] == "not checked until fit"
    assert c.get_params()["steady_state"] is False


# ---------------------------------------------------------------- error paths
@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"Q": [[1.0, 0.0], [0.0, -1.0]]}, ParameterError, "Q must be positive semidefinite"),
        ({"Q": [[1.0, 0.5], [0.0, 1.0]]}, ParameterError, "Q must be symmetric"),
        ({"Q": np.eye(3)}, ShapeError, r"Incompatible dimensions of Q; expected \(2, 2\)"),
        ({"Q": [[np.nan, 0.0], [0.0, 1.0]]}, ParameterError, "Q must be finite"),
        ({"R": np.zeros((2, 2))}, ParameterError, "R must be positive definite"),
        ({"R": [1.0, 2.0, 3.0]}, ShapeError, r"Incompatible dimensions of R; expected \(2, 2\)"),
        (
            {"steady_state": False, "P0": -np.eye(2)},
            ParameterError,
            "P0 must be positive semidefinite",
        ),
        ({"steady_state": "no"}, TypeError, "steady_state must be a bool"),
        ({"whiten": 1}, TypeError, "whiten must be a bool"),
        ({"disturbance": "wind", "disturbance_std": 1.0}, ParameterError, "Unknown disturbance"),
        (
            {"disturbance": "load", "disturbance_std": 1.0, "inputs": ["voltage", "load"]},
            ParameterError,
            "also listed in inputs",
        ),
        ({"disturbance": "load"}, ParameterError, "disturbance_std is required"),
        ({"disturbance_std": 1.0}, ParameterError, "disturbance is None"),
        (
            {"disturbance": "load", "disturbance_std": -1.0},
            ParameterError,
            "disturbance_std must be finite and > 0",
        ),
        (
            {"disturbance": "load", "disturbance_std": 1.0, "Q": np.eye(2)},
            ParameterError,
            "Q and disturbance='load' both set",
        ),
    ],
)
def test_fit_errors(motor, kwargs, error, match):
    params = {"fs": FS, "outputs": OUTS, "R": [1e-3, 1e2], **kwargs}
    with pytest.raises(error, match=match):
        KalmanResidual(**params).fit(motor)


def test_without_R_and_Y_the_rated_default_is_used(motor):
    # details of the default (rated values at DEFAULT_SNR_DB): tests/test_faces_defaults.py
    kf = KalmanResidual(fs=FS, outputs=OUTS).fit(motor)
    assert kf.R_.shape == (2, 2) and np.all(np.diag(kf.R_) > 0)


def test_bad_Y_for_R(motor):
    with pytest.raises(ShapeError, match=r"Incompatible dimensions of Y; expected \(n_samples, 2"):
        KalmanResidual(fs=FS, outputs=OUTS).fit(motor, Y=np.ones((100, 3)))
    flat = np.column_stack([np.ones(100), np.arange(100.0)])  # no noise at all
    with pytest.raises(ParameterError, match="zero spread"):
        KalmanResidual(fs=FS, outputs=OUTS).fit(motor, Y=flat)
    with pytest.raises(ShapeError, match="n_samples >= 3"):
        estimate_noise_variance(np.ones((2, 2)))
    with pytest.raises(ParameterError, match="finite first differences"):
        estimate_noise_variance(np.full((5, 1), np.nan))


def test_U_and_Y_checked_at_fit(motor):
    with pytest.raises(ShapeError, match="U and Y must have the same number of samples"):
        KalmanResidual(fs=FS, outputs=OUTS).fit(motor, U=np.ones((9, 2)), Y=np.ones((10, 2)))
    kr = KalmanResidual(fs=FS, outputs=OUTS)
    with pytest.raises(
        ShapeError, match=r"Incompatible dimensions of U; expected \(n_samples, 2\)"
    ):
        kr.fit(motor, U=np.ones((10, 3)), Y=np.ones((10, 2)))
    with pytest.raises(NotFittedError):  # a failed fit leaves the estimator unfitted
        kr.reset()


def test_dare_without_solution():
    # An unstable mode that the output does not see: not detectable.
    sys = control.ss(np.diag([1.1, 0.5]), np.ones((2, 1)), [[0.0, 1.0]], [[0.0]], 0.01)
    with pytest.raises(ParameterError, match="the DARE has no stabilising solution"):
        KalmanResidual(R=[[1.0]], Q=np.eye(2)).fit(sys)


def test_not_fitted_and_signal_shapes(motor, short_rec):
    kr = KalmanResidual(fs=FS, outputs=OUTS, steady_state=False)
    for call in (
        lambda: kr.residuals(np.ones((3, 2)), np.ones((3, 2))),
        lambda: kr.update(np.ones(2), np.ones(2)),
        kr.reset,
        lambda: kr.gain_schedule(3),
    ):
        with pytest.raises(NotFittedError):
            call()
    kr.set_params(R=_noise_var(short_rec, OUTS)).fit(motor)
    with pytest.raises(ShapeError, match=r"Incompatible dimensions of Y; expected \(n_samples, 2"):
        kr.residuals(np.ones((3, 2)), np.ones((3, 3)))
    with pytest.raises(ShapeError, match=r"Incompatible dimensions of u; expected \(2,\)"):
        kr.update(np.ones(3), np.ones(2))
    with pytest.raises(ShapeError, match=r"Incompatible dimensions of x0; expected \(2,\)"):
        kr.reset(np.ones(3))
    steady = KalmanResidual(fs=FS, outputs=OUTS, R=[1.0, 1.0]).fit(motor)
    with pytest.raises(ParameterError, match="gain_schedule needs the time-varying filter"):
        steady.gain_schedule(3)
    assert kr.residuals(np.ones((0, 2)), np.ones((0, 2))).shape == (0, 2)


# ================================================================ extended filter
@pytest.fixture(scope="module")
def tank():
    return ThreeTank()


@pytest.fixture(scope="module")
def tank_runs(tank):
    healthy = simulate(tank, duration=3000, fs=1.0, snr_db=40, seed=0)
    leak = Fault(kind="mechanical", target="leak3", magnitude=0.3, onset=1000)
    faulty = simulate(tank, duration=3000, fs=1.0, snr_db=40, seed=0, faults=[leak])
    R = np.asarray(healthy.meta["noise_std"]) ** 2
    ekf = ExtendedKalmanResidual(fs=1.0, R=R).fit(tank)
    return {
        "healthy": healthy,
        "faulty": faulty,
        "ekf": ekf,
        "e_healthy": ekf.residuals(healthy.u, healthy.y),
        "e_faulty": ekf.residuals(faulty.u, faulty.y),
    }


def test_ekf_healthy_innovations_are_zero_mean_and_consistent(tank, tank_runs):
    e = tank_runs["e_healthy"]
    n = len(e)
    z = e.mean(axis=0) / (e.std(axis=0) / np.sqrt(n))
    assert np.all(np.abs(z) < 4.0), z
    wht = ExtendedKalmanResidual(fs=1.0, R=tank_runs["ekf"].R_, whiten=True).fit(tank)
    rec = tank_runs["healthy"]
    nis = np.sum(wht.residuals(rec.u, rec.y) ** 2, axis=1)
    assert abs(nis.mean() - 3.0) < 0.2 * 3.0
    assert wht.residual_names_ == ("white_h1", "white_h2", "white_h3")


def test_ekf_leak_shifts_the_innovations_after_onset(tank_runs):
    e_h, e_f = tank_runs["e_healthy"], tank_runs["e_faulty"]
    # Paired runs: identical before the leak acts (it first shows in x[1001]).
    np.testing.assert_array_equal(e_f[:1001], e_h[:1001])
    after = slice(1100, None)
    se = e_h[after].std(axis=0) / np.sqrt(len(e_h[after]))
    z = e_f[after].mean(axis=0) / se
    assert z[2] < -10.0  # tank 3 loses water: measured below predicted
    nis_f = np.sum(e_f[after] ** 2 / np.diag(tank_runs["ekf"].R_), axis=1)
    assert nis_f.mean() > 16.27  # chi2(3) 99.9 % quantile, on average


def test_ekf_batch_equals_streaming_and_lost_samples(tank, tank_runs):
    rec = tank_runs["faulty"]
    ekf = ExtendedKalmanResidual(fs=1.0, R=tank_runs["ekf"].R_).fit(tank)
    U, Y = rec.u[900:1300], rec.y[900:1300].copy()
    Y[[5, 150], 1] = np.nan
    batch = ekf.residuals(U, Y)
    ekf.reset()
    stream, flags = [], []
    for u, y in zip(U, Y, strict=True):
        stream.append(ekf.update(u, y))
        flags.append(ekf.missing_)
    np.testing.assert_array_equal(batch, np.array(stream))
    assert np.flatnonzero(flags).tolist() == [5, 150]
    assert np.all(np.isnan(batch[[5, 150]]))
    assert np.isfinite(batch[[4, 6, 149, 151]]).all()


def test_ekf_jacobian_matches_expm_of_the_linearisation(tank):
    ekf = ExtendedKalmanResidual(fs=1.0, R=np.full(3, 1e-5)).fit(tank)
    q = np.asarray(tank.nominal_flows)
    h = tank.steady_state(q)
    Ac = np.asarray(tank.linearize(q=q).A)
    # At a steady state every RK4 stage sits at h: the step's Jacobian is the 4th-order
    # Taylor polynomial of expm(Ac dt); the remainder (|Ac| dt)^5 / 120 is ~1e-10.
    np.testing.assert_allclose(ekf._jacobian(h, q), scipy.linalg.expm(Ac), atol=1e-8)


def test_ekf_defaults_and_R_from_Y(tank, tank_runs):
    rec = tank_runs["healthy"]
    ekf = ExtendedKalmanResidual(fs=1.0).fit(tank, U=rec.u, Y=rec.y)
    true = np.asarray(rec.meta["noise_std"]) ** 2
    np.testing.assert_allclose(np.diag(ekf.R_), true, rtol=0.1)  # MAD estimate, n = 3000
    np.testing.assert_allclose(ekf.Q_, 1e-6 * np.diag(np.diag(ekf.R_)), rtol=1e-12)
    np.testing.assert_allclose(ekf.rest_state(rec.u[0]), rec.x[0], rtol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "plant", "error", "match"),
    [
        ({"fs": 1.0, "R": [1.0, 1.0, 1.0]}, DCMotor(), TypeError, "plant must be a ThreeTank"),
        ({"R": [1.0, 1.0, 1.0]}, ThreeTank(), ParameterError, "fs is required"),
        ({"fs": -1.0, "R": [1.0, 1.0, 1.0]}, ThreeTank(), ParameterError, "fs must be finite"),
        ({"fs": 1.0, "R": [1.0, 1.0]}, ThreeTank(), ShapeError, "Incompatible dimensions of R"),
        (
            {"fs": 1.0, "R": [1.0, 1.0, 1.0], "Q": -np.eye(3)},
            ThreeTank(),
            ParameterError,
            "Q must be positive semidefinite",
        ),
        ({"fs": 1.0, "R": [1.0] * 3, "substeps": 0}, ThreeTank(), ParameterError, "substeps"),
        ({"fs": 1.0, "R": [1.0] * 3, "substeps": 1.5}, ThreeTank(), TypeError, "substeps"),
        ({"fs": 1.0, "R": [1.0] * 3, "whiten": None}, ThreeTank(), TypeError, "whiten"),
    ],
)
def test_ekf_fit_errors(kwargs, plant, error, match):
    with pytest.raises(error, match=match):
        ExtendedKalmanResidual(**kwargs).fit(plant)


def test_ekf_not_fitted_and_shapes(tank):
    ekf = ExtendedKalmanResidual(fs=1.0, R=[1e-5] * 3)
    with pytest.raises(NotFittedError):
        ekf.update(np.ones(2), np.ones(3))
    with pytest.raises(NotFittedError):
        ekf.residuals(np.ones((2, 2)), np.ones((2, 3)))
    ekf.fit(tank)
    with pytest.raises(ShapeError, match=r"Incompatible dimensions of y; expected \(3,\)"):
        ekf.update(np.ones(2), np.ones(2))
    with pytest.raises(ShapeError, match=r"Incompatible dimensions of x0; expected \(3,\)"):
        ekf.reset(np.ones(2))
    with pytest.raises(ParameterError, match="u must be finite"):
        ekf.update([np.nan, 1e-5], [0.3, 0.2, 0.25])
    assert ekf.residuals(np.ones((0, 2)), np.ones((0, 3))).shape == (0, 3)
