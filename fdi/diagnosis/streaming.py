r"""Streaming diagnosers for the closed loop: protocol, oracle and adapters.

The loop of :func:`~fdi.reconfiguration.loop.simulate_closed_loop` calls, every
sample, ``diagnoser.update(u, y) -> int`` with ``u`` the known inputs
:data:`INPUTS` (the command just computed and the setpoint) and ``y`` the
measured channels :data:`CHANNELS`, and reads the optional ``onset_`` (the
diagnoser's estimate of the fault's first sample).  The result is a fault
class: 0 healthy, -1 unknown (ambiguous), else :data:`fdi.faults.FAULT_CLASSES`.
:class:`~fdi.diagnosis.OnlineDiagnoser` has this interface; :class:`SelectSignals`
hands it the signals its generators were designed on.

* :class:`OracleDiagnoser`: the true class from the scenario's faults, from
  their onsets on (perfect diagnosis).
* :class:`ScriptedDiagnoser`: classes at given times (false diagnoses for
  safety tests).
* :class:`ProbaDiagnoser`: any learned model with ``update(x_t) -> proba``
  (duck-typed; :mod:`fdi` does not import :mod:`baselines`).
* :class:`WindowDiagnoser`: any fitted window classifier with
  ``predict_proba`` on windows, run on a sliding window of the last samples
  every ``hop`` samples (:func:`fdi.bench.closed_loop.learned_diagnoser`
  trains one on closed-loop records).
* :class:`~fdi.diagnosis.bank.ResidualBank` and
  :func:`~fdi.diagnosis.bank.motor_diagnoser`: the model-based
  diagnoser of the DC-motor loop, three CUSUM-tested residuals run as
  :class:`~fdi.diagnosis.OnlineDiagnoser` and isolated from the latched alarm
  pattern, plus an :class:`IntegrityCheck` for software faults.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fdi._validation import check_choice, check_positive
from fdi.diagnosis.window import PAPER_CHANNELS
from fdi.exceptions import ParameterError, ShapeError
from fdi.faults import CLASS_NAMES, Fault
from fdi.protocols import StreamingDiagnoser

__all__ = [
    "BELOW_RULES",
    "CHANNELS",
    "INPUTS",
    "IntegrityCheck",
    "OracleDiagnoser",
    "ProbaDiagnoser",
    "ScriptedDiagnoser",
    "SelectSignals",
    "StreamingDiagnoser",
    "WindowDiagnoser",
    "confirm_decisions",
]

#: Known inputs handed to a diagnoser each sample, in this order.
INPUTS: tuple[str, ...] = ("voltage_cmd", "setpoint")
#: Measured channels handed to a diagnoser each sample, in this order (no vibration
#: in closed loop).
CHANNELS: tuple[str, ...] = ("current", "voltage", "speed", "temperature")

_SIGNALS = INPUTS + CHANNELS


def _indices(kind: str, names: Sequence[str], have: Sequence[str]) -> list[int]:
    if isinstance(names, str):
        raise TypeError(f"{kind} must be a sequence of names; found the string {names!r}")
    out = []
    for n in names:
        if n not in have:
            raise ParameterError(f"Unknown {kind[:-1]} {n!r}; expected one of {', '.join(have)}")
        out.append(list(have).index(n))
    return out


class SelectSignals:
    """Adapter: hand a diagnoser the inputs and channels it was designed on, by name.

    Parameters
    ----------
    diagnoser : object
        ``reset()`` and ``update(u, y)`` on the selected signals (e.g. an
        :class:`~fdi.diagnosis.OnlineDiagnoser` whose generators use the
        commanded voltage and the measured current and speed).
    inputs : sequence of str
        Names among :data:`INPUTS` passed as ``u``.
    channels : sequence of str
        Names among :data:`CHANNELS` passed as ``y``.
    """

    def __init__(
        self,
        diagnoser: Any,
        *,
        inputs: Sequence[str] = ("voltage_cmd",),
        channels: Sequence[str] = ("current", "speed"),
    ) -> None:
        _check_diagnoser(diagnoser)
        self.diagnoser = diagnoser
        self._iu = _indices("inputs", inputs, INPUTS)
        self._iy = _indices("channels", channels, CHANNELS)
        self.inputs = tuple(inputs)
        self.channels = tuple(channels)

    @property
    def onset_(self) -> int | None:
        """The wrapped diagnoser's onset estimate (None if it has none)."""
        return getattr(self.diagnoser, "onset_", None)

    def reset(self) -> SelectSignals:
        """Reset the wrapped diagnoser."""
        self.diagnoser.reset()
        return self

    def update(self, u: Any, y: Any) -> int:
        """Pass the selected signals on; return its class."""
        u = np.asarray(u, dtype=float)
        y = np.asarray(y, dtype=float)
        return int(self.diagnoser.update(u[self._iu], y[self._iy]))


