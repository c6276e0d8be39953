r"""Scenario -> :class:`~fdi.data.record.Record`: faults, measurement noise at a target SNR.

The measurement chain of every channel, applied by :func:`simulate` to the
true quantities the plant returns, is (in this order)

1. hardware sensor faults that act on the sensed value: ``bias``, ``drift``, ``gain``;
2. white Gaussian measurement noise :math:`\sigma z_k` (eq. 10);
3. the remaining sensor faults on the reading: extra ``noise``, ``stuck``;
4. software faults of the sensor unit: ``spike``, then ``frozen`` and
   ``stale`` (the unit repeats an earlier reading), then ``dropout`` (NaN).

``y_clean`` is the same chain with :math:`\sigma = 0`.

Noise level (eq. 10, :math:`SNR_{dB} = 10 \log_{10}(P_{signal}/P_{noise})`):
:math:`P_{signal}` is the mean square of the channel's clean signal in the
*fault-free* run with the same arguments and seed (as MATLAB's ``awgn`` with
``"measured"``), so a run with and a run without a fault share their noise
samples exactly.  In closed loop the noisy speed is fed back, which changes
the clean signal a little; the noise level is then found by a fixed-point
iteration on the fault-free loop (at most 5 runs, relative change < 1e-3).
``snr_db`` must be finite and at least :data:`MIN_SNR_DB` (-20 dB: noise ten
times the signal's RMS); below that a record carries no usable information
and the noise amplitude grows without bound.

Memory budget: before allocating anything :func:`simulate` estimates the
bytes the request needs (:func:`estimate_bytes`: the sample times, inputs,
noise, clean and noisy readings, labels, the measurement chains, the paired
fault-free run and the plant's own working arrays, all proportional to
``round(duration * fs)``) and refuses a request above ``max_bytes``, by
default :data:`DEFAULT_MAX_BYTES` (2 GiB).  The default is a fixed number,
not a share of the free memory, so the same call succeeds or fails the same
way on every machine; pass ``max_bytes`` (or ``fdi simulate --max-memory``)
for longer records.
"""

from __future__ import annotations

import json
import math
import warnings
import zlib
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fdi import __version__
from fdi._validation import as_signal, check_choice, check_finite_number, check_positive
from fdi.data.record import Record
from fdi.exceptions import FaultSpecError, NyquistError, NyquistWarning, ParameterError
from fdi.faults import CHANNEL_KINDS, CLASS_NAMES, Fault
from fdi.plants.base import Controller, Plant, PlantRun

__all__ = ["DEFAULT_MAX_BYTES", "MIN_SNR_DB", "ChannelChain", "estimate_bytes", "simulate"]

_PRE_NOISE = ("bias", "drift", "gain")
_MAX_CALIBRATION_RUNS = 5
_GIB = float(2**30)

#: Memory budget of one :func:`simulate` call in bytes when ``max_bytes`` is not given.
DEFAULT_MAX_BYTES = 2 * 2**30
#: Lowest accepted ``snr_db``: noise with ten times the RMS of the signal.
MIN_SNR_DB = -20.0

ProfileArg = float | NDArray[np.float64] | Callable[[NDArray[np.float64]], Any] | None


def _fault_rng(seed: int, fault: Fault) -> np.random.Generator:
    """Return a stream per fault, fixed by the seed and the fault's spec (not its position)."""
    key = zlib.crc32(json.dumps(fault.to_dict(), sort_keys=True).encode())
    return np.random.default_rng([seed, 3, key])


