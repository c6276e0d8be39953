r"""Sliding-mode speed controller with an integral sliding surface and a boundary layer.

The speed loop of a DC motor whose electrical time constant is far below the
sample period (the maxon RE 40: 0.26 ms at 0.5 ms) is, to first order,

.. math::

    \dot\omega = -a\,\omega + b\,v - d, \qquad
    a = \frac{1}{\tau_m}, \quad b = \frac{K_t}{R J}, \quad d = \frac{T_{load}}{J},

with :math:`\tau_m = R J / (K_t K_e + R b_f)`.  With the tracking error
:math:`e = r - \omega` and the integral sliding variable (Utkin, Guldner and
Shi, *Sliding Mode Control in Electro-Mechanical Systems*, 2nd ed., 2009,
sec. 7.1; Slotine and Li, *Applied Nonlinear Control*, 1991, sec. 7.1-7.2)

.. math::

    s = e + \lambda \int e\, dt,

the control

.. math::

    v = \underbrace{\frac{\dot r + a\,\omega + \lambda e}{b}}_{v_{eq}}
      + \frac{k}{b}\, \mathrm{sat}\!\left(\frac{s}{\Phi}\right)

gives :math:`\dot s = -k\,\mathrm{sat}(s / \Phi) + d`.  Outside the boundary
layer :math:`|s| > \Phi` the surface is reached at the rate
:math:`k - |d| > 0` (reaching condition :math:`s \dot s \le -(k - |d|)|s|`,
Slotine and Li eq. 7.5), so within :math:`t_r \le |s(0)| / (k - |d|_{max})`;
inside it the control is continuous (no chattering: the step of :math:`v`
between samples is bounded by :math:`k / (b \Phi)` times the step of
:math:`s`), :math:`s` settles at :math:`\Phi d / k`, and the integral term
gives zero steady-state speed error.  The reference derivative
:math:`\dot r` is taken as zero (piecewise-constant setpoints).

Discrete implementation at :math:`f_s` (forward Euler on the integral), the
output saturated to ``[u_min, u_max]`` with conditional integration
(anti-windup: the integral freezes while the output is saturated and the
error would drive it further).
"""

from __future__ import annotations

import math
from typing import Any

from fdi._validation import check_finite_number, check_positive
from fdi.control.pid import _reference
from fdi.exceptions import ParameterError

__all__ = ["SlidingModeController"]


