"""Learned diagnosers for the closed loop: training data from closed-loop runs, and the fit.

The reconfiguration benchmark (:func:`fdi.reconfiguration.run_response_benchmark`)
runs every diagnoser online, one sample at a time.  A learned window
classifier of the harness (:func:`fdi.bench.registry.get_method`: the
``baselines`` come in through entry points, :mod:`fdi` never imports them)
enters the loop through :class:`~fdi.diagnosis.streaming.ProbaDiagnoser`,
deciding every sample through its streaming ``update`` (or, without one,
through :class:`~fdi.diagnosis.streaming.WindowDiagnoser` every hop); this
module trains one on closed-loop data of the benchmark's operating point:

* :func:`closed_loop_records` simulates the loop (maxon RE 40 at half its
  rated speed against a fifth of its rated torque, the motor's nominal PI, no
  reconfiguration) healthy and with each fault of
  :data:`~fdi.reconfiguration.response.BENCHMARK_FAULTS` at a random onset,
  and returns the runs as :class:`~fdi.data.Record`;
* :func:`learned_diagnoser` cuts them into labelled windows
  (:func:`fdi.data.window_record`, the window channels the harness uses,
  and :func:`fdi.data.onset_windows`, the windows just after each onset),
  fits the method with the record index as ``groups``, scores it on the
  windows of separate held-out records (other seeds: the split is by record,
  never by window), calibrates its reporting rule on those records and wraps
  it for the loop.

Seeds: the benchmark's scenarios use seeds ``0, 1, ...`` (``--seeds 5``:
0..4) and :func:`~fdi.reconfiguration.response.calibrate_motor_diagnoser`
uses ``1000, 1001, ...``; the training records here default to seeds
:data:`TRAIN_SEEDS` (5000..5007) and the held-out records to
:data:`HELDOUT_SEEDS` (5100..5103), disjoint from both, so neither the
noise nor the onsets of a benchmark run are ever seen in training.  The
faults themselves are the benchmark's (same kinds, modes and magnitudes at
the same operating point): the learned diagnosers are trained on the
distribution they are tested on, which favours them over the model-based
diagnoser (calibrated on fault-free data only); say so next to their results.
"""

from __future__ import annotations

import inspect
import math
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fdi._validation import check_choice, check_finite_number, check_int, check_positive
from fdi.bench.jobs import has_stream_api
from fdi.bench.registry import get_method
from fdi.control import speed_controller
from fdi.data.record import Record
from fdi.data.windows import STRADDLE_RULES, onset_windows, window_record
from fdi.diagnosis.streaming import (
    OracleDiagnoser,
    ProbaDiagnoser,
    WindowDiagnoser,
    confirm_decisions,
)
from fdi.exceptions import ParameterError
from fdi.reconfiguration.loop import simulate_closed_loop
from fdi.reconfiguration.policies import NoReconfiguration, default_policy
from fdi.reconfiguration.response import BENCHMARK_FAULTS, benchmark_scenario

__all__ = [
    "DEFAULT_LEARNED",
    "HELDOUT_SEEDS",
    "LEARNED_PARAMS",
    "TRAIN_SEEDS",
    "closed_loop_records",
    "learned_diagnoser",
    "train_learned_diagnosers",
    "training_seeds",
]

#: Scenario seeds of the training records (disjoint from the benchmark's and calibration's).
TRAIN_SEEDS: tuple[int, ...] = tuple(range(5000, 5008))
#: Scenario seeds of the held-out records that score the fitted model.
HELDOUT_SEEDS: tuple[int, ...] = tuple(range(5100, 5104))

_CLASSES = (0, 1, 2, 3, 4, 5)

