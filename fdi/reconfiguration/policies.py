# Over 700 lines: the control law the policies change and the small policies acting on it.
r"""Reconfiguration policies and the control law they change.

A **policy** is an object with one method,
``reconfigure(diagnosis, law) -> str | None``, called by
:func:`~fdi.reconfiguration.loop.simulate_closed_loop` whenever the
diagnoser's output changes.  It changes the :class:`ControlLaw` in effect
(feedback source, drive-gain compensation, feed-forward, limits, controller)
and returns a short description of what it did (an event of the record), or
``None`` for no change.  A user's policy is any object with that method; the
loop never needs to know it.

The control law computes, every sample,

.. math::

    v = C(r, \omega_{fb}) + v_{ff}, \qquad
    v_{cmd} = \mathrm{clip}\Big(\frac{v}{\hat\eta},\
        \frac{K_e \hat\omega - R I_{lim}}{\hat\eta},\
        \frac{K_e \hat\omega + R I_{lim}}{\hat\eta}\Big),
    \qquad |v_{cmd}| \le V_{lim},

where each term is off until a policy turns it on: the feedback
:math:`\omega_{fb}` is the measured speed, the observer's estimate from the
current (*virtual sensor*) or the measurement with lost and frozen samples
replaced by that estimate (*hold and predict*); :math:`1/\hat\eta` rescales
the command by the estimated drive effectiveness (*virtual actuator*, the
recursive-least-squares estimate of
:class:`~fdi.control.estimators.EffectivenessRLS`); :math:`v_{ff} =
R \hat T_f / K_t` feeds the observer's load-torque estimate, low-pass
filtered, forward (*disturbance observer*); :math:`I_{lim}` limits the quasi-static current
(:math:`\tau_e \ll 1/f_s`, so :math:`i \approx (v - K_e\omega)/R`) and
:math:`V_{lim}` is the duty-cycle limit of the drive.  When an external limit
cuts the controller's output, the controller is told the command in effect
(``track``), which is back-calculation anti-windup with a tracking time of one
sample.  A controller that declares its own limits (``set_limits``, the MPC)
gets them as parameters instead.

Built-in policies, one per fault class (Blanke et al., *Diagnosis and
Fault-Tolerant Control*, 3rd ed., 2016, ch. 7-8, for the principles):

============================ ==================================================
class                        policy
============================ ==================================================
1 actuator                   :class:`VirtualActuator` (gain rescale by 1/eta)
2 sensor                     :class:`VirtualSensor` (observer speed as feedback)
3 mechanical                 the nominal law (its integral action rejects a
                             load step; :func:`default_policy` says why), or
                             :class:`DisturbanceFeedforward`,
                             :class:`SwitchController` (e.g. to sliding mode)
4 electrical                 :class:`ElectricalDerate` (re-tune, derate current)
5 software                   :class:`HoldAndPredict`
============================ ==================================================

:class:`ClassPolicy` dispatches on the class (restoring the nominal law
first; a first diagnosis of an actuator or electrical fault that comes too
late after its onset estimate leaves the nominal law, see
:func:`default_policy`), :func:`default_policy` builds the table above.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from fdi._validation import check_in_range, check_positive
from fdi.control.estimators import (
    EffectivenessRLS,
    StateEstimate,
    augmented_motor_model,
)
from fdi.exceptions import ParameterError
from fdi.faults import CLASS_NAMES
from fdi.residuals.luenberger import LuenbergerObserver

__all__ = [
    "DEFAULT_ACT_WITHIN",
    "FEEDBACK_MODES",
    "ClassPolicy",
    "ControlLaw",
    "Diagnosis",
    "DisturbanceFeedforward",
    "ElectricalDerate",
    "HoldAndPredict",
    "NoReconfiguration",
    "Policy",
    "SwitchController",
    "VirtualActuator",
    "VirtualSensor",
    "default_policy",
]

#: Sources of the speed fed back to the controller.
FEEDBACK_MODES = ("measured", "estimate", "hold_predict")


@dataclass(frozen=True)
class Diagnosis:
    """A change of the diagnoser's output, as a policy sees it.

    Attributes
    ----------
    k : int
        Sample at which the diagnoser reported the new class.
    t : float
        Its time, s.
    fault_class : int
        The new class (0 healthy, -1 unknown, else :data:`fdi.faults.FAULT_CLASSES`).
    previous : int
        The class before.
    onset : int or None
        The diagnoser's estimate of the fault's first sample (``onset_``), if it has one.
    """

    k: int
    t: float
    fault_class: int
    previous: int
    onset: int | None = None


@runtime_checkable
class Policy(Protocol):
    """What the closed loop needs from a reconfiguration policy: one method."""

    def reconfigure(self, diagnosis: Diagnosis, law: ControlLaw) -> str | None:
        """Change ``law`` for ``diagnosis``; return what was done (or None: nothing)."""
        ...


class ControlLaw:
    r"""The control configuration in effect (module docstring); policies change it.

    Parameters
    ----------
    motor : DCMotor
        The motor (parameters and ZOH model for the estimators).
    fs : float
        Sampling rate in Hz.
    controller : object
        The nominal controller: ``reset(u0)``, ``update(r, y) -> float``
        and, for bumpless switches, ``track(u, r, y)``.  A controller with a
        ``measured`` attribute (a tuple of channel names, e.g. the MPC's
        ``("current", "speed")``) gets those channels as ``y``.
    observer_hz : float
        Bandwidth of the two state observers.
    feedforward_hz : float
        Cut-off of the first-order low-pass (the Q-filter of a disturbance
        observer) on the load estimate before it is fed forward; it keeps the
        estimate's noise out of the command.
    eta_min : float
        Smallest drive effectiveness compensated (bounds the gain :math:`1/\hat\eta`).
    peak_current : float, optional
        Current limit of the drive that :class:`ElectricalDerate` derates
        (default 3x rated; the nominal PI loop does not enforce it).
    history : int
        Samples of controller state kept for :meth:`rollback` (a controller
        with ``snapshot()`` and ``restore(state)``, e.g. the PID).

    Attributes
    ----------
    controller : object
        The controller in effect.
    feedback : str
        One of :data:`FEEDBACK_MODES`.
    compensate : bool
        Whether the command is rescaled by :math:`1/\hat\eta`.
    feedforward : bool
        Whether the load estimate is fed forward.
    current_limit : float or None
        :math:`I_{lim}` in A.
    voltage_limit : float
        :math:`V_{lim}` in V (the rated voltage).
    speed_observer, state_observer : StateEstimate
        Observers of the load-augmented model on the current alone (the
        virtual sensor) and on current and speed (load estimate).
    effectiveness : EffectivenessRLS
        The drive-effectiveness estimator.
    u_ : float
        The last command.

    Notes
    -----
    Non-finite inputs:

    * a NaN or inf entry of the measurements given to :meth:`observe` is a
      lost reading: the observers skip their measurement update and the
      effectiveness estimator skips the regression pairs that need it;
    * when the speed fed back this sample is not finite (a lost or infinite
      reading fed back as measured), :meth:`command` returns the last
      command again and leaves the controller's state alone, so the next
      finite samples give the commands of a law that never saw the lost one;
      ``"hold_predict"`` feedback replaces such a reading by the estimate;
    * a NaN or inf reference given to :meth:`command`, or command given to
      :meth:`advance`, is refused with :class:`~fdi.exceptions.ParameterError`
      before any state changes (both are commanded, not measured).
    """

    def __init__(
        self,
        motor: Any,
        fs: float,
        controller: Any,
        *,
        observer_hz: float = 50.0,
        feedforward_hz: float = 10.0,
        eta_min: float = 0.2,
        peak_current: float | None = None,
        history: int = 400,
    ) -> None:

        for name in ("reset", "update"):
            if not callable(getattr(controller, name, None)):
                raise TypeError(
                    f"controller must have reset(u0) and update(r, y); found "
                    f"{type(controller).__name__} without {name}()"
                )
        self.fs = check_positive("fs", fs)
        self.motor = motor
        p = motor.params
        self._R, self._Kt, self._Ke = float(p.R), float(p.Kt), float(p.Ke)
        self.eta_min = check_in_range("eta_min", eta_min, 1e-3, 1.0)
        self.peak_current = (
            3.0 * float(p.I_rated)
            if peak_current is None
            else check_positive("peak_current", peak_current)
        )
        self.voltage_limit = float(p.V_rated)
        if isinstance(history, bool) or not isinstance(history, int) or history < 1:
            raise ParameterError(f"history must be an int >= 1; found {history!r}")
        self._history: deque[tuple[int, Any, Any]] = deque(maxlen=history)
        aug = augmented_motor_model(motor, self.fs)
        bw = check_positive("observer_hz", observer_hz)
        self.speed_observer = StateEstimate(
            LuenbergerObserver(fs=self.fs, bandwidth_hz=bw, outputs=("current",)).fit(aug)
        )
        self.state_observer = StateEstimate(
            LuenbergerObserver(fs=self.fs, bandwidth_hz=bw, outputs=("current", "speed")).fit(aug)
        )
        self.effectiveness = EffectivenessRLS(motor, self.fs)
        # Q-filter: exact discretisation of 1 / (1 + s / w_ff).
        self._ff_a = math.exp(
            -2.0 * math.pi * check_positive("feedforward_hz", feedforward_hz) / self.fs
        )
        self.nominal_controller = controller
        self._limits0 = (getattr(controller, "u_min", None), getattr(controller, "u_max", None))
        self.controller = controller
        self.feedback = "measured"
        self.compensate = False
        self.feedforward = False
        self.current_limit: float | None = None
        self.u_ = 0.0

    # -------------------------------------------------------------- lifecycle
    def start(self, x0: Any, u0: float, load0: float = 0.0) -> ControlLaw:
        """Reset everything for a new run from state ``x0`` = (current, speed) at command ``u0``.

        ``load0`` is the observers' initial load estimate.
        """
        x = np.asarray(x0, dtype=float).reshape(-1)
        xa = np.array([x[0], x[1], float(load0)])
        self.speed_observer.reset(xa)
        self.state_observer.reset(xa)
        self.effectiveness.reset()
        self.controller = self.nominal_controller
        self._set_controller_limits(self.controller, None)
        self.controller.reset(u0=u0)
        self.feedback = "measured"
        self.compensate = False
        self.feedforward = False
        self.current_limit = None
        self.u_ = float(u0)
        self._load_f = float(load0)
        self._speed_prev = math.nan
        self._y = np.full(4, np.nan)
        self._r = 0.0
        self._fb = math.nan
        self.k_ = 0
        self._history.clear()
        return self

    def observe(self, y: Any) -> None:
        """Measurement update of the observers with the sample's (current, voltage, speed, T)."""
        y = np.asarray(y, dtype=float)
        self._y = y
        cur, speed = float(y[0]), float(y[2])
        self.speed_observer.correct_values([cur])
        self.state_observer.correct_values([cur, speed])
        self.effectiveness.measure(cur, speed, self.state_observer.state("load"))

    def advance(self, v_cmd: float) -> None:
        r"""Time update of the estimators with the command held over the sample.

        While the drive gain is compensated, the observers are driven by the
        estimated applied voltage :math:`\hat\eta v_{cmd}` (their model is the
        healthy drive).  A non-finite ``v_cmd`` raises
        :class:`~fdi.exceptions.ParameterError` (class Notes).
        """
        v_cmd = float(v_cmd)
        if not math.isfinite(v_cmd):
            raise ParameterError(f"v_cmd must be finite (the command applied); found {v_cmd!r}")
        self.effectiveness.hold(v_cmd)
        v = v_cmd * self.eta() if self.compensate else v_cmd
        self.speed_observer.predict_values([v])
        self.state_observer.predict_values([v])
        self._speed_prev = float(self._y[2])
        a = self._ff_a
        self._load_f = a * self._load_f + (1.0 - a) * self.load_estimate()
        self.k_ += 1

    # ----------------------------------------------------------------- signals
    def speed_feedback(self) -> float:
        """Return the speed fed back this sample, per :attr:`feedback`."""
        measured = float(self._y[2])
        if self.feedback == "measured":
            return measured
        estimate = self.speed_observer.state("speed")
        if self.feedback == "estimate":
            return estimate
        # hold_predict: a lost or frozen (bit-identical) reading is replaced by the estimate.
        if not math.isfinite(measured) or measured == self._speed_prev:
            return estimate
        return measured

    def load_estimate(self) -> float:
        """Load torque estimated from current and speed (N m)."""
        return self.state_observer.state("load")

    def eta(self) -> float:
        """Drive effectiveness used for compensation (clipped to ``eta_min``)."""
        return max(self.effectiveness.eta_, self.eta_min)

    def _controller_y(self, controller: Any, fb: float) -> Any:
        measured = getattr(controller, "measured", None)
        if measured is None:
            return fb
        vals = [float(self._y[0]) if ch == "current" else fb for ch in measured]
        return vals[0] if len(vals) == 1 else vals

    def _set_controller_limits(self, controller: Any, eta: float | None) -> None:
        """Scale the controller's own output limits to the effective drive (anti-windup)."""
        lo, hi = self._limits0
        if controller is self.nominal_controller and lo is not None and hi is not None:
            scale = 1.0 if eta is None else eta
            controller.u_min = lo * scale
            controller.u_max = hi * scale

    # ----------------------------------------------------------------- command
    def command(self, r: float) -> float:
        """Compute the command of this sample for the reference ``r``.

        A non-finite speed feedback holds the last command; a non-finite
        ``r`` raises :class:`~fdi.exceptions.ParameterError` (class Notes).
        """
        r = float(r)
        if not math.isfinite(r):
            raise ParameterError(
                f"r must be finite (the reference is commanded, not measured); found {r!r}"
            )
        ctrl = self.controller
        fb = self.speed_feedback()
        self._r, self._fb = r, fb
        snap = getattr(ctrl, "snapshot", None)
        if snap is not None:
            self._history.append((self.k_, ctrl, snap()))
        if not math.isfinite(fb):  # lost feedback: hold the command, keep the state
            return self.u_
        eta = self.eta() if self.compensate else 1.0
        own_limits = callable(getattr(ctrl, "set_limits", None))
        if self.compensate:
            if own_limits:
                ctrl.set_limits(effectiveness=eta)
            else:
                self._set_controller_limits(ctrl, eta)
        v = float(ctrl.update(r, self._controller_y(ctrl, fb)))
        ff = self._R * self._load_f / self._Kt if self.feedforward else 0.0
        v_total = v + ff
        v_cmd = v_total if own_limits else v_total / eta
        lim = self.voltage_limit
        lo, hi = -lim, lim
        if self.current_limit is not None and not own_limits:
            # The speed fed back (not an observer driven by a possibly faulty drive model).
            emf = self._Ke * fb
            band = self._R * self.current_limit
            lo, hi = max(lo, (emf - band) / eta), min(hi, (emf + band) / eta)
            if lo > hi:  # back-EMF beyond the supply: the voltage limit wins
                lo = hi = min(max(emf / eta, -lim), lim)
        out = min(max(v_cmd, lo), hi)
        if out != v_cmd and not own_limits and callable(getattr(ctrl, "track", None)):
            # An external limit cut the output: tell the controller what is in effect.
            ctrl.track(out * eta - ff, r, self._controller_y(ctrl, fb))
        self.u_ = out
        return out

    # ------------------------------------------------------------- changes
    def switch_controller(self, controller: Any) -> str:
        """Hand over to ``controller`` bumplessly (its ``track`` or ``reset(u0)``)."""
        for name in ("reset", "update"):
            if not callable(getattr(controller, name, None)):
                raise TypeError(
                    f"controller must have reset(u0) and update(r, y); found "
                    f"{type(controller).__name__} without {name}()"
                )
        eta = self.eta() if self.compensate else 1.0
        u_eff = self.u_ * eta
        fb = self._fb if math.isfinite(self._fb) else self._r
        if callable(getattr(controller, "track", None)):
            controller.reset(u0=u_eff)
            controller.track(u_eff, self._r, self._controller_y(controller, fb))
        else:
            controller.reset(u0=u_eff)
        self.controller = controller
        return f"controller -> {type(controller).__name__}"

    def rollback(
        self, since: int | None, *, hold_band: float | None = 0.02, hold_time: float = 0.01
    ) -> str | None:
        """Restore the controller's state from before its command of sample ``since``.

        Undoes the controller's reaction to a fault since its estimated
        onset: integral action wound up against a biased or frozen reading,
        or against a drive loss that the compensation now cancels.  Nothing
        happens (None) when ``since`` is None or older than the kept
        ``history``, when the controller has no ``snapshot``/``restore``, or
        when another controller was in effect at ``since``.  With
        ``hold_band`` (a fraction of the reference, default the +-2 % band)
        the restored integral is then held until the speed error first
        comes within it, for at most ``hold_time`` seconds
        (``hold_integral`` of the controller, conditional integration; 10 ms
        is three time constants of the proportional loop of the motor's PI);
        None integrates at once.
        """
        if since is None:
            return None
        for k, ctrl, state in self._history:
            if k == since:
                if ctrl is not self.controller or not callable(getattr(ctrl, "restore", None)):
                    return None
                ctrl.restore(state)
                hold = getattr(ctrl, "hold_integral", None)
                if hold_band is not None and callable(hold):
                    band = check_positive("hold_band", hold_band) * max(abs(self._r), 1e-9)
                    hold(band, max(1, round(check_positive("hold_time", hold_time) * self.fs)))
                    return f"controller state rolled back to sample {since}, integral held"
                return f"controller state rolled back to sample {since}"
        return None

    def use_feedback(self, mode: str) -> str:
        """Select the speed feedback (one of :data:`FEEDBACK_MODES`)."""
        if mode not in FEEDBACK_MODES:
            raise ParameterError(
                f"feedback mode must be one of {', '.join(FEEDBACK_MODES)}; found {mode!r}"
            )
        self.feedback = mode
        return f"feedback -> {mode}"

    def compensate_effectiveness(self, since: int | None = None) -> str:
        """Rescale the command by 1/eta; re-estimate eta from sample ``since`` on."""
        if since is not None:
            self.effectiveness.restart(since)
        self.compensate = True
        self._set_controller_limits(self.controller, self.eta())
        return f"compensate drive effectiveness (eta {self.effectiveness.eta_:.3f})"

    def enable_feedforward(self) -> str:
        """Feed the load-torque estimate forward, bumplessly (the controller absorbs the step)."""
        ctrl = self.controller
        ff = self._R * self._load_f / self._Kt
        if callable(getattr(ctrl, "track", None)) and not callable(
            getattr(ctrl, "set_limits", None)
        ):
            eta = self.eta() if self.compensate else 1.0
            fb = self._fb if math.isfinite(self._fb) else self._r
            ctrl.track(self.u_ * eta - ff, self._r, self._controller_y(ctrl, fb))
        self.feedforward = True
        return f"load feed-forward (T_hat {self._load_f:.4g} N m)"

    def limit_current(self, limit: float) -> str:
        """Limit the current to ``limit`` A (controller's own limit when it has one)."""
        limit = check_positive("limit", limit)
        self.current_limit = limit
        ctrl = self.controller
        if callable(getattr(ctrl, "set_limits", None)):
            ctrl.set_limits(current=limit)
        return f"current limit -> {limit:.3g} A"

    @property
    def nominal(self) -> bool:
        """Whether no reconfiguration is in effect (the law :meth:`restore` returns to)."""
        return (
            self.controller is self.nominal_controller
            and self.feedback == "measured"
            and not self.compensate
            and not self.feedforward
            and self.current_limit is None
        )

    def restore(self) -> str | None:
        """Undo every reconfiguration (bumpless back to the nominal controller)."""
        changes = []
        if self.controller is not self.nominal_controller:
            changes.append(self.switch_controller(self.nominal_controller))
        if self.feedback != "measured":
            changes.append(self.use_feedback("measured"))
        own_limits = callable(getattr(self.controller, "set_limits", None))
        if self.compensate:
            self.compensate = False
            self._set_controller_limits(self.nominal_controller, None)
            if own_limits:
                self.controller.set_limits(effectiveness=1.0)
            changes.append("compensation off")
        if self.feedforward:
            self.feedforward = False
            changes.append("feed-forward off")
        if self.current_limit is not None:
            self.current_limit = None
            if own_limits:
                self.controller.set_limits(current=self.peak_current)
            changes.append("current limit off")
        return "; ".join(changes) if changes else None


