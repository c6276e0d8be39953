r"""The closed loop from diagnosis to reconfiguration, one sample at a time.

:func:`simulate_closed_loop` runs, at every sample :math:`k`,

1. the true motor (:meth:`fdi.plants.DCMotor.stepper`: exact ZOH of the
   electromechanical part, the fault arrays of :meth:`fdi.plants.DCMotor.run`,
   the thermal node on the internal grid);
2. the measurement chain of :mod:`fdi.simulate` on current, supply voltage,
   speed and temperature (sensor faults, white noise at the scenario's SNR,
   software faults): the same chain and the same noise samples as
   :func:`fdi.simulate.simulate` with the same seed;
3. the control law (:class:`~fdi.reconfiguration.policies.ControlLaw`):
   estimators' measurement update, then the command :math:`v_k`;
4. the diagnoser, ``update(u_k, y_k)`` with :math:`u_k = (v_k, r_k)`;
5. if the diagnosed class changed, the policy, ``reconfigure(diagnosis,
   law)``; its change acts from sample :math:`k + 1`;
6. the estimators' time update and the plant step under :math:`v_k`.

Steps 3-6 are timed with ``time.perf_counter_ns`` in the three parts of
eq. (14) of the seed paper, :math:`t_{resp} = t_{proc} + t_{inference} +
t_{act}`: :math:`t_{proc}` the estimators (measurement and time update),
:math:`t_{inference}` the diagnoser, :math:`t_{act}` the controller and the
policy.

Noise level: the white noise of each channel has the standard deviation that
:func:`fdi.simulate.simulate` gives the *fault-free* loop of the same
scenario under the motor's nominal PI controller
(:func:`fdi.control.speed_controller`), eq. (10): the sensors' noise
is a property of the scenario, so every controller and policy is compared on
the very same noise samples.  Vibration and rotor angle are not simulated
in closed loop: the record has no vibration channel.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fdi._validation import as_signal, check_finite_number, check_positive
from fdi.control import speed_controller
from fdi.data.record import Record
from fdi.diagnosis.streaming import CHANNELS
from fdi.exceptions import FaultSpecError, ParameterError, ShapeError
from fdi.faults import CHANNEL_KINDS, CLASS_NAMES, Fault
from fdi.reconfiguration.policies import ControlLaw, Diagnosis
from fdi.simulate import ChannelChain, simulate

__all__ = ["ClosedLoopResult", "Event", "LoopScenario", "simulate_closed_loop"]

ProfileArg = float | NDArray[np.float64] | Callable[[NDArray[np.float64]], Any] | None


@dataclass(frozen=True, eq=False)
class LoopScenario:
    """One closed-loop experiment: operating profile, faults, noise and seed.

    Parameters
    ----------
    duration : float
        Length in seconds (``round(duration * fs)`` samples, at least 2).
    fs : float
        Sampling rate in Hz.
    setpoint : float, array of shape (n,) or callable, optional
        Speed reference (rad/s); default the plant's random setpoint profile
        drawn from ``seed`` (as :func:`fdi.simulate.simulate`).
    load : float, array of shape (n,) or callable, optional
        Nominal load torque (N m); default the plant's random load profile.
    faults : sequence of Fault
        Injected faults (onsets inside the run).
    snr_db : float, optional
        SNR of the measurement noise (eq. 10); ``None``: noise-free.
    seed : int
        Fixes the profiles and the noise (paired runs share them).
    oversample : int
        Internal points per sample of the thermal node.
    """

    duration: float
    fs: float = 2000.0
    setpoint: ProfileArg = None
    load: ProfileArg = None
    faults: Sequence[Fault] = ()
    snr_db: float | None = 30.0
    seed: int = 0
    oversample: int = 8

    def __post_init__(self) -> None:
        duration = check_positive("duration", self.duration)
        fs = check_positive("fs", self.fs)
        n = round(duration * fs)
        if n < 2:
            raise ParameterError(
                f"duration * fs must give at least 2 samples; found {duration:g} s at {fs:g} Hz"
            )
        faults = (self.faults,) if isinstance(self.faults, Fault) else tuple(self.faults)
        t_last = (n - 1) / fs
        for f in faults:
            if not isinstance(f, Fault):
                raise TypeError(f"faults must be a sequence of Fault; found {type(f).__name__}")
            if f.onset > t_last * (1 + 1e-12):
                raise FaultSpecError(
                    f"fault onset must lie inside the run [0, {t_last:g}] s; found {f.onset:g} s "
                    f"for {f.kind}/{f.target}"
                )
        snr = None if self.snr_db is None else check_finite_number("snr_db", self.snr_db)
        seed = self.seed
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ParameterError(f"seed must be a non-negative int; found {seed!r}")
        os_ = self.oversample
        if isinstance(os_, bool) or not isinstance(os_, int) or not 1 <= os_ <= 12:
            raise ParameterError(f"oversample must be an int in [1, 12]; found {os_!r}")
        object.__setattr__(self, "duration", duration)
        object.__setattr__(self, "fs", fs)
        object.__setattr__(self, "faults", faults)
        object.__setattr__(self, "snr_db", snr)
        object.__setattr__(self, "seed", int(seed))

    @property
    def n(self) -> int:
        """Number of samples."""
        return round(self.duration * self.fs)

    @property
    def t(self) -> NDArray[np.float64]:
        """Sample times ``k / fs``."""
        return np.arange(self.n) / self.fs

    @property
    def onset(self) -> float | None:
        """Earliest fault onset (s), or None without faults."""
        return min((f.onset for f in self.faults), default=None)

    def without_faults(self) -> LoopScenario:
        """Return the same scenario with no fault (the paired healthy run)."""
        return replace(self, faults=())

    def profiles(self, plant: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Return the reference and nominal load, drawn as :func:`fdi.simulate.simulate` does."""
        t = self.t
        rng = np.random.default_rng([self.seed, 0])
        u = plant.default_inputs(t, rng)
        ref = _profile("setpoint", self.setpoint, t)
        if ref is None:
            ref = plant.default_reference(t, rng)
        ld = _profile("load", self.load, t)
        return ref, (u[:, 1].copy() if ld is None else ld)

    def noise_std(self, plant: Any) -> NDArray[np.float64]:
        """Noise standard deviation of every plant channel (module docstring), in plant order."""
        if self.snr_db is None:
            return np.zeros(len(plant.channels))
        ref, load = self.profiles(plant)
        rec = simulate(
            plant,
            duration=self.duration,
            fs=self.fs,
            snr_db=self.snr_db,
            controller=speed_controller(plant, self.fs),
            setpoint=ref,
            load=load,
            seed=self.seed,
            oversample=self.oversample,
            nyquist="ignore",
        )
        return np.asarray(rec.meta["noise_std"], dtype=float)


