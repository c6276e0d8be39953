"""Learned diagnosers for the closed loop: training data from closed-loop runs, and the fit.

The reconfiguration benchmark (:func:`fdi.reconfiguration.run_response_benchmark`)
runs every diagnoser online, one sample at a time.  A learned window
classifier of the harness (:func:`fdi.bench.registry.get_method`: the
``baselines`` come in through entry points, :mod:`fdi` never imports them)
enters the loop through :class:`~fdi.diagnosis.streaming.WindowDiagnoser`;
this module trains one on closed-loop data of the benchmark's operating point:

* :func:`closed_loop_records` simulates the loop (maxon RE 40 at half its
  rated speed against a fifth of its rated torque, the motor's nominal PI, no
  reconfiguration) healthy and with each fault of
  :data:`~fdi.reconfiguration.response.BENCHMARK_FAULTS` at a random onset,
  and returns the runs as :class:`~fdi.data.Record`;
* :func:`learned_diagnoser` cuts them into labelled windows
  (:func:`fdi.data.window_record`, the window channels the harness uses),
  fits the method with the record index as ``groups``, scores it on the
  windows of separate held-out records (other seeds: the split is by record,
  never by window) and wraps it in a ``WindowDiagnoser``.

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

from fdi._validation import check_choice, check_finite_number, check_positive
from fdi.bench.registry import get_method
from fdi.control import speed_controller
from fdi.data.record import Record
from fdi.data.windows import STRADDLE_RULES, window_record
from fdi.diagnosis.streaming import OracleDiagnoser, WindowDiagnoser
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


def _stream_lags(diag: Any, records: Sequence[Any]) -> dict[int, list[float]]:
    """Return the samples from the onset to the first report of the true class, per record.

    Each record is streamed through ``diag`` as the loop does (``u`` = command and
    setpoint, ``y`` = the measured channels); ``inf`` when the class is never reported.
    """
    out: dict[int, list[float]] = {}
    for rec in records:
        if not rec.faults:
            continue
        k0 = round(min(f.onset for f in rec.faults) * rec.fs)
        c = int(rec.labels[k0])
        u = np.column_stack([rec.u[:, 0], rec.reference])
        diag.reset()
        lag = math.inf
        for k in range(rec.n_samples):
            if diag.update(u[k], rec.y[k]) == c and k >= k0:
                lag = float(k - k0)
                break
        out.setdefault(c, []).append(lag)
    diag.reset()
    return out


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
    reconfigured: bool = False,
    window_s: float = 0.1,
    stride_s: float | None = None,
    straddle: str = "last",
    hop_s: float = 0.01,
    min_proba: float = 0.0,
    confirm: int = 3,
    onset: str = "lag",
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

    Defaults.  ``straddle="last"``, ``confirm=3`` and ``onset="lag"`` were
    chosen on validation scenarios of the response benchmark (seeds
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
    reconfigured repeat did not help enough to double the simulation.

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
        Time between the diagnoser's decisions in seconds (default 10 ms, the
        hop of the harness's sliding-window delay, :mod:`fdi.bench.jobs`).
    min_proba, confirm
        As in :class:`~fdi.diagnosis.streaming.WindowDiagnoser`.
    onset : {"lag", "window"}
        The diagnoser's onset estimate: ``"window"``, the first sample of the
        episode's first window; ``"lag"``, the reporting sample minus a lag
        calibrated on the held-out records (each faulty one streamed through
        the diagnoser, with the same ``hop`` and ``confirm``; the largest lag
        from the onset to the first report of the true class, per class, so
        that the estimate errs early; a class never isolated there falls back
        to the window start).
    random_state : int
        Seed of the estimator where it takes one.
    records : (sequence of Record, sequence of Record), optional
        The training and held-out records, already simulated by
        :func:`closed_loop_records` of ``seeds`` and ``heldout_seeds`` (to
        share them between methods); default: simulate them here.  The
        caller vouches that they are the records of those seeds.

    Returns
    -------
    diagnoser : WindowDiagnoser
        The fitted model on a sliding window.
    info : dict
        ``method``, ``params``, ``window`` and ``hop`` (samples), ``channels``,
        ``train_records``, ``train_windows``, ``heldout_records``,
        ``heldout_windows``, ``heldout_accuracy``, ``heldout_recall`` (per
        class), ``heldout_isolation_delay_s`` (per class: the median over
        its held-out records, a record never isolated counting as ``inf``),
        ``onset_lag`` (per class, samples; empty with ``onset="window"``),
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

    diag = WindowDiagnoser(
        est,
        window=length,
        channels=channels,
        hop=hop,
        min_proba=min_proba,
        confirm=confirm,
    )
    lags = _stream_lags(diag, held)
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
        "hop": hop,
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
    first 4 and 2) are simulated once; each method gets :data:`LEARNED_PARAMS`.

    Returns
    -------
    diagnosers : dict of str to WindowDiagnoser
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
        closed_loop_records(motor, fs, seeds=train_seeds),
        closed_loop_records(motor, fs, seeds=held_seeds),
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