# ----------------------------------------------------------------- policies
class NoReconfiguration:
    """The baseline: the diagnosis is recorded but the control law never changes."""

    def reconfigure(self, diagnosis: Diagnosis, law: ControlLaw) -> str | None:
        """Do nothing."""
        return None


def _join(*parts: str | None) -> str | None:
    done = [p for p in parts if p]
    return "; ".join(done) if done else None


class _RollbackPolicy:
    """A policy that may first undo the controller's reaction since the onset estimate."""

    def __init__(self, *, rollback: bool = True) -> None:
        if not isinstance(rollback, bool):
            raise TypeError(f"rollback must be a bool; found {type(rollback).__name__}")
        self.rollback = rollback

    def _rollback(self, diagnosis: Diagnosis, law: ControlLaw) -> str | None:
        return law.rollback(diagnosis.onset) if self.rollback else None


class VirtualSensor(_RollbackPolicy):
    """Sensor fault: the observer's speed estimate from the current replaces the measurement.

    Parameters
    ----------
    rollback : bool
        First restore the controller's state from before the diagnoser's
        onset estimate (:meth:`ControlLaw.rollback`): the integral action
        wound up against the faulty reading is undone.
    """

    def reconfigure(self, diagnosis: Diagnosis, law: ControlLaw) -> str | None:
        """Switch the feedback to the estimate."""
        return _join(self._rollback(diagnosis, law), law.use_feedback("estimate"))


