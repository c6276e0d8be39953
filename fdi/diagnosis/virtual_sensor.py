r"""The virtual-sensor residual of the DC motor: measured speed minus its current-only estimate.

A Luenberger observer of the load-augmented motor
(:func:`fdi.plants.augmented.augmented_motor_model`, states current, speed
and load torque) driven by the commanded voltage and corrected by the
measured current *alone* estimates the speed without the speed sensor (the
virtual sensor of the control law's sensor policy).  The residual is the
measured speed minus that estimate, in the observer's prediction form
(eqs. 3-5 of the seed paper),

.. math::

    \hat x_{k+1} = A \hat x_k + B v_k + L (i_k - C_i \hat x_k), \qquad
    r_k = \omega_k - C_\omega \hat x_k ,

an LTI filter of :math:`w_k = (v_k, i_k, \omega_k)` with :math:`F = A - L
C_i`, :math:`G = [B\ L\ 0]`, :math:`H = -C_\omega`, :math:`J = [0\ 0\ 1]`
(:class:`~fdi.residuals.base.LinearForm`).  The residual is *directional*:

* a speed-sensor bias :math:`\Delta` enters :math:`r_k` at once with its own
  sign (the estimate, which never sees the speed reading, does not move);
* an actuator loss or a supply sag lowers the current; the observer
  explains the missing current by a higher back EMF, so the estimate rises
  above the true speed and :math:`r` turns negative within a few samples;
* a load step changes current and speed consistently with the model (the
  load is a state of the observer): :math:`r` stays near zero.

Tested by the two one-sided halves of a CUSUM, the residual gives one
signature row per sign (:func:`fdi.diagnosis.bank.motor_diagnoser`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from fdi._validation import check_positive
from fdi.exceptions import ParameterError
from fdi.plants.augmented import augmented_motor_model
from fdi.residuals.base import DiscreteModel, LinearForm, LinearResidualGenerator
from fdi.residuals.luenberger import LuenbergerObserver

__all__ = ["VirtualSensorResidual"]


class VirtualSensorResidual(LinearResidualGenerator):
    """Measured speed minus the speed estimated from command and current (module docstring).

    Parameters
    ----------
    fs : float
        Sampling rate in Hz.
    bandwidth_hz : float
        Bandwidth of the current-only observer (its poles by
        :class:`~fdi.residuals.LuenbergerObserver`'s bandwidth rule).

    Attributes
    ----------
    model_ : DiscreteModel
        Inputs ``voltage``, outputs ``current, speed`` (the residual's
        ``u`` and ``y``), states ``current, speed, load``.
    L_ : ndarray of shape (3, 1)
        Observer gain on the current.
    form_ : LinearForm
        The LTI filter of the module docstring.
    """

    def __init__(self, fs: float = 2000.0, bandwidth_hz: float = 50.0) -> None:
        self.fs = fs
        self.bandwidth_hz = bandwidth_hz

    def fit(self, plant: Any, U: Any = None, Y: Any = None) -> VirtualSensorResidual:
        """Design the observer on ``plant`` (a DC motor with ``state_space(fs)`` and ``params``).

        ``U`` and ``Y`` are not used (the design is model-based).
        """
        fs = check_positive("fs", self.fs)
        bw = check_positive("bandwidth_hz", self.bandwidth_hz)
        if bw >= fs / 2:
            raise ParameterError(f"bandwidth_hz must be below fs / 2 = {fs / 2:g}; found {bw:g}")
        params: Any = getattr(plant, "params", None)
        for name in ("Kt", "b"):
            if not hasattr(params, name):
                raise TypeError(
                    "plant must be a DC motor (params with Kt and b); found "
                    f"{type(plant).__name__}"
                )
        aug = augmented_motor_model(plant, fs)
        obs = LuenbergerObserver(fs=fs, bandwidth_hz=bw, outputs=("current",)).fit(aug)
        self.L_ = np.asarray(obs.L_, dtype=float).reshape(3, 1)
        self._Kt, self._b = float(params.Kt), float(params.b)
        self._fit_model(aug, fs, None, None)
        return self

    def _design(self, model: DiscreteModel) -> LinearForm:
        A, B = model.A, model.B
        Ci, Cw = model.C[[0]], model.C[[1]]
        L = self.L_
        F = A - L @ Ci
        G = np.hstack([B, L, np.zeros((3, 1))])
        return LinearForm(F, G, -Cw, np.array([[0.0, 0.0, 1.0]]), A, B)

    def initial_state(
        self, u0: NDArray[np.float64], y0: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        r"""Start at the measured current and speed and the load of the steady torque balance.

        The load torque is :math:`K_t i_0 - b\,\omega_0` (the motor at rest
        in its torque balance at the first sample).
        """
        i0, w0 = float(y0[0]), float(y0[1])
        return np.array([i0, w0, self._Kt * i0 - self._b * w0])
