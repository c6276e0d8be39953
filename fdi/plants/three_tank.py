# Over 700 lines: one plant class (model, linearisation, simulation) and its parameter checks.
r"""The nonlinear three-tank benchmark (COSY / Amira DTS200).

Three cylindrical tanks of cross-section :math:`A` are connected in series,
in the order 1, 3, 2, by pipes of cross-section :math:`S_n`.  Pump 1 feeds
tank 1, pump 2 feeds tank 2, water flows from tank 1 through tank 3 into
tank 2, and tank 2 drains through its outlet pipe into the reservoir.  The
measured quantities are the three levels.

Flows follow Torricelli's law,

.. math::

    q_{ij} = \mu_{ij} S_n \operatorname{sign}(h_i - h_j)\sqrt{2 g |h_i - h_j|},
    \qquad q_{20} = \mu_{20} S_n \sqrt{2 g h_2},

and the mass balances are

.. math::

    A \dot h_1 &= q_1 - q_{13} - q_{L1}, \\
    A \dot h_3 &= q_{13} - q_{32} - q_{L3}, \\
    A \dot h_2 &= q_2 + q_{32} - q_{20} - q_{L2},

with the pump flows :math:`q_1, q_2 \in [0, q_{max}]` and the leak flows
:math:`q_{Li}` (zero in the healthy plant).  The default parameters are those
of the DTS200 laboratory plant as given in the benchmark definition.

References
----------
.. [1] D. Heiming and J. Lunze, "Definition of the three-tank benchmark
   problem for controller reconfiguration", Proc. European Control
   Conference (ECC'99), Karlsruhe, 1999.
.. [2] Amira GmbH, "DTS200 Laboratory Setup Three-Tank-System", manual,
   Duisburg, 1996.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import control
import numpy as np
from numpy.typing import ArrayLike, NDArray

from fdi._validation import as_signal, check_positive
from fdi.exceptions import ParameterError, ShapeError
from fdi.faults import Fault
from fdi.plants.base import Controller, Feedback, Plant, PlantRun

__all__ = ["ThreeTank", "ThreeTankParams"]

#: Level differences (m) at or below which the linearisation is singular.
_SINGULAR_LEVEL = 1e-12
#: Lowest pump level of the default excitation, fraction of ``q_max``.
_EXCITE_LOW = 0.2
#: Highest pump level of the default excitation, fraction of ``q_max``, as
#: far as the tanks allow (see :meth:`ThreeTank.excitation_range`).
_EXCITE_HIGH = 0.8
#: Highest steady level the default excitation may reach, fraction of ``h_max``.
_EXCITE_LEVEL = 0.9
#: Hold times of the default excitation, seconds.
_HOLD_RANGE = (60.0, 240.0)
#: Pump flows of the default operating point, fraction of ``q_max``.
_NOMINAL_FRACTION = 0.35


@dataclass(frozen=True, slots=True)
class ThreeTankParams:
    """Physical parameters of the three-tank system (SI units).

    Parameters
    ----------
    A : float
        Cross-section of each tank, m^2.
    Sn : float
        Cross-section of the connecting pipes and of the outlet, m^2.
    mu13, mu32, mu20 : float
        Outflow coefficients of the pipes 1-3, 3-2 and of the outlet of tank 2.
    g : float
        Gravitational acceleration, m/s^2.
    h_max : float
        Height of the tanks (levels above it overflow), m.
    q_max : float
        Largest flow of each pump, m^3/s.

    Raises
    ------
    ParameterError
        If a field is not finite or not > 0 (the message names the field).
    TypeError
        If a field is not a real number.
    """

    A: float = 0.0154
    Sn: float = 5e-5
    mu13: float = 0.5
    mu32: float = 0.5
    mu20: float = 0.675
    g: float = 9.81
    h_max: float = 0.62
    q_max: float = 1e-4

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = check_positive(f"ThreeTankParams.{f.name}", getattr(self, f.name))
            object.__setattr__(self, f.name, value)


def _root(x: float) -> float:
    r"""Return :math:`\operatorname{sign}(x)\sqrt{|x|}`."""
    return math.copysign(math.sqrt(abs(x)), x)


def _rhs(
    h1: float,
    h2: float,
    h3: float,
    c: tuple[float, float, float, float, float, float, float, float],
) -> tuple[float, float, float]:
    r"""Return the level rates for levels ``h`` and coefficients ``c``.

    ``c = (b1, b2, a13, a32, a20, l1, l2, l3)``: pump flows divided by ``A``
    and the orifice constants :math:`\mu S_n \sqrt{2g} / A` of the pipes and
    the leaks.  Negative levels (possible in intermediate RK4 stages) drain
    nothing.
    """
    b1, b2, a13, a32, a20, l1, l2, l3 = c
    f13 = a13 * _root(h1 - h3)
    f32 = a32 * _root(h3 - h2)
    r1 = math.sqrt(h1) if h1 > 0.0 else 0.0
    r2 = math.sqrt(h2) if h2 > 0.0 else 0.0
    r3 = math.sqrt(h3) if h3 > 0.0 else 0.0
    return (
        b1 - f13 - l1 * r1,
        b2 + f32 - (a20 + l2) * r2,
        f13 - f32 - l3 * r3,
    )


class ThreeTank(Plant):
    r"""The nonlinear three-tank benchmark with pump and pipe faults.

    Parameters
    ----------
    params : ThreeTankParams, optional
        Physical parameters; the DTS200 values by default.

    Notes
    -----
    States and measured channels are the levels ``(h1, h2, h3)`` in metres;
    inputs are the pump flows ``(q1, q2)`` in m^3/s.  Equations: module
    docstring.  Levels are kept in :math:`[0, h_{max}]` by clipping after
    every integration step: a tank filled above :math:`h_{max}` overflows
    (the excess is lost), and an empty tank stays empty.

    Faults (with activation :math:`p = p(t_k)` held over each sample and
    magnitude :math:`m`):

    * ``actuator`` ``pump1`` / ``pump2``: mode ``loss`` applies
      :math:`(1 - m p)\,q_{cmd}`; ``bias`` applies :math:`q_{cmd} + m p\,q_{max}`;
      ``stuck`` holds the flow, while :math:`p > 0`, at the value it had at
      the first faulty sample (magnitude ``None``) or at :math:`m\,q_{max}`.
      Faults on the same pump act in the order given; the applied flow is
      clipped to :math:`[0, q_{max}]`.
    * ``mechanical`` ``leak1`` / ``leak2`` / ``leak3``: extra outflow
      :math:`q_{Li} = m p\,S_n\sqrt{2 g h_i}` (``m`` is the leak orifice as a
      fraction of :math:`S_n`); leaks of one tank add up.
    * ``mechanical`` ``clog13`` / ``clog32`` / ``clog20``: the coefficient
      becomes :math:`\mu_{ij}(1 - m p)`; clogs of one pipe multiply.

    Other faults (other targets, and the ``sensor`` and ``software`` kinds,
    which the caller applies to the measurements) are ignored by :meth:`run`.

    References
    ----------
    Heiming and Lunze (ECC'99) and the Amira DTS200 manual: see
    :mod:`fdi.plants.three_tank`.

    Examples
    --------
    >>> import numpy as np
    >>> plant = ThreeTank()
    >>> t = np.arange(600) / 1.0
    >>> rng = np.random.default_rng(0)
    >>> run = plant.run(t=t, fs=1.0, u=plant.default_inputs(t, rng), faults=(),
    ...                 rng=rng, oversample=10)
    >>> run.x.shape
    (600, 3)
    """

    name = "three_tank"
    channels = ("h1", "h2", "h3")
    inputs = ("q1", "q2")
    states = ("h1", "h2", "h3")
    fault_targets = MappingProxyType(
        {
            "actuator": ("pump1", "pump2"),
            "mechanical": ("leak1", "leak2", "leak3", "clog13", "clog32", "clog20"),
            "electrical": (),
        }
    )
    feedback_channel = None

    def __init__(self, params: ThreeTankParams | None = None) -> None:
        if params is None:
            params = ThreeTankParams()
        if not isinstance(params, ThreeTankParams):
            raise TypeError(
                f"params must be a ThreeTankParams or None; found {type(params).__name__}"
            )
        self.params = params

    def __repr__(self) -> str:
        return f"ThreeTank(params={self.params!r})"

    # ------------------------------------------------------------------ model

    @property
    def rated(self) -> dict[str, float]:
        """Rated value of each level: the tank height ``h_max``."""
        h = self.params.h_max
        return {"h1": h, "h2": h, "h3": h}

    @property
    def nominal_flows(self) -> tuple[float, float]:
        """Pump flows of the default operating point, ``(0.35 q_max, 0.35 q_max)``.

        Equal pump flows of 0.5 ``q_max`` would need :math:`h_1 = 0.86` m and
        :math:`h_3 = 0.65` m with the default parameters, above
        :math:`h_{max} = 0.62` m; at 0.35 ``q_max`` the steady levels are
        about (0.42, 0.22, 0.32) m.
        """
        q = _NOMINAL_FRACTION * self.params.q_max
        return (q, q)

    def _orifice(self, mu: float) -> float:
        r"""Return :math:`\mu S_n \sqrt{2 g} / A`."""
        p = self.params
        return mu * p.Sn * math.sqrt(2.0 * p.g) / p.A

    def derivative(self, h: ArrayLike, q: ArrayLike) -> NDArray[np.float64]:
        r"""Return the level rates :math:`\dot h` of the healthy plant.

        Parameters
        ----------
        h : array_like of shape (3,)
            Levels ``(h1, h2, h3)`` in m.
        q : array_like of shape (2,)
            Pump flows ``(q1, q2)`` in m^3/s, used as given (not clipped).

        Returns
        -------
        ndarray of shape (3,)
            :math:`(\dot h_1, \dot h_2, \dot h_3)` in m/s.
        """
        hv = _as_vector("h", h, 3)
        qv = _as_vector("q", q, 2)
        p = self.params
        c = (
            float(qv[0]) / p.A,
            float(qv[1]) / p.A,
            self._orifice(p.mu13),
            self._orifice(p.mu32),
            self._orifice(p.mu20),
            0.0,
            0.0,
            0.0,
        )
        return np.array(_rhs(float(hv[0]), float(hv[1]), float(hv[2]), c))

    def steady_state(self, q: ArrayLike) -> NDArray[np.float64]:
        r"""Return the steady levels for constant pump flows.

        With :math:`q_{13} = q_{32} = q_1` and :math:`q_{20} = q_1 + q_2`:

        .. math::

            h_2 = \frac{1}{2g}\left(\frac{q_1 + q_2}{\mu_{20} S_n}\right)^2,\quad
            h_3 = h_2 + \frac{1}{2g}\left(\frac{q_1}{\mu_{32} S_n}\right)^2,\quad
            h_1 = h_3 + \frac{1}{2g}\left(\frac{q_1}{\mu_{13} S_n}\right)^2.

        Parameters
        ----------
        q : array_like of shape (2,)
            Pump flows ``(q1, q2)`` in m^3/s, each in ``[0, q_max]``.

        Returns
        -------
        ndarray of shape (3,)
            Levels ``(h1, h2, h3)`` in m, with :math:`h_1 \ge h_3 \ge h_2`.

        Raises
        ------
        ShapeError
            If ``q`` does not have shape (2,).
        ParameterError
            If a flow is negative (a steady state would need reverse flow,
            :math:`h_1 < h_3` or :math:`h_3 < h_2`, which a pump cannot
            produce), above ``q_max``, or if a steady level exceeds ``h_max``
            (the tank would overflow).
        """
        qv = _as_vector("q", q, 2)
        p = self.params
        for i, name in enumerate(self.inputs):
            if qv[i] < 0.0:
                raise ParameterError(
                    f"q[{i}] ({name}) must be >= 0: a steady state with negative pump flow "
                    f"would need reverse flow (h1 < h3 < h2), which a pump cannot deliver; "
                    f"found {qv[i]!r}"
                )
            if qv[i] > p.q_max:
                raise ParameterError(
                    f"q[{i}] ({name}) must be <= q_max = {p.q_max:g} m^3/s; found {qv[i]!r}"
                )
        q1, q2 = float(qv[0]), float(qv[1])
        k = 2.0 * p.g * p.Sn**2
        h2 = (q1 + q2) ** 2 / (p.mu20**2 * k)
        h3 = h2 + q1**2 / (p.mu32**2 * k)
        h1 = h3 + q1**2 / (p.mu13**2 * k)
        h = np.array([h1, h2, h3])
        over = [f"{s} = {v:.4g} m" for s, v in zip(self.states, h, strict=True) if v > p.h_max]
        if over:
            raise ParameterError(
                f"q = ({q1:g}, {q2:g}) m^3/s has no steady state inside the tanks: it needs "
                f"{', '.join(over)} > h_max = {p.h_max:g} m (overflow); lower q1 or q2"
            )
        return h

    def linearize(
        self, q: ArrayLike | None = None, h: ArrayLike | None = None
    ) -> control.StateSpace:
        r"""Linearise the healthy plant at an operating point.

        Parameters
        ----------
        q : array_like of shape (2,), optional
            Pump flows; :attr:`nominal_flows` by default.
        h : array_like of shape (3,), optional
            Levels in ``[0, h_max]``; the steady state of ``q`` by default.
            At a point that is not a steady state the affine term is dropped.

        Returns
        -------
        control.StateSpace
            Continuous model :math:`\dot{\delta h} = A\,\delta h + B\,\delta q`,
            :math:`\delta y = \delta h`, with states and outputs
            ``(h1, h2, h3)`` and inputs ``(q1, q2)``.  With
            :math:`g_{ij} = a_{ij} / (2\sqrt{|h_i - h_j|})`,
            :math:`g_{20} = a_{20} / (2\sqrt{h_2})` and
            :math:`a_{ij} = \mu_{ij} S_n \sqrt{2g} / A`:

            .. math::

                A = \begin{pmatrix}
                    -g_{13} & 0 & g_{13} \\
                    0 & -g_{32} - g_{20} & g_{32} \\
                    g_{13} & g_{32} & -g_{13} - g_{32}
                \end{pmatrix},\qquad
                B = \frac{1}{A_{tank}}\begin{pmatrix} 1 & 0 \\ 0 & 1 \\ 0 & 0 \end{pmatrix}.

        Raises
        ------
        ParameterError
            If the Jacobian is singular at the point: equal levels in
            neighbouring tanks (:math:`h_1 = h_3` or :math:`h_3 = h_2`,
            e.g. for :math:`q_1 = 0`) or an empty tank 2, where
            :math:`\sqrt{\cdot}` has infinite slope; or if a level lies
            outside ``[0, h_max]``.
        """
        p = self.params
        qv = _as_vector("q", self.nominal_flows if q is None else q, 2)
        if h is None:
            hv = self.steady_state(qv)
        else:
            hv = _as_vector("h", h, 3)
            for i, s in enumerate(self.states):
                if not 0.0 <= hv[i] <= p.h_max:
                    raise ParameterError(
                        f"h[{i}] ({s}) must lie in [0, h_max = {p.h_max:g}] m; found {hv[i]!r}"
                    )
        h1, h2, h3 = (float(v) for v in hv)
        for label, diff in (("h1 - h3", h1 - h3), ("h3 - h2", h3 - h2), ("h2", h2)):
            if abs(diff) <= _SINGULAR_LEVEL:
                raise ParameterError(
                    f"cannot linearise at h = ({h1:g}, {h2:g}, {h3:g}) m: {label} = {diff:g} "
                    "makes the Jacobian singular (sqrt has infinite slope at 0); choose "
                    "q1 > 0 and levels with h1 != h3 != h2 and h2 > 0"
                )
        g13 = self._orifice(p.mu13) / (2.0 * math.sqrt(abs(h1 - h3)))
        g32 = self._orifice(p.mu32) / (2.0 * math.sqrt(abs(h3 - h2)))
        g20 = self._orifice(p.mu20) / (2.0 * math.sqrt(h2))
        a = np.array(
            [
                [-g13, 0.0, g13],
                [0.0, -g32 - g20, g32],
                [g13, g32, -g13 - g32],
            ]
        )
        b = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]) / p.A
        return control.ss(
            a,
            b,
            np.eye(3),
            np.zeros((3, 2)),
            inputs=list(self.inputs),
            outputs=list(self.channels),
            states=list(self.states),
            name=self.name,
        )

    def state_space(self, fs: float | None = None) -> control.StateSpace:
        """Return the linear model at the default operating point.

        Parameters
        ----------
        fs : float, optional
            Sampling rate in Hz.  If given, the model is discretised with a
            zero-order hold, ``control.c2d(sys, 1 / fs, "zoh")``.

        Returns
        -------
        control.StateSpace
            :meth:`linearize` at :attr:`nominal_flows` and their steady state;
            continuous if ``fs`` is None, otherwise discrete with ``dt = 1 / fs``.
        """
        sys = self.linearize()
        if fs is None:
            return sys
        fs = check_positive("fs", fs)
        return control.c2d(sys, 1.0 / fs, "zoh", name=self.name)

    # ------------------------------------------------------------- simulation

    def excitation_range(self) -> tuple[float, float]:
        r"""Return the pump levels of :meth:`default_inputs`, as fractions of ``q_max``.

        The upper end is 0.8, lowered where needed so that both pumps at the
        upper end give steady levels of at most 0.9 ``h_max``: with equal flows
        :math:`x q_{max}`, :math:`h_1 = x^2 q_{max}^2 (4/\mu_{20}^2 + 1/\mu_{32}^2
        + 1/\mu_{13}^2) / (2 g S_n^2)`.  The lower end is 0.2 (or half the upper
        end, if that is smaller).  As the plant is monotone (cooperative), the
        levels then never overflow or empty under the default excitation.  With
        the default parameters the range is about (0.2, 0.40).
        """
        p = self.params
        gain = (4.0 / p.mu20**2 + 1.0 / p.mu32**2 + 1.0 / p.mu13**2) / (2.0 * p.g * p.Sn**2)
        x_fit = math.sqrt(_EXCITE_LEVEL * p.h_max / gain) / p.q_max
        high = min(_EXCITE_HIGH, x_fit)
        return (min(_EXCITE_LOW, 0.5 * high), high)

    def default_inputs(
        self, t: NDArray[np.float64], rng: np.random.Generator
    ) -> NDArray[np.float64]:
        """Return random pump steps that excite the plant persistently.

        Each pump holds a level drawn uniformly from :meth:`excitation_range`
        (times ``q_max``) for a time drawn uniformly from [60, 240] s, then
        steps to a new level.  All draws come from ``rng``.

        Parameters
        ----------
        t : ndarray of shape (n,)
            Sample times in s.
        rng : numpy.random.Generator
            Source of the random levels and hold times.

        Returns
        -------
        ndarray of shape (n, 2)
            Pump flows ``(q1, q2)`` in m^3/s.
        """
        tv = _as_times(t)
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator; found {type(rng).__name__}")
        n = tv.shape[0]
        if n == 0:
            return np.zeros((0, 2))
        span = float(tv[-1] - tv[0])
        count = math.ceil(span / _HOLD_RANGE[0]) + 1
        low, high = self.excitation_range()
        holds = rng.uniform(*_HOLD_RANGE, size=(count, 2))
        levels = rng.uniform(low, high, size=(count, 2)) * self.params.q_max
        out = np.empty((n, 2))
        for j in range(2):
            switches = np.cumsum(holds[:, j])
            idx = np.searchsorted(switches, tv - tv[0], side="right")
            out[:, j] = levels[np.minimum(idx, count - 1), j]
        return out

    def applied_flows(
        self, t: NDArray[np.float64], u: ArrayLike, faults: Sequence[Fault]
    ) -> NDArray[np.float64]:
        """Return the pump flows that reach the tanks, after actuator faults.

        Parameters
        ----------
        t : ndarray of shape (n,)
            Sample times in s.
        u : array_like of shape (n, 2)
            Commanded pump flows in m^3/s.
        faults : sequence of Fault
            Faults; only ``actuator`` faults on ``pump1``/``pump2`` act.

        Returns
        -------
        ndarray of shape (n, 2)
            Applied flows, clipped to ``[0, q_max]`` (class docstring).
        """
        tv = _as_times(t)
        uv = as_signal("u", u, tv.shape[0], columns=2)
        _check_faults(faults)
        return self._applied(tv, uv, faults)

    def _applied(
        self, t: NDArray[np.float64], u: NDArray[np.float64], faults: Sequence[Fault]
    ) -> NDArray[np.float64]:
        q_max = self.params.q_max
        q = np.array(u, dtype=float, copy=True)
        for fault in faults:
            if fault.kind != "actuator" or fault.target not in ("pump1", "pump2"):
                continue
            j = 0 if fault.target == "pump1" else 1
            p = fault.activation(t)
            m = fault.value
            if fault.mode == "loss":
                q[:, j] = (1.0 - m * p) * q[:, j]
            elif fault.mode == "bias":
                q[:, j] = q[:, j] + m * p * q_max
            elif fault.mode == "stuck":
                on = p > 0.0
                if np.any(on):
                    if fault.magnitude is None:
                        held = float(np.clip(q[int(np.argmax(on)), j], 0.0, q_max))
                    else:
                        held = m * q_max
                    q[on, j] = held
        return np.clip(q, 0.0, q_max)

    def _coefficients(
        self, t: NDArray[np.float64], u: NDArray[np.float64], faults: Sequence[Fault]
    ) -> list[tuple[float, float, float, float, float, float, float, float]]:
        """Per-sample coefficients of :func:`_rhs`, with the faults applied."""
        p = self.params
        n = t.shape[0]
        q = self._applied(t, u, faults)
        mu = {
            "clog13": np.full(n, p.mu13),
            "clog32": np.full(n, p.mu32),
            "clog20": np.full(n, p.mu20),
        }
        leak = {"leak1": np.zeros(n), "leak2": np.zeros(n), "leak3": np.zeros(n)}
        for fault in faults:
            if fault.kind != "mechanical":
                continue
            if fault.target in mu:
                mu[fault.target] = mu[fault.target] * (1.0 - fault.value * fault.activation(t))
            elif fault.target in leak:
                leak[fault.target] = leak[fault.target] + fault.value * fault.activation(t)
        scale = p.Sn * math.sqrt(2.0 * p.g) / p.A
        cols = np.column_stack(
            [
                q[:, 0] / p.A,
                q[:, 1] / p.A,
                mu["clog13"] * scale,
                mu["clog32"] * scale,
                mu["clog20"] * scale,
                leak["leak1"] * scale,
                leak["leak2"] * scale,
                leak["leak3"] * scale,
            ]
        )
        return [tuple(row) for row in cols.tolist()]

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
        """Simulate the levels in open loop.

        The start is the healthy steady state of the (clipped) first input,
        ``steady_state(u[0])``; faults active from ``t[0]`` act from the first
        sample on.  Each sample period :math:`1/f_s` is integrated with
        ``oversample`` steps of the classical fourth-order Runge-Kutta method,
        the inputs and fault activations held constant over the sample
        (zero-order hold); after every step the levels are clipped to
        ``[0, h_max]`` (overflow / empty tank).  ``x[k]`` is the state at
        ``t[k]``, so an input or fault at sample ``k`` first shows in ``x[k+1]``.

        Parameters
        ----------
        t : ndarray of shape (n,)
            Sample times ``k / fs``.
        fs : float
            Sampling rate in Hz.
        u : ndarray of shape (n, 2)
            Commanded pump flows in m^3/s (clipped to ``[0, q_max]`` when applied).
        faults : sequence of Fault
            Faults (class docstring); others are ignored.
        rng : numpy.random.Generator
            Unused: the plant has no randomness of its own.
        oversample : int
            Runge-Kutta steps per sample, >= 1.
        controller, reference, feedback
            Not supported: the three-tank system runs open loop only.

        Returns
        -------
        PlantRun
            ``y_true`` and ``x``: levels ``(n, 3)``; ``u``: a copy of the
            commanded flows; ``meta``: ``integrator`` ("rk4"), ``substeps``,
            ``x0`` and ``clipped_steps`` (RK4 steps at which a level was clipped).

        Raises
        ------
        ParameterError
            If ``controller`` is given, ``fs`` or ``oversample`` is invalid, or
            ``u[0]`` has no steady state inside the tanks.
        ShapeError
            If ``t`` is not 1-D or ``u`` does not have shape ``(len(t), 2)``.
        """
        if controller is not None:
            raise ParameterError(
                "ThreeTank has no closed-loop mode; controller must be None "
                f"(feedback_channel is None); found {type(controller).__name__}"
            )
        del rng, reference, feedback  # no own randomness, open loop only
        tv = _as_times(t)
        n = tv.shape[0]
        fs = check_positive("fs", fs)
        if isinstance(oversample, bool) or not isinstance(oversample, (int, np.integer)):
            raise TypeError(
                f"oversample must be an int; found {type(oversample).__name__} {oversample!r}"
            )
        if oversample < 1:
            raise ParameterError(f"oversample must be >= 1; found {oversample!r}")
        substeps = int(oversample)
        uv = as_signal("u", u, n, columns=2)
        _check_faults(faults)
        if n == 0:
            raise ShapeError("t must hold at least one sample; found shape (0,)")
        p = self.params
        try:
            x0 = self.steady_state(np.clip(uv[0], 0.0, p.q_max))
        except ParameterError as exc:
            raise ParameterError(f"u[0] gives no initial steady state: {exc}") from exc

        coeffs = self._coefficients(tv, uv, faults)
        dt = 1.0 / fs / substeps
        half = 0.5 * dt
        sixth = dt / 6.0
        h_max = p.h_max
        x = np.empty((n, 3))
        x[0] = x0
        h1, h2, h3 = (float(v) for v in x0)
        clipped = 0
        for k in range(n - 1):
            c = coeffs[k]
            for _ in range(substeps):
                k1 = _rhs(h1, h2, h3, c)
                k2 = _rhs(h1 + half * k1[0], h2 + half * k1[1], h3 + half * k1[2], c)
                k3 = _rhs(h1 + half * k2[0], h2 + half * k2[1], h3 + half * k2[2], c)
                k4 = _rhs(h1 + dt * k3[0], h2 + dt * k3[1], h3 + dt * k3[2], c)
                h1 += sixth * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
                h2 += sixth * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
                h3 += sixth * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
                if not (0.0 <= h1 <= h_max and 0.0 <= h2 <= h_max and 0.0 <= h3 <= h_max):
                    clipped += 1
                    h1 = min(max(h1, 0.0), h_max)
                    h2 = min(max(h2, 0.0), h_max)
                    h3 = min(max(h3, 0.0), h_max)
            x[k + 1] = (h1, h2, h3)
        return PlantRun(
            y_true=x.copy(),
            x=x,
            u=np.array(uv, dtype=float, copy=True),
            meta={
                "integrator": "rk4",
                "substeps": substeps,
                "x0": [float(v) for v in x0],
                "clipped_steps": clipped,
            },
        )

    def signature_frequencies(self, faults: Sequence[Fault], run: PlantRun) -> dict[str, float]:
        """Return ``{}``: no fault of this plant leaves a periodic signature.

        The levels respond to pump and pipe faults through first-order lags
        (time constants of tens of seconds); there is no vibration or ripple
        whose frequency would constrain the sampling rate.

        Parameters
        ----------
        faults : sequence of Fault
            Injected faults (unused).
        run : PlantRun
            The simulated run (unused).

        Returns
        -------
        dict
            Empty.
        """
        return {}

    def to_meta(self) -> dict[str, Any]:
        """Return the plant name and its parameters (JSON-serialisable)."""
        return {"plant": self.name, "params": dataclasses.asdict(self.params)}


def _as_vector(name: str, value: Any, size: int) -> NDArray[np.float64]:
    """Return ``value`` as a finite float vector of length ``size``."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != (size,):
        raise ShapeError(f"{name} must have shape ({size},); found {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} must be finite; found {arr.tolist()!r}")
    return arr


def _as_times(t: Any) -> NDArray[np.float64]:
    """Return ``t`` as a finite 1-D float array."""
    arr = np.asarray(t, dtype=float)
    if arr.ndim != 1:
        raise ShapeError(f"t must be 1-D of shape (n,); found shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError("t must be finite everywhere; found NaN or inf")
    return arr


def _check_faults(faults: Any) -> None:
    """Raise ``TypeError`` unless ``faults`` is a sequence of :class:`Fault`."""
    if isinstance(faults, (str, bytes)) or not isinstance(faults, Sequence):
        raise TypeError(f"faults must be a sequence of Fault; found {type(faults).__name__}")
    for i, fault in enumerate(faults):
        if not isinstance(fault, Fault):
            raise TypeError(f"faults[{i}] must be a Fault; found {type(fault).__name__}")