class HoldAndPredict(_RollbackPolicy):
    """Software fault: lost or frozen speed samples are replaced by the observer's prediction.

    Parameters
    ----------
    rollback : bool
        As in :class:`VirtualSensor`.
    """

    def reconfigure(self, diagnosis: Diagnosis, law: ControlLaw) -> str | None:
        """Switch the feedback to hold-and-predict."""
        return _join(self._rollback(diagnosis, law), law.use_feedback("hold_predict"))


class VirtualActuator(_RollbackPolicy):
    """Actuator loss of effectiveness: rescale the command by 1/eta.

    The effectiveness is re-estimated from the diagnoser's onset estimate on
    (``Diagnosis.onset``, else the sample of the diagnosis) and tracked
    every sample afterwards by recursive least squares.

    Parameters
    ----------
    rollback : bool
        First restore the controller's state from before the onset estimate
        (:meth:`ControlLaw.rollback`): with the loss compensated, the
        integral action that made up for it would be counted twice.
    """

    def reconfigure(self, diagnosis: Diagnosis, law: ControlLaw) -> str | None:
        """Turn the compensation on."""
        since = diagnosis.onset if diagnosis.onset is not None else diagnosis.k
        undo = self._rollback(diagnosis, law)
        return _join(undo, law.compensate_effectiveness(since=since))


