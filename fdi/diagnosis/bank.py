r"""The model-based residual bank of the DC-motor loop.

:class:`ResidualBank` runs CUSUM-tested residuals (:class:`ResidualTest`, each
through its generator's and its detector's compiled streaming steps) and
isolates from the latched alarm pattern; :func:`motor_diagnoser` calibrates it
on fault-free records; :func:`torque_model` is the torque balance it tests.

Residual set of :func:`motor_diagnoser` (structured residuals, Gertler 1998,
ch. 7).  With current :math:`i`, speed :math:`\omega`, command :math:`v` and
an unknown load torque :math:`T`, the motor has one analytical redundancy
relation that does not involve :math:`T`, the current equation, and a second
one if the load is constant, the torque equation:

============== ============================================ ==== ======= ==== ======
residual       how                                          act. sensor  mech supply
                                                                 (+ / -)
============== ============================================ ==== ======= ==== ======
``uio``        UIO on (i, w) from v, load decoupled         1    1 / 1   0    1
``torque``     load estimate from w with i as known input   0    1*/ 1*  1    0
``supply``     supply-voltage reading about its rating      0    0 / 0   0    1
``vs+``        virtual sensor, measured w above estimate    0    1 / 0   0    0
``vs-``        virtual sensor, measured w below estimate    1    0 / 1   1    1
============== ============================================ ==== ======= ==== ======

The torque residual is blind to the voltage path (actuator and supply
faults) but sees a current-sensor bias (:math:`K_t \Delta i`) and, marked
1*, a speed-sensor fault in closed loop: the controller moves the true speed
while the reading stays, so the measured current and speed break the torque
balance for a while (about :math:`J \beta \omega_c`).  The virtual-sensor
residual (:class:`~fdi.diagnosis.virtual_sensor.VirtualSensorResidual`:
measured speed minus the speed a current-only observer estimates) is tested
by the two one-sided halves of its CUSUM, so its sign is a signature row of
its own: a speed-sensor bias upwards reads above the estimate at once, an
actuator loss, a supply sag or a load step leaves the true (and measured)
speed below it.  The alarm pattern is latched over an *episode* (from the
first alarm until ``clear_after`` quiet samples), so a transient signature
counts, and isolated by the column that covers it
(:func:`fdi.isolation.isolate_covering`).  Winding-resistance faults act
like an actuator loss in the current equation and are isolated as actuator
faults (a limit of this residual set, measured by
``benchmarks/winding_isolation.py``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import control
import numpy as np
from numpy.typing import NDArray

from fdi._validation import check_choice, check_positive
from fdi.decision.cusum import CUSUM
from fdi.diagnosis.streaming import _SIGNALS, IntegrityCheck, _indices
from fdi.diagnosis.virtual_sensor import VirtualSensorResidual
from fdi.exceptions import ParameterError, ShapeError
from fdi.isolation import SignatureMatrix, isolate_class, isolate_covering
from fdi.residuals.input_estimator import UnknownInputEstimator
from fdi.residuals.uio import UnknownInputObserver

__all__ = ["ResidualBank", "ResidualTest", "motor_diagnoser", "torque_model"]


_GENERATOR, _DIRECT_CUSUM, _DIRECT = 0, 1, 2


@dataclass
class ResidualTest:
    """One tested residual of a :class:`ResidualBank`.

    Attributes
    ----------
    name : str
        Row name in the signature matrix (a directional test has two rows,
        ``name + "+"`` and ``name + "-"``).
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
    directional : bool
        Report the two one-sided halves of a CUSUM on a single residual as
        two alarm bits, :math:`g^+ > h` and :math:`g^- > h` (rows ``+`` and
        ``-``), so that the signature can tell the residual's sign.
    persist : int
        Consecutive samples a statistic must stay above :math:`h` before its
        bit is set (1: at once).  On a white residual a false excursion
        above :math:`h` is short, a fault's lasts.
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
    directional: bool = False
    persist: int = 1

    def __post_init__(self) -> None:
        self._iu = _indices("inputs", self.inputs, _SIGNALS)
        self._iy = _indices("channels", self.channels, _SIGNALS)
        self.inputs = tuple(self.inputs)
        self.channels = tuple(self.channels)
        if not isinstance(self.directional, bool):
            raise TypeError(f"directional must be a bool; found {type(self.directional).__name__}")
        p = self.persist
        if isinstance(p, bool) or not isinstance(p, int) or p < 1:
            raise ParameterError(f"persist must be an int >= 1; found {p!r}")
        self._has_stats = type(self.detector) is CUSUM
        # The generator's u and y, refilled every sample (its step copies them).
        self._ub = np.empty(len(self._iu))
        self._yb = np.empty(len(self._iy))
        plain_cusum = type(self.detector) is CUSUM and not self.detector.restart
        if self.generator is not None:
            # The generator's and the detector's own compiled steps (cached on disk): a
            # fused OnlineDiagnoser kernel is compiled per chain, seconds in every process.
            self._mode = _GENERATOR
        elif plain_cusum and len(self._iy) == 1 and self.detector.scale in ("fit", "none"):
            # A CUSUM on one raw channel: the recursion of fdi.decision.cusum in scalars.
            d = self.detector
            fit = d.scale == "fit"
            self._loc = float(d.scaler_.loc_[0]) if fit else 0.0
            self._inv = 1.0 / float(d.scaler_.scale_[0]) if fit else 1.0
            self._drift = float(d.drift)
            self._mode = _DIRECT_CUSUM
        else:
            self._mode = _DIRECT
        self._h = float(getattr(self.detector, "threshold_", math.inf))
        if self.directional:
            n_res = getattr(self.detector, "n_residuals_", None)
            if not plain_cusum or n_res != 1:
                raise ParameterError(
                    f"directional test {self.name!r} needs a CUSUM (without restart) on one "
                    f"residual; found {type(self.detector).__name__} on {n_res} residual(s)"
                )
        self.reset()

    @property
    def rows(self) -> tuple[str, ...]:
        """Names of this test's alarm bits (signature rows)."""
        return (self.name + "+", self.name + "-") if self.directional else (self.name,)

    def reset(self) -> None:
        """Clear the streaming state."""
        if self.generator is not None:
            self.generator.reset()
        self.detector.reset()
        # A CUSUM's statistics: a view of its streaming state, updated in place.
        self._stats = self.detector.statistics_ if self._has_stats else None
        self._g = [0.0, 0.0]
        self._above = [0, 0]
        self._last = 0
        self._k = 0
        self._zero: list[int] | None = None
        self.change_point_: int | None = None

    def alarm(self, signals: Any) -> bool:
        """Process one sample (``INPUTS + CHANNELS`` values); return the alarm bit.

        A lost known input (a NaN current used as input) skips the sample:
        the bit holds.
        """
        return self.step([float(v) for v in np.asarray(signals, dtype=float)]) != 0

    def step(self, sig: list[float]) -> int:
        """Process one sample given as a list of floats (``INPUTS + CHANNELS``); return its bits.

        Bit 0 is the alarm (a directional test: :math:`g^+ > h`), bit 1 the
        directional test's :math:`g^- > h`.  A lost known input skips the
        sample and the bits hold; a lost measurement (NaN or inf) is
        predicted over (generator) or skipped (a directly tested channel).
        """
        k = self._k
        self._k += 1
        mode = self._mode
        g: list[float] | None
        if mode == _GENERATOR:
            ub, yb = self._ub, self._yb
            for j, i in enumerate(self._iu):
                v = sig[i]
                if not math.isfinite(v):
                    return self._last
                ub[j] = v
            for j, i in enumerate(self._iy):
                yb[j] = sig[i]
            r = self.generator.update(ub, yb)
            self.detector.update(r)
            alarm = bool(self.detector.alarm_)
            g = None if self._stats is None else self._stats.tolist()
        elif mode == _DIRECT_CUSUM:
            x = sig[self._iy[0]]
            g = self._g
            if math.isfinite(x):
                z = (x - self._loc) * self._inv
                gp = g[0] + z - self._drift
                gm = g[1] - z - self._drift
                g[0] = gp if gp > 0.0 else 0.0
                g[1] = gm if gm > 0.0 else 0.0
            alarm = g[0] > self._h or g[1] > self._h
        else:
            self.detector.update(np.array([sig[i] for i in self._iy]))
            alarm = bool(self.detector.alarm_)
            g = None
        if self.directional and g is not None:
            above = self._above
            above[0] = above[0] + 1 if g[0] > self._h else 0
            above[1] = above[1] + 1 if g[1] > self._h else 0
            bits = (above[0] >= self.persist) | ((above[1] >= self.persist) << 1)
            alarm = bits != 0
        elif self.persist > 1:
            above = self._above
            above[0] = above[0] + 1 if alarm else 0
            alarm = above[0] >= self.persist
            bits = int(alarm)
        else:
            bits = int(alarm)
        # Last-zero samples of the CUSUM statistics and the change point of the alarm.
        zero = self._zero
        if g is not None:
            if zero is None:
                zero = self._zero = [-1] * len(g)
            for j, v in enumerate(g):
                if v <= 0.0:
                    zero[j] = k
        if not alarm:
            self.change_point_ = None
        elif self.change_point_ is None:
            if g is None or zero is None:
                last = k - 1
            else:
                last = zero[max(range(len(g)), key=g.__getitem__)]
            self.change_point_ = last + 1
        self._last = bits
        return bits


