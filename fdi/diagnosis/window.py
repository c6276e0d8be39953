r"""Model-based diagnosers: residuals + decisions + isolation behind the classifier face.

:class:`ModelBasedDiagnoser` classifies the windows of :mod:`fdi.data`
(``(n_windows, window_len, n_channels)``) like the learned baselines do, so
the harness scores both on the same windows.  Per window it computes

* the residuals of a generator on the measured current and speed, driven by
  the commanded voltage (actuator and current/speed-sensor faults); which
  generator is the ``residual`` argument (below);
* the load-torque estimate of :class:`~fdi.residuals.UnknownInputEstimator`:
  loads outside the healthy range (mechanical faults);
* the supply-voltage deviation from its rated value (voltage-sensor faults);
* the mean of the vibration signal, which is zero for a healthy accelerometer,
  and the log-power of the vibration against its healthy dependence on speed
  (bearing wear, vibration-sensor faults).

Residual generators (``residual``), all designed on the discrete (ZOH) model
of the motor at ``fs``.  The load torque is not in the windows: it is an
unknown, randomly stepping input, and each generator deals with it its own
way:

``"uio"`` (default)
    :class:`~fdi.residuals.UnknownInputObserver`, load decoupled exactly
    (Chen and Patton 1999, ch. 3); residuals on current and speed.
``"kalman"``
    :class:`~fdi.residuals.KalmanResidual` with ``disturbance="load"``: the
    load is white process noise through its column of ``B``, with the
    standard deviation of the healthy training windows' load estimate; the
    innovations are whitened (Simon 2006, ch. 5 and 7).  A piecewise-constant
    load is not white, so the innovations stay slightly biased while the load
    is away from zero.
``"luenberger"``
    :class:`~fdi.residuals.LuenbergerObserver` (bandwidth ``bandwidth_hz``)
    on both inputs, its load input fed with the estimate of the
    :class:`~fdi.residuals.UnknownInputEstimator` (the observer needs the
    load; the estimate is the only causal value of it available).  A fault
    that the estimator explains as a load change is partly absorbed by it.
``"parity"``
    :class:`~fdi.residuals.ParitySpace` (smallest order, outputs scaled by
    their rated values).  It has no unknown-input decoupling, so, like the
    Luenberger observer, it gets the load estimate as its load input
    (limitation: the relations are not decoupled from the load, only fed an
    estimate of it; the decoupled relations :math:`W [\mathcal O_s\ T_d] = 0`
    would need :class:`~fdi.residuals.ParitySpace` to accept unknown inputs).
``"bank"``
    :class:`~fdi.residuals.DedicatedObserverScheme` (Clark 1978; Frank 1990):
    one Luenberger observer per sensor, driven by that sensor only, with
    residuals on both outputs (four residuals); load estimate as above.  With
    two sensors the generalized scheme is the same bank relabelled
    (observer "all but current" is observer "speed"), so the DOS is used.

Each window is processed from the generator's own start rule (its rest state
or steady initial condition for the window's first sample, as in its
``residuals``), and the first ``warmup`` samples are left out of the
statistics.  A lost sample holds the previous value
(:func:`fdi.data.windows.fill_missing`).

Window statistic of each generator residual (``decision``); :math:`z` is
the residual standardised with the median and normalised MAD of the healthy
training samples (:class:`~fdi.decision.Standardizer`, ``scale="fit"``),
:math:`n` the samples of the window after the warm-up:

``"mean"`` (default)
    the window mean over the window's standard deviation,
    :math:`\bar r / \hat\sigma_r` (observer residuals are coloured noise, so
    the window's own spread, not a white-noise scale).
``"cusum"``
    the largest two-sided CUSUM of the window, :math:`\max_k
    \max(g^+_k, g^-_k)`, :math:`g^\pm_k = \max(0, g^\pm_{k-1} \pm z_k -
    \kappa)`, :math:`g^\pm_{-1} = 0`, :math:`\kappa = 0.5` (Page 1954;
    Basseville and Nikiforov 1993, sec. 2.2), by Lindley's closed form
    (:func:`fdi.decision.lindley`), vectorised over windows.
``"chi2"``
    the windowed chi-square of the whitened residual vector (Bar-Shalom, Li
    and Kirubarajan 2001, sec. 5.4): with :math:`S = L L^T` the covariance of
    :math:`z` on the healthy training samples and :math:`w_k = L^{-1} z_k`,
    statistic :math:`j` is :math:`\sum_k w_{k,j}^2`; their sum over
    :math:`j` is the window's NIS sum
    :math:`\sum_k z_k^T S^{-1} z_k` of :class:`~fdi.decision.ChiSquareTest`,
    kept per channel so that the signature can tell the channels apart.
``"glr"``
    the largest GLR statistic for a mean change of unknown size and onset in
    the window, :math:`\max_k \max_{j \le k} (S_j^k)^2 / (2 (k - j + 1))`
    (Basseville and Nikiforov 1993, sec. 2.4; :func:`fdi.decision.window_glr`
    with the window as the onset range).

The other statistics are the same for every variant: for the raw zero-mean
channels (supply voltage about its rating, vibration) the :math:`t`-statistic
:math:`\bar r \sqrt{n} / \hat\sigma` with a white-noise scale
:math:`\hat\sigma` estimated *in the window* from first differences (robust
to a bias, and adapted to the record's own noise level); for the level
residuals (load, vibration power) the deviation from the healthy median in
healthy-MAD units.  ``fit`` calibrates one threshold per statistic on the
healthy training windows for ``false_alarm_rate`` per window and statistic,
and estimates the fault signature matrix from the faulty training windows:
the probability :math:`p_{cj}` that statistic :math:`j` alarms under class
:math:`c`.  ``predict_proba`` is the naive-Bayes posterior of the class given
the binary alarm pattern (Bernoulli :math:`p_{cj}`, Laplace smoothing),
``predict`` its arg-max.  Temperature-sensor faults are not covered: a bias
or gain cannot be told from an unknown initial winding temperature within a
window (this is a limit of the residual set, and the scores show it).

The classifier also decides at every sample: after ``reset_stream()``,
``update(x_t)`` returns ``predict_proba`` of the window of the last
``window_len_`` samples (:class:`WindowBuffer`), recomputed from that
window's own start by the same batch kernel, since none of the statistics
above can be updated sample by sample (each starts the filters at the
window's first sample).

:class:`OnlineDiagnoser` runs residual generators and detectors one sample
at a time and isolates from the alarm pattern.

References
----------
.. [1] J. Chen and R. J. Patton, *Robust Model-Based Fault Diagnosis for
   Dynamic Systems*, Kluwer, 1999.
.. [2] M. Basseville and I. V. Nikiforov, *Detection of Abrupt Changes:
   Theory and Application*, Prentice Hall, 1993.
.. [3] Y. Bar-Shalom, X. R. Li and T. Kirubarajan, *Estimation with
   Applications to Tracking and Navigation*, Wiley, 2001.
.. [4] P. M. Frank, "Fault diagnosis in dynamic systems using analytical and
   knowledge-based redundancy", *Automatica* 26(3), 1990.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numba
import numpy as np
import scipy.linalg
from numpy.typing import NDArray
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.validation import check_is_fitted

from fdi._validation import check_choice, check_positive
from fdi.data.windows import fill_missing
from fdi.decision.base import MAD_TO_SIGMA, Standardizer
from fdi.decision.cusum import lindley
from fdi.exceptions import ParameterError, ShapeError
from fdi.faults import CLASS_NAMES
from fdi.plants.dc_motor import DCMotor
from fdi.residuals.banks import DedicatedObserverScheme
from fdi.residuals.base import LinearResidualGenerator
from fdi.residuals.input_estimator import UnknownInputEstimator
from fdi.residuals.kalman import KalmanResidual
from fdi.residuals.luenberger import LuenbergerObserver
from fdi.residuals.parity import ParitySpace
from fdi.residuals.uio import UnknownInputObserver

__all__ = ["DECISIONS", "PAPER_CHANNELS", "RESIDUALS", "ModelBasedDiagnoser", "WindowBuffer"]

#: Channel layout of the windows of :func:`fdi.datasets.make_dataset` for the DC motor.
PAPER_CHANNELS: tuple[str, ...] = (
    "current",
    "voltage",
    "speed",
    "temperature",
    "vibration",
    "voltage_cmd",
    "setpoint",
)

#: Residual generators of :class:`ModelBasedDiagnoser` (module docstring).
RESIDUALS: tuple[str, ...] = ("uio", "kalman", "luenberger", "parity", "bank")
#: Window statistics of :class:`ModelBasedDiagnoser` (module docstring).
DECISIONS: tuple[str, ...] = ("mean", "cusum", "chi2", "glr")

#: Statistics after the generator's residuals, the same for every variant.
_SHARED_STATS = ("load_estimate", "supply_voltage", "vibration_mean", "vibration_power")
#: CUSUM drift in healthy standard deviations (tuned for a 1-sigma change).
_CUSUM_DRIFT = 0.5
#: Floor of the Kalman filter's load standard deviation, relative to the rated torque.
_LOAD_STD_FLOOR = 1e-3


def _median(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """``np.median(a, axis=1)`` of ``(n_windows, n_samples, n_channels)`` by one sort.

    The middle order statistic (the mean of the two middle ones for an even
    count), which is exactly what ``np.median`` returns; an array holding NaN
    goes to ``np.median`` (NaN in, NaN out).
    """
    m = a.shape[1]
    if m == 0 or np.isnan(a).any():
        return np.asarray(np.median(a, axis=1))
    srt = np.sort(a, axis=1)
    h = m // 2
    if m % 2:
        return np.asarray(srt[:, h])
    return np.asarray((srt[:, h - 1] + srt[:, h]) / 2.0)


def _diff_scale(r: NDArray[np.float64]) -> NDArray[np.float64]:
    """Noise scale per window and channel from first differences: MAD / 0.6745 / sqrt 2.

    ``r`` has shape (n_windows, n_samples, n_channels).
    """
    d = np.diff(r, axis=1)
    med = _median(d)
    mad = _median(np.abs(d - med[:, None, :]))
    return np.maximum(MAD_TO_SIGMA * mad / np.sqrt(2.0), 1e-300)


@numba.njit(cache=True)
def _filter_windows(
    Ft: NDArray[np.float64],
    Ht: NDArray[np.float64],
    R: NDArray[np.float64],
    drive: NDArray[np.float64],
    xi0: NDArray[np.float64],
) -> NDArray[np.float64]:  # pragma: no cover - compiled
    r"""Run :math:`r_k \mathrel{+}= H \xi_k`, :math:`\xi_{k+1} = F \xi_k + d_k` in place.

    ``Ft``, ``Ht`` are :math:`F^T`, :math:`H^T`; ``R`` (n_windows, n_samples,
    n_residuals) holds the feed-through :math:`J w_k` on entry and the
    residuals on exit; ``drive`` (n_windows, n_samples, n_states) is
    :math:`G w_k`; ``xi0`` (n_windows, n_states) the start states.  The
    products are summed in the order of the row-vector products
    ``xi @ Ht`` and ``xi @ Ft``.
    """
    n, L, nr = R.shape
    nx = Ft.shape[0]
    xi = np.empty(nx)
    nxt = np.empty(nx)
    for i in range(n):
        for a in range(nx):
            xi[a] = xi0[i, a]
        for k in range(L):
            for c in range(nr):
                acc = 0.0
                for a in range(nx):
                    acc += xi[a] * Ht[a, c]
                R[i, k, c] += acc
            for b in range(nx):
                acc = 0.0
                for a in range(nx):
                    acc += xi[a] * Ft[a, b]
                nxt[b] = acc + drive[i, k, b]
            for a in range(nx):
                xi[a] = nxt[a]
    return R


@numba.njit(cache=True)
def _glr_windows(Z: NDArray[np.float64]) -> NDArray[np.float64]:  # pragma: no cover - compiled
    r"""Largest GLR statistic of every window and channel over every onset in the window.

    :math:`\max_k \max_{1 \le m \le k+1} (S_{k+1} - S_{k+1-m})^2 / (2m)`,
    :math:`S` the cumulative sum of the window from :math:`S_0 = 0`, for
    ``Z`` of shape ``(n_windows, n_samples, n_channels)``: the maximum over
    the window of :func:`fdi.decision.window_glr` with the window length as
    its onset range, with the same sums and quotients (NaN if any is NaN).
    """
    n_win, n, q = Z.shape
    out = np.zeros((n_win, q))
    S = np.empty(n + 1)
    for i in range(n_win):
        for c in range(q):
            S[0] = 0.0
            for k in range(n):
                S[k + 1] = S[k] + Z[i, k, c]
            best = 0.0
            for k in range(n):
                for m in range(1, k + 2):
                    d = S[k + 1] - S[k + 1 - m]
                    g = d * d / (2.0 * m)
                    if g > best or g != g:  # NaN propagates, as in np.maximum
                        best = g
                        if g != g:
                            break
                if best != best:
                    break
            out[i, c] = best
    return out


def _held(X: NDArray[np.float64]) -> NDArray[np.float64]:
    """``fill_missing(X)[0]``: gaps of ``(n_windows, n_samples, n_channels)`` held."""
    return X if np.isfinite(X).all() else fill_missing(X)[0]


def _mean_var(a: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Mean and (population) variance over axis 1, the operations of ``np.mean`` and ``np.var``.

    ``a`` has shape ``(n_windows, n_samples, n_channels)``; both results
    ``(n_windows, n_channels)``.  One sum gives the mean, used for both.
    """
    n = a.shape[1]
    total = np.add.reduce(a, axis=1, keepdims=True)
    mean = total / n
    dev = a - mean
    var = np.add.reduce(np.multiply(dev, dev, out=dev), axis=1) / n
    return mean[:, 0], var