class DisturbanceFeedforward:
    """Mechanical fault (load, friction): feed the observer's load estimate forward."""

    def reconfigure(self, diagnosis: Diagnosis, law: ControlLaw) -> str | None:
        """Turn the load feed-forward on."""
        return law.enable_feedforward()


class ElectricalDerate(_RollbackPolicy):
    """Electrical fault (supply sag, winding resistance): re-tune and derate the current.

    Re-tune: the command is rescaled by the estimated drive gain (a supply
    sag and a hotter winding both lower it), as :class:`VirtualActuator`;
    derate: the current is limited to ``fraction`` of the drive's peak
    current (:attr:`ControlLaw.peak_current`), which bounds the winding's
    :math:`R i^2` losses.

    Parameters
    ----------
    fraction : float
        Derated current limit as a fraction of the peak current, in (0, 1].
    rollback : bool
        As in :class:`VirtualActuator`.
    """

    def __init__(self, fraction: float = 0.5, *, rollback: bool = True) -> None:
        super().__init__(rollback=rollback)
        self.fraction = check_in_range("fraction", fraction, 1e-6, 1.0)

    def reconfigure(self, diagnosis: Diagnosis, law: ControlLaw) -> str | None:
        """Compensate the drive gain and limit the current."""
        since = diagnosis.onset if diagnosis.onset is not None else diagnosis.k
        undo = self._rollback(diagnosis, law)
        a = law.compensate_effectiveness(since=since)
        b = law.limit_current(self.fraction * law.peak_current)
        return _join(undo, a, b)


