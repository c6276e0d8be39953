r"""The detector interface (DESIGN.md, pyod's semantics) and the helpers every detector shares.

A detector turns residuals ``R`` of shape ``(n_samples, n_residuals)`` into a
score per sample, higher = more faulty (:meth:`Detector.decision_function`),
and an alarm per sample, ``1`` when the score exceeds ``threshold_``
(:meth:`Detector.predict`).  ``fit`` calibrates ``threshold_`` on healthy
residuals for a per-sample false-alarm rate.  Every detector has a streaming
path, :meth:`Detector.reset` and :meth:`Detector.update`, whose loop over a
record gives the numbers of :meth:`Detector.decision_function`.

Pipeline of every detector
--------------------------
1. **Missing samples.**  A row of ``R`` with any NaN is a *lost sample*
   (the residual generators give all-NaN rows for a lost measurement).  It
   is removed from the sequence the detector sees: no statistic changes and
   the score at that sample repeats the last score (``0`` before the first
   scored sample), so the alarm state is held through a drop-out.  ``inf``
   in ``R`` is an error, not a lost sample.
2. **Standardisation** (:class:`Standardizer`, parameter ``scale``), per
   residual channel, :math:`z_i = (r_i - \hat\mu_i) / \hat\sigma_i` with the
   median and the normalised MAD :math:`\hat\sigma = 1.4826\,\mathrm{median}
   |r - \mathrm{median}(r)|` (robust: unaffected by up to half of the
   samples being outliers):

   * ``"fit"``: :math:`\hat\mu, \hat\sigma` from the healthy fit data;
   * ``"trailing"``: from a causal trailing window of the incoming data,
     so that a record with another noise level (another SNR) gets the same
     false-alarm rate; see :class:`Standardizer` for the window, guard and
     warm-up;
   * ``"none"``: no standardisation (residuals already in known units, e.g.
     Kalman innovations with their covariance ``S``).
3. **Statistic** of the detector class on the sequence of standardised
   samples (samples without a scale estimate, the warm-up of
   ``"trailing"``, count as missing: step 1's rule).
4. **Threshold** ``threshold_``: fixed if the class's threshold argument is
   given, else the empirical :math:`(1 - \alpha)` quantile of the score on
   the healthy fit data (:math:`\alpha` = ``false_alarm_rate``), so that the
   fraction of healthy samples in alarm is :math:`\alpha`.

Calibration needs data: the empirical quantile at level :math:`1 - \alpha`
from :math:`n` samples rests on about :math:`n\alpha` exceedances, and with
fewer than :data:`MIN_EXCEEDANCES` of them it is too noisy to be trusted.
``fit`` then raises :class:`~fdi.exceptions.ParameterError` (it does not
warn) and says how many healthy samples are needed.
"""

from __future__ import annotations

import math
from typing import Any, Protocol, Self

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import NDArray
from scipy.stats import norm
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted

from fdi._validation import as_residuals, check_int, valid_rows
from fdi.exceptions import ParameterError, ShapeError

__all__ = [
    "MAD_TO_SIGMA",
    "MIN_EXCEEDANCES",
    "Detector",
    "Standardizer",
    "StatisticState",
    "check_false_alarm_rate",
    "empirical_threshold",
]

#: Factor turning a median absolute deviation into a standard deviation for
#: Gaussian data, :math:`1/\Phi^{-1}(3/4) \approx 1.4826`.
MAD_TO_SIGMA: float = float(1.0 / norm.ppf(0.75))

#: Fewest expected exceedances ``n_samples * false_alarm_rate`` an empirical
#: threshold may rest on.
MIN_EXCEEDANCES: int = 10

SCALES = ("fit", "trailing", "none")

# Rows of trailing windows materialised at once in the batch path (memory bound).
_CHUNK_VALUES = 1 << 22


