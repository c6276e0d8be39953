r"""Metrics of detection, isolation and classification.

Classification metrics are scikit-learn's, collected in one call
(:func:`classification_summary`); the detection metrics are defined on
per-sample alarm sequences of records:

* **detection delay**: time from the fault onset to the first alarm at or
  after it (``inf`` when the fault is missed); with ``consecutive=k`` the
  first alarm that starts a run of ``k`` alarms in a row (the k-consecutive
  rule of the TEP literature, :func:`first_detection`);
* **false-alarm rate**: fraction of healthy samples with an alarm (per
  sample), and the number of alarm *events* (rising edges) per hour of
  healthy operation;
* **missed-detection rate**: fraction of faulty records without any alarm
  after the onset;
* **isolation accuracy**: fraction of detected faults whose isolated class is
  the true class.

The harness scores windows, not samples: :func:`window_error_rates` gives
its false-alarm rate (per healthy window) and missed-detection rate (per
faulty window), the ``false_alarm_rate`` and ``missed_detection_rate``
rows of ``results.csv``.  A window is labelled by its last sample (the
window-end rule of :mod:`fdi.data.windows`).  Every detection-delay,
false-alarm and missed-detection number of the framework (the harness, the
TEP tables, the closed-loop response benchmark) comes from this module.

Uncertainty and yardsticks of window-level scores:

* :func:`bootstrap_interval`: percentile bootstrap interval of a mean of
  per-window values (accuracy: 1 for a correct window, 0 otherwise),
  resampling whole records (clusters) since the windows of one record are
  not independent;
* :func:`detection_probability`: probability that the ideal known-signature
  detector (matched filter, Gaussian noise) detects a window whose
  detectability index is given in multiples of the Neyman-Pearson limit.

:func:`model_flops` is eq. (12) of the seed paper,
:math:`C_{model} \approx \sum_l (N^l_{in} N^l_{out} + N^l_{out})`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from fdi.exceptions import ParameterError, ShapeError

__all__ = [
    "Interval",
    "bootstrap_interval",
    "classification_summary",
    "detection_delay",
    "detection_probability",
    "false_alarm_rate",
    "first_detection",
    "isolation_accuracy",
    "missed_detection_rate",
    "model_flops",
    "window_error_rates",
]


def _alarms(name: str, alarms: Any) -> NDArray[np.bool_]:
    arr = np.asarray(alarms)
    if arr.ndim != 1:
        raise ShapeError(f"{name} must be 1-D (one flag per sample); found shape {arr.shape}")
    return arr.astype(bool)


def first_detection(alarms: Any, start: int = 0, *, consecutive: int = 1) -> int | None:
    """Return the samples from ``start`` to the first detection (None when there is none).

    A detection is the first alarm at or after ``start`` that begins a run of
    ``consecutive`` alarms in a row (``consecutive=1``: the first alarm).

    Parameters
    ----------
    alarms : array_like of shape (n_samples,)
        0/1 alarm flags.
    start : int
        First sample searched (the onset).
    consecutive : int
        Alarms in a row that make a detection.

    Returns
    -------
    int or None
        The offset of the detection from ``start``.
    """
    a = _alarms("alarms", alarms)
    if isinstance(consecutive, bool) or not isinstance(consecutive, int) or consecutive < 1:
        raise ParameterError(f"consecutive must be an int >= 1; found {consecutive!r}")
    post = a[start:]
    if consecutive == 1:
        hits = np.flatnonzero(post)
    elif post.size < consecutive:
        return None
    else:
        run = np.convolve(post.astype(int), np.ones(consecutive, dtype=int), mode="valid")
        hits = np.flatnonzero(run == consecutive)
    return None if hits.size == 0 else int(hits[0])


def detection_delay(alarms: Any, onset: int, fs: float, *, consecutive: int = 1) -> float:
    """Seconds from the onset sample to the first detection at or after it.

    Parameters
    ----------
    alarms : array_like of shape (n_samples,)
        0/1 alarm flags.
    onset : int
        Index of the first faulty sample.
    fs : float
        Sampling rate in Hz.
    consecutive : int
        Alarms in a row that make a detection (:func:`first_detection`).

    Returns
    -------
    float
        The delay in seconds, ``inf`` when no detection follows the onset.
    """
    a = _alarms("alarms", alarms)
    if not 0 <= onset < a.size:
        raise ParameterError(f"onset must be a sample index in [0, {a.size}); found {onset!r}")
    if not fs > 0:
        raise ParameterError(f"fs must be > 0; found {fs!r}")
    hit = first_detection(a, onset, consecutive=consecutive)
    return math.inf if hit is None else float(hit) / fs


def false_alarm_rate(alarms: Any, labels: Any, fs: float | None = None) -> dict[str, float]:
    """Count the false alarms on the healthy samples (``labels == 0``).

    Returns
    -------
    dict
        ``per_sample``: fraction of healthy samples with an alarm;
        ``per_hour``: alarm events (rising edges inside healthy stretches) per
        hour of healthy time (only when ``fs`` is given).
    """
    a = _alarms("alarms", alarms)
    lab = np.asarray(labels)
    if lab.shape != a.shape:
        raise ShapeError(f"labels must have the shape of alarms {a.shape}; found {lab.shape}")
    healthy = lab == 0
    n = int(healthy.sum())
    if n == 0:
        raise ParameterError("false_alarm_rate needs healthy samples (labels == 0); found none")
    out = {"per_sample": float(np.mean(a[healthy]))}
    if fs is not None:
        rising = a & ~np.concatenate([[False], a[:-1]]) & healthy
        out["per_hour"] = float(rising.sum()) / (n / fs / 3600.0)
    return out


def missed_detection_rate(alarms_per_record: Sequence[Any], onsets: Sequence[int]) -> float:
    """Fraction of faulty records with no alarm at or after their onset."""
    if len(alarms_per_record) != len(onsets):
        raise ShapeError(
            f"need one onset per record; found {len(alarms_per_record)} records and "
            f"{len(onsets)} onsets"
        )
    if not onsets:
        raise ParameterError("missed_detection_rate needs at least one faulty record")
    missed = [
        not _alarms("alarms", a)[k:].any() for a, k in zip(alarms_per_record, onsets, strict=True)
    ]
    return float(np.mean(missed))


def window_error_rates(predicted: Any, labels: Any) -> dict[str, float]:
    """False-alarm and missed-detection rates of window decisions (per window).

    Parameters
    ----------
    predicted : array_like of int, shape (n_windows,)
        Decided class of every window (0 healthy).
    labels : array_like of int, shape (n_windows,)
        True class of every window (its last sample's label).

    Returns
    -------
    dict
        ``false_alarm_rate``: fraction of healthy windows decided faulty;
        ``missed_detection_rate``: fraction of faulty windows decided
        healthy.  NaN where there is no window of the kind.
    """
    pred = np.asarray(predicted).reshape(-1)
    lab = np.asarray(labels).reshape(-1)
    if pred.shape != lab.shape:
        raise ShapeError(
            f"labels must have the shape of predicted {pred.shape}; found {lab.shape}"
        )
    healthy = lab == 0
    return {
        "false_alarm_rate": float(np.mean(pred[healthy] != 0)) if healthy.any() else math.nan,
        "missed_detection_rate": float(np.mean(pred[~healthy] == 0))
        if (~healthy).any()
        else math.nan,
    }


def isolation_accuracy(true_classes: Any, isolated: Any, detected: Any) -> float:
    """Fraction of the detected faults whose isolated class equals the true class."""
    t = np.asarray(true_classes)
    i = np.asarray(isolated)
    d = np.asarray(detected, dtype=bool)
    if not (t.shape == i.shape == d.shape):
        raise ShapeError(
            f"true_classes, isolated and detected must have one shape; found {t.shape}, "
            f"{i.shape}, {d.shape}"
        )
    if not d.any():
        return math.nan
    return float(np.mean(t[d] == i[d]))


def classification_summary(
    y_true: Any, y_pred: Any, *, labels: Sequence[int] | None = None
) -> dict[str, Any]:
    """Accuracy (eq. 13), macro precision/recall/F1 and the confusion matrix (scikit-learn).

    Returns
    -------
    dict
        ``accuracy``, ``precision_macro``, ``recall_macro``, ``f1_macro``,
        ``confusion`` (list of lists, rows = true class) and ``labels``.
    """
    from sklearn.metrics import accuracy_score, confusion_matrix, precision_recall_fscore_support

    yt = np.asarray(y_true)
    yp = np.asarray(y_pred)
    if yt.shape != yp.shape or yt.ndim != 1:
        raise ShapeError(
            f"y_true and y_pred must be 1-D of one length; found {yt.shape} and {yp.shape}"
        )
    labs = sorted(set(yt.tolist()) | set(yp.tolist())) if labels is None else list(labels)
    p, r, f, _ = precision_recall_fscore_support(
        yt, yp, labels=labs, average="macro", zero_division=0
    )
    return {
        "accuracy": float(accuracy_score(yt, yp)),
        "precision_macro": float(p),
        "recall_macro": float(r),
        "f1_macro": float(f),
        "confusion": confusion_matrix(yt, yp, labels=labs).tolist(),
        "labels": labs,
    }


def model_flops(layer_sizes: Sequence[tuple[int, int]]) -> int:
    r"""Count the operations of eq. (12) for ``(N_in, N_out)`` layer pairs.

    .. math:: C_{model} \approx \sum_l (N^l_{in} N^l_{out} + N^l_{out})
    """
    total = 0
    for pair in layer_sizes:
        n_in, n_out = pair
        if n_in < 1 or n_out < 1:
            raise ParameterError(f"layer sizes must be >= 1; found {pair!r}")
        total += n_in * n_out + n_out
    return total


class Interval(NamedTuple):
    """A point estimate and the bounds of its confidence interval."""

    estimate: float
    low: float
    high: float


def bootstrap_interval(
    values: Any,
    clusters: Any,
    *,
    n_resamples: int = 1000,
    confidence: float = 0.95,
    seed: int | Sequence[int] | np.random.Generator | None = 0,
) -> Interval:
    r"""Compute a percentile bootstrap interval of a mean of window values over clusters.

    The statistic is the pooled mean :math:`\sum_w v_w / n` of the window
    values (the accuracy when :math:`v_w` is 1 for a correct window and 0
    otherwise).  Each resample draws as many clusters (records) as there are,
    with replacement, and recomputes the pooled mean over all windows of the
    drawn clusters: :math:`\sum_{c} S_c / \sum_{c} N_c` with :math:`S_c` the
    sum and :math:`N_c` the number of windows of cluster :math:`c`.  The
    interval is the :math:`(1 \pm \text{confidence})/2` quantiles of the
    resampled means (the percentile interval, Efron & Tibshirani 1993,
    ch. 13).  Resampling clusters rather than windows keeps the dependence
    between the windows of one record (the cluster bootstrap, Davison &
    Hinkley 1997, sec. 3.8).  To score a subset of windows, pass that subset:
    clusters without a window in it take no part.

    Parameters
    ----------
    values : array_like of shape (n_windows,)
        Finite per-window values (0/1 correctness, or a probability).
    clusters : array_like of shape (n_windows,)
        Cluster (record) id of each window; any values ``numpy.unique`` sorts.
    n_resamples : int
        Number of bootstrap resamples (>= 1).
    confidence : float
        Coverage of the interval, in (0, 1).
    seed : int, sequence of int, numpy.random.Generator or None
        Seed of the resampling (``numpy.random.default_rng``).

    Returns
    -------
    Interval
        ``estimate`` (the pooled mean of ``values``), ``low`` and ``high``.

    Raises
    ------
    ShapeError
        If ``values`` and ``clusters`` are not 1-D of one length.
    ParameterError
        If there is no window, a value is not finite, ``n_resamples`` < 1 or
        ``confidence`` is outside (0, 1).

    References
    ----------
    B. Efron and R. J. Tibshirani, *An Introduction to the Bootstrap*,
    Chapman & Hall, 1993, ch. 13 (percentile intervals).
    A. C. Davison and D. V. Hinkley, *Bootstrap Methods and their
    Application*, Cambridge University Press, 1997, sec. 3.8 (resampling
    clusters of dependent observations).
    """
    v = np.asarray(values, dtype=float)
    g = np.asarray(clusters)
    if v.ndim != 1 or g.shape != v.shape:
        raise ShapeError(
            f"values and clusters must be 1-D of one length; found {v.shape} and {g.shape}"
        )
    if v.size == 0:
        raise ParameterError("bootstrap_interval needs at least one window; found none")
    if not np.isfinite(v).all():
        raise ParameterError(
            f"values must be finite; found {int((~np.isfinite(v)).sum())} non-finite value(s)"
        )
    if isinstance(n_resamples, bool) or not isinstance(n_resamples, int | np.integer):
        raise ParameterError(f"n_resamples must be an int >= 1; found {n_resamples!r}")
    if n_resamples < 1:
        raise ParameterError(f"n_resamples must be an int >= 1; found {n_resamples!r}")
    if not 0.0 < confidence < 1.0:
        raise ParameterError(f"confidence must be in (0, 1); found {confidence!r}")
    _, inv = np.unique(g, return_inverse=True)
    inv = inv.reshape(-1)
    sums = np.bincount(inv, weights=v)
    counts = np.bincount(inv).astype(float)
    k = sums.size
    rng = np.random.default_rng(seed)
    stats = np.empty(int(n_resamples))
    # Chunks of resamples keep the (resamples x clusters) index array small.
    chunk = max(1, 2_000_000 // k)
    for start in range(0, int(n_resamples), chunk):
        b = min(chunk, int(n_resamples) - start)
        idx = rng.integers(0, k, size=(b, k))
        stats[start : start + b] = sums[idx].sum(axis=1) / counts[idx].sum(axis=1)
    alpha = 1.0 - confidence
    lo, hi = np.quantile(stats, [alpha / 2.0, 1.0 - alpha / 2.0])
    return Interval(float(v.mean()), float(lo), float(hi))


def detection_probability(index: Any, *, pfa: float = 1e-3) -> NDArray[np.float64]:
    r"""Return the ideal known-signature detector's detection probability at an index.

    For a known fault signature :math:`s` in Gaussian noise of covariance
    :math:`C`, the Neyman-Pearson detector (the matched filter) at false-alarm
    probability :math:`P_{FA}` detects with probability

    .. math:: P_D = \Phi\left(\sqrt{d^2} - z_{P_{FA}}\right),
              \qquad d^2 = s^\top C^{-1} s,\quad z_{P_{FA}} = \Phi^{-1}(1 - P_{FA})

    (Kay 1998, ch. 4: :math:`P_D = Q(Q^{-1}(P_{FA}) - \sqrt{d^2})`).  The
    index :math:`D` is :math:`d^2` in multiples of the limit
    :math:`d^2_* = z_{0.999}^2 \approx 9.55` (``fdi.detectability.D2_LIMIT``,
    ``scipy.stats.norm.ppf(0.999) ** 2``), so
    :math:`P_D = \Phi(z_{0.999} \sqrt{D} - z_{P_{FA}})`; at the default
    :math:`P_{FA} = 10^{-3}` this is :math:`\Phi(z_{0.999} (\sqrt{D} - 1))`:
    exactly 0.5 at :math:`D = 1`, :math:`P_{FA}` at :math:`D = 0` and 1 at
    :math:`D = \infty`.

    Parameters
    ----------
    index : array_like of float
        Detectability index per window, >= 0, in multiples of the limit;
        ``inf`` allowed; NaN (unknown) gives NaN.
    pfa : float
        False-alarm probability per window of the detector, in (0, 1).

    Returns
    -------
    ndarray of float
        :math:`P_D` per entry, the shape of ``index`` (0-d for a scalar).

    Raises
    ------
    ParameterError
        If an index is negative or ``pfa`` is outside (0, 1).

    References
    ----------
    S. M. Kay, *Fundamentals of Statistical Signal Processing, Vol. II:
    Detection Theory*, Prentice Hall, 1998, ch. 4 (deterministic signals:
    matched filter and generalized matched filter).
    """
    from scipy.stats import norm

    d = np.asarray(index, dtype=float)
    if not 0.0 < pfa < 1.0:
        raise ParameterError(f"pfa must be in (0, 1); found {pfa!r}")
    neg = d < 0
    if neg.any():
        raise ParameterError(
            f"index must be >= 0 (a multiple of the detectability limit); found "
            f"{float(d[neg].ravel()[0])!r}"
        )
    z_limit = float(norm.ppf(0.999))
    z_pfa = float(norm.ppf(1.0 - pfa))
    with np.errstate(invalid="ignore"):
        arg = z_limit * np.sqrt(d) - z_pfa
    return np.asarray(norm.cdf(arg), dtype=float)
