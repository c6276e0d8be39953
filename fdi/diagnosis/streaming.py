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

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fdi._validation import check_positive
from fdi.diagnosis.window import PAPER_CHANNELS
from fdi.exceptions import ParameterError, ShapeError
from fdi.faults import CLASS_NAMES, Fault
from fdi.protocols import StreamingDiagnoser

__all__ = [
    "CHANNELS",
    "INPUTS",
    "IntegrityCheck",
    "OracleDiagnoser",
    "ProbaDiagnoser",
    "ScriptedDiagnoser",
    "SelectSignals",
    "StreamingDiagnoser",
    "WindowDiagnoser",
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


class ProbaDiagnoser:
    """Adapter for learned streaming classifiers with ``update(x_t) -> proba``.

    Each sample the adapter builds ``x_t`` in the model's channel order from
    the loop's signals (:data:`INPUTS` and :data:`CHANNELS`; a channel the
    loop does not have, such as ``vibration``, is NaN, which the models of
    :mod:`baselines` hold as a lost sample), calls ``model.update(x_t)`` and
    reports the most probable class, or -1 when its probability is below
    ``min_proba``.  ``reset`` calls ``model.reset_stream()`` (or
    ``model.reset()``).  Learned models trained with vibration see it as
    missing in closed loop: their closed-loop accuracy is not their
    open-loop one.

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
        Smallest winning probability reported as a class.
    """

    def __init__(
        self,
        model: Any,
        *,
        channels: Sequence[str] = PAPER_CHANNELS,
        classes: Sequence[int] | None = None,
        min_proba: float = 0.0,
    ) -> None:
        if not callable(getattr(model, "update", None)):
            raise TypeError(
                f"model must have update(x_t) -> probabilities; found {type(model).__name__}"
            )
        if classes is None:
            classes = getattr(model, "classes_", None)
            if classes is None:
                raise ParameterError("classes is None and the model has no classes_; pass classes")
        if isinstance(channels, str):
            raise TypeError(f"channels must be a sequence of names; found the string {channels!r}")
        self.model = model
        self.channels = tuple(channels)
        self.classes = np.asarray(classes, dtype=np.int64).reshape(-1)
        if not 0.0 <= float(min_proba) <= 1.0:
            raise ParameterError(f"min_proba must lie in [0, 1]; found {min_proba!r}")
        self.min_proba = float(min_proba)
        self._src = [(_SIGNALS.index(c) if c in _SIGNALS else -1) for c in self.channels]
        self.reset()

    def reset(self) -> ProbaDiagnoser:
        """Start a new stream of the model."""
        for name in ("reset_stream", "reset"):
            fn = getattr(self.model, name, None)
            if callable(fn):
                fn()
                break
        self.k_ = 0
        self.onset_: int | None = None
        self.proba_: NDArray[np.float64] | None = None
        return self

    def update(self, u: Any, y: Any) -> int:
        """Feed one sample to the model; return the most probable class."""
        sig = np.concatenate([np.asarray(u, dtype=float), np.asarray(y, dtype=float)])
        x = np.array([sig[i] if i >= 0 else np.nan for i in self._src])
        proba = np.asarray(self.model.update(x), dtype=float).reshape(-1)
        if proba.shape != self.classes.shape:
            raise ShapeError(
                f"model.update must return {self.classes.size} probabilities (one per class); "
                f"found shape {proba.shape}"
            )
        self.proba_ = proba
        j = int(np.argmax(proba))
        c = int(self.classes[j]) if proba[j] >= self.min_proba else -1
        k = self.k_
        self.k_ += 1
        if c != 0 and self.onset_ is None:
            self.onset_ = k
        return c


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
        self.window = self._int("window", window, 1)
        self.hop = self._int("hop", hop, 1)
        self.confirm = self._int("confirm", confirm, 1)
        self.lookback = None if lookback is None else self._int("lookback", lookback, 1)
        lags: dict[int, int] | int | None
        if onset_lag is None:
            lags = None
        elif isinstance(onset_lag, Mapping):
            lags = {}
            for key, v in onset_lag.items():
                if isinstance(key, bool) or not isinstance(key, (int, np.integer)):
                    raise ParameterError(f"onset_lag keys must be int classes; found {key!r}")
                lags[int(key)] = self._int("onset_lag", v, 0)
        else:
            lags = self._int("onset_lag", onset_lag, 0)
        self.onset_lag = lags
        if isinstance(min_proba, bool) or not isinstance(min_proba, (int, float, np.floating)):
            raise TypeError(f"min_proba must be a number; found {type(min_proba).__name__}")
        if not 0.0 <= float(min_proba) <= 1.0:
            raise ParameterError(f"min_proba must lie in [0, 1]; found {min_proba!r}")
        self.min_proba = float(min_proba)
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
        if classes is None:
            classes = getattr(model, "classes_", None)
            if classes is None:
                raise ParameterError("classes is None and the model has no classes_; pass classes")
        cls = np.asarray(classes).reshape(-1)
        if cls.size == 0 or not np.issubdtype(cls.dtype, np.integer):
            raise ParameterError(
                f"classes must be a non-empty sequence of int class labels; found {cls.tolist()!r}"
            )
        self.classes = cls.astype(np.int64)
        self.model = model
        self._src = np.array([(_SIGNALS.index(c) if c in _SIGNALS else -1) for c in channels])
        self._have = self._src >= 0
        self.reset()

    @staticmethod
    def _int(name: str, value: Any, low: int) -> int:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ParameterError(f"{name} must be an int >= {low}; found {value!r}")
        return int(value)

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
        self._candidate = 0
        self._held = 0
        self._episode: int | None = None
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
        start = k - w + 1
        if c == 0:
            self._episode = None
        elif self._episode is None:
            self._episode = start
        # Confirmation: a change of class is reported after `confirm` agreeing decisions.
        if c == self.fault_class_:
            self._held = 0
            self._candidate = c
            return c
        self._held = self._held + 1 if c == self._candidate else 1
        self._candidate = c
        if self._held >= self.confirm:
            self.fault_class_ = c
            self._held = 0
            if c == 0:
                self.onset_ = None
            else:
                onset = start if self._episode is None else self._episode
                lag = self.onset_lag
                if isinstance(lag, dict):
                    lag = lag.get(c)
                if lag is not None:
                    onset = k - lag
                if self.lookback is not None:
                    onset = max(onset, k - self.lookback + 1)
                self.onset_ = max(onset, 0)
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
        self._prev = np.full(n, np.nan)
        self._run = np.zeros(n, dtype=np.int64)
        self.k_ = 0
        self.onset_: int | None = None
        self.alarm_ = False
        return self

    def update(self, u: Any, y: Any) -> int:
        """Return 5 while some channel is lost or frozen for ``repeats`` samples, else 0."""
        v = np.asarray(y, dtype=float)[self._iy]
        bad = np.isnan(v) | (v == self._prev)
        self._run = np.where(bad, self._run + 1, 0)
        self._prev = np.where(np.isnan(v), self._prev, v)
        k = self.k_
        self.k_ += 1
        self.alarm_ = bool(np.any(self._run >= self.repeats))
        if self.alarm_:
            if self.onset_ is None:
                self.onset_ = k - int(self._run.max()) + 1
            return 5
        self.onset_ = None
        return 0