def _check_diagnoser(d: Any) -> None:
    for name in ("reset", "update"):
        if not callable(getattr(d, name, None)):
            raise TypeError(
                f"diagnoser must have reset() and update(u, y); found {type(d).__name__} "
                f"without {name}()"
            )


class OracleDiagnoser:
    """Perfect diagnosis: the true class of the scenario's faults from their onsets on.

    The class of a sample is that of the earliest-onset active fault (the
    labelling rule of :func:`fdi.simulate.simulate`); ``onset_`` is the
    first faulty sample.

    Parameters
    ----------
    faults : sequence of Fault
        The injected faults.
    fs : float
        Sampling rate in Hz.
    n : int
        Number of samples of the run.
    """

    def __init__(self, faults: Sequence[Fault], fs: float, n: int) -> None:
        fs = check_positive("fs", fs)
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ParameterError(f"n must be an int >= 1; found {n!r}")
        faults = (faults,) if isinstance(faults, Fault) else tuple(faults)
        for f in faults:
            if not isinstance(f, Fault):
                raise TypeError(f"faults must be Fault objects; found {type(f).__name__}")
        t = np.arange(n) / fs
        labels = np.zeros(n, dtype=np.int64)
        for f in sorted(faults, key=lambda f: f.onset, reverse=True):
            labels[f.activation(t) > 0] = f.fault_class
        self.labels = labels
        self.reset()

    def reset(self) -> OracleDiagnoser:
        """Back to sample 0."""
        self.k_ = 0
        self.onset_: int | None = None
        return self

    def update(self, u: Any, y: Any) -> int:
        """Return the true class of the next sample."""
        k = min(self.k_, self.labels.size - 1)
        self.k_ += 1
        c = int(self.labels[k])
        if c != 0 and self.onset_ is None:
            self.onset_ = k
        return c


class ScriptedDiagnoser:
    """Report given classes at given times, whatever the signals (e.g. false diagnoses).

    Parameters
    ----------
    schedule : sequence of (float, int)
        ``(time_s, class)`` pairs: from ``time_s`` on the diagnoser reports
        ``class`` (until the next pair).  Before the first pair it reports 0.
    fs : float
        Sampling rate in Hz.
    """

    def __init__(self, schedule: Sequence[tuple[float, int]], fs: float) -> None:
        self.fs = check_positive("fs", fs)
        items = []
        for entry in schedule:
            if len(entry) != 2:
                raise ParameterError(f"schedule entries must be (time_s, class); found {entry!r}")
            t, c = entry
            if isinstance(c, bool) or not isinstance(c, (int, np.integer)):
                raise TypeError(f"schedule classes must be ints; found {c!r}")
            if not -1 <= int(c) < len(CLASS_NAMES):
                raise ParameterError(
                    f"schedule classes must lie in -1..{len(CLASS_NAMES) - 1}; found {c!r}"
                )
            items.append((round(check_positive("time_s", t) * self.fs), int(c)))
        self.schedule = sorted(items)
        self.reset()

    def reset(self) -> ScriptedDiagnoser:
        """Back to sample 0."""
        self.k_ = 0
        self.onset_: int | None = None
        return self

    def update(self, u: Any, y: Any) -> int:
        """Return the scheduled class of this sample."""
        k = self.k_
        self.k_ += 1
        c = 0
        for k0, cls in self.schedule:
            if k >= k0:
                c = cls
                if cls != 0 and self.onset_ is None:
                    self.onset_ = k0
        return c


