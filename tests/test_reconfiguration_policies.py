"""Policies and the control law: dispatch, a user's own policy, restore, and every error path."""

from __future__ import annotations

import numpy as np
import pytest

from fdi.control import augmented_motor_model, speed_controller
from fdi.control.estimators import StateEstimate
from fdi.diagnosis import ScriptedDiagnoser, SelectSignals
from fdi.exceptions import ParameterError, ShapeError
from fdi.plants import DCMotor
from fdi.reconfiguration import (
    ClassPolicy,
    ControlLaw,
    Diagnosis,
    ElectricalDerate,
    LoopScenario,
    NoReconfiguration,
    Policy,
    SwitchController,
    VirtualActuator,
    VirtualSensor,
    default_policy,
    response_table,
    run_response_case,
    simulate_closed_loop,
)
from fdi.residuals import LuenbergerObserver

FS = 2000.0
MOTOR = DCMotor()
P = MOTOR.params


class SlowDown:
    """A user's policy: lower the reference tracking gain by switching to a softer PI."""

    def __init__(self):
        self.calls = []

    def reconfigure(self, diagnosis, law):
        self.calls.append((diagnosis.k, diagnosis.fault_class, diagnosis.previous))
        return law.switch_controller(speed_controller(MOTOR, FS, bandwidth_hz=5.0))


def test_a_user_policy_plugs_in_without_touching_the_loop_and_unknown_keeps_the_law():
    user = SlowDown()
    assert isinstance(user, Policy)
    pol = ClassPolicy({3: user})
    sc = LoopScenario(duration=0.2, fs=FS, setpoint=0.5 * P.w_rated, load=0.2 * P.T_rated, seed=1)
    diag = ScriptedDiagnoser([(0.05, 3), (0.1, -1), (0.15, 0)], FS)
    res = simulate_closed_loop(MOTOR, speed_controller(MOTOR, FS), diag, pol, sc)
    assert user.calls == [(100, 3, 0)]
    details = [e.detail for e in res.events_of("reconfiguration")]
    # class 3 -> the user's switch; -1 (unknown) keeps it; 0 restores the nominal PI.
    assert details == ["controller -> PIDController", "controller -> PIDController"]
    assert [e.sample for e in res.events_of("reconfiguration")] == [101, 301]


def test_restore_on_unknown_and_the_default_table():
    pol = ClassPolicy({2: VirtualSensor()}, on_unknown="restore")
    sc = LoopScenario(duration=0.1, fs=FS, setpoint=0.5 * P.w_rated, load=0.2 * P.T_rated, seed=1)
    diag = ScriptedDiagnoser([(0.02, 2), (0.05, -1)], FS)
    res = simulate_closed_loop(MOTOR, speed_controller(MOTOR, FS), diag, pol, sc)
    # The scripted onset (sample 40) is the diagnosis itself: the PI's state from before
    # that sample's command is put back (nothing to undo yet, but the event says so).
    assert [e.detail for e in res.events_of("reconfiguration")] == [
        "controller state rolled back to sample 40, integral held; feedback -> estimate",
        "feedback -> measured",
    ]
    table = default_policy().policies
    assert sorted(table) == [1, 2, 3, 4, 5]
    assert isinstance(table[4], ElectricalDerate) and table[4].fraction == 0.5


def test_policy_and_law_errors():
    with pytest.raises(TypeError, match="policies must be a mapping"):
        ClassPolicy([VirtualSensor()])
    with pytest.raises(ParameterError, match="policy keys must be fault classes 1-5"):
        ClassPolicy({0: VirtualSensor()})
    with pytest.raises(TypeError, match="the policy for class 2 must have reconfigure"):
        ClassPolicy({2: object()})
    with pytest.raises(ParameterError, match="on_unknown must be 'keep' or 'restore'"):
        ClassPolicy({2: VirtualSensor()}, on_unknown="guess")
    with pytest.raises(TypeError, match="factory must be callable"):
        SwitchController(3)
    with pytest.raises(ParameterError, match="fraction must lie in"):
        ElectricalDerate(0.0)
    with pytest.raises(TypeError, match="controller must have reset"):
        ControlLaw(MOTOR, FS, object())
    with pytest.raises(ParameterError, match="eta_min must lie in"):
        ControlLaw(MOTOR, FS, speed_controller(MOTOR, FS), eta_min=2.0)
    with pytest.raises(ParameterError, match="feedforward_hz must be > 0"):
        ControlLaw(MOTOR, FS, speed_controller(MOTOR, FS), feedforward_hz=0.0)
    law = ControlLaw(MOTOR, FS, speed_controller(MOTOR, FS))
    with pytest.raises(ParameterError, match="feedback mode must be one of"):
        law.use_feedback("guess")
    with pytest.raises(ParameterError, match="limit must be > 0"):
        law.limit_current(-1.0)
    with pytest.raises(TypeError, match="controller must have reset"):
        law.switch_controller(object())
    assert NoReconfiguration().reconfigure(None, law) is None