#: Factory params of the learned diagnosers (the others: the method's defaults).  The SVM's
#: C was chosen by a record-wise 4-fold cross-validation (folds by seed) on the training
#: records only (window accuracy: C = 1: 0.89, 10: 0.98, 100: 1.00, 1000: 1.00).
LEARNED_PARAMS: dict[str, dict[str, Any]] = {"svm": {"C": 100.0}}
#: The learned diagnosers of the benchmark script and of ``fdi reproduce``.
DEFAULT_LEARNED = "lstm-fnn,svm"
#: How a learned diagnoser decides: every sample (its streaming ``update``) or every hop.
DECISION_MODES: tuple[str, ...] = ("sample", "window")
#: Confirmations tried for a per-sample diagnoser (``confirm=None``).
CONFIRM_CANDIDATES: tuple[int, ...] = (1, 2, 4, 8, 12, 16, 24, 32, 48, 64)
#: Smallest winning probabilities tried for a per-sample diagnoser (``confirm=None``).
MIN_PROBA_CANDIDATES: tuple[float, ...] = (0.0, 0.5, 0.7, 0.8, 0.9, 0.95, 0.99)
#: Healthy decisions (samples) before a per-sample diagnoser's reported fault returns to 0:
#: the residual bank's episode end (``clear_after`` of :func:`fdi.diagnosis.motor_diagnoser`).
CLEAR_AFTER = 400
#: Confirmations of a diagnoser deciding every hop (``confirm=None``).
WINDOW_CONFIRM = 3
#: Samples from a training record's onset to the end of its extra training windows
#: (:func:`fdi.data.onset_windows`): the windows a per-sample diagnoser sees soon after an
#: onset.  One setting for every method, chosen on the training and held-out seeds
#: (TRAIN_SEEDS, HELDOUT_SEEDS, with the reconfigured repeats) by the reporting
#: calibration's criterion, the mean over classes of the median isolation delay (held-out,
#: per class 1-5, ms).  SVM: 26.5, 26.8, 28.5, 27.5, 36.0 with these; 155, 127, 31, 125, 123
#: without; with 1, 2 and 4 added, the frozen reading is missed (window accuracy 0.99, 0.995,
#: 0.92).  LSTM-FNN, nearly a tie: 7.8, 16.5, 6.8, 6.8, 7.2 with these (mean 9.0); 6.0, 3.8,
#: 5.8, 7.0, 20.0 without (mean 8.5: the sensor bias sooner, the frozen reading later);
#: 12.0, 11.5, 13.8, 11.5, 15.0 with 1, 2 and 4 added (window accuracy 0.84).
ONSET_DELAYS: tuple[int, ...] = (16, 24, 32, 48, 64, 96, 128)


def _seeds(name: str, seeds: Any) -> tuple[int, ...]:
    if isinstance(seeds, (str, bytes)) or not isinstance(seeds, Sequence):
        raise TypeError(f"{name} must be a sequence of int; found {type(seeds).__name__}")
    out = []
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0:
            raise ParameterError(f"{name} must hold non-negative ints; found {s!r}")
        out.append(int(s))
    if not out:
        raise ParameterError(f"{name} must hold at least one seed; found none")
    if len(set(out)) != len(out):
        raise ParameterError(f"{name} must not repeat a seed; found {out!r}")
    return tuple(out)


def _classes(classes: Any) -> tuple[int, ...]:

    allowed = (0, *sorted(BENCHMARK_FAULTS))
    if isinstance(classes, (str, bytes)) or not isinstance(classes, Sequence):
        raise TypeError(f"classes must be a sequence of int; found {type(classes).__name__}")
    out = tuple(int(c) for c in classes if not isinstance(c, bool) and c in allowed)
    if len(out) != len(classes) or not out or len(set(out)) != len(out):
        raise ParameterError(
            f"classes must be distinct values among {allowed}; found {list(classes)!r}"
        )
    return out


