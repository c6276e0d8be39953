# Over 700 lines: one plant; its parameters, compiled kernels and stepper share the model.
r"""Permanent-magnet DC motor driven through an H-bridge from a DC supply.

Electromechanical part (linear, the model residual generators are designed on):

.. math::

    L \frac{di}{dt} &= v_w - R i - K_e \omega \\
    J \frac{d\omega}{dt} &= K_t i - b \omega - T_{load}

Thermal part (one node, the winding):

.. math::

    C_{th} \frac{dT}{dt} = R i^2 - \frac{T - T_{amb}}{R_{th}}

Vibration (an accelerometer on the housing): imbalance at the rotation
frequency with amplitude :math:`\propto \omega^2`, outer-race bearing-defect
harmonics at multiples of :math:`\kappa f_{rot}` when a bearing fault is
present, and broadband noise that grows with speed and friction.

The drive is a duty-cycle H-bridge without bus-voltage compensation: the
winding voltage is :math:`v_w = \eta\, v_{cmd}\, V_{bus} / V_{bus,nom}`, with
drive effectiveness :math:`\eta = 1` when healthy, clipped to
:math:`\pm V_{bus}`.  The measured ``voltage`` channel is the supply
:math:`V_{bus}` (sags and ripple show there), not :math:`v_w`, so an actuator
fault shows in no single channel directly.

Integration: the linear part is propagated with the exact zero-order-hold
discretisation of each sample period (inputs are held over a sample); the
states at ``oversample`` internal points inside each period are exact samples
of the same solution.  On that internal grid the thermal node is integrated
with the exponential integrator for its linear part and the trapezoidal rule
for the Joule power (error :math:`O(h^2)`, tested against ``solve_ivp``), the
rotor angle by the trapezoidal rule, and the vibration signal is synthesised,
then low-pass filtered (Chebyshev type I, order 8, causal) and decimated to
``fs``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import control
import numba
import numpy as np
import scipy.linalg
import scipy.signal
from numpy.typing import NDArray

from fdi._validation import check_finite_number, check_positive
from fdi.exceptions import ParameterError, ShapeError
from fdi.faults import Fault
from fdi.plants.base import Controller, Feedback, Plant, PlantRun
from fdi.profiles import random_steps

__all__ = ["PRESETS", "DCMotor", "DCMotorParams", "DCMotorStepper", "SpeedPIGains"]

_RPM = 2.0 * math.pi / 60.0


@functools.lru_cache(maxsize=8)
def _decimation_sos(q: int) -> NDArray[np.float64]:
    """Anti-aliasing filter of ``scipy.signal.decimate(..., q, n=8, ftype="iir")``.

    Chebyshev type I, order 8, 0.05 dB ripple, cut-off at 0.8 of the new
    Nyquist frequency, as second-order sections (cached: read-only; scipy's
    filters take a writable copy).
    """
    sos = np.asarray(scipy.signal.cheby1(8, 0.05, 0.8 / q, output="sos"), dtype=np.float64)
    sos.setflags(write=False)
    return sos


def _distinct_pairs(
    res: NDArray[np.float64], b: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """``np.unique(column_stack([res, b]), axis=0, return_inverse=True)``, fast.

    The rows are sorted lexicographically as ``np.unique`` sorts them; a
    constant pair (the common case) skips the sort, and otherwise each column
    is ranked on its own (a 1-D sort) before the ranks are combined.
    """
    r0, b0 = res[0], b[0]
    if np.all(res == r0) and np.all(b == b0):
        return np.array([[r0, b0]]), np.zeros(res.shape[0], dtype=np.intp)
    r_vals, r_idx = np.unique(res, return_inverse=True)
    b_vals, b_idx = np.unique(b, return_inverse=True)
    codes, group = np.unique(r_idx * b_vals.shape[0] + b_idx, return_inverse=True)
    pairs = np.column_stack([r_vals[codes // b_vals.shape[0]], b_vals[codes % b_vals.shape[0]]])
    return pairs, group.reshape(-1)


@numba.njit(cache=True, inline="always")
def _drive_and_step(
    k: int,
    vc: float,
    i_k: float,
    w_k: float,
    eff: NDArray[np.float64],
    bias: NDArray[np.float64],
    vbus: NDArray[np.float64],
    vnom: float,
    load: NDArray[np.float64],
    group: NDArray[np.int64],
    Phi: NDArray[np.float64],
    Gam: NDArray[np.float64],
    v_w: NDArray[np.float64],
) -> tuple[float, float]:  # pragma: no cover - compiled
    """Drive voltage for command ``vc`` at sample ``k`` and one exact ZOH step of (i, w)."""
    vb = vbus[k]
    va = (vc * eff[k] + bias[k]) * vb / vnom
    va = min(max(va, -vb), vb)
    v_w[k] = va
    g = group[k]
    tl = load[k]
    i_n = Phi[g, 0, 0] * i_k + Phi[g, 0, 1] * w_k + Gam[g, 0, 0] * va + Gam[g, 0, 1] * tl
    w_n = Phi[g, 1, 0] * i_k + Phi[g, 1, 1] * w_k + Gam[g, 1, 0] * va + Gam[g, 1, 1] * tl
    return i_n, w_n


@numba.njit(cache=True)
def _open_loop(
    i0: float,
    w0: float,
    v_cmd: NDArray[np.float64],
    eff: NDArray[np.float64],
    bias: NDArray[np.float64],
    vbus: NDArray[np.float64],
    vnom: float,
    load: NDArray[np.float64],
    group: NDArray[np.int64],
    Phi: NDArray[np.float64],
    Gam: NDArray[np.float64],
    xs: NDArray[np.float64],
    v_w: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled; equal to the Python loop of DCMotor.run (tested)
    i_k, w_k = i0, w0
    for k in range(v_cmd.size):
        xs[k, 0] = i_k
        xs[k, 1] = w_k
        i_k, w_k = _drive_and_step(
            k, v_cmd[k], i_k, w_k, eff, bias, vbus, vnom, load, group, Phi, Gam, v_w
        )


@numba.njit(cache=True)
def _closed_loop_pid(
    i0: float,
    w0: float,
    reference: NDArray[np.float64],
    noise: NDArray[np.float64],
    gains: NDArray[np.float64],
    state: NDArray[np.float64],
    v_cmd: NDArray[np.float64],
    eff: NDArray[np.float64],
    bias: NDArray[np.float64],
    vbus: NDArray[np.float64],
    vnom: float,
    load: NDArray[np.float64],
    group: NDArray[np.int64],
    Phi: NDArray[np.float64],
    Gam: NDArray[np.float64],
    xs: NDArray[np.float64],
    v_w: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled; equal to PIDController.update (tested)
    kp, ki, kd, h, u_min, u_max, n_filter, t_track = gains
    integral, derivative, y_prev, u_last = state
    i_k, w_k = i0, w0
    for k in range(v_cmd.size):
        xs[k, 0] = i_k
        xs[k, 1] = w_k
        r = reference[k]
        y = w_k + noise[k]
        if not math.isfinite(y):  # lost sample: hold the output, keep the state (as the PID)
            v_cmd[k] = u_last
            i_k, w_k = _drive_and_step(
                k, u_last, i_k, w_k, eff, bias, vbus, vnom, load, group, Phi, Gam, v_w
            )
            continue
        e = r - y
        if kd > 0.0:
            tf = kd / (kp * n_filter) if kp > 0 else h
            dy = 0.0 if math.isnan(y_prev) else y - y_prev
            derivative = (tf * derivative - kd * dy) / (tf + h)
        v = kp * e + integral + derivative
        vc = min(max(v, u_min), u_max)
        integral += ki * h * e
        if math.isfinite(t_track):
            integral += h / t_track * (vc - v)
        y_prev = y
        u_last = vc
        v_cmd[k] = vc
        i_k, w_k = _drive_and_step(
            k, vc, i_k, w_k, eff, bias, vbus, vnom, load, group, Phi, Gam, v_w
        )
    state[0], state[1], state[2], state[3] = integral, derivative, y_prev, u_last


class SpeedPIGains(NamedTuple):
    """Suggested gains of a discrete PI speed controller (:meth:`DCMotor.speed_pi_gains`)."""

    #: Proportional gain (V s/rad).
    kp: float
    #: Integral gain (V/rad).
    ki: float
    #: Lower output limit (V).
    u_min: float
    #: Upper output limit (V).
    u_max: float


@dataclass(frozen=True)
class DCMotorParams:
    """Parameters of a permanent-magnet DC motor and its drive.

    The defaults are the **maxon RE 40, Ø40 mm, graphite brushes, 150 W,
    part number 148877** (24 V winding), from the maxon catalogue data sheet:
    terminal resistance 0.317 Ω, terminal inductance 0.0823 mH, torque
    constant 30.2 mNm/A, speed constant 317 rpm/V, rotor inertia 134 gcm²,
    nominal voltage 24 V, nominal speed 6930 rpm, nominal torque 170 mNm,
    nominal current 5.77 A, no-load current 137 mA at 7580 rpm, thermal
    resistances winding-housing 1.93 K/W and housing-ambient 4.65 K/W, winding
    thermal time constant 41.6 s.  Derived: electrical time constant
    ``L/R`` = 0.26 ms, mechanical time constant ``R J / (Kt Ke)`` = 4.7 ms
    (data sheet: 4.67 ms), viscous friction from the no-load point
    ``b = Kt I0 / w0``, winding heat capacity ``41.6 s / 1.93 K/W``.

    The one-node thermal model lumps the winding capacity with the total
    winding-to-ambient resistance (time constant about 140 s), a compromise
    between the winding (41.6 s) and motor (1120 s) constants of the data
    sheet.  The vibration figures are illustrative (ISO 10816 "good" class
    for a small machine), not from the data sheet.

    :meth:`ctms` gives the textbook motor of the Control Tutorials for MATLAB
    and Simulink (R=1, L=0.5, J=0.01, b=0.1, K=0.01) for oracle tests.

    Build another motor with ``DCMotorParams(...)`` or
    ``dataclasses.replace(DCMotorParams(), R=...)``.

    Attributes
    ----------
    R : float
        Winding resistance, Ω.
    L : float
        Winding inductance, H.
    Kt : float
        Torque constant, N m / A.
    Ke : float
        Back-EMF constant, V s / rad.
    J : float
        Rotor inertia (plus load), kg m².
    b : float
        Viscous friction, N m s / rad.
    V_rated, I_rated, T_rated, w_rated : float
        Rated supply voltage (V), current (A), torque (N m) and speed (rad/s).
    R_th, C_th : float
        Thermal resistance winding-ambient (K/W) and winding heat capacity (J/K).
    T_amb : float
        Ambient temperature, °C.
    T_scale : float
        Rated value of the temperature channel (°C) for relative sensor faults.
    vib_imbalance : float
        Imbalance acceleration amplitude at rated speed, m/s²; also the rated
        value of the vibration channel.
    vib_broadband : float
        Standard deviation of the broadband vibration at rated speed, m/s².
    vib_friction_gain : float
        Relative rise of the broadband vibration per unit friction increase.
    bearing_order : float
        Outer-race defect frequency over shaft frequency (BPFO / f_rot).
    bearing_harmonics : int
        Number of defect harmonics synthesised (amplitudes 1, 1/2, 1/3, ...).
    ripple_hz : float
        Frequency of the supply ripple of an ``electrical/supply/ripple`` fault, Hz.
    """

    R: float = 0.317
    L: float = 0.0823e-3
    Kt: float = 30.2e-3
    Ke: float = 1.0 / (317.0 * _RPM)
    J: float = 134e-7
    b: float = 30.2e-3 * 0.137 / (7580.0 * _RPM)
    V_rated: float = 24.0
    I_rated: float = 5.77
    T_rated: float = 0.170
    w_rated: float = 6930.0 * _RPM
    R_th: float = 1.93 + 4.65
    C_th: float = 41.6 / 1.93
    T_amb: float = 25.0
    T_scale: float = 100.0
    vib_imbalance: float = 1.0
    vib_broadband: float = 0.2
    vib_friction_gain: float = 0.5
    bearing_order: float = 3.05
    bearing_harmonics: int = 2
    ripple_hz: float = 100.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name == "T_amb":
                check_finite_number(f"DCMotorParams.{f.name}", value)
            elif f.name == "bearing_harmonics":
                if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                    raise ParameterError(
                        f"DCMotorParams.bearing_harmonics must be an int >= 1; found {value!r}"
                    )
            else:
                check_positive(f"DCMotorParams.{f.name}", value)

    @classmethod
    def ctms(cls) -> DCMotorParams:
        """Return the Control Tutorials for MATLAB and Simulink (CTMS) DC motor.

        R = 1 Ω, L = 0.5 H, J = 0.01 kg m², b = 0.1 N m s, K = Kt = Ke = 0.01.
        Rated values are those of a 12 V supply: about 1.2 rad/s and 12 A.
        """
        return cls(
            R=1.0,
            L=0.5,
            Kt=0.01,
            Ke=0.01,
            J=0.01,
            b=0.1,
            V_rated=12.0,
            I_rated=12.0,
            T_rated=0.12,
            w_rated=1.2,
        )

    @property
    def tau_e(self) -> float:
        """Electrical time constant L / R, s."""
        return self.L / self.R

    @property
    def tau_m(self) -> float:
        """Mechanical time constant R J / (Kt Ke + R b), s."""
        return self.R * self.J / (self.Kt * self.Ke + self.R * self.b)


#: Named parameter sets.
PRESETS: dict[str, DCMotorParams] = {
    "maxon-re40-148877": DCMotorParams(),
    "ctms": DCMotorParams.ctms(),
}


class DCMotor(Plant):
    """Permanent-magnet DC motor with drive, thermal node and vibration (module docstring).

    Parameters
    ----------
    params : DCMotorParams or str, optional
        Motor parameters, or the name of a preset in :data:`PRESETS`;
        defaults to the maxon RE 40 148877.
    initial_temperature : float, optional
        Winding temperature at t = 0 in °C; defaults to the ambient.

    Notes
    -----
    Measured channels (units): ``current`` (A), ``voltage`` (supply voltage,
    V), ``speed`` (rad/s), ``temperature`` (winding, °C), ``vibration``
    (m/s²).  Inputs of :meth:`state_space` and ``Record.u``: ``voltage``
    (commanded, V) and ``load`` (load torque, N m).
    """

    name = "dc_motor"
    channels: tuple[str, ...] = ("current", "voltage", "speed", "temperature", "vibration")
    inputs: tuple[str, ...] = ("voltage", "load")
    states: tuple[str, ...] = ("current", "speed", "temperature", "angle")
    fault_targets: ClassVar[Mapping[str, tuple[str, ...]]] = {
        "actuator": ("drive",),
        "mechanical": ("friction", "load", "bearing"),
        "electrical": ("supply", "winding"),
    }
    feedback_channel = "speed"
    units: ClassVar[Mapping[str, str]] = {
        "current": "A",
        "voltage": "V",
        "speed": "rad/s",
        "temperature": "degC",
        "vibration": "m/s^2",
    }

    def __init__(
        self,
        params: DCMotorParams | str | None = None,
        *,
        initial_temperature: float | None = None,
    ) -> None:
        if params is None:
            params = DCMotorParams()
        elif isinstance(params, str):
            if params not in PRESETS:
                raise ParameterError(
                    f"Unknown DC motor preset {params!r}; expected one of {', '.join(PRESETS)}"
                )
            params = PRESETS[params]
        elif not isinstance(params, DCMotorParams):
            raise TypeError(
                f"params must be DCMotorParams, a preset name or None; found {params!r}"
            )
        self.params = params
        self.initial_temperature = (
            params.T_amb
            if initial_temperature is None
            else check_finite_number("initial_temperature", initial_temperature)
        )

    def __repr__(self) -> str:
        return f"DCMotor({self.params!r}, initial_temperature={self.initial_temperature!r})"

    # ------------------------------------------------------------------ model
    @property
    def rated(self) -> Mapping[str, float]:
        """Rated value of each measured channel."""
        p = self.params
        return {
            "current": p.I_rated,
            "voltage": p.V_rated,
            "speed": p.w_rated,
            "temperature": p.T_scale,
            "vibration": p.vib_imbalance,
        }

    def _ab(
        self, R: float | None = None, b: float | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        p = self.params
        R = p.R if R is None else R
        b = p.b if b is None else b
        A = np.array([[-R / p.L, -p.Ke / p.L], [p.Kt / p.J, -b / p.J]])
        B = np.array([[1.0 / p.L, 0.0], [0.0, -1.0 / p.J]])
        return A, B

    def state_space(self, fs: float | None = None) -> control.StateSpace:
        r"""Linear electromechanical model as a python-control ``StateSpace``.

        States (current, speed), inputs (voltage, load torque), outputs
        (current, speed):

        .. math::

            A = \begin{bmatrix} -R/L & -K_e/L \\ K_t/J & -b/J \end{bmatrix},\quad
            B = \begin{bmatrix} 1/L & 0 \\ 0 & -1/J \end{bmatrix},\quad
            C = I,\quad D = 0

        Parameters
        ----------
        fs : float, optional
            If given, the model is discretised with a zero-order hold at this
            rate (python-control ``c2d``); otherwise it is continuous.
        """
        A, B = self._ab()
        sys = control.ss(
            A,
            B,
            np.eye(2),
            np.zeros((2, 2)),
            inputs=list(self.inputs),
            outputs=["current", "speed"],
            states=["current", "speed"],
            name="dc_motor",
        )
        if fs is None:
            return sys
        fs = check_positive("fs", fs)
        return control.c2d(sys, 1.0 / fs, "zoh", name="dc_motor_zoh")

    def steady_state(self, voltage: float, load: float = 0.0) -> NDArray[np.float64]:
        """Equilibrium (current, speed) for a constant applied voltage and load torque."""
        A, B = self._ab()
        return np.asarray(np.linalg.solve(A, -B @ np.array([voltage, load])), dtype=float)

    def voltage_for_speed(self, speed: float, load: float = 0.0) -> float:
        """Steady-state voltage that holds ``speed`` (rad/s) against ``load`` (N m)."""
        p = self.params
        current = (p.b * speed + load) / p.Kt
        return float(p.R * current + p.Ke * speed)

    def speed_pi_gains(self, fs: float, *, bandwidth_hz: float = 20.0) -> SpeedPIGains:
        """Return suggested gains of a discrete PI speed controller for this motor.

        The integral time cancels the mechanical pole, ``Ti = tau_m``, and
        ``kp = 2 pi f_c tau_m / G0`` with the static gain
        ``G0 = Kt / (Kt Ke + R b)`` gives an open loop of about
        ``2 pi f_c / s`` (crossover ``f_c = bandwidth_hz``).  Output limited
        to the rated voltage.  :func:`fdi.control.speed_controller` builds the
        controller from them.
        """
        p = self.params
        check_positive("fs", fs)
        wc = 2.0 * math.pi * check_positive("bandwidth_hz", bandwidth_hz)
        g0 = p.Kt / (p.Kt * p.Ke + p.R * p.b)
        kp = wc * p.tau_m / g0
        ki = kp / p.tau_m
        return SpeedPIGains(kp, ki, -p.V_rated, p.V_rated)

    # ------------------------------------------------------------- profiles
    def default_inputs(
        self, t: NDArray[np.float64], rng: np.random.Generator
    ) -> NDArray[np.float64]:
        """Return the default open-loop profile ``(n, 2)``.

        Random voltage steps in [0.2, 0.9] V_rated held 0.2-0.8 s, and random
        load steps in [0, 0.3] T_rated held 0.5-2 s.
        """
        p = self.params
        volts = random_steps(t, rng, low=0.2 * p.V_rated, high=0.9 * p.V_rated, hold=(0.2, 0.8))
        load = random_steps(t, rng, low=0.0, high=0.3 * p.T_rated, hold=(0.5, 2.0))
        return np.column_stack([volts, load])

    def default_reference(
        self, t: NDArray[np.float64], rng: np.random.Generator
    ) -> NDArray[np.float64]:
        """Closed-loop setpoint: random speed steps in [0.2, 0.9] w_rated held 0.3-1.2 s."""
        p = self.params
        return random_steps(t, rng, low=0.2 * p.w_rated, high=0.9 * p.w_rated, hold=(0.3, 1.2))

    # ------------------------------------------------------------ simulation
    def _fault_arrays(self, t: NDArray[np.float64], faults: Sequence[Fault]) -> dict[str, Any]:
        """Per-sample effect of the plant-side faults."""
        p = self.params
        n = t.size
        out: dict[str, Any] = {
            "eff": np.ones(n),
            "bias": np.zeros(n),
            "stuck": [],
            "vbus": np.full(n, p.V_rated),
            "R": np.full(n, p.R),
            "b": np.full(n, p.b),
            "dload": np.zeros(n),
            "bearing": np.zeros(n),
            "friction_rel": np.zeros(n),
        }
        for f in faults:
            if f.kind not in self.fault_targets:
                continue
            act = f.activation(t)
            m = f.value
            key = (f.kind, f.target, f.mode)
            if key == ("actuator", "drive", "loss"):
                out["eff"] *= 1.0 - m * act
            elif key == ("actuator", "drive", "bias"):
                out["bias"] += m * p.V_rated * act
            elif key == ("actuator", "drive", "stuck"):
                value = None if f.magnitude is None else m * p.V_rated
                out["stuck"].append((act > 0, value))
            elif key == ("electrical", "supply", "sag"):
                out["vbus"] *= 1.0 - m * act
            elif key == ("electrical", "supply", "swell"):
                out["vbus"] *= 1.0 + m * act
            elif key == ("electrical", "supply", "ripple"):
                out["vbus"] *= 1.0 + m * act * np.sin(2.0 * math.pi * p.ripple_hz * t)
            elif key == ("electrical", "winding", "resistance"):
                out["R"] *= 1.0 + m * act
            elif key == ("mechanical", "friction", "increase"):
                out["b"] *= 1.0 + m * act
                out["friction_rel"] += m * act
            elif key == ("mechanical", "load", "step"):
                out["dload"] += m * p.T_rated * act
            elif key == ("mechanical", "bearing", "wear"):
                out["bearing"] += m * act
            else:  # pragma: no cover - guarded by Fault validation
                raise ParameterError(f"DCMotor does not support fault {key}")
        return out

    def _discretise(
        self, R: NDArray[np.float64], b: NDArray[np.float64], h: float, K: int
    ) -> tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.float64]]:
        """Exact ZOH matrices for every distinct (R, b) pair.

        Returns the group index of each sample and, per group, the transition
        matrices ``Phi[g, j]`` and ``Gamma[g, j]`` from the start of a sample
        period to its internal point ``j + 1`` (j = 0..K-1; j = K-1 is the
        next sample).
        """
        pairs, group = _distinct_pairs(R, b)
        G = pairs.shape[0]
        M = np.zeros((G, 4, 4))
        for g, (Rg, bg) in enumerate(pairs):
            A, B = self._ab(Rg, bg)
            M[g, :2, :2] = A * (h / K)
            M[g, :2, 2:] = B * (h / K)
        E = scipy.linalg.expm(M)  # batched: shape (G, 4, 4)
        phi_s, gam_s = E[:, :2, :2], E[:, :2, 2:]
        Phi = np.empty((G, K, 2, 2))
        Gam = np.empty((G, K, 2, 2))
        Phi[:, 0], Gam[:, 0] = phi_s, gam_s
        for j in range(1, K):
            Phi[:, j] = phi_s @ Phi[:, j - 1]
            Gam[:, j] = phi_s @ Gam[:, j - 1] + gam_s
        return group.reshape(-1), Phi, Gam

    def run(
        self,
        *,
        t: NDArray[np.float64],
        fs: float,
        u: NDArray[np.float64],
        faults: Sequence[Fault],
        rng: np.random.Generator,
        oversample: int,
        controller: Controller | None = None,
        reference: NDArray[np.float64] | None = None,
        feedback: Feedback | None = None,
    ) -> PlantRun:
        """Simulate the true motor (see :meth:`fdi.plants.base.Plant.run`)."""
        p = self.params
        n = t.size
        if u.shape != (n, 2):
            raise ShapeError(f"u must have shape {(n, 2)}; found {u.shape}")
        closed = controller is not None
        if closed and (reference is None or feedback is None):
            raise ParameterError("closed-loop operation needs reference and feedback")
        K = int(oversample)
        h = 1.0 / fs
        fa = self._fault_arrays(t, faults)
        group, Phi, Gam = self._discretise(fa["R"], fa["b"], h, K)
        # The sample-to-sample map, as Python floats for a fast loop.
        PhiK = Phi[:, K - 1].tolist()
        GamK = Gam[:, K - 1].tolist()
        load = u[:, 1] + fa["dload"]
        eff, bias, vbus = fa["eff"], fa["bias"], fa["vbus"]
        vnom = p.V_rated
        stuck = fa["stuck"]
        stuck_val: list[float | None] = [v for _, v in stuck]

        # Initial state: equilibrium of the first sample's inputs (no start-up transient).
        if closed:
            assert reference is not None and controller is not None
            w0 = float(reference[0])
            v0 = self.voltage_for_speed(w0, float(u[0, 1]))
            controller.reset(u0=v0)
            x0 = self.steady_state(v0, float(u[0, 1]))
        else:
            x0 = self.steady_state(float(u[0, 0]), float(u[0, 1]))
        i_k, w_k = float(x0[0]), float(x0[1])

        xs = np.empty((n, 2))
        v_cmd = u[:, 0].copy()
        v_w = np.empty(n)
        if not closed and not stuck:
            # Open loop, no stuck drive: the same recursion, compiled.
            _open_loop(
                i_k,
                w_k,
                v_cmd,
                np.asarray(eff, dtype=float),
                np.asarray(bias, dtype=float),
                np.asarray(vbus, dtype=float),
                float(vnom),
                np.ascontiguousarray(load, dtype=float),
                group.astype(np.int64),
                np.ascontiguousarray(Phi[:, K - 1]),
                np.ascontiguousarray(Gam[:, K - 1]),
                xs,
                v_w,
            )
        noise = getattr(feedback, "additive_noise", None)
        # A controller may offer its recursion in compiled form (PIDController does).
        compiled_form = getattr(controller, "compiled_form", None)
        load_state = getattr(controller, "load_compiled_state", None)
        form = (
            compiled_form()
            if closed
            and not stuck
            and noise is not None
            and callable(compiled_form)
            and callable(load_state)
            else None
        )
        fast_pid = form is not None
        if form is not None:
            # Closed loop with a plain PI(D) on the noisy speed: the same recursion, compiled.
            assert controller is not None and reference is not None
            pid_params, state = form
            _closed_loop_pid(
                i_k,
                w_k,
                np.ascontiguousarray(reference, dtype=float),
                np.ascontiguousarray(noise, dtype=float),
                pid_params,
                state,
                v_cmd,
                np.asarray(eff, dtype=float),
                np.asarray(bias, dtype=float),
                np.asarray(vbus, dtype=float),
                float(vnom),
                np.ascontiguousarray(load, dtype=float),
                group.astype(np.int64),
                np.ascontiguousarray(Phi[:, K - 1]),
                np.ascontiguousarray(Gam[:, K - 1]),
                xs,
                v_w,
            )
            assert load_state is not None
            load_state(state)
        for k in range(0 if (closed and not fast_pid) or stuck else n, n):
            xs[k, 0] = i_k
            xs[k, 1] = w_k
            if closed:
                assert controller is not None and reference is not None and feedback is not None
                vc = float(controller.update(float(reference[k]), feedback(k, w_k)))
                v_cmd[k] = vc
            else:
                vc = float(v_cmd[k])
            va = vc * eff[k] + bias[k]
            for s, (mask, _) in enumerate(stuck):
                if mask[k]:
                    held = stuck_val[s]
                    if held is None:
                        held = stuck_val[s] = va
                    va = held
            vb = vbus[k]
            va = va * vb / vnom
            va = min(max(va, -vb), vb)
            v_w[k] = va
            g = group[k]
            P, Gm = PhiK[g], GamK[g]
            tl = load[k]
            i_k, w_k = (
                P[0][0] * i_k + P[0][1] * w_k + Gm[0][0] * va + Gm[0][1] * tl,
                P[1][0] * i_k + P[1][1] * w_k + Gm[1][0] * va + Gm[1][1] * tl,
            )

        # Exact states at the K internal points of every sample period.
        uu = np.column_stack([v_w, load])
        inner = np.einsum("nkab,nb->nka", Phi[group], xs) + np.einsum(
            "nkab,nb->nka", Gam[group], uu
        )
        fine = np.concatenate([xs[:1], inner.reshape(n * K, 2)])  # (n K + 1, 2)
        i_f, w_f = fine[:, 0], fine[:, 1]
        hs = h / K

        # Thermal node: exponential integrator, trapezoidal Joule power.
        tau = p.R_th * p.C_th
        a = math.exp(-hs / tau)
        R_int = np.repeat(fa["R"], K)  # resistance over each internal interval
        power = R_int * 0.5 * (i_f[:-1] ** 2 + i_f[1:] ** 2)
        dT0 = self.initial_temperature - p.T_amb
        dT, _ = scipy.signal.lfilter([0.0, (1.0 - a) * p.R_th], [1.0, -a], power, zi=[a * dT0])
        T_f = p.T_amb + np.concatenate([[dT0], dT])

        # Rotor angle (trapezoidal) and vibration on the internal grid.
        theta0 = rng.uniform(0.0, 2.0 * math.pi)
        phases = rng.uniform(0.0, 2.0 * math.pi, p.bearing_harmonics)
        white = rng.standard_normal(n * K)
        theta = theta0 + np.concatenate([[0.0], np.cumsum(0.5 * (w_f[:-1] + w_f[1:]) * hs)])
        rel = w_f[:-1] / p.w_rated
        th = theta[:-1]
        vib = p.vib_imbalance * rel**2 * np.sin(th)
        bearing = np.repeat(fa["bearing"], K)
        if np.any(bearing > 0):
            defect = sum(
                np.sin(hh * p.bearing_order * th + phases[hh - 1]) / hh
                for hh in range(1, p.bearing_harmonics + 1)
            )
            vib = vib + p.vib_imbalance * bearing * np.abs(rel) * defect
        fric = 1.0 + p.vib_friction_gain * np.repeat(fa["friction_rel"], K)
        vib = vib + p.vib_broadband * (0.2 + np.abs(rel)) * fric * white
        if K > 1:
            # scipy.signal.decimate(vib, K, n=8, ftype="iir", zero_phase=False), with the
            # Chebyshev design done once per factor instead of once per run.
            vib = scipy.signal.sosfilt(_decimation_sos(K).copy(), vib)[::K]
        vib = vib[:n]

        temp = T_f[::K][:n]
        angle = theta[::K][:n]
        y_true = np.column_stack([xs[:, 0], vbus, xs[:, 1], temp, vib])
        x = np.column_stack([xs[:, 0], xs[:, 1], temp, angle])
        u_out = np.column_stack([v_cmd, u[:, 1]])
        meta = {
            "x0": [float(x0[0]), float(x0[1]), float(self.initial_temperature), float(theta0)],
            "integrator": "exact ZOH (electromechanical); exponential-trapezoidal (thermal)",
            "oversample": K,
            "peak_speed": float(np.max(np.abs(xs[:, 1]))),
        }
        return PlantRun(y_true=y_true, x=x, u=u_out, meta=meta)

    def memory_per_sample(self, oversample: int) -> int:
        """Bytes per sample that :meth:`run` holds at its peak.

        The exact inter-sample states build ``(n, oversample, 2, 2)`` transition
        blocks, and the thermal node, rotor angle and vibration arrays live on
        the internal grid of ``n * oversample`` points: about fourteen float64
        values per internal step and twelve per sample.

        Parameters
        ----------
        oversample : int
            Internal steps per sample.

        Returns
        -------
        int
        """
        return 8 * (14 * int(oversample) + 12)

    def stepper(
        self,
        *,
        t: NDArray[np.float64],
        fs: float,
        load: NDArray[np.float64],
        faults: Sequence[Fault] = (),
        oversample: int = 8,
    ) -> DCMotorStepper:
        """Return a per-sample simulator of the true motor (:class:`DCMotorStepper`).

        The closed loops of :mod:`fdi.reconfiguration` need the plant one sample
        at a time, with every measured channel available before the next
        command is chosen; :meth:`run` integrates a whole record with a
        speed-only controller callback.  The stepper uses the same fault
        arrays and exact ZOH matrices as :meth:`run` (``_fault_arrays``,
        ``_discretise``), so a loop driven through it reproduces :meth:`run`
        to rounding.

        Parameters
        ----------
        t : ndarray of shape (n,)
            Sample times ``k / fs``.
        fs : float
            Sampling rate in Hz.
        load : ndarray of shape (n,)
            Nominal load torque (N m); a ``mechanical/load`` fault adds to it.
        faults : sequence of Fault
            Plant-side faults (kinds ``actuator``, ``mechanical``,
            ``electrical``); others are ignored, as in :meth:`run`.
        oversample : int
            Internal points per sample for the thermal node (as in :meth:`run`).
        """
        return DCMotorStepper(self, t=t, fs=fs, load=load, faults=faults, oversample=oversample)

    def signature_frequencies(self, faults: Sequence[Fault], run: PlantRun) -> dict[str, float]:
        r"""Deterministic signatures at the peak shaft speed of the run.

        Imbalance at :math:`f_{rot}`, bearing harmonics at
        :math:`h \kappa f_{rot}` (with a bearing fault), supply ripple at
        ``ripple_hz`` (with a ripple fault).
        """
        p = self.params
        f_rot = float(run.meta["peak_speed"]) / (2.0 * math.pi)
        out = {"imbalance": f_rot}
        for f in faults:
            if (f.kind, f.target) == ("mechanical", "bearing"):
                out["bearing"] = p.bearing_harmonics * p.bearing_order * f_rot
            if (f.kind, f.target, f.mode) == ("electrical", "supply", "ripple"):
                out["ripple"] = p.ripple_hz
        return out

    def to_meta(self) -> dict[str, Any]:
        """Plant name, parameters and initial temperature."""
        return {
            "plant": self.name,
            "params": dataclasses.asdict(self.params),
            "initial_temperature": self.initial_temperature,
        }


class DCMotorStepper:
    r"""The true DC motor one sample at a time (built by :meth:`DCMotor.stepper`).

    At sample :math:`k` the state :math:`x_k = (i_k, \omega_k)` and the winding
    temperature :math:`T_k` are known (:meth:`outputs`); :meth:`advance` takes
    the command :math:`v_{cmd,k}` held over the sample, passes it through the
    drive (effectiveness, bias, stuck output, supply scaling and clipping to
    :math:`\pm V_{bus}`, as in :meth:`DCMotor.run`) and propagates

    .. math::

        x_{k+1} = \Phi_k x_k + \Gamma_k \begin{bmatrix} v_{w,k} \\ T_{load,k}
        \end{bmatrix}

    with the exact ZOH matrices of the sample's (R, b).  The thermal node is
    advanced on the ``oversample`` internal points of the period with the
    exponential-trapezoidal recursion of :meth:`DCMotor.run` (the internal
    currents are exact samples of the same solution), so temperatures match
    :meth:`DCMotor.run` as well.  Rotor angle and vibration are not
    simulated: a closed-loop record has no vibration channel.

    Attributes
    ----------
    k : int
        Index of the current sample.
    n : int
        Number of samples the stepper was built for.
    """

    def __init__(
        self,
        motor: DCMotor,
        *,
        t: NDArray[np.float64],
        fs: float,
        load: NDArray[np.float64],
        faults: Sequence[Fault] = (),
        oversample: int = 8,
    ) -> None:
        t = np.asarray(t, dtype=float)
        if t.ndim != 1 or t.size < 1:
            raise ShapeError(f"t must be 1-D with at least one sample; found shape {t.shape}")
        n = t.size
        load = np.asarray(load, dtype=float)
        if load.shape != (n,):
            raise ShapeError(f"load must have shape {(n,)}; found {load.shape}")
        if (
            isinstance(oversample, bool)
            or not isinstance(oversample, int)
            or not 1 <= oversample <= 12
        ):
            raise ParameterError(f"oversample must be an int in [1, 12]; found {oversample!r}")
        self.motor = motor
        self.fs = check_positive("fs", fs)
        self.n = n
        K = oversample
        p = motor.params
        fa = motor._fault_arrays(t, faults)
        group, Phi, Gam = motor._discretise(fa["R"], fa["b"], 1.0 / self.fs, K)
        self._group = group.tolist()
        self._PhiK = Phi[:, K - 1].tolist()
        self._GamK = Gam[:, K - 1].tolist()
        # Internal points of each period for the thermal node: rows (i at point j+1).
        self._Phi_i = Phi[:, :, 0, :]  # (G, K, 2)
        self._Gam_i = Gam[:, :, 0, :]
        self._K = K
        self._load = (load + fa["dload"]).tolist()
        self._eff = fa["eff"].tolist()
        self._bias = fa["bias"].tolist()
        self._vbus = fa["vbus"].tolist()
        self._R = fa["R"].tolist()
        self._stuck = [(mask.tolist(), v) for mask, v in fa["stuck"]]
        tau = p.R_th * p.C_th
        self._a = math.exp(-(1.0 / self.fs) / K / tau)
        self._c = (1.0 - self._a) * p.R_th
        self.reset()

    def reset(self, x0: Sequence[float] | None = None) -> DCMotorStepper:
        """Go back to sample 0 with state ``x0 = (current, speed)`` (default: at rest).

        Parameters
        ----------
        x0 : sequence of 2 floats, optional
            Initial current (A) and speed (rad/s); by default the equilibrium
            of zero voltage and the first sample's load.
        """
        x = np.asarray(
            self.motor.steady_state(0.0, self._load[0]) if x0 is None else x0, dtype=float
        ).reshape(-1)
        if x.shape != (2,) or not np.all(np.isfinite(x)):
            raise ShapeError(f"x0 must be 2 finite numbers (current, speed); found {x0!r}")
        self.k = 0
        self._i, self._w = float(x[0]), float(x[1])
        self._dT = self.motor.initial_temperature - self.motor.params.T_amb
        self._p_prev = 0.0  # the recursion of run() lags the Joule power by one point
        self._stuck_val: list[float | None] = [v for _, v in self._stuck]
        return self

    def outputs(self) -> tuple[float, float, float, float]:
        """Return the true (current, supply voltage, speed, temperature) of the current sample."""
        k = min(self.k, self.n - 1)
        return (
            self._i,
            self._vbus[k],
            self._w,
            self.motor.params.T_amb + self._dT,
        )

    def advance(self, v_cmd: float) -> float:
        """Hold the command ``v_cmd`` over sample ``k`` and move to ``k + 1``.

        Returns
        -------
        float
            The winding voltage the drive applied over the sample.
        """
        k = self.k
        if k >= self.n:
            raise ParameterError(f"the stepper was built for {self.n} samples; all are used")
        va = float(v_cmd) * self._eff[k] + self._bias[k]
        for s, (mask, _) in enumerate(self._stuck):
            if mask[k]:
                held = self._stuck_val[s]
                if held is None:
                    held = self._stuck_val[s] = va
                va = held
        vb = self._vbus[k]
        va = va * vb / self.motor.params.V_rated
        va = min(max(va, -vb), vb)
        g = self._group[k]
        i_k, w_k, tl = self._i, self._w, self._load[k]
        # Thermal node over the internal points of this period (as in DCMotor.run).
        inner = self._Phi_i[g] @ np.array([i_k, w_k]) + self._Gam_i[g] @ np.array([va, tl])
        cur = np.concatenate([[i_k], inner])
        power = self._R[k] * 0.5 * (cur[:-1] ** 2 + cur[1:] ** 2)
        a, c = self._a, self._c
        dT, p_prev = self._dT, self._p_prev
        for pw in power.tolist():
            dT = a * dT + c * p_prev
            p_prev = pw
        self._dT, self._p_prev = dT, p_prev
        P, Gm = self._PhiK[g], self._GamK[g]
        self._i, self._w = (
            P[0][0] * i_k + P[0][1] * w_k + Gm[0][0] * va + Gm[0][1] * tl,
            P[1][0] * i_k + P[1][1] * w_k + Gm[1][0] * va + Gm[1][1] * tl,
        )
        self.k = k + 1
        return va