def _nanmean(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Mean over axis 1 of ``(n_windows, n_samples)``, NaN left out (``np.nanmean``'s numbers)."""
    if np.isfinite(a).all():
        return np.asarray(a.mean(axis=1))
    return np.asarray(np.nanmean(a, axis=1))


class _WindowKernel:
    r"""What the batch residuals of one fitted linear generator need, prepared once.

    Holds :math:`F^T, G^T, H^T, J^T` of the generator's
    :class:`~fdi.residuals.base.LinearForm` as contiguous arrays and, when the
    generator's start rule ``initial_state(u0, y0)`` is linear in
    :math:`w_0 = [u_0; y_0]` (every linear generator of this module: rest
    states, equilibria and least-squares fits of the first sample are), its
    matrix :math:`K`, :math:`\xi_0 = K w_0`, found by applying the rule to
    the unit vectors and checked on one generic sample (to ``1e-9``
    relative).  A rule that fails the check, and a window whose first sample
    is not finite, use ``initial_state`` itself.

    Parameters
    ----------
    gen : LinearResidualGenerator
        The fitted generator.
    """

    def __init__(self, gen: LinearResidualGenerator) -> None:
        f = gen.form_
        self.gen = gen
        self.Ft = np.ascontiguousarray(f.F.T, dtype=float)
        self.Gt = np.ascontiguousarray(f.G.T, dtype=float)
        self.Ht = np.ascontiguousarray(f.H.T, dtype=float)
        self.Jt = np.ascontiguousarray(f.J.T, dtype=float)
        nw = self.Gt.shape[0]
        nu = len(gen.model_.inputs)
        eye = np.eye(nw)
        probe = 1.0 + np.arange(nw) / nw
        K = np.column_stack(
            [np.asarray(gen.initial_state(e[:nu], e[nu:]), dtype=float) for e in eye]
        ).reshape(self.Ft.shape[0], nw)
        want = np.asarray(gen.initial_state(probe[:nu], probe[nu:]), dtype=float)
        tol = 1e-9 * max(1.0, float(np.abs(want).max(initial=0.0)))
        linear = np.allclose(K @ probe, want, rtol=1e-9, atol=tol)
        self.nu = nu
        self.Kt: NDArray[np.float64] | None = np.ascontiguousarray(K.T) if linear else None

    def start_states(self, W0: NDArray[np.float64]) -> NDArray[np.float64]:
        """Start state of every window, ``(n_windows, n_states)``, from its first sample ``W0``."""
        if self.Kt is not None and np.isfinite(W0).all():
            return np.asarray(W0 @ self.Kt)
        nu = self.nu
        xi = np.empty((W0.shape[0], self.Ft.shape[0]))
        for i, w0 in enumerate(W0):
            if self.Kt is not None and np.isfinite(w0).all():
                xi[i] = w0 @ self.Kt
            else:
                xi[i] = self.gen.initial_state(w0[:nu], w0[nu:])
        return xi

    def residuals(self, U: NDArray[np.float64], Y: NDArray[np.float64]) -> NDArray[np.float64]:
        r"""Residuals of every window, each from its own start state.

        Runs :math:`\xi_{k+1} = F \xi_k + G w_k`, :math:`r_k = H \xi_k + J
        w_k`, :math:`w = [u; y]`: the feed-through :math:`J w` and drive
        :math:`G w` as two matrix products over all samples, the recursion in
        a compiled loop (:func:`_filter_windows`).  The numbers equal
        ``gen.residuals`` window by window to rounding.

        Parameters
        ----------
        U : ndarray of shape (n_windows, n_samples, n_inputs)
            Known inputs, in the order of ``gen.model_.inputs``.
        Y : ndarray of shape (n_windows, n_samples, n_outputs)
            Outputs without NaN, in the order of ``gen.model_.outputs``.

        Returns
        -------
        ndarray of shape (n_windows, n_samples, n_residuals)
        """
        W = np.concatenate([U, Y], axis=2)
        xi = self.start_states(W[:, 0])
        R = np.ascontiguousarray(W @ self.Jt)
        drive = np.ascontiguousarray(W @ self.Gt)
        return _filter_windows(self.Ft, self.Ht, R, drive, np.ascontiguousarray(xi))


class WindowBuffer:
    """The last ``window_len`` samples of a stream, oldest first, NaN before the first ones.

    A ring buffer stored twice over (each sample written at ``k`` and
    ``k + window_len``), so the current window is always one contiguous
    view: a push costs one row copy, reading the window none.

    Parameters
    ----------
    window_len : int
        Samples per window.
    n_channels : int
        Channels per sample.

    Attributes
    ----------
    n_seen : int
        Samples pushed so far.
    """

    def __init__(self, window_len: int, n_channels: int) -> None:
        self.window_len = int(window_len)
        self.n_channels = int(n_channels)
        self._buf = np.full((2 * self.window_len, self.n_channels), np.nan)
        self._pos = 0
        self.n_seen = 0

    @property
    def full(self) -> bool:
        """Whether ``window_len`` samples have come (no NaN padding left)."""
        return self.n_seen >= self.window_len

    def push(self, x_t: Any) -> NDArray[np.float64]:
        """Append one sample; return the window ending with it, ``(1, window_len, n_channels)``.

        The returned array is a view of the buffer, valid until the next push.

        Raises
        ------
        ShapeError
            If ``x_t`` does not have shape ``(n_channels,)``.
        """
        v = np.asarray(x_t, dtype=float)
        if v.shape != (self.n_channels,):
            raise ShapeError(f"x_t must have shape ({self.n_channels},); found {v.shape}")
        L, k = self.window_len, self._pos
        self._buf[k] = v
        self._buf[k + L] = v
        self._pos = k + 1 if k + 1 < L else 0
        self.n_seen += 1
        return self._buf[k + 1 : k + 1 + L][None]


class ModelBasedDiagnoser(ClassifierMixin, BaseEstimator):
    """Model-based window classifier for the DC motor (module docstring).

    Parameters
    ----------
    plant : DCMotor, optional
        The motor the residuals are designed on; default ``DCMotor()``.
    fs : float
        Sampling rate of the windows in Hz.
    channels : sequence of str
        Column names of the windows (default :data:`PAPER_CHANNELS`).
    false_alarm_rate : float
        Target rate of alarms per healthy window and statistic.
    bandwidth_hz : float
        Observer bandwidth of the UIO, the Luenberger observer and the
        observers of the bank.
    warmup : int
        Samples at the start of each window left out of the statistics
        (observer start-up).
    alpha : float
        Laplace smoothing of the signature probabilities.
    residual : {"uio", "kalman", "luenberger", "parity", "bank"}
        Generator of the current/speed residuals (module docstring).
    decision : {"mean", "cusum", "chi2", "glr"}
        Window statistic of each generator residual (module docstring).

    Attributes
    ----------
    classes_ : ndarray
        Class labels seen in ``fit``.
    generator_ : LinearResidualGenerator
        The fitted residual generator.
    load_ : UnknownInputEstimator
        The fitted load estimator.
    thresholds_ : ndarray of shape (n_statistics,)
    signature_ : ndarray of shape (n_classes, n_statistics)
        Probability that each statistic alarms under each class.
    statistic_names_ : tuple of str
        The generator's residuals (e.g. ``uio_current``), then
        ``load_estimate``, ``supply_voltage``, ``vibration_mean``,
        ``vibration_power``.
    n_residuals_ : int
        Number of generator residuals (the first statistics).
    residual_loc_, residual_scale_ : ndarray of shape (n_residuals_,)
        Healthy median and normalised MAD of the generator residuals (not
        for ``decision="mean"``).
    residual_chol_ : ndarray of shape (n_residuals_, n_residuals_)
        Lower Cholesky factor of the healthy covariance of the standardised
        residuals, the whitener of ``decision="chi2"`` (not for ``"mean"``).
    window_len_ : int
        Samples per training window: the window of the streaming
        :meth:`update`.

    Notes
    -----
    A one-window decision runs the load estimator and the generator through
    a compiled filter loop over every window at once, each from its start
    state (a matrix applied to the window's first sample, built once per
    fitted generator from its ``initial_state`` rule), and takes the
    statistics with a handful of vectorised reductions: its cost is of the
    order of a hundred microseconds, whatever the number of windows up to
    memory.  :meth:`reset_stream` and :meth:`update` run the same decision
    one sample at a time on a buffer of the last ``window_len_`` samples.
    """

    def __init__(
        self,
        plant: Any = None,
        *,
        fs: float = 2000.0,
        channels: Sequence[str] = PAPER_CHANNELS,
        false_alarm_rate: float = 0.01,
        bandwidth_hz: float = 50.0,
        warmup: int = 20,
        alpha: float = 1.0,
        residual: str = "uio",
        decision: str = "mean",
    ) -> None:
        self.plant = plant
        self.fs = fs
        self.channels = channels
        self.false_alarm_rate = false_alarm_rate
        self.bandwidth_hz = bandwidth_hz
        self.warmup = warmup
        self.alpha = alpha
        self.residual = residual
        self.decision = decision

    # --------------------------------------------------------------- fit
    def _columns(self) -> dict[str, int]:
        names = list(self.channels)
        need = ("current", "speed", "voltage", "vibration", "voltage_cmd")
        missing = [c for c in need if c not in names]
        if missing:
            raise ParameterError(
                f"channels must include {', '.join(need)}; missing {', '.join(missing)}"
            )
        return {c: names.index(c) for c in need}

    def _check_X(self, X: Any) -> NDArray[np.float64]:
        X = np.asarray(X, dtype=float)
        if X.ndim != 3 or X.shape[2] != len(self.channels):
            raise ShapeError(
                f"X must have shape (n_windows, window_len, {len(self.channels)}) for channels "
                f"{', '.join(self.channels)}; found {X.shape}"
            )
        if X.shape[1] < self.warmup + 10:
            raise ShapeError(
                f"windows must be longer than warmup + 10 = {self.warmup + 10} samples; "
                f"found {X.shape[1]}"
            )
        return X

    def _signals(self, X: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Commanded voltage ``(n, L, 1)`` and current/speed ``(n, L, 2)``, gaps held."""
        col = self.col_
        U = X[:, :, [col["voltage_cmd"]]]
        # A lost sample would make a window's statistics meaningless: hold the
        # previous value (the missing-sample rule of fdi.data.windows).
        Y = _held(X[:, :, [col["current"], col["speed"]]])
        return U, Y

    def _kernel(self, name: str) -> _WindowKernel:
        """Return the batch kernel of the fitted generator in attribute ``name`` (built once)."""
        gen = getattr(self, name)
        kernels: dict[str, _WindowKernel] = self.__dict__.setdefault("_kernels", {})
        k = kernels.get(name)
        if k is None or k.gen is not gen:
            k = kernels[name] = _WindowKernel(gen)
        return k

    def _load_estimate(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        """Load-torque estimate of every window, ``(n_windows, n_samples)``."""
        U, Y = self._signals(X)
        return self._kernel("load_").residuals(U, Y)[:, :, 0]

    def _design_generator(
        self, plant: Any, Yh: NDArray[np.float64], load_std: float
    ) -> LinearResidualGenerator:
        """Fit the residual generator named by ``residual`` (module docstring)."""
        outs = ("current", "speed")
        fs, bw = self.fs, self.bandwidth_hz
        gen: LinearResidualGenerator
        if self.residual == "uio":
            gen = UnknownInputObserver(
                fs=fs, unknown_inputs=("load",), bandwidth_hz=bw, outputs=outs
            ).fit(plant)
        elif self.residual == "kalman":
            gen = KalmanResidual(
                fs=fs, outputs=outs, disturbance="load", disturbance_std=load_std, whiten=True
            ).fit(plant, Y=Yh)
        elif self.residual == "luenberger":
            gen = LuenbergerObserver(fs=fs, bandwidth_hz=bw, outputs=outs).fit(plant)
        elif self.residual == "parity":
            gen = ParitySpace(fs=fs, outputs=outs, scale="rated").fit(plant)
        else:
            gen = DedicatedObserverScheme(fs=fs, bandwidth_hz=bw, outputs=outs).fit(plant)
        return gen

    def _generator_residuals(
        self,
        X: NDArray[np.float64],
        load: NDArray[np.float64],
        signals: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
    ) -> NDArray[np.float64]:
        """Return the generator residuals of every window, ``(n_windows, n_samples, n_res)``.

        The generator's ``load`` input, if it has one, gets the load estimate;
        ``signals`` is ``_signals(X)`` when the caller already has it.
        """
        U, Y = self._signals(X) if signals is None else signals
        gen = self.generator_
        inputs = gen.model_.inputs
        if inputs == ("voltage",):
            Ug = U
        else:
            columns = {"voltage": U[:, :, 0], "load": load}
            Ug = np.stack([columns[name] for name in inputs], axis=2)
        return self._kernel("generator_").residuals(Ug, Y)

    def _residual_statistics(self, R: NDArray[np.float64]) -> NDArray[np.float64]:
        """Return the ``decision`` statistic of every window and residual, ``(n_windows, n_res)``.

        ``R`` holds the residuals after the warm-up, ``(n_windows, n, n_res)``.
        """
        if self.decision == "mean":
            # Observer residuals are coloured (low-passed) noise: scale the mean by the
            # window's own spread, not by the white-noise (difference) estimate.
            mean, var = _mean_var(R)
            return np.asarray(mean / np.maximum(np.sqrt(var), 1e-300))
        n_win, n, q = R.shape
        Z = (R - self.residual_loc_) / self.residual_scale_
        if self.decision == "chi2":
            Wt = scipy.linalg.solve_triangular(
                self.residual_chol_, Z.reshape(-1, q).T, lower=True, check_finite=False
            )
            return np.asarray(np.sum((Wt.T**2).reshape(n_win, n, q), axis=1))
        if self.decision == "glr":  # every onset in the window
            return np.asarray(_glr_windows(np.ascontiguousarray(Z)))
        # CUSUM: time first, every (window, residual) a column.
        Zt = np.moveaxis(Z, 1, 0).reshape(n, n_win * q)
        k = _CUSUM_DRIFT
        g = lindley(np.hstack([Zt - k, -Zt - k])).max(axis=0)
        stat = np.maximum(g[: n_win * q], g[n_win * q :])
        return np.asarray(stat.reshape(n_win, q))

    def _statistics(
        self, X: NDArray[np.float64], load: NDArray[np.float64] | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """One statistic per window and residual (module docstring), and the mean speed.

        Returns the raw statistics ``(n_windows, n_statistics)`` (levels not
        yet normalised) and the mean absolute speed of each window.  The
        signals are gap-filled once and shared by the load estimator and the
        generator; the two raw channels (supply voltage, vibration) are
        gap-filled and scaled together.
        """
        col = self.col_
        w = self.warmup
        signals = self._signals(X)
        if load is None:
            load = self._kernel("load_").residuals(*signals)[:, :, 0]
        R = self._generator_residuals(X, load, signals)[:, w:]
        n_eff = R.shape[1]
        res_stats = self._residual_statistics(R)
        load_mean = _nanmean(load[:, w:])
        raw = _held(X[:, w:, [col["voltage"], col["vibration"]]])
        root_n = np.sqrt(n_eff)
        scale = _diff_scale(raw)
        mean, var = _mean_var(raw)
        t_volt = (mean[:, 0] - self.v_rated_) * root_n / scale[:, 0]
        t_vib = mean[:, 1] * root_n / scale[:, 1]
        speed = np.abs(_nanmean(X[:, w:, col["speed"]]))
        log_power = np.log(np.maximum(var[:, 1], 1e-300))
        stats = np.column_stack([res_stats, load_mean, t_volt, t_vib, log_power])
        return stats, speed

    def _statistic_names(self) -> tuple[str, ...]:
        names = self.generator_.residual_names_
        if self.residual == "kalman":  # white_<output>
            names = tuple(n.removeprefix("white_") for n in names)
        if self.residual in ("uio", "kalman", "luenberger"):
            names = tuple(f"{self.residual}_{n}" for n in names)
        return (*names, *_SHARED_STATS)

    def fit(self, X: Any, y: Any) -> ModelBasedDiagnoser:
        """Design the residuals, calibrate thresholds on healthy windows, learn the signatures.

        Parameters
        ----------
        X : array_like of shape (n_windows, window_len, n_channels)
        y : array_like of shape (n_windows,)
            Integer classes; 0 = healthy (required for calibration).

        Returns
        -------
        ModelBasedDiagnoser
            ``self``, fitted.

        Raises
        ------
        ParameterError
            If ``residual``, ``decision``, ``false_alarm_rate``, ``fs`` or the
            channels are invalid, or there are fewer than 20 healthy windows.
        ShapeError
            If ``X`` or ``y`` has the wrong shape.
        """
        check_choice("residual", self.residual, RESIDUALS)
        check_choice("decision", self.decision, DECISIONS)
        self.col_ = self._columns()
        X = self._check_X(X)
        self.window_len_ = int(X.shape[1])
        y = np.asarray(y)
        if y.shape != (X.shape[0],):
            raise ShapeError(f"y must have shape ({X.shape[0]},); found {y.shape}")
        if not 0 < self.false_alarm_rate < 0.5:
            raise ParameterError(
                f"false_alarm_rate must lie in (0, 0.5); found {self.false_alarm_rate!r}"
            )
        check_positive("fs", self.fs)
        healthy = y == 0
        if healthy.sum() < 20:
            raise ParameterError(
                "fit needs at least 20 healthy windows (y == 0) to calibrate; "
                f"found {healthy.sum()}"
            )
        plant = DCMotor() if self.plant is None else self.plant
        self.v_rated_ = float(plant.rated["voltage"])
        t_rated = float(plant.params.T_rated)
        cur, spd = self.col_["current"], self.col_["speed"]
        Yh = X[healthy][:, :, [cur, spd]].reshape(-1, 2)
        Yh = Yh[np.all(np.isfinite(Yh), axis=1)]
        # A load estimate that settles within a window: random walk of 1 % of the
        # rated torque per sample.
        self.load_ = UnknownInputEstimator(
            fs=self.fs,
            unknown_input="load",
            outputs=("current", "speed"),
            input_std=0.01 * t_rated,
        ).fit(plant, Y=Yh)
        load = self._load_estimate(X)
        # The Kalman filter's load noise: the spread of the healthy loads (estimated).
        load_std = max(float(np.std(load[healthy, self.warmup :])), _LOAD_STD_FLOOR * t_rated)
        self.generator_ = self._design_generator(plant, Yh, load_std)
        if self.decision != "mean":
            R = self._generator_residuals(X[healthy], load[healthy])[:, self.warmup :]
            flat = R.reshape(-1, R.shape[2])
            std = Standardizer("fit").fit(flat)
            assert std.loc_ is not None and std.scale_ is not None
            self.residual_loc_, self.residual_scale_ = std.loc_, std.scale_
            Z = (flat - std.loc_) / std.scale_
            S = np.atleast_2d(np.cov(Z, rowvar=False))
            # A tiny ridge keeps the factor defined for (numerically) dependent channels.
            S = S + 1e-12 * float(np.trace(S)) / S.shape[0] * np.eye(S.shape[0])
            self.residual_chol_ = np.linalg.cholesky(S)
        stats, speed = self._statistics(X, load)
        self.n_residuals_ = stats.shape[1] - len(_SHARED_STATS)
        # Healthy vibration log-power grows with speed: a straight line in log speed.
        hs = stats[healthy]
        A = np.column_stack([np.ones(healthy.sum()), np.log(np.maximum(speed[healthy], 1e-6))])
        self.vib_coef_, *_ = np.linalg.lstsq(A, hs[:, -1], rcond=None)
        stats = self._normalise_levels(stats, speed, fit_mask=healthy)
        self.thresholds_ = np.quantile(np.abs(stats[healthy]), 1.0 - self.false_alarm_rate, axis=0)
        alarms = np.abs(stats) > self.thresholds_
        self.classes_ = np.unique(y)
        counts = np.array([alarms[y == c].sum(axis=0) for c in self.classes_], dtype=float)
        totals = np.array([(y == c).sum() for c in self.classes_], dtype=float)[:, None]
        self.signature_ = (counts + self.alpha) / (totals + 2.0 * self.alpha)
        self.priors_ = totals[:, 0] / totals.sum()
        self.statistic_names_ = self._statistic_names()
        return self

    def _normalise_levels(
        self, stats: NDArray[np.float64], speed: NDArray[np.float64], fit_mask: Any = None
    ) -> NDArray[np.float64]:
        out = stats.copy()
        q = self.n_residuals_
        pred = self.vib_coef_[0] + self.vib_coef_[1] * np.log(np.maximum(speed, 1e-6))
        out[:, q + 3] = stats[:, q + 3] - pred
        if fit_mask is not None:
            lv = out[fit_mask][:, [q, q + 3]]  # load estimate, vibration log-power
            self.level_loc_ = np.median(lv, axis=0)
            self.level_scale_ = np.maximum(
                MAD_TO_SIGMA * np.median(np.abs(lv - self.level_loc_), axis=0), 1e-300
            )
        loc, scale = self.level_loc_, self.level_scale_
        out[:, q] = (out[:, q] - loc[0]) / scale[0]
        out[:, q + 3] = (out[:, q + 3] - loc[1]) / scale[1]
        return out

    # ------------------------------------------------------------ predict
    def _alarms(self, X: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Alarm pattern of checked windows ``X`` (no validation)."""
        stats, speed = self._statistics(X)
        stats = self._normalise_levels(stats, speed)
        return np.asarray(np.abs(stats) > self.thresholds_)

    def _posterior(self, alarms: NDArray[np.bool_]) -> NDArray[np.float64]:
        """Naive-Bayes posterior of each alarm pattern, ``(n_windows, n_classes)``."""
        a = alarms.astype(float)
        p = self.signature_
        log_lik = a @ np.log(p).T + (1.0 - a) @ np.log1p(-p).T + np.log(self.priors_)
        log_lik -= log_lik.max(axis=1, keepdims=True)
        prob = np.exp(log_lik)
        return np.asarray(prob / prob.sum(axis=1, keepdims=True))

    def _check_fitted(self) -> None:
        if not hasattr(self, "thresholds_"):
            check_is_fitted(self, "thresholds_")

    def alarms(self, X: Any) -> NDArray[np.bool_]:
        """Binary alarm pattern of every window, (n_windows, n_statistics)."""
        self._check_fitted()
        return self._alarms(self._check_X(X))

    def predict_proba(self, X: Any) -> NDArray[np.float64]:
        """Posterior class probabilities given the alarm pattern, (n_windows, n_classes)."""
        return self._posterior(self.alarms(X))

    def predict(self, X: Any) -> NDArray[np.int64]:
        """Most probable class of every window."""
        proba = self.predict_proba(X)
        return np.asarray(self.classes_[np.argmax(proba, axis=1)])

    # ---------------------------------------------------------- streaming
    def reset_stream(self) -> ModelBasedDiagnoser:
        """Start a new stream: an empty (all-NaN) buffer of the last ``window_len_`` samples.

        Returns
        -------
        ModelBasedDiagnoser
            ``self``.

        Raises
        ------
        sklearn.exceptions.NotFittedError
            Before ``fit``.
        """
        self._check_fitted()
        self._stream = WindowBuffer(self.window_len_, len(self.channels))
        return self

    def update_alarms(self, x_t: Any) -> NDArray[np.bool_]:
        """Feed one sample; return the alarm pattern of the window that ends with it.

        Equal to ``alarms`` of the last ``window_len_`` samples since
        :meth:`reset_stream` (NaN-padded at the front until that many have
        come).  Not incremental: every statistic is taken from the window's
        own start (the filters' start state from its first sample, medians
        of its differences), so each sample reruns the batch kernel on the
        buffer, at the cost of one window's decision.  While the buffer is
        not yet full the filters start from a NaN sample and their
        statistics are NaN (no alarm), as they are while a lost sample is the
        window's first; for a window holding a lost sample (or padding)
        numpy's warnings about empty means are silenced.

        Parameters
        ----------
        x_t : array_like of shape (n_channels,)
            One sample of every channel (NaN: lost, held as in the windows).

        Returns
        -------
        ndarray of bool, shape (n_statistics,)

        Raises
        ------
        sklearn.exceptions.NotFittedError
            Before ``fit``.
        ParameterError
            Before :meth:`reset_stream`.
        ShapeError
            If ``x_t`` does not have shape ``(n_channels,)``.
        """
        self._check_fitted()
        buf: WindowBuffer | None = getattr(self, "_stream", None)
        if buf is None:
            raise ParameterError("call reset_stream() before update()")
        window = buf.push(x_t)
        if buf.full and np.isfinite(window).all():
            return self._alarms(window)[0]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return self._alarms(window)[0]

    def update(self, x_t: Any) -> NDArray[np.float64]:
        """Feed one sample; return the class probabilities of the window that ends with it.

        ``predict_proba`` of the last ``window_len_`` samples since
        :meth:`reset_stream`, NaN-padded at the front until that many have
        come (:meth:`update_alarms` has the details and the errors).

        Parameters
        ----------
        x_t : array_like of shape (n_channels,)
            One sample of every channel.

        Returns
        -------
        ndarray of shape (n_classes,)
        """
        return self._posterior(self.update_alarms(x_t)[None])[0]

    def signature_table(self) -> str:
        """Return the learned signature probabilities as a Markdown table."""
        check_is_fitted(self, "signature_")
        head = "| class | " + " | ".join(self.statistic_names_) + " |"
        rule = "|---" * (len(self.statistic_names_) + 1) + "|"
        rows = [
            f"| {CLASS_NAMES[int(c)]} | " + " | ".join(f"{v:.2f}" for v in row) + " |"
            for c, row in zip(self.classes_, self.signature_, strict=True)
        ]
        return "\n".join([head, rule, *rows])
