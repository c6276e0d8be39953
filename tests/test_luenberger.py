"""Luenberger observer: gain design against python-control, residuals on simulated motors."""

from __future__ import annotations

import control
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from sklearn.base import clone
from sklearn.exceptions import NotFittedError

from fdi.exceptions import ParameterError, ShapeError
from fdi.faults import Fault
from fdi.plants.dc_motor import DCMotor
from fdi.residuals.base import record_signals
from fdi.residuals.luenberger import (
    LuenbergerObserver,
    lmi_observer_gain,
    observability_rank,
    place_observer_gain,
)
from fdi.simulate import simulate

FS = 2000.0
CTMS_POLES = [-20.0, -25.0]


@pytest.fixture(scope="module")
def healthy():
    return simulate(DCMotor(), duration=1.0, fs=FS, seed=11)


@pytest.fixture(scope="module")
def noisy():
    return simulate(DCMotor(), duration=1.0, fs=FS, snr_db=30.0, seed=12)


def _scale(Y):
    """Per-column signal scale used for 'relative to the signal'."""
    return np.max(np.abs(Y), axis=0)


def _reference_loop(obs, U, Y, x0):
    """Eqs. (3)-(5) written out directly (independent of LinearForm), lost samples predicted."""
    m = obs.model_
    x = np.array(x0, dtype=float)
    out = []
    for u, y in zip(U, Y, strict=True):
        yhat = m.C @ x + m.D @ u
        if np.all(np.isfinite(y)):
            r = y - yhat
            x = m.A @ x + m.B @ u + obs.L_ @ r
        else:
            r = np.full(len(y), np.nan)
            x = m.A @ x + m.B @ u
        out.append(r)
    return np.array(out)


# --------------------------------------------------------------------- oracles
def test_place_gain_matches_ctms_textbook_values():
    sys = DCMotor("ctms").state_space()
    A, C = sys.A, sys.C[1:2, :]  # speed only; states (current, speed)
    L = place_observer_gain(A, C, CTMS_POLES)
    assert L.shape == (2, 1)
    np.testing.assert_allclose(L[:, 0], [413.98, 33.0], atol=0.01)
    np.testing.assert_allclose(
        np.sort(np.linalg.eigvals(A - L @ C).real), [-25.0, -20.0], rtol=1e-10
    )


@pytest.mark.parametrize("fs", [100.0, 2000.0])
def test_discrete_design_puts_poles_at_exp_p_dt(fs):
    obs = LuenbergerObserver(fs=fs, poles=CTMS_POLES, outputs=["speed"]).fit(DCMotor("ctms"))
    m = obs.model_
    expected = np.sort(np.exp(np.array(CTMS_POLES) / fs))
    np.testing.assert_allclose(
        np.sort(np.linalg.eigvals(m.A - obs.L_ @ m.C).real), expected, rtol=0, atol=1e-9
    )
    np.testing.assert_allclose(np.sort(obs.poles_.real), expected, rtol=0, atol=1e-9)
    # The continuous gain would not give these poles in the discrete step.
    L_c = place_observer_gain(DCMotor("ctms").state_space().A, [[0.0, 1.0]], CTMS_POLES)
    wrong = np.sort(np.abs(np.linalg.eigvals(m.A - L_c @ m.C)))
    assert np.max(np.abs(wrong - expected)) > 1e-3


@pytest.mark.parametrize("fs", [100.0, 2000.0])
def test_discretisation_equals_control_c2d(fs):
    sys = DCMotor("ctms").state_space()
    ref = control.c2d(sys, 1.0 / fs, "zoh")
    for source in (sys, DCMotor("ctms")):
        obs = LuenbergerObserver(fs=fs, bandwidth_hz=1.0).fit(source)
        for got, want in zip("ABCD", (ref.A, ref.B, ref.C, ref.D), strict=True):
            np.testing.assert_allclose(getattr(obs.model_, got), want, rtol=1e-12, atol=1e-14)
        assert obs.model_.dt == pytest.approx(1.0 / fs, rel=1e-15)


