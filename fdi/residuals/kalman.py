r"""Kalman-filter residuals: the innovation sequence of a linear or an extended Kalman filter.

Model (discrete, one sample period :math:`T_s = 1/f_s`):

.. math::

    x_{k+1} = A x_k + B u_k + w_k, \qquad y_k = C x_k + D u_k + v_k, \qquad
    w_k \sim N(0, Q), \quad v_k \sim N(0, R).

The residual is the **innovation** (eqs. 3-4 of the seed paper with the
one-step prediction as the model output):

.. math::

    e_k = y_k - C \hat x_{k|k-1} - D u_k, \qquad
    S_k = C P_{k|k-1} C^T + R, \qquad
    K_k = P_{k|k-1} C^T S_k^{-1}

and the filter (measurement update, then time update; filterpy's names
``x, P, K, y, S``, here ``e`` for filterpy's ``y`` because ``y`` is the
measurement):

.. math::

    \hat x_{k|k} &= \hat x_{k|k-1} + K_k e_k, &
    P_{k|k} &= (I - K_k C) P_{k|k-1} (I - K_k C)^T + K_k R K_k^T, \\
    \hat x_{k+1|k} &= A \hat x_{k|k} + B u_k, &
    P_{k+1|k} &= A P_{k|k} A^T + Q.

Eliminating :math:`\hat x_{k|k}` gives the predictor form, the observer of
eq. (5) of the seed paper in discrete time with the gain :math:`L = A K`:

.. math::

    \hat x_{k+1|k} = A \hat x_{k|k-1} + B u_k + A K_k e_k .

For a consistent filter (the model and ``Q``, ``R`` right) the innovations are
white, :math:`e_k \sim N(0, S_k)`, so the normalised innovation squared
:math:`e_k^T S_k^{-1} e_k` is chi-square distributed with ``n_outputs``
degrees of freedom (NIS test).

:class:`KalmanResidual` is the linear filter (steady-state or time-varying);
the extended filter of the nonlinear three-tank system,
:class:`~fdi.residuals.ekf.ExtendedKalmanResidual`, is in
:mod:`fdi.residuals.ekf` and shares this module's covariance rules.

References
----------
.. [1] D. Simon, *Optimal State Estimation: Kalman, H-infinity, and Nonlinear
   Approaches*, Wiley, 2006: ch. 5 (discrete-time Kalman filter, Joseph
   form), ch. 7 (steady-state filter), ch. 13 (extended Kalman filter).
.. [2] Y. Bar-Shalom, X. R. Li and T. Kirubarajan, *Estimation with
   Applications to Tracking and Navigation*, Wiley, 2001: ch. 5 (filter
   consistency, normalised innovation squared).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from fdi.exceptions import ParameterError, ShapeError
from fdi.residuals._lti import lti_response
from fdi.residuals.base import (
    DiscreteModel,
    LinearForm,
    LinearResidualGenerator,
    discrete_model,
)
from fdi.residuals.covariance import (
    _P0_FACTOR,
    DEFAULT_SNR_DB,
    _check_bool,
    _check_fit_signals,
    _covariance,
    _default_Q,
    _measurement_R,
    _whitener,
    estimate_noise_variance,
)

__all__ = ["DEFAULT_SNR_DB", "KalmanResidual", "estimate_noise_variance"]

#: The time-varying gain has converged when P changes by less than this (relative).
_CONVERGED = 1e-12

Array = NDArray[np.float64]


def _converged(P: Array, P_new: Array) -> bool:
    r"""Scale-free test :math:`\max_{ij} |\Delta P_{ij}| / \sqrt{P_{ii} P_{jj}} < 10^{-12}`."""
    d = np.diag(P_new)
    floor = 1e-300 + 1e-30 * float(np.max(np.abs(d)))
    s = np.sqrt(np.maximum(d, floor))
    return bool(np.max(np.abs(P_new - P) / np.outer(s, s)) < _CONVERGED)


class _Schedule:
    """The data-independent gain sequence of the time-varying filter (cached)."""

    def __init__(self, P0: Array) -> None:
        self.P: list[Array] = []
        self.K: list[Array] = []
        self.S: list[Array] = []
        self.W: list[Array] = []
        self.P_next = P0
        self.done = False


# ------------------------------------------------------------ linear filter
class KalmanResidual(LinearResidualGenerator):
    r"""Innovation residuals of a linear Kalman filter (steady-state or time-varying).

    Equations: :mod:`fdi.residuals.kalman`.  The residual at sample ``k`` is
    the innovation :math:`e_k = y_k - C\hat x_{k|k-1} - D u_k` (before
    :math:`y_k` is used), or its whitened version.

    Parameters
    ----------
    fs : float, optional
        Sampling rate in Hz; required when ``fit`` gets a plant, and must
        match ``1/dt`` when it gets a discrete ``StateSpace``.
    Q : array_like of shape (n_states, n_states) or (n_states,), optional
        Process-noise covariance (a 1-D array is its diagonal); positive
        semidefinite.  Default: see Notes.
    R : array_like of shape (n_outputs, n_outputs) or (n_outputs,), optional
        Measurement-noise covariance; positive definite.  Default: estimated
        from the healthy ``Y`` given to :meth:`fit`
        (:func:`estimate_noise_variance`, diagonal); without ``Y``, the
        plant's rated values at :data:`DEFAULT_SNR_DB` (see Notes).
    steady_state : bool
        True: the constant gain of the stationary filter (DARE).  False: the
        time-varying gain :math:`K_k` from :math:`P_{0|-1}` = ``P0``.
    whiten : bool
        Return :math:`L_k^{-1} e_k` with the lower Cholesky factor
        :math:`S_k = L_k L_k^T` instead of :math:`e_k`: its covariance is the
        identity and its squared norm is the NIS :math:`e_k^T S_k^{-1} e_k`,
        ready for a chi-square test.  :math:`L^{-1}` is lower triangular, so
        whitened channel ``i`` mixes outputs ``0..i`` (a Gram-Schmidt in the
        order of ``outputs``).
    inputs, outputs : sequence of str, optional
        Known inputs and used outputs, by name (default: all, except the
        ``disturbance`` input).
    disturbance : str, optional
        Name of a plant input that is *not* measured and is modelled as white
        process noise entering through its column :math:`b_d` of ``B``:
        :math:`Q = \sigma_d^2 b_d b_d^T`.  It is left out of ``inputs``
        (by default; naming it in ``inputs`` as well is an error).  A
        piecewise-constant load is not white, so the innovations of such a
        filter are biased while the load is away from zero; the filter
        weighs the measurements more in the direction :math:`b_d`.
    disturbance_std : float, optional
        :math:`\sigma_d`, the standard deviation per sample of the
        disturbance, in the input's unit; required with ``disturbance``.
    P0 : array_like of shape (n_states, n_states), optional
        Initial a-priori covariance :math:`P_{0|-1}` of the time-varying
        filter; default ``10 * P_`` (ten times the steady-state covariance: a
        start that is less certain than the stationary filter, converging to
        it).  Ignored when ``steady_state`` is True.

    Attributes
    ----------
    model_ : DiscreteModel
        The discrete model (selected inputs and outputs).
    Q_, R_ : ndarray
        Covariances used.
    P_ : ndarray of shape (n_states, n_states)
        Steady-state a-priori covariance :math:`P = \lim P_{k|k-1}`, the
        stabilising solution of the DARE
        :math:`P = A P A^T - A P C^T (C P C^T + R)^{-1} C P A^T + Q`
        (``scipy.linalg.solve_discrete_are(A.T, C.T, Q, R)``).
    S_ : ndarray of shape (n_outputs, n_outputs)
        Steady innovation covariance :math:`C P C^T + R`.
    K_ : ndarray of shape (n_states, n_outputs)
        Steady measurement-update gain :math:`K = P C^T S^{-1}`.
    predictor_gain_ : ndarray of shape (n_states, n_outputs)
        :math:`A K`, the observer gain :math:`L` of the predictor form; this
        is what ``control.dlqe`` returns.
    P0_ : ndarray
        Initial covariance of the time-varying filter (when ``steady_state``
        is False).
    residual_names_ : tuple of str
        ``innovation_<output>`` or, whitened, ``white_<output>``.
    S_k_, P_k_ : ndarray
        Streaming only: the innovation covariance of the latest step and the
        a-priori covariance :math:`P_{k+1|k}` after it.
    missing_ : bool
        Streaming only: the latest sample was lost (NaN in ``y``).

    Notes
    -----
    Default ``R`` without healthy ``Y``:
    :math:`R = \operatorname{diag}(\sigma_j^2)` with
    :math:`\sigma_j = y_{j,\mathrm{rated}} \cdot 10^{-\mathrm{SNR}/20}`,
    :math:`\mathrm{SNR}` = :data:`DEFAULT_SNR_DB` = 30 dB, from the plant's
    ``rated`` values of the used outputs: the noise of a record simulated at
    ``snr_db=30`` on a signal at its rated value, 3.16 % of rated (on the
    maxon motor 0.18 A on the current and 22.9 rad/s on the speed; on the
    three-tank system 19.6 mm on each level).  A signal that runs below its
    rated value has less noise at the same SNR, so this ``R`` errs on the
    side of trusting the model; a model without rated values (a
    ``StateSpace``) needs ``R`` or ``Y``.

    Default ``Q``: :math:`Q = 10^{-6}\operatorname{diag}(C^+ R C^{+T})`, a
    process noise a million times below the measurement noise referred to
    the states (:math:`C^+` the pseudo-inverse), state by state; a state
    that no output reaches (zero diagonal entry) gets the trace-scaled value
    :math:`10^{-6}\operatorname{tr}(C^+ R C^{+T})/n_x`.  The filter then
    trusts the model, which is right for a healthy plant that the model
    describes exactly, and a fault shows as a persistent innovation; the
    small positive definite ``Q`` keeps the DARE well posed.  A plain
    trace-scaled identity would mix units: on the maxon motor (speed noise
    ~15 rad/s, current noise ~0.06 A) it puts a process noise of 4 % of the
    current's measurement variance on the current state, and the whitened
    current innovation then has variance 0.95 instead of 0.98 (the sample
    variance of the noise) on a 10 s record.

    Initial estimate: :math:`\hat x_{0|-1}` is the model's rest state under
    the first input (:meth:`rest_state`), as simulations start at rest;
    ``reset(x0)`` sets another one.

    Time-varying filter: the gains do not depend on the data, so the batch
    path computes :math:`K_k` until :math:`P_{k|k-1}` stops changing
    (relative change below ``1e-12``, scaled by :math:`\sqrt{P_{ii}P_{jj}}`)
    and runs the steady recursion (vectorised) after that; streaming makes
    the same switch at the same sample.  A lost sample (NaN in ``y``) is a
    time update only (:math:`\hat x \leftarrow A\hat x + Bu`,
    :math:`P \leftarrow A P A^T + Q`), so :math:`P` grows and the gain is
    time-varying again until it re-converges.  With ``steady_state=True`` a
    lost sample predicts the state only and the gain stays constant.

    Examples
    --------
    >>> from fdi.plants.dc_motor import DCMotor
    >>> from fdi.simulate import simulate
    >>> rec = simulate(DCMotor(), duration=0.2, fs=2000, snr_db=30, seed=0)
    >>> kf = KalmanResidual(fs=2000, outputs=["current", "speed"])
    >>> U, Y = rec.u, rec.y[:, [0, 2]]
    >>> e = kf.fit(DCMotor(), Y=Y).residuals(U, Y)
    >>> e.shape
    (400, 2)
    """

    def __init__(
        self,
        fs: float | None = None,
        Q: Any = None,
        R: Any = None,
        steady_state: bool = True,
        whiten: bool = False,
        inputs: Sequence[str] | None = None,
        outputs: Sequence[str] | None = None,
        disturbance: str | None = None,
        disturbance_std: float | None = None,
        P0: Any = None,
    ) -> None:
        self.fs = fs
        self.Q = Q
        self.R = R
        self.steady_state = steady_state
        self.whiten = whiten
        self.inputs = inputs
        self.outputs = outputs
        self.disturbance = disturbance
        self.disturbance_std = disturbance_std
        self.P0 = P0

    # ------------------------------------------------------------- design
    def fit(self, plant: Any, U: Any = None, Y: Any = None) -> KalmanResidual:
        """Design the filter on ``plant``.

        Parameters
        ----------
        plant : Plant or control.StateSpace
            A plant (then ``state_space(fs)``, its ZOH model, is used) or a
            discrete ``StateSpace``.
        U : array_like of shape (n_samples, n_inputs), optional
            Healthy inputs (checked against ``Y`` when both are given).
        Y : array_like of shape (n_samples, n_outputs), optional
            Healthy measurements; used to estimate ``R`` when ``R`` is None
            (without them ``R`` defaults to the rated rule of the Notes).

        Returns
        -------
        KalmanResidual
            ``self``.

        Raises
        ------
        ParameterError
            If ``R`` is None, ``Y`` is not given and ``plant`` has no rated
            value for a used output, a covariance is not symmetric or not
            positive (semi)definite, the disturbance settings contradict each
            other, or the DARE has no stabilising solution.
        ShapeError
            If a covariance or ``Y`` has the wrong shape.
        TypeError
            If ``steady_state`` or ``whiten`` is not a bool.
        """
        steady = _check_bool("steady_state", self.steady_state)
        _check_bool("whiten", self.whiten)
        inputs = self._resolve_inputs(plant)
        model = discrete_model(plant, self.fs, inputs=inputs, outputs=self.outputs)
        ny, nx = model.C.shape
        if U is not None and Y is not None:
            _check_fit_signals(self, model, U, Y)
        self.R_ = _measurement_R(type(self).__name__, self.R, Y, ny, plant, model.outputs)
        self.Q_ = self._process_Q(plant, model)
        if not steady and self.P0 is not None:
            self.P0_ = _covariance("P0", self.P0, nx, definite=False)
        self._fit_model(plant, self.fs, inputs, self.outputs)
        self.reset()
        return self

    def _resolve_inputs(self, plant: Any) -> Sequence[str] | None:
        dist = self.disturbance
        if dist is None:
            if self.disturbance_std is not None:
                raise ParameterError(
                    "disturbance_std is given but disturbance is None; name the unmeasured "
                    "input (e.g. disturbance='load')"
                )
            return self.inputs
        if not isinstance(dist, str):
            raise TypeError(
                f"disturbance must be an input name (str) or None; found {type(dist).__name__}"
            )
        names = list(discrete_model(plant, self.fs).inputs)
        if dist not in names:
            raise ParameterError(
                f"Unknown disturbance input {dist!r}; expected one of {', '.join(names)}"
            )
        if self.inputs is None:
            return [n for n in names if n != dist]
        if isinstance(self.inputs, str):
            raise TypeError(
                f"inputs must be a sequence of names; found the string {self.inputs!r}"
            )
        if dist in self.inputs:
            raise ParameterError(
                f"disturbance {dist!r} is also listed in inputs ({', '.join(self.inputs)}); "
                "an input is either known (inputs) or an unknown disturbance, not both"
            )
        return self.inputs

    def _process_Q(self, plant: Any, model: DiscreteModel) -> Array:
        nx = model.nx
        if self.disturbance is None:
            if self.Q is None:
                return _default_Q(model.C, self.R_)
            return _covariance("Q", self.Q, nx, definite=False)
        if self.Q is not None:
            raise ParameterError(
                f"Q and disturbance={self.disturbance!r} both set the process noise; pass one"
            )
        std = self.disturbance_std
        if std is None:
            raise ParameterError(
                f"disturbance_std is required with disturbance={self.disturbance!r} (the "
                "standard deviation per sample of the unmeasured input); found None"
            )
        if isinstance(std, bool) or not isinstance(std, (int, float, np.integer, np.floating)):
            raise TypeError(f"disturbance_std must be a real number; found {type(std).__name__}")
        if not (math.isfinite(float(std)) and float(std) > 0.0):
            raise ParameterError(f"disturbance_std must be finite and > 0; found {std!r}")
        bd = discrete_model(plant, self.fs, inputs=[self.disturbance], outputs=self.outputs).B
        return np.asarray(float(std) ** 2 * (bd @ bd.T), dtype=float)

    def _design(self, model: DiscreteModel) -> LinearForm:
        A, B, C, D = model.A, model.B, model.C, model.D
        ny, nx = C.shape
        Q, R = self.Q_, self.R_
        try:
            P = scipy.linalg.solve_discrete_are(A.T, C.T, Q, R)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise ParameterError(
                "the DARE has no stabilising solution for this model and Q, R: (A, C) must be "
                f"detectable and (A, Q^1/2) have no uncontrollable mode on the unit circle ({exc})"
            ) from exc
        if not np.all(np.isfinite(P)):
            raise ParameterError(
                "the DARE solution is not finite; check that (A, C) is detectable"
            )
        P = 0.5 * (P + P.T)
        S = C @ P @ C.T + R
        S = 0.5 * (S + S.T)
        K = np.linalg.solve(S, C @ P).T  # P C^T S^-1, S and P symmetric
        L = A @ K
        W = _whitener(S) if self.whiten else np.eye(ny)
        self.P_, self.S_, self.K_, self.predictor_gain_ = P, S, K, L
        self._W = W
        if not self.steady_state and self.P0 is None:
            self.P0_ = _P0_FACTOR * P
        self._schedule: _Schedule | None = None
        prefix = "white_" if self.whiten else "innovation_"
        self.residual_names_ = tuple(prefix + name for name in model.outputs)
        nu = B.shape[1]
        return LinearForm(
            F=A - L @ C,
            G=np.hstack([B - L @ D, L]),
            H=-W @ C,
            J=W @ np.hstack([-D, np.eye(ny)]),
            F_miss=A,
            G_miss=B.reshape(nx, nu),
        )

    def initial_state(self, u0: Array, y0: Array) -> Array:
        """Start at the model's steady state under the first input ``u0``."""
        return self.rest_state(u0)

    # --------------------------------------------------- time-varying gain
    def _gain(self, P: Array) -> tuple[Array, Array, Array]:
        """``S = C P C^T + R``, ``K = P C^T S^-1`` and the whitener of ``S``."""
        C = self.model_.C
        S = C @ P @ C.T + self.R_
        S = 0.5 * (S + S.T)
        K = np.linalg.solve(S, C @ P).T
        W = _whitener(S) if self.whiten else self._W
        return S, K, W

    def _riccati(self, P: Array, K: Array) -> Array:
        """One measurement and time update of the covariance: ``P[k|k-1] -> P[k+1|k]``."""
        m = self.model_
        IKC = np.eye(m.nx) - K @ m.C
        # Joseph form: a sum of two symmetric PSD terms, so P stays symmetric and
        # PSD under rounding; the short form (I - K C) P is neither when P is badly
        # conditioned (the DC motor's state variances differ by ~5 decades).
        P_post = IKC @ P @ IKC.T + K @ self.R_ @ K.T
        P_next = m.A @ P_post @ m.A.T + self.Q_
        return np.asarray(0.5 * (P_next + P_next.T), dtype=float)

    def _predict_P(self, P: Array) -> Array:
        m = self.model_
        P_next = m.A @ P @ m.A.T + self.Q_
        return np.asarray(0.5 * (P_next + P_next.T), dtype=float)

    def gain_schedule(self, n: int) -> tuple[Array, Array, Array]:
        r"""Covariances and gains of the time-varying filter's first steps.

        The sequence :math:`P_{k|k-1}, K_k, S_k` from :math:`P_{0|-1}` =
        ``P0_`` does not depend on the data.  It stops at the step after which
        :math:`P` has converged (class Notes) or at ``n`` steps; from the next
        step on the filter uses ``P_``, ``K_``, ``S_``.

        Parameters
        ----------
        n : int
            Largest number of steps to return.

        Returns
        -------
        P : ndarray of shape (m, n_states, n_states)
            A-priori covariances :math:`P_{k|k-1}`, ``m <= n``.
        K : ndarray of shape (m, n_states, n_outputs)
            Measurement-update gains.
        S : ndarray of shape (m, n_outputs, n_outputs)
            Innovation covariances.

        Raises
        ------
        ParameterError
            If the filter was fitted with ``steady_state=True``.
        """
        self._check_fitted()
        if self.steady_state:
            raise ParameterError(
                "gain_schedule needs the time-varying filter; found steady_state=True"
            )
        sched = self._extend_schedule(int(n))
        m = min(int(n), len(sched.K))
        return np.array(sched.P[:m]), np.array(sched.K[:m]), np.array(sched.S[:m])

    def _extend_schedule(self, n: int) -> _Schedule:
        """Compute the gain schedule up to ``n`` steps or convergence (cached)."""
        sched = self._schedule
        if sched is None:
            sched = self._schedule = _Schedule(self.P0_.copy())
        while not sched.done and len(sched.K) < n:
            P = sched.P_next
            S, K, W = self._gain(P)
            P_new = self._riccati(P, K)
            sched.P.append(P)
            sched.K.append(K)
            sched.S.append(S)
            sched.W.append(W)
            sched.done = _converged(P, P_new)
            sched.P_next = P_new
        return sched

    def _tv_step(self, x: Array, u: Array, y: Array, K: Array, W: Array) -> tuple[Array, Array]:
        m = self.model_
        e = y - m.C @ x - m.D @ u
        r = W @ e
        x_next = m.A @ (x + K @ e) + m.B @ u
        return r, x_next

    # ---------------------------------------------------- batch/streaming
    def residuals(self, U: Any, Y: Any) -> Array:
        """Residuals of a whole record, ``(n_samples, n_outputs)``.

        Parameters
        ----------
        U : array_like of shape (n_samples, n_inputs)
            Known inputs, in the order of ``model_.inputs``.
        Y : array_like of shape (n_samples, n_outputs)
            Measurements, in the order of ``model_.outputs``; a NaN marks a
            lost sample (NaN residual, time update only).

        Returns
        -------
        ndarray of shape (n_samples, n_outputs)
            Innovations (whitened if ``whiten``).
        """
        if self.steady_state:
            return super().residuals(U, Y)
        U, Y = self._check_signals(U, Y)
        n = U.shape[0]
        ny = len(self.model_.outputs)
        if n == 0:
            return np.empty((0, ny))
        x = self.initial_state(U[0], Y[0])
        if not np.all(np.isfinite(Y)):
            self.reset(x)
            return np.array([self.update(u, y) for u, y in zip(U, Y, strict=True)])
        sched = self._extend_schedule(n)
        N = min(n, len(sched.K))
        out = np.empty((n, ny))
        for k in range(N):
            out[k], x = self._tv_step(x, U[k], Y[k], sched.K[k], sched.W[k])
        if n > N:
            f = self.form_
            out[N:] = lti_response(f.F, f.G, f.H, f.J, np.hstack([U[N:], Y[N:]]), x)
        return out

    def reset(self, x0: Any = None) -> KalmanResidual:
        r"""Clear the streaming state.

        Parameters
        ----------
        x0 : array_like of shape (n_states,), optional
            Initial estimate :math:`\hat x_{0|-1}`; by default the rest state
            under the first input (:meth:`rest_state`), as in :meth:`residuals`.  The covariance
            restarts from ``P0_`` (time-varying) or stays ``P_`` (steady).

        Returns
        -------
        KalmanResidual
            ``self``.
        """
        super().reset(x0)
        if self._xi is not None and self._xi.shape != (self.model_.nx,):
            raise ShapeError(
                f"Incompatible dimensions of x0; expected ({self.model_.nx},) but found "
                f"{self._xi.shape}"
            )
        self._P = self.P_.copy() if self.steady_state else self.P0_.copy()
        self._done = bool(self.steady_state)
        if self.steady_state:  # constant: the covariances of every step
            self.P_k_, self.S_k_ = self.P_, self.S_
        else:
            self.P_k_ = self._P.copy()
            self.S_k_ = self._gain(self._P)[0]
        return self

    def _streams_form(self) -> bool:
        """Return True for the steady filter (it steps on ``form_``), else False."""
        return bool(self.steady_state)

    def _checked_update(self, u: Any, y: Any) -> Array:
        """Run one filter step with every input rule checked; return the residual.

        Parameters
        ----------
        u : array_like of shape (n_inputs,)
            Known inputs of this sample.
        y : array_like of shape (n_outputs,)
            Measurements of this sample; any NaN marks a lost sample: the
            residual is NaN, ``missing_`` is set and the filter only predicts.

        Returns
        -------
        ndarray of shape (n_outputs,)
            The innovation (whitened if ``whiten``).  The steady filter runs
            the compiled step of ``form_`` (as :meth:`update` does for any
            input it accepts; ``S_k_`` and ``P_k_`` stay ``S_`` and ``P_``);
            the time-varying one the filter of the module docstring.
        """
        if self.steady_state:
            return super()._checked_update(u, y)
        self._check_fitted()
        u, y = self._check_sample(u, y)
        if getattr(self, "_xi", None) is None:
            self._xi = self.initial_state(u, y)
        x = self._xi
        assert x is not None
        m = self.model_
        # Step k of an uninterrupted run uses gain k of the schedule (the batch path's
        # numbers); after a lost sample the gain is computed from the grown P.
        if self._done:
            S, K, W, P = self.S_, self.K_, self._W, self.P_
        else:
            S, K, W = self._gain(self._P)
            P = self._P
        self.S_k_ = S
        if np.all(np.isfinite(y)):
            r, self._xi = self._tv_step(x, u, y, K, W)
            if not self._done:
                P_new = self._riccati(P, K)
                self._done = _converged(P, P_new)
                self._P = self.P_.copy() if self._done else P_new
            self.missing_ = False
        else:
            r = np.full(len(m.outputs), np.nan)
            self._xi = m.A @ x + m.B @ u
            self._P = self._predict_P(P)
            self._done = False
            self.missing_ = True
        self.P_k_ = self._P.copy()
        return np.asarray(r, dtype=float)


# ---------------------------------------------------------- extended filter
