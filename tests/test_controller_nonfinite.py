"""Controllers, the control law and its estimators under NaN and inf inputs.

A non-finite measurement is a lost sample: PID and SMC give the last output
again and change no state (the next finite samples give exactly what an
instance that never saw the bad sample gives); the MPC's observer predicts
over it, exactly as over a NaN.  A non-finite reference or command is refused
before any state changes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fdi.control import (
    EffectivenessRLS,
    MPCController,
    PIDController,
    SlidingModeController,
    StateEstimate,
    augmented_motor_model,
    speed_controller,
)
from fdi.exceptions import ParameterError
from fdi.plants import DCMotor
from fdi.reconfiguration import ControlLaw
from fdi.residuals import LuenbergerObserver

FS = 2000.0
FS_MPC = 1000.0
MOTOR = DCMotor()
P = MOTOR.params
BAD = [
    pytest.param(math.nan, id="nan"),
    pytest.param(math.inf, id="inf"),
    pytest.param(-math.inf, id="-inf"),
]


def _pid():
    return PIDController(0.02, 2.0, 1e-5, fs=FS, u_min=-P.V_rated, u_max=P.V_rated)


def _smc():
    return SlidingModeController.for_motor(MOTOR, FS)


def _mpc_speed():
    return MPCController(MOTOR, FS_MPC, horizon=5, measured=("speed",), backend="osqp")


def _mpc_both():
    return MPCController(MOTOR, FS_MPC, horizon=5, backend="osqp")


CONTROLLERS = {"pid": _pid, "smc": _smc, "mpc-speed": _mpc_speed, "mpc-current-speed": _mpc_both}


def _samples(name, n=30):
    """A deterministic (r, y) sequence: a speed approaching a step of the reference."""
    k = np.arange(n)
    r = np.where(k < 10, 0.3, 0.6) * P.w_rated
    speed = 0.3 * P.w_rated * (1.0 + 0.8 * (1.0 - np.exp(-k / 8.0))) + 2.0 * np.sin(0.7 * k)
    current = 0.5 * P.I_rated + 0.1 * np.cos(0.4 * k)
    if name == "mpc-current-speed":
        return [
            (float(a), [float(c), float(w)]) for a, c, w in zip(r, current, speed, strict=True)
        ]
    return [(float(a), float(w)) for a, w in zip(r, speed, strict=True)]


def _spoil(y, bad, entry):
    if isinstance(y, list):
        y = list(y)
        y[entry] = bad
        return y
    return bad


def _reset(ctrl):
    ctrl.reset(u0=2.0)
    return ctrl


@pytest.mark.parametrize("name", ["pid", "smc"])
@pytest.mark.parametrize("bad", BAD)
@pytest.mark.parametrize("at", [0, 12], ids=["first-sample", "later-sample"])
def test_nonfinite_measurement_is_ridden_through_without_losing_state(name, bad, at):
    seq = _samples(name)
    a, b = _reset(CONTROLLERS[name]()), _reset(CONTROLLERS[name]())
    want = [b.update(r, y) for r, y in seq]
    got = [a.update(r, y) for r, y in seq[:at]]
    entries = [0, 1] if name == "mpc-current-speed" else [0]
    held = []
    for entry in entries:  # one lost entry is a lost sample
        r, y = seq[at]
        held.append(a.update(r, _spoil(y, bad, entry)))
    got += [a.update(r, y) for r, y in seq[at:]]
    last = 2.0 if at == 0 else want[at - 1]
    assert all(math.isfinite(u) for u in held)
    assert held == [last] * len(entries)  # the last output again
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("name", ["mpc-speed", "mpc-current-speed"])
@pytest.mark.parametrize("bad", BAD)
@pytest.mark.parametrize("at", [0, 12], ids=["first-sample", "later-sample"])
def test_mpc_predicts_over_a_nonfinite_measurement(name, bad, at):
    # A lost sample replaces a measured one: the observer predicts over it (time goes
    # on), so any non-finite entry gives exactly what an all-NaN (lost) sample gives.
    seq = _samples(name)
    entries = [0, 1] if name == "mpc-current-speed" else [0]
    lost = [math.nan] * len(entries) if len(entries) > 1 else math.nan
    ref = _reset(CONTROLLERS[name]())
    want = [ref.update(r, lost if k == at else y) for k, (r, y) in enumerate(seq)]
    assert all(math.isfinite(u) for u in want) and np.all(np.isfinite(ref.x_hat_))
    for entry in entries:
        a = _reset(CONTROLLERS[name]())
        got = [
            a.update(r, _spoil(y, bad, entry) if k == at else y) for k, (r, y) in enumerate(seq)
        ]
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(a.x_hat_, ref.x_hat_)
    # the lost sample advances the estimate (a prediction), it does not hold it
    b = _reset(CONTROLLERS[name]())
    for r, y in seq[: at + 1]:
        b.update(r, y)
    before = b.x_hat_.copy()
    b.update(seq[at + 1][0], lost)
    assert np.all(np.isfinite(b.x_hat_)) and not np.array_equal(b.x_hat_, before)


@pytest.mark.parametrize("name", list(CONTROLLERS))
@pytest.mark.parametrize("bad", BAD)
def test_nonfinite_reference_is_refused_without_losing_state(name, bad):
    seq = _samples(name)
    a, b = _reset(CONTROLLERS[name]()), _reset(CONTROLLERS[name]())
    want = [b.update(r, y) for r, y in seq]
    got = [a.update(r, y) for r, y in seq[:12]]
    with pytest.raises(ParameterError, match=r"r must be finite \(the reference is commanded"):
        a.update(bad, seq[12][1])
    got += [a.update(r, y) for r, y in seq[12:]]
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("name", ["pid", "smc"])
def test_track_takes_a_nonfinite_reading_as_the_previous_one(name):
    seq = _samples(name)
    a, b = _reset(CONTROLLERS[name]()), _reset(CONTROLLERS[name]())
    for r, y in seq[:5]:
        a.update(r, y)
        b.update(r, y)
    r_prev, y_prev = seq[4]
    a.track(3.0, r_prev, math.inf)
    b.track(3.0, r_prev, y_prev)
    assert [a.update(r, y) for r, y in seq[5:]] == [b.update(r, y) for r, y in seq[5:]]
    with pytest.raises(ParameterError, match=r"r must be finite"):
        a.track(3.0, math.nan, y_prev)


def test_mpc_track_refuses_a_nonfinite_reference():
    mpc = _mpc_speed()
    with pytest.raises(ParameterError, match=r"r must be finite"):
        mpc.track(2.0, math.inf, 300.0)
    assert mpc.u_ == 0.0


# ------------------------------------------------------------ control law
def _law():
    law = ControlLaw(MOTOR, FS, speed_controller(MOTOR, FS))
    x0 = MOTOR.steady_state(6.0, 0.0)
    return law.start(x0, 6.0)


def _measurement(k):
    w = 0.25 * P.w_rated + 3.0 * math.sin(0.3 * k)
    return np.array([0.4 * P.I_rated, P.V_rated, w, 25.0])


def test_control_law_holds_the_command_over_a_lost_speed_feedback():
    law = _law()
    ref = 0.3 * P.w_rated
    cmds = []
    for k in range(10):
        law.observe(_measurement(k))
        cmds.append(law.command(ref))
        law.advance(cmds[-1])
    state = law.controller.snapshot()
    for bad in (math.nan, math.inf, -math.inf):
        y = _measurement(10)
        y[2] = bad
        law.observe(y)
        assert law.command(ref) == cmds[-1]  # the last command again
        assert law.controller.snapshot() == state  # the controller untouched
        law.advance(cmds[-1])
    for k in range(11, 20):
        law.observe(_measurement(k))
        cmds.append(law.command(ref))
        law.advance(cmds[-1])
    assert all(math.isfinite(c) for c in cmds)
    assert all(math.isfinite(v) for v in law.speed_observer.x_)
    assert math.isfinite(law.effectiveness.eta_) and math.isfinite(law.load_estimate())


def test_control_law_hold_predict_replaces_an_infinite_reading_by_the_estimate():
    law = _law()
    law.use_feedback("hold_predict")
    y = _measurement(0)
    y[2] = math.inf
    law.observe(y)
    assert law.speed_feedback() == law.speed_observer.state("speed")
    assert math.isfinite(law.command(0.3 * P.w_rated))


def test_control_law_refuses_a_nonfinite_reference_or_command():
    law = _law()
    law.observe(_measurement(0))
    state = law.controller.snapshot()
    with pytest.raises(ParameterError, match=r"r must be finite \(the reference is commanded"):
        law.command(math.nan)
    assert law.controller.snapshot() == state
    x = law.state_observer.x_.copy()
    with pytest.raises(ParameterError, match=r"v_cmd must be finite \(the command applied\)"):
        law.advance(math.inf)
    np.testing.assert_array_equal(law.state_observer.x_, x)


# ------------------------------------------------------------- estimators
def test_state_estimate_refuses_a_nonfinite_command_and_skips_a_lost_reading():
    obs = LuenbergerObserver(fs=FS, bandwidth_hz=50.0, outputs=("current", "speed"))
    est = StateEstimate(obs.fit(augmented_motor_model(MOTOR, FS)))
    est.reset([1.0, 300.0, 0.0])
    with pytest.raises(ParameterError, match=r"u must be finite \(the command applied\)"):
        est.predict([math.nan])
    np.testing.assert_array_equal(est.x_, [1.0, 300.0, 0.0])
    est.correct([1.0, math.inf])  # a lost reading: no measurement update
    np.testing.assert_array_equal(est.x_, [1.0, 300.0, 0.0])


@pytest.mark.parametrize("where", ["current", "speed", "voltage", "load"])
@pytest.mark.parametrize("bad", BAD)
def test_effectiveness_rls_skips_pairs_with_a_nonfinite_value(where, bad):
    est = EffectivenessRLS(MOTOR, FS)
    samples = [(1.0 + 0.01 * k, 300.0 + k, 6.0 + 0.1 * k) for k in range(12)]
    for i, w, v in samples[:6]:
        est.update(i, w, v)
    before = (est.eta_, est.P_)
    vals = dict(zip(("current", "speed", "voltage"), samples[6], strict=True), load=0.0)
    vals[where] = bad
    # Sample 6 completes the pair (5, 6) with its current and load; the pair (6, 7)
    # holds its current, speed and voltage.  A pair with a bad value is skipped.
    est.update(vals["current"], vals["speed"], vals["voltage"], vals["load"])
    after_6 = (est.eta_, est.P_)
    assert (after_6 == before) == (where in ("current", "load"))
    est.measure(*samples[7][:2])
    assert ((est.eta_, est.P_) == after_6) == (where in ("current", "speed", "voltage"))
    assert math.isfinite(est.eta_) and math.isfinite(est.P_)
    est.hold(samples[7][2])
    for i, w, v in samples[8:]:
        assert math.isfinite(est.update(i, w, v))
    assert math.isfinite(est.P_) and est.eta_ != before[0]