def test_estimator_and_model_errors():
    class Flat:
        def state_space(self, fs):
            return MOTOR.state_space(fs)[0, 0]

    with pytest.raises(ParameterError, match=r"must have inputs \(voltage, load\)"):
        augmented_motor_model(Flat(), FS)
    obs = LuenbergerObserver(fs=FS, bandwidth_hz=50.0).fit(MOTOR)
    obs.model_.D = np.ones_like(obs.model_.D)
    with pytest.raises(ParameterError, match="needs a model without feedthrough"):
        StateEstimate(obs)


def test_benchmark_helpers_errors():
    with pytest.raises(ParameterError, match="fault_class must be 0 or one of"):
        run_response_case(MOTOR, 7, 0, {"x": None})
    with pytest.raises(ParameterError, match="diagnosers must name at least one"):
        run_response_case(MOTOR, 1, 0, {})
    with pytest.raises(ParameterError, match="rows must hold at least one"):
        response_table([])
    with pytest.raises(TypeError, match="must be a sequence of names"):
        SelectSignals(NoDiag(), inputs="voltage_cmd")
    with pytest.raises(ShapeError, match="noise_std must hold"):
        sc = LoopScenario(duration=0.01, fs=FS)
        simulate_closed_loop(
            MOTOR, speed_controller(MOTOR, FS), NoDiag(), NoReconfiguration(), sc, noise_std=[0.0]
        )


class NoDiag:
    def reset(self):
        return self

    def update(self, u, y):
        return 0


@pytest.mark.parametrize(("cls", "within_ms"), [(1, 20.0), (4, 15.0)])
def test_a_late_first_diagnosis_of_an_absorbed_fault_changes_nothing(cls, within_ms):
    onset = 1000
    k = onset + int(within_ms * FS / 1000)

    def diag(k, onset, c=cls, previous=0):
        return Diagnosis(k=k, t=k / FS, fault_class=c, previous=previous, onset=onset)

    policy = default_policy()
    law = ControlLaw(MOTOR, FS, speed_controller(MOTOR, FS))
    assert law.nominal
    assert policy.reconfigure(diag(k + 1, onset), law) is None
    assert law.nominal and not law.compensate
    # Without an onset estimate the delay is unknown: the policy acts.
    assert "compensate drive effectiveness" in policy.reconfigure(diag(k + 1, None), law)
    assert law.compensate and not law.nominal
    # A late diagnosis that corrects a reconfiguration in effect acts (1 <-> 4).
    other = 4 if cls == 1 else 1
    done = policy.reconfigure(diag(k + 500, onset, c=other, previous=cls), law)
    assert "compensation off" in done and "compensate drive effectiveness" in done
    law = ControlLaw(MOTOR, FS, speed_controller(MOTOR, FS))
    assert "compensate drive effectiveness" in policy.reconfigure(diag(k, onset), law)
    # act_within={}: always act.
    law = ControlLaw(MOTOR, FS, speed_controller(MOTOR, FS))
    assert default_policy(act_within={}).reconfigure(diag(k + 1000, onset), law) is not None


def test_act_within_errors():
    pol = {1: VirtualActuator()}
    with pytest.raises(TypeError, match="act_within must be a mapping of class to seconds"):
        ClassPolicy(pol, act_within=0.02)
    with pytest.raises(ParameterError, match="act_within keys must be fault classes 1-5"):
        ClassPolicy(pol, act_within={0: 0.02})
    with pytest.raises(ParameterError, match=r"act_within\[1\] must be >= 0 seconds"):
        ClassPolicy(pol, act_within={1: -0.01})
    with pytest.raises(ParameterError, match=r"act_within\[1\] must be >= 0 seconds"):
        ClassPolicy(pol, act_within={1: float("nan")})
    with pytest.raises(TypeError, match=r"act_within\[1\] must be a number of seconds"):
        ClassPolicy(pol, act_within={1: "20 ms"})
