r"""Alarm confirmation: k-out-of-n voting, a minimum hold, and a detector calibrated through them.

Raw alarms :math:`a_t \in \{0, 1\}` of a detector are confirmed by

* :func:`k_of_n`: :math:`c_t = 1` when at least :math:`k` of the last
  :math:`n` raw alarms :math:`a_{t-n+1}, \dots, a_t` are set (it adds
  :math:`k - 1` samples of delay to a persistent alarm and suppresses
  isolated false alarms);
* :func:`min_hold`: :math:`c_t = \max(a_{t-s+1}, \dots, a_t)`, every raw
  alarm keeps the output on for :math:`s` samples (an off-delay, ISA-18.2),
  so a confirmed alarm lasts at least :math:`s` samples and no alarm is
  shortened.

Samples before the start of a record count as no alarm.  Both functions are
vectorised; :class:`KOfN` and :class:`MinHold` are their streaming
counterparts.  :class:`Confirmed` wraps a detector and calibrates the
threshold of the *confirmed* alarms.
"""

from __future__ import annotations

from typing import Any, Self

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import maximum_filter1d
from sklearn.base import clone
from sklearn.utils.validation import check_is_fitted

from fdi._validation import as_residuals, check_int
from fdi.decision.base import (
    Detector,
    _hold,
    _windowed,
    check_false_alarm_rate,
    empirical_threshold,
)
from fdi.exceptions import ParameterError, ShapeError

__all__ = ["Confirmed", "KOfN", "MinHold", "k_of_n", "min_hold"]

# Values materialised at once by the sliding order statistic.
_CHUNK_VALUES = 1 << 22


def _check_k_n(k: Any, n: Any) -> tuple[int, int]:
    n = check_int("n", n, 1)
    k = check_int("k", k, 1)
    if k > n:
        raise ParameterError(f"k must satisfy 1 <= k <= n = {n}; found k={k}")
    return k, n


def _as_alarms(alarms: Any) -> NDArray[np.int_]:
    a = np.asarray(alarms)
    if a.ndim != 1:
        raise ShapeError(
            f"Incompatible dimensions of alarms; expected (n_samples,) but found {a.shape}"
        )
    if a.size and not np.all((a == 0) | (a == 1)):
        bad = a[~((a == 0) | (a == 1))][0].item()
        raise ParameterError(f"alarms must hold only 0 and 1; found {bad!r}")
    return a.astype(int)


