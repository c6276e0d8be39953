r"""The model-based residual bank of the DC-motor loop.

:class:`ResidualBank` runs CUSUM-tested residuals (:class:`ResidualTest`) as one
:class:`~fdi.diagnosis.online.OnlineDiagnoser` and isolates from the latched
alarm pattern; :func:`motor_diagnoser` calibrates it on fault-free records;
:func:`torque_model` is the torque balance it tests.

Residual set of :func:`motor_diagnoser` (structured residuals, Gertler 1998,
ch. 7).  With current :math:`i`, speed :math:`\omega`, command :math:`v` and
an unknown load torque :math:`T`, the motor has one analytical redundancy
relation that does not involve :math:`T`, the current equation, and a second
one if the load is constant, the torque equation:

============== ============================================ ===== ====== ======
residual       how                                          act.  sensor mech.
============== ============================================ ===== ====== ======
``uio``        UIO on (i, w) from v, load decoupled         1     1      0
``torque``     load estimate from w with i as known input   0     1*     1
``supply``     supply-voltage reading about its rating      0     0      0
============== ============================================ ===== ====== ======

(a supply sag alarms ``uio`` and ``supply``.)  The torque residual is blind
to the voltage path (actuator and supply faults) but sees a current-sensor
bias (:math:`K_t \Delta i`) and, marked 1*, a speed-sensor fault in closed
loop: the controller moves the true speed while the reading stays, so the
measured current and speed break the torque balance for a while (about
:math:`J \beta \omega_c`).  The alarm pattern is latched over an *episode*
(from the first alarm until ``clear_after`` quiet samples), so a transient
signature counts.  Winding-resistance faults act like an actuator loss in
the current equation and are isolated as actuator faults (a limit of this
residual set, stated in the results).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import control
import numpy as np
from numpy.typing import NDArray

from fdi._validation import check_positive
from fdi.decision.cusum import CUSUM
from fdi.diagnosis.online import OnlineDiagnoser
from fdi.diagnosis.streaming import _SIGNALS, IntegrityCheck, _indices
from fdi.exceptions import ParameterError
from fdi.isolation import SignatureMatrix, isolate_class
from fdi.residuals.input_estimator import UnknownInputEstimator
from fdi.residuals.uio import UnknownInputObserver

__all__ = ["ResidualBank", "ResidualTest", "motor_diagnoser", "torque_model"]


@dataclass
class ResidualTest:
    """One tested residual of a :class:`ResidualBank`.

    Attributes
    ----------
    name : str
        Row name in the signature matrix.
    detector : Detector
        Fitted detector (``update(r) -> score``, ``threshold_``).
    generator : ResidualGenerator, optional
        Fitted generator; without one the selected ``channels`` are the residual.
    inputs : tuple of str
        Signals (names among :data:`INPUTS` and :data:`CHANNELS`) given to
        the generator as ``u``: a measured channel may be a known input (the
        torque residual takes the measured current).
    channels : tuple of str
        Signals given to the generator as ``y`` (or tested directly).
    change_point_ : int or None
        Estimated first faulty sample of the alarm in progress (None while
        quiet): for a CUSUM test the sample after the alarming statistic
        was last 0, the change-time estimate of Page (1954) (Basseville &
        Nikiforov 1993, sec. 2.2.2); for other detectors the first alarm.
    """

    name: str
    detector: Any
    generator: Any = None
    inputs: tuple[str, ...] = ("voltage_cmd",)
    channels: tuple[str, ...] = ("current", "speed")

    def __post_init__(self) -> None:
        self._iu = _indices("inputs", self.inputs, _SIGNALS)
        self._iy = _indices("channels", self.channels, _SIGNALS)
        self.inputs = tuple(self.inputs)
        self.channels = tuple(self.channels)
        if self.generator is not None:
            # One generator and one CUSUM: the compiled single-step path when it applies.
            self._online: OnlineDiagnoser | None = OnlineDiagnoser(
                [self.generator], [self.detector]
            )
        else:
            self._online = None
        self.reset()

    def reset(self) -> None:
        """Clear the streaming state."""
        if self._online is not None:
            self._online.reset()
        else:
            self.detector.reset()
        self._last = False
        self._k = 0
        self._zero: NDArray[np.int64] | None = None
        self.change_point_: int | None = None

    def _track(self, alarm: bool) -> None:
        """Update the last-zero samples of the CUSUM statistics and the change point."""
        k = self._k
        self._k += 1
        g = None if self._online is None else self._online.cusum_statistics()
        zero = self._zero
        if g is not None:
            if zero is None:
                zero = self._zero = np.full(g.size, -1, dtype=np.int64)
            zero[g <= 0.0] = k
        if not alarm:
            self.change_point_ = None
        elif self.change_point_ is None:
            last = k - 1 if g is None or zero is None else int(zero[int(np.argmax(g))])
            self.change_point_ = last + 1

    def alarm(self, signals: NDArray[np.float64]) -> bool:
        """Process one sample (``INPUTS + CHANNELS`` values); return the alarm bit.

        A lost known input (a NaN current used as input) skips the sample:
        the bit holds.
        """
        if self._online is not None:
            u = signals[self._iu]
            if not np.all(np.isfinite(u)):
                self._k += 1
                return self._last
            self._last = self._online.update(u, signals[self._iy]) != 0
        else:
            self.detector.update(signals[self._iy])
            self._last = bool(self.detector.alarm_)
        self._track(self._last)
        return self._last


class ResidualBank:
    """Model-based streaming diagnoser: tested residuals, latched isolation, integrity check.

    Every sample each :class:`ResidualTest` gives an alarm bit.  From the
    first alarm the bits are OR-ed into the *episode pattern*, which is
    isolated against the signature (:func:`fdi.isolation.isolate_class`,
    nearest column; -1 for a tie between classes); the episode ends, and the
    diagnosis returns to 0, after ``clear_after`` samples without any alarm.
    A new class is reported only once it has been the isolated class for
    ``confirm`` consecutive samples (while an earlier class is kept).  An
    :class:`IntegrityCheck` alarm overrides with class 5 (software): the
    residuals of a sensor unit that drops or freezes readings are not to be
    trusted.

    Parameters
    ----------
    tests : sequence of ResidualTest
        The residuals; their names are the signature's rows, in order.
    signature : SignatureMatrix
        Rows = tests, with fault classes.
    integrity : IntegrityCheck, optional
        Software-fault check.
    clear_after : int
        Quiet samples that end an episode.
    confirm : int
        Samples a new isolated class must hold before it is reported.
    warmup : int
        Start-up samples (observer transients): a test's alarms count only
        from its first quiet sample after ``warmup`` samples.

    Attributes
    ----------
    pattern_ : ndarray of bool
        Alarm bits of the last sample.
    latched_ : ndarray of bool
        Episode pattern.
    onset_ : int or None
        Estimated first faulty sample of the current episode: the earliest
        :attr:`ResidualTest.change_point_` of the tests that have alarmed in
        it (the CUSUM change-time estimate, before the first alarm).
    fault_class_ : int
        Last reported class.
    """

    def __init__(
        self,
        tests: Sequence[ResidualTest],
        signature: SignatureMatrix,
        *,
        integrity: IntegrityCheck | None = None,
        clear_after: int = 400,
        confirm: int = 1,
        warmup: int = 200,
    ) -> None:
        tests = list(tests)
        if not tests or not all(isinstance(t, ResidualTest) for t in tests):
            raise TypeError("tests must be a non-empty sequence of ResidualTest")
        if not isinstance(signature, SignatureMatrix):
            raise TypeError(
                f"signature must be a SignatureMatrix; found {type(signature).__name__}"
            )
        names = tuple(t.name for t in tests)
        if signature.residuals != names:
            raise ParameterError(
                f"signature rows must be the tests in order {names}; found {signature.residuals}"
            )
        if signature.classes is None:
            raise ParameterError("signature needs classes= (fault name -> class)")
        for name, val, low in (
            ("clear_after", clear_after, 1),
            ("confirm", confirm, 1),
            ("warmup", warmup, 0),
        ):
            if isinstance(val, bool) or not isinstance(val, int) or val < low:
                raise ParameterError(f"{name} must be an int >= {low}; found {val!r}")
        self.warmup = warmup
        self.tests = tests
        self.signature = signature
        self.integrity = integrity
        self.clear_after = clear_after
        self.confirm = confirm
        self._isolated: dict[bytes, int] = {}
        self.reset()

    def reset(self) -> ResidualBank:
        """Clear every test and the episode."""
        for t in self.tests:
            t.reset()
        if self.integrity is not None:
            self.integrity.reset()
        n = len(self.tests)
        self._armed = np.zeros(n, dtype=bool)
        self.pattern_ = np.zeros(n, dtype=bool)
        self.latched_ = np.zeros(n, dtype=bool)
        self.k_ = 0
        self._quiet = 0
        self._active = False
        self._episode_onset: int | None = None
        self.onset_: int | None = None
        self.fault_class_ = 0
        self._candidate = 0
        self._held = 0
        return self

    def _isolate(self, pattern: NDArray[np.bool_]) -> int:
        key = pattern.tobytes()
        c = self._isolated.get(key)
        if c is None:
            c = self._isolated[key] = int(isolate_class(pattern.astype(int), self.signature))
        return c

    def update(self, u: Any, y: Any) -> int:
        """Process one sample; return the diagnosed class.

        ``u`` holds the known inputs (:data:`~fdi.diagnosis.streaming.INPUTS`),
        ``y`` the measurements (:data:`~fdi.diagnosis.streaming.CHANNELS`); a
        NaN in ``y`` is a lost sample, a non-finite ``u`` raises
        :class:`~fdi.exceptions.ParameterError` before any state changes.
        """
        u = np.asarray(u, dtype=float)
        y = np.asarray(y, dtype=float)
        if not np.isfinite(u).all():
            raise ParameterError(f"u must be finite (the known inputs); found {u.tolist()!r}")
        signals = np.concatenate([u, y])
        k = self.k_
        self.k_ += 1
        pattern = self.pattern_
        for j, t in enumerate(self.tests):
            bit = t.alarm(signals)
            # Start-up: a test counts once it has been quiet after the warm-up (its
            # statistic may still carry the observers' initial transient).
            if not self._armed[j]:
                self._armed[j] = k >= self.warmup and not bit
                bit = False
            pattern[j] = bit
        if pattern.any():
            if not self._active:
                self._active = True
                self._episode_onset = k
                self.latched_[:] = False
            start = k if self._episode_onset is None else self._episode_onset
            for i in np.flatnonzero(pattern & ~self.latched_):
                cp = self.tests[int(i)].change_point_
                if cp is not None and cp < start:
                    start = cp
            self._episode_onset = start
            self.latched_ |= pattern
            self._quiet = 0
        elif self._active:
            self._quiet += 1
            if self._quiet >= self.clear_after:
                self._active = False
                self._episode_onset = None
                self.latched_[:] = False
        sw = 0 if self.integrity is None else self.integrity.update(u, y)
        if sw:
            c = 5
            onset = self.integrity.onset_ if self.integrity is not None else None
        elif self._active:
            c = self._isolate(self.latched_)
            onset = self._episode_onset
        else:
            c, onset = 0, None
        # Confirmation: a change of class is reported after `confirm` samples.
        if c == self.fault_class_:
            self._held = 0
            self._candidate = c
        else:
            self._held = self._held + 1 if c == self._candidate else 1
            self._candidate = c
            if self._held >= self.confirm or c == 5:
                self.fault_class_ = c
                self._held = 0
        self.onset_ = onset if self.fault_class_ != 0 else None
        return self.fault_class_


def torque_model(motor: Any) -> control.StateSpace:
    r"""Return the torque equation with the current as a known input (continuous time).

    .. math::

        J \dot\omega = K_t i - b \omega - T_{load}

    States ``speed``, inputs ``current, load``, output ``speed``.  Residual
    generators discretise it with a zero-order hold on the sampled current
    (an approximation while the current moves within a sample; the
    calibration on healthy closed-loop data absorbs it).
    """
    p = motor.params
    return control.ss(
        [[-p.b / p.J]],
        [[p.Kt / p.J, -1.0 / p.J]],
        [[1.0]],
        [[0.0, 0.0]],
        inputs=["current", "load"],
        outputs=["speed"],
        states=["speed"],
        name="dc_motor_torque",
    )


#: Signature of :func:`motor_diagnoser` (rows uio, torque, supply).
MOTOR_SIGNATURE: Mapping[str, tuple[tuple[int, int, int], int]] = {
    "actuator": ((1, 0, 0), 1),
    "sensor": ((1, 1, 0), 2),
    "mechanical": ((0, 1, 0), 3),
    "supply": ((1, 0, 1), 4),
}


def motor_diagnoser(
    motor: Any,
    fs: float,
    healthy: Sequence[Any],
    *,
    false_alarm_rate: float = 1e-3,
    drift: float = 1.0,
    bandwidth_hz: float = 100.0,
    warmup: int = 200,
    clear_after: int = 400,
    confirm: int = 1,
    repeats: int = 5,
) -> ResidualBank:
    """Build and calibrate the model-based closed-loop diagnoser of the DC motor.

    The residuals of the module docstring, each tested by a two-sided CUSUM
    calibrated for ``false_alarm_rate`` on healthy closed-loop records, the
    signature :data:`MOTOR_SIGNATURE` and an :class:`IntegrityCheck` on
    current and speed.  The design follows ``benchmarks/detection_delay.py``
    (UIO with the load decoupled, CUSUM on standardised residuals).

    Parameters
    ----------
    motor : DCMotor
        The motor the residuals are designed on.
    fs : float
        Sampling rate in Hz.
    healthy : sequence of Record
        Fault-free closed-loop records (``simulate(..., controller=...)`` or
        :meth:`ClosedLoopResult.to_record`) with channels ``current``,
        ``voltage``, ``speed`` and the commanded voltage as ``u[:, 0]``.
    false_alarm_rate : float
        Per-sample false-alarm rate each CUSUM is calibrated for.
    drift : float
        CUSUM drift (half the standardised change it is tuned for).
    bandwidth_hz : float
        UIO bandwidth.  The defaults (100 Hz, drift 1.0) were chosen on
        separate tuning seeds (isolation delay of an actuator loss and a
        speed-sensor bias, false alarms on fresh healthy runs), not on the
        seeds the benchmark reports.
    warmup : int
        Samples at the start of each healthy record left out of the calibration.
    clear_after, confirm : int
        As in :class:`ResidualBank`.
    repeats : int
        As in :class:`IntegrityCheck`.
    """
    fs = check_positive("fs", fs)
    healthy = list(healthy)
    if not healthy:
        raise ParameterError("healthy must hold at least one fault-free record; found none")
    cols: dict[str, int] = {}
    for rec in healthy:
        for ch in ("current", "voltage", "speed"):
            if ch not in rec.channels:
                raise ParameterError(
                    f"healthy records need channel {ch!r}; found {', '.join(rec.channels)}"
                )
        cols = {ch: rec.channels.index(ch) for ch in ("current", "voltage", "speed")}
        if rec.n_samples <= warmup + 10:
            raise ParameterError(
                f"healthy records must be longer than warmup + 10 = {warmup + 10} samples; "
                f"found {rec.n_samples}"
            )
    uio = UnknownInputObserver(
        fs=fs,
        unknown_inputs=("load",),
        bandwidth_hz=bandwidth_hz,
        outputs=("current", "speed"),
    ).fit(motor)
    speed = np.concatenate([r.y[warmup:, [cols["speed"]]] for r in healthy])
    torque = UnknownInputEstimator(
        fs=fs, unknown_input="load", input_std=0.01 * float(motor.params.T_rated)
    ).fit(torque_model(motor), Y=speed[np.isfinite(speed[:, 0])])

    def cusum(R: NDArray[np.float64]) -> Any:
        return CUSUM(drift=drift, false_alarm_rate=false_alarm_rate).fit(R)

    R_uio = np.concatenate(
        [
            uio.residuals(r.u[:, [0]], r.y[:, [cols["current"], cols["speed"]]])[warmup:]
            for r in healthy
        ]
    )
    R_tq = np.concatenate(
        [
            torque.residuals(r.y[:, [cols["current"]]], r.y[:, [cols["speed"]]])[warmup:]
            for r in healthy
        ]
    )
    R_sup = np.concatenate([r.y[warmup:, [cols["voltage"]]] for r in healthy])
    tests = [
        ResidualTest("uio", cusum(R_uio), uio, ("voltage_cmd",), ("current", "speed")),
        ResidualTest("torque", cusum(R_tq), torque, ("current",), ("speed",)),
        ResidualTest("supply", cusum(R_sup), None, (), ("voltage",)),
    ]
    faults = list(MOTOR_SIGNATURE)
    matrix = np.array([MOTOR_SIGNATURE[f][0] for f in faults]).T
    signature = SignatureMatrix(
        matrix,
        residuals=[t.name for t in tests],
        faults=faults,
        classes={f: MOTOR_SIGNATURE[f][1] for f in faults},
    )
    return ResidualBank(
        tests,
        signature,
        integrity=IntegrityCheck(("current", "speed"), repeats),
        clear_after=clear_after,
        confirm=confirm,
    )
