"""Change-time estimates of the diagnoser and the controller rollback they drive.

* :meth:`OnlineDiagnoser.cusum_statistics` against the batch Lindley
  recursion of the CUSUM (fused and generic paths);
* :attr:`ResidualTest.change_point_` against the last zero of those
  statistics (Page's change-time estimate), and the bank's onset on a real
  actuator loss (the loss acts on the command of the onset sample, so it
  shows in the next measurement);
* :meth:`ControlLaw.rollback` restores the PID state recorded before the
  command of the onset sample, and the rollback lowers the post-fault IAE of
  a speed-sensor bias (a comparison that can fail).
"""

from __future__ import annotations

import numpy as np
import pytest

from fdi.control import PIDController, speed_controller
from fdi.decision import CUSUM, ChiSquareTest
from fdi.decision.cusum import lindley
from fdi.diagnosis import ScriptedDiagnoser
from fdi.diagnosis.online import OnlineDiagnoser
from fdi.exceptions import ParameterError
from fdi.faults import Fault
from fdi.plants import DCMotor
from fdi.reconfiguration import (
    ClassPolicy,
    ControlLaw,
    LoopScenario,
    VirtualActuator,
    VirtualSensor,
    calibrate_motor_diagnoser,
    default_policy,
    response_metrics,
    run_response_case,
    simulate_closed_loop,
)
from fdi.residuals import UnknownInputObserver, record_signals
from fdi.simulate import simulate

FS = 2000.0
MOTOR = DCMotor()
P = MOTOR.params


@pytest.fixture(scope="module")
def chain():
    healthy = [simulate(MOTOR, duration=2.5, fs=FS, snr_db=30.0, seed=200 + s) for s in range(2)]
    gen = UnknownInputObserver(
        fs=FS, unknown_inputs=("load",), bandwidth_hz=100.0, outputs=("current", "speed")
    ).fit(MOTOR)
    R = np.concatenate([gen.residuals(*record_signals(r, gen.model_)) for r in healthy])
    det = CUSUM(drift=1.0, false_alarm_rate=2e-3).fit(R)
    fault = Fault(kind="sensor", target="speed", mode="bias", magnitude=0.03, onset=0.5)
    rec = simulate(MOTOR, duration=0.8, fs=FS, snr_db=30.0, seed=7, faults=[fault])
    return gen, det, rec


@pytest.mark.parametrize("fused", [True, False])
def test_cusum_statistics_equal_the_batch_lindley_recursion(chain, fused):
    gen, det, rec = chain
    U, Y = record_signals(rec, gen.model_)
    Z = det.scaler_.transform(gen.residuals(U, Y))
    k = det.drift
    batch = lindley(np.hstack([Z - k, -Z - k]))  # (n, 2 n_r): g+ then g-
    online = OnlineDiagnoser([gen], [det], fused=fused)
    for j, (u, y) in enumerate(zip(U, Y, strict=True)):
        online.update(u, y)
        g = online.cusum_statistics()
        assert g is not None
        # Same values; the fused kernel interleaves (g+_i, g-_i), the generic path does not.
        np.testing.assert_allclose(np.sort(g), np.sort(batch[j]), rtol=1e-7, atol=1e-8)
    assert batch[1000:].max() > det.threshold_  # the bias is seen: the alarm path is exercised


def test_cusum_statistics_is_none_without_a_cusum(chain):
    gen, _, _ = chain
    noise = np.random.default_rng(0).normal(size=(2000, 2))
    chi2 = ChiSquareTest(false_alarm_rate=0.01).fit(noise)
    online = OnlineDiagnoser([gen], [chi2])
    assert online.cusum_statistics() is None


@pytest.fixture(scope="module")
def diagnoser():
    return calibrate_motor_diagnoser(MOTOR, FS, records=11)


class _Recorder:
    """Forward to the bank; keep the uio test's CUSUM statistics and change point per sample."""

    def __init__(self, bank):
        self.bank = bank
        self.test = next(t for t in bank.tests if t.name == "uio")
        self.g, self.cp, self.reports = [], [], []

    def reset(self):
        self.bank.reset()

    def update(self, u, y):
        c = self.bank.update(u, y)
        self.g.append(self.test.detector.statistics_.copy())
        self.cp.append(self.test.change_point_)
        return c

    @property
    def onset_(self):
        return self.bank.onset_


def test_change_point_is_the_sample_after_the_last_zero_and_the_bank_reports_it(diagnoser):
    sc = LoopScenario(
        duration=0.6,
        fs=FS,
        setpoint=0.5 * P.w_rated,
        load=0.2 * P.T_rated,
        faults=(Fault(kind="actuator", target="drive", mode="loss", magnitude=0.4, onset=0.3),),
        snr_db=30.0,
        seed=3,
    )
    seen = []

    class Spy:
        def reconfigure(self, diagnosis, law):
            seen.append((diagnosis.k, diagnosis.onset))

    rec = _Recorder(diagnoser)
    simulate_closed_loop(MOTOR, speed_controller(MOTOR, FS), rec, Spy(), sc)
    g = np.array(rec.g)
    first = next(j for j, cp in enumerate(rec.cp) if cp is not None and j >= 590)
    comp = int(np.argmax(g[first]))
    zeros = np.flatnonzero(g[: first + 1, comp] <= 0.0)
    assert rec.cp[first] == int(zeros[-1]) + 1
    k, onset = seen[0]
    # The loss scales the command of sample 600; the current of sample 601 shows it.
    assert onset is not None and 599 <= onset <= 601 < k
    assert onset == min(rec.cp[first], k)


