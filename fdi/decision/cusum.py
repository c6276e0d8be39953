r"""Two-sided CUSUM test per residual channel (Page 1954; Basseville & Nikiforov 1993, §2.2).

For a standardised residual channel :math:`z_k` (unit variance, zero mean
when healthy) and a change of the mean to :math:`\pm\nu`, the CUSUM with
drift :math:`\kappa = \nu / 2` is the log-likelihood-ratio test of Page,

.. math::

    g^+_k = \max(0,\; g^+_{k-1} + z_k - \kappa), \qquad
    g^-_k = \max(0,\; g^-_{k-1} - z_k - \kappa), \qquad g^\pm_{-1} = 0,

(Basseville & Nikiforov 1993, §2.2; Gustafsson 2000, ch. 3), which is
optimal in Lorden's minimax sense for the known change :math:`\nu = 2\kappa`.
The recursion is Lindley's, whose closed form

.. math::

    g_k = S_k - \min\bigl(0, \min_{0 \le j \le k} S_j\bigr), \qquad
    S_k = \textstyle\sum_{i \le k} x_i

gives the vectorised batch path (cumulative sums and a running minimum).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.utils.validation import check_is_fitted

from fdi.decision.base import Detector, StatisticState, _check_positive_or_none
from fdi.exceptions import ParameterError

__all__ = ["CUSUM", "lindley"]

# Samples per block: the cumulative sums restart every block so rounding does not grow
# with the record length.
_BLOCK = 1 << 16


def lindley(X: NDArray[np.float64]) -> NDArray[np.float64]:
    r"""Lindley's recursion :math:`g_k = \max(0, g_{k-1} + x_k)`, :math:`g_{-1} = 0`, vectorised.

    Uses :math:`g_k = S_k - \min(-g_{a-1}, \min_{a \le j \le k} S_j)` with
    :math:`S` the cumulative sum restarted at the first sample ``a`` of each
    block of :data:`_BLOCK` samples.

    Parameters
    ----------
    X : ndarray, shape (n_samples, n_channels)
        Increments :math:`x_k` of each channel.

    Returns
    -------
    ndarray, shape (n_samples, n_channels)
        The statistic :math:`g_k` (non-negative).
    """
    X = np.asarray(X, dtype=float)
    out = np.empty_like(X)
    g = np.zeros(X.shape[1:])
    for a in range(0, X.shape[0], _BLOCK):
        S = np.cumsum(X[a : a + _BLOCK], axis=0)
        # S_k - min(...) >= 0 exactly: the minimum includes S_k itself.
        blk = S - np.minimum(np.minimum.accumulate(S, axis=0), -g)
        out[a : a + _BLOCK] = blk
        g = blk[-1]
    return out


class _CusumState:
    """Streaming state of the two-sided CUSUM: one packed buffer.

    ``buf = [n, standardise, drift, restart_at, loc (n), scale (n), g (2 n)]``
    with ``g`` all :math:`g^+` then all :math:`g^-`; ``standardise`` is 1.0
    when ``loc`` and ``scale`` apply (``scale="fit"``), else 0.0.  The
    compiled step (:func:`_stream_step`) and :meth:`update` run on the same
    buffer and give the same numbers.
    """

    def __init__(
        self,
        n: int,
        drift: float,
        restart_at: float = np.inf,
        loc: NDArray[np.float64] | None = None,
        scale: NDArray[np.float64] | None = None,
    ) -> None:
        self.drift = drift
        self.restart_at = restart_at
        fit = loc is not None and scale is not None
        self.buf = np.concatenate(
            [
                [float(n), 1.0 if fit else 0.0, drift, restart_at],
                np.zeros(n) if loc is None else np.asarray(loc, dtype=float),
                np.ones(n) if scale is None else np.asarray(scale, dtype=float),
                np.zeros(2 * n),
            ]
        )

    @property
    def g(self) -> NDArray[np.float64]:
        """The statistics (a view of the buffer)."""
        n = int(self.buf[0])
        return self.buf[4 + 2 * n :]

    def update(self, z: NDArray[np.float64]) -> float:
        g = self.g
        x = np.concatenate([z - self.drift, -z - self.drift])
        np.maximum(0.0, g + x, out=g)
        s = float(g.max())
        if s > self.restart_at:
            g[:] = 0.0
        return s


_STEP: Any = None
#: The step for any 1-D float64 ``r``, without type dispatch: call it with such arrays only.
_STEP_ANY: Any = None
_NDARRAY = np.ndarray
_F64 = np.dtype(np.float64)


def _stream_step() -> Any:
    r"""Return the compiled streaming step on a :class:`_CusumState` buffer (numba, once).

    ``step(buf, r) -> float`` takes a float64 vector ``r`` of any stride,
    writeable or not (any other type raises ``TypeError``, which costs tens
    of microseconds: check the type first; ``_STEP_ANY`` is the same step
    without the type check) and returns the new score
    (:math:`\ge 0`), ``-2.0`` when the score holds (a NaN in ``r``, a lost
    sample, or a non-finite statistic) or ``-1.0``, changing nothing, for an
    ``r`` of another length or with an inf (refused by the checked path).
    The arithmetic is that of :meth:`Standardizer.update` then
    :meth:`_CusumState.update`.
    """
    global _STEP
    if _STEP is None:
        import numba

        vec = numba.types.Array(numba.float64, 1, "C")
        any_ = numba.types.Array(numba.float64, 1, "A")
        ro = numba.types.Array(numba.float64, 1, "A", readonly=True)
        sigs = [numba.float64(vec, any_), numba.float64(vec, ro)]

        @numba.njit(sigs, cache=True)
        def step(buf, r):  # type: ignore[no-untyped-def]
            n = int(buf[0])
            if r.shape[0] != n:
                return -1.0
            for i in range(n):
                if r[i] == np.inf or r[i] == -np.inf:
                    return -1.0
            for i in range(n):
                if r[i] != r[i]:
                    return -2.0
            fit = buf[1] != 0.0
            drift = buf[2]
            o_g = 4 + 2 * n
            for i in range(n):
                z = (r[i] - buf[4 + i]) / buf[4 + n + i] if fit else r[i]
                gp = buf[o_g + i] + (z - drift)
                gm = buf[o_g + n + i] + (-z - drift)
                # np.maximum(0.0, x): NaN propagates.
                buf[o_g + i] = gp if (gp > 0.0 or gp != gp) else 0.0
                buf[o_g + n + i] = gm if (gm > 0.0 or gm != gm) else 0.0
            s = buf[o_g]
            for i in range(1, 2 * n):
                v = buf[o_g + i]
                if v != v or v > s:  # np.max: NaN propagates
                    s = v
            if s > buf[3]:
                for i in range(2 * n):
                    buf[o_g + i] = 0.0
            if s - s != 0.0:  # NaN or inf: the score holds
                return -2.0
            return s

        global _STEP_ANY
        overloads: Any = step.overloads
        try:  # the compiled function itself, without type dispatch (see CUSUM.update)
            _STEP_ANY = overloads[sigs[1].args].entry_point
        except (AttributeError, KeyError):  # pragma: no cover - another numba layout
            _STEP_ANY = step
        _STEP = step
    return _STEP


def _restarted(Z: NDArray[np.float64], drift: float, h: float) -> NDArray[np.float64]:
    """Two-sided CUSUM scores with a restart (all statistics to 0) after each alarm."""
    return np.asarray(_restart_kernel()(np.ascontiguousarray(Z, dtype=float), drift, h))


_KERNEL = None


def _restart_kernel():  # type: ignore[no-untyped-def]
    global _KERNEL
    if _KERNEL is None:
        import numba

        @numba.njit(cache=True)
        def kernel(Z, k, h):  # type: ignore[no-untyped-def]
            n, p = Z.shape
            g = np.zeros(2 * p)
            out = np.empty(n)
            for t in range(n):
                m = 0.0
                for i in range(p):
                    gp = g[2 * i] + Z[t, i] - k
                    gm = g[2 * i + 1] - Z[t, i] - k
                    gp = gp if gp > 0.0 else 0.0
                    gm = gm if gm > 0.0 else 0.0
                    g[2 * i] = gp
                    g[2 * i + 1] = gm
                    if gp > m:
                        m = gp
                    if gm > m:
                        m = gm
                out[t] = m
                if m > h:
                    g[:] = 0.0
            return out

        _KERNEL = kernel
    return _KERNEL


class CUSUM(Detector):
    r"""Two-sided CUSUM per standardised residual channel; score = the largest statistic.

    .. math::

        s_k = \max_i \max(g^+_{k,i}, g^-_{k,i}), \qquad \text{alarm} \iff s_k > h

    with :math:`g^\pm` of :mod:`fdi.decision.cusum` run on every channel.
    ``drift`` :math:`\kappa` is half the mean change (in standard
    deviations) the test is tuned for: the default 0.5 is optimal for a
    1-sigma change.

    Calibration: ``threshold_`` is :math:`h` if given, else the empirical
    :math:`(1 - \alpha)` quantile of :math:`s_k` over the healthy fit
    samples, so that the *fraction of healthy samples in alarm* is
    :math:`\alpha` (the per-sample rate of pyod's ``predict``, not the mean
    time between alarms, ARL).  The statistic is not restarted after an
    alarm: an alarm lasts while the evidence does.  Consecutive values of
    :math:`s_k` are strongly dependent (one excursion above :math:`h` spans
    several samples), so the quantile rests on fewer independent
    exceedances than :math:`n \alpha`: give ``fit`` several times the
    minimum of samples (:data:`~fdi.decision.base.MIN_EXCEEDANCES`
    :math:`/\alpha`) for a stable threshold.  Detection delay for a change
    :math:`\nu > \kappa` in one channel is about
    :math:`(h + 1.166)/(\nu - \kappa)` samples (Siegmund's approximation;
    Basseville & Nikiforov 1993, §5.2).

    With ``restart=True`` every statistic goes back to 0 after an alarm (the
    classical sequential test: Basseville & Nikiforov 1993, §2.2.2), so an
    alarm is one sample and the per-sample false-alarm rate is the rate of
    alarm *events*, :math:`1/\mathrm{ARL}_0`; ``threshold_`` is then found
    by bisection so that the healthy fit data give that rate.  A fault keeps
    re-triggering the test (alarms every few samples while it lasts): confirm
    with :func:`~fdi.decision.confirm.min_hold` where a steady alarm is wanted.

    Parameters
    ----------
    false_alarm_rate : float
        Target per-sample false-alarm rate, in (0, 0.5).
    drift : float
        :math:`\kappa \ge 0`, in standard deviations of the standardised residual.
    h : float, optional
        Fixed threshold (default: calibrated).
    scale : {"fit", "trailing", "none"}
        Standardisation of each residual channel.
    scale_window, scale_guard, scale_refresh : int
        Window, guard and refresh interval of ``scale="trailing"``.
    restart : bool
        Restart the statistics after each alarm (see above).
    """

    def __init__(
        self,
        *,
        false_alarm_rate: float = 1e-3,
        drift: float = 0.5,
        h: float | None = None,
        scale: str = "fit",
        scale_window: int = 500,
        scale_guard: int = 100,
        scale_refresh: int = 25,
        restart: bool = False,
    ) -> None:
        self.false_alarm_rate = false_alarm_rate
        self.restart = restart
        self.drift = drift
        self.h = h
        self.scale = scale
        self.scale_window = scale_window
        self.scale_guard = scale_guard
        self.scale_refresh = scale_refresh

    def _drift(self) -> float:
        d = self.drift
        if isinstance(d, bool) or not isinstance(d, (int, float, np.integer, np.floating)):
            raise TypeError(f"drift must be a real number; found {type(d).__name__} {d!r}")
        if not (np.isfinite(d) and d >= 0.0):
            raise ParameterError(f"drift must be a finite number >= 0; found {float(d)!r}")
        return float(d)

    def _check_params(self) -> None:
        self._drift()
        _check_positive_or_none("h", self.h)
        if not isinstance(self.restart, bool):
            raise TypeError(f"restart must be a bool; found {type(self.restart).__name__}")

    def _fit_statistic(self, Z: NDArray[np.float64]) -> None:
        self._calibration_Z = Z if self.restart else None
        if self.restart:
            self.__dict__.pop("threshold_", None)  # scores during fit: not yet restarted

    def _calibrate(self, scores: NDArray[np.float64], far: float) -> float:
        Z = self._calibration_Z
        self._calibration_Z = None
        if Z is None:
            return super()._calibrate(scores, far)
        k = self._drift()
        lo, hi = 0.0, float(np.max(scores)) + 1.0
        for _ in range(60):  # bisection: the event rate falls as h grows
            mid = 0.5 * (lo + hi)
            rate = float(np.mean(_restarted(Z, k, mid) > mid))
            if rate > far:
                lo = mid
            else:
                hi = mid
        return hi

    def _fixed_threshold(self) -> float | None:
        return _check_positive_or_none("h", self.h)

    def _batch_scores(self, Z: NDArray[np.float64]) -> NDArray[np.float64]:
        k = self._drift()
        if self.restart and hasattr(self, "threshold_"):
            return _restarted(Z, k, self.threshold_)
        g = lindley(np.hstack([Z - k, -Z - k]))
        return np.asarray(g.max(axis=1), dtype=float)

    @property
    def statistics_(self) -> NDArray[np.float64]:
        r"""The statistics :math:`g^+_i, g^-_i` of every channel after the last ``update``.

        Every :math:`g^+` then every :math:`g^-`
        (``[g^+_0, ..., g^+_{n-1}, g^-_0, ..., g^-_{n-1}]``), a view of the
        streaming state that later updates change: copy it to keep it.  The
        sample at which an entry was last 0 is the CUSUM estimate of the
        change time (Page 1954).
        """
        check_is_fitted(self, "threshold_")
        state = self._state
        assert isinstance(state, _CusumState)
        return state.g

    def _new_state(self) -> StatisticState:
        h = self.threshold_ if self.restart else np.inf
        sc = self.scaler_
        fit = self.scale == "fit"
        return _CusumState(
            self.n_residuals_,
            self._drift(),
            h,
            loc=sc.loc_ if fit else None,
            scale=sc.scale_ if fit else None,
        )

    #: The buffer of the streaming state when :meth:`update` may run the compiled
    #: step (``scale="fit"`` or ``"none"``), else None.
    _fast: NDArray[np.float64] | None = None

    def reset(self) -> CUSUM:
        """Clear the streaming state (start of a new record).

        Returns
        -------
        CUSUM
            ``self``.
        """
        super().reset()
        state = self._state
        assert isinstance(state, _CusumState)
        if self.scale in ("fit", "none"):
            _stream_step()  # compiled (or loaded from numba's cache) once per process
            self._fast = state.buf
        else:
            self._fast = None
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

        Notes
        -----
        With ``scale="fit"`` or ``"none"`` a 1-D float64 NumPy array ``r``
        goes straight to the compiled step
        (:func:`_stream_step`); any other input takes the checked path of
        :meth:`Detector.update`, which converts or raises.  Both run on the
        same state and give the same numbers.
        """
        buf = self._fast
        # _STEP_ANY checks no type: it gets a 1-D float64 array only.  The identity
        # test settles the usual dtype object; an equal one (unpickled data) is compared.
        if (
            buf is not None
            and type(r) is _NDARRAY
            and r.ndim == 1
            and ((dr := r.dtype) is _F64 or dr == _F64)
        ):
            try:
                s = _STEP_ANY(buf, r)
            except TypeError:  # the kernel not loaded yet (a detector unpickled)
                _stream_step()
                s = -1.0
            if s >= 0.0:
                self.score_ = s
                self.alarm_ = 1 if s > self.threshold_ else 0
                return s
            if s == -2.0:
                s = self.score_
                self.alarm_ = 1 if s > self.threshold_ else 0
                return s
        return super().update(r)