class ChannelChain:
    """The measurement chain of one sensor channel: its sensor faults on the clean signal.

    Built once per run from the channel's faults, the channel's rated value
    (fault magnitudes are fractions of it), the sample times, the sampling
    rate and the run seed (each fault draws from its own seeded stream).
    ``apply`` takes the chain over a block of samples and carries the hold
    state (stuck and frozen values) from one block to the next, so the
    closed loop (:func:`fdi.reconfiguration.simulate_closed_loop`) applies it
    sample by sample with the same result as :func:`simulate` on the whole run.
    """

    def __init__(
        self, faults: Sequence[Fault], rated: float, t: NDArray[np.float64], fs: float, seed: int
    ) -> None:
        n = t.size
        self.pre: list[tuple[str, float, NDArray[np.float64]]] = []
        self.post: list[tuple[str, Any, NDArray[np.float64]]] = []
        self.spike = np.zeros(n)
        self.hold = np.zeros(n, dtype=bool)
        self.drop = np.zeros(n, dtype=bool)
        self.stuck: list[tuple[NDArray[np.bool_], float | None]] = []
        for f in faults:
            act = f.activation(t)
            on = act > 0
            m = f.value
            rng = _fault_rng(seed, f)
            if f.kind == "sensor" and f.mode in _PRE_NOISE:
                if f.mode == "bias":
                    self.pre.append(("add", 0.0, m * rated * act))
                elif f.mode == "drift":
                    # Drift rate m (fraction of rated per second) integrated over the activation.
                    ramp = np.cumsum(act) / fs
                    self.pre.append(("add", 0.0, np.where(on, m * rated * ramp, 0.0)))
                else:
                    self.pre.append(("mul", 0.0, 1.0 + m * act))
            elif f.kind == "sensor" and f.mode == "noise":
                self.post.append(("add", None, m * rated * act * rng.standard_normal(n)))
            elif f.kind == "sensor" and f.mode == "stuck":
                self.stuck.append((on, None if f.magnitude is None else m * rated))
            elif f.mode == "spike":
                rate = 0.02 if f.rate is None else f.rate
                hit = on & (rng.random(n) < rate)
                self.spike += np.where(hit, m * rated * rng.choice([-1.0, 1.0], n), 0.0)
            elif f.mode == "frozen":
                self.hold |= on
            elif f.mode == "stale":
                self.hold |= on & (rng.random(n) < m)
            elif f.mode == "dropout":
                self.drop |= on & (rng.random(n) < m)
        for on, value in self.stuck:
            if value is None:
                self.hold |= on
        self.trivial = not (
            self.pre
            or self.post
            or self.stuck
            or self.hold.any()
            or self.drop.any()
            or self.spike.any()
        )
        self.reset()

    def reset(self) -> None:
        """Forget the held values: the next block starts the run afresh."""
        self.prev_clean = math.nan
        self.prev_noisy = math.nan

    def apply(
        self, values: NDArray[np.float64], noise: NDArray[np.float64], k0: int
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Return the clean and noisy readings of the samples ``k0 .. k0 + len(values) - 1``.

        Parameters
        ----------
        values : ndarray of shape (n,)
            The channel's true values of the block.
        noise : ndarray of shape (n,)
            The block's measurement noise.
        k0 : int
            Index of the block's first sample in the run.

        Returns
        -------
        tuple of ndarray
            The faulted readings without and with the noise.
        """
        m = values.shape[0]
        sl = slice(k0, k0 + m)
        v = values.astype(float, copy=True)
        for op, _, arr in self.pre:
            v = v + arr[sl] if op == "add" else v * arr[sl]
        out = []
        for sigma_noise, prev_attr in ((np.zeros(m), "prev_clean"), (noise, "prev_noisy")):
            w = v + sigma_noise
            for _, _, arr in self.post:
                w = w + arr[sl]
            for on, value in self.stuck:
                if value is not None:
                    w = np.where(on[sl], value, w)
            w = w + self.spike[sl]
            hold = self.hold[sl].copy()
            prev = getattr(self, prev_attr)
            if k0 == 0 and m:
                hold[0] = False  # nothing to repeat before the first sample
            if hold.any():
                src = np.maximum.accumulate(np.where(hold, -1, np.arange(m)))
                w = np.where(src < 0, prev, w[np.maximum(src, 0)])
            if m:
                setattr(self, prev_attr, float(w[-1]))
            w = np.where(self.drop[sl], np.nan, w)
            out.append(w)
        return out[0], out[1]


def _check_faults(plant: Plant, faults: Sequence[Fault], t_last: float) -> tuple[Fault, ...]:
    if isinstance(faults, Fault):
        faults = (faults,)
    faults = tuple(faults)
    for f in faults:
        if not isinstance(f, Fault):
            raise TypeError(f"faults must be a sequence of Fault; found {type(f).__name__}")
        if f.kind in CHANNEL_KINDS:
            if f.target not in plant.channels:
                raise FaultSpecError(
                    f"Unknown target {f.target!r} for fault kind {f.kind!r} on {plant.name}; "
                    f"expected one of its channels {', '.join(plant.channels)}"
                )
        else:
            valid = plant.fault_targets.get(f.kind, ())
            if not valid:
                raise FaultSpecError(
                    f"{plant.name} has no faults of kind {f.kind!r}; found target {f.target!r}"
                )
            if f.target not in valid:
                raise FaultSpecError(
                    f"{plant.name} does not support fault kind {f.kind!r} on target "
                    f"{f.target!r}; expected one of {', '.join(valid)}"
                )
        # The onset must hit a sample, or the fault would be listed but never act.
        if f.onset > t_last * (1 + 1e-12):
            raise FaultSpecError(
                f"fault onset must lie inside the record [0, {t_last:g}] s (the last sample); "
                f"found {f.onset:g} s for {f.kind}/{f.target}"
            )
    return faults


def _profile(name: str, value: ProfileArg, t: NDArray[np.float64]) -> NDArray[np.float64] | None:
    if value is None:
        return None
    if callable(value):
        value = value(t)
    return as_signal(name, value, t.size)


def estimate_bytes(
    plant: Plant,
    *,
    duration: float,
    fs: float,
    faults: Sequence[Fault] = (),
    oversample: int = 8,
) -> int:
    """Estimate the peak memory in bytes of a :func:`simulate` call, without allocating.

    Parameters
    ----------
    plant : Plant
        The plant; its :meth:`~fdi.plants.base.Plant.memory_per_sample` gives
        the working set of one run.
    duration, fs : float
        As for :func:`simulate`; the estimate is proportional to
        ``round(duration * fs)``.
    faults : sequence of Fault
        Each fault adds its activation, its plant or chain arrays and their
        temporaries.
    oversample : int
        Internal steps per sample of the plant.

    Returns
    -------
    int
        Bytes: per sample, the times, the inputs (profile and recorded), the
        noise, clean and noisy readings, labels and multi-labels, the
        per-channel chain masks, two plant results (the fault-free run that
        sets the noise level and the faulty run) and the plant's working set.
    """
    n = float(duration) * float(fs)
    m, p, s = len(plant.inputs), len(plant.channels), len(plant.states)
    n_faults = 1 if isinstance(faults, Fault) else len(tuple(faults))
    per_sample = (
        8 * (1 + 2 * m + 4 * p + 2 * (p + s + m) + 1 + 6 * n_faults)  # float64 arrays
        + 2 * p  # hold and dropout masks
        + len(CLASS_NAMES)  # multi-labels
        + int(plant.memory_per_sample(oversample))
    )
    return math.ceil(n * per_sample)


def _check_budget(
    plant: Plant,
    duration: float,
    fs: float,
    faults: Sequence[Fault],
    oversample: int,
    max_bytes: float | None,
) -> None:
    if max_bytes is None:
        budget = float(DEFAULT_MAX_BYTES)
    else:
        if isinstance(max_bytes, bool) or not isinstance(
            max_bytes, (int, float, np.integer, np.floating)
        ):
            raise TypeError(
                f"max_bytes must be a number of bytes or None; found "
                f"{type(max_bytes).__name__} {max_bytes!r}"
            )
        budget = float(max_bytes)
        if math.isnan(budget) or budget <= 0:
            raise ParameterError(f"max_bytes must be > 0 (inf: no limit); found {budget!r}")
    need = estimate_bytes(plant, duration=duration, fs=fs, faults=faults, oversample=oversample)
    if need > budget:
        raise ParameterError(
            f"duration * fs = {duration:g} s * {fs:g} Hz = {duration * fs:.4g} samples needs "
            f"about {need / _GIB:.3g} GiB, above the memory budget of {budget / _GIB:.3g} GiB; "
            "shorten duration, lower fs or raise max_bytes (fdi simulate --max-memory)"
        )


def simulate(
    plant: Plant,
    *,
    duration: float,
    fs: float,
    faults: Sequence[Fault] = (),
    snr_db: float | None = None,
    controller: Controller | None = None,
    setpoint: ProfileArg = None,
    command: ProfileArg = None,
    load: ProfileArg = None,
    seed: int = 0,
    oversample: int = 8,
    nyquist: str = "raise",
    max_bytes: float | None = None,
) -> Record:
    r"""Simulate one scenario and return its :class:`~fdi.data.record.Record`.

    Parameters
    ----------
    plant : Plant
        The plant, e.g. :class:`~fdi.plants.dc_motor.DCMotor`.
    duration : float
        Length of the record in seconds (> 0); ``round(duration * fs)`` samples.
    fs : float
        Sampling rate in Hz (> 0).  Inputs are held constant over each sample.
    faults : sequence of Fault
        Faults to inject; several may be active at once.
    snr_db : float, optional
        Signal-to-noise ratio of the white Gaussian measurement noise of every
        channel, in dB (eq. 10), finite and >= :data:`MIN_SNR_DB`.  ``None``:
        no measurement noise.
    controller : Controller, optional
        Closed-loop operation: the controller sees the plant's measured
        feedback channel (the DC motor's ``speed``, noise and sensor faults
        included) and sets the first input.  ``fdi.control.speed_controller(motor, fs)``
        gives a tuned PI.
    setpoint : float, array of shape (n,) or callable, optional
        Reference of the closed loop; defaults to the plant's random setpoint
        profile drawn from ``seed``.
    command : float, array of shape (n,) or callable, optional
        Open-loop command of the first input (the DC motor's voltage);
        defaults to the plant's persistently exciting random profile.
    load : float, array of shape (n,) or callable, optional
        Nominal load-torque profile (plants with a ``load`` input); defaults
        to the plant's random profile.  A ``mechanical/load`` fault adds to
        the true load, not to this recorded input.
    seed : int
        Fixes the operating profile, the plant's own randomness and the
        measurement noise.  Faults draw from their own streams, so a run
        with a fault and one without share everything else (paired runs).
    oversample : int
        Internal steps per sample for the nonlinear parts (1-12).
    nyquist : {"raise", "warn", "ignore"}
        What to do when ``fs`` violates eq. (11), :math:`f_s \ge 2 f_{max}`,
        for a deterministic signature of the run (e.g. a bearing harmonic).
    max_bytes : float, optional
        Memory budget in bytes; a request whose :func:`estimate_bytes` exceeds
        it is refused before anything is allocated.  Default
        :data:`DEFAULT_MAX_BYTES` (2 GiB); ``math.inf`` disables the check.

    Returns
    -------
    Record
        ``meta`` holds the seed, SNR, noise standard deviations, loop mode
        and the plant's parameters.

    Raises
    ------
    ParameterError
        For an invalid argument, among them ``snr_db`` below
        :data:`MIN_SNR_DB` or not finite, and a ``duration * fs`` whose
        estimated memory exceeds ``max_bytes`` (the message gives the
        estimate and the budget in GiB).
    """
    if not isinstance(plant, Plant):
        raise TypeError(f"plant must be a fdi.plants.Plant; found {type(plant).__name__}")
    duration = check_positive("duration", duration)
    fs = check_positive("fs", fs)
    if not math.isfinite(duration * fs):
        raise ParameterError(f"duration * fs must be finite; found {duration:g} s at {fs:g} Hz")
    if duration * fs < 1.5:  # round(duration * fs) < 2
        raise ParameterError(
            f"duration * fs must give at least 2 samples; found {duration:g} s at {fs:g} Hz"
        )
    if snr_db is not None:
        snr_db = check_finite_number("snr_db", snr_db)
        if snr_db < MIN_SNR_DB:
            raise ParameterError(
                f"snr_db must be >= {MIN_SNR_DB:g} dB (noise at most ten times the signal's "
                f"RMS); found {snr_db:g}"
            )
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"seed must be a non-negative int; found {seed!r}")
    seed = int(seed)
    if (
        isinstance(oversample, bool)
        or not isinstance(oversample, int)
        or not 1 <= oversample <= 12
    ):
        raise ParameterError(f"oversample must be an int in [1, 12]; found {oversample!r}")
    check_choice("nyquist", nyquist, ("raise", "warn", "ignore"))
    n = round(duration * fs)
    faults = _check_faults(plant, faults, (n - 1) / fs)
    _check_budget(plant, duration, fs, faults, oversample, max_bytes)

    t = np.arange(n) / fs
    profile_rng, plant_seed, noise_rng = (
        np.random.default_rng([seed, 0]),
        [seed, 1],
        np.random.default_rng([seed, 2]),
    )
    u = plant.default_inputs(t, profile_rng)
    reference: NDArray[np.float64] | None = None
    if controller is not None:
        if plant.feedback_channel is None:
            raise ParameterError(f"{plant.name} has no closed-loop mode; pass controller=None")
        if not (hasattr(controller, "update") and hasattr(controller, "reset")):
            raise TypeError(
                f"controller must have reset() and update(r, y); found {type(controller).__name__}"
            )
        default_ref = getattr(plant, "default_reference", None)
        ref = _profile("setpoint", setpoint, t)
        if ref is None:
            if default_ref is None:
                raise ParameterError(f"{plant.name} has no default setpoint; pass setpoint=")
            ref = default_ref(t, profile_rng)
        reference = ref
        if command is not None:
            raise ParameterError(
                "command is the open-loop input and excludes a controller; found both "
                "(pass setpoint= for the closed loop)"
            )
    elif setpoint is not None:
        raise ParameterError(
            "setpoint needs a controller; found controller=None (for open loop pass command=)"
        )
    cmd = _profile("command", command, t)
    if cmd is not None:
        u[:, 0] = cmd
    ld = _profile("load", load, t)
    if ld is not None:
        if "load" not in plant.inputs:
            raise ParameterError(f"{plant.name} has no load input; found load={load!r}")
        u[:, plant.inputs.index("load")] = ld

    p = len(plant.channels)
    z = noise_rng.standard_normal((n, p))
    rated = plant.rated
    plant_faults = [f for f in faults if f.kind not in CHANNEL_KINDS]
    chains = [
        ChannelChain(
            [f for f in faults if f.kind in CHANNEL_KINDS and f.target == ch],
            rated[ch],
            t,
            fs,
            seed,
        )
        for ch in plant.channels
    ]
    fb = None if controller is None else plant.channels.index(str(plant.feedback_channel))

    def run(run_faults: Sequence[Fault], sigma: NDArray[np.float64], use_chains: bool) -> PlantRun:
        feedback = None
        if fb is not None:
            chain = chains[fb]
            s = float(sigma[fb])
            zf = z[:, fb]
            if chain.trivial or not use_chains:

                def feedback(k: int, value: float) -> float:
                    return value + s * float(zf[k])

                # Plants may run this additive-noise feedback in a compiled loop.
                feedback.additive_noise = s * zf  # type: ignore[attr-defined]
            else:
                chain.reset()

                def feedback(k: int, value: float) -> float:
                    return float(chain.apply(np.array([value]), s * zf[k : k + 1], k)[1][0])

        return plant.run(
            t=t,
            fs=fs,
            u=u,
            faults=run_faults,
            rng=np.random.default_rng(plant_seed),
            oversample=oversample,
            controller=controller,
            reference=reference,
            feedback=feedback,
        )

    sigma = np.zeros(p)
    healthy: PlantRun | None = None
    if snr_db is not None:
        scale = 10.0 ** (-snr_db / 20.0)
        for _ in range(_MAX_CALIBRATION_RUNS if controller is not None else 1):
            healthy = run((), sigma, use_chains=False)
            new = scale * np.sqrt(np.mean(healthy.y_true**2, axis=0))
            converged = np.all(np.abs(new - sigma) <= 1e-3 * np.maximum(new, 1e-300))
            sigma = new
            if controller is None or converged:
                break
    if faults or healthy is None or controller is not None:
        result = run(plant_faults, sigma, use_chains=True)
    else:
        result = healthy

    y_clean = np.empty((n, p))
    y = np.empty((n, p))
    for c, chain in enumerate(chains):
        chain.reset()
        y_clean[:, c], y[:, c] = chain.apply(result.y_true[:, c], sigma[c] * z[:, c], 0)

    n_classes = len(CLASS_NAMES)
    multilabels = np.zeros((n, n_classes), dtype=bool)
    labels = np.zeros(n, dtype=np.int64)
    for f in sorted(faults, key=lambda f: f.onset, reverse=True):
        on = f.activation(t) > 0
        multilabels[on, f.fault_class] = True
        labels[on] = f.fault_class  # earliest onset written last, so it wins
    multilabels[:, 0] = ~multilabels[:, 1:].any(axis=1)

    freqs = plant.signature_frequencies(faults, result)
    over = {k: v for k, v in freqs.items() if v > fs / 2.0}
    if over and nyquist != "ignore":
        msg = (
            f"fs = {fs:g} Hz violates eq. (11) fs >= 2 f_max for "
            + ", ".join(f"{k} at {v:.1f} Hz" for k, v in over.items())
            + f"; use fs >= {2.0 * max(over.values()):.0f} Hz"
        )
        if nyquist == "raise":
            raise NyquistError(msg)
        warnings.warn(msg, NyquistWarning, stacklevel=2)

    meta: dict[str, Any] = {
        **plant.to_meta(),
        **result.meta,
        "seed": seed,
        "snr_db": snr_db,
        "noise_std": sigma.tolist(),
        "loop": "open" if controller is None else "closed",
        "controller": None if controller is None else repr(controller),
        "duration": duration,
        "state_names": list(plant.states),
        "units": dict(getattr(plant, "units", {})),
        "signature_hz": freqs,
        "fdi_version": __version__,
    }
    return Record(
        t=t,
        u=result.u,
        y=y,
        y_clean=y_clean,
        labels=labels,
        fs=fs,
        channels=tuple(plant.channels),
        inputs=tuple(plant.inputs),
        faults=faults,
        meta=meta,
        multilabels=multilabels,
        x=result.x,
        reference=reference,
    )
