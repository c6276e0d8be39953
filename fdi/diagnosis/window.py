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

from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import NDArray
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.validation import check_is_fitted

from fdi._validation import check_choice, check_positive
from fdi.data.windows import fill_missing
from fdi.decision.base import MAD_TO_SIGMA, Standardizer
from fdi.decision.cusum import lindley
from fdi.decision.glr import window_glr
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

__all__ = ["DECISIONS", "PAPER_CHANNELS", "RESIDUALS", "ModelBasedDiagnoser"]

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


def _diff_scale(r: NDArray[np.float64]) -> NDArray[np.float64]:
    """Noise scale per window and channel from first differences: MAD / 0.6745 / sqrt 2.

    ``r`` has shape (n_windows, n_samples, n_channels).
    """
    d = np.diff(r, axis=1)
    med = np.median(d, axis=1, keepdims=True)
    mad = np.median(np.abs(d - med), axis=1)
    return np.maximum(MAD_TO_SIGMA * mad / np.sqrt(2.0), 1e-300)


def _batch_residuals(
    gen: LinearResidualGenerator, U: NDArray[np.float64], Y: NDArray[np.float64]
) -> NDArray[np.float64]:
    r"""Residuals of every window of a linear generator, vectorised over the windows.

    Runs the generator's filter :math:`\xi_{k+1} = F \xi_k + G w_k`,
    :math:`r_k = H \xi_k + J w_k`, :math:`w = [u; y]`
    (:class:`~fdi.residuals.base.LinearForm`) on every window at once, each
    from the generator's start state for the window's first sample (its
    ``residuals`` rule); the numbers equal ``gen.residuals`` window by window
    to rounding.

    Parameters
    ----------
    gen : LinearResidualGenerator
        Fitted generator.
    U : ndarray of shape (n_windows, n_samples, n_inputs)
        Known inputs, in the order of ``gen.model_.inputs``.
    Y : ndarray of shape (n_windows, n_samples, n_outputs)
        Outputs without NaN, in the order of ``gen.model_.outputs``.

    Returns
    -------
    ndarray of shape (n_windows, n_samples, n_residuals)
    """
    f = gen.form_
    n, L, _ = U.shape
    xi = np.array([gen.initial_state(U[i, 0], Y[i, 0]) for i in range(n)], dtype=float)
    W = np.concatenate([U, Y], axis=2)
    R = W @ f.J.T
    drive = W @ f.G.T
    Ft, Ht = f.F.T, f.H.T
    for k in range(L):
        R[:, k] += xi @ Ht
        xi = xi @ Ft + drive[:, k]
    return np.asarray(R, dtype=float)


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
        Y = fill_missing(X[:, :, [col["current"], col["speed"]]])[0]
        return U, Y

    def _load_estimate(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        """Load-torque estimate of every window, ``(n_windows, n_samples)``."""
        U, Y = self._signals(X)
        return _batch_residuals(self.load_, U, Y)[:, :, 0]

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
        self, X: NDArray[np.float64], load: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Return the generator residuals of every window, ``(n_windows, n_samples, n_res)``.

        The generator's ``load`` input, if it has one, gets the load estimate.
        """
        U, Y = self._signals(X)
        gen = self.generator_
        columns = {"voltage": U[:, :, 0], "load": load}
        Ug = np.stack([columns[name] for name in gen.model_.inputs], axis=2)
        return _batch_residuals(gen, Ug, Y)

    def _residual_statistics(self, R: NDArray[np.float64]) -> NDArray[np.float64]:
        """Return the ``decision`` statistic of every window and residual, ``(n_windows, n_res)``.

        ``R`` holds the residuals after the warm-up, ``(n_windows, n, n_res)``.
        """
        if self.decision == "mean":
            # Observer residuals are coloured (low-passed) noise: scale the mean by the
            # window's own spread, not by the white-noise (difference) estimate.
            return np.asarray(R.mean(axis=1) / np.maximum(R.std(axis=1), 1e-300))
        n_win, n, q = R.shape
        Z = (R - self.residual_loc_) / self.residual_scale_
        if self.decision == "chi2":
            Wt = scipy.linalg.solve_triangular(
                self.residual_chol_, Z.reshape(-1, q).T, lower=True, check_finite=False
            )
            return np.asarray(np.sum((Wt.T**2).reshape(n_win, n, q), axis=1))
        # Time first, every (window, residual) a column, for the sequential statistics.
        Zt = np.moveaxis(Z, 1, 0).reshape(n, n_win * q)
        if self.decision == "cusum":
            k = _CUSUM_DRIFT
            g = lindley(np.hstack([Zt - k, -Zt - k])).max(axis=0)
            stat = np.maximum(g[: n_win * q], g[n_win * q :])
        else:  # glr: every onset in the window
            stat = window_glr(Zt, n).max(axis=0)
        return np.asarray(stat.reshape(n_win, q))

    def _statistics(
        self, X: NDArray[np.float64], load: NDArray[np.float64] | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """One statistic per window and residual (module docstring), and the mean speed.

        Returns the raw statistics ``(n_windows, n_statistics)`` (levels not
        yet normalised) and the mean absolute speed of each window.
        """
        col = self.col_
        w = self.warmup
        if load is None:
            load = self._load_estimate(X)
        R = self._generator_residuals(X, load)[:, w:]
        n_eff = R.shape[1]
        res_stats = self._residual_statistics(R)
        load_mean = np.nanmean(load[:, w:], axis=1)
        volt = fill_missing(X[:, w:, [col["voltage"]]])[0]
        t_volt = (volt.mean(axis=1) - self.v_rated_) * np.sqrt(n_eff) / _diff_scale(volt)
        vib = fill_missing(X[:, w:, [col["vibration"]]])[0]
        t_vib = vib.mean(axis=1) * np.sqrt(n_eff) / _diff_scale(vib)
        speed = np.abs(np.nanmean(X[:, w:, col["speed"]], axis=1))
        log_power = np.log(np.maximum(np.var(vib[:, :, 0], axis=1), 1e-300))
        stats = np.column_stack([res_stats, load_mean, t_volt[:, 0], t_vib[:, 0], log_power])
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
        levels = [q, q + 3]  # load estimate, vibration log-power
        pred = self.vib_coef_[0] + self.vib_coef_[1] * np.log(np.maximum(speed, 1e-6))
        out[:, q + 3] = stats[:, q + 3] - pred
        if fit_mask is not None:
            lv = out[fit_mask][:, levels]
            self.level_loc_ = np.median(lv, axis=0)
            self.level_scale_ = np.maximum(
                MAD_TO_SIGMA * np.median(np.abs(lv - self.level_loc_), axis=0), 1e-300
            )
        out[:, levels] = (out[:, levels] - self.level_loc_) / self.level_scale_
        return out

    # ------------------------------------------------------------ predict
    def alarms(self, X: Any) -> NDArray[np.bool_]:
        """Binary alarm pattern of every window, (n_windows, n_statistics)."""
        check_is_fitted(self, "thresholds_")
        X = self._check_X(X)
        stats, speed = self._statistics(X)
        stats = self._normalise_levels(stats, speed)
        return np.asarray(np.abs(stats) > self.thresholds_)

    def predict_proba(self, X: Any) -> NDArray[np.float64]:
        """Posterior class probabilities given the alarm pattern, (n_windows, n_classes)."""
        a = self.alarms(X).astype(float)
        p = self.signature_
        log_lik = a @ np.log(p).T + (1.0 - a) @ np.log1p(-p).T + np.log(self.priors_)
        log_lik -= log_lik.max(axis=1, keepdims=True)
        prob = np.exp(log_lik)
        return np.asarray(prob / prob.sum(axis=1, keepdims=True))

    def predict(self, X: Any) -> NDArray[np.int64]:
        """Most probable class of every window."""
        proba = self.predict_proba(X)
        return np.asarray(self.classes_[np.argmax(proba, axis=1)])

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
