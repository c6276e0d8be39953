r"""Window-limited GLR test for a mean step of unknown size (Basseville & Nikiforov 1993, §2.4).

For a standardised residual channel :math:`z_i \sim \mathcal N(\mu, 1)`, the
hypotheses are :math:`\mu = 0` for all :math:`i` against
:math:`\mu = \nu \ne 0` for :math:`i \ge j` (unknown onset :math:`j`,
unknown size :math:`\nu`).  The log-likelihood ratio of the samples
:math:`j..k` is

.. math::

    \ln \Lambda_j^k(\nu) = \sum_{i=j}^{k} \Bigl(\nu z_i - \frac{\nu^2}{2}\Bigr)
    = \nu S_j^k - \frac{\nu^2}{2} (k - j + 1), \qquad S_j^k = \sum_{i=j}^{k} z_i ,

maximised over :math:`\nu` at the sample mean :math:`\hat\nu = S_j^k / (k-j+1)`:

.. math::

    \max_\nu \ln \Lambda_j^k(\nu) = \frac{(S_j^k)^2}{2 (k - j + 1)} .

The GLR statistic maximises over the onset as well; limiting the onset to
the last :math:`M` samples (window-limited GLR, Willsky & Jones 1976;
Basseville & Nikiforov 1993, §2.4.3; Gustafsson 2000, ch. 3) bounds the
cost per sample:

.. math::

    g_k = \max_{k - M + 1 \le j \le k} \frac{(S_j^k)^2}{2 (k - j + 1)} .

Under the healthy hypothesis each term is half a :math:`\chi^2_1` variable;
a change of size :math:`\nu` makes the term grow as
:math:`\approx \nu^2 (k - j + 1)/2`, so the delay to cross :math:`h` is
about :math:`2h/\nu^2` samples, and ``window`` should exceed that for the
smallest change of interest.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from fdi._validation import check_int
from fdi.decision.base import Detector, StatisticState, _check_positive_or_none

__all__ = ["GLR", "window_glr"]

# Output samples per block: the cumulative sums restart every block.
_BLOCK = 1 << 15


def window_glr(Z: NDArray[np.float64], window: int) -> NDArray[np.float64]:
    r"""Window-limited GLR statistic of every channel, vectorised by cumulative sums.

    .. math::

        g_{k,c} = \max_{1 \le m \le \min(M, k+1)} \frac{(S_{k,c} - S_{k-m,c})^2}{2m},
        \qquad S_{k,c} = \sum_{i \le k} z_{i,c},\; S_{-1,c} = 0

    Parameters
    ----------
    Z : ndarray, shape (n_samples, n_channels)
        Standardised residuals.
    window : int
        :math:`M`, the largest number of samples since the candidate onset.

    Returns
    -------
    ndarray, shape (n_samples, n_channels)
        The statistic.
    """
    Z = np.asarray(Z, dtype=float)
    n = Z.shape[0]
    M = int(window)
    out = np.empty_like(Z)
    for a in range(0, n, _BLOCK):
        b = min(n, a + _BLOCK)
        lo = max(0, a - M)
        # S[i] = sum of Z[lo : lo + i]; the differences below only span <= M samples.
        S = np.concatenate([np.zeros((1, Z.shape[1])), np.cumsum(Z[lo:b], axis=0)])
        end = S[a - lo + 1 : b - lo + 1]  # S at k + 1 for k in a..b-1
        best = np.zeros((b - a, Z.shape[1]))
        for m in range(1, M + 1):
            start = a - lo + 1 - m  # index of S at k + 1 - m for the first k of the block
            if start + (b - a) <= 0:
                break
            first = max(0, -start)  # rows k < m - 1 have fewer than m samples
            d = end[first:] - S[start + first : start + (b - a)]
            np.maximum(best[first:], d * d / (2.0 * m), out=best[first:])
        out[a:b] = best
    return out


class _GLRState:
    def __init__(self, n: int, window: int) -> None:
        self.window = window
        self.buf = np.zeros((window, n))
        self.count = 0
        self.m = np.arange(1, window + 1, dtype=float)[:, None]

    def update(self, z: NDArray[np.float64]) -> float:
        self.buf[self.count % self.window] = z
        self.count += 1
        k = min(self.count, self.window)
        # Newest first: rows (count-1), (count-2), ... so S[m-1] is the sum of the last m.
        rows = (self.count - 1 - np.arange(k)) % self.window
        S = np.cumsum(self.buf[rows], axis=0)
        return float((S * S / (2.0 * self.m[:k])).max())


class GLR(Detector):
    r"""Window-limited GLR for a mean step of unknown size, per channel; score = the largest.

    .. math::

        s_k = \max_c \max_{k - M + 1 \le j \le k} \frac{(S_{j,c}^k)^2}{2 (k-j+1)},
        \qquad \text{alarm} \iff s_k > h

    (derivation in :mod:`fdi.decision.glr`).  Unlike the CUSUM it needs no
    assumed change size, at a cost of ``O(window)`` per sample and channel.
    ``threshold_`` is ``h`` if given, else the empirical :math:`(1 - \alpha)`
    quantile of :math:`s_k` on the healthy fit data (per-sample rate; the
    samples are dependent, as for :class:`~fdi.decision.cusum.CUSUM`).

    Parameters
    ----------
    false_alarm_rate : float
        Target per-sample false-alarm rate, in (0, 0.5).
    window : int
        :math:`M`, candidate onsets in the last ``window`` samples.
    h : float, optional
        Fixed threshold (default: calibrated).
    scale : {"fit", "trailing", "none"}
        Standardisation of each residual channel.
    scale_window, scale_guard, scale_refresh : int
        Window, guard and refresh interval of ``scale="trailing"``.
    """

    def __init__(
        self,
        *,
        false_alarm_rate: float = 1e-3,
        window: int = 100,
        h: float | None = None,
        scale: str = "fit",
        scale_window: int = 500,
        scale_guard: int = 100,
        scale_refresh: int = 25,
    ) -> None:
        self.false_alarm_rate = false_alarm_rate
        self.window = window
        self.h = h
        self.scale = scale
        self.scale_window = scale_window
        self.scale_guard = scale_guard
        self.scale_refresh = scale_refresh

    def _check_params(self) -> None:
        check_int("window", self.window, 1)
        _check_positive_or_none("h", self.h)

    def _fixed_threshold(self) -> float | None:
        return _check_positive_or_none("h", self.h)

    def _batch_scores(self, Z: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray(window_glr(Z, int(self.window)).max(axis=1), dtype=float)

    def _new_state(self) -> StatisticState:
        return _GLRState(self.n_residuals_, int(self.window))