def closed_loop_records(
    motor: Any,
    fs: float,
    *,
    seeds: Sequence[int],
    classes: Sequence[int] = _CLASSES,
    duration: float = 1.0,
    onset_range: tuple[float, float] = (0.25, 0.6),
    snr_db: float = 30.0,
    reconfigured: bool = False,
) -> list[Any]:
    """Closed-loop runs of the benchmark operating point, healthy and with one fault each.

    For every seed and class, one run of
    :func:`~fdi.reconfiguration.loop.simulate_closed_loop`: the scenario of
    the reconfiguration benchmark (constant setpoint ``0.5 w_rated``, load
    ``0.2 T_rated``, SNR ``snr_db``, scenario seed ``seed``: profiles and
    noise) under the motor's nominal PI controller with
    :class:`~fdi.reconfiguration.policies.NoReconfiguration`, and, for a
    class ``c != 0``, the fault ``BENCHMARK_FAULTS[c]`` at an onset drawn
    uniformly from ``onset_range`` by ``numpy.random.default_rng([seed, c])``
    (rounded to a sample).  Runs of one seed share their noise samples, as the
    benchmark's arms do.  With ``reconfigured``, every faulty run is
    repeated with the oracle diagnosis and the default policy
    (:func:`~fdi.reconfiguration.policies.default_policy`, reconfigured at
    the onset), so a classifier also sees the loop after its reconfiguration
    (the loop it diagnoses once a policy has acted).

    Use seeds disjoint from the benchmark's scenario seeds (0, 1, ...) and
    from the calibration seeds of
    :func:`~fdi.reconfiguration.response.calibrate_motor_diagnoser`
    (1000, 1001, ...): :data:`TRAIN_SEEDS` (5000..5007) and
    :data:`HELDOUT_SEEDS` (5100..5103) are.

    Parameters
    ----------
    motor : DCMotor
        The motor.
    fs : float
        Sampling rate in Hz.
    seeds : sequence of int
        Scenario seeds.
    classes : sequence of int
        Fault classes: 0 (healthy) and keys of ``BENCHMARK_FAULTS``.
    duration : float
        Length of every run in seconds.
    onset_range : (float, float)
        Range of the fault onsets in seconds, ``0 <= low <= high < duration``.
    snr_db : float
        Measurement SNR (eq. 10 of the seed paper).
    reconfigured : bool
        Add the oracle-reconfigured repeat of every faulty run.

    Returns
    -------
    list of Record
        :meth:`~fdi.reconfiguration.loop.ClosedLoopResult.to_record` of every
        run, seed-major (all classes of the first seed first; a faulty run's
        reconfigured repeat right after it).
    """
    fs = check_positive("fs", fs)
    seeds = _seeds("seeds", seeds)
    classes = _classes(classes)
    duration = check_positive("duration", duration)
    snr = check_finite_number("snr_db", snr_db)
    if isinstance(onset_range, (str, bytes)) or len(onset_range) != 2:
        raise ParameterError(f"onset_range must be a pair (low, high); found {onset_range!r}")
    lo = check_finite_number("onset_range", onset_range[0])
    hi = check_finite_number("onset_range", onset_range[1])
    if not 0.0 <= lo <= hi < duration:
        raise ParameterError(
            f"onset_range must satisfy 0 <= low <= high < duration = {duration:g} s; "
            f"found {onset_range!r}"
        )
    if not isinstance(reconfigured, bool):
        raise TypeError(f"reconfigured must be a bool; found {type(reconfigured).__name__}")
    out = []
    for seed in seeds:
        sigma = None
        for c in classes:
            onset = round(float(np.random.default_rng([seed, c]).uniform(lo, hi)) * fs) / fs
            sc = benchmark_scenario(motor, c, seed, fs, snr, duration, onset)
            if sigma is None:
                sigma = sc.noise_std(motor)  # depends on the seed only (fault-free loop)
            policies: list[Any] = [NoReconfiguration()]
            if reconfigured and c != 0:
                policies.append(default_policy())
            for policy in policies:
                res = simulate_closed_loop(
                    motor,
                    speed_controller(motor, fs),
                    OracleDiagnoser(sc.faults, fs, sc.n),
                    policy,
                    sc,
                    noise_std=sigma,
                )
                out.append(res.to_record())
    return out


def _windows(
    records: Sequence[Any], length: int, stride: int, straddle: str
) -> tuple[Any, Any, Any, Any]:

    Xs, ys, gs = [], [], []
    channels: tuple[str, ...] = ()
    for i, rec in enumerate(records):
        w = window_record(rec, length=length, stride=stride, straddle=straddle)
        Xs.append(w.X)
        ys.append(w.y)
        gs.append(np.full(w.y.size, i, dtype=np.int64))
        channels = w.channels
    return np.concatenate(Xs), np.concatenate(ys), np.concatenate(gs), channels


def _check_records(records: Any, fs: float) -> tuple[list[Any], list[Any]]:

    if isinstance(records, (str, bytes)) or not isinstance(records, Sequence) or len(records) != 2:
        raise TypeError(
            "records must be a pair (training records, held-out records); found "
            f"{type(records).__name__}"
        )
    out = []
    for name, recs in zip(("training", "held-out"), records, strict=True):
        recs = list(recs)
        if not recs or not all(isinstance(r, Record) for r in recs):
            raise TypeError(f"records: the {name} records must be a non-empty list of Record")
        bad = [r.fs for r in recs if r.fs != fs]
        if bad:
            raise ParameterError(
                f"records: the {name} records must be sampled at fs = {fs:g} Hz; found {bad[0]:g}"
            )
        out.append(recs)
    return out[0], out[1]


def _onset(rec: Any) -> tuple[int, int]:
    """Return the first fault onset of ``rec`` in samples and its class (healthy: length, 0)."""
    if not rec.faults:
        return rec.n_samples, 0
    k0 = round(min(f.onset for f in rec.faults) * rec.fs)
    return k0, int(rec.labels[k0])