def _int_param(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ParameterError(f"{name} must be an int >= {low}; found {value!r}")
    return int(value)


def _onset_lags(onset_lag: Any) -> dict[int, int] | int | None:
    if onset_lag is None:
        return None
    if isinstance(onset_lag, Mapping):
        lags = {}
        for key, v in onset_lag.items():
            if isinstance(key, bool) or not isinstance(key, (int, np.integer)):
                raise ParameterError(f"onset_lag keys must be int classes; found {key!r}")
            lags[int(key)] = _int_param("onset_lag", v, 0)
        return lags
    return _int_param("onset_lag", onset_lag, 0)


def _min_proba(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
        raise TypeError(f"min_proba must be a number; found {type(value).__name__}")
    if not 0.0 <= float(value) <= 1.0:
        raise ParameterError(f"min_proba must lie in [0, 1]; found {value!r}")
    return float(value)


def _classes_of(model: Any, classes: Sequence[int] | None) -> NDArray[np.int64]:
    if classes is None:
        classes = getattr(model, "classes_", None)
        if classes is None:
            raise ParameterError("classes is None and the model has no classes_; pass classes")
    cls = np.asarray(classes).reshape(-1)
    if cls.size == 0 or not np.issubdtype(cls.dtype, np.integer):
        raise ParameterError(
            f"classes must be a non-empty sequence of int class labels; found {cls.tolist()!r}"
        )
    return cls.astype(np.int64)


class _Reporter:
    """Confirmation of decisions and the onset estimate, shared by the learned adapters.

    :meth:`decide` takes the class of one decision, its sample ``k`` and
    ``start``, the first sample of the evidence it rests on; a new class is
    reported once ``confirm`` consecutive decisions agree on it (healthy,
    after a fault: ``clear_after`` decisions).  The onset
    of a reported fault is ``k - onset_lag`` (for every class, or per class)
    or else the ``start`` of the first decision of the current *episode*
    (the unbroken run of non-healthy decisions), clipped to the last
    ``lookback`` samples and to 0.
    """

    def __init__(
        self,
        confirm: int,
        lookback: int | None,
        onset_lag: dict[int, int] | int | None,
        clear_after: int | None = None,
    ) -> None:
        self.confirm = confirm
        self.lookback = lookback
        self.onset_lag = onset_lag
        self.clear_after = confirm if clear_after is None else clear_after
        self.reset()

    def reset(self) -> None:
        self.fault_class = 0
        self.onset: int | None = None
        self._candidate = 0
        self._held = 0
        self._episode: int | None = None

    def decide(self, c: int, k: int, start: int) -> int:
        if c == 0:
            self._episode = None
        elif self._episode is None:
            self._episode = start
        if c == self.fault_class:
            self._held = 0
            self._candidate = c
            return c
        self._held = self._held + 1 if c == self._candidate else 1
        self._candidate = c
        if self._held >= (self.clear_after if c == 0 else self.confirm):
            self.fault_class = c
            self._held = 0
            if c == 0:
                self.onset = None
            else:
                onset = start if self._episode is None else self._episode
                lag = self.onset_lag
                if isinstance(lag, dict):
                    lag = lag.get(c)
                if lag is not None:
                    onset = k - lag
                if self.lookback is not None:
                    onset = max(onset, k - self.lookback + 1)
                self.onset = max(onset, 0)
        return self.fault_class


#: What a decision below ``min_proba`` counts as (:class:`ProbaDiagnoser`).
BELOW_RULES: tuple[str, ...] = ("unknown", "healthy")


def _decision(
    proba: NDArray[np.float64], classes: NDArray[np.int64], min_proba: float, below: str
) -> int:
    j = int(np.argmax(proba))
    if proba[j] >= min_proba:
        return int(classes[j])
    return -1 if below == "unknown" else 0


def confirm_decisions(
    proba: Any,
    classes: Any,
    *,
    confirm: int,
    min_proba: float = 0.0,
    below: str = "unknown",
    clear_after: int | None = None,
) -> NDArray[np.int64]:
    """Replay the reporting rule of :class:`ProbaDiagnoser` on recorded probabilities.

    Parameters
    ----------
    proba : array_like of shape (n_samples, n_classes)
        The model's probabilities of every sample (a row of NaN: no decision
        that sample, the report held).
    classes : array_like of int, shape (n_classes,)
        Class of each column.
    confirm, min_proba, below, clear_after
        As in :class:`ProbaDiagnoser`.

    Returns
    -------
    ndarray of int, shape (n_samples,)
        The reported class of every sample (what ``update`` returns).
    """
    P = np.asarray(proba, dtype=float)
    cls = np.asarray(classes, dtype=np.int64).reshape(-1)
    if P.ndim != 2 or P.shape[1] != cls.size:
        raise ShapeError(
            f"proba must have shape (n_samples, {cls.size}) (one column per class); found "
            f"{P.shape}"
        )
    rep = _Reporter(
        _int_param("confirm", confirm, 1),
        None,
        None,
        None if clear_after is None else _int_param("clear_after", clear_after, 1),
    )
    mp = _min_proba(min_proba)
    rule = check_choice("below", below, BELOW_RULES)
    n = P.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    # The decisions of every sample at once (as _decision), then their reports.
    decided = ~np.isnan(P[:, 0])
    j = np.argmax(np.where(decided[:, None], P, 0.0), axis=1)
    best = P[np.arange(n), j]
    dec = np.where(best >= mp, cls[j], -1 if rule == "unknown" else 0)
    out = [0] * n
    for k, (c, ok) in enumerate(zip(dec.tolist(), decided.tolist(), strict=True)):
        out[k] = rep.decide(c, k, k) if ok else rep.fault_class
    return np.asarray(out, dtype=np.int64)


class ProbaDiagnoser:
    """Adapter for streaming classifiers with ``update(x_t) -> proba``: a decision per sample.

    Each sample the adapter builds ``x_t`` in the model's channel order from
    the loop's signals (:data:`INPUTS` and :data:`CHANNELS`; a channel the
    loop does not have, such as ``vibration``, is NaN, which the models of
    :mod:`baselines` hold as a lost sample), calls ``model.update(x_t)`` and
    takes the most probable class, or -1 when its probability is below
    ``min_proba``: one *decision* per sample.  A new class is reported once
    ``confirm`` consecutive decisions agree on it (the k-consecutive rule of
    :func:`fdi.metrics.first_detection`).  ``reset`` calls
    ``model.reset_stream()`` (or ``model.reset()``).  Learned models trained
    with vibration see it as missing in closed loop: their closed-loop
    accuracy is not their open-loop one.

    Two kinds of streaming model fit:

    * a model whose ``update`` returns ``predict_proba`` of the window of
      its last ``window_len`` samples (a ring buffer: the window classifiers
      of :mod:`baselines`), used as is (``restart_every=None``);
    * a recurrent model whose ``update`` returns ``predict_proba`` of every
      sample since its last reset (:class:`baselines.LSTMFNN`: its exact
      streaming kernel carries the LSTM state across samples).  A window
      classifier of that kind has seen windows of one length in training,
      so with ``restart_every=W`` the adapter runs ``streams`` copies of the
      model, stream ``j`` restarted at the samples ``k`` with ``k mod W = j
      W / streams``, and reports the stream with the longest history: the
      decision at sample ``k`` is then ``predict_proba`` of the window of
      the last ``m`` samples, ``W - W / streams < m <= W`` (no decision,
      the class held at 0, in the first ``W - W / streams`` samples of a
      run); with one stream, of the ``(k mod W) + 1`` samples since its
      last restart.  The cost is ``streams`` model steps per sample.

    The onset estimate ``onset_`` of a reported fault is the first sample
    decided non-healthy in the current episode (unbroken run of non-healthy
    decisions), or ``k - onset_lag`` at the reporting sample ``k``,
    clipped to the last ``lookback`` samples and to 0 (as
    :class:`WindowDiagnoser`).

    Parameters
    ----------
    model : object
        A fitted model with ``update(x_t)`` returning class probabilities.
    channels : sequence of str
        The model's input channels in order (default
        :data:`fdi.diagnosis.PAPER_CHANNELS`).
    classes : sequence of int, optional
        Class of each probability column (default ``model.classes_``).
    min_proba : float
        Smallest winning probability decided as a class.
    confirm : int
        Consecutive agreeing decisions (samples) before a new class is reported.
    below : {"unknown", "healthy"}
        The decision when the winning probability is below ``min_proba``:
        -1 (unknown, which a policy keeps the law for) or 0 (no fault shown).
    clear_after : int, optional
        Consecutive healthy decisions before a reported fault returns to 0
        (default ``confirm``).  After a reconfiguration the loop may look
        healthy to a classifier trained without it; a long ``clear_after``
        keeps the fault, as the episode of
        :class:`~fdi.diagnosis.bank.ResidualBank` does.
    restart_every : int, optional
        Restart period ``W`` in samples of a recurrent model (see above);
        ``None``: the model is never restarted.
    streams : int
        Staggered copies of a restarted model (1 to ``restart_every``).
    lookback : int, optional
        Oldest onset estimate, in samples before the reporting sample.
    onset_lag : int or mapping of int to int, optional
        Samples from the onset to the report, for every class or per class.

    Attributes
    ----------
    k_ : int
        Samples seen since :meth:`reset`.
    decision_ : int or None
        Class of the last decision (before confirmation).
    proba_ : ndarray of shape (n_classes,) or None
        Probabilities of the last decision.
    fault_class_ : int
        Last reported class.
    onset_ : int or None
        Onset estimate of the reported fault.
    """

    def __init__(
        self,
        model: Any,
        *,
        channels: Sequence[str] = PAPER_CHANNELS,
        classes: Sequence[int] | None = None,
        min_proba: float = 0.0,
        confirm: int = 1,
        restart_every: int | None = None,
        streams: int = 1,
        lookback: int | None = 400,
        onset_lag: int | Mapping[int, int] | None = None,
        below: str = "unknown",
        clear_after: int | None = None,
    ) -> None:
        if not callable(getattr(model, "update", None)):
            raise TypeError(
                f"model must have update(x_t) -> probabilities; found {type(model).__name__}"
            )
        if isinstance(channels, str):
            raise TypeError(f"channels must be a sequence of names; found the string {channels!r}")
        self.model = model
        self.channels = tuple(channels)
        self.classes = _classes_of(model, classes)
        self.min_proba = _min_proba(min_proba)
        self.below = check_choice("below", below, BELOW_RULES)
        self.confirm = _int_param("confirm", confirm, 1)
        self.clear_after = (
            None if clear_after is None else _int_param("clear_after", clear_after, 1)
        )
        self.restart_every = (
            None if restart_every is None else _int_param("restart_every", restart_every, 1)
        )
        self.streams = _int_param("streams", streams, 1)
        if self.streams > 1 and (self.restart_every is None or self.streams > self.restart_every):
            raise ParameterError(
                f"streams must lie in 1..restart_every ({self.restart_every}) for staggered "
                f"restarts; found {streams!r}"
            )
        self.lookback = None if lookback is None else _int_param("lookback", lookback, 1)
        self.onset_lag = _onset_lags(onset_lag)
        self._src = [(_SIGNALS.index(c) if c in _SIGNALS else -1) for c in self.channels]
        # Stream j of a restarted model restarts at the samples k = offsets[j] (mod W).
        self._models = [model] + [copy.deepcopy(model) for _ in range(self.streams - 1)]
        w = self.restart_every
        self._offsets = [0] if w is None else [j * w // self.streams for j in range(self.streams)]
        #: Shortest window behind a decision: a restarted model's first samples after the
        #: start of a run give no decision until its window is as long as later ones.
        self.min_window = 1 if w is None else w - w // self.streams + 1
        self._reporter = _Reporter(self.confirm, self.lookback, self.onset_lag, self.clear_after)
        self.reset()

    @staticmethod
    def _restart(model: Any) -> None:
        for name in ("reset_stream", "reset"):
            fn = getattr(model, name, None)
            if callable(fn):
                fn()
                break

    def reset(self) -> ProbaDiagnoser:
        """Start a new stream of the model (of every copy)."""
        for m in self._models:
            self._restart(m)
        self._started = [False] * len(self._models)
        self._since = [0] * len(self._models)
        self._reporter.reset()
        self.k_ = 0
        self.fault_class_ = 0
        self.decision_: int | None = None
        self.onset_: int | None = None
        self.proba_: NDArray[np.float64] | None = None
        return self

    def window_length(self) -> int:
        """Return the samples behind the last decision (the model's window since its restart)."""
        if self.restart_every is None:
            return self.k_
        return max(self._since[j] for j in range(len(self._models)) if self._started[j])

    def update(self, u: Any, y: Any) -> int:
        """Feed one sample to the model (to every stream); return the reported class."""
        sig = list(u) + list(y)
        if len(sig) != len(_SIGNALS):
            raise ShapeError(
                f"update needs u of {len(INPUTS)} values ({', '.join(INPUTS)}) and y of "
                f"{len(CHANNELS)} ({', '.join(CHANNELS)}); found {np.shape(u)} and {np.shape(y)}"
            )
        x = np.array([sig[i] if i >= 0 else np.nan for i in self._src], dtype=float)
        k = self.k_
        w = self.restart_every
        proba = None
        longest = -1
        for j, m in enumerate(self._models):
            if w is not None:
                if k % w == self._offsets[j]:
                    if self._started[j]:
                        self._restart(m)
                    self._started[j] = True
                    self._since[j] = 0
                if not self._started[j]:
                    continue
            else:
                self._started[j] = True
            p = m.update(x)
            self._since[j] += 1
            if self._since[j] > longest:
                longest = self._since[j]
                proba = p
        self.k_ += 1
        if longest < self.min_window:  # too short a window: no decision yet
            self.proba_ = None
            self.decision_ = None
            return self.fault_class_
        proba = np.asarray(proba, dtype=float).reshape(-1)
        if proba.shape != self.classes.shape:
            raise ShapeError(
                f"model.update must return {self.classes.size} probabilities (one per class); "
                f"found shape {proba.shape}"
            )
        self.proba_ = proba
        c = _decision(proba, self.classes, self.min_proba, self.below)
        self.decision_ = c
        self.fault_class_ = self._reporter.decide(c, k, k)
        self.onset_ = self._reporter.onset
        return self.fault_class_


class WindowDiagnoser:
    """Streaming adapter for any fitted window classifier with ``predict_proba``.

    The model classifies whole windows ``(n, window_len, n_channels)`` (the
    windows of :func:`fdi.data.window_record`, as the harness fits it).  The
    adapter keeps a ring buffer of the last ``window`` samples of the model's
    channels, built every sample from the loop's signals (:data:`INPUTS` and
    :data:`CHANNELS`, in the order of ``channels``; a channel the loop does
    not have, such as ``vibration``, is NaN, which the models of
    :mod:`baselines` hold as a lost sample).  Once the buffer is full it
    makes a *decision* every ``hop`` samples, at samples ``k = window - 1 +
    j * hop``: ``model.predict_proba`` on the one window of samples
    ``k - window + 1 .. k`` and the most probable class (-1 when its
    probability is below ``min_proba``).  Between decisions, and before the
    first (the loop starts healthy), the reported class is held (0 at the
    start).  A new class is reported once ``confirm`` consecutive decisions
    agree on it (as :class:`ResidualBank` does per sample), so with ``confirm
    = 1`` the decision is reported at once.

    Onset estimate ``onset_`` (what the policies roll the controller back to
    and re-estimate from, :class:`~fdi.reconfiguration.policies.Diagnosis`),
    set when the reported class changes to a fault (or -1), None while the
    reported class is 0.  By default it is the first sample of the first
    window of the current *episode*, the unbroken run of non-healthy
    decisions that led to the report.  Why the window's start: the training
    windows that straddle an onset are dropped (:func:`fdi.data.window_record`,
    ``straddle="drop"``), so the first window the classifier calls faulty
    usually already holds the onset somewhere inside it, and its first
    sample is an early bound of the onset by at most ``window - 1`` samples
    (it is late only when the classifier missed whole faulty windows).  The
    episode's first window rather than the reported class's: a decision of
    another fault class before the right one is evidence of the same fault.
    An early estimate is not free, though: the rollback
    (:meth:`~fdi.reconfiguration.policies.ControlLaw.rollback`) restores a
    pre-fault state, as it should, but the effectiveness re-estimate
    (:meth:`~fdi.control.estimators.EffectivenessRLS.restart`) then
    averages healthy pairs into the faulty estimate; a late one (after the
    onset) is worse, restoring a controller state that has already reacted.
    With ``onset_lag`` (samples, per class or for all), the estimate is
    instead ``k - onset_lag`` at the reporting sample ``k``: the lag from
    the onset to the report, calibrated on held-out runs
    (:func:`fdi.bench.closed_loop.learned_diagnoser` takes the largest lag
    seen per class, so the estimate errs early).  Either estimate is clipped
    to the last ``lookback`` samples (``k - lookback + 1``), the controller
    history :class:`~fdi.reconfiguration.policies.ControlLaw` keeps (400 by
    default): an older sample would make the rollback a no-op; and never before 0.

    Parameters
    ----------
    model : object
        A fitted classifier with ``predict_proba(X)`` on windows
        ``(n, window, n_channels)``, columns in the order of ``classes``.
    window : int
        Samples per window (the window length the model was fitted on).
    channels : sequence of str
        The model's window channels in order, names among :data:`CHANNELS`,
        :data:`INPUTS` and :data:`fdi.diagnosis.PAPER_CHANNELS`.  The default
        is :func:`fdi.data.window_channels` of a closed-loop record
        (:meth:`ClosedLoopResult.to_record`): the measured channels, then the
        commanded voltage and the setpoint.
    hop : int
        Samples between decisions.
    classes : sequence of int, optional
        Class of each probability column (default ``model.classes_``).
    min_proba : float
        Smallest winning probability reported as a class (else -1).
    confirm : int
        Consecutive agreeing decisions before a new class is reported.
    lookback : int, optional
        Oldest onset estimate, in samples before the reporting sample
        (``None``: no clip).
    onset_lag : int or mapping of int to int, optional
        Samples from the onset to the report, for every class or per class
        (a class missing from the mapping falls back to the window start).

    Attributes
    ----------
    k_ : int
        Samples seen since :meth:`reset`.
    fault_class_ : int
        Last reported class.
    decision_ : int or None
        Class of the last decision (before confirmation); None before the first.
    decision_k_ : int or None
        Sample of the last decision (the last sample of its window).
    proba_ : ndarray of shape (n_classes,) or None
        Probabilities of the last decision.
    n_decisions_ : int
        Calls of ``predict_proba`` since :meth:`reset`.
    onset_ : int or None
        Onset estimate of the reported fault (see above).
    """

    def __init__(
        self,
        model: Any,
        *,
        window: int,
        channels: Sequence[str] = CHANNELS + INPUTS,
        hop: int = 20,
        classes: Sequence[int] | None = None,
        min_proba: float = 0.0,
        confirm: int = 1,
        lookback: int | None = 400,
        onset_lag: int | Mapping[int, int] | None = None,
    ) -> None:
        if not callable(getattr(model, "predict_proba", None)):
            raise TypeError(
                f"model must have predict_proba(X) on windows; found {type(model).__name__}"
            )
        self.window = _int_param("window", window, 1)
        self.hop = _int_param("hop", hop, 1)
        self.confirm = _int_param("confirm", confirm, 1)
        self.lookback = None if lookback is None else _int_param("lookback", lookback, 1)
        self.onset_lag = _onset_lags(onset_lag)
        self.min_proba = _min_proba(min_proba)
        if isinstance(channels, str):
            raise TypeError(f"channels must be a sequence of names; found the string {channels!r}")
        channels = tuple(channels)
        if not channels:
            raise ParameterError("channels must name at least one channel; found none")
        known = _SIGNALS + tuple(c for c in PAPER_CHANNELS if c not in _SIGNALS)
        for name in channels:
            if name not in known:
                raise ParameterError(
                    f"Unknown channel {name!r}; expected one of {', '.join(known)}"
                )
        self.channels = channels
        self.classes = _classes_of(model, classes)
        self.model = model
        self._src = np.array([(_SIGNALS.index(c) if c in _SIGNALS else -1) for c in channels])
        self._have = self._src >= 0
        self.reset()

    def reset(self) -> WindowDiagnoser:
        """Empty the buffer; report healthy until the first decision."""
        w = self.window
        # Each sample is written twice, at j % w and j % w + w, so the last w samples are
        # always the contiguous slice [k % w + 1, k % w + 1 + w) (no copy to assemble).
        self._buf = np.full((2 * w, len(self.channels)), np.nan)
        self.k_ = 0
        self.fault_class_ = 0
        self.decision_: int | None = None
        self.decision_k_: int | None = None
        self.proba_: NDArray[np.float64] | None = None
        self.n_decisions_ = 0
        self.onset_: int | None = None
        self._reporter = _Reporter(self.confirm, self.lookback, self.onset_lag)
        return self

    def buffered_window(self) -> NDArray[np.float64]:
        """Return the buffered window ``(window, n_channels)``, oldest sample first (a copy).

        Before the buffer is full the samples not seen yet are NaN.
        """
        w = self.window
        if self.k_ < w:
            out = np.full((w, len(self.channels)), np.nan)
            out[w - self.k_ :] = self._buf[w : w + self.k_]
            return out
        p = (self.k_ - 1) % w + 1
        return self._buf[p : p + w].copy()

    def update(self, u: Any, y: Any) -> int:
        """Buffer one sample; decide every ``hop`` samples; return the reported class."""
        u = np.asarray(u, dtype=float).reshape(-1)
        y = np.asarray(y, dtype=float).reshape(-1)
        if u.size != len(INPUTS) or y.size != len(CHANNELS):
            raise ShapeError(
                f"update needs u of {len(INPUTS)} values ({', '.join(INPUTS)}) and y of "
                f"{len(CHANNELS)} ({', '.join(CHANNELS)}); found {u.size} and {y.size}"
            )
        sig = np.concatenate([u, y])
        x = np.full(len(self.channels), np.nan)
        x[self._have] = sig[self._src[self._have]]
        w = self.window
        k = self.k_
        self.k_ += 1
        p = k % w
        self._buf[p] = x
        self._buf[p + w] = x
        if k < w - 1 or (k - (w - 1)) % self.hop:
            return self.fault_class_
        win = self._buf[p + 1 : p + 1 + w][None]
        proba = np.asarray(self.model.predict_proba(win), dtype=float)
        if proba.shape != (1, self.classes.size):
            raise ShapeError(
                f"model.predict_proba must return shape (1, {self.classes.size}) for one "
                f"window (one column per class); found {proba.shape}"
            )
        proba = proba[0]
        self.proba_ = proba
        self.n_decisions_ += 1
        self.decision_k_ = k
        j = int(np.argmax(proba))
        c = int(self.classes[j]) if proba[j] >= self.min_proba else -1
        self.decision_ = c
        self.fault_class_ = self._reporter.decide(c, k, k - w + 1)
        self.onset_ = self._reporter.onset
        return self.fault_class_


class IntegrityCheck:
    """Software-fault check of the sensor unit: lost or frozen readings.

    A channel whose reading is lost (NaN) or bit-identical to the previous
    one for ``repeats`` consecutive samples raises the class 5 (software).
    Measurement noise makes two equal readings of a healthy sensor
    practically impossible (probability 0 for continuous noise; a real ADC
    needs noise above its quantisation step), so the check needs noisy
    measurements (``snr_db`` set).

    Parameters
    ----------
    channels : sequence of str
        Names among :data:`CHANNELS` that are checked.
    repeats : int
        Consecutive lost or repeated readings that make an alarm.

    Attributes
    ----------
    onset_ : int or None
        First sample of the run that raised the alarm.
    """

    def __init__(self, channels: Sequence[str] = ("current", "speed"), repeats: int = 5) -> None:
        self._iy = _indices("channels", channels, CHANNELS)
        self.channels = tuple(channels)
        if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
            raise ParameterError(f"repeats must be an int >= 1; found {repeats!r}")
        self.repeats = repeats
        self.reset()

    def reset(self) -> IntegrityCheck:
        """Clear the run counters."""
        n = len(self._iy)
        self._prev = [math.nan] * n
        self._run = [0] * n
        self.k_ = 0
        self.onset_: int | None = None
        self.alarm_ = False
        return self

    def update(self, u: Any, y: Any) -> int:
        """Return 5 while some channel is lost or frozen for ``repeats`` samples, else 0."""
        prev, run = self._prev, self._run
        longest = 0
        for j, i in enumerate(self._iy):
            v = float(y[i])
            if v != v:  # lost
                run[j] += 1
            else:
                run[j] = run[j] + 1 if v == prev[j] else 0
                prev[j] = v
            if run[j] > longest:
                longest = run[j]
        k = self.k_
        self.k_ += 1
        self.alarm_ = longest >= self.repeats
        if self.alarm_:
            if self.onset_ is None:
                self.onset_ = k - longest + 1
            return 5
        self.onset_ = None
        return 0