class SwitchController:
    """Switch (bumplessly) to another controller, built on demand.

    Parameters
    ----------
    factory : callable
        ``factory() -> controller``; called at each switch, so every switch
        starts a fresh controller (e.g. ``lambda:
        SlidingModeController.for_motor(motor, fs)``).
    """

    def __init__(self, factory: Callable[[], Any]) -> None:
        if not callable(factory):
            raise TypeError(f"factory must be callable; found {type(factory).__name__}")
        self.factory = factory

    def reconfigure(self, diagnosis: Diagnosis, law: ControlLaw) -> str | None:
        """Switch to a fresh controller from the factory."""
        return law.switch_controller(self.factory())


def _late(diagnosis: Diagnosis, fs: float, within: float | None) -> bool:
    """Whether ``diagnosis`` comes more than ``within`` seconds after its onset estimate."""
    if within is None or diagnosis.onset is None:
        return False
    return (diagnosis.k - diagnosis.onset) / fs > within


class ClassPolicy:
    """Dispatch on the diagnosed class: restore the nominal law, then apply that class's policy.

    Parameters
    ----------
    policies : mapping of int to Policy
        Fault class (1-5) -> policy.  A class without a policy, and the
        healthy class 0, restore the nominal law.
    on_unknown : {"keep", "restore"}
        What an ambiguous diagnosis (-1) does: keep the law in effect or
        restore the nominal one.
    act_within : mapping of int to float, optional
        Fault class -> the longest delay, in seconds, from the diagnoser's
        onset estimate (``Diagnosis.onset``) to the diagnosis at which the
        class's policy still acts while the nominal law is in effect; a
        later diagnosis changes nothing.  For a fault the nominal loop's
        integral action absorbs, a late reconfiguration adds a transient of
        its own and saves no error.  A diagnosis without an onset estimate,
        and one that corrects a reconfiguration in effect, always act.
    """

    def __init__(
        self,
        policies: Mapping[int, Any],
        *,
        on_unknown: str = "keep",
        act_within: Mapping[int, float] | None = None,
    ) -> None:
        if not isinstance(policies, Mapping):
            raise TypeError(f"policies must be a mapping; found {type(policies).__name__}")
        for c, pol in policies.items():
            if isinstance(c, bool) or not isinstance(c, int) or not 1 <= c < len(CLASS_NAMES):
                raise ParameterError(
                    f"policy keys must be fault classes 1-{len(CLASS_NAMES) - 1}; found {c!r}"
                )
            if not callable(getattr(pol, "reconfigure", None)):
                raise TypeError(
                    f"the policy for class {c} must have reconfigure(diagnosis, law); found "
                    f"{type(pol).__name__}"
                )
        if on_unknown not in ("keep", "restore"):
            raise ParameterError(f"on_unknown must be 'keep' or 'restore'; found {on_unknown!r}")
        self.policies = dict(policies)
        self.on_unknown = on_unknown
        if act_within is not None and not isinstance(act_within, Mapping):
            raise TypeError(
                f"act_within must be a mapping of class to seconds; found "
                f"{type(act_within).__name__}"
            )
        within: dict[int, float] = {}
        for c, v in (act_within or {}).items():
            if isinstance(c, bool) or not isinstance(c, int) or not 1 <= c < len(CLASS_NAMES):
                raise ParameterError(
                    f"act_within keys must be fault classes 1-{len(CLASS_NAMES) - 1}; found {c!r}"
                )
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)):
                raise TypeError(f"act_within[{c}] must be a number of seconds; found {v!r}")
            if not float(v) >= 0.0:
                raise ParameterError(f"act_within[{c}] must be >= 0 seconds; found {v!r}")
            within[c] = float(v)
        self.act_within = within

    def reconfigure(self, diagnosis: Diagnosis, law: ControlLaw) -> str | None:
        """Restore, then apply the policy of the new class."""
        c = diagnosis.fault_class
        if c < 0 and self.on_unknown == "keep":
            return None
        if law.nominal and _late(diagnosis, law.fs, self.act_within.get(c)):
            return None
        undone = law.restore()
        pol = self.policies.get(c)
        done = None if pol is None else pol.reconfigure(diagnosis, law)
        parts = [s for s in (undone, done) if s]
        return "; ".join(parts) if parts else None


