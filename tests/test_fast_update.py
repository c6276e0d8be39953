"""Streaming ``update`` of the linear residual generators and of the CUSUM.

The compiled step behind ``update`` must give the numbers of the batch
``residuals`` / ``decision_function`` and of the plain NumPy step it replaced
(written out here as the reference), take every input the checked path takes,
and refuse the same inputs with the same errors, changing nothing.
"""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from fdi.decision import CUSUM
from fdi.exceptions import ParameterError, ShapeError
from fdi.faults import Fault
from fdi.plants import DCMotor
from fdi.residuals import KalmanResidual, LuenbergerObserver, record_signals
from fdi.residuals.banks import DedicatedObserverScheme, GeneralizedObserverScheme
from fdi.residuals.input_estimator import UnknownInputEstimator
from fdi.residuals.parity import ParitySpace
from fdi.residuals.uio import UnknownInputObserver
from fdi.simulate import simulate

FS = 2000.0
OUTS = ("current", "speed")
#: Largest difference allowed, relative to the largest residual of the record.
RTOL = 1e-12

GENERATORS = {
    "luenberger": lambda m, Y: LuenbergerObserver(fs=FS, bandwidth_hz=50.0, outputs=OUTS).fit(m),
    "luenberger-speed": lambda m, Y: LuenbergerObserver(
        fs=FS, inputs=("voltage",), outputs=("speed",)
    ).fit(m),
    "kalman": lambda m, Y: KalmanResidual(fs=FS, outputs=OUTS).fit(m, Y=Y),
    "kalman-white": lambda m, Y: KalmanResidual(fs=FS, outputs=OUTS, whiten=True).fit(m, Y=Y),
    "kalman-tv": lambda m, Y: KalmanResidual(fs=FS, outputs=OUTS, steady_state=False).fit(m, Y=Y),
    "parity": lambda m, Y: ParitySpace(fs=FS).fit(m),
    "uio": lambda m, Y: UnknownInputObserver(fs=FS).fit(m),
    "input-estimator": lambda m, Y: UnknownInputEstimator(fs=FS).fit(m),
    "dos": lambda m, Y: DedicatedObserverScheme(fs=FS).fit(m),
    "gos": lambda m, Y: GeneralizedObserverScheme(fs=FS).fit(m),
}
LINEAR_FORM = [k for k in GENERATORS if k != "kalman-tv"]  # steps on ``form_``


@pytest.fixture(scope="module")
def motor():
    return DCMotor()


@pytest.fixture(scope="module")
def record(motor):
    f = Fault(kind="sensor", target="speed", mode="bias", magnitude=0.03, onset=0.25)
    return simulate(motor, duration=0.5, fs=FS, snr_db=30.0, seed=5, faults=[f])


@pytest.fixture(scope="module", params=list(GENERATORS))
def gen_case(request, motor, record):
    gen = GENERATORS[request.param](motor, record.y[:, [0, 2]])
    U, Y = record_signals(record, gen.model_)
    return request.param, gen, np.ascontiguousarray(U), np.ascontiguousarray(Y)


def _stream(gen, U, Y):
    gen.reset()
    return np.array([gen.update(u, y) for u, y in zip(U, Y, strict=True)])


def _with_lost(Y):
    Y = Y.copy()
    Y[[0, 40, 41, 300], 0] = np.nan
    Y[[120, 121], -1] = np.inf
    return Y


def _reference(gen, U, Y):
    """The NumPy step of a :class:`~fdi.residuals.base.LinearForm` (lost samples predicted)."""
    f = gen.form_
    xi = gen.initial_state(U[0], Y[0])
    out = []
    for u, y in zip(U, Y, strict=True):
        if np.all(np.isfinite(y)):
            w = np.concatenate([u, y])
            out.append(f.H @ xi + f.J @ w)
            xi = f.F @ xi + f.G @ w
        else:
            out.append(np.full(f.H.shape[0], np.nan))
            xi = f.F_miss @ xi + f.G_miss @ u
    return np.array(out)


def _assert_close(got, want):
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
    ok = np.isfinite(want)
    scale = np.max(np.abs(want[ok]))
    np.testing.assert_allclose(got[ok], want[ok], rtol=0.0, atol=RTOL * scale)


