r"""Online estimators that reconfiguration policies read: state, load and drive effectiveness.

Three estimators run every sample of a closed loop (whether or not a policy
uses them, so they are warm when a fault is diagnosed):

* :class:`StateEstimate`: the filtered state of a fitted
  :class:`~fdi.residuals.LuenbergerObserver`, split into a measurement update
  and a time update so the estimate of sample :math:`k` is ready before the
  command :math:`u_k` is chosen.  On :func:`augmented_motor_model` (load torque
  as a random-walk state) it gives the speed from the current alone (the
  *virtual sensor*) or the load torque from current and speed (the
  *disturbance observer*).
* :class:`EffectivenessRLS`: recursive least squares with forgetting for the
  effectiveness :math:`\eta` of the drive, from the exact-ZOH current equation
  (the *virtual actuator*).

References
----------
.. [1] D. G. Luenberger, "An introduction to observers", IEEE Trans.
   Automatic Control 16(6), 1971 (the observer; filtered form
   :math:`\hat x_{k|k} = \hat x_{k|k-1} + A^{-1} L r_k`).
.. [2] L. Ljung, *System Identification: Theory for the User*, 2nd ed.,
   Prentice Hall, 1999, sec. 11.2 (RLS with exponential forgetting, eq. 11.63).
.. [3] M. Blanke, M. Kinnaert, J. Lunze and M. Staroswiecki, *Diagnosis and
   Fault-Tolerant Control*, 3rd ed., Springer, 2016, ch. 7 (virtual sensors and
   virtual actuators).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from fdi._validation import check_in_range, check_positive
from fdi.exceptions import ParameterError, ShapeError
from fdi.plants.augmented import augmented_motor_model

__all__ = ["EffectivenessRLS", "StateEstimate", "augmented_motor_model"]


@numba.njit(cache=True)
def _correct(x, C, M, y, r):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """In place: ``r = y - C x``, ``x += M r``; a non-finite ``y`` sets ``r`` to NaN only."""
    ny, nx = C.shape
    for j in range(ny):
        if not np.isfinite(y[j]):
            for i in range(ny):
                r[i] = np.nan
            return
    for j in range(ny):
        s = y[j]
        for i in range(nx):
            s -= C[j, i] * x[i]
        r[j] = s
    for i in range(nx):
        s = x[i]
        for j in range(ny):
            s += M[i, j] * r[j]
        x[i] = s


@numba.njit(cache=True)
def _predict(x, A, B, u):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """In place: ``x = A x + B u``; returns False (nothing changed) for a non-finite ``u``."""
    nx, nu = B.shape
    for j in range(nu):
        if not np.isfinite(u[j]):
            return False
    new = np.empty(nx)
    for i in range(nx):
        s = 0.0
        for k in range(nx):
            s += A[i, k] * x[k]
        for j in range(nu):
            s += B[i, j] * u[j]
        new[i] = s
    x[:] = new
    return True


class StateEstimate:
    r"""Filtered state of a fitted Luenberger observer, one half-step at a time.

    The observer of :class:`~fdi.residuals.LuenbergerObserver` runs in
    prediction form, :math:`\hat x_{k+1} = A \hat x_k + B u_k + L r_k` with
    :math:`r_k = y_k - C \hat x_k` (eqs. 3-5 of the seed paper).  Written as a
    measurement update and a time update [1]_,

    .. math::

        \hat x_{k|k} = \hat x_{k|k-1} + M r_k, \quad M = A^{-1} L, \qquad
        \hat x_{k+1|k} = A \hat x_{k|k} + B u_k,

    it gives the same sequence :math:`\hat x_{k|k-1}` (and residuals) as the
    observer, and the estimate :math:`\hat x_{k|k}` of sample :math:`k`
    *before* the command :math:`u_k` is known: a loop calls :meth:`correct`
    with the measurement, chooses :math:`u_k`, then calls :meth:`predict`.  A
    lost sample (NaN or inf in ``y``) skips the measurement update; the
    command given to :meth:`predict` must be finite
    (:class:`~fdi.exceptions.ParameterError` otherwise, the estimate
    unchanged).

    Parameters
    ----------
    observer : LuenbergerObserver
        Fitted, on a model with :math:`D = 0` and an invertible :math:`A`
        (every ZOH model).

    Attributes
    ----------
    x_ : ndarray of shape (n_states,)
        The latest estimate (filtered after :meth:`correct`, predicted after
        :meth:`predict`).
    residual_ : ndarray of shape (n_outputs,)
        The residual :math:`r_k` of the last :meth:`correct` (NaN when lost).
    states : tuple of str
        State names of the observer's model.
    """

    def __init__(self, observer: Any) -> None:
        model = getattr(observer, "model_", None)
        L = getattr(observer, "L_", None)
        if model is None or L is None:
            raise TypeError(
                "observer must be a fitted LuenbergerObserver (with model_ and L_); found "
                f"{type(observer).__name__}"
            )
        if np.any(model.D != 0.0):
            raise ParameterError(
                "StateEstimate needs a model without feedthrough (D = 0); found D != 0"
            )
        self.A = np.asarray(model.A, dtype=float)
        self.B = np.asarray(model.B, dtype=float)
        self.C = np.asarray(model.C, dtype=float)
        try:
            self.M = np.linalg.solve(self.A, np.asarray(L, dtype=float))
        except np.linalg.LinAlgError as exc:
            raise ParameterError(f"the observer's A must be invertible: {exc}") from exc
        self.states = tuple(model.states)
        self.outputs = tuple(model.outputs)
        self.inputs = tuple(model.inputs)
        self.observer = observer
        self._nx, self._ny, self._nu = self.A.shape[0], self.C.shape[0], self.B.shape[1]
        self._index = {name: i for i, name in enumerate(self.states)}
        self.x_ = np.zeros(self._nx)
        self.residual_ = np.zeros(self._ny)
        self._ybuf = np.zeros(self._ny)
        self._ubuf = np.zeros(self._nu)

    def reset(self, x0: Any) -> StateEstimate:
        """Start from the prediction ``x0`` of the first sample's state.

        Parameters
        ----------
        x0 : array_like of shape (n_states,)
            Initial estimate.
        """
        x = np.asarray(x0, dtype=float).reshape(-1)
        if x.shape != (self._nx,) or not np.all(np.isfinite(x)):
            raise ShapeError(
                f"x0 must have shape {(self._nx,)} with finite entries; found {np.shape(x0)}"
            )
        self.x_ = x.copy()
        self.residual_ = np.zeros(self._ny)
        return self

    def correct(self, y: Any) -> NDArray[np.float64]:
        """Measurement update with ``y`` (outputs of the observer's model); returns x_k|k."""
        y = np.asarray(y, dtype=float).reshape(-1)
        if y.shape != (self._ny,):
            raise ShapeError(
                f"Incompatible dimensions of y; expected ({self._ny},) for outputs "
                f"{', '.join(self.outputs)} but found {y.shape}"
            )
        _correct(self.x_, self.C, self.M, y, self.residual_)
        return self.x_.copy()

    def correct_values(self, y: list[float]) -> None:
        """:meth:`correct` with ``y`` a list of ``n_outputs`` floats, nothing returned.

        The loop's path: no conversion, no copy (the caller guarantees the length).
        """
        buf = self._ybuf
        for j, v in enumerate(y):
            buf[j] = v
        _correct(self.x_, self.C, self.M, buf, self.residual_)

    def predict(self, u: Any) -> NDArray[np.float64]:
        """Time update with the command ``u`` held over the sample; returns x_k+1|k."""
        u = np.asarray(u, dtype=float).reshape(-1)
        if u.shape != (self._nu,):
            raise ShapeError(
                f"Incompatible dimensions of u; expected ({self._nu},) but found {u.shape}"
            )
        if not _predict(self.x_, self.A, self.B, u):
            raise ParameterError(f"u must be finite (the command applied); found {u.tolist()}")
        return self.x_.copy()

    def predict_values(self, u: list[float]) -> None:
        """:meth:`predict` with ``u`` a list of ``n_inputs`` floats, nothing returned."""
        buf = self._ubuf
        for j, v in enumerate(u):
            buf[j] = v
        if not _predict(self.x_, self.A, self.B, buf):
            raise ParameterError(f"u must be finite (the command applied); found {list(u)}")

    def state(self, name: str) -> float:
        """Return one entry of the current estimate by state name."""
        i = self._index.get(name)
        if i is None:
            raise ParameterError(
                f"Unknown state {name!r}; expected one of {', '.join(self.states)}"
            )
        return float(self.x_[i])


class EffectivenessRLS:
    r"""Drive effectiveness :math:`\eta` by recursive least squares on the current equation.

    The exact ZOH current equation of the motor over sample :math:`k` is

    .. math::

        i_{k+1} = \Phi_{11} i_k + \Phi_{12} \omega_k
        + \eta\, \Gamma_{11} v_k + \Gamma_{12} T_k ,

    with :math:`v_k` the commanded voltage scaled by nothing else: a supply
    sag shows as a lower :math:`\eta` too (the drive's gain from command to
    winding voltage).  With :math:`\varphi_k = \Gamma_{11} v_k` and
    :math:`z_k = i_{k+1} - \Phi_{11} i_k - \Phi_{12} \omega_k - \Gamma_{12}
    \hat T_k` (``load`` given to :meth:`update`, else 0), the scalar RLS with
    forgetting factor :math:`\lambda` (Ljung 1999, eq. 11.63) is

    .. math::

        K_k = \frac{P_{k-1} \varphi_k}{\lambda + \varphi_k^2 P_{k-1}}, \quad
        \hat\eta_k = \hat\eta_{k-1} + K_k (z_k - \varphi_k \hat\eta_{k-1}), \quad
        P_k = \frac{(1 - K_k \varphi_k) P_{k-1}}{\lambda}.

    Samples with :math:`|v_k| <` ``min_voltage`` carry no information and are
    skipped (no forgetting either), and so are pairs with a NaN or inf
    current, speed, voltage or load (lost readings: no state changes but
    the sample count).  :meth:`restart` re-estimates from the
    samples since a diagnosed onset (ordinary least squares over the kept
    regression pairs), the reset of a change-triggered RLS.

    Parameters
    ----------
    motor : DCMotor
        The motor whose ZOH model gives :math:`\Phi, \Gamma`.
    fs : float
        Sampling rate in Hz.
    forgetting : float
        :math:`\lambda` in (0, 1].
    memory : int
        Regression pairs kept for :meth:`restart`.
    min_voltage : float
        Smallest command magnitude (V) used.
    bounds : (float, float)
        The estimate is clipped to this range.

    Attributes
    ----------
    eta_ : float
        Current estimate.
    P_ : float
        Its (unscaled) covariance.
    """

    def __init__(
        self,
        motor: Any,
        fs: float,
        *,
        forgetting: float = 0.98,
        memory: int = 400,
        min_voltage: float = 0.5,
        bounds: tuple[float, float] = (0.05, 2.0),
    ) -> None:
        fs = check_positive("fs", fs)
        self.forgetting = check_in_range("forgetting", forgetting, 1e-6, 1.0)
        if isinstance(memory, bool) or not isinstance(memory, int) or memory < 1:
            raise ParameterError(f"memory must be an int >= 1; found {memory!r}")
        self.memory = memory
        self.min_voltage = check_positive("min_voltage", min_voltage)
        lo, hi = (float(b) for b in bounds)
        if not (0.0 < lo < hi and math.isfinite(hi)):
            raise ParameterError(f"bounds must satisfy 0 < low < high < inf; found {bounds!r}")
        self.bounds = (lo, hi)
        sysd = motor.state_space(fs)
        A = np.asarray(sysd.A, dtype=float)
        B = np.asarray(sysd.B, dtype=float)
        self._phi11, self._phi12 = float(A[0, 0]), float(A[0, 1])
        self._g11, self._g12 = float(B[0, 0]), float(B[0, 1])
        self.reset()

    def reset(self) -> EffectivenessRLS:
        """Back to the healthy prior: eta = 1 with a unit covariance, no history."""
        self.eta_ = 1.0
        self.P_ = 1.0
        self.k_ = 0
        self._since = 0
        self._last: tuple[float, float] | None = None
        self._prev: tuple[float, float, float] | None = None
        self._pairs: deque[tuple[int, float, float]] = deque(maxlen=self.memory)
        return self

    def measure(self, current: float, speed: float, load: float = 0.0) -> float:
        """Sample ``k``'s measured current and speed: completes the pair of sample ``k - 1``.

        Call it before the command of sample ``k`` is chosen (the estimate it
        returns is then up to date), and :meth:`hold` after.  ``load`` is the
        load-torque estimate (N m) used for the small load term of the
        regression.  Lost samples (NaN) complete nothing.
        """
        k = self.k_
        self.k_ += 1
        self._last = (float(current), float(speed))
        prev, self._prev = self._prev, None
        if prev is None or not math.isfinite(current) or k - 1 < self._since:
            return self.eta_
        i0, w0, v0 = prev
        if not (math.isfinite(i0) and math.isfinite(w0) and math.isfinite(v0)):
            return self.eta_
        if not math.isfinite(load) or abs(v0) < self.min_voltage:
            return self.eta_
        phi = self._g11 * v0
        z = float(current) - self._phi11 * i0 - self._phi12 * w0 - self._g12 * float(load)
        self._pairs.append((k - 1, phi, z))
        lam = self.forgetting
        K = self.P_ * phi / (lam + phi * phi * self.P_)
        self.eta_ = self._clip(self.eta_ + K * (z - phi * self.eta_))
        self.P_ = (1.0 - K * phi) * self.P_ / lam
        return self.eta_

    def hold(self, voltage: float) -> None:
        """Store the command held over the current sample (after :meth:`measure`)."""
        if self._last is None:
            raise ParameterError("hold() needs measure() of the same sample first")
        self._prev = (self._last[0], self._last[1], float(voltage))

    def update(self, current: float, speed: float, voltage: float, load: float = 0.0) -> float:
        """:meth:`measure` and :meth:`hold` of one sample in one call; returns the estimate."""
        eta = self.measure(current, speed, load)
        self.hold(voltage)
        return eta

    def restart(self, since: int, *, refine: bool = True) -> float:
        r"""Re-estimate from the samples with index >= ``since`` (a diagnosed onset) only.

        Kept samples before ``since`` are dropped, and so are pairs that
        start before it; with no such sample yet the estimate is kept and the
        covariance reset, so the next samples move it fast.  Returns the
        estimate.

        With ``refine`` the change time is re-estimated inside the kept
        pairs first, by the generalised likelihood ratio of a change from the
        healthy :math:`\eta = 1` to an unknown :math:`\eta` (Basseville &
        Nikiforov, *Detection of Abrupt Changes*, 1993, sec. 2.4.3, for a
        linear regression with Gaussian noise):

        .. math::

            \hat s = \arg\max_{s \ge \text{since}}
            \frac{\big(\sum_{j \ge s} \varphi_j (z_j - \varphi_j)\big)^2}
                 {\sum_{j \ge s} \varphi_j^2},

        and the least-squares estimate uses the pairs from :math:`\hat s` on.
        An onset estimate that is a few samples early (a CUSUM's last zero
        before a noisy excursion) would otherwise average healthy pairs into
        the estimate and bias it towards 1.
        """
        self._since = int(since)
        rows = [(phi, z) for j, phi, z in self._pairs if j >= since]
        if rows:
            phi = np.array([r[0] for r in rows])
            z = np.array([r[1] for r in rows])
            if refine and len(rows) > 1:
                a = np.cumsum((phi * (z - phi))[::-1])[::-1]
                b = np.cumsum((phi * phi)[::-1])[::-1]
                start = int(np.argmax(a * a / b))
                phi, z = phi[start:], z[start:]
            s = float(phi @ phi)
            self.eta_ = self._clip(float(phi @ z) / s)
            self.P_ = 1.0 / s
        else:
            self.P_ = 1.0
        return self.eta_

    def _clip(self, value: float) -> float:
        return min(max(value, self.bounds[0]), self.bounds[1])