#: Default :class:`ClassPolicy` ``act_within`` of :func:`default_policy` (class -> s).
DEFAULT_ACT_WITHIN: Mapping[int, float] = {1: 0.02, 4: 0.015}


def default_policy(
    *,
    mechanical: Any = None,
    derate: float = 0.5,
    act_within: Mapping[int, float] | None = None,
) -> ClassPolicy:
    """Return the class table of the module docstring as a :class:`ClassPolicy`.

    Parameters
    ----------
    mechanical : Policy, optional
        Policy for mechanical faults; default :class:`NoReconfiguration` (the
        nominal law: its integral action rejects a load step, and on the
        benchmark's load step every change tried raised the fault's own IAE
        with perfect diagnosis, median over tuning seeds 2000..2009: 0.113
        rad unchanged, 0.176 with :class:`DisturbanceFeedforward` at the
        default 10 Hz, 0.13-0.38 at 2-200 Hz, 0.177 switched to sliding
        mode).  Pass :class:`DisturbanceFeedforward` or e.g.
        ``SwitchController(lambda: SlidingModeController.for_motor(m, fs))``.
    derate : float
        :class:`ElectricalDerate` fraction.
    act_within : mapping of int to float, optional
        :class:`ClassPolicy`'s ``act_within``; default
        :data:`DEFAULT_ACT_WITHIN`: 20 ms for an actuator fault, 15 ms for an
        electrical one.  With perfect diagnosis delayed by ``d`` and the
        rollback to the true onset (tuning seeds 2000..2009, median of the
        fault's own IAE), reconfiguring a 40 % actuator loss gave 0.19 rad
        at ``d = 0``, 1.09 at 10 ms, 1.60 at 20 ms and 1.80 at 27 ms, against
        1.73 rad without; a 30 % supply sag 0.18, 0.86, 1.02 at 15 ms and
        1.14 at 20 ms, against 1.09: each default is the last delay measured
        at which reconfiguring still helps.  ``{}``: always act.
    """
    return ClassPolicy(
        {
            1: VirtualActuator(),
            2: VirtualSensor(),
            3: NoReconfiguration() if mechanical is None else mechanical,
            4: ElectricalDerate(derate),
            5: HoldAndPredict(),
        },
        act_within=DEFAULT_ACT_WITHIN if act_within is None else act_within,
    )