# ------------------------------------------------------------------ generators
def test_streaming_equals_batch_residuals(gen_case):
    _, gen, U, Y = gen_case
    _assert_close(_stream(gen, U, Y), gen.residuals(U, Y))


def test_streaming_equals_the_numpy_step_with_lost_samples(gen_case):
    name, gen, U, Y = gen_case
    Yl = _with_lost(Y)
    got = _stream(gen, U, Yl)
    if name in LINEAR_FORM:  # the time-varying filter steps on its gain schedule instead
        _assert_close(got, _reference(gen, U, Yl))
    assert np.all(np.isnan(got[[0, 40, 41, 120, 121, 300]]))
    _assert_close(gen.residuals(U, Yl), got)


def test_lost_sample_sets_missing_and_predicts(gen_case):
    _, gen, U, Y = gen_case
    gen.reset()
    gen.update(U[0], Y[0])
    assert gen.missing_ is False
    y = Y[1].copy()
    y[0] = np.nan
    r = gen.update(U[1], y)
    assert np.all(np.isnan(r)) and gen.missing_ is True
    gen.update(U[2], Y[2])
    assert gen.missing_ is False


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("at", [0, 7], ids=["first-sample", "later-sample"])
def test_nonfinite_known_input_raises_and_changes_nothing(gen_case, bad, at):
    _, gen, U, Y = gen_case
    want = _stream(gen, U, Y)
    gen.reset()
    got = [gen.update(U[k], Y[k]) for k in range(at)]
    u_bad = U[at].copy()
    u_bad[0] = bad
    with pytest.raises(ParameterError, match=r"u must be finite \(the known inputs\)"):
        gen.update(u_bad, Y[at])
    with pytest.raises(ParameterError, match=r"u must be finite \(the known inputs\)"):
        gen.update(u_bad.tolist(), Y[at].tolist())
    got += [gen.update(u, y) for u, y in zip(U[at:], Y[at:], strict=True)]
    np.testing.assert_array_equal(np.array(got), want)


def test_reset_reproduces_a_run(gen_case):
    _, gen, U, Y = gen_case
    Yl = _with_lost(Y)
    first = _stream(gen, U, Yl)
    np.testing.assert_array_equal(_stream(gen, U, Yl), first)
    # A run with an explicit initial state is reproduced as well.
    x0 = np.zeros(gen.form_.F.shape[0]) if hasattr(gen, "form_") else None
    runs = []
    for _ in range(2):
        gen.reset(x0)
        runs.append(np.array([gen.update(u, y) for u, y in zip(U, Yl, strict=True)]))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_every_input_layout_gives_the_array_numbers(gen_case):
    _, gen, U, Y = gen_case
    want = _stream(gen, U, Y)
    Ur, Yr = U.copy(), Y.copy()
    Ur.flags.writeable = False
    Yr.flags.writeable = False
    layouts = {
        "lists": (U.tolist(), Y.tolist()),
        "tuples": ([tuple(u) for u in U], [tuple(y) for y in Y]),
        "strided rows": (list(np.asfortranarray(U)), list(np.asfortranarray(Y))),
        "read-only rows": (list(Ur), list(Yr)),
        "read-only y only": (list(U), list(Yr)),
        "rows of shape (1, n)": ([u[None, :] for u in U], [y[None, :] for y in Y]),
        "float32 u": (list(U.astype(np.float32)), list(Y)),
        "unpickled rows": (
            list(pickle.loads(pickle.dumps(U))),
            list(pickle.loads(pickle.dumps(Y))),
        ),
        "big-endian y": (list(U), list(Y.astype(">f8"))),
    }
    for name, (A, B) in layouts.items():
        got = _stream(gen, A, B)
        if name == "float32 u":
            np.testing.assert_array_equal(got, _stream(gen, U.astype(np.float32).astype(float), Y))
        else:
            np.testing.assert_array_equal(got, want, err_msg=name)