def test_fit_on_discrete_statespace_equals_fit_on_plant():
    a = LuenbergerObserver(fs=FS, bandwidth_hz=50.0).fit(DCMotor())
    b = LuenbergerObserver(bandwidth_hz=50.0).fit(DCMotor().state_space(FS))
    np.testing.assert_allclose(a.L_, b.L_, rtol=1e-12, atol=0)


def test_batch_matches_python_control_forced_response(noisy):
    obs = LuenbergerObserver(fs=FS, bandwidth_hz=50.0).fit(DCMotor())
    U, Y = record_signals(noisy, obs.model_)
    f = obs.form_
    filt = control.ss(f.F, f.G, f.H, f.J, 1.0 / FS)
    x0 = obs.rest_state(U[0])
    resp = control.forced_response(filt, U=np.hstack([U, Y]).T, X0=x0)  # signals x time
    R_ref = np.asarray(resp.outputs).T
    R = obs.residuals(U, Y)
    np.testing.assert_allclose(R, R_ref, rtol=1e-9, atol=1e-9 * np.max(np.abs(R_ref)))


# ---------------------------------------------------------------- residuals
@pytest.mark.parametrize(
    "params",
    [
        {"bandwidth_hz": 50.0},
        {"poles": [-20.0, -25.0]},
        {"poles": [-300.0 + 200.0j, -300.0 - 200.0j]},
        {"design": "lmi", "decay": 0.5},
        {"bandwidth_hz": 50.0, "outputs": ["speed"]},
        {"bandwidth_hz": 50.0, "outputs": ["current"]},
    ],
)
def test_healthy_noiseless_residual_is_zero(healthy, params):
    obs = LuenbergerObserver(fs=FS, **params).fit(DCMotor())
    U, Y = record_signals(healthy, obs.model_)
    R = obs.residuals(U, Y)
    assert R.shape == Y.shape
    assert np.all(np.abs(R) <= 1e-9 * _scale(Y))


def test_batch_equals_looped_update(noisy):
    obs = LuenbergerObserver(fs=FS, bandwidth_hz=50.0).fit(DCMotor())
    U, Y = record_signals(noisy, obs.model_)
    R = obs.residuals(U, Y)
    obs.reset()
    R_loop = np.array([obs.update(u, y) for u, y in zip(U, Y, strict=True)])
    np.testing.assert_allclose(R, R_loop, rtol=1e-10, atol=1e-10 * np.max(np.abs(R_loop)))
    # Residuals of a noisy record are not zero: the comparison means something.
    assert np.min(np.std(R, axis=0) / _scale(Y)) > 1e-3
    np.testing.assert_allclose(R_loop, _reference_loop(obs, U, Y, obs.rest_state(U[0])))


def test_lost_sample_predicts_and_reconverges(healthy):
    obs = LuenbergerObserver(fs=FS, bandwidth_hz=50.0).fit(DCMotor())
    U, Y = record_signals(healthy, obs.model_)
    Y = Y.copy()
    lost = [5, 6, 300]
    Y[lost, 1] = np.nan
    x0 = obs.rest_state(U[0]) + np.array([1.0, 50.0])  # a wrong start, to see convergence
    obs.reset(x0)
    R, miss = [], []
    for u, y in zip(U, Y, strict=True):
        R.append(obs.update(u, y))
        miss.append(obs.missing_)
    R = np.array(R)
    assert np.all(np.isnan(R[lost]))
    assert [k for k, flag in enumerate(miss) if flag] == lost
    others = np.setdiff1d(np.arange(len(R)), lost)
    assert np.all(np.isfinite(R[others]))
    assert np.max(np.abs(R[7])) > 1e-3  # still converging right after the gap
    assert np.all(np.abs(R[-200:]) <= 1e-9 * _scale(Y[~np.isnan(Y[:, 1])]))
    np.testing.assert_allclose(R, _reference_loop(obs, U, Y, x0), rtol=1e-12, atol=1e-12)
    # The batch path with NaN gives the same numbers as streaming from its own start.
    obs.reset()
    R_stream = np.array([obs.update(u, y) for u, y in zip(U, Y, strict=True)])
    np.testing.assert_array_equal(obs.residuals(U, Y), R_stream)


