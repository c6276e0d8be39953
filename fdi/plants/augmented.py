r"""The DC motor with its load torque as a state: the model of its observers.

Both the load-torque observers of the control law
(:mod:`fdi.control.estimators`) and the virtual-sensor residual of the
model-based diagnoser (:mod:`fdi.diagnosis.virtual_sensor`) observe this model.
"""

from __future__ import annotations

from typing import Any

import control
import numpy as np

from fdi._validation import check_positive
from fdi.exceptions import ParameterError

__all__ = ["augmented_motor_model"]


def augmented_motor_model(motor: Any, fs: float) -> control.StateSpace:
    r"""ZOH model of the DC motor with the load torque as a random-walk state.

    .. math::

        \begin{bmatrix} x \\ T \end{bmatrix}_{k+1} =
        \begin{bmatrix} A_d & b_{T} \\ 0 & 1 \end{bmatrix}
        \begin{bmatrix} x \\ T \end{bmatrix}_k +
        \begin{bmatrix} b_v \\ 0 \end{bmatrix} v_k, \qquad
        y_k = \begin{bmatrix} I_2 & 0 \end{bmatrix} \begin{bmatrix} x \\ T \end{bmatrix}_k

    with :math:`x = (i, \omega)` and :math:`A_d, [b_v\ b_T]` the exact ZOH
    discretisation of :meth:`fdi.plants.DCMotor.state_space` (Gustafsson 2000,
    *Adaptive Filtering and Change Detection*, sec. 8.2: a disturbance
    observer is the observer of this model).

    Parameters
    ----------
    motor : DCMotor
        The motor (anything with ``state_space(fs)`` returning the (current,
        speed) model with inputs (voltage, load)).
    fs : float
        Sampling rate in Hz.

    Returns
    -------
    control.StateSpace
        Discrete, states ``current, speed, load``, input ``voltage``, outputs
        ``current, speed``.
    """
    fs = check_positive("fs", fs)
    if not hasattr(motor, "state_space"):
        raise TypeError(f"motor must have state_space(fs); found {type(motor).__name__}")
    sysd = motor.state_space(fs)
    labels = list(sysd.input_labels)
    if labels != ["voltage", "load"] or list(sysd.output_labels) != ["current", "speed"]:
        raise ParameterError(
            "motor.state_space must have inputs (voltage, load) and outputs (current, speed); "
            f"found inputs {labels} and outputs {list(sysd.output_labels)}"
        )
    Ad = np.asarray(sysd.A, dtype=float)
    Bd = np.asarray(sysd.B, dtype=float)
    A = np.block([[Ad, Bd[:, [1]]], [np.zeros((1, 2)), np.ones((1, 1))]])
    B = np.vstack([Bd[:, [0]], np.zeros((1, 1))])
    C = np.hstack([np.eye(2), np.zeros((2, 1))])
    return control.ss(
        A,
        B,
        C,
        np.zeros((2, 1)),
        1.0 / fs,
        inputs=["voltage"],
        outputs=["current", "speed"],
        states=["current", "speed", "load"],
        name="dc_motor_load_augmented",
    )