def test_wrong_shapes_raise_the_checked_errors_and_change_nothing(gen_case):
    _, gen, U, Y = gen_case
    nu, ny = U.shape[1], Y.shape[1]
    want = _stream(gen, U, Y)
    gen.reset()
    got = [gen.update(U[k], Y[k]) for k in range(3)]
    with pytest.raises(ShapeError, match=rf"dimensions of u; expected \({nu},\) but found"):
        gen.update(np.zeros(nu + 1), Y[3])
    with pytest.raises(ShapeError, match=rf"dimensions of y; expected \({ny},\) but found"):
        gen.update(U[3], np.zeros(ny + 1))
    got += [gen.update(u, y) for u, y in zip(U[3:], Y[3:], strict=True)]
    np.testing.assert_array_equal(np.array(got), want)


def test_each_update_returns_a_new_array(gen_case):
    _, gen, U, Y = gen_case
    gen.reset()
    a = gen.update(U[0], Y[0])
    keep = a.copy()
    b = gen.update(U[1], Y[1])
    assert a is not b and not np.shares_memory(a, b)
    np.testing.assert_array_equal(a, keep)


def test_pickled_and_copied_generators_stream_on_their_own(gen_case):
    _, gen, U, Y = gen_case
    want = _stream(gen, U, Y)
    gen.reset()
    head = [gen.update(u, y) for u, y in zip(U[:50], Y[:50], strict=True)]
    for twin in (pickle.loads(pickle.dumps(gen)), copy.deepcopy(gen), copy.copy(gen)):
        tail = [twin.update(u, y) for u, y in zip(U[50:], Y[50:], strict=True)]
        np.testing.assert_array_equal(np.array(head + tail), want)
    tail = [gen.update(u, y) for u, y in zip(U[50:], Y[50:], strict=True)]
    np.testing.assert_array_equal(np.array(head + tail), want)


def test_update_right_after_fit_needs_no_reset(motor, record):
    gen = LuenbergerObserver(fs=FS, bandwidth_hz=50.0, outputs=OUTS).fit(motor)
    U, Y = record_signals(record, gen.model_)
    got = np.array([gen.update(u, y) for u, y in zip(U, Y, strict=True)])
    _assert_close(got, gen.residuals(U, Y))


def test_initial_state_of_another_size_is_refused_at_the_first_step(motor, record):
    gen = LuenbergerObserver(fs=FS, bandwidth_hz=50.0, outputs=OUTS).fit(motor)
    U, Y = record_signals(record, gen.model_)
    gen.reset(np.zeros(3))
    with pytest.raises(ShapeError, match=r"dimensions of x0; expected \(2,\) but found \(3,\)"):
        gen.update(U[0], Y[0])


def test_steady_kalman_reports_the_steady_covariances(motor, record):
    kf = KalmanResidual(fs=FS, outputs=OUTS).fit(motor, Y=record.y[:, [0, 2]])
    U, Y = record_signals(record, kf.model_)
    kf.reset()
    for u, y in zip(U[:5], Y[:5], strict=True):
        kf.update(u, y)
        np.testing.assert_array_equal(kf.S_k_, kf.S_)
        np.testing.assert_array_equal(kf.P_k_, kf.P_)


# ---------------------------------------------------------------------- CUSUM
@pytest.fixture(scope="module")
def residuals(motor, record):
    gen = LuenbergerObserver(fs=FS, bandwidth_hz=50.0, outputs=OUTS).fit(motor)
    healthy = simulate(motor, duration=2.0, fs=FS, snr_db=30.0, seed=9)
    R_fit = gen.residuals(*record_signals(healthy, gen.model_))
    R = gen.residuals(*record_signals(record, gen.model_))
    R[[10, 11, 500], 0] = np.nan
    return R_fit, R


CUSUMS = {
    "fit": {},
    "fit-restart": {"restart": True},
    "none": {"scale": "none", "h": 5.0},
    "trailing": {"scale": "trailing", "scale_window": 50, "scale_guard": 10},
}