def _profile(name: str, value: ProfileArg, t: NDArray[np.float64]) -> NDArray[np.float64] | None:
    if value is None:
        return None
    if callable(value):
        value = value(t)
    return as_signal(name, value, t.size)


@dataclass(frozen=True)
class Event:
    """Something that happened in a closed-loop run.

    Attributes
    ----------
    time : float
        Plant time, s.
    sample : int
        Sample index; for a reconfiguration, the first sample computed with
        the new law.
    kind : str
        ``"fault"`` (an injected fault's onset), ``"diagnosis"`` (the
        diagnosed class changed), ``"reconfiguration"`` (a policy changed
        the law) or ``"diagnoser_failure"`` (the diagnoser raised or
        returned no class: the loop restores the nominal law and runs on
        without it).
    detail : str
        What: the fault spec, ``"class 2 (sensor)"``, or the policy's text.
    """

    time: float
    sample: int
    kind: str
    detail: str


@dataclass(eq=False)
class ClosedLoopResult:
    """Record of a closed-loop run (arrays ``(n,)`` or ``(n, signals)``).

    Attributes
    ----------
    t, reference : ndarray of shape (n,)
        Times and speed reference.
    speed, current, temperature : ndarray of shape (n,)
        True speed (rad/s), current (A) and winding temperature (°C).
    y, y_clean : ndarray of shape (n, 4)
        Measured channels :data:`~fdi.diagnosis.streaming.CHANNELS`,
        with and without noise (faults included in both).
    command, applied : ndarray of shape (n,)
        Commanded voltage and the winding voltage the drive applied.
    load : ndarray of shape (n,)
        Nominal load torque (without a load fault).
    feedback : ndarray of shape (n,)
        Speed fed back to the controller.
    labels, diagnosis : ndarray of int, shape (n,)
        True class and diagnosed class of every sample.
    effectiveness, load_estimate : ndarray of shape (n,)
        The estimators' drive effectiveness and load torque.
    compute_ns : ndarray of int, shape (n, 3)
        Wall time of :math:`t_{proc}, t_{inference}, t_{act}` per sample (ns).
    cpu_ns : ndarray of int, shape (n,)
        CPU time of the thread over the same three parts per sample (ns,
        ``time.thread_time_ns``): the wall time less any preemption by the
        operating system (on a loaded machine the wall time's tail is the
        scheduler's, not the code's).
    events : list of Event
        Faults, diagnoses and reconfigurations in time order.
    faults : tuple of Fault
    fs : float
    meta : dict
        Controller, diagnoser, policy, seed, SNR, noise levels.
    """

    t: NDArray[np.float64]
    reference: NDArray[np.float64]
    speed: NDArray[np.float64]
    current: NDArray[np.float64]
    temperature: NDArray[np.float64]
    y: NDArray[np.float64]
    y_clean: NDArray[np.float64]
    command: NDArray[np.float64]
    applied: NDArray[np.float64]
    load: NDArray[np.float64]
    feedback: NDArray[np.float64]
    labels: NDArray[np.int64]
    diagnosis: NDArray[np.int64]
    effectiveness: NDArray[np.float64]
    load_estimate: NDArray[np.float64]
    compute_ns: NDArray[np.int64]
    cpu_ns: NDArray[np.int64]
    events: list[Event]
    faults: tuple[Fault, ...]
    fs: float
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def channels(self) -> tuple[str, ...]:
        """Names of the columns of ``y``."""
        return CHANNELS

    def events_of(self, kind: str) -> list[Event]:
        """Return the events of one kind."""
        return [e for e in self.events if e.kind == kind]

    def to_record(self) -> Record:
        """Return the run as a :class:`fdi.data.Record` (inputs: command and nominal load)."""
        n = self.t.size
        multilabels = np.zeros((n, len(CLASS_NAMES)), dtype=bool)
        t = self.t
        for f in self.faults:
            multilabels[f.activation(t) > 0, f.fault_class] = True
        multilabels[:, 0] = ~multilabels[:, 1:].any(axis=1)
        meta = {
            **self.meta,
            "loop": "closed",
            "state_names": ["current", "speed", "temperature"],
            "events": [e.__dict__ for e in self.events],
            "diagnosis": self.diagnosis.tolist(),
        }
        return Record(
            t=self.t.copy(),
            u=np.column_stack([self.command, self.load]),
            y=self.y.copy(),
            y_clean=self.y_clean.copy(),
            labels=self.labels.copy(),
            fs=self.fs,
            channels=CHANNELS,
            inputs=("voltage", "load"),
            faults=self.faults,
            meta=meta,
            multilabels=multilabels,
            x=np.column_stack([self.current, self.speed, self.temperature]),
            reference=self.reference.copy(),
        )