def test_actuator_loss_makes_residual_nonzero_after_onset():
    fault = Fault(kind="actuator", target="drive", mode="loss", magnitude=0.2, onset=0.5)
    rec = simulate(DCMotor(), duration=1.0, fs=FS, faults=[fault], seed=11)
    obs = LuenbergerObserver(fs=FS, bandwidth_hz=50.0).fit(DCMotor())
    U, Y = record_signals(rec, obs.model_)
    R = obs.residuals(U, Y)
    k = int(0.5 * FS)
    scale = _scale(Y)
    assert np.all(np.abs(R[:k]) <= 1e-9 * scale)
    # A 20 % loss of drive effectiveness changes the current by ~20 %: far above the floor.
    assert np.all(np.max(np.abs(R[k:]), axis=0) > 1e-3 * scale)


def _steps(levels, holds, n):
    out = np.repeat(np.asarray(levels, dtype=float), holds)
    if out.size < n:
        out = np.concatenate([out, np.full(n - out.size, out[-1])])
    return out[:n]


_PROPERTY_OBSERVER = LuenbergerObserver(fs=FS, bandwidth_hz=50.0).fit(DCMotor())


@given(
    volts=st.lists(st.floats(0.0, 24.0), min_size=1, max_size=6),
    vholds=st.lists(st.integers(1, 200), min_size=6, max_size=6),
    loads=st.lists(st.floats(0.0, 0.05), min_size=1, max_size=4),
    lholds=st.lists(st.integers(1, 300), min_size=4, max_size=4),
)
def test_property_healthy_residual_stays_zero(volts, vholds, loads, lholds):
    n = 400
    command = _steps(volts, vholds[: len(volts)], n)
    load = _steps(loads, lholds[: len(loads)], n)
    rec = simulate(DCMotor(), duration=n / FS, fs=FS, command=command, load=load, seed=0)
    obs = _PROPERTY_OBSERVER
    U, Y = record_signals(rec, obs.model_)
    R = obs.residuals(U, Y)
    scale = np.maximum(_scale(Y), [DCMotor().rated["current"], DCMotor().rated["speed"]])
    assert np.all(np.abs(R) <= 1e-9 * scale)


# ---------------------------------------------------------------------- LMI
def test_lmi_design_meets_decay_and_gain_bound():
    obs = LuenbergerObserver(
        fs=FS, design="lmi", decay=0.5, gain_bound=2.0, outputs=["speed"]
    ).fit(DCMotor())
    rho = np.max(np.abs(np.linalg.eigvals(obs.model_.A - obs.L_ @ obs.model_.C)))
    assert rho <= 0.5
    assert np.max(np.abs(obs.poles_)) == pytest.approx(rho, rel=1e-12)
    assert np.linalg.norm(obs.L_, 2) <= 2.0
    # The plant alone decays slower than 0.5 per sample: the gain does work.
    assert np.max(np.abs(np.linalg.eigvals(obs.model_.A))) > 0.8


def test_lmi_gain_directly_on_both_outputs():
    Ad = DCMotor().state_space(FS).A
    L = lmi_observer_gain(Ad, np.eye(2), decay=0.3, gain_bound=1.5)
    assert np.max(np.abs(np.linalg.eigvals(Ad - L))) <= 0.3
    assert np.linalg.norm(L, 2) <= 1.5