# --------------------------------------------------------------------------- checks
def check_false_alarm_rate(value: Any) -> float:
    """Return ``value`` as a float in the open interval (0, 0.5), or raise.

    Parameters
    ----------
    value : float
        A per-sample false-alarm rate.

    Returns
    -------
    float
        The validated rate.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(
            f"false_alarm_rate must be a real number; found {type(value).__name__} {value!r}"
        )
    out = float(value)
    if not (math.isfinite(out) and 0.0 < out < 0.5):
        raise ParameterError(f"false_alarm_rate must lie in (0, 0.5); found {out!r}")
    return out


def _check_positive_or_none(name: str, value: Any) -> float | None:
    """Return ``None`` or ``value`` as a finite float ``> 0``, or raise."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a real number or None; found {type(value).__name__}")
    out = float(value)
    if not (math.isfinite(out) and out > 0.0):
        raise ParameterError(f"{name} must be a finite number > 0 or None; found {out!r}")
    return out


def _hold(scores: NDArray[np.float64], initial: float = 0.0) -> NDArray[np.float64]:
    """Replace every non-finite score by the last finite one (``initial`` before any)."""
    ok = np.isfinite(scores)
    if ok.all():
        return scores
    idx = np.where(ok, np.arange(scores.size), -1)
    np.maximum.accumulate(idx, out=idx)
    return np.where(idx >= 0, scores[np.maximum(idx, 0)], initial)


