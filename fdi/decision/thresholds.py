r"""Threshold tests on the residual norm: the seed paper's eqs. (6)-(8) and an adaptive threshold.

The evaluation function of the seed paper is the Euclidean norm of the
residual vector, eqs. (6)-(7),

.. math::

    J(t) = \lVert r(t) \rVert = \sqrt{r(t)^\top r(t)},

and the decision rule, eq. (8), declares a fault when :math:`J(t) > \gamma`.
Here ``r`` is the standardised residual (see :mod:`fdi.decision.base`), so
that channels in amperes and in rad/s weigh alike.  These are memoryless
tests (Basseville & Nikiforov 1993, §2.1.1, limit checking): they react to
one large sample and need a large change to detect it quickly, which is what
the sequential tests (:mod:`fdi.decision.cusum`, :mod:`fdi.decision.glr`)
improve on.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from fdi._validation import check_int
from fdi.decision.base import Detector, StatisticState, _check_positive_or_none

__all__ = ["AdaptiveThreshold", "ThresholdDetector"]

# Output samples per block of the cumulative-sum path (bounds the rounding growth of cumsum).
_BLOCK = 1 << 16


def _norm(Z: NDArray[np.float64]) -> NDArray[np.float64]:
    """Row norms, written out so the batch and streaming paths do the same arithmetic."""
    return np.asarray(np.sqrt(np.sum(Z * Z, axis=-1)), dtype=float)


class _NormState:
    def update(self, z: NDArray[np.float64]) -> float:
        return float(_norm(z))


class ThresholdDetector(Detector):
    r"""Fixed threshold on the residual norm, eqs. (6)-(8) of the seed paper.

    .. math::

        J(t) = \lVert z(t) \rVert_2, \qquad \text{alarm} \iff J(t) > \gamma

    with :math:`z` the standardised residual.  ``threshold_`` is ``gamma`` if
    given, else the :math:`(1 - \alpha)` quantile of :math:`J` on the healthy
    fit data (the per-sample false-alarm rate :math:`\alpha` of eq. (8)).

    Parameters
    ----------
    false_alarm_rate : float
        Target per-sample false-alarm rate, in (0, 0.5).
    gamma : float, optional
        Fixed threshold on :math:`J` (in standardised units; raw units with
        ``scale="none"``).  Default: calibrated.
    scale : {"fit", "trailing", "none"}
        Standardisation of each residual channel (:class:`~fdi.decision.base.Standardizer`).
    scale_window, scale_guard, scale_refresh : int
        Window, guard and refresh interval of ``scale="trailing"``.

    Attributes
    ----------
    threshold_ : float
        The threshold :math:`\gamma` in use.
    """

    def __init__(
        self,
        *,
        false_alarm_rate: float = 1e-3,
        gamma: float | None = None,
        scale: str = "fit",
        scale_window: int = 500,
        scale_guard: int = 100,
        scale_refresh: int = 25,
    ) -> None:
        self.false_alarm_rate = false_alarm_rate
        self.gamma = gamma
        self.scale = scale
        self.scale_window = scale_window
        self.scale_guard = scale_guard
        self.scale_refresh = scale_refresh

    def _check_params(self) -> None:
        _check_positive_or_none("gamma", self.gamma)

    def _fixed_threshold(self) -> float | None:
        return _check_positive_or_none("gamma", self.gamma)

    def _batch_scores(self, Z: NDArray[np.float64]) -> NDArray[np.float64]:
        return _norm(Z)

    def _new_state(self) -> StatisticState:
        return _NormState()


def _trailing_mean_std(
    J: NDArray[np.float64], window: int, guard: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Mean and std (ddof 0) of ``J[k-guard-window : k-guard]`` for every ``k`` (NaN before).

    Cumulative sums per block of outputs, shifted by the block mean: the
    difference of two cumulative sums then cancels only block-sized partial
    sums of centred values, so rounding does not grow with the record length.
    """
    n = J.size
    mean = np.full(n, np.nan)
    std = np.full(n, np.nan)
    W, G = window, guard
    for a in range(W + G, n, _BLOCK):
        b = min(n, a + _BLOCK)
        seg = J[a - G - W : b - G]
        c = float(seg.mean())
        S1 = np.concatenate([[0.0], np.cumsum(seg - c)])
        S2 = np.concatenate([[0.0], np.cumsum((seg - c) ** 2)])
        m1 = (S1[W : W + b - a] - S1[: b - a]) / W
        m2 = (S2[W : W + b - a] - S2[: b - a]) / W
        mean[a:b] = m1 + c
        std[a:b] = np.sqrt(np.maximum(m2 - m1 * m1, 0.0))
    return mean, std