def _causal_max(x: NDArray[Any], size: int) -> NDArray[Any]:
    """``out[t] = max(x[t-size+1 : t+1])`` with zeros before the start, O(n)."""
    if size == 1 or x.size == 0:
        return x.copy()
    xp = np.concatenate([np.zeros(size - 1, dtype=x.dtype), x])
    # A centred filter of width `size` at index j covers xp[j - size//2 : j - size//2 + size];
    # j = t + size//2 is the window xp[t : t + size], whose last element is x[t].
    m = maximum_filter1d(xp, size=size, mode="nearest")
    return np.asarray(m[size // 2 : size // 2 + x.size])


def k_of_n(alarms: Any, k: int, n: int) -> NDArray[np.int_]:
    r"""Confirm alarms when at least ``k`` of the last ``n`` raw alarms are set.

    .. math::

        c_t = \Bigl[\textstyle\sum_{i=t-n+1}^{t} a_i \ge k\Bigr]

    Parameters
    ----------
    alarms : array_like of {0, 1}, shape (n_samples,)
        Raw alarms in time order.
    k, n : int
        ``1 <= k <= n``.  ``k = n = 1`` is the identity; ``k = 1`` equals
        ``min_hold(alarms, n)``; ``k = n`` sets an alarm only after ``n``
        consecutive raw alarms.

    Returns
    -------
    ndarray of int, shape (n_samples,)
        Confirmed alarms.
    """
    k, n = _check_k_n(k, n)
    a = _as_alarms(alarms)
    c = np.concatenate([[0], np.cumsum(a)])
    lo = np.maximum(np.arange(a.size) + 1 - n, 0)
    return (c[1:] - c[lo] >= k).astype(int)


def min_hold(alarms: Any, samples: int) -> NDArray[np.int_]:
    r"""Keep every alarm on for at least ``samples`` samples (off-delay).

    .. math::

        c_t = \max(a_{t-s+1}, \dots, a_t), \qquad s = \text{samples}

    Parameters
    ----------
    alarms : array_like of {0, 1}, shape (n_samples,)
        Alarms in time order.
    samples : int
        :math:`s \ge 1` (1: the identity).

    Returns
    -------
    ndarray of int, shape (n_samples,)
        Held alarms; ``c >= alarms`` everywhere.
    """
    s = check_int("samples", samples, 1)
    return _causal_max(_as_alarms(alarms), s).astype(int)


class KOfN:
    """Streaming :func:`k_of_n`: ``update`` one raw alarm at a time.

    Parameters
    ----------
    k, n : int
        ``1 <= k <= n``.
    """

    def __init__(self, k: int, n: int) -> None:
        self.k, self.n = _check_k_n(k, n)
        self.reset()

    def reset(self) -> KOfN:
        """Forget past alarms (start of a record).

        Returns
        -------
        KOfN
            ``self``.
        """
        self._buf = np.zeros(self.n, dtype=int)
        self._i = 0
        self._count = 0
        return self

    def update(self, alarm: Any) -> int:
        """Add one raw alarm; return the confirmed alarm.

        Parameters
        ----------
        alarm : {0, 1}
            The raw alarm of this sample.

        Returns
        -------
        int
            ``1`` if at least ``k`` of the last ``n`` raw alarms are set.
        """
        a = int(_as_alarms([alarm])[0])
        j = self._i % self.n
        self._count += a - int(self._buf[j])
        self._buf[j] = a
        self._i += 1
        return int(self._count >= self.k)


class MinHold:
    """Streaming :func:`min_hold`: ``update`` one alarm at a time.

    Parameters
    ----------
    samples : int
        Samples every alarm stays on (``>= 1``).
    """

    def __init__(self, samples: int) -> None:
        self.samples = check_int("samples", samples, 1)
        self.reset()

    def reset(self) -> MinHold:
        """Forget past alarms (start of a record).

        Returns
        -------
        MinHold
            ``self``.
        """
        self._since = self.samples  # samples since the last raw alarm (>= samples: off)
        return self

    def update(self, alarm: Any) -> int:
        """Add one alarm; return the held alarm.

        Parameters
        ----------
        alarm : {0, 1}
            The alarm of this sample.

        Returns
        -------
        int
            ``1`` if a raw alarm was set in the last ``samples`` samples.
        """
        a = int(_as_alarms([alarm])[0])
        self._since = 0 if a else min(self._since + 1, self.samples)
        return int(self._since < self.samples)


def _kth_largest(s: NDArray[np.float64], k: int, n: int) -> NDArray[np.float64]:
    """``k``-th largest of ``s[t-n+1 : t+1]`` (zeros before the start) for every ``t``."""
    if n == 1:
        return s.copy()
    V = _windowed(s, n)
    out = np.empty(s.size)
    step = max(1, _CHUNK_VALUES // n)
    for a in range(0, s.size, step):
        out[a : a + step] = np.partition(V[a : a + step], n - k, axis=-1)[:, n - k]
    return out


class _ConfirmedState:
    def __init__(self, k: int, n: int, hold: int) -> None:
        self.k, self.n, self.hold = k, n, hold
        self.win = np.zeros(n)
        self.held = np.zeros(hold)
        self.i = 0

    def update(self, s: float) -> float:
        self.win[self.i % self.n] = s
        kth = float(np.partition(self.win, self.n - self.k)[self.n - self.k])
        self.held[self.i % self.hold] = kth
        self.i += 1
        return float(self.held.max())


class Confirmed(Detector):
    r"""A detector whose alarms are confirmed k-of-n and held, calibrated after confirmation.

    With :math:`s_t` the score of the wrapped detector, the confirmed alarm
    :math:`\text{min\_hold}(\text{k\_of\_n}([s > \tau], k, n), \text{hold})`
    equals :math:`[c_t > \tau]` for the score

    .. math::

        c_t = \max_{t - \text{hold} < u \le t} s_{(k)}(u), \qquad
        s_{(k)}(u) = k\text{-th largest of } s_{u-n+1}, \dots, s_u,

    because "at least :math:`k` of :math:`n` scores exceed :math:`\tau`" is
    "the :math:`k`-th largest exceeds :math:`\tau`", and the hold is a
    running maximum.  Scores before the record start count as 0 (the
    missing-sample rule of :mod:`fdi.decision.base`), so the identity holds
    for any :math:`\tau \ge 0`.  Lost samples (NaN rows of ``R``) follow
    that rule too: they do not enter the ``n``- and ``hold``-sample windows
    (which count received samples) and repeat the last confirmed score, so a
    drop-out never turns one held raw alarm into ``k`` votes.  :meth:`decision_function` returns
    :math:`c_t`, and the calibration accounts for confirmation exactly:
    ``threshold_`` is the :math:`(1 - \alpha)` quantile of :math:`c_t` on
    the healthy fit data, i.e. the raw threshold :math:`\tau` at which the
    *confirmed* alarms cover a fraction :math:`\alpha` of the healthy
    samples (no bisection needed).  The wrapped detector's own
    ``threshold_`` is not used, but it is calibrated in ``fit`` at its own
    ``false_alarm_rate``, so ``R`` must be long enough for both (or give the
    wrapped detector a fixed threshold).

    Parameters
    ----------
    detector : Detector
        The detector to confirm (cloned and fitted in ``fit``).
    false_alarm_rate : float
        Target per-sample rate of *confirmed* alarms, in (0, 0.5).
    k, n : int
        Voting: at least ``k`` of the last ``n`` raw alarms (``1 <= k <= n``).
    hold : int
        Samples a confirmed alarm stays on (``>= 1``).

    Attributes
    ----------
    detector_ : Detector
        The fitted wrapped detector.
    threshold_ : float
        Threshold on :math:`c_t`, in the units of the wrapped detector's score.
    """

    def __init__(
        self,
        detector: Detector,
        *,
        false_alarm_rate: float = 1e-3,
        k: int = 1,
        n: int = 1,
        hold: int = 1,
    ) -> None:
        self.detector = detector
        self.false_alarm_rate = false_alarm_rate
        self.k = k
        self.n = n
        self.hold = hold

    def _confirm(self, s: NDArray[np.float64]) -> NDArray[np.float64]:
        k, n = _check_k_n(self.k, self.n)
        return _causal_max(_kth_largest(s, k, n), check_int("hold", self.hold, 1))

    def fit(self, R: Any, y: Any = None) -> Self:
        """Fit the wrapped detector and calibrate the confirmed threshold on healthy residuals.

        Parameters
        ----------
        R : array_like, shape (n_samples, n_residuals)
            Healthy residuals in time order.
        y : None
            Ignored; present for scikit-learn's API.

        Returns
        -------
        Self
            ``self``.
        """
        far = check_false_alarm_rate(self.false_alarm_rate)
        _check_k_n(self.k, self.n)
        check_int("hold", self.hold, 1)
        if not isinstance(self.detector, Detector) or isinstance(self.detector, Confirmed):
            raise TypeError(
                "detector must be a fdi.decision Detector (not Confirmed); "
                f"found {type(self.detector).__name__}"
            )
        R = as_residuals("R", R)
        self.detector_ = clone(self.detector).fit(R)
        self.n_residuals_ = self.detector_.n_residuals_
        c = self._scores(R)
        self.n_calibration_ = int(c.size)
        self.threshold_ = empirical_threshold(c, far)
        self.reset()
        return self

    def decision_function(self, R: Any) -> NDArray[np.float64]:
        """Score every sample with the confirmed score :math:`c_t` (``> threshold_``: alarm).

        Parameters
        ----------
        R : array_like, shape (n_samples, n_residuals)
            Residuals in time order.

        Returns
        -------
        ndarray, shape (n_samples,)
            The confirmed scores.
        """
        check_is_fitted(self, "threshold_")
        return self._scores(R)

    def _scores(self, R: Any) -> NDArray[np.float64]:
        s = self.detector_.decision_function(R)
        lost = np.isnan(np.asarray(R, dtype=float)).any(axis=1)
        out = np.full(s.shape, np.nan)
        out[~lost] = self._confirm(s[~lost])
        return _hold(out)

    def reset(self) -> Self:
        """Clear the streaming state of the wrapped detector and of the confirmation.

        Returns
        -------
        Self
            ``self``.
        """
        check_is_fitted(self, "threshold_")
        self.detector_.reset()
        self._conf = _ConfirmedState(int(self.k), int(self.n), int(self.hold))
        self.score_ = 0.0
        self.alarm_ = 0
        return self

    def update(self, r: Any) -> float:
        """Process one residual sample; return the confirmed score and set ``alarm_``.

        Parameters
        ----------
        r : array_like, shape (n_residuals,)
            One residual sample (NaN: a lost sample).

        Returns
        -------
        float
            The confirmed score :math:`c_t`.
        """
        check_is_fitted(self, "threshold_")
        s = self.detector_.update(r)
        if not np.isnan(np.asarray(r, dtype=float)).any():  # a lost sample holds the score
            self.score_ = self._conf.update(s)
        self.alarm_ = int(self.score_ > self.threshold_)
        return self.score_
