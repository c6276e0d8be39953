r"""Chi-square test of the normalised innovations squared (NIS).

For a residual (innovation) :math:`e_k \in \mathbb R^q` that is zero-mean
Gaussian and white with covariance :math:`S` when healthy,

.. math::

    \epsilon_k = e_k^\top S^{-1} e_k \sim \chi^2_q, \qquad
    \bar\epsilon_k = \sum_{i=k-M+1}^{k} \epsilon_i \sim \chi^2_{M q}

(Bar-Shalom, Li & Kirubarajan 2001, §5.4, the NIS and its moving sum;
Gustafsson 2000, ch. 3 for the :math:`\chi^2` test of a residual).  The
threshold for a per-sample false-alarm rate :math:`\alpha` is the
:math:`\chi^2` quantile :math:`F^{-1}_{\chi^2_{Mq}}(1 - \alpha)`.  The
moving sum trades a delay of up to ``window`` samples for the power to see
changes that are small against the noise of one sample.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import solve_triangular
from scipy.stats import chi2

from fdi._validation import check_int
from fdi.decision.base import Detector, StatisticState, empirical_threshold
from fdi.exceptions import ParameterError, ShapeError

__all__ = ["ChiSquareTest"]

CALIBRATIONS = ("analytic", "empirical")

# Output samples per block of the moving sum (the cumulative sum restarts every block).
_BLOCK = 1 << 16


def _nis(L: NDArray[np.float64], Z: NDArray[np.float64]) -> NDArray[np.float64]:
    """``z^T S^-1 z`` per row with ``S = L L^T``.

    A triangular solve with the Cholesky factor instead of an explicit
    inverse: ``S^-1`` is never formed, so the result is a sum of squares
    (never negative) and keeps its accuracy when ``S`` is ill-conditioned.
    """
    w = solve_triangular(L, np.atleast_2d(Z).T, lower=True, check_finite=False)
    return np.asarray(np.sum(w * w, axis=0), dtype=float)


def _moving_sum(q: NDArray[np.float64], window: int) -> NDArray[np.float64]:
    """``sum(q[k-window+1 : k+1])`` for every ``k`` (NaN for ``k < window - 1``)."""
    if window == 1:
        return q
    n = q.size
    out = np.full(n, np.nan)
    W = window
    for a in range(W - 1, n, _BLOCK):
        b = min(n, a + _BLOCK)
        S = np.concatenate([[0.0], np.cumsum(q[a - W + 1 : b])])
        out[a:b] = S[W:] - S[: b - a]
    return out


class _ChiState:
    def __init__(self, L: NDArray[np.float64], window: int) -> None:
        self.L = L
        self.window = window
        self.buf = np.zeros(window)
        self.count = 0

    def update(self, z: NDArray[np.float64]) -> float:
        q = float(_nis(self.L, z[None, :])[0])
        if self.window == 1:
            return q
        self.buf[self.count % self.window] = q
        self.count += 1
        if self.count < self.window:
            return math.nan
        return float(self.buf.sum())


class ChiSquareTest(Detector):
    r"""Chi-square (NIS) test, optionally summed over a moving window.

    .. math::

        s_k = \sum_{i=k-M+1}^{k} z_i^\top S^{-1} z_i, \qquad
        \text{alarm} \iff s_k > F^{-1}_{\chi^2_{Mq}}(1 - \alpha)

    with :math:`z` the residual after the ``scale`` standardisation,
    :math:`q` = ``n_residuals`` and :math:`M` = ``window``.  The first
    ``window - 1`` samples of a record have no score (they score 0: the
    missing-sample rule of :mod:`fdi.decision.base`).

    Parameters
    ----------
    false_alarm_rate : float
        Target per-sample false-alarm rate :math:`\alpha`, in (0, 0.5).
    S : array_like, shape (n_residuals, n_residuals), optional
        Covariance of :math:`z`, that is of the residuals *after*
        standardisation.  ``None`` (default): estimated in ``fit`` as the
        sample covariance of the standardised healthy residuals (with
        ``scale="fit"`` or ``"trailing"`` about their correlation matrix,
        unit diagonal), which accounts for residual channels that are
        correlated.  The textbook NIS of a Kalman filter is ``S`` = its
        innovation covariance with ``scale="none"``; with a standardising
        ``scale``, ``S = np.eye(q)`` assumes the channels uncorrelated.
    window : int
        :math:`M`, samples in the moving sum (1: the per-sample NIS).
    calibrate : {"analytic", "empirical"}
        ``"analytic"``: ``threshold_`` is the :math:`\chi^2_{Mq}` quantile
        (exact for white Gaussian residuals with covariance ``S``).
        ``"empirical"``: the :math:`(1 - \alpha)` quantile of the score on
        the healthy fit data (for residuals that are not white or not
        Gaussian; needs :data:`~fdi.decision.base.MIN_EXCEEDANCES`
        :math:`/\alpha` samples).
    scale : {"fit", "trailing", "none"}
        Standardisation of each residual channel.
    scale_window, scale_guard, scale_refresh : int
        Window, guard and refresh interval of ``scale="trailing"``.

    Attributes
    ----------
    S_ : ndarray, shape (n_residuals, n_residuals)
        The covariance in use.
    dof_ : int
        Degrees of freedom :math:`M q`.
    threshold_analytic_ : float
        ``scipy.stats.chi2.ppf(1 - false_alarm_rate, dof_)``.
    threshold_ : float
        The threshold in use.
    """

    def __init__(
        self,
        *,
        false_alarm_rate: float = 1e-3,
        S: NDArray[np.float64] | None = None,
        window: int = 1,
        calibrate: str = "analytic",
        scale: str = "fit",
        scale_window: int = 500,
        scale_guard: int = 100,
        scale_refresh: int = 25,
    ) -> None:
        self.false_alarm_rate = false_alarm_rate
        self.S = S
        self.window = window
        self.calibrate = calibrate
        self.scale = scale
        self.scale_window = scale_window
        self.scale_guard = scale_guard
        self.scale_refresh = scale_refresh

    def _check_params(self) -> None:
        check_int("window", self.window, 1)
        if not isinstance(self.calibrate, str) or self.calibrate not in CALIBRATIONS:
            raise ParameterError(
                f"calibrate must be one of {', '.join(repr(c) for c in CALIBRATIONS)}; "
                f"found {self.calibrate!r}"
            )

    def _fit_statistic(self, Z: NDArray[np.float64]) -> None:
        q = self.n_residuals_
        if self.S is None:
            if Z.shape[0] < q + 1:
                raise ParameterError(
                    f"Estimating S needs at least {q + 1} healthy samples; found {Z.shape[0]}"
                )
            S = np.atleast_2d(np.cov(Z, rowvar=False))
        else:
            S = np.asarray(self.S, dtype=float)
            if S.shape != (q, q):
                raise ShapeError(
                    f"Incompatible dimensions of S; expected ({q}, {q}) but found {S.shape}"
                )
            if not np.all(np.isfinite(S)) or not np.allclose(S, S.T, rtol=1e-10, atol=0.0):
                raise ParameterError("S must be a finite symmetric matrix; found one that is not")
        try:
            L = np.linalg.cholesky(S)
        except np.linalg.LinAlgError:
            raise ParameterError(
                "S must be positive definite; found a matrix with a non-positive eigenvalue "
                f"(smallest {float(np.linalg.eigvalsh(S).min()):.3g})"
            ) from None
        self.S_ = S
        self._L = np.asarray(L, dtype=float)
        self.dof_ = int(self.window) * q

    def _calibrate(self, scores: NDArray[np.float64], far: float) -> float:
        self.threshold_analytic_ = float(chi2.ppf(1.0 - far, self.dof_))
        if self.calibrate == "analytic":
            return self.threshold_analytic_
        return empirical_threshold(scores, far)

    def _batch_scores(self, Z: NDArray[np.float64]) -> NDArray[np.float64]:
        return _moving_sum(_nis(self._L, Z), int(self.window))

    def _new_state(self) -> StatisticState:
        return _ChiState(self._L, int(self.window))