def test_pid_snapshot_restore_and_the_law_rollback():
    pid = speed_controller(MOTOR, FS)
    pid.reset(u0=3.0)
    state = pid.snapshot()
    pid.update(100.0, 50.0)
    assert pid.integral_ != state[0]
    pid.restore(state)
    assert pid.snapshot() == state
    with pytest.raises(ParameterError, match="integral"):
        pid.restore((float("nan"), 0.0))

    law = ControlLaw(MOTOR, FS, speed_controller(MOTOR, FS), history=50)
    x0 = MOTOR.steady_state(5.0, 0.0)
    law.start(x0, 5.0)
    integrals = []
    for _ in range(80):
        law.observe(np.array([x0[0], 24.0, x0[1] - 5.0, 25.0]))  # a 5 rad/s error
        integrals.append(law.controller.integral_)
        law.advance(law.command(float(x0[1])))
    assert law.rollback(None) is None
    assert law.rollback(10) is None  # older than the 50 samples kept
    assert law.rollback(60, hold_band=None) == "controller state rolled back to sample 60"
    assert law.controller.integral_ == integrals[60]
    assert law.controller.hold_band_ is None
    assert law.rollback(70).endswith("integral held")
    assert law.controller.hold_band_ == pytest.approx(0.02 * x0[1])
    assert law.controller._hold_left == round(0.01 * FS)
    with pytest.raises(ParameterError, match="history must be an int >= 1; found 0"):
        ControlLaw(MOTOR, FS, speed_controller(MOTOR, FS), history=0)
    with pytest.raises(TypeError, match="rollback must be a bool; found int"):
        VirtualSensor(rollback=1)


def test_held_integral_waits_for_the_error_band_then_integrates():
    pid = PIDController(1.0, 100.0, fs=FS)
    pid.reset(u0=2.0)
    pid.hold_integral(0.5, max_samples=100)
    for _ in range(5):
        pid.update(10.0, 8.0)  # |e| = 2 > 0.5: held
    assert pid.integral_ == 2.0 and pid.hold_band_ == 0.5
    pid.update(10.0, 9.8)  # inside the band: released, and this sample integrates
    assert pid.hold_band_ is None
    assert pid.integral_ == pytest.approx(2.0 + 100.0 * 0.2 / FS)
    pid.update(10.0, 8.0)
    assert pid.integral_ == pytest.approx(2.0 + 100.0 * 2.2 / FS)
    with pytest.raises(ParameterError, match="band must be > 0"):
        pid.hold_integral(0.0, max_samples=10)
    with pytest.raises(ParameterError, match="max_samples must be an int >= 1; found 0"):
        pid.hold_integral(0.5, max_samples=0)
    # The hold ends after max_samples even outside the band (no offset for good).
    pid.reset(u0=2.0)
    pid.hold_integral(0.5, max_samples=3)
    for _ in range(3):
        pid.update(10.0, 8.0)
    assert pid.integral_ == 2.0
    pid.update(10.0, 8.0)
    assert pid.hold_band_ is None and pid.integral_ > 2.0


def test_a_late_onset_estimate_cannot_leave_a_lasting_offset():
    # A scripted diagnosis 10 ms after a speed-sensor bias, its onset the diagnosis itself:
    # the rollback undoes nothing, and the held integral is released after 10 ms.
    from fdi.reconfiguration.response import benchmark_scenario

    sc = benchmark_scenario(MOTOR, 2, 0, FS, 30.0, 0.6, 0.3)
    diag = ScriptedDiagnoser([(0.3 + 20 / FS, 2)], FS)
    res = simulate_closed_loop(MOTOR, speed_controller(MOTOR, FS), diag, default_policy(), sc)
    err = np.abs(res.reference[-200:] - res.speed[-200:])
    assert np.median(err) < 0.02 * res.reference[-1]


def test_rollback_lowers_the_iae_of_a_sensor_bias_and_is_off_on_request(diagnoser):
    def policy(rollback):
        return lambda: ClassPolicy(
            {1: VirtualActuator(rollback=rollback), 2: VirtualSensor(rollback=rollback)}
        )

    iae = {}
    for rb in (True, False):
        res = run_response_case(MOTOR, 2, 0, {"mb": diagnoser}, fs=FS, policy=policy(rb))
        run = res["reconfigure/mb"]
        iae[rb] = response_metrics(run, 0.5)["iae"]
        rolled = any("rolled back" in e.detail for e in run.events_of("reconfiguration"))
        assert rolled is rb
    assert iae[True] < 0.85 * iae[False]


def test_a_false_diagnosis_with_rollback_stays_bumpless_in_steady_state():
    sc = LoopScenario(duration=0.3, fs=FS, setpoint=0.5 * P.w_rated, load=0.2 * P.T_rated, seed=2)
    diag = ScriptedDiagnoser([(0.1, 1), (0.2, 0)], FS)
    res = simulate_closed_loop(MOTOR, speed_controller(MOTOR, FS), diag, default_policy(), sc)
    k = 200
    # The scripted onset is the diagnosis sample: nothing to undo, the command hardly moves.
    assert abs(res.command[k + 1] - res.command[k - 1]) < 0.5
    assert any("rolled back" in e.detail for e in res.events_of("reconfiguration"))
    err = np.abs(res.reference[-100:] - res.speed[-100:])
    assert err.max() < 0.02 * res.reference[-1]
