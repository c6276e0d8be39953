"""Controllers for the DC-motor speed loop and the estimators they read.

* :class:`PIDController`: PI(D) with back-calculation anti-windup, a filtered
  derivative and bumpless ``track``; :func:`speed_controller` builds the
  plant's suggested PI speed loop (:meth:`fdi.plants.DCMotor.speed_pi_gains`).
* :class:`SlidingModeController`: integral sliding surface, boundary layer.
* :class:`MPCController`: cvxpy with parameters; voltage, slew and current limits.
* :class:`StateEstimate` (filtered observer state: the virtual sensor and the
  load estimate), :class:`EffectivenessRLS` (drive effectiveness) and
  :func:`augmented_motor_model` (the motor with the load torque as a state).
"""

from __future__ import annotations

from fdi.control.estimators import EffectivenessRLS, StateEstimate, augmented_motor_model
from fdi.control.mpc import MPCController
from fdi.control.pid import PIDController, speed_controller
from fdi.control.smc import SlidingModeController

__all__ = [
    "EffectivenessRLS",
    "MPCController",
    "PIDController",
    "SlidingModeController",
    "StateEstimate",
    "augmented_motor_model",
    "speed_controller",
]
