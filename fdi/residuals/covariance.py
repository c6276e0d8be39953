r"""Covariance rules shared by the Kalman-filter residual generators.

The measurement-noise covariance ``R`` is estimated from healthy data by the
median absolute first difference (a robust variance of white noise on a
slowly varying signal), or formed from the plant's rated output values at a
default signal-to-noise ratio; the process noise ``Q`` defaults to a small
multiple of ``R`` referred to the states.  :class:`~fdi.residuals.kalman.KalmanResidual`
and :class:`~fdi.residuals.ekf.ExtendedKalmanResidual` use them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fdi.exceptions import ParameterError, ShapeError
from fdi.residuals.base import DiscreteModel, ResidualGenerator

__all__ = ["DEFAULT_SNR_DB", "estimate_noise_variance"]

#: Signal-to-noise ratio (dB) of the default measurement noise: with neither ``R`` nor
#: healthy ``Y`` given, each output's noise standard deviation is its rated value
#: times ``10 ** (-DEFAULT_SNR_DB / 20)`` (3.16 % of rated at 30 dB).
DEFAULT_SNR_DB = 30.0

#: 1 / Phi^-1(3/4): the median absolute deviation of N(0, s^2) is 0.6745 s.
_MAD_TO_STD = 1.0 / 0.6744897501960817
#: Default process noise relative to the measurement noise referred to the states.
_Q_SCALE = 1e-6
#: Default initial covariance of the time-varying filter, in units of the steady P.
_P0_FACTOR = 10.0

Array = NDArray[np.float64]


def estimate_noise_variance(Y: Any) -> Array:
    r"""Robust per-channel variance of white measurement noise, from first differences.

    For :math:`y_k = s_k + v_k` with white :math:`v_k \sim N(0, \sigma^2)` and
    a signal :math:`s_k` that changes little from one sample to the next, the
    differences :math:`d_k = y_{k+1} - y_k` have variance :math:`2\sigma^2`.
    Their spread is measured by the median absolute deviation, which ignores
    the few large differences at steps of the signal:

    .. math::

        \hat\sigma = \frac{\operatorname{MAD}(d)}{0.6745\,\sqrt{2}}, \qquad
        \operatorname{MAD}(d) = \operatorname{median}|d_k - \operatorname{median}(d)|

    (0.6745 is :math:`\Phi^{-1}(3/4)`, the MAD of a unit normal).  Samples
    with NaN (lost samples) are skipped.  The estimate is biased upward where
    the signal moves by more than the noise between samples for a sizeable
    fraction of the record (sampling slow for the dynamics).

    Parameters
    ----------
    Y : array_like of shape (n_samples, n_signals)
        Healthy measurements, at least 3 samples.

    Returns
    -------
    ndarray of shape (n_signals,)
        :math:`\hat\sigma^2` of every channel.

    Raises
    ------
    ShapeError
        If ``Y`` is not 2-D or has fewer than 3 samples.
    ParameterError
        If a channel has fewer than 2 finite differences.
    """
    Y = np.asarray(Y, dtype=float)
    if Y.ndim != 2 or Y.shape[0] < 3:
        raise ShapeError(
            f"Incompatible dimensions of Y; expected (n_samples >= 3, n_signals) but found "
            f"{Y.shape}"
        )
    d = np.diff(Y, axis=0)
    out = np.empty(Y.shape[1])
    for j in range(Y.shape[1]):
        dj = d[np.isfinite(d[:, j]), j]
        if dj.size < 2:
            raise ParameterError(
                f"Y[:, {j}] has {dj.size} finite first differences; expected at least 2 to "
                "estimate the noise variance"
            )
        mad = float(np.median(np.abs(dj - np.median(dj))))
        out[j] = (mad * _MAD_TO_STD / math.sqrt(2.0)) ** 2
    return out


def _covariance(name: str, value: Any, n: int, *, definite: bool) -> Array:
    """Validate a covariance: 1-D (diagonal) or 2-D ``(n, n)``, finite, symmetric, PSD/PD."""
    M = np.asarray(value, dtype=float)
    if M.ndim == 1 and M.shape == (n,):
        M = np.diag(M)
    if M.shape != (n, n):
        raise ShapeError(
            f"Incompatible dimensions of {name}; expected ({n}, {n}) (or ({n},) for a "
            f"diagonal) but found {M.shape}"
        )
    if not np.all(np.isfinite(M)):
        raise ParameterError(f"{name} must be finite; found NaN or inf")
    scale = float(np.max(np.abs(M))) if M.size else 0.0
    asym = float(np.max(np.abs(M - M.T))) if M.size else 0.0
    if asym > 1e-10 * scale:
        raise ParameterError(f"{name} must be symmetric; found max |{name} - {name}^T| = {asym:g}")
    M = 0.5 * (M + M.T)
    lam = np.linalg.eigvalsh(M)
    low = float(lam[0])
    if definite:
        if low <= 0.0:
            raise ParameterError(
                f"{name} must be positive definite; found smallest eigenvalue {low:g}"
            )
    elif low < -1e-12 * max(scale, 1e-300):
        raise ParameterError(
            f"{name} must be positive semidefinite; found smallest eigenvalue {low:g}"
        )
    return np.asarray(M, dtype=float)


def _check_bool(name: str, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be a bool; found {type(value).__name__} {value!r}")
    return bool(value)


def _check_rate(fs: Any) -> float:
    if fs is None:
        raise ParameterError("fs is required (the sampling rate in Hz); found None")
    if isinstance(fs, bool) or not isinstance(fs, (int, float, np.integer, np.floating)):
        raise TypeError(f"fs must be a real number; found {type(fs).__name__} {fs!r}")
    out = float(fs)
    if not (math.isfinite(out) and out > 0.0):
        raise ParameterError(f"fs must be finite and > 0; found {out!r}")
    return out


def _default_Q(C: Array, R: Array) -> Array:
    r"""``1e-6 * diag(C^+ R C^{+T})``, trace-scaled where a state is not reached (class Notes)."""
    Cp = np.linalg.pinv(C)
    M = Cp @ R @ Cp.T
    d = np.diag(M).copy()
    fallback = float(np.trace(M)) / M.shape[0]
    d[d <= 1e-12 * float(np.max(d))] = fallback
    return np.asarray(_Q_SCALE * np.diag(d), dtype=float)


def _rated_R(name: str, plant: Any, outputs: Sequence[str]) -> Array:
    """Default ``R``: the plant's rated output values at :data:`DEFAULT_SNR_DB` (class Notes)."""
    rated = getattr(plant, "rated", None)
    if not isinstance(rated, Mapping):
        raise ParameterError(
            f"{name} needs the measurement noise: R is None and no healthy Y was given to "
            "fit, and the model carries no rated output values (plant.rated, as a Plant has; "
            f"found {type(plant).__name__}); pass R= (e.g. noise_std**2 per output) or "
            "fit(plant, U, Y)"
        )
    missing = [o for o in outputs if o not in rated]
    if missing:
        raise ParameterError(
            f"{name} needs the measurement noise: R is None, no healthy Y was given to fit "
            f"and the plant has no rated value for output(s) {', '.join(missing)} (rated "
            f"channels: {', '.join(rated)}); pass R= or fit(plant, U, Y)"
        )
    values = np.array([float(rated[o]) for o in outputs], dtype=float)
    bad = [o for o, v in zip(outputs, values, strict=True) if not (math.isfinite(v) and v > 0)]
    if bad:
        raise ParameterError(
            f"{name}: the default R needs finite rated values > 0; found "
            + ", ".join(f"{o}={rated[o]!r}" for o in bad)
            + "; pass R="
        )
    std = values * 10.0 ** (-DEFAULT_SNR_DB / 20.0)
    return np.asarray(np.diag(std**2), dtype=float)