#: Isolation rules of :class:`ResidualBank`.
ISOLATION_RULES: tuple[str, ...] = ("nearest", "covering")


class ResidualBank:
    """Model-based streaming diagnoser: tested residuals, latched isolation, integrity check.

    Every sample each :class:`ResidualTest` gives its alarm bits (one, or
    two for a directional test).  From the first alarm the bits are OR-ed
    into the *episode pattern*, which is isolated against the signature:
    ``isolation="nearest"`` takes the nearest column
    (:func:`fdi.isolation.isolate_class`; -1 for a tie between classes),
    ``"covering"`` the columns that contain every alarm
    (:func:`fdi.isolation.isolate_covering`).  The episode ends, and the
    diagnosis returns to 0, after ``clear_after`` samples without any alarm.
    A new class is reported only once it has been the isolated class for
    ``confirm`` consecutive samples (while an earlier class is kept).  An
    :class:`IntegrityCheck` alarm overrides with class 5 (software): the
    residuals of a sensor unit that drops or freezes readings are not to be
    trusted.

    Parameters
    ----------
    tests : sequence of ResidualTest
        The residuals; their rows (:attr:`ResidualTest.rows`) are the
        signature's rows, in order.
    signature : SignatureMatrix
        Rows = the tests' rows, with fault classes.
    integrity : IntegrityCheck, optional
        Software-fault check.
    clear_after : int
        Quiet samples that end an episode.
    confirm : int
        Samples a new isolated class must hold before it is reported.
    warmup : int
        Start-up samples (observer transients): a test's alarms count only
        from its first quiet sample after ``warmup`` samples.
    isolation : {"nearest", "covering"}
        Isolation rule of the episode pattern (above).

    Attributes
    ----------
    pattern_ : ndarray of bool
        Alarm bits of the last sample (one per signature row).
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
        isolation: str = "nearest",
    ) -> None:
        tests = list(tests)
        if not tests or not all(isinstance(t, ResidualTest) for t in tests):
            raise TypeError("tests must be a non-empty sequence of ResidualTest")
        if not isinstance(signature, SignatureMatrix):
            raise TypeError(
                f"signature must be a SignatureMatrix; found {type(signature).__name__}"
            )
        names = tuple(r for t in tests for r in t.rows)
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
        self.isolation = check_choice("isolation", isolation, ISOLATION_RULES)
        self.warmup = warmup
        self.tests = tests
        self.signature = signature
        self.integrity = integrity
        self.clear_after = clear_after
        self.confirm = confirm
        # Bit offset and width of every test in the row pattern (an int, bit i: row i).
        self._layout: list[tuple[int, int]] = []
        off = 0
        for t in tests:
            self._layout.append((off, len(t.rows)))
            off += len(t.rows)
        self._n_rows = off
        self._isolated: dict[int, int] = {}
        self.reset()

    def reset(self) -> ResidualBank:
        """Clear every test and the episode."""
        for t in self.tests:
            t.reset()
        if self.integrity is not None:
            self.integrity.reset()
        self._armed = [False] * len(self.tests)
        self._pattern = 0
        self._latched = 0
        self.k_ = 0
        self._quiet = 0
        self._active = False
        self._episode_onset: int | None = None
        self.onset_: int | None = None
        self.fault_class_ = 0
        self._candidate = 0
        self._held = 0
        return self

    def _bits(self, code: int) -> NDArray[np.bool_]:
        return np.array([(code >> i) & 1 for i in range(self._n_rows)], dtype=bool)

    @property
    def pattern_(self) -> NDArray[np.bool_]:
        """Alarm bits of the last sample, one per signature row."""
        return self._bits(self._pattern)

    @property
    def latched_(self) -> NDArray[np.bool_]:
        """The episode pattern, one bit per signature row."""
        return self._bits(self._latched)

    def _isolate(self, code: int) -> int:
        c = self._isolated.get(code)
        if c is None:
            rule = isolate_covering if self.isolation == "covering" else isolate_class
            c = self._isolated[code] = int(rule(self._bits(code).astype(int), self.signature))
        return c

    def update(self, u: Any, y: Any) -> int:
        """Process one sample; return the diagnosed class.

        ``u`` holds the known inputs (:data:`~fdi.diagnosis.streaming.INPUTS`),
        ``y`` the measurements (:data:`~fdi.diagnosis.streaming.CHANNELS`); a
        NaN or inf in ``y`` is a lost sample; a ``u`` or ``y`` of another
        length raises :class:`~fdi.exceptions.ShapeError` and a non-finite
        ``u`` :class:`~fdi.exceptions.ParameterError`, before any state changes.
        """
        try:
            u0, u1 = u
            y0, y1, y2, y3 = y
            sig = [float(u0), float(u1), float(y0), float(y1), float(y2), float(y3)]
        except (TypeError, ValueError):
            raise ShapeError(
                f"update needs u of {len(_SIGNALS) - 4} numbers ({', '.join(_SIGNALS[:2])}) and "
                f"y of 4 ({', '.join(_SIGNALS[2:])}); found {np.shape(u)} and {np.shape(y)}"
            ) from None
        if not (math.isfinite(sig[0]) and math.isfinite(sig[1])):
            raise ParameterError(f"u must be finite (the known inputs); found {sig[:2]!r}")
        k = self.k_
        self.k_ += 1
        pattern = 0
        armed = self._armed
        for j, t in enumerate(self.tests):
            bits = t.step(sig)
            # Start-up: a test counts once it has been quiet after the warm-up (its
            # statistic may still carry the observers' initial transient).
            if not armed[j]:
                armed[j] = k >= self.warmup and not bits
                continue
            if bits:
                pattern |= bits << self._layout[j][0]
        self._pattern = pattern
        if pattern:
            if not self._active:
                self._active = True
                self._episode_onset = k
                self._latched = 0
            start = k if self._episode_onset is None else self._episode_onset
            new = pattern & ~self._latched
            if new:
                for j, (off, width) in enumerate(self._layout):
                    if (new >> off) & ((1 << width) - 1):
                        cp = self.tests[j].change_point_
                        if cp is not None and cp < start:
                            start = cp
            self._episode_onset = start
            self._latched |= pattern
            self._quiet = 0
        elif self._active:
            self._quiet += 1
            if self._quiet >= self.clear_after:
                self._active = False
                self._episode_onset = None
                self._latched = 0
        sw = 0 if self.integrity is None else self.integrity.update(u, sig[2:])
        if sw:
            c = 5
            onset = self.integrity.onset_ if self.integrity is not None else None
        elif self._active:
            c = self._isolate(self._latched)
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


#: Signature of :func:`motor_diagnoser` (rows uio, torque, supply, vs+, vs-): per fault,
#: its row bits and class.  The virtual-sensor residual ``vs`` gives a column per sign:
#: a speed reading biased high fires ``vs+``, one biased low ``vs-`` (as an actuator loss
#: and a supply sag do).  A load step moves current and speed as the observer's model
#: expects; its column allows ``vs-`` so that a late excursion is not taken for a sensor.
MOTOR_SIGNATURE: Mapping[str, tuple[tuple[int, ...], int]] = {
    "actuator": ((1, 0, 0, 0, 1), 1),
    "sensor_high": ((1, 1, 0, 1, 0), 2),
    "sensor_low": ((1, 1, 0, 0, 1), 2),
    "mechanical": ((0, 1, 0, 0, 1), 3),
    "supply": ((1, 0, 1, 0, 1), 4),
}
#: Signature of :func:`motor_diagnoser` without the virtual-sensor residual (rows uio,
#: torque, supply), isolated by the nearest column.
MOTOR_SIGNATURE_NO_VS: Mapping[str, tuple[tuple[int, ...], int]] = {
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
    virtual_sensor_hz: float | None = 50.0,
    virtual_sensor_drift: float | None = 2.0,
    virtual_sensor_persist: int = 2,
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
    virtual_sensor_hz : float or None
        Bandwidth of the current-only observer of the directional
        virtual-sensor residual (:class:`~fdi.diagnosis.virtual_sensor.VirtualSensorResidual`,
        tested by the two halves of its CUSUM, isolated by the covering rule
        of :func:`fdi.isolation.isolate_covering`); ``None`` leaves it out
        (the signature :data:`MOTOR_SIGNATURE_NO_VS`, nearest column).
    virtual_sensor_drift : float, optional
        CUSUM drift of the virtual-sensor residual (``None``: ``drift``).
    virtual_sensor_persist : int
        :attr:`ResidualTest.persist` of the virtual-sensor test.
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
    table = MOTOR_SIGNATURE_NO_VS
    if virtual_sensor_hz is not None:
        vs = VirtualSensorResidual(fs=fs, bandwidth_hz=virtual_sensor_hz).fit(motor)
        R_vs = np.concatenate(
            [
                vs.residuals(r.u[:, [0]], r.y[:, [cols["current"], cols["speed"]]])[warmup:]
                for r in healthy
            ]
        )
        vs_cusum = CUSUM(
            drift=drift if virtual_sensor_drift is None else virtual_sensor_drift,
            false_alarm_rate=false_alarm_rate,
        ).fit(R_vs)
        tests.append(
            ResidualTest(
                "vs",
                vs_cusum,
                vs,
                ("voltage_cmd",),
                ("current", "speed"),
                directional=True,
                persist=virtual_sensor_persist,
            )
        )
        table = MOTOR_SIGNATURE
    faults = list(table)
    matrix = np.array([table[f][0] for f in faults]).T
    signature = SignatureMatrix(
        matrix,
        residuals=[r for t in tests for r in t.rows],
        faults=faults,
        classes={f: table[f][1] for f in faults},
    )
    return ResidualBank(
        tests,
        signature,
        integrity=IntegrityCheck(("current", "speed"), repeats),
        clear_after=clear_after,
        confirm=confirm,
        isolation="nearest" if virtual_sensor_hz is None else "covering",
    )