def _median_mad(W: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Median and normalised MAD along the last axis."""
    med = np.median(W, axis=-1)
    mad = np.median(np.abs(W - med[..., None]), axis=-1)
    return med, MAD_TO_SIGMA * mad


# --------------------------------------------------------------------- standardiser
class Standardizer:
    r"""Robust per-channel standardisation of residuals, batch and streaming.

    .. math::

        z_{k,i} = \frac{r_{k,i} - \hat\mu_{k,i}}{\hat\sigma_{k,i}}, \qquad
        \hat\mu = \mathrm{median}(r), \quad
        \hat\sigma = 1.4826\;\mathrm{median}\,|r - \hat\mu|

    Parameters
    ----------
    scale : {"fit", "trailing", "none"}
        ``"fit"``: :math:`\hat\mu, \hat\sigma` from the data given to
        :meth:`fit`.  ``"trailing"``: from the samples with (valid-sample)
        indices :math:`[b_k - W, b_k)` where
        :math:`b_k = \lfloor (k - G) / F \rfloor F` (``W = window``,
        ``G = guard``, ``F = refresh``): a causal window that ends between
        ``G + 1`` and ``G + F`` samples before sample ``k`` and is
        re-estimated every ``F`` samples.  The guard keeps a fresh fault out
        of its own scale, and the median/MAD stays at its healthy value until
        about half of the window is faulty, so a persistent fault inflates the
        scale only from about ``G + W/2`` samples after its onset.  Samples
        with ``b_k < W`` (the first ``W + G`` or so) have no estimate: their
        ``z`` is NaN (a missing sample for the detector); so is ``z`` for a
        window whose MAD is zero.  ``"none"``: ``z = r``.
    window : int
        ``W``, samples in the trailing window.
    guard : int
        ``G``, samples between the newest sample of the window and ``k``.
    refresh : int
        ``F``, samples between re-estimates of the trailing window (the
        median of ``W`` samples costs ``O(W)``; re-estimating every sample
        would dominate the cost of every detector).

    Notes
    -----
    Rows with any NaN (lost samples) are skipped: they give NaN rows and do
    not enter any window, so ``W``, ``G`` and ``F`` count valid samples.
    :meth:`transform` (vectorised) equals :meth:`reset` followed by
    :meth:`update` on every row, bit for bit.
    """

    def __init__(
        self, scale: str = "fit", *, window: int = 500, guard: int = 100, refresh: int = 25
    ) -> None:
        if not isinstance(scale, str) or scale not in SCALES:
            raise ParameterError(
                f"scale must be one of {', '.join(repr(s) for s in SCALES)}; found {scale!r}"
            )
        self.scale = scale
        self.window = check_int("scale_window", window, 2)
        self.guard = check_int("scale_guard", guard, 0)
        self.refresh = check_int("scale_refresh", refresh, 1)
        self.loc_: NDArray[np.float64] | None = None
        self.scale_: NDArray[np.float64] | None = None

    def fit(self, R: NDArray[np.float64]) -> Standardizer:
        """Estimate the healthy location and scale (``loc_``, ``scale_``) from ``R``.

        Parameters
        ----------
        R : ndarray, shape (n_samples, n_residuals)
            Healthy residuals; rows with NaN are ignored.

        Returns
        -------
        Standardizer
            ``self``.
        """
        X = R[valid_rows(R)]
        if X.shape[0] < 2:
            raise ParameterError(
                f"R must hold at least 2 samples without NaN to estimate the residual scale; "
                f"found {X.shape[0]}"
            )
        loc, sig = _median_mad(X.T)
        if self.scale == "fit" and np.any(sig <= 0.0):
            bad = ", ".join(str(i) for i in np.flatnonzero(sig <= 0.0))
            raise ParameterError(
                f"Residual column(s) {bad} of R have zero spread (MAD = 0) in the fit data; "
                "expected a noisy healthy residual"
            )
        self.loc_, self.scale_ = loc, sig
        self.n_residuals_ = R.shape[1]
        self.reset()
        return self

    # ------------------------------------------------------------------ batch
    def transform(self, R: NDArray[np.float64]) -> NDArray[np.float64]:
        """Standardise a whole record (vectorised); NaN rows for missing or unscaled samples.

        Parameters
        ----------
        R : ndarray, shape (n_samples, n_residuals)
            Residuals (NaN rows allowed).

        Returns
        -------
        ndarray, shape (n_samples, n_residuals)
            Standardised residuals.
        """
        if self.scale == "none":
            return np.array(R, dtype=float)
        assert self.loc_ is not None and self.scale_ is not None
        if self.scale == "fit":
            return np.asarray((R - self.loc_) / self.scale_, dtype=float)
        valid = valid_rows(R)
        out = np.full(R.shape, np.nan)
        out[valid] = self._trailing(np.ascontiguousarray(R[valid]))
        return out

    def _trailing(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        """Trailing standardisation of a record without NaN rows."""
        n, p = X.shape
        W, G, F = self.window, self.guard, self.refresh
        Z = np.full((n, p), np.nan)
        b = ((np.arange(n) - G) // F) * F  # end (exclusive) of the window of sample k
        ok = b >= W
        if not ok.any():
            return Z
        ends = np.unique(b[ok])
        V = sliding_window_view(X, W, axis=0)  # V[s] = X[s:s+W].T, shape (p, W)
        med = np.empty((ends.size, p))
        sig = np.empty((ends.size, p))
        step = max(1, _CHUNK_VALUES // (p * W))
        for i0 in range(0, ends.size, step):
            sl = slice(i0, i0 + step)
            med[sl], sig[sl] = _median_mad(V[ends[sl] - W])
        pos = np.searchsorted(ends, b[ok])
        with np.errstate(divide="ignore", invalid="ignore"):
            z = (X[ok] - med[pos]) / sig[pos]
        z[(sig[pos] <= 0.0).any(axis=1)] = np.nan
        Z[ok] = z
        return Z

    # -------------------------------------------------------------- streaming
    def reset(self) -> Standardizer:
        """Clear the streaming state (the trailing window).

        Returns
        -------
        Standardizer
            ``self``.
        """
        p = getattr(self, "n_residuals_", 1)
        self._size = self.window + self.guard + self.refresh
        self._buf = np.zeros((self._size, p))
        self._count = 0
        self._end = -1
        self._med = np.full(p, np.nan)
        self._sig = np.full(p, np.nan)
        return self

    def update(self, r: NDArray[np.float64]) -> NDArray[np.float64]:
        """Standardise one sample ``(n_residuals,)``; NaN if lost or not yet scaled.

        Parameters
        ----------
        r : ndarray, shape (n_residuals,)
            One residual sample.

        Returns
        -------
        ndarray, shape (n_residuals,)
            The standardised sample.
        """
        if np.isnan(r).any():
            return np.full(r.shape, np.nan)
        if self.scale == "none":
            return np.array(r, dtype=float)
        assert self.loc_ is not None and self.scale_ is not None
        if self.scale == "fit":
            return np.asarray((r - self.loc_) / self.scale_, dtype=float)
        k = self._count
        self._buf[k % self._size] = r
        self._count += 1
        W, G, F = self.window, self.guard, self.refresh
        b = ((k - G) // F) * F
        if b < W:
            return np.full(r.shape, np.nan)
        if b != self._end:
            # The ring buffer holds samples k - size + 1 .. k; the window b - W .. b - 1
            # lies inside because k - b <= G + F - 1.
            rows = np.arange(b - W, b) % self._size
            self._med, self._sig = _median_mad(self._buf[rows].T)
            self._end = b
        if np.any(self._sig <= 0.0):
            return np.full(r.shape, np.nan)
        return np.asarray((r - self._med) / self._sig, dtype=float)


# ------------------------------------------------------------------------ detectors
class StatisticState(Protocol):
    """Streaming state of a statistic: one standardised sample in, one score out."""

    def update(self, z: NDArray[np.float64]) -> float:  # pragma: no cover
        """Process one standardised sample; return the score."""
        ...


class Detector(BaseEstimator):
    """Base class of the detectors (pyod's semantics, scikit-learn's estimator contract).

    Subclasses store their arguments in ``__init__`` (keyword-only, including
    ``false_alarm_rate``, ``scale``, ``scale_window``, ``scale_guard`` and
    ``scale_refresh``) and implement the statistic: ``_batch_scores``
    (vectorised), ``_new_state`` (streaming) and, optionally,
    ``_check_params``, ``_fit_statistic`` and ``_fixed_threshold``.  The
    pipeline (missing samples, standardisation, calibration) is described in
    :mod:`fdi.decision.base`.

    Attributes
    ----------
    threshold_ : float
        Alarm threshold on the score: ``predict`` is ``decision_function > threshold_``.
    n_residuals_ : int
        Number of residual columns seen in ``fit``.
    scaler_ : Standardizer
        The fitted standardisation.
    n_calibration_ : int
        Number of healthy scores the threshold was calibrated on.
    score_ : float
        Score of the last :meth:`update` step.
    alarm_ : int
        Alarm (0/1) of the last :meth:`update` step.
    """

    false_alarm_rate: float
    scale: str
    scale_window: int
    scale_guard: int
    scale_refresh: int

    threshold_: float
    n_residuals_: int
    scaler_: Standardizer

    # ------------------------------------------------------------- subclass hooks
    def _check_params(self) -> None:
        """Validate the class's own arguments (called by ``fit``)."""

    def _fit_statistic(self, Z: NDArray[np.float64]) -> None:
        """Learn what the statistic needs from healthy standardised samples (no NaN)."""

    def _batch_scores(self, Z: NDArray[np.float64]) -> NDArray[np.float64]:
        """Scores of a sequence of standardised samples without NaN (NaN = no score yet)."""
        raise NotImplementedError

    def _new_state(self) -> StatisticState:
        """Return a fresh streaming state of the statistic."""
        raise NotImplementedError

    def _fixed_threshold(self) -> float | None:
        """Return the user-given threshold, or None to calibrate one."""
        return None

    def _calibrate(self, scores: NDArray[np.float64], far: float) -> float:
        """Threshold from healthy scores: the empirical ``1 - far`` quantile."""
        return empirical_threshold(scores, far)

    # ------------------------------------------------------------------- public
    def fit(self, R: Any, y: Any = None) -> Self:
        """Calibrate ``threshold_`` on healthy residuals.

        Parameters
        ----------
        R : array_like, shape (n_samples, n_residuals)
            Healthy residuals in time order (NaN rows are lost samples).
        y : None
            Ignored; present for scikit-learn's API.

        Returns
        -------
        Self
            ``self``.
        """
        far = check_false_alarm_rate(self.false_alarm_rate)
        R = as_residuals("R", R)
        self._check_params()
        self.scaler_ = Standardizer(
            self.scale,
            window=self.scale_window,
            guard=self.scale_guard,
            refresh=self.scale_refresh,
        ).fit(R)
        self.n_residuals_ = R.shape[1]
        Z = self.scaler_.transform(R)
        Zv = Z[valid_rows(Z)]
        if Zv.shape[0] == 0:
            raise ParameterError(
                "R has no sample with a scale estimate (all rows NaN or inside the warm-up of "
                f"scale='trailing', {self.scale_window + self.scale_guard} samples); "
                f"found {R.shape[0]} rows"
            )
        self._fit_statistic(Zv)
        scores = self._batch_scores(Zv)
        fixed = self._fixed_threshold()
        finite = scores[np.isfinite(scores)]
        self.n_calibration_ = int(finite.size)
        self.threshold_ = float(fixed) if fixed is not None else self._calibrate(finite, far)
        self.reset()
        return self

    def decision_function(self, R: Any) -> NDArray[np.float64]:
        """Score of every sample of a record, higher = more faulty.

        Each call treats ``R`` as one record from its start: the result equals
        :meth:`reset` followed by :meth:`update` on every row.

        Parameters
        ----------
        R : array_like, shape (n_samples, n_residuals)
            Residuals in time order (NaN rows are lost samples).

        Returns
        -------
        ndarray, shape (n_samples,)
            The scores.
        """
        check_is_fitted(self, "threshold_")
        R = as_residuals("R", R, self.n_residuals_)
        Z = self.scaler_.transform(R)
        valid = valid_rows(Z)
        out = np.full(R.shape[0], np.nan)
        if valid.any():
            out[valid] = self._batch_scores(np.ascontiguousarray(Z[valid]))
        return _hold(out)

    def predict(self, R: Any) -> NDArray[np.int_]:
        """Alarm of every sample, ``1`` where the score exceeds ``threshold_``.

        Parameters
        ----------
        R : array_like, shape (n_samples, n_residuals)
            Residuals in time order.

        Returns
        -------
        ndarray of int, shape (n_samples,)
            ``0`` nominal, ``1`` alarm.
        """
        return (self.decision_function(R) > self.threshold_).astype(int)

    def reset(self) -> Self:
        """Clear the streaming state (start of a new record).

        Returns
        -------
        Self
            ``self``.
        """
        check_is_fitted(self, "threshold_")
        self.scaler_.reset()
        self._state = self._new_state()
        self.score_ = 0.0
        self.alarm_ = 0
        return self

    def update(self, r: Any) -> float:
        """Process one residual sample; return its score and set ``alarm_``.

        Parameters
        ----------
        r : array_like, shape (n_residuals,)
            One residual sample (NaN: a lost sample, which repeats the last score).

        Returns
        -------
        float
            The score (also in ``score_``); ``alarm_`` is ``int(score > threshold_)``.
        """
        check_is_fitted(self, "threshold_")
        r = np.asarray(r, dtype=float).reshape(-1)
        if r.shape != (self.n_residuals_,):
            raise ShapeError(
                f"Incompatible dimensions of r; expected ({self.n_residuals_},) "
                f"but found {r.shape}"
            )
        if np.isinf(r).any():
            raise ParameterError("r must not contain inf (NaN marks a lost sample); found inf")
        z = self.scaler_.update(r)
        if not np.isnan(z).any():
            s = self._state.update(z)
            if math.isfinite(s):
                self.score_ = float(s)
        self.alarm_ = int(self.score_ > self.threshold_)
        return self.score_


def empirical_threshold(scores: NDArray[np.float64], far: float) -> float:
    r"""Return the empirical :math:`(1 - \alpha)` quantile of healthy scores (sample size checked).

    Parameters
    ----------
    scores : ndarray, shape (n,)
        Finite healthy scores.
    far : float
        Target per-sample false-alarm rate :math:`\alpha`.

    Returns
    -------
    float
        The threshold: a fraction :math:`\approx \alpha` of ``scores`` lies above it.
    """
    n = int(scores.size)
    need = math.ceil(MIN_EXCEEDANCES / far)
    if n < need:
        raise ParameterError(
            f"Calibrating threshold_ for false_alarm_rate={far:g} needs at least {need} "
            f"healthy scored samples ({MIN_EXCEEDANCES} expected exceedances); found {n}"
        )
    return float(np.quantile(scores, 1.0 - far))


def _windowed(x: NDArray[np.float64], window: int) -> NDArray[np.float64]:
    """Trailing windows of ``x`` along axis 0 with zero padding: ``out[k] = x[k-window+1:k+1]``.

    Parameters
    ----------
    x : ndarray, shape (n, ...)
        Signal.
    window : int
        Window length.

    Returns
    -------
    ndarray, shape (n, ..., window)
        A read-only strided view of the padded signal.
    """
    pad = np.zeros((window - 1, *x.shape[1:]), dtype=x.dtype)
    return sliding_window_view(np.concatenate([pad, x]), window, axis=0)