def test_lmi_infeasible_raises():
    # With C = [0, 1], trace(A - L C) = trace(A) - L[1]; |eig| <= 0.5 needs |trace| <= 1,
    # i.e. L[1] >= trace(A) - 1 = 0.056: no gain with ||L|| <= 0.05 exists.
    Ad = DCMotor().state_space(FS).A
    assert np.trace(Ad) - 1.0 > 0.05
    obs = LuenbergerObserver(fs=FS, design="lmi", decay=0.5, gain_bound=0.05, outputs=["speed"])
    with pytest.raises(
        ParameterError, match=r"infeasible for decay = 0\.5 and gain_bound = 0\.05"
    ):
        obs.fit(DCMotor())


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"decay": 1.0}, r"decay must satisfy 0 < decay < 1; found 1\.0"),
        ({"decay": 0.0}, r"decay must satisfy 0 < decay < 1; found 0\.0"),
        ({"decay": "fast"}, r"decay must be a real number; found 'fast'"),
        ({"decay": 0.5, "gain_bound": -1.0}, r"gain_bound must be > 0; found -1\.0"),
        ({}, r"design='lmi' needs decay"),
        ({"decay": 0.5, "poles": [-1, -2]}, r"poles and bandwidth_hz are used only with"),
    ],
)
def test_lmi_parameter_errors(params, match):
    with pytest.raises(ParameterError, match=match):
        LuenbergerObserver(fs=FS, design="lmi", **params).fit(DCMotor())


# ------------------------------------------------------------- observability
def _unobservable_system():
    # The second state never reaches the output and does not drive the first one.
    return control.ss(
        [[0.9, 0.0], [0.1, 0.8]], [[1.0], [1.0]], [[1.0, 0.0]], [[0.0]], 0.01,
        inputs=["u"], outputs=["y"], states=["a", "b"],
    )  # fmt: skip


def test_unobservable_pair_raises():
    sys = _unobservable_system()
    assert observability_rank(sys.A, sys.C) == 1
    with pytest.raises(ParameterError, match=r"unobservable.*expected 2 but found 1"):
        place_observer_gain(sys.A, sys.C, [0.5, 0.6])
    with pytest.raises(ParameterError, match="unobservable"):
        LuenbergerObserver(poles=[-10.0, -20.0]).fit(sys)


def test_lmi_on_unobservable_pair_names_it():
    sys = _unobservable_system()  # hidden mode at 0.8 cannot be pushed below 0.5
    with pytest.raises(ParameterError, match=r"infeasible.*unobservable \(rank 1 < 2\)"):
        LuenbergerObserver(design="lmi", decay=0.5).fit(sys)


# ------------------------------------------------------------------ errors
@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"poles": [-1.0, -2.0], "bandwidth_hz": 5.0}, r"exactly one of poles and .*found both"),
        ({"poles": [-1.0, -2.0, -3.0]}, r"expected 2 \(one per state\) but found 3"),
        ({"poles": [-1.0]}, r"expected 2 \(one per state\) but found 1"),
        ({"poles": [1.0, -2.0]}, r"negative real part"),
        ({"poles": [-1.0 + 1.0j, -2.0]}, r"conjugate pairs"),
        ({"poles": [-1.0 + 1e4j, -1.0 - 1e4j]}, r"below Nyquist"),
        ({"poles": [-1.0, np.nan]}, r"poles must be finite"),
        ({"poles": "fast"}, r"poles must be a sequence of numbers"),
        ({"bandwidth_hz": -3.0}, r"bandwidth_hz must be > 0; found -3\.0"),
        ({"bandwidth_hz": 1000.0}, r"below the Nyquist frequency fs/2 = 1000 Hz; found 1000"),
        ({"bandwidth_hz": 5.0, "decay": 0.5}, r"decay and gain_bound are used only with"),
        ({"bandwidth_hz": 5.0, "design": "hinf"}, r"Unknown design 'hinf'"),
        ({"bandwidth_hz": 5.0, "outputs": ["torque"]}, r"Unknown output 'torque'; expected one"),
        ({"bandwidth_hz": 5.0, "inputs": ["flux"]}, r"Unknown input 'flux'; expected one"),
    ],
)
def test_design_errors(params, match):
    with pytest.raises(ParameterError, match=match):
        LuenbergerObserver(fs=FS, **params).fit(DCMotor())