def _loop_signals(rec: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Return what the loop hands a diagnoser: ``u`` (command, setpoint) and ``y``."""
    return np.column_stack([rec.u[:, 0], rec.reference]), rec.y


Reports = list[tuple[NDArray[np.int64], int, int]]


def _stream_reports(diag: Any, records: Sequence[Any]) -> Reports:
    """Stream each record through ``diag`` as the loop does; per record ``(reports, k0, c)``.

    ``reports`` is the class ``diag.update`` returned at every sample, ``k0``
    and ``c`` the onset and class of :func:`_onset`.
    """
    out = []
    for rec in records:
        u, y = _loop_signals(rec)
        diag.reset()
        rep = np.array([diag.update(u[k], y[k]) for k in range(rec.n_samples)], dtype=np.int64)
        out.append((rep, *_onset(rec)))
    diag.reset()
    return out


def _report_measures(reports: Reports) -> tuple[int, int, int, dict[int, list[float]]]:
    """Score the reports of :func:`_stream_reports` or :func:`_replay`.

    Returns the records with a fault reported before their onset, the
    fault-free samples with a fault reported, all fault-free samples, and,
    per class, the samples from the onset to the first report of the true
    class of each faulty record (``inf`` when never reported).
    """
    false_records = bad = total = 0
    lags: dict[int, list[float]] = {}
    for rep, k0, c in reports:
        wrong = int(np.count_nonzero(rep[:k0]))
        false_records += wrong > 0
        bad += wrong
        total += k0
        if c:
            hit = np.flatnonzero(rep[k0:] == c)
            lags.setdefault(c, []).append(float(hit[0]) if hit.size else math.inf)
    return false_records, bad, total, lags


def _stream_probabilities(
    diag: ProbaDiagnoser, records: Sequence[Any]
) -> list[tuple[NDArray[np.float64], int, int]]:
    """Stream ``records`` through ``diag`` as the loop does; keep every sample's probabilities.

    Returns, per record, ``(P, k0, c)``: the probabilities ``(n_samples,
    n_classes)`` (a row of NaN where the diagnoser made no decision) and the
    onset and class of :func:`_onset`.  The model's stream does not depend
    on the reporting rule, so every rule can be replayed on them.
    """
    runs = []
    for rec in records:
        u, y = _loop_signals(rec)
        diag.reset()
        P = np.full((rec.n_samples, diag.classes.size), np.nan)
        for k in range(rec.n_samples):
            diag.update(u[k], y[k])
            if diag.proba_ is not None:
                P[k] = diag.proba_
        runs.append((P, *_onset(rec)))
    diag.reset()
    return runs


def _replay(
    runs: Sequence[tuple[NDArray[np.float64], int, int]],
    classes: NDArray[np.int64],
    confirm: int,
    min_proba: float,
) -> Reports:
    """Replay one reporting rule on recorded probabilities (see :func:`_stream_probabilities`).

    Returns what :func:`_stream_reports` gives for a :class:`ProbaDiagnoser`
    with that rule, without streaming the model again.
    """
    return [
        (
            confirm_decisions(
                P,
                classes,
                confirm=confirm,
                min_proba=min_proba,
                below="healthy",
                clear_after=CLEAR_AFTER,
            ),
            k0,
            c,
        )
        for P, k0, c in runs
    ]


def _calibrate_reporting(
    classes: NDArray[np.int64], runs: Sequence[tuple[NDArray[np.float64], int, int]]
) -> tuple[int, float, dict[str, Any]]:
    """Choose ``confirm`` and ``min_proba`` of a per-sample diagnoser on held-out records.

    ``runs`` holds the probabilities of every sample of every held-out
    record (:func:`_stream_probabilities`); each pair of
    :data:`CONFIRM_CANDIDATES` x :data:`MIN_PROBA_CANDIDATES` is replayed on
    them (:func:`~fdi.diagnosis.streaming.confirm_decisions`, a decision
    below ``min_proba`` counting as healthy).  The pair taken has, in this
    order, the fewest records with a fault reported before their onset, the
    fewest faulty records whose class is never reported, the smallest mean
    over the fault classes of each class's median isolation delay (a missed
    record counting as infinite; a pooled median would let the slowest
    classes go unseen), then the larger ``confirm`` and the larger
    ``min_proba``.
    """
    scores = []
    for k in CONFIRM_CANDIDATES:
        for p in MIN_PROBA_CANDIDATES:
            false, _, _, delays = _report_measures(_replay(runs, classes, k, p))
            missed = sum(1 for d in delays.values() for x in d if not math.isfinite(x))
            per_class = [float(np.median(d)) for d in delays.values()]
            mean_delay = float(np.mean(per_class)) if per_class else 0.0
            scores.append((false, missed, mean_delay, -k, -p))
    false, missed, delay, k, p = min(scores)
    table = {f"confirm {-s[3]}, min_proba {-s[4]:g}": list(s[:3]) for s in scores}
    return (
        -k,
        -p,
        {
            "false_records": false,
            "missed_records": missed,
            "mean_class_delay_samples": delay,
            "grid (false records, missed records, mean class median delay in samples)": table,
        },
    )


def _accepts(fn: Any, name: str) -> bool:
    try:
        return name in inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False


def learned_diagnoser(
    method: str,
    motor: Any,
    fs: float,
    *,
    params: Mapping[str, Any] | None = None,
    seeds: Sequence[int] = TRAIN_SEEDS,
    heldout_seeds: Sequence[int] = HELDOUT_SEEDS,
    classes: Sequence[int] = _CLASSES,
    duration: float = 1.0,
    onset_range: tuple[float, float] = (0.25, 0.6),
    snr_db: float = 30.0,
    reconfigured: bool = True,
    window_s: float = 0.1,
    stride_s: float | None = None,
    straddle: str = "last",
    hop_s: float = 0.01,
    min_proba: float = 0.0,
    confirm: int | None = None,
    onset: str = "lag",
    decide: str = "sample",
    streams: int = 1,
    onset_delays: Sequence[int] | None = ONSET_DELAYS,
    random_state: int = 0,
    records: tuple[Sequence[Any], Sequence[Any]] | None = None,
) -> tuple[Any, dict[str, Any]]:
    """Train a registered window classifier on closed-loop records; wrap it for the loop.

    1. :func:`closed_loop_records` of ``seeds`` (training) and of
       ``heldout_seeds`` (scoring; must be disjoint from ``seeds``);
    2. windows of ``window_s`` (default 0.1 s, the ``paper`` preset's window,
       :mod:`fdi.datasets.motor`) every ``stride_s`` (default: the window, no
       overlap, as the presets cut them), labelled by ``straddle``, channels
       :func:`fdi.data.window_channels` of the records (current, supply
       voltage, speed, temperature, commanded voltage, setpoint);
    3. ``get_method(method).build(params)``, ``random_state`` set where the
       estimator has one left at None (as :func:`fdi.bench.jobs.run_job`
       does), ``fit(X, y, groups=record index)`` when ``fit`` takes groups
       (record-wise early stopping);
    4. window accuracy on the held-out records' windows: the most probable
       class of ``predict_proba`` (the rule of the diagnoser with
       ``min_proba = 0``) against the window label;
    5. the streaming isolation delay on the held-out faulty records (each
       streamed through the diagnoser as the loop would, under no
       reconfiguration) and, with ``onset="lag"``, the onset lag from it.

    Defaults.  Per-sample decisions, the onset windows and the reporting
    calibration were chosen on the training and held-out seeds
    (:data:`ONSET_DELAYS`).  ``straddle="last"``, ``confirm=3`` (of a
    diagnoser deciding every hop, :data:`WINDOW_CONFIRM`) and
    ``onset="lag"`` were chosen on validation scenarios of the response benchmark (seeds
    7000..7002, disjoint from the training, held-out, benchmark and
    calibration seeds), for LSTM-FNN and the SVM, among straddle {drop,
    last} x confirm {1, 3} x onset {window, lag} x training records with and
    without the reconfigured repeat: the fewest false diagnoses on healthy
    runs (none), then the smallest geometric mean over the fault classes of
    IAE(reconfigure) / IAE(oracle).  With ``"drop"`` the classifier never
    sees a window holding an onset and calls those windows anything (the
    SVM mostly a software fault), which triggers a wrong reconfiguration;
    ``confirm=1`` lets such one-decision blips through; the window-start
    onset made the drive-effectiveness re-estimate of the actuator and
    supply policies average up to a window of healthy samples in.  The
    reconfigured repeat did not help those diagnosers deciding every 10 ms
    enough to double the simulation; deciding every sample it does
    (``reconfigured=True``, the default): trained without it the LSTM-FNN
    took the compensated actuator loop for a frozen reading, its reports
    chattered between the two classes and reconfiguring on them raised the
    actuator fault's own IAE above no reconfiguration (median 2.2 against
    1.7 rad on the benchmark's seeds); trained with it, 1.10 against 1.72
    rad (supply sag 0.92 against 1.08) on validation seeds 2000..2004.

    Parameters
    ----------
    method : str
        Registry name (e.g. ``"svm"``, ``"knn"``, ``"lstm-fnn"``).
    motor : DCMotor
        The motor.
    fs : float
        Sampling rate in Hz.
    params : mapping, optional
        Keyword arguments of the method's factory.
    seeds, heldout_seeds : sequence of int
        Scenario seeds of the training and held-out records (module docstring).
    classes : sequence of int
        Classes of the records (0 and keys of ``BENCHMARK_FAULTS``).
    duration, onset_range, snr_db, reconfigured
        As in :func:`closed_loop_records` (``reconfigured`` for the training
        and the held-out records).
    window_s : float
        Window length in seconds.
    stride_s : float, optional
        Training-window stride in seconds (default ``window_s``).
    straddle : {"last", "drop", "majority"}
        Labelling rule of the training windows that straddle an onset
        (:func:`fdi.data.window_record`): ``"last"``, the class of the last
        sample (what a causal detector deciding at the window's end should
        report); ``"drop"`` leaves them out, as the harness does.  The
        held-out accuracy is always scored on pure windows (``"drop"``).
    hop_s : float
        Time between the decisions of a diagnoser deciding every hop
        (``decide="window"``), in seconds (default 10 ms, the hop of the
        harness's sliding-window delay, :mod:`fdi.bench.jobs`).
    min_proba, confirm
        As in :class:`~fdi.diagnosis.streaming.ProbaDiagnoser` and
        :class:`~fdi.diagnosis.streaming.WindowDiagnoser`.  ``confirm=None``:
        a per-sample diagnoser gets both calibrated on the held-out records
        (:func:`_calibrate_reporting`: no false report before any onset,
        then the fewest missed faults, then the shortest isolation; a
        decision below ``min_proba`` counts as healthy); one deciding every
        hop gets :data:`WINDOW_CONFIRM` and ``min_proba`` as given.
    onset : {"lag", "window"}
        The diagnoser's onset estimate: ``"window"``, the first sample of the
        episode's first window; ``"lag"``, the reporting sample minus a lag
        calibrated on the held-out records (each faulty one streamed through
        the diagnoser, with the same ``hop`` and ``confirm``; the largest lag
        from the onset to the first report of the true class, per class, so
        that the estimate errs early; a class never isolated there falls back
        to the window start).
    decide : {"sample", "window"}
        ``"sample"``: a fitted estimator with a streaming ``reset_stream()``
        / ``update(x_t)`` decides every sample
        (:class:`~fdi.diagnosis.streaming.ProbaDiagnoser`; a model whose
        ``stream_memory`` is ``"prefix"``, the LSTM-FNN, runs ``streams``
        staggered copies restarted every window); an estimator without one,
        and ``"window"``, decide every ``hop_s`` on a sliding window
        (:class:`~fdi.diagnosis.streaming.WindowDiagnoser`).
    streams : int
        Staggered copies of a ``"prefix"`` model (each costs one model step
        per sample).  The default 1 restarts one stream every window, so a
        decision rests on the 1 to ``window`` samples since the restart: on
        the held-out records (seeds 5100..5103, LSTM-FNN) 1, 2, 3 and 4
        streams all gave no false report and no missed fault, with median
        isolation delays per class of 6.5-9.5 ms (frozen reading 23 ms),
        7.3-8.3 (29), 11-12.5 (30) and 6.5-7.5 (30) ms: more streams cost
        more and bought nothing.
    onset_delays : sequence of int, optional
        Add to the training windows, for every faulty training record, the
        windows that end these many samples after its onset
        (:func:`fdi.data.onset_windows`; default :data:`ONSET_DELAYS`;
        ``None``: none).
    random_state : int
        Seed of the estimator where it takes one.
    records : (sequence of Record, sequence of Record), optional
        The training and held-out records, already simulated by
        :func:`closed_loop_records` of ``seeds`` and ``heldout_seeds`` (to
        share them between methods); default: simulate them here.  The
        caller vouches that they are the records of those seeds.

    Returns
    -------
    diagnoser : ProbaDiagnoser or WindowDiagnoser
        The fitted model, deciding every sample or every hop.
    info : dict
        ``method``, ``params``, ``window`` and ``hop`` (samples), ``channels``,
        ``train_records``, ``train_windows``, ``heldout_records``,
        ``heldout_windows``, ``heldout_accuracy``, ``heldout_recall`` (per
        class), ``heldout_isolation_delay_s`` (per class: the median over
        its held-out records, a record never isolated counting as ``inf``),
        ``onset_lag`` (per class, samples; empty with ``onset="window"``),
        ``decide``, ``confirm``, ``min_proba``, ``streams`` and
        ``restart_every`` (None for a diagnoser deciding every hop),
        ``heldout_false_report_rate`` (fraction of the held-out fault-free
        samples, before the onsets, with a fault reported),
        ``reporting_calibration`` (the grid of :func:`_calibrate_reporting`;
        empty unless calibrated),
        ``train_time_s`` (the fit), ``simulate_time_s`` (the records),
        ``seeds`` and ``heldout_seeds``.
    """
    fs = check_positive("fs", fs)
    if not isinstance(method, str):
        raise TypeError(f"method must be a registry name (str); found {type(method).__name__}")
    spec = get_method(method)
    if params is not None and not isinstance(params, Mapping):
        raise TypeError(f"params must be a mapping; found {type(params).__name__}")
    seeds = _seeds("seeds", seeds)
    heldout_seeds = _seeds("heldout_seeds", heldout_seeds)
    shared = sorted(set(seeds) & set(heldout_seeds))
    if shared:
        raise ParameterError(
            f"heldout_seeds must be disjoint from seeds (a record-wise split); found {shared} "
            "in both"
        )
    length = round(check_positive("window_s", window_s) * fs)
    if length < 2:
        raise ParameterError(f"window_s * fs must give at least 2 samples; found {length}")
    stride = length if stride_s is None else round(check_positive("stride_s", stride_s) * fs)
    hop = round(check_positive("hop_s", hop_s) * fs)
    if stride < 1 or hop < 1:
        raise ParameterError(
            f"stride_s and hop_s must be at least one sample (1/fs = {1 / fs:g} s); "
            f"found {stride_s!r} and {hop_s!r}"
        )
    check_choice("straddle", straddle, STRADDLE_RULES)
    check_choice("onset", onset, ("lag", "window"))
    check_choice("decide", decide, DECISION_MODES)
    streams = check_int("streams", streams, 1)
    if isinstance(random_state, bool) or not isinstance(random_state, (int, np.integer)):
        raise TypeError(f"random_state must be an int; found {type(random_state).__name__}")

    t0 = time.perf_counter()
    if records is None:
        train, held = (
            closed_loop_records(
                motor,
                fs,
                seeds=s,
                classes=classes,
                duration=duration,
                onset_range=onset_range,
                snr_db=snr_db,
                reconfigured=reconfigured,
            )
            for s in (seeds, heldout_seeds)
        )
    else:
        train, held = _check_records(records, fs)
    sim_time = time.perf_counter() - t0
    if length > min(r.n_samples for r in train + held):
        raise ParameterError(
            f"window_s = {window_s:g} s is longer than the records ({duration:g} s)"
        )
    X, y, g, channels = _windows(train, length, stride, straddle)
    if onset_delays is not None and len(onset_delays):
        Xo, yo, go = [], [], []
        for i, rec in enumerate(train):
            w = onset_windows(rec, length=length, delays=onset_delays)
            Xo.append(w.X)
            yo.append(w.y)
            go.append(np.full(w.y.size, i, dtype=np.int64))
        X, y, g = np.concatenate([X, *Xo]), np.concatenate([y, *yo]), np.concatenate([g, *go])
    Xh, yh, _, _ = _windows(held, length, length, "drop")
    if np.unique(y).size < 2:
        raise ParameterError(
            f"the training windows hold one class only ({np.unique(y).tolist()}); "
            "pass more classes"
        )

    est = spec.build(dict(params or {}))
    if hasattr(est, "get_params") and hasattr(est, "set_params"):
        ps = est.get_params(deep=False)
        if "random_state" in ps and ps["random_state"] is None:
            est.set_params(random_state=int(random_state))
    fit_kw = {"groups": g} if _accepts(est.fit, "groups") else {}
    t0 = time.perf_counter()
    est.fit(X, y, **fit_kw)
    train_time = time.perf_counter() - t0

    per_sample = decide == "sample" and has_stream_api(est)
    diag: Any
    calibration: dict[str, Any] = {}
    if per_sample:
        prefix = getattr(est, "stream_memory", "window") == "prefix"

        def make(k: int, p: float) -> ProbaDiagnoser:
            return ProbaDiagnoser(
                est,
                channels=channels,
                min_proba=p,
                below="healthy",
                confirm=k,
                clear_after=CLEAR_AFTER,
                restart_every=length if prefix else None,
                streams=min(streams, length) if prefix else 1,
            )

        # The held-out records are streamed once; the reporting rules are replayed.
        probe = make(1, 0.0)
        runs = _stream_probabilities(probe, held)
        if confirm is None:
            confirm, min_proba, calibration = _calibrate_reporting(probe.classes, runs)
        diag = make(confirm, min_proba)
        reports = _replay(runs, diag.classes, diag.confirm, diag.min_proba)
    else:
        confirm = WINDOW_CONFIRM if confirm is None else confirm
        diag = WindowDiagnoser(
            est,
            window=length,
            channels=channels,
            hop=hop,
            min_proba=min_proba,
            confirm=confirm,
        )
        reports = _stream_reports(diag, held)
    _, bad, total, lags = _report_measures(reports)
    false_rate = bad / total if total else 0.0
    delays = {c: float(np.median(v)) / fs for c, v in sorted(lags.items())}
    finite = {c: [x for x in v if math.isfinite(x)] for c, v in sorted(lags.items())}
    onset_lag = {c: int(max(v)) for c, v in finite.items() if v}
    if onset == "lag":
        diag.onset_lag = dict(onset_lag)
    proba = np.asarray(est.predict_proba(Xh), dtype=float)
    pred = diag.classes[np.argmax(proba, axis=1)]
    recall = {int(c): float(np.mean(pred[yh == c] == c)) for c in np.unique(yh)}
    info: dict[str, Any] = {
        "method": method,
        "params": dict(params or {}),
        "window": length,
        "stride": stride,
        "straddle": straddle,
        "reconfigured": reconfigured,
        "hop": hop if not per_sample else 1,
        "decide": "sample" if per_sample else "window",
        "confirm": int(confirm),
        "streams": getattr(diag, "streams", None),
        "restart_every": getattr(diag, "restart_every", None),
        "min_proba": float(min_proba),
        "heldout_false_report_rate": false_rate,
        "reporting_calibration": calibration,
        "channels": list(channels),
        "train_records": len(train),
        "train_windows": int(y.size),
        "heldout_records": len(held),
        "heldout_windows": int(yh.size),
        "heldout_accuracy": float(np.mean(pred == yh)),
        "heldout_recall": recall,
        "heldout_isolation_delay_s": delays,
        "onset": onset,
        "onset_lag": dict(onset_lag) if onset == "lag" else {},
        "train_time_s": train_time,
        "simulate_time_s": sim_time,
        "seeds": list(seeds),
        "heldout_seeds": list(heldout_seeds),
    }
    return diag, info


def training_seeds(*, quick: bool = False) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """Return the training and held-out scenario seeds of :func:`train_learned_diagnosers`.

    Parameters
    ----------
    quick : bool
        The first 4 of :data:`TRAIN_SEEDS` and the first 2 of
        :data:`HELDOUT_SEEDS` instead of all of them.

    Returns
    -------
    train, heldout : tuple of int
    """
    if not isinstance(quick, bool):
        raise TypeError(f"quick must be a bool; found {type(quick).__name__}")
    return (TRAIN_SEEDS[:4], HELDOUT_SEEDS[:2]) if quick else (TRAIN_SEEDS, HELDOUT_SEEDS)


def train_learned_diagnosers(
    methods: Sequence[str], motor: Any, fs: float, *, quick: bool = False
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Train each registry method of ``methods`` on one shared set of closed-loop records.

    The records of :data:`TRAIN_SEEDS` and :data:`HELDOUT_SEEDS` (``quick``: the
    first 4 and 2), each faulty run with its oracle-reconfigured repeat
    (:func:`closed_loop_records` with ``reconfigured=True``), are simulated
    once; each method gets :data:`LEARNED_PARAMS`.

    Returns
    -------
    diagnosers : dict of str to ProbaDiagnoser or WindowDiagnoser
        By method name.
    infos : list of dict
        :func:`learned_diagnoser`'s info per method, with ``simulate_time_s``.
    """
    if isinstance(methods, str):
        raise TypeError(f"methods must be a sequence of names; found the string {methods!r}")
    methods = list(methods)
    if not methods:
        return {}, []
    train_seeds, held_seeds = training_seeds(quick=quick)
    t0 = time.perf_counter()
    records = (
        closed_loop_records(motor, fs, seeds=train_seeds, reconfigured=True),
        closed_loop_records(motor, fs, seeds=held_seeds, reconfigured=True),
    )
    sim = time.perf_counter() - t0
    out: dict[str, Any] = {}
    infos = []
    for m in methods:
        diag, info = learned_diagnoser(
            m,
            motor,
            fs,
            params=LEARNED_PARAMS.get(m),
            seeds=train_seeds,
            heldout_seeds=held_seeds,
            records=records,
        )
        info["simulate_time_s"] = sim
        out[m] = diag
        infos.append(info)
    return out, infos
