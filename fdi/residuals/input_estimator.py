r"""Estimate of an unknown input (e.g. the load torque) as a residual.

A disturbance that the residual generators decouple (an unknown-input
observer removes the load torque from its residuals) still carries
information: a load step or a friction increase *is* an unexpected
load.  :class:`UnknownInputEstimator` reconstructs the unknown input with a
steady-state Kalman filter on the model augmented by a random-walk state for
it (Gustafsson 2000, *Adaptive Filtering and Change Detection*, sec. 8.2;
the "disturbance observer" of motion control):

.. math::

    \begin{bmatrix} x \\ d \end{bmatrix}_{k+1} =
    \begin{bmatrix} A & b_d \\ 0 & 1 \end{bmatrix}
    \begin{bmatrix} x \\ d \end{bmatrix}_k + \begin{bmatrix} B \\ 0 \end{bmatrix} u_k
    + w_k, \qquad
    y_k = \begin{bmatrix} C & d_d \end{bmatrix} \begin{bmatrix} x \\ d \end{bmatrix}_k
    + D u_k + v_k

with :math:`w_k \sim N(0, \mathrm{diag}(q_x I, q_d))`.  The residual is the
filtered estimate :math:`\hat d_{k|k-1}`; a detector calibrated on healthy
data flags loads outside the healthy range.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from fdi._validation import check_positive
from fdi.exceptions import ParameterError
from fdi.residuals.base import DiscreteModel, LinearForm, LinearResidualGenerator, discrete_model
from fdi.residuals.covariance import _rated_R, estimate_noise_variance

__all__ = ["UnknownInputEstimator"]


class UnknownInputEstimator(LinearResidualGenerator):
    """Kalman estimate of one unknown input of a discrete model (module docstring).

    Parameters
    ----------
    fs : float, optional
        Sampling rate when fitting on a plant.
    unknown_input : str
        Name of the model input to estimate (default ``"load"``); it is not
        used as a known input.
    input_std : float, optional
        Random-walk standard deviation of the unknown input per sample, in
        its units; default: 1e-3 of the largest input gain scale, see Notes.
    R : array_like, optional
        Measurement-noise covariance.  When omitted it is estimated from
        healthy ``Y`` given to ``fit``
        (:func:`fdi.residuals.kalman.estimate_noise_variance`), else taken from
        the plant's rated output values at
        :data:`~fdi.residuals.kalman.DEFAULT_SNR_DB` (as ``KalmanResidual``
        does).
    state_std : float
        Relative process noise on the other states (numerical regularisation).
    inputs, outputs : sequence of str, optional
        Known inputs and the outputs to use (default: all but ``unknown_input``).

    Notes
    -----
    ``input_std`` sets the bandwidth of the estimate: larger tracks faster
    and is noisier.  Attributes after ``fit``: ``K_`` (measurement-update
    gain of the augmented filter), ``P_``, ``model_``.
    """

    def __init__(
        self,
        fs: float | None = None,
        *,
        unknown_input: str = "load",
        input_std: float | None = None,
        R: Any = None,
        state_std: float = 1e-6,
        inputs: Any = None,
        outputs: Any = None,
    ) -> None:
        self.fs = fs
        self.unknown_input = unknown_input
        self.input_std = input_std
        self.R = R
        self.state_std = state_std
        self.inputs = inputs
        self.outputs = outputs

    def fit(self, plant: Any, U: Any = None, Y: Any = None) -> UnknownInputEstimator:
        """Design the augmented filter on ``plant``; ``Y`` (healthy) estimates ``R`` if needed."""
        full = discrete_model(plant, self.fs, outputs=self.outputs)
        if self.unknown_input not in full.inputs:
            raise ParameterError(
                f"unknown_input {self.unknown_input!r} is not an input of the model; expected one "
                f"of {', '.join(full.inputs)}"
            )
        known = (
            [n for n in full.inputs if n != self.unknown_input]
            if self.inputs is None
            else list(self.inputs)
        )
        if self.unknown_input in known:
            raise ParameterError(
                f"inputs must not contain the unknown input {self.unknown_input!r}"
            )
        j = full.inputs.index(self.unknown_input)
        self._bd = full.B[:, j]
        self._dd = full.D[:, j]
        ny = len(full.outputs)
        if self.R is None and Y is None:
            self.R_ = _rated_R("UnknownInputEstimator", plant, full.outputs)
        elif self.R is None:
            Yv = np.asarray(Y, dtype=float)
            if Yv.ndim != 2 or Yv.shape[1] != ny:
                raise ParameterError(f"Y must have shape (n, {ny}); found {Yv.shape}")
            self.R_ = np.diag(np.maximum(estimate_noise_variance(Yv), 1e-300))
        else:
            self.R_ = np.atleast_2d(np.asarray(self.R, dtype=float))
            if self.R_.shape != (ny, ny):
                raise ParameterError(f"R must have shape ({ny}, {ny}); found {self.R_.shape}")
        self._fit_model(plant, self.fs, known, self.outputs)
        self.residual_names_ = (f"{self.unknown_input}_estimate",)
        return self

    def _design(self, model: DiscreteModel) -> LinearForm:
        nx, nu, ny = model.nx, model.B.shape[1], model.C.shape[0]
        Aa = np.block([[model.A, self._bd[:, None]], [np.zeros((1, nx)), np.ones((1, 1))]])
        Ba = np.vstack([model.B, np.zeros((1, nu))])
        Ca = np.hstack([model.C, self._dd[:, None]])
        scale = float(np.max(np.abs(self._bd))) or 1.0
        qd = (
            1e-3 / scale if self.input_std is None else check_positive("input_std", self.input_std)
        )
        Q = np.diag([self.state_std**2] * nx + [qd**2])
        try:
            P = scipy.linalg.solve_discrete_are(Aa.T, Ca.T, Q, self.R_)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise ParameterError(f"the augmented model is not detectable: {exc}") from exc
        S = Ca @ P @ Ca.T + self.R_
        K = P @ Ca.T @ np.linalg.inv(S)  # measurement-update gain
        self.P_, self.K_ = P, K
        AK = Aa @ K
        F = Aa - AK @ Ca
        G = np.hstack([Ba - AK @ model.D, AK])
        H = np.zeros((1, nx + 1))
        H[0, nx] = 1.0
        J = np.zeros((1, nu + ny))
        return LinearForm(F, G, H, J, Aa, Ba)

    def initial_state(
        self, u0: NDArray[np.float64], y0: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Rest state and unknown input that best explain the first sample.

        Least squares on :math:`(I - A) x - b_d d = B u_0`,
        :math:`C x + d_d d = y_0 - D u_0` (the plant at rest); ``d = 0`` when
        ``y0`` is lost.
        """
        m = self.model_
        if not np.all(np.isfinite(y0)):
            return np.concatenate([self.rest_state(u0), [0.0]])
        M = np.block(
            [
                [np.eye(m.nx) - m.A, -self._bd[:, None]],
                [m.C, self._dd[:, None]],
            ]
        )
        rhs = np.concatenate([m.B @ u0, y0 - m.D @ u0])
        sol, *_ = np.linalg.lstsq(M, rhs, rcond=None)
        return np.asarray(sol, dtype=float)
