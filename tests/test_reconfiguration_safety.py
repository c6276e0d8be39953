"""Safety of reconfiguration: false diagnoses keep a healthy loop stable; switches are bumpless."""

from __future__ import annotations

import numpy as np
import pytest

from fdi.control import MPCController, SlidingModeController, speed_controller
from fdi.diagnosis import ScriptedDiagnoser
from fdi.plants import DCMotor
from fdi.reconfiguration import (
    ClassPolicy,
    DisturbanceFeedforward,
    ElectricalDerate,
    HoldAndPredict,
    LoopScenario,
    NoReconfiguration,
    SwitchController,
    VirtualActuator,
    VirtualSensor,
    default_policy,
    simulate_closed_loop,
)

FS = 2000.0
MOTOR = DCMotor()
P = MOTOR.params
W0 = 0.5 * P.w_rated
T_ON, T_OFF, T_END = 0.1, 0.25, 0.4

POLICIES = {
    "virtual-actuator": VirtualActuator,
    "virtual-sensor": VirtualSensor,
    "feed-forward": DisturbanceFeedforward,
    "derate": ElectricalDerate,
    "hold-and-predict": HoldAndPredict,
    "switch-to-smc": lambda: SwitchController(lambda: SlidingModeController.for_motor(MOTOR, FS)),
    "switch-to-mpc": lambda: SwitchController(
        lambda: MPCController(MOTOR, FS, horizon=10, slew_limit=1.0)
    ),
    "default": None,
}


@pytest.mark.parametrize("fault_class", [1, 2, 3, 4, 5])
@pytest.mark.parametrize("policy", sorted(POLICIES))
def test_a_false_diagnosis_keeps_a_healthy_loop_bounded_and_on_its_reference(policy, fault_class):
    make = POLICIES[policy]
    pol = default_policy() if make is None else ClassPolicy({fault_class: make()})
    sc = LoopScenario(duration=T_END, fs=FS, setpoint=W0, load=0.2 * P.T_rated, seed=4)
    diag = ScriptedDiagnoser([(T_ON, fault_class), (T_OFF, 0)], FS)
    res = simulate_closed_loop(MOTOR, speed_controller(MOTOR, FS), diag, pol, sc)
    changes = res.events_of("reconfiguration")
    if policy == "default" and fault_class == 3:
        # The default mechanical policy keeps the nominal law: nothing to undo or bound.
        assert changes == []
        np.testing.assert_array_equal(
            res.command,
            simulate_closed_loop(
                MOTOR, speed_controller(MOTOR, FS), diag.reset(), NoReconfiguration(), sc
            ).command,
        )
    else:
        assert changes and changes[0].sample == round(T_ON * FS) + 1  # the policy did act
    e = np.abs(res.reference - res.speed)
    k_on, k_off = round(T_ON * FS), round(T_OFF * FS)
    # Bounded while the false diagnosis stands: within 5 % of the setpoint ...
    assert np.max(e[k_on:k_off]) < 0.05 * W0
    # ... and on the reference (2 % band) by the end of it and after the restore.
    window = round(0.03 * FS)
    assert np.max(e[k_off - window : k_off]) < 0.02 * W0
    assert np.max(e[-window:]) < 0.02 * W0
    assert np.all(np.abs(res.command) <= P.V_rated + 1e-9)


def _steady_switch(controller_factory, snr_db=None, setpoint=W0):
    sc = LoopScenario(
        duration=0.2, fs=FS, setpoint=setpoint, load=0.2 * P.T_rated, snr_db=snr_db, seed=5
    )
    diag = ScriptedDiagnoser([(0.1, 3), (0.15, 0)], FS)
    pol = ClassPolicy({3: SwitchController(controller_factory)})
    return simulate_closed_loop(MOTOR, speed_controller(MOTOR, FS), diag, pol, sc)


@pytest.mark.parametrize(
    "factory",
    [
        lambda: SlidingModeController.for_motor(MOTOR, FS),
        lambda: MPCController(MOTOR, FS, horizon=10, slew_limit=1.0, eps=1e-6, max_iter=4000),
    ],
    ids=["smc", "mpc"],
)
def test_controller_switch_and_switch_back_are_bumpless(factory):
    res = _steady_switch(factory)
    k1, k2 = round(0.1 * FS) + 1, round(0.15 * FS) + 1
    du = np.abs(np.diff(res.command))
    # Stated bound: at a switch in steady state the command moves by less than 5 mV
    # (0.02 % of the rated voltage; the MPC's solver tolerance), and the loop stays put.
    assert du[k1 - 1] < 5e-3 and du[k2 - 1] < 5e-3
    assert np.max(np.abs(res.reference - res.speed)[k1:]) < 0.01
    assert [e.detail for e in res.events_of("reconfiguration")] == [
        f"controller -> {type(factory()).__name__}",
        "controller -> PIDController",
    ]


def test_switch_during_a_transient_steps_no_more_than_the_new_controllers_proportional_path():
    smc = SlidingModeController.for_motor(MOTOR, FS)

    def setpoint(t):
        return np.where(t < 0.095, 0.3 * P.w_rated, W0)

    res = _steady_switch(lambda: SlidingModeController.for_motor(MOTOR, FS), setpoint=setpoint)
    k1 = round(0.1 * FS) + 1
    step = abs(res.command[k1] - res.command[k1 - 1])
    dy = abs(res.feedback[k1] - res.feedback[k1 - 1])
    # The SMC takes over at the PID's command (track); its first step is its response to
    # the speed change between the two samples: (|a - lam| + k / Phi) / b per rad/s.
    gain = (abs(smc.a - smc.lam) + smc.gain / smc.boundary) / smc.b
    assert step <= gain * dy + 1e-9
    assert step < 0.2 * abs(res.command[k1 - 1] - res.command[k1 - 20])


def test_no_reconfiguration_policy_never_changes_the_law():
    sc = LoopScenario(duration=0.2, fs=FS, setpoint=W0, load=0.2 * P.T_rated, seed=4)
    res = simulate_closed_loop(
        MOTOR,
        speed_controller(MOTOR, FS),
        ScriptedDiagnoser([(0.05, 1), (0.1, 2)], FS),
        NoReconfiguration(),
        sc,
    )
    assert res.events_of("reconfiguration") == []
    assert [e.detail for e in res.events_of("diagnosis")] == [
        "class 1 (actuator)",
        "class 2 (sensor)",
    ]