@pytest.mark.parametrize("kwargs", list(CUSUMS.values()), ids=list(CUSUMS))
def test_cusum_update_equals_decision_function(residuals, kwargs):
    R_fit, R = residuals
    det = CUSUM(drift=0.5, false_alarm_rate=1e-2, **kwargs).fit(R_fit)
    want = det.decision_function(R)
    det.reset()
    got, alarms = [], []
    for r in R:
        got.append(det.update(r))
        alarms.append(det.alarm_)
        assert det.score_ == got[-1]
    # The batch path sums in blocks (Lindley's closed form): equal up to rounding.
    np.testing.assert_allclose(np.array(got), want, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(np.array(alarms), det.predict(R))
    assert all(type(s) is float for s in got)
    if det.scale != "trailing":
        np.testing.assert_array_equal(np.array(got), _reference_cusum(det, R))


def _reference_cusum(det, R):
    """The NumPy recursion of the CUSUM, sample by sample (lost samples hold the score)."""
    n = R.shape[1]
    k = det.drift
    h = det.threshold_ if det.restart else np.inf
    g = np.zeros(2 * n)
    score, out = 0.0, []
    for r in R:
        if not np.isnan(r).any():
            z = r if det.scale == "none" else (r - det.scaler_.loc_) / det.scaler_.scale_
            g = np.maximum(0.0, g + np.concatenate([z - k, -z - k]))
            s = float(g.max())
            if s > h:
                g[:] = 0.0
            score = s
        out.append(score)
    return np.array(out)


@pytest.mark.parametrize("kwargs", list(CUSUMS.values()), ids=list(CUSUMS))
def test_cusum_any_input_layout_gives_the_same_statistics(residuals, kwargs):
    R_fit, R = residuals
    det = CUSUM(drift=0.5, false_alarm_rate=1e-2, **kwargs).fit(R_fit)
    Rr = R.copy()
    Rr.flags.writeable = False
    runs = []
    for rows in (list(R), R.tolist(), list(np.asfortranarray(R)), list(Rr)):
        det.reset()
        out = []
        for k, r in enumerate(rows):
            # Mix the compiled and the checked path within one run.
            s = det.update(list(r) if k % 7 == 3 else r)
            out.append([s, det.alarm_, *det.statistics_])
        runs.append(np.array(out))
    for other in runs[1:]:
        np.testing.assert_array_equal(other, runs[0])


def test_cusum_refuses_inf_and_wrong_shapes_and_changes_nothing(residuals):
    R_fit, R = residuals
    det = CUSUM(drift=0.5, false_alarm_rate=1e-2).fit(R_fit)
    want = det.decision_function(R)
    det.reset()
    got = [det.update(r) for r in R[:20]]
    g = det.statistics_.copy()
    with pytest.raises(ParameterError, match=r"r must not contain inf"):
        det.update(np.array([np.inf, 0.0]))
    with pytest.raises(ParameterError, match=r"r must not contain inf"):
        det.update(np.array([np.nan, -np.inf]))
    with pytest.raises(ShapeError, match=r"dimensions of r; expected \(2,\) but found \(3,\)"):
        det.update(np.zeros(3))
    np.testing.assert_array_equal(det.statistics_, g)
    got += [det.update(r) for r in R[20:]]
    np.testing.assert_array_equal(np.array(got), _reference_cusum(det, R))
    np.testing.assert_allclose(np.array(got), want, rtol=1e-9, atol=1e-9)


def test_cusum_statistics_are_all_g_plus_then_all_g_minus(residuals):
    R_fit, _ = residuals
    det = CUSUM(drift=0.0, false_alarm_rate=1e-2, scale="none", h=10.0).fit(R_fit)
    det.update(np.array([1.0, -2.0]))
    np.testing.assert_array_equal(det.statistics_, [1.0, 0.0, 0.0, 2.0])


def test_cusum_pickled_mid_stream_goes_on(residuals):
    R_fit, R = residuals
    det = CUSUM(drift=0.5, false_alarm_rate=1e-2).fit(R_fit)
    want = det.decision_function(R)
    det.reset()
    head = [det.update(r) for r in R[:100]]
    twin = pickle.loads(pickle.dumps(det))
    tail = [twin.update(r) for r in R[100:]]
    np.testing.assert_array_equal(np.array(head + tail), _reference_cusum(det, R))
    np.testing.assert_allclose(np.array(head + tail), want, rtol=1e-9, atol=1e-9)