def test_continuous_statespace_needs_fs():
    with pytest.raises(ParameterError, match=r"fs is required .*continuous StateSpace.*None"):
        LuenbergerObserver(bandwidth_hz=5.0).fit(DCMotor("ctms").state_space())
    with pytest.raises(ParameterError, match=r"fs must be finite and > 0; found -1"):
        LuenbergerObserver(fs=-1.0, bandwidth_hz=5.0).fit(DCMotor("ctms").state_space())


def test_plant_needs_fs():
    with pytest.raises(ParameterError, match=r"fs is required to design on a plant"):
        LuenbergerObserver(bandwidth_hz=5.0).fit(DCMotor())


def test_place_observer_gain_errors():
    A = np.array([[0.9, 0.1], [0.0, 0.8]])
    C = np.array([[1.0, 0.0]])
    with pytest.raises(ShapeError, match=r"dimensions of A; expected a square matrix but found"):
        place_observer_gain(A[:1], C, [0.1, 0.2])
    with pytest.raises(ShapeError, match=r"dimensions of C; expected \(n_outputs, 2\) but found"):
        place_observer_gain(A, [[1.0, 0.0, 0.0]], [0.1, 0.2])
    with pytest.raises(ParameterError, match=r"expected 2 \(one per state\) but found 3"):
        place_observer_gain(A, C, [0.1, 0.2, 0.3])
    with pytest.raises(ParameterError, match=r"cannot be placed"):
        place_observer_gain(A, C, [0.5, 0.5])  # repeated more often than outputs
    with pytest.raises(ParameterError, match=r"A and C must be finite"):
        place_observer_gain([[np.nan, 0.0], [0.0, 1.0]], C, [0.1, 0.2])


def test_signal_shape_errors():
    obs = LuenbergerObserver(fs=FS, bandwidth_hz=50.0).fit(DCMotor())
    U, Y = np.zeros((10, 2)), np.zeros((10, 2))
    with pytest.raises(ShapeError, match=r"dimensions of U; expected \(n_samples, 2\)"):
        obs.residuals(U[:, :1], Y)
    with pytest.raises(ShapeError, match=r"dimensions of Y; expected \(n_samples, 2\)"):
        obs.residuals(U, Y.T)
    with pytest.raises(ShapeError, match=r"same number of samples; found 10 and 9"):
        obs.residuals(U, Y[:9])
    with pytest.raises(ShapeError, match=r"dimensions of u; expected \(2,\) but found \(3,\)"):
        obs.update(np.zeros(3), np.zeros(2))
    with pytest.raises(ShapeError, match=r"dimensions of y; expected \(2,\) but found \(1,\)"):
        obs.update(np.zeros(2), np.zeros(1))


def test_not_fitted_errors():
    obs = LuenbergerObserver(fs=FS, bandwidth_hz=50.0)
    with pytest.raises(NotFittedError, match="not fitted"):
        obs.residuals(np.zeros((3, 2)), np.zeros((3, 2)))
    with pytest.raises(NotFittedError, match="not fitted"):
        obs.update(np.zeros(2), np.zeros(2))
    with pytest.raises(NotFittedError, match="not fitted"):
        obs.reset()


def test_estimator_contract():
    # __init__ stores arguments only: nonsense is accepted until fit.
    bad = LuenbergerObserver(poles="nonsense", design="nope")
    assert bad.get_params()["poles"] == "nonsense"
    obs = LuenbergerObserver(fs=FS, bandwidth_hz=50.0, outputs=["speed"])
    assert clone(obs).get_params() == obs.get_params()
    assert obs.fit(DCMotor()) is obs
    assert obs.residual_names_ == ("speed",)
    assert obs.L_.shape == (2, 1)
    assert obs.poles_.shape == (2,)
    assert obs.model_.inputs == ("voltage", "load")
    assert obs.residuals(np.zeros((0, 2)), np.zeros((0, 1))).shape == (0, 1)