_RAISED = object()


def _diagnoser_failure(exc: Exception, out: Any, k: int, t: float) -> dict[str, Any]:
    """Describe a diagnoser that raised (``out`` is ``_RAISED``) or returned no class."""
    what = f"raised {type(exc).__name__}: {exc}" if out is _RAISED else f"returned {out!r}"
    return {
        "sample": k,
        "time": t,
        "error": type(exc).__name__,
        "detail": (
            f"diagnoser {what} at sample {k}, not a class; nominal law restored, diagnoser off "
            "for the rest of the run"
        ),
    }


def _check_plant(plant: Any) -> None:
    for name in ("stepper", "voltage_for_speed", "steady_state", "speed_pi_gains"):
        if not callable(getattr(plant, name, None)):
            raise TypeError(
                f"plant must be a DCMotor (with {name}()); found {type(plant).__name__}"
            )


def simulate_closed_loop(
    plant: Any,
    controller: Any,
    diagnoser: Any,
    policy: Any,
    scenario: LoopScenario,
    *,
    noise_std: Any = None,
    law_options: dict[str, Any] | None = None,
) -> ClosedLoopResult:
    """Run plant, diagnoser and policy in closed loop (module docstring).

    Parameters
    ----------
    plant : DCMotor
        The motor.
    controller : object
        Nominal speed controller (``reset(u0)``, ``update(r, y)``; ``track``
        for bumpless switches): a :class:`~fdi.reconfiguration.PIDController`,
        :class:`~fdi.reconfiguration.SlidingModeController` or
        :class:`~fdi.reconfiguration.MPCController`.
    diagnoser : object
        Streaming diagnoser: ``reset()``, ``update(u, y) -> int`` with the
        signals of :mod:`fdi.diagnosis.streaming`, optional ``onset_``.  A
        diagnoser that raises or returns no class (NaN, None) does not stop
        the run: the loop records a ``"diagnoser_failure"`` event and
        ``meta["diagnoser_failure"]``, restores the nominal law and goes on
        without diagnosis (class 0).
    policy : object
        ``reconfigure(diagnosis, law) -> str | None``.
    scenario : LoopScenario
        Profiles, faults, noise and seed.
    noise_std : array_like of shape (len(plant.channels),), optional
        Noise levels to use instead of :meth:`LoopScenario.noise_std` (pass them
        to run several arms of one scenario without recomputing).
    law_options : dict, optional
        Keyword arguments of :class:`~fdi.reconfiguration.policies.ControlLaw`.

    Returns
    -------
    ClosedLoopResult
    """
    _check_plant(plant)
    if not isinstance(scenario, LoopScenario):
        raise TypeError(f"scenario must be a LoopScenario; found {type(scenario).__name__}")
    for name in ("reset", "update"):
        if not callable(getattr(diagnoser, name, None)):
            raise TypeError(
                f"diagnoser must have reset() and update(u, y); found {type(diagnoser).__name__} "
                f"without {name}()"
            )
    if not callable(getattr(policy, "reconfigure", None)):
        raise TypeError(
            f"policy must have reconfigure(diagnosis, law); found {type(policy).__name__}"
        )
    for f in scenario.faults:
        if f.kind in CHANNEL_KINDS:
            if f.target not in CHANNELS:
                raise FaultSpecError(
                    f"closed-loop runs measure {', '.join(CHANNELS)}; found a {f.kind} fault on "
                    f"{f.target!r}"
                )
        elif f.target not in plant.fault_targets.get(f.kind, ()):
            raise FaultSpecError(
                f"{plant.name} does not support fault kind {f.kind!r} on target {f.target!r}"
            )
    fs, n, seed = scenario.fs, scenario.n, scenario.seed
    t = scenario.t
    ref, load = scenario.profiles(plant)
    chans = tuple(plant.channels)
    if noise_std is None:
        sigma_all = scenario.noise_std(plant)
    else:
        sigma_all = np.asarray(noise_std, dtype=float).reshape(-1)
        if sigma_all.shape != (len(chans),) or not np.all(np.isfinite(sigma_all)):
            raise ShapeError(
                f"noise_std must hold {len(chans)} finite values (channels {', '.join(chans)}); "
                f"found shape {np.shape(noise_std)}"
            )
    cols = [chans.index(c) for c in CHANNELS]
    sigma = sigma_all[cols]
    z = np.random.default_rng([seed, 2]).standard_normal((n, len(chans)))[:, cols]
    noise = z * sigma
    rated = plant.rated
    chains = [
        ChannelChain(
            [f for f in scenario.faults if f.kind in CHANNEL_KINDS and f.target == ch],
            rated[ch],
            t,
            fs,
            seed,
        )
        for ch in CHANNELS
    ]
    trivial = [c.trivial for c in chains]
    stepper = plant.stepper(
        t=t,
        fs=fs,
        load=load,
        faults=[f for f in scenario.faults if f.kind not in CHANNEL_KINDS],
        oversample=scenario.oversample,
    )
    v0 = float(plant.voltage_for_speed(float(ref[0]), float(load[0])))
    x0 = plant.steady_state(v0, float(load[0]))
    stepper.reset(x0)
    law = ControlLaw(plant, fs, controller, **(law_options or {}))
    law.start(x0, v0, load0=float(load[0]))
    diagnoser.reset()

    labels = np.zeros(n, dtype=np.int64)
    for f in sorted(scenario.faults, key=lambda f: f.onset, reverse=True):
        labels[f.activation(t) > 0] = f.fault_class
    events = [
        Event(f.onset, round(f.onset * fs), "fault", f"{f.kind}/{f.target}/{f.mode}")
        for f in scenario.faults
    ]

    Y = np.empty((n, 4))
    Yc = np.empty((n, 4))
    true = np.empty((n, 3))
    cmd = np.empty(n)
    applied = np.empty(n)
    fb = np.empty(n)
    diag = np.empty(n, dtype=np.int64)
    eta = np.empty(n)
    load_hat = np.empty(n)
    times = np.empty((n, 3), dtype=np.int64)
    cpu = np.empty(n, dtype=np.int64)
    clock = time.perf_counter_ns
    cpu_clock = time.thread_time_ns
    prev = 0
    failure: dict[str, Any] | None = None
    for k in range(n):
        yk = np.empty(4)
        i_k, vb_k, w_k, T_k = stepper.outputs()
        true[k] = (i_k, w_k, T_k)
        for c, value in enumerate((i_k, vb_k, w_k, T_k)):
            if trivial[c]:
                Yc[k, c] = value
                yk[c] = value + noise[k, c]
            else:
                clean, noisy = chains[c].apply(np.array([value]), noise[k : k + 1, c], k)
                Yc[k, c] = clean[0]
                yk[c] = noisy[0]
        Y[k] = yk
        c0 = cpu_clock()
        t0 = clock()
        law.observe(yk)
        t1 = clock()
        v = law.command(float(ref[k]))
        t2 = clock()
        if failure is None:
            returned, out = False, None
            try:
                out = diagnoser.update(np.array([v, ref[k]]), yk)
                returned = True
                cls = int(out)  # NaN or a non-number raises here
            except Exception as exc:  # any failure of the user's diagnoser is reported
                failure = _diagnoser_failure(exc, out if returned else _RAISED, k, float(t[k]))
                cls = prev = 0
                restored = law.restore()
                events.append(Event(float(t[k]), k, "diagnoser_failure", failure["detail"]))
                events.append(
                    Event(
                        float(t[k]) + 1.0 / fs,
                        k + 1,
                        "reconfiguration",
                        "nominal law (diagnoser failed)" + (f": {restored}" if restored else ""),
                    )
                )
        else:
            cls = 0
        t3 = clock()
        if cls != prev:
            onset = getattr(diagnoser, "onset_", None)
            d = Diagnosis(k=k, t=float(t[k]), fault_class=cls, previous=prev, onset=onset)
            name = CLASS_NAMES[cls] if 0 <= cls < len(CLASS_NAMES) else "unknown"
            events.append(Event(float(t[k]), k, "diagnosis", f"class {cls} ({name})"))
            detail = policy.reconfigure(d, law)
            if detail:
                events.append(Event(float(t[k]) + 1.0 / fs, k + 1, "reconfiguration", detail))
            prev = cls
        t4 = clock()
        law.advance(v)
        t5 = clock()
        cpu[k] = cpu_clock() - c0
        times[k] = (t1 - t0 + t5 - t4, t3 - t2, t2 - t1 + t4 - t3)
        cmd[k] = v
        fb[k] = law._fb
        diag[k] = cls
        eta[k] = law.effectiveness.eta_
        load_hat[k] = law.load_estimate()
        applied[k] = stepper.advance(v)
    events.sort(key=lambda e: (e.sample, e.time))
    meta = {
        "plant": getattr(plant, "name", type(plant).__name__),
        "controller": repr(controller),
        "diagnoser": type(diagnoser).__name__,
        "policy": type(policy).__name__,
        "seed": seed,
        "snr_db": scenario.snr_db,
        "noise_std": sigma.tolist(),
        "vibration": "not simulated in closed loop",
        "diagnoser_failure": failure,
    }
    return ClosedLoopResult(
        t=t,
        reference=ref,
        speed=true[:, 1].copy(),
        current=true[:, 0].copy(),
        temperature=true[:, 2].copy(),
        y=Y,
        y_clean=Yc,
        command=cmd,
        applied=applied,
        load=load,
        feedback=fb,
        labels=labels,
        diagnosis=diag,
        effectiveness=eta,
        load_estimate=load_hat,
        compute_ns=times,
        cpu_ns=cpu,
        events=events,
        faults=tuple(scenario.faults),
        fs=fs,
        meta=meta,
    )