def _measurement_R(
    name: str, R: Any, Y: Any, ny: int, plant: Any = None, outputs: Sequence[str] = ()
) -> Array:
    """``R`` validated, estimated from healthy ``Y``, or the rated default of ``plant``.

    Order: ``R`` given; else ``Y`` given (:func:`estimate_noise_variance`); else
    :func:`_rated_R` on ``plant`` for the model's ``outputs``.
    """
    if R is not None:
        return _covariance("R", R, ny, definite=True)
    if Y is None:
        return _rated_R(name, plant, outputs)
    Yv = np.asarray(Y, dtype=float)
    if Yv.ndim != 2 or Yv.shape[1] != ny:
        raise ShapeError(
            f"Incompatible dimensions of Y; expected (n_samples, {ny}) but found {Yv.shape}"
        )
    var = estimate_noise_variance(Yv)
    if np.any(var <= 0.0):
        bad = [int(j) for j in np.flatnonzero(var <= 0.0)]
        raise ParameterError(
            f"R estimated from Y is not positive definite: the first differences of "
            f"Y[:, {bad}] have zero spread (noise-free data?); pass R="
        )
    return np.asarray(np.diag(var), dtype=float)


def _whitener(S: Array) -> Array:
    """``L^{-1}`` for the lower Cholesky factor ``S = L L^T``."""
    Lc = np.linalg.cholesky(S)
    # np.linalg.inv, not scipy.linalg.solve_triangular: for these few-by-few factors
    # its call overhead is ~25x smaller, and the factor of S is well conditioned.
    return np.asarray(np.linalg.inv(Lc), dtype=float)


def _check_fit_signals(est: ResidualGenerator, model: DiscreteModel, U: Any, Y: Any) -> None:
    """Check ``U``, ``Y`` given to ``fit`` against ``model``, leaving ``est`` as it was."""
    old: DiscreteModel | None = est.__dict__.get("model_")
    est.model_ = model
    try:
        est._check_signals(U, Y)
    finally:
        if old is not None:
            est.model_ = old
        else:
            del est.model_
