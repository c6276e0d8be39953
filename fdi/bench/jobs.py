# Over 700 lines: one job's steps (data, fit, scores, metrics) share its windows and index.
"""One job of a suite: train/calibrate a method on a training split, score it on the test split.

A :class:`Job` is the full configuration of one cell of a suite's grid
(method, its parameters, preset, condition, SNR, seed, training size and the
metric switches).  Its :attr:`Job.key` is a SHA-256 of that configuration and
the package version, so a cached result is reused exactly when nothing that
could change it has changed.

:func:`run_job` does the work and returns a JSON-serialisable result:

* ``metrics``: accuracy (the paper's eq. 13), macro precision, recall and F1,
  window-level false-alarm rate (healthy windows called faulty) and
  missed-detection rate (faulty windows called healthy), one-vs-rest AUC per
  class and their macro mean, decision latency (median and p99 of
  ``perf_counter_ns`` around a one-window ``predict_proba`` in a warm
  process: ``latency_median_us``, ``latency_p99_us``), for a method with the
  streaming API (``reset_stream()`` and ``update(x_t)``, one sample
  ``(n_channels,)`` in, its class probabilities out) the per-sample latency
  the same way (``stream_latency_median_us``, ``stream_latency_p99_us``:
  the samples of a few consecutive test windows fed one at a time after
  ``reset_stream()``, the first window untimed to warm the stream) and
  ``has_stream_api`` (1 or 0; the per-sample metrics are absent where it
  is 0), FLOPs per decision (eq. 12 and an honest count, when the method
  reports them), training time and the training-set size; with ``delay``, the
  median detection delay on the faulty test records (a window sliding by
  10 ms; delay = end of the first window after the onset called faulty minus
  the onset) beside the reference detector's median delay on the paired runs
  (:func:`fdi.reference.reference_detector`);
* interval metrics: every score of :data:`INTERVAL_METRICS` with a 95 %
  percentile bootstrap interval over the test records
  (:func:`fdi.metrics.bootstrap_interval`, 1000 resamples of the records with
  replacement, generator seeded by ``[seed, 20]``) as ``<name>_ci_low`` and
  ``<name>_ci_high``.  The scores beside ``accuracy`` and
  ``missed_detection_rate`` use the test split's per-window detectability
  index ``D`` (``split.detectability``, in multiples of the Neyman-Pearson
  limit; NaN, or no such attribute, where it is unknown):
  ``accuracy_detectable`` on the healthy windows and the fault windows with
  ``D >= 1``, ``accuracy_strong`` on the fault windows with ``D >= 100``,
  ``undetectable_fault_windows`` (the number of fault windows with ``D < 1``),
  and the known-signature reference (``reference_accuracy``,
  ``reference_accuracy_detectable``, ``reference_accuracy_strong``,
  ``reference_missed_detection_rate``, ``reference_recall_class<c>``): the
  expected score of the ideal detector that knows each fault's signature and
  isolates perfectly once it detects, a healthy window being correct with
  probability ``1 - 1e-3`` and a fault window with
  :func:`fdi.metrics.detection_probability` of its index.  Where the index of
  a fault window is unknown, these are NaN, as is any score with no window in
  scope (``accuracy_strong`` without a fault window at ``D >= 100``);
* ``artefacts``: the confusion matrix, ROC curves, the training history (if
  the method keeps one), the diagnosed-vs-true timeline of one faulty
  test record (Figure 12) and ``windows``, the per-window outcome on the test
  split: lists ``record`` (record id), ``y`` (true class), ``pred``
  (predicted class) and ``detectability`` (the index, encoded by
  :func:`encode_index`: a finite index as a number, NaN (unknown) as
  ``null``, infinity as the string ``"inf"``; :func:`decode_index` reads it
  back and :func:`window_data` decodes the whole dict).

Training uses the train and validation records of the data set together
(the methods hold out their own early-stopping split; those that accept
``groups`` get the record ids so that split is by record too); the test
records are never seen before scoring.  A learning-curve job draws its
``train_records`` records stratified by record class with the job's seed.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import inspect
import json
import math
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fdi import __version__
from fdi.bench.registry import get_dataset
from fdi.data import window_record
from fdi.exceptions import JobError, ParameterError, ShapeError
from fdi.metrics import (
    bootstrap_interval,
    classification_summary,
    detection_probability,
    window_error_rates,
)
from fdi.reference import reference_detector

__all__ = [
    "BOOTSTRAP_RESAMPLES",
    "DETECTABLE_AT",
    "INTERVAL_METRICS",
    "REFERENCE_PFA",
    "STRONG_AT",
    "Job",
    "decode_index",
    "describe_job",
    "encode_index",
    "has_stream_api",
    "load_job_dataset",
    "run_job",
    "window_data",
    "window_values",
]

_DELAY_HOP_S = 0.010
_LATENCY_REPEATS = 30
#: Test windows whose samples feed the per-sample latency (the first one warms up).
_STREAM_WINDOWS = 4
_ROC_POINTS = 60

#: A fault window is detectable when its index is at least this multiple of the limit.
DETECTABLE_AT = 1.0
#: A fault window is strongly detectable from this multiple of the limit on.
STRONG_AT = 100.0
#: False-alarm probability per window of the known-signature reference detector.
REFERENCE_PFA = 1e-3
#: Bootstrap resamples of the test records behind every ``_ci_low``/``_ci_high``.
BOOTSTRAP_RESAMPLES = 1000
#: The scores that get a bootstrap interval (``<name>_ci_low``, ``<name>_ci_high``).
INTERVAL_METRICS = (
    "accuracy",
    "accuracy_detectable",
    "accuracy_strong",
    "missed_detection_rate",
    "reference_accuracy",
    "reference_accuracy_detectable",
    "reference_accuracy_strong",
    "reference_missed_detection_rate",
)
_WINDOW_KEYS = ("record", "y", "pred", "detectability")


@dataclass(frozen=True)
class Job:
    """The full configuration of one suite cell (see the module docstring)."""

    suite: str
    study: str
    method: str
    label: str
    params: dict[str, Any] = field(default_factory=dict)
    preset: str = "paper"
    condition: str = "nominal"
    snr_db: float | str | None = "default"
    seed: int = 0
    train_records: int | str = "all"
    latency: bool = True
    delay: bool = True

    def config(self) -> dict[str, Any]:
        """Return what determines the result (not the label or the suite's name)."""
        d = asdict(self)
        for k in ("suite", "study", "label"):
            d.pop(k)
        return d

    @property
    def key(self) -> str:
        """SHA-256 (hex, 24 characters) of the configuration and the package version."""
        blob = json.dumps(
            {"config": self.config(), "fdi": __version__}, sort_keys=True, default=str
        )
        return hashlib.sha256(blob.encode()).hexdigest()[:24]

    @property
    def snr_label(self) -> str:
        """The SNR as written in tables (``default`` resolved by the data set)."""
        return "none" if self.snr_db is None else str(self.snr_db)


@functools.lru_cache(maxsize=3)
def load_job_dataset(preset: str, seed: int, snr_db: float | str | None, condition: str) -> Any:
    """Return the data set of a job, memoised per process (jobs of a grid share it).

    ``preset`` names a registered data set (:func:`fdi.bench.registry.get_dataset`).
    """
    return get_dataset(preset).loader(seed=seed, snr_db=snr_db, condition=condition)


@functools.lru_cache(maxsize=3)
def _reference_delays(
    preset: str, seed: int, snr_db: float | str | None, condition: str
) -> dict[int, float]:
    """Reference-detector delay of every faulty test record, on the split's paired runs."""
    ds = load_job_dataset(preset, seed, snr_db, condition)
    out: dict[int, float] = {}
    paired = getattr(ds.test, "paired", ())
    # The reference test needs measurement noise and the paired fault-free runs,
    # which the data set carries (none for data sets without them).
    if ds.snr_db is None or len(paired) != len(ds.test.records):
        return out
    ids = [int(g) for g in dict.fromkeys(ds.test.groups.tolist())]
    for rid, faulty, twin in zip(ids, ds.test.records, paired, strict=True):
        if faulty.faults and twin is not None:
            out[rid] = reference_detector(twin, faulty).delay
    return out


def encode_index(index: Any) -> list[float | str | None]:
    """Encode a detectability index as JSON-safe values (module docstring).

    Parameters
    ----------
    index : array_like of float, shape (n_windows,)
        The per-window index; NaN where unknown, ``inf`` allowed.

    Returns
    -------
    list
        A finite value as a float, NaN as None, ``inf`` as ``"inf"`` and
        ``-inf`` as ``"-inf"``.
    """
    out: list[float | str | None] = []
    for v in np.asarray(index, dtype=float).ravel().tolist():
        if math.isnan(v):
            out.append(None)
        elif math.isinf(v):
            out.append("inf" if v > 0 else "-inf")
        else:
            out.append(v)
    return out


def decode_index(values: Any) -> NDArray[np.float64]:
    """Decode what :func:`encode_index` wrote (and the float forms JSON readers give).

    Parameters
    ----------
    values : sequence
        Numbers; None or ``"nan"`` for NaN; ``"inf"``, ``"+inf"``,
        ``"Infinity"`` (any case) for infinity and their negatives; float NaN
        and infinity as ``json`` reads ``NaN`` and ``Infinity``.

    Returns
    -------
    ndarray of float, shape (n,)

    Raises
    ------
    ParameterError
        If an entry is neither a number, None nor a recognised string.
    """
    if values is None or isinstance(values, str | bytes):
        raise ParameterError(
            f"the detectability index must be a list; found {type(values).__name__}"
        )
    out = np.empty(len(values))
    for i, v in enumerate(values):
        if v is None:
            out[i] = math.nan
        elif isinstance(v, bool):
            raise ParameterError(f"detectability entry {i} is a bool ({v!r}); expected a number")
        elif isinstance(v, int | float | np.integer | np.floating):
            out[i] = float(v)
        elif isinstance(v, str):
            try:
                out[i] = float(v.strip().lower().replace("infinity", "inf"))
            except ValueError:
                raise ParameterError(
                    f"detectability entry {i} is {v!r}; expected a number, null or 'inf'"
                ) from None
        else:
            raise ParameterError(
                f"detectability entry {i} is a {type(v).__name__}; expected a number, null "
                "or 'inf'"
            )
    return out


def window_data(artefacts: Any) -> dict[str, NDArray[Any]] | None:
    """Decode the ``windows`` artefact of a job result; None when it has none.

    Parameters
    ----------
    artefacts : dict
        A result's ``artefacts`` (or the ``windows`` dict itself).

    Returns
    -------
    dict or None
        ``record``, ``y``, ``pred`` (int arrays) and ``detectability``
        (float array, NaN where unknown), all of one length.

    Raises
    ------
    ParameterError
        If the lists differ in length or an entry cannot be decoded.
    """
    if not isinstance(artefacts, dict):
        return None
    w = artefacts.get("windows", artefacts)
    if not isinstance(w, dict) or not all(k in w for k in ("record", "y", "pred")):
        return None
    n = len(w["y"])
    det = w.get("detectability")
    out = {
        "record": np.asarray(w["record"], dtype=np.int64),
        "y": np.asarray(w["y"], dtype=np.int64),
        "pred": np.asarray(w["pred"], dtype=np.int64),
        "detectability": np.full(n, math.nan) if det is None else decode_index(det),
    }
    bad = {k: v.shape[0] for k, v in out.items() if v.ndim != 1 or v.shape[0] != n}
    if bad:
        raise ParameterError(
            f"the windows artefact's lists must all have {n} entries (as 'y'); found {bad}"
        )
    return out


def window_values(
    name: str, y: Any, pred: Any, index: Any
) -> tuple[NDArray[np.float64], NDArray[np.bool_]] | None:
    """Return the per-window values of one score and the windows it is taken over.

    The score is the mean of the returned values (module docstring); its
    bootstrap interval resamples the records of the windows in the mask.

    Parameters
    ----------
    name : str
        ``accuracy``, ``missed_detection_rate``, ``false_alarm_rate``,
        ``recall_class<c>``, ``accuracy_detectable``, ``accuracy_strong`` or
        one of the reference scores ``reference_accuracy``,
        ``reference_accuracy_detectable``, ``reference_accuracy_strong``,
        ``reference_missed_detection_rate``, ``reference_recall_class<c>``.
    y, pred : array_like of int, shape (n_windows,)
        True and predicted class (``pred`` is not used by the reference scores).
    index : array_like of float, shape (n_windows,)
        Detectability index in multiples of the limit, NaN where unknown.

    Returns
    -------
    (values, mask) or None
        ``values`` (floats, one per window in ``mask``) and the boolean
        ``mask`` of the windows in scope; None when the score needs the index
        and the index of a fault window is unknown (NaN).

    Raises
    ------
    ParameterError
        For an unknown score name.
    ShapeError
        If the arrays differ in length.
    """
    yt = np.asarray(y).astype(np.int64)
    yp = np.asarray(pred)
    d = np.asarray(index, dtype=float)
    if yt.ndim != 1 or yp.shape != yt.shape or d.shape != yt.shape:
        raise ShapeError(
            f"y, pred and index must be 1-D of one length; found {yt.shape}, {yp.shape}, {d.shape}"
        )
    fault = yt != 0
    reference = name.startswith("reference_")
    base = name.removeprefix("reference_")
    recall_of: int | None = None
    if base.startswith("recall_class"):
        try:
            recall_of = int(base.removeprefix("recall_class"))
        except ValueError:
            raise ParameterError(
                f"unknown score {name!r}: recall_class needs a class number"
            ) from None
    needs_index = reference or base in ("accuracy_detectable", "accuracy_strong")
    if base in ("accuracy", "accuracy_detectable"):
        mask = np.ones(yt.shape, dtype=bool)
    elif base in ("accuracy_strong", "missed_detection_rate"):
        mask = fault.copy()
    elif base == "false_alarm_rate" and not reference:
        mask = ~fault
    elif recall_of is not None:
        mask = yt == recall_of
    else:
        raise ParameterError(
            f"unknown score {name!r}; expected accuracy, accuracy_detectable, accuracy_strong, "
            "missed_detection_rate, false_alarm_rate or recall_class<c>, optionally prefixed "
            "by 'reference_' (not false_alarm_rate)"
        )
    if needs_index:
        if np.isnan(d[fault]).any():
            return None
        if base == "accuracy_detectable":
            mask &= ~fault | (d >= DETECTABLE_AT)
        elif base == "accuracy_strong":
            mask &= d >= STRONG_AT
    if reference:
        p = np.full(yt.shape, 1.0 - REFERENCE_PFA)
        p[fault] = detection_probability(d[fault], pfa=REFERENCE_PFA)
        # Correct: no alarm on a healthy window, a detection (then the true class) on a fault.
        v = 1.0 - p if base == "missed_detection_rate" else p
    elif base == "missed_detection_rate":
        v = (yp == 0).astype(float)
    elif base == "false_alarm_rate":
        v = (yp != 0).astype(float)
    elif recall_of is not None:
        v = (yp == recall_of).astype(float)
    else:
        v = (yp == yt).astype(float)
    return np.asarray(v[mask], dtype=float), mask


def _subsample(
    X: NDArray[Any], y: NDArray[Any], g: NDArray[Any], n: int, seed: int
) -> tuple[NDArray[Any], NDArray[Any], NDArray[Any]]:
    """``n`` records stratified by record class (the largest window class of a record)."""
    recs = np.unique(g)
    if n > recs.size:
        raise ParameterError(f"train_records={n} exceeds the {recs.size} training records")
    rclass = np.array([y[g == r].max() for r in recs])
    rng = np.random.default_rng([seed, 11])
    classes = np.unique(rclass)
    # At least one record per class when n allows, the rest proportionally.
    chosen: list[int] = []
    pools = {c: list(rng.permutation(recs[rclass == c])) for c in classes}
    while len(chosen) < n:
        for c in classes:
            if pools[c] and len(chosen) < n:
                chosen.append(int(pools[c].pop()))
    keep = np.isin(g, chosen)
    return X[keep], y[keep], g[keep]


def _accepts(fn: Any, name: str) -> bool:
    try:
        return name in inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False


def _scores(est: Any, X: NDArray[Any]) -> NDArray[Any] | None:
    if hasattr(est, "predict_proba"):
        try:
            return np.asarray(est.predict_proba(X), dtype=float)
        except (AttributeError, NotImplementedError):
            pass
    if hasattr(est, "decision_function"):
        s = np.asarray(est.decision_function(X), dtype=float)
        return s if s.ndim == 2 else None
    return None


def _roc(y: NDArray[Any], scores: NDArray[Any] | None, classes: NDArray[Any]) -> dict[str, Any]:
    from sklearn.metrics import roc_auc_score, roc_curve

    out: dict[str, Any] = {"curves": {}, "auc": {}}
    if scores is None or scores.shape[1] != classes.size:
        return out
    for j, c in enumerate(classes):
        pos = y == c
        if pos.all() or not pos.any():
            continue
        fpr, tpr, _ = roc_curve(pos, scores[:, j])
        if fpr.size > _ROC_POINTS:
            grid = np.linspace(0.0, 1.0, _ROC_POINTS)
            tpr = np.interp(grid, fpr, tpr)
            fpr = grid
        out["curves"][str(int(c))] = {"fpr": fpr.tolist(), "tpr": tpr.tolist()}
        out["auc"][str(int(c))] = float(roc_auc_score(pos, scores[:, j]))
    return out


def _latency(est: Any, X: NDArray[Any]) -> dict[str, float]:
    """Median and p99 of one-window decisions, warm, in microseconds."""
    fn = est.predict_proba if hasattr(est, "predict_proba") else est.predict
    one = [X[i : i + 1] for i in range(min(len(X), _LATENCY_REPEATS))]
    for w in one[:3]:
        fn(w)
    ts = []
    for _ in range(max(1, _LATENCY_REPEATS // len(one))):
        for w in one:
            t0 = time.perf_counter_ns()
            fn(w)
            ts.append(time.perf_counter_ns() - t0)
    a = np.asarray(ts, dtype=float) / 1e3
    return {
        "latency_median_us": float(np.median(a)),
        "latency_p99_us": float(np.quantile(a, 0.99)),
    }


def has_stream_api(est: Any) -> bool:
    """Return whether ``est`` has the per-sample API: ``reset_stream()`` and ``update(x_t)``."""
    return callable(getattr(est, "reset_stream", None)) and callable(getattr(est, "update", None))


def _stream_latency(est: Any, X: NDArray[Any]) -> dict[str, float]:
    """Median and p99 of one-sample ``update`` calls, warm, in microseconds.

    After ``reset_stream()`` the samples of the first :data:`_STREAM_WINDOWS`
    test windows are fed one at a time, in order; the first window's
    samples warm the stream up untimed, each later call is timed with
    ``perf_counter_ns`` (a single test window is fed twice).  Without the
    API, or when ``reset_stream()`` refuses the fitted configuration
    (:class:`~fdi.exceptions.ParameterError` or :class:`NotImplementedError`,
    e.g. a classifier fitted without probabilities), only
    ``has_stream_api = 0`` is returned; any other error propagates.
    """
    if not has_stream_api(est):
        return {"has_stream_api": 0.0}
    n = max(1, min(len(X), _STREAM_WINDOWS))
    windows = [X[i] for i in range(n)] if n > 1 else [X[0], X[0]]
    try:
        est.reset_stream()
    except (ParameterError, NotImplementedError):
        return {"has_stream_api": 0.0}
    for x in windows[0]:
        est.update(x)
    ts = []
    for w in windows[1:]:
        for x in w:
            t0 = time.perf_counter_ns()
            est.update(x)
            ts.append(time.perf_counter_ns() - t0)
    a = np.asarray(ts, dtype=float) / 1e3
    return {
        "has_stream_api": 1.0,
        "stream_latency_median_us": float(np.median(a)),
        "stream_latency_p99_us": float(np.quantile(a, 0.99)),
    }


def _flops(est: Any) -> dict[str, float]:
    if not hasattr(est, "flops"):
        return {}
    try:
        f = est.flops()
    except (TypeError, ValueError, AttributeError):
        return {}
    if isinstance(f, dict):
        out = {}
        for k, v in f.items():
            if isinstance(v, (int, float)):
                out[f"flops_{k}"] = float(v)
        return out
    return {"flops": float(f)}


def _sliding(ds: Any, est: Any, records: list[Any]) -> list[dict[str, Any]]:
    """Predict a window sliding by 10 ms over each record (delay and Figure 12)."""
    hop = max(1, round(_DELAY_HOP_S * ds.fs))
    out = []
    for rec in records:
        w = window_record(rec, length=ds.window_len, stride=hop, straddle="last")
        pred = np.asarray(est.predict(w.X))
        t_end = (w.start + ds.window_len) / ds.fs
        out.append({"record": rec, "t": t_end, "pred": pred, "true": w.y})
    return out


def _test_index(split: Any, n: int) -> NDArray[np.float64]:
    """Return the split's per-window detectability index (all NaN when it has none)."""
    det = getattr(split, "detectability", None)
    if det is None:
        return np.full(n, math.nan)
    d = np.asarray(det, dtype=float)
    if d.shape != (n,):
        raise ParameterError(
            f"the test split's detectability must have shape ({n},), one value per window; "
            f"found {d.shape}"
        )
    return d


def _interval_metrics(
    y: NDArray[Any],
    pred: NDArray[Any],
    index: NDArray[np.float64],
    records: NDArray[Any],
    seed: int,
) -> dict[str, float]:
    """Bootstrap intervals, the detectability-dependent scores and the reference's scores."""
    out: dict[str, float] = {}
    for name in INTERVAL_METRICS:
        got = window_values(name, y, pred, index)
        est = lo = hi = math.nan
        if got is not None and got[0].size:
            v, mask = got
            # One seed for every score: each is resampled the same way.
            est, lo, hi = bootstrap_interval(
                v, records[mask], n_resamples=BOOTSTRAP_RESAMPLES, seed=[seed, 20]
            )
        out[name] = est
        out[f"{name}_ci_low"] = lo
        out[f"{name}_ci_high"] = hi
    fault = y != 0
    unknown = bool(np.isnan(index[fault]).any())
    out["undetectable_fault_windows"] = (
        math.nan if unknown else float(np.sum(fault & (index < DETECTABLE_AT)))
    )
    for c in np.unique(y):
        got = window_values(f"reference_recall_class{int(c)}", y, pred, index)
        out[f"reference_recall_class{int(c)}"] = (
            math.nan if got is None else float(np.mean(got[0]))
        )
    return out


def describe_job(job: Job) -> str:
    """Return a one-line description of ``job`` for error messages.

    It names the method, the job's key and the cells of the grid that
    select its data (suite, preset, condition, seed, SNR, training size).
    """
    return (
        f"method {job.method!r} in job {job.key} (suite {job.suite!r}, preset {job.preset!r}, "
        f"condition {job.condition!r}, seed {job.seed}, snr_db {job.snr_label}, "
        f"train_records {job.train_records})"
    )


@contextlib.contextmanager
def _method_call(job: Job, what: str) -> Iterator[None]:
    """Turn any error of the method's ``what`` into a :class:`JobError` naming method and job."""
    try:
        yield
    except JobError:
        raise
    except Exception as exc:
        raise JobError(f"{describe_job(job)}: {what} raised {type(exc).__name__}: {exc}") from exc


def _check_labels(job: Job, what: str, pred: Any, n: int) -> NDArray[np.int64]:
    """Return ``pred`` as int64 class labels, or raise :class:`JobError` if it is none."""
    a = np.asarray(pred)
    problem = None
    if a.shape != (n,):
        problem = f"shape {a.shape}, expected ({n},), one label per window"
    elif a.dtype.kind not in "biuf":
        problem = f"dtype {a.dtype}, expected integer class labels"
    elif a.dtype.kind == "f" and not np.isfinite(a).all():
        bad = int(np.sum(~np.isfinite(a)))
        problem = f"{bad} non-finite value(s) (NaN or inf), expected integer class labels"
    elif a.dtype.kind == "f" and not np.array_equal(a, np.round(a)):
        problem = "non-integer values, expected integer class labels"
    if problem is not None:
        raise JobError(f"{describe_job(job)}: {what} returned {problem}")
    return a.astype(np.int64)


def run_job(job: Job, factory: Any) -> dict[str, Any]:
    """Train and score one job; return the JSON-serialisable result (module docstring).

    Parameters
    ----------
    job : Job
        The configuration.
    factory : callable
        The method's factory (``factory(**job.params)``), passed in rather than
        looked up so a method registered in the parent process also runs in
        worker processes.

    Raises
    ------
    JobError
        If the method's factory, ``fit``, ``predict`` (or ``predict_proba``,
        ``decision_function``) raises, or ``predict`` returns anything but one
        finite integer class label per window; the message names the method,
        the job and the original error.
    """
    from sklearn.base import clone

    t_job = time.perf_counter()
    ds = load_job_dataset(job.preset, job.seed, job.snr_db, job.condition)
    X = np.concatenate([ds.train.X, ds.val.X])
    y = np.concatenate([ds.train.y, ds.val.y])
    g = np.concatenate([ds.train.groups, ds.val.groups])
    if job.train_records != "all":
        X, y, g = _subsample(X, y, g, int(job.train_records), job.seed)
    with _method_call(job, "the factory"):
        est = factory(**job.params)
        if hasattr(est, "get_params"):
            ps = est.get_params(deep=False)
            if "random_state" in ps and ps["random_state"] is None:
                est.set_params(random_state=job.seed)
            est = clone(est)
    kw = {"groups": g} if _accepts(est.fit, "groups") else {}
    t0 = time.perf_counter()
    with _method_call(job, "fit"):
        est.fit(X, y, **kw)
    train_time = time.perf_counter() - t0

    classes = np.arange(len(ds.class_names))
    Xt, yt = ds.test.X, ds.test.y
    t0 = time.perf_counter()
    with _method_call(job, "predict"):
        raw = est.predict(Xt)
    predict_time = time.perf_counter() - t0
    pred = _check_labels(job, "predict", raw, len(yt))
    with _method_call(job, "predict_proba/decision_function"):
        scores = _scores(est, Xt)
    est_classes = np.asarray(getattr(est, "classes_", classes))
    if scores is not None and scores.shape[1] == est_classes.size != classes.size:
        full = np.zeros((scores.shape[0], classes.size))
        full[:, est_classes.astype(int)] = scores
        scores = full
    summary = classification_summary(yt, pred, labels=classes.tolist())
    metrics: dict[str, float] = {
        "accuracy": summary["accuracy"],
        "precision_macro": summary["precision_macro"],
        "recall_macro": summary["recall_macro"],
        "f1_macro": summary["f1_macro"],
        **window_error_rates(pred, yt),
        "train_time_s": train_time,
        "predict_time_s": predict_time,
        "train_windows": float(len(y)),
        "train_records": float(np.unique(g).size),
        "test_windows": float(len(yt)),
    }
    for c in classes:
        sel = yt == c
        if sel.any():
            metrics[f"recall_class{int(c)}"] = float(np.mean(pred[sel] == c))
    roc = _roc(yt, scores, classes)
    if roc["auc"]:
        metrics["auc_macro"] = float(np.mean(list(roc["auc"].values())))
        for c, a in roc["auc"].items():
            metrics[f"auc_class{c}"] = a
    index = _test_index(ds.test, len(yt))
    metrics.update(_interval_metrics(yt, pred, index, np.asarray(ds.test.groups), job.seed))
    if job.latency:
        with _method_call(job, "predict (latency)"):
            metrics.update(_latency(est, Xt))
        with _method_call(job, "reset_stream/update (per-sample latency)"):
            metrics.update(_stream_latency(est, Xt))
    with _method_call(job, "flops"):
        metrics.update(_flops(est))

    timeline: dict[str, Any] = {}
    if job.delay:
        faulty = [r for r in ds.test.records if r.faults]
        with _method_call(job, "predict (sliding window)"):
            slid = _sliding(ds, est, faulty)
        for sl in slid:
            sl["pred"] = _check_labels(
                job, "predict (sliding window)", sl["pred"], len(sl["true"])
            )
        delays = []
        for s in slid:
            onset = min(f.onset for f in s["record"].faults)
            hit = np.flatnonzero((s["t"] >= onset) & (s["pred"] != 0))
            delays.append(float(s["t"][hit[0]] - onset) if hit.size else math.inf)
        if delays:
            d = np.asarray(delays)
            metrics["delay_median_s"] = float(np.median(d))
            metrics["detected_fraction"] = float(np.mean(np.isfinite(d)))
            ref = _reference_delays(job.preset, job.seed, job.snr_db, job.condition)
            if ref:
                metrics["reference_delay_median_s"] = float(np.median(list(ref.values())))
            s0 = slid[0]
            timeline = {
                "t": s0["t"].tolist(),
                "pred": s0["pred"].astype(int).tolist(),
                "true": s0["true"].astype(int).tolist(),
                "faults": [f.to_dict() for f in s0["record"].faults],
            }
    history = getattr(est, "history_", None)
    hist = (
        {k: [float(v) for v in vs] for k, vs in history.items()}
        if isinstance(history, dict)
        else {}
    )
    return {
        "key": job.key,
        "job": asdict(job),
        "metrics": metrics,
        "artefacts": {
            "confusion": summary["confusion"],
            "labels": summary["labels"],
            "class_names": list(ds.class_names),
            "roc": roc["curves"],
            "history": hist,
            "timeline": timeline,
            "windows": {
                "record": np.asarray(ds.test.groups).astype(int).tolist(),
                "y": np.asarray(yt).astype(int).tolist(),
                "pred": pred.astype(int).tolist(),
                "detectability": encode_index(index),
            },
        },
        "snr_db_resolved": ds.snr_db,
        "wall_time_s": time.perf_counter() - t_job,
    }