class SlidingModeController:
    r"""Sliding-mode speed controller (module docstring), one :meth:`update` per sample.

    Parameters
    ----------
    a : float
        Open-loop speed pole :math:`1/\tau_m`, 1/s.
    b : float
        Input gain :math:`K_t / (R J)`, rad/s² per V.
    fs : float
        Sampling rate in Hz.
    lam : float
        :math:`\lambda`, 1/s: the tracking error decays at this rate on the surface.
    gain : float
        Reaching gain :math:`k`, rad/s²; must exceed the largest
        :math:`|T_{load}|/J` for the reaching guarantee.
    boundary : float
        Boundary-layer half width :math:`\Phi`, rad/s.  Inside the layer the
        controller is linear with bandwidth :math:`k/\Phi` rad/s, which must
        stay below :math:`f_s` (``gain / boundary * h < 1``) for the discrete loop.
    u_min, u_max : float
        Output limits (V).

    Attributes
    ----------
    s_ : float
        Sliding variable of the last update.
    integral_ : float
        :math:`\int e\,dt` so far.
    u_ : float
        Last output.

    Notes
    -----
    Non-finite inputs of :meth:`update`:

    * a NaN or inf measured speed ``y`` is a lost sample: the last output is
      returned again and no state changes (integral, sliding variable,
      previous speed, a pending bumpless start), so the next finite samples
      give exactly the outputs of a controller that never saw the lost one;
    * a NaN or inf reference ``r`` is refused with
      :class:`~fdi.exceptions.ParameterError` (the reference is commanded,
      not measured), before any state changes.

    :meth:`track` takes a non-finite ``y`` as the previous speed (the
    reference before the first one) and refuses a non-finite ``r`` too.
    """

    def __init__(
        self,
        a: float,
        b: float,
        *,
        fs: float,
        lam: float,
        gain: float,
        boundary: float,
        u_min: float = -math.inf,
        u_max: float = math.inf,
    ) -> None:
        self.a = check_positive("a", a)
        self.b = check_positive("b", b)
        self.fs = check_positive("fs", fs)
        self.lam = check_positive("lam", lam)
        self.gain = check_positive("gain", gain)
        self.boundary = check_positive("boundary", boundary)
        if self.gain / self.boundary / self.fs >= 1.0:
            raise ParameterError(
                "gain / boundary (the bandwidth inside the boundary layer, rad/s) must stay "
                f"below fs = {self.fs:g} for the discrete loop; found "
                f"{self.gain / self.boundary:.4g}"
            )
        if not (u_min < u_max) or math.isnan(u_min) or math.isnan(u_max):
            raise ParameterError(f"u_min must be < u_max; found u_min={u_min!r}, u_max={u_max!r}")
        self.u_min = float(u_min)
        self.u_max = float(u_max)
        self.reset()

    @classmethod
    def for_motor(
        cls,
        motor: Any,
        fs: float,
        *,
        bandwidth_hz: float = 20.0,
        layer_hz: float = 40.0,
        switching_voltage: float | None = None,
    ) -> SlidingModeController:
        r"""Tune for a DC motor: :math:`a, b` from its parameters.

        :math:`\lambda = 2\pi f_{bw}`; the switching amplitude
        :math:`k/b` is ``switching_voltage`` (default a quarter of the rated
        voltage), and :math:`\Phi = k / (2 \pi f_{layer})`.  Output limited
        to the rated voltage.

        Parameters
        ----------
        motor : DCMotor
            The motor (its ``params``).
        fs : float
            Sampling rate in Hz.
        bandwidth_hz : float
            Tracking bandwidth on the surface.
        layer_hz : float
            Bandwidth inside the boundary layer.
        switching_voltage : float, optional
            Amplitude of the switching term in volts.
        """
        p = motor.params
        a = 1.0 / p.tau_m
        b = p.Kt / (p.R * p.J)
        v_sw = 0.25 * p.V_rated if switching_voltage is None else switching_voltage
        v_sw = check_positive("switching_voltage", v_sw)
        k = b * v_sw
        lam = 2.0 * math.pi * check_positive("bandwidth_hz", bandwidth_hz)
        phi = k / (2.0 * math.pi * check_positive("layer_hz", layer_hz))
        return cls(a, b, fs=fs, lam=lam, gain=k, boundary=phi, u_min=-p.V_rated, u_max=p.V_rated)

    def reset(self, u0: float | None = None) -> SlidingModeController:
        """Clear the state; with ``u0`` the first output for a zero error is ``u0``.

        The integral is set so that, on the surface (:math:`e = 0`), the output
        equals ``u0`` when the speed is the one ``u0`` holds at rest, i.e. the
        first outputs do not jump (bumpless start).
        """
        self.integral_ = 0.0
        self.s_ = 0.0
        self.u_ = 0.0 if u0 is None else check_finite_number("u0", u0)
        self._y_prev: float | None = None
        self._u0 = None if u0 is None else self.u_
        return self

    def track(self, u: float, r: float, y: float) -> SlidingModeController:
        """Set the integral so that the output for ``(r, y)`` equals ``u`` (bumpless transfer).

        Used when this controller takes over from another: the first
        :meth:`update` then starts from the command in effect.
        """
        u = check_finite_number("u", u)
        r = _reference(r)
        y = float(y)
        if not math.isfinite(y):
            y = self._y_prev if self._y_prev is not None else r
        e = r - y
        v_eq = (self.a * y + self.lam * e) / self.b
        # v = v_eq + (k / b) sat(s / Phi): invert inside the layer.
        ratio = (u - v_eq) * self.b / self.gain
        ratio = min(max(ratio, -1.0), 1.0)
        s = ratio * self.boundary
        self.integral_ = (s - e) / self.lam
        self._u0 = None
        self.u_ = u
        return self

    def update(self, r: float, y: float) -> float:
        """Return the saturated command for reference ``r`` and measured speed ``y``.

        A non-finite ``y`` returns the last output and changes nothing; a
        non-finite ``r`` raises :class:`~fdi.exceptions.ParameterError`
        (class Notes).
        """
        r = _reference(r)
        y = float(y)
        if not math.isfinite(y):  # lost sample: hold the output, keep the state
            return self.u_
        if self._u0 is not None:
            # First call after reset(u0): start on the surface at the held command.
            self.track(self._u0, r, y)
        h = 1.0 / self.fs
        e = r - y
        s = e + self.lam * self.integral_
        sat = min(max(s / self.boundary, -1.0), 1.0)
        v = (self.a * y + self.lam * e) / self.b + self.gain / self.b * sat
        u = min(max(v, self.u_min), self.u_max)
        # Conditional integration: freeze while saturated in the direction of e.
        if not ((u >= self.u_max and e > 0) or (u <= self.u_min and e < 0)):
            self.integral_ += h * e
        self.s_ = s
        self._y_prev = y
        self.u_ = u
        return u

    def __repr__(self) -> str:
        return (
            f"SlidingModeController(a={self.a:.4g}, b={self.b:.4g}, fs={self.fs:g}, "
            f"lam={self.lam:.4g}, gain={self.gain:.4g}, boundary={self.boundary:.4g}, "
            f"u_min={self.u_min:g}, u_max={self.u_max:g})"
        )
