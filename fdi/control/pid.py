"""Discrete PID controller with anti-windup and a filtered derivative."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fdi._validation import check_finite_number, check_nonnegative, check_positive
from fdi.exceptions import ParameterError

__all__ = ["PIDController", "speed_controller"]


def _reference(r: float) -> float:
    """Return the reference as a float, or raise if it is not finite."""
    out = float(r)
    if not math.isfinite(out):
        raise ParameterError(
            f"r must be finite (the reference is commanded, not measured); found {out!r}"
        )
    return out


class PIDController:
    r"""Discrete PID controller, one :meth:`update` per sample.

    Parallel form with the derivative acting on the measurement (no
    derivative kick on setpoint steps), a first-order derivative filter and
    back-calculation anti-windup (Åström & Hägglund, *Advanced PID Control*,
    2006, sec. 3.5 and eq. 3.37):

    .. math::

        e_k &= r_k - y_k \\
        D_k &= \frac{T_f}{T_f + h} D_{k-1} - \frac{k_d}{T_f + h} (y_k - y_{k-1}) \\
        v_k &= k_p e_k + I_k + D_k, \qquad u_k = \mathrm{sat}(v_k) \\
        I_{k+1} &= I_k + k_i h e_k + \frac{h}{T_t} (u_k - v_k)

    with :math:`h = 1/f_s`, derivative filter time :math:`T_f = k_d / (k_p N)`
    and tracking time :math:`T_t` (default :math:`k_p / k_i`).

    Parameters
    ----------
    kp, ki, kd : float
        Proportional, integral (1/s) and derivative (s) gains.
    fs : float
        Sampling rate in Hz.
    u_min, u_max : float
        Output limits.
    n_filter : float
        Derivative filter parameter N (typically 5-20).
    tracking_time : float, optional
        Anti-windup tracking time :math:`T_t`; defaults to ``kp / ki``.

    Notes
    -----
    Non-finite inputs of :meth:`update`:

    * a NaN or inf measurement ``y`` is a lost sample: the last output is
      returned again and no state changes (integral, derivative filter,
      previous measurement, conditional-integration count), so the next
      finite samples give exactly the outputs of a controller that never
      saw the lost one;
    * a NaN or inf reference ``r`` is refused with
      :class:`~fdi.exceptions.ParameterError` (the reference is commanded,
      not measured), before any state changes.

    :meth:`track` takes a non-finite ``y`` as the previous measurement (the
    reference before the first one) and refuses a non-finite ``r`` too.
    """

    def __init__(
        self,
        kp: float,
        ki: float,
        kd: float = 0.0,
        *,
        fs: float,
        u_min: float = -math.inf,
        u_max: float = math.inf,
        n_filter: float = 10.0,
        tracking_time: float | None = None,
    ) -> None:
        self.kp = check_nonnegative("kp", kp)
        self.ki = check_nonnegative("ki", ki)
        self.kd = check_nonnegative("kd", kd)
        self.fs = check_positive("fs", fs)
        if not (u_min < u_max) or math.isnan(u_min) or math.isnan(u_max):
            raise ParameterError(f"u_min must be < u_max; found u_min={u_min!r}, u_max={u_max!r}")
        self.u_min = float(u_min)
        self.u_max = float(u_max)
        self.n_filter = check_positive("n_filter", n_filter)
        if tracking_time is None:
            tracking_time = self.kp / self.ki if self.ki > 0 and self.kp > 0 else math.inf
        self.tracking_time = float(tracking_time)
        if not self.tracking_time > 0:
            raise ParameterError(f"tracking_time must be > 0; found {tracking_time!r}")
        self.reset()

    def reset(self, u0: float | None = None) -> PIDController:
        """Clear the state; start with output ``u0`` (bumpless start) if given."""
        self.integral_ = 0.0 if u0 is None else check_finite_number("u0", u0)
        self.derivative_ = 0.0
        self.y_prev_: float | None = None
        self.u_: float = self.integral_
        self.hold_band_: float | None = None
        self._hold_left = 0
        return self

    def snapshot(self) -> tuple[float, float]:
        """Return the dynamic state ``(integral_, derivative_)`` (for :meth:`restore`)."""
        return (self.integral_, self.derivative_)

    def restore(self, state: tuple[float, float]) -> PIDController:
        """Put back a :meth:`snapshot`: the integral and derivative states.

        The previous measurement is kept (the derivative then sees no jump);
        a reconfiguration policy uses this to undo the controller's reaction
        to a fault since its estimated onset (:meth:`ControlLaw.rollback
        <fdi.reconfiguration.policies.ControlLaw.rollback>`).
        """
        integral, derivative = state
        self.integral_ = check_finite_number("integral", integral)
        self.derivative_ = check_finite_number("derivative", derivative)
        return self

    def hold_integral(self, band: float, max_samples: int) -> PIDController:
        r"""Hold the integral until the error first comes within ``band``; then integrate again.

        Conditional integration (Åström & Hägglund 2006, sec. 3.5): while
        :math:`|e_k| >` ``band``, for at most ``max_samples`` samples, the
        integral term is not advanced (the back-calculation term still
        acts).  The limit matters: if the held integral is not the steady
        value (a rollback to a late onset estimate), proportional action
        alone would leave an offset outside the band for good.  After a rollback to the state of
        before a fault, the proportional action alone removes the transient
        the fault left (on this pole-cancelling PI the proportional loop is
        faster than the PI loop), without the overshoot that integrating that
        transient would add.  ``hold_band_`` is None again once released.
        """
        self.hold_band_ = check_positive("band", band)
        if isinstance(max_samples, bool) or not isinstance(max_samples, int) or max_samples < 1:
            raise ParameterError(f"max_samples must be an int >= 1; found {max_samples!r}")
        self._hold_left = max_samples
        return self

    def track(self, u: float, r: float, y: float) -> PIDController:
        """Set the integral so that the output for ``(r, y)`` equals ``u`` (bumpless transfer).

        Used when this controller takes over from another one (or when a
        feed-forward term is added beside it): with
        :math:`I = u - k_p (r - y) - D^+` (:math:`D^+` the derivative term the
        next step will have for an unchanged measurement) the next
        :meth:`update` with the same ``(r, y)`` returns ``u`` (clipped to the
        limits), so the command does not jump; ``y`` becomes the previous
        measurement.
        """
        u = check_finite_number("u", u)
        r = _reference(r)
        y = float(y)
        if not math.isfinite(y):
            y = self.y_prev_ if self.y_prev_ is not None else r
        d_next = 0.0
        if self.kd > 0.0:
            h = 1.0 / self.fs
            tf = self.kd / (self.kp * self.n_filter) if self.kp > 0 else h
            d_next = tf * self.derivative_ / (tf + h)
        self.integral_ = u - self.kp * (r - y) - d_next
        self.y_prev_ = y
        self.u_ = min(max(u, self.u_min), self.u_max)
        return self

    def update(self, r: float, y: float) -> float:
        """Return the saturated command for reference ``r`` and measurement ``y``.

        A non-finite ``y`` returns the last output and changes nothing; a
        non-finite ``r`` raises :class:`~fdi.exceptions.ParameterError`
        (class Notes).
        """
        r = _reference(r)
        y = float(y)
        if not math.isfinite(y):  # lost sample: hold the output, keep the state
            return self.u_
        h = 1.0 / self.fs
        e = r - y
        if self.kd > 0.0:
            tf = self.kd / (self.kp * self.n_filter) if self.kp > 0 else h
            dy = 0.0 if self.y_prev_ is None else y - self.y_prev_
            self.derivative_ = (tf * self.derivative_ - self.kd * dy) / (tf + h)
        v = self.kp * e + self.integral_ + self.derivative_
        u = min(max(v, self.u_min), self.u_max)
        if self.hold_band_ is not None:
            self._hold_left -= 1
            if abs(e) <= self.hold_band_ or self._hold_left < 0:
                self.hold_band_ = None
        if self.hold_band_ is None:
            self.integral_ += self.ki * h * e
        if math.isfinite(self.tracking_time):
            self.integral_ += h / self.tracking_time * (u - v)
        self.y_prev_ = y
        self.u_ = u
        return u

    def compiled_form(self) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """Return the gains and state of the plain PI(D) recursion, or None.

        A simulator that runs the recursion of :meth:`update` as compiled code
        (:meth:`fdi.plants.DCMotor.run`) reads the parameters
        ``(kp, ki, kd, 1/fs, u_min, u_max, n_filter, tracking_time)`` and the
        state ``(integral_, derivative_, y_prev_ or NaN, u_)``, then hands the
        final state back through :meth:`load_compiled_state`.  None when the
        recursion is not the plain one: a subclass (which may override
        :meth:`update`) or a held integrator (:meth:`hold_integral`).
        """
        if type(self) is not PIDController or self.hold_band_ is not None:
            return None
        params = np.array(
            [
                self.kp,
                self.ki,
                self.kd,
                1.0 / self.fs,
                self.u_min,
                self.u_max,
                self.n_filter,
                self.tracking_time,
            ]
        )
        state = np.array(
            [
                self.integral_,
                self.derivative_,
                np.nan if self.y_prev_ is None else self.y_prev_,
                self.u_,
            ]
        )
        return params, state

    def load_compiled_state(self, state: NDArray[np.float64]) -> None:
        """Take back the state a compiled run of the recursion ended in (:meth:`compiled_form`)."""
        self.integral_, self.derivative_ = float(state[0]), float(state[1])
        self.y_prev_ = float(state[2])
        self.u_ = float(state[3])

    def __repr__(self) -> str:
        return (
            f"PIDController(kp={self.kp:.4g}, ki={self.ki:.4g}, kd={self.kd:.4g}, "
            f"fs={self.fs:g}, u_min={self.u_min:g}, u_max={self.u_max:g})"
        )


def speed_controller(plant: Any, fs: float, *, bandwidth_hz: float = 20.0) -> PIDController:
    """Return the discrete PI speed controller a plant suggests.

    Parameters
    ----------
    plant : object
        A plant with ``speed_pi_gains(fs, bandwidth_hz=...)`` returning
        ``(kp, ki, u_min, u_max)`` (:meth:`fdi.plants.DCMotor.speed_pi_gains`:
        the integral time cancels the mechanical pole, crossover at
        ``bandwidth_hz``, output limited to the rated voltage).
    fs : float
        Sampling frequency in Hz.
    bandwidth_hz : float, default 20.0
        Crossover frequency of the open loop in Hz.

    Returns
    -------
    PIDController
        The PI controller with back-calculation anti-windup.
    """
    gains = getattr(plant, "speed_pi_gains", None)
    if not callable(gains):
        raise ParameterError(
            "plant must suggest speed-loop gains through speed_pi_gains(fs, bandwidth_hz=...); "
            f"{type(plant).__name__} has no such method"
        )
    kp, ki, u_min, u_max = gains(fs, bandwidth_hz=bandwidth_hz)
    return PIDController(kp, ki, fs=fs, u_min=u_min, u_max=u_max)
