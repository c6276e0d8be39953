r"""Extended-Kalman-filter residuals of the nonlinear three-tank system.

The innovation sequence of a discrete-time extended Kalman filter (Simon
2006, ch. 13) whose model is the healthy nonlinear plant, integrated by
fourth-order Runge-Kutta over the sample period.  The covariance defaults
and checks are those of the linear filter in :mod:`fdi.residuals.kalman`.

References
----------
.. [1] D. Simon, *Optimal State Estimation: Kalman, H-infinity, and Nonlinear
   Approaches*, Wiley, 2006: ch. 13 (extended Kalman filter).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from fdi.exceptions import ParameterError, ShapeError
from fdi.plants.three_tank import ThreeTank
from fdi.residuals.base import ResidualGenerator, discrete_model
from fdi.residuals.covariance import (
    _P0_FACTOR,
    _check_bool,
    _check_fit_signals,
    _check_rate,
    _covariance,
    _default_Q,
    _measurement_R,
    _whitener,
)

__all__ = ["ExtendedKalmanResidual"]

#: Relative step of the central differences of the EKF's discrete step, times h_max.
_FD_STEP = 1e-6

Array = NDArray[np.float64]


class ExtendedKalmanResidual(ResidualGenerator):
    r"""Innovation residuals of an extended Kalman filter for the three-tank system.

    Model: the healthy nonlinear plant
    :math:`\dot h = f(h, q)` (:meth:`ThreeTank.derivative
    <fdi.plants.three_tank.ThreeTank.derivative>`), discretised by
    ``substeps`` steps of the classical fourth-order Runge-Kutta method over
    the sample period with the pump flows held (zero-order hold, as in the
    simulation), :math:`h_{k+1} = \phi(h_k, q_k) + w_k`; the levels are
    measured directly, :math:`y_k = h_k + v_k` (``C = I``).

    .. math::

        e_k &= y_k - \hat h_{k|k-1}, \quad S_k = P_{k|k-1} + R, \quad
        K_k = P_{k|k-1} S_k^{-1}, \\
        \hat h_{k|k} &= \hat h_{k|k-1} + K_k e_k, \quad
        P_{k|k} = (I - K_k) P_{k|k-1} (I - K_k)^T + K_k R K_k^T, \\
        \hat h_{k+1|k} &= \phi(\hat h_{k|k}, q_k), \quad
        P_{k+1|k} = F_k P_{k|k} F_k^T + Q, \quad
        F_k = \partial\phi / \partial h \,|_{\hat h_{k|k}, q_k}

    (Simon 2006, ch. 13, discrete-time EKF).  :math:`F_k` is the Jacobian of
    the Runge-Kutta step itself, by central differences (step
    ``1e-6 * h_max``): it linearises the map the filter actually uses, and
    stays finite where :meth:`~fdi.plants.three_tank.ThreeTank.linearize`
    fails (equal levels in neighbouring tanks, where :math:`\sqrt{\cdot}` has
    infinite slope).

    Parameters
    ----------
    fs : float
        Sampling rate in Hz.
    Q : array_like of shape (3, 3) or (3,), optional
        Process-noise covariance per sample; default
        :math:`10^{-6}\operatorname{diag}(R)` (the rule of :class:`KalmanResidual`
        with ``C = I``).
    R : array_like of shape (3, 3) or (3,), optional
        Measurement-noise covariance; default estimated from the healthy
        ``Y`` given to :meth:`fit` (:func:`estimate_noise_variance`), or
        without ``Y`` the rule of :class:`KalmanResidual`: each level's noise
        standard deviation is ``h_max * 10 ** (-DEFAULT_SNR_DB / 20)``
        (19.6 mm for the default tanks).
    whiten : bool
        Return :math:`L_k^{-1} e_k` (:math:`S_k = L_k L_k^T`), whose squared
        norm is the NIS.
    substeps : int
        Runge-Kutta steps per sample period.  One step at ``fs = 1`` Hz
        differs from the simulation's eight by about 1e-11 m per sample (the
        levels' time constants are tens of seconds).

    Attributes
    ----------
    plant_ : ThreeTank
        The plant whose model is used.
    model_ : DiscreteModel
        The ZOH linearisation at the nominal operating point; it names the
        signals (inputs ``q1, q2``, outputs ``h1, h2, h3``) and gives the
        initial covariance.
    Q_, R_ : ndarray of shape (3, 3)
        Covariances used.
    P0_ : ndarray of shape (3, 3)
        Initial a-priori covariance: ten times the steady-state Kalman
        covariance of ``model_`` (as :class:`KalmanResidual` with
        ``steady_state=False``).
    residual_names_ : tuple of str
        ``innovation_h1`` ... or, whitened, ``white_h1`` ...
    S_k_, P_k_ : ndarray of shape (3, 3)
        Streaming: innovation covariance of the latest step and the
        a-priori covariance after it.
    missing_ : bool
        Streaming: the latest sample was lost (NaN in ``y``).

    Notes
    -----
    The filter is nonlinear, so :meth:`residuals` is a Python loop over the
    samples (about 0.4 ms per sample, most of it in the 28 calls of
    ``plant.derivative`` per step) and equals looping :meth:`update`.
    A lost sample (any NaN in ``y``) is a time update only.  The initial
    estimate :math:`\hat h_{0|-1}` is the plant's steady state under the first
    (clipped) pump flows, or the first measurement where there is none.
    Levels are not clipped to :math:`[0, h_{max}]` in the filter (the plant
    clips; the healthy filter never gets there).
    """

    def __init__(
        self,
        fs: float | None = None,
        Q: Any = None,
        R: Any = None,
        whiten: bool = False,
        substeps: int = 1,
    ) -> None:
        self.fs = fs
        self.Q = Q
        self.R = R
        self.whiten = whiten
        self.substeps = substeps

    def fit(self, plant: Any, U: Any = None, Y: Any = None) -> ExtendedKalmanResidual:
        """Set up the filter for ``plant``.

        Parameters
        ----------
        plant : ThreeTank
            The nonlinear plant.
        U : array_like of shape (n_samples, 2), optional
            Healthy pump flows (checked against ``Y`` when both are given).
        Y : array_like of shape (n_samples, 3), optional
            Healthy levels; used to estimate ``R`` when ``R`` is None.

        Returns
        -------
        ExtendedKalmanResidual
            ``self``.

        Raises
        ------
        TypeError
            If ``plant`` is not a :class:`~fdi.plants.three_tank.ThreeTank`,
            or ``whiten``/``substeps`` has the wrong type.
        ParameterError
            If ``fs`` is missing or invalid, ``R`` is None without ``Y`` and
            the rated default cannot be formed, a covariance is not symmetric
            or not positive (semi)definite, or ``substeps < 1``.
        ShapeError
            If a covariance or ``Y`` has the wrong shape.
        """
        if not isinstance(plant, ThreeTank):
            raise TypeError(
                "plant must be a ThreeTank (the EKF uses its nonlinear derivative, and is "
                f"written for the three-tank system only); found {type(plant).__name__}; for "
                "a linear(ised) plant use KalmanResidual"
            )
        fs = _check_rate(self.fs)
        _check_bool("whiten", self.whiten)
        sub = self.substeps
        if isinstance(sub, bool) or not isinstance(sub, (int, np.integer)):
            raise TypeError(f"substeps must be an int; found {type(sub).__name__} {sub!r}")
        if sub < 1:
            raise ParameterError(f"substeps must be >= 1; found {sub!r}")
        model = discrete_model(plant, fs)
        if U is not None and Y is not None:
            _check_fit_signals(self, model, U, Y)
        self.model_ = model
        ny = len(model.outputs)
        self.plant_ = plant
        self.R_ = _measurement_R(type(self).__name__, self.R, Y, ny, plant, model.outputs)
        self.Q_ = (
            _default_Q(model.C, self.R_)
            if self.Q is None
            else _covariance("Q", self.Q, model.nx, definite=False)
        )
        P = scipy.linalg.solve_discrete_are(model.A.T, model.C.T, self.Q_, self.R_)
        self.P0_ = _P0_FACTOR * 0.5 * (P + P.T)
        prefix = "white_" if self.whiten else "innovation_"
        self.residual_names_ = tuple(prefix + name for name in model.outputs)
        self._dt = 1.0 / fs
        self._sub = int(sub)
        self.reset()
        return self

    # ------------------------------------------------------------- model
    def rest_state(self, u0: Any) -> Array:
        """Healthy steady levels under the pump flows ``u0`` (clipped to ``[0, q_max]``).

        Parameters
        ----------
        u0 : array_like of shape (2,)
            Pump flows in m^3/s.

        Returns
        -------
        ndarray of shape (3,)
            Levels in m.
        """
        self._check_fitted()
        q = np.clip(np.asarray(u0, dtype=float), 0.0, self.plant_.params.q_max)
        return np.asarray(self.plant_.steady_state(q), dtype=float)

    def _step(self, h: Array, q: Array) -> Array:
        """Advance ``h`` by one sample period: ``substeps`` RK4 steps, ``q`` held."""
        f = self.plant_.derivative
        dt = self._dt / self._sub
        for _ in range(self._sub):
            k1 = f(h, q)
            k2 = f(h + 0.5 * dt * k1, q)
            k3 = f(h + 0.5 * dt * k2, q)
            k4 = f(h + dt * k3, q)
            h = h + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
        return np.asarray(h, dtype=float)

    def _jacobian(self, h: Array, q: Array) -> Array:
        """Central differences of :meth:`_step` in ``h`` (error O(step^2))."""
        d = _FD_STEP * self.plant_.params.h_max
        F = np.empty((3, 3))
        for j in range(3):
            dh = np.zeros(3)
            dh[j] = d
            F[:, j] = (self._step(h + dh, q) - self._step(h - dh, q)) / (2.0 * d)
        return F

    def initial_state(self, u0: Array, y0: Array) -> Array:
        """Start at the plant's steady state under the first input ``u0``."""
        try:
            return self.rest_state(u0)
        except ParameterError:
            return np.clip(np.where(np.isfinite(y0), y0, 0.0), 0.0, self.plant_.params.h_max)

    # ---------------------------------------------------- batch/streaming
    def residuals(self, U: Any, Y: Any) -> Array:
        """Residuals of a whole record, ``(n_samples, 3)`` (a loop over :meth:`update`).

        Parameters
        ----------
        U : array_like of shape (n_samples, 2)
            Pump flows.
        Y : array_like of shape (n_samples, 3)
            Measured levels; NaN marks a lost sample.

        Returns
        -------
        ndarray of shape (n_samples, 3)
            Innovations (whitened if ``whiten``).
        """
        U, Y = self._check_signals(U, Y)
        if U.shape[0] == 0:
            return np.empty((0, len(self.model_.outputs)))
        self.reset(self.initial_state(U[0], Y[0]))
        return np.array([self.update(u, y) for u, y in zip(U, Y, strict=True)])

    def reset(self, x0: Any = None) -> ExtendedKalmanResidual:
        r"""Clear the streaming state.

        Parameters
        ----------
        x0 : array_like of shape (3,), optional
            Initial estimate :math:`\hat h_{0|-1}`; default as in :meth:`residuals`.

        Returns
        -------
        ExtendedKalmanResidual
            ``self``.
        """
        self._check_fitted()
        if x0 is None:
            self._x: Array | None = None
        else:
            x = np.asarray(x0, dtype=float).reshape(-1)
            if x.shape != (3,):
                raise ShapeError(
                    f"Incompatible dimensions of x0; expected (3,) but found {x.shape}"
                )
            self._x = x.copy()
        self._P = self.P0_.copy()
        self.P_k_ = self._P.copy()
        self.S_k_ = self._P + self.R_
        self.missing_ = False
        return self

    def update(self, u: Any, y: Any) -> Array:
        """Run one EKF step; return the residual ``(3,)``.

        Parameters
        ----------
        u : array_like of shape (2,)
            Pump flows of this sample.
        y : array_like of shape (3,)
            Measured levels; any NaN marks a lost sample (NaN residual,
            ``missing_`` set, time update only).

        Returns
        -------
        ndarray of shape (3,)
            The innovation (whitened if ``whiten``).
        """
        self._check_fitted()
        u, y = self._check_sample(u, y)
        if not np.all(np.isfinite(u)):
            raise ParameterError("u must be finite (the known pump flows); found NaN or inf")
        if getattr(self, "_x", None) is None:
            self._x = self.initial_state(u, y)
        x = self._x
        assert x is not None
        P = self._P
        S = P + self.R_
        S = 0.5 * (S + S.T)
        self.S_k_ = S
        if np.all(np.isfinite(y)):
            e = y - x
            K = np.linalg.solve(S, P).T  # P S^-1 (P, S symmetric)
            r = _whitener(S) @ e if self.whiten else e
            x = x + K @ e
            IK = np.eye(3) - K
            # Joseph form: symmetric and PSD under rounding for any gain (see KalmanResidual).
            P = IK @ P @ IK.T + K @ self.R_ @ K.T
            self.missing_ = False
        else:
            r = np.full(3, np.nan)
            self.missing_ = True
        F = self._jacobian(x, u)
        self._x = self._step(x, u)
        P = F @ P @ F.T + self.Q_
        self._P = 0.5 * (P + P.T)
        self.P_k_ = self._P.copy()
        return np.asarray(r, dtype=float)
