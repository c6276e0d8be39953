r"""The DC motor's paired run and nuisance model, for :mod:`fdi.detectability`.

**Paired run.**  The fault-free twin of a record is simulated with the same
motor, seed (so the same vibration phase, broadband vibration and initial
state), nominal load profile and *command*: the record's commanded voltage
is replayed in open loop.  In open loop that is the ordinary healthy run; in
closed loop it is the healthy motor's response to the command the controller
actually sent.  The command is a known input to every method, so a fault's
signature is what the fault changes *given the command*: an actuator loss
under speed control shows as the speed the commanded voltage should have
produced, which is how a method that relates the command to the response sees
it.

**Unpredictable variance per channel** (``noise_var``): the measurement noise
of the record (``meta["noise_std"]``) and, on the vibration channel, the
broadband vibration, :math:`c\,(\sigma_{bb} (0.2 + |\omega/\omega_r|))^2`, with
:math:`c` the variance gain of the anti-alias decimation filter.  The
broadband realisation is shared by the paired runs, so a friction fault's
growth of it counts as signature (within a factor 2 of the divergence of the
variance change it really is).

**Nuisances** (what no method can know, each with the range the data set
draws it from):

``load before onset``, ``load after onset``
    The load torque is not measured and is drawn in ``[0, load_max]`` rated
    torque.  Its effect per unit (one rated torque) on current and speed is
    the response of the linear ZOH model (:meth:`DCMotor.state_space`) to a
    load offset held before the fault's onset and to a load step at the
    onset (a nominal load step may coincide with the onset); each
    coefficient is bounded so that the load stays inside the drawn range
    given the paired run's nominal load in that window.
``initial temperature``
    The winding's initial temperature is drawn in the preset's range; an
    offset :math:`\delta T_0` decays as :math:`e^{-t/(R_{th} C_{th})}` on the
    temperature channel.
``vibration phase``
    The rotor's initial angle is uniform: the effect of a phase change is
    the quadrature of the imbalance vibration, fitted on the paired run
    (``a \rho^2 \sin\theta + b \rho^2 \cos\theta``, :math:`\rho` the relative
    speed), unbounded.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
import scipy.signal
from numpy.typing import NDArray

from fdi.data.record import Record
from fdi.detectability import Nuisance, window_detectability
from fdi.simulate import simulate

__all__ = ["motor_detectability", "motor_nuisances", "motor_paired_run"]


@functools.lru_cache(maxsize=4)
def _decimation_gain(q: int) -> float:
    """Variance gain of ``scipy.signal.decimate(x, q, n=8, ftype='iir')`` for white ``x``."""
    if q <= 1:
        return 1.0
    b, a = scipy.signal.cheby1(8, 0.05, 0.8 / q)
    h = scipy.signal.lfilter(b, a, np.r_[1.0, np.zeros(4000)])
    return float(np.sum(h**2))


def motor_paired_run(motor: Any, record: Record, *, duration: float, fs: float) -> Record:
    """Simulate the fault-free twin of ``record`` with its command replayed in open loop.

    Parameters
    ----------
    motor : DCMotor
        The record's motor (same parameters and initial temperature).
    record : Record
        The faulty record (``u`` holds its command and nominal load).
    duration, fs : float
        The record's length in seconds and sampling rate.
    """
    return simulate(
        motor,
        duration=duration,
        fs=fs,
        faults=(),
        snr_db=None,
        command=record.u[:, 0],
        load=record.u[:, 1],
        seed=int(record.meta["seed"]),
    )


def motor_nuisances(
    motor: Any,
    faulty: Record,
    twin: Record,
    starts: NDArray[np.int64],
    length: int,
    *,
    load_max: float,
    temperature: tuple[float, float],
) -> tuple[NDArray[np.float64], list[Nuisance]]:
    """Return ``(noise_var, nuisances)`` of the module docstring for one paired run.

    Parameters
    ----------
    motor : DCMotor
        The record's motor.
    faulty, twin : Record
        The faulty record and its paired run (:func:`motor_paired_run`).
    starts, length
        The windows.
    load_max : float
        Upper end of the nominal load range, in rated torque.
    temperature : (float, float)
        Range of the initial winding temperature, °C.
    """
    p = motor.params
    n, ch = faulty.n_samples, faulty.channels
    fs = faulty.fs
    ic, iw = ch.index("current"), ch.index("speed")
    it, iv = ch.index("temperature"), ch.index("vibration")
    var = np.tile(np.asarray(faulty.meta["noise_std"], dtype=float) ** 2, (n, 1))
    assert twin.x is not None
    speed, angle = twin.x[:, 1], twin.x[:, 3]
    rho = speed / p.w_rated
    q = int(twin.meta.get("oversample", 8))
    var[:, iv] += _decimation_gain(q) * (p.vib_broadband * (0.2 + np.abs(rho))) ** 2

    onset = min(f.onset for f in faulty.faults)
    k0 = min(n, math.ceil(onset * fs - 1e-9))
    # Load: responses of the ZOH model to one rated torque before / from the onset.
    sysd = motor.state_space(fs)
    Ad, Bd = np.asarray(sysd.A), np.asarray(sysd.B)[:, 1]
    # Step response from the onset (x_{k+1} = Ad x_k + Bd l_k, l_k = 1 for k >= k0);
    # a load held before the onset only is the steady state minus that step.
    post = np.zeros((n, 2))
    if k0 < n:
        step = np.ones(n - k0) * p.T_rated
        for j in range(2):
            num, den = scipy.signal.ss2tf(Ad, Bd[:, None], np.eye(2)[j : j + 1], [[0.0]])
            post[k0:, j] = scipy.signal.lfilter(num[0], den, step)
    steady = np.asarray(motor.steady_state(0.0, p.T_rated), dtype=float)
    pre = steady[None, :] - post
    e_pre = np.zeros((n, len(ch)))
    e_post = np.zeros((n, len(ch)))
    e_pre[:, [ic, iw]] = pre
    e_post[:, [ic, iw]] = post
    ends = starts + length - 1
    nominal = twin.u[:, 1] / p.T_rated
    l_pre = nominal[np.minimum(ends, max(k0 - 1, 0))]
    l_post = nominal[ends]
    # A nominal load outside [0, load_max] (a shifted profile) is itself admissible.
    nuis = [
        Nuisance(
            "load before onset",
            e_pre,
            np.minimum(0.0, -l_pre),
            np.maximum(0.0, load_max - l_pre),
        ),
        Nuisance(
            "load after onset",
            e_post,
            np.minimum(0.0, -l_post),
            np.maximum(0.0, load_max - l_post),
        ),
    ]
    # Initial winding temperature.
    tau = p.R_th * p.C_th
    e_t = np.zeros((n, len(ch)))
    e_t[:, it] = np.exp(-twin.t / tau)
    t0 = float(twin.x[0, 2])
    nuis.append(
        Nuisance(
            "initial temperature",
            e_t,
            min(0.0, temperature[0] - t0),
            max(0.0, temperature[1] - t0),
        )
    )
    # Vibration phase: quadrature of the imbalance component fitted on the twin.
    basis = np.column_stack([rho**2 * np.sin(angle), rho**2 * np.cos(angle)])
    vib = twin.y_clean[:, iv]
    if np.any(rho != 0) and np.all(np.isfinite(vib)):
        coef, *_ = np.linalg.lstsq(basis, vib, rcond=None)
        e_v = np.zeros((n, len(ch)))
        e_v[:, iv] = coef[0] * basis[:, 1] - coef[1] * basis[:, 0]
        nuis.append(Nuisance("vibration phase", e_v))
    return var, nuis


def motor_detectability(
    motor: Any,
    faulty: Record,
    twin: Record | None,
    starts: NDArray[np.int64],
    length: int,
    *,
    load_max: float,
    temperature: tuple[float, float],
) -> NDArray[np.float64]:
    """Index of every window of a DC-motor record (:func:`fdi.detectability.window_detectability`).

    The noise variances and nuisances are those of the module docstring; a
    record without faults gives zeros and needs no twin.
    """
    if not faulty.faults:
        return np.zeros(len(starts))
    if twin is None:
        return window_detectability(faulty, None, starts=starts, length=length)
    var, nuis = motor_nuisances(
        motor, faulty, twin, starts, length, load_max=load_max, temperature=temperature
    )
    return window_detectability(
        faulty, twin, starts=starts, length=length, noise_var=var, nuisances=nuis
    )