class _AdaptiveState:
    def __init__(self, window: int, guard: int) -> None:
        self.window, self.guard = window, guard
        self.size = window + guard
        self.buf = np.zeros(self.size)
        self.count = 0

    def update(self, z: NDArray[np.float64]) -> float:
        J = float(_norm(z))
        k = self.count
        out = math.nan
        if k >= self.size:
            # Buffer holds J of samples k - size .. k - 1; the window is the oldest `window`.
            rows = np.arange(k - self.size, k - self.guard) % self.size
            w = self.buf[rows]
            mu = float(w.mean())
            sd = float(np.sqrt(max(float(np.mean((w - mu) ** 2)), 0.0)))
            if sd > 0.0:
                out = (J - mu) / sd
        self.buf[k % self.size] = J
        self.count += 1
        return out


class AdaptiveThreshold(Detector):
    r"""Threshold that moves with the trailing statistics of the residual norm.

    An adaptive form of eq. (8) of the seed paper: with :math:`J(t) = \lVert
    z(t) \rVert` (eqs. 6-7) and :math:`\mu_J(t), \sigma_J(t)` the mean and
    standard deviation of :math:`J` over the trailing window of samples
    :math:`[t - G - W, t - G)`,

    .. math::

        \text{alarm} \iff J(t) > \mu_J(t) + \kappa\, \sigma_J(t)
        \iff s(t) = \frac{J(t) - \mu_J(t)}{\sigma_J(t)} > \kappa .

    The score is :math:`s(t)`; ``threshold_`` is :math:`\kappa`, given as
    ``k`` or calibrated as the :math:`(1 - \alpha)` quantile of :math:`s` on
    the healthy fit data (which accounts for the estimation noise of
    :math:`\mu_J, \sigma_J` from ``window`` samples).  The first
    ``window + guard`` samples of a record have no score (they score 0, the
    missing-sample rule of :mod:`fdi.decision.base`).  The guard ``G`` keeps
    a fresh fault out of its own threshold for ``G`` samples; a persistent
    fault raises :math:`\mu_J` afterwards, so alarms of a step fault fade
    after about ``guard + window / 2`` samples: this detector flags changes,
    not levels.

    Parameters
    ----------
    false_alarm_rate : float
        Target per-sample false-alarm rate, in (0, 0.5).
    k : float, optional
        Fixed :math:`\kappa` (default: calibrated).
    window : int
        ``W``, samples of :math:`J` in the trailing window.
    guard : int
        ``G``, samples between the window and the current sample.
    scale : {"fit", "trailing", "none"}
        Standardisation of each residual channel.
    scale_window, scale_guard, scale_refresh : int
        Window, guard and refresh interval of ``scale="trailing"``.
    """

    def __init__(
        self,
        *,
        false_alarm_rate: float = 1e-3,
        k: float | None = None,
        window: int = 200,
        guard: int = 50,
        scale: str = "fit",
        scale_window: int = 500,
        scale_guard: int = 100,
        scale_refresh: int = 25,
    ) -> None:
        self.false_alarm_rate = false_alarm_rate
        self.k = k
        self.window = window
        self.guard = guard
        self.scale = scale
        self.scale_window = scale_window
        self.scale_guard = scale_guard
        self.scale_refresh = scale_refresh

    def _check_params(self) -> None:
        _check_positive_or_none("k", self.k)
        check_int("window", self.window, 2)
        check_int("guard", self.guard, 0)

    def _fixed_threshold(self) -> float | None:
        return _check_positive_or_none("k", self.k)

    def _batch_scores(self, Z: NDArray[np.float64]) -> NDArray[np.float64]:
        J = _norm(Z)
        mu, sd = _trailing_mean_std(J, int(self.window), int(self.guard))
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (J - mu) / sd
        s[~(sd > 0.0)] = np.nan
        return np.asarray(s, dtype=float)

    def _new_state(self) -> StatisticState:
        return _AdaptiveState(int(self.window), int(self.guard))
