# Over 700 lines: one data-set family; scenario draws, simulation and windows share the presets.
"""Labelled data-set presets, split **by record** (scenario and seed), never by window.

``paper``
    The paper's regime, where the fault is in what the methods see: Table 3's
    four classes (0 healthy, 1 actuator, 2 sensor, 3 mechanical); 240
    records of 1.5 s at 2 kHz (60 per class), half in open loop and half
    under the PI speed loop, cut into 100 ms windows (the window that
    straddles an onset is kept, labelled by its last sample), 55/15/30 by
    record within each class (72 test records), SNR 30 dB by default.  Every
    mode's magnitudes start where its windows after the onset lie at least
    10x above the detection limit (:data:`PAPER_RANGES`); sensor faults are
    drawn on the channels where they are observable.
``paper-small``
    The same regime with 10 records per class (quick runs).
``limit``
    The hard regime: 60 records (12 healthy, 16 per fault class, 70/15/15)
    with faults from :data:`FAULT_RANGES`, which reach down to and below the
    detection limit, on all five sensor channels.  ``make_dataset("limit", severity=m)``
    rescales every fault to ``m`` times the limit (the severity sweep).
``extended``
    Six classes (adds 4 electrical and 5 software), 82 records of 2 s (12
    healthy, 14 per fault class), more modes, incipient and intermittent
    profiles, concurrent faults (a quarter of the faulty records get a
    second fault of another class; multi-label targets in ``Split.Y``) and a
    wider operating range.

Operating points vary inside every class: random voltage commands or speed
setpoints, random load steps (the load is not measured), random initial
winding temperature, so that no class can be told from the condition alone.
Fault sizes are drawn log-uniformly (random sign where a sign makes sense).

Every window carries its detectability index (:attr:`Split.detectability`,
:mod:`fdi.detectability`), computed from the record's paired fault-free run
with the nuisances of :mod:`fdi.datasets.motor_nuisance` projected out; the
index is for scoring and is never given to a method.

``condition="shifted"`` generates the *test* records with a motor whose R,
L, J, b and torque constant are each perturbed by a factor in [0.9, 1.1] and
with a load profile unseen in training (random ramps plus a sinusoid instead
of steps); training and validation records stay nominal.
"""

from __future__ import annotations

import dataclasses
import json
import math
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fdi._validation import check_choice, check_finite_number
from fdi.control import speed_controller
from fdi.data.dataset import Dataset, Scenario, stack_split
from fdi.data.record import Record
from fdi.data.windows import window_record
from fdi.datasets.motor_nuisance import motor_detectability, motor_paired_run
from fdi.datasets.spec import DatasetSpec
from fdi.exceptions import ParameterError
from fdi.faults import CLASS_NAMES, MAGNITUDE_RANGES, Fault
from fdi.plants.dc_motor import DCMotor, DCMotorParams
from fdi.profiles import random_ramps, random_steps, sine
from fdi.simulate import simulate

__all__ = [
    "FAULT_RANGES",
    "PAPER_RANGES",
    "PRESETS",
    "SEVERITY_MULTIPLES",
    "example_records",
    "healthy_twin",
    "make_dataset",
    "motor_datasets",
]

#: Log-uniform magnitude ranges ``(low, high, signed)`` per (kind, target, mode)
#: of the ``limit`` and ``extended`` presets, reaching down to the detection
#: limit.  ``target="*"`` means a channel drawn uniformly from the five
#: measured ones.
FAULT_RANGES: dict[tuple[str, str, str], tuple[float, float, bool]] = {
    ("actuator", "drive", "loss"): (0.03, 0.30, False),
    ("actuator", "drive", "bias"): (0.01, 0.10, True),
    ("actuator", "drive", "stuck"): (0.0, 0.0, False),  # stuck at the command at onset
    ("sensor", "*", "bias"): (0.005, 0.10, True),
    ("sensor", "*", "gain"): (0.01, 0.20, True),
    ("sensor", "*", "drift"): (0.005, 0.10, True),  # per second
    ("sensor", "*", "stuck"): (0.0, 0.0, False),  # stuck at the last reading
    ("sensor", "*", "noise"): (0.005, 0.10, False),
    ("mechanical", "friction", "increase"): (0.20, 2.00, False),
    ("mechanical", "load", "step"): (0.05, 0.40, False),
    ("mechanical", "bearing", "wear"): (0.10, 1.00, False),
    ("electrical", "supply", "sag"): (0.05, 0.30, False),
    ("electrical", "supply", "swell"): (0.05, 0.20, False),
    ("electrical", "supply", "ripple"): (0.02, 0.20, False),
    ("electrical", "winding", "resistance"): (0.10, 1.00, False),
    ("software", "*", "frozen"): (0.0, 0.0, False),
    ("software", "*", "dropout"): (0.02, 0.30, False),  # per-sample probability
    ("software", "*", "spike"): (0.05, 0.50, True),
    ("software", "*", "stale"): (0.10, 0.50, False),  # per-sample probability
}


#: Ranges of the ``paper`` preset (the paper's regime: the fault is in what the
#: methods see), found with ``python benchmarks/fault_ranges.py --preset paper
#: --seeds 100 101`` (design seeds, apart from the benchmark's 0-2): each range
#: starts where the lowest decile of the mode's windows wholly after the onset
#: lies at least 10x above the detection limit (:mod:`fdi.detectability`).
#: Sensor faults are drawn on the voltage, speed and vibration channels: an
#: offset or gain of the current reading looks like another load inside the
#: unmeasured 0-0.3 rated-torque range (its median window sat at 2.7x the limit
#: for a 5-14 % bias, 0.01x for a gain), and one of the temperature reading like
#: another initial temperature.  Vibration-sensor faults need larger relative
#: sizes than the others because the broadband vibration masks them.  Friction
#: increases of 200-600 % show mainly through the broadband vibration they add;
#: a load step of 0.45-0.9 rated torque exceeds the nominal load range.
PAPER_RANGES: tuple[tuple[tuple[str, str, str], tuple[float, float, bool]], ...] = (
    (("actuator", "drive", "loss"), (0.10, 0.40, False)),  # lowest window 55x
    (("actuator", "drive", "bias"), (0.03, 0.10, True)),  # 125x
    (("sensor", "*", "bias"), (0.03, 0.15, True)),  # voltage 35x, speed 48x
    (("sensor", "vibration", "bias"), (0.08, 0.25, True)),
    (("sensor", "*", "gain"), (0.05, 0.25, True)),  # speed 29x, voltage 112x
    (("sensor", "vibration", "gain"), (0.60, 0.90, True)),
    (("sensor", "*", "drift"), (0.40, 0.80, True)),  # per second
    (("sensor", "vibration", "drift"), (0.75, 1.00, True)),
    (("mechanical", "friction", "increase"), (2.00, 6.00, False)),
    (("mechanical", "load", "step"), (0.45, 0.90, False)),  # 9000x
    (("mechanical", "bearing", "wear"), (0.30, 1.00, False)),  # 74x
)


@dataclass(frozen=True)
class _PresetSpec:
    classes: tuple[int, ...]
    records_per_class: dict[int, int]
    modes: dict[
        int, tuple[tuple[str, str, str, float], ...]
    ]  # class -> (kind, target, mode, weight)
    duration: float
    onset: tuple[float, float]
    fs: float = 2000.0
    window: float = 0.1
    stride: float = 0.1
    snr_db: float = 30.0
    volt_range: tuple[float, float] = (0.2, 0.9)  # fraction of rated voltage (open loop)
    speed_range: tuple[float, float] = (0.2, 0.9)  # fraction of rated speed (closed loop)
    load_max: float = 0.3  # fraction of rated torque
    temperature: tuple[float, float] = (25.0, 70.0)
    profiles: tuple[tuple[str, float], ...] = (("abrupt", 1.0),)
    concurrent: float = 0.0
    split: tuple[float, float, float] = (0.70, 0.15, 0.15)
    ranges: tuple[tuple[tuple[str, str, str], tuple[float, float, bool]], ...] = ()
    sensor_channels: tuple[str, ...] = ("current", "voltage", "speed", "temperature", "vibration")

    def fault_range(self, kind: str, target: str, mode: str) -> tuple[float, float, bool]:
        """Magnitude range of a mode: the preset's own, else :data:`FAULT_RANGES`."""
        own = dict(self.ranges)
        for key in ((kind, target, mode), (kind, "*", mode)):
            if key in own:
                return own[key]
        return FAULT_RANGES[(kind, "*" if kind in ("sensor", "software") else target, mode)]


_LIMIT = _PresetSpec(
    classes=(0, 1, 2, 3),
    records_per_class={0: 12, 1: 16, 2: 16, 3: 16},
    modes={
        1: (("actuator", "drive", "loss", 0.6), ("actuator", "drive", "bias", 0.4)),
        2: (
            ("sensor", "*", "bias", 0.5),
            ("sensor", "*", "gain", 0.25),
            ("sensor", "*", "drift", 0.25),
        ),
        3: (
            ("mechanical", "friction", "increase", 1.0),
            ("mechanical", "load", "step", 1.0),
            ("mechanical", "bearing", "wear", 1.0),
        ),
    },
    duration=1.5,
    onset=(0.25, 0.45),
)

_PAPER = dataclasses.replace(
    _LIMIT,
    records_per_class={0: 60, 1: 60, 2: 60, 3: 60},
    split=(0.55, 0.15, 0.30),
    sensor_channels=("voltage", "speed", "vibration"),
    ranges=PAPER_RANGES,
)

_EXTENDED = _PresetSpec(
    classes=(0, 1, 2, 3, 4, 5),
    records_per_class={0: 12, 1: 14, 2: 14, 3: 14, 4: 14, 5: 14},
    modes={
        1: (
            ("actuator", "drive", "loss", 0.5),
            ("actuator", "drive", "bias", 0.3),
            ("actuator", "drive", "stuck", 0.2),
        ),
        2: (
            ("sensor", "*", "bias", 0.3),
            ("sensor", "*", "gain", 0.2),
            ("sensor", "*", "drift", 0.2),
            ("sensor", "*", "stuck", 0.15),
            ("sensor", "*", "noise", 0.15),
        ),
        3: (
            ("mechanical", "friction", "increase", 1.0),
            ("mechanical", "load", "step", 1.0),
            ("mechanical", "bearing", "wear", 1.0),
        ),
        4: (
            ("electrical", "supply", "sag", 1.0),
            ("electrical", "supply", "swell", 0.5),
            ("electrical", "supply", "ripple", 1.0),
            ("electrical", "winding", "resistance", 1.0),
        ),
        5: (
            ("software", "*", "frozen", 1.0),
            ("software", "*", "dropout", 1.0),
            ("software", "*", "spike", 1.0),
            ("software", "*", "stale", 1.0),
        ),
    },
    duration=2.0,
    onset=(0.25, 0.6),
    volt_range=(0.1, 1.0),
    speed_range=(0.1, 0.95),
    load_max=0.6,
    temperature=(20.0, 90.0),
    profiles=(("abrupt", 0.5), ("incipient", 0.3), ("intermittent", 0.2)),
    concurrent=0.25,
)

#: The paper's regime with a sixth of the records (10 per class), for quick runs.
_PAPER_SMALL = dataclasses.replace(_PAPER, records_per_class={0: 10, 1: 10, 2: 10, 3: 10})

#: The data-set presets by name.
PRESETS: dict[str, _PresetSpec] = {
    "paper": _PAPER,
    "paper-small": _PAPER_SMALL,
    "limit": _LIMIT,
    "extended": _EXTENDED,
}

_CHANNELS = ("current", "voltage", "speed", "temperature", "vibration")
_SPLITS = ("train", "val", "test")


def _loguniform(rng: np.random.Generator, low: float, high: float) -> float:
    return float(math.exp(rng.uniform(math.log(low), math.log(high))))


def _draw_fault(
    rng: np.random.Generator, spec: _PresetSpec, cls: int, onset: float, duration: float
) -> Fault:
    options = spec.modes[cls]
    weights = np.array([w for *_, w in options])
    kind, target, mode, _ = options[rng.choice(len(options), p=weights / weights.sum())]
    if target == "*":
        target = str(rng.choice(spec.sensor_channels if kind == "sensor" else _CHANNELS))
    low, high, signed = spec.fault_range(kind, target, mode)
    magnitude: float | None = None
    if high > 0:
        magnitude = _loguniform(rng, low, high)
        if signed and rng.random() < 0.5:
            magnitude = -magnitude
    names = [p for p, _ in spec.profiles]
    probs = np.array([w for _, w in spec.profiles])
    profile = str(rng.choice(names, p=probs / probs.sum()))
    extra: dict[str, Any] = {}
    if profile == "incipient":
        extra["ramp_time"] = float(rng.uniform(0.3, 1.0))
    elif profile == "intermittent":
        extra["period"] = float(rng.uniform(0.2, 0.5))
    if mode in ("frozen", "stuck") and profile == "incipient":
        profile = "abrupt"  # a value cannot be "a little" frozen
        extra = {}
    return Fault(
        kind=kind,
        target=target,
        mode=mode,
        magnitude=magnitude,
        onset=round(onset, 4),
        profile=profile,
        **extra,
    )


def _scenarios(spec: _PresetSpec, preset: str, seed: int, condition: str) -> list[Scenario]:
    # ``limit`` draws from the random streams keyed "paper": the scenario set of
    # fdi-lab 0.1's paper preset, so its results compare with that release's.
    name = "paper" if preset == "limit" else preset
    rng = np.random.default_rng([seed, zlib.crc32(name.encode())])
    out: list[Scenario] = []
    index = 0
    for cls in spec.classes:
        count = spec.records_per_class[cls]
        n_train = round(spec.split[0] * count)
        n_val = max(1, round(spec.split[1] * count))
        order = rng.permutation(count)
        split_of = {
            int(j): ("train" if r < n_train else "val" if r < n_train + n_val else "test")
            for r, j in enumerate(order)
        }
        for j in range(count):
            faults: list[Fault] = []
            if cls != 0:
                onset = float(rng.uniform(*spec.onset))
                faults.append(_draw_fault(rng, spec, cls, onset, spec.duration))
                if rng.random() < spec.concurrent:
                    other = int(rng.choice([c for c in spec.classes if c not in (0, cls)]))
                    onset2 = min(onset + float(rng.uniform(0.2, 0.6)), spec.duration - 0.3)
                    faults.append(_draw_fault(rng, spec, other, onset2, spec.duration))
            split = split_of[j]
            shifted = condition == "shifted" and split == "test"
            scale = (
                {k: float(rng.uniform(0.9, 1.1)) for k in ("R", "L", "J", "b", "K")}
                if shifted
                else {}
            )
            out.append(
                Scenario(
                    index=index,
                    record_class=cls,
                    split=split,
                    seed=int(
                        np.random.SeedSequence(
                            [seed, index, zlib.crc32(name.encode())]
                        ).generate_state(1)[0]
                    ),
                    loop="closed" if (j + cls) % 2 else "open",
                    faults=tuple(faults),
                    initial_temperature=float(rng.uniform(*spec.temperature)),
                    shifted=shifted,
                    param_scale=scale,
                )
            )
            index += 1
    return out


def _motor(scen: Scenario) -> Any:

    params = DCMotorParams()
    if scen.param_scale:
        s = scen.param_scale
        params = dataclasses.replace(
            params,
            R=params.R * s["R"],
            L=params.L * s["L"],
            J=params.J * s["J"],
            b=params.b * s["b"],
            Kt=params.Kt * s["K"],
            Ke=params.Ke * s["K"],
        )
    return DCMotor(params, initial_temperature=scen.initial_temperature)


def _simulate_scenario(spec: _PresetSpec, scen: Scenario, snr_db: float | None) -> Record:

    motor = _motor(scen)
    params = motor.params
    rng = np.random.default_rng([scen.seed, 7])
    n = round(spec.duration * spec.fs)
    t = np.arange(n) / spec.fs
    t_max = spec.load_max * params.T_rated
    if scen.shifted:
        load = np.clip(
            random_ramps(t, rng, low=0.0, high=t_max, hold=(0.2, 0.6))
            + sine(t, mean=0.0, amplitude=0.15 * t_max, frequency=float(rng.uniform(2.0, 6.0))),
            0.0,
            None,
        )
    else:
        load = random_steps(t, rng, low=0.0, high=t_max, hold=(0.3, 1.0))
    kwargs: dict[str, Any] = {}
    if scen.loop == "closed":
        kwargs["controller"] = speed_controller(motor, spec.fs)
        kwargs["setpoint"] = random_steps(
            t,
            rng,
            low=spec.speed_range[0] * params.w_rated,
            high=spec.speed_range[1] * params.w_rated,
            hold=(0.3, 1.0),
        )
    else:
        kwargs["command"] = random_steps(
            t,
            rng,
            low=spec.volt_range[0] * params.V_rated,
            high=spec.volt_range[1] * params.V_rated,
            hold=(0.2, 0.8),
        )
    return simulate(
        motor,
        duration=spec.duration,
        fs=spec.fs,
        faults=scen.faults,
        snr_db=snr_db,
        load=load,
        seed=scen.seed,
        **kwargs,
    )


def example_records(
    preset: str, *, seed: int = 0, snr_db: float | None = None, split: str = "test"
) -> dict[int, Record]:
    """Simulate the first record of each class of a preset's split, and only those.

    The records are those :func:`make_dataset` would give for the same
    arguments (same scenarios and seeds), without simulating the rest.

    Parameters
    ----------
    preset : str
        A name of :data:`PRESETS`.
    seed : int
        The data set's seed.
    snr_db : float, optional
        Measurement SNR in dB; default the preset's.
    split : {"train", "val", "test"}
        Which split's records.
    """
    check_choice("preset", preset, tuple(PRESETS))
    check_choice("split", split, _SPLITS)
    spec = PRESETS[preset]
    snr = spec.snr_db if snr_db is None else check_finite_number("snr_db", snr_db)
    out: dict[int, Record] = {}
    for scen in _scenarios(spec, preset, int(seed), "nominal"):
        if scen.split == split and scen.record_class not in out:
            out[scen.record_class] = _simulate_scenario(spec, scen, snr)
    return out


def healthy_twin(dataset: Dataset, record_index: int) -> Record:
    """Re-simulate one record of ``dataset`` without its faults (the paired healthy run).

    Same scenario, seed, operating profile and SNR, so the difference of the
    two runs is the fault's signature (the reference detector's input,
    :func:`fdi.reference.reference_detector`).

    Parameters
    ----------
    dataset : Dataset
        The data set the record belongs to.
    record_index : int
        The scenario's ``index`` (the window ``groups`` value).
    """
    if not isinstance(dataset, Dataset):
        raise TypeError(f"dataset must be a Dataset; found {type(dataset).__name__}")
    by_index = {s.index: s for s in dataset.scenarios}
    if record_index not in by_index:
        raise ParameterError(
            f"record_index must be one of the data set's scenario indices "
            f"(0..{len(by_index) - 1}); found {record_index!r}"
        )
    scen = dataclasses.replace(by_index[record_index], faults=())
    return _simulate_scenario(PRESETS[dataset.preset], scen, dataset.snr_db)


def _post_onset_median(det: NDArray[np.float64], start: NDArray[np.int64], k0: int) -> float:
    after = det[start >= k0]
    return float(np.median(after)) if after.size else math.nan


def _windows_and_index(
    spec: _PresetSpec, scen: Scenario, snr: float | None, straddle: str
) -> tuple[Record, Any, NDArray[np.float64], Record | None]:

    window_len = round(spec.window * spec.fs)
    stride = round(spec.stride * spec.fs)
    rec = _simulate_scenario(spec, scen, snr)
    win = window_record(rec, length=window_len, stride=stride, straddle=straddle)
    twin = None
    if rec.faults:
        motor = _motor(scen)
        twin = motor_paired_run(motor, rec, duration=spec.duration, fs=spec.fs)
        det = motor_detectability(
            motor,
            rec,
            twin,
            win.start,
            window_len,
            load_max=spec.load_max,
            temperature=spec.temperature,
        )
        det = np.where(win.y == 0, 0.0, det)
    else:
        det = np.zeros(win.y.size)
    return rec, win, det, twin


def _scaled(scen: Scenario, factor: float) -> Scenario:
    """Return the scenario with its fault magnitudes times ``factor``, kept admissible."""
    faults = []
    for f in scen.faults:
        if f.magnitude is None:
            faults.append(f)
            continue
        low, high, _ = MAGNITUDE_RANGES[str(f.mode)]
        m = float(np.clip(f.magnitude * factor, low, high))
        if f.mode == "loss":
            m = min(m, 0.95)  # the drive keeps some authority
        faults.append(Fault.from_dict({**f.to_dict(), "magnitude": m}))
    return dataclasses.replace(scen, faults=tuple(faults))


#: Post-onset median index per (scenario, SNR, rule), shared by the multiples of a sweep.
_SEVERITY_MEMO: dict[str, float] = {}


def _severity_scenario(
    spec: _PresetSpec, scen: Scenario, snr: float | None, severity: float, straddle: str
) -> Scenario | None:
    r"""Rescale the scenario's fault so its post-onset windows sit at ``severity`` x the limit.

    For an additive fault the index grows with the square of the magnitude, so
    the magnitude is multiplied by :math:`\sqrt{m / D}` with :math:`D` the
    median index of the windows after the onset at the drawn magnitude
    (tripled first while :math:`D = 0`, at most four times); the realised
    index of every window is measured again on the rescaled record.  Returns
    None for a fault that no admissible magnitude brings within a factor 2 of
    the multiple (e.g. a temperature-sensor offset, which another initial
    temperature always explains, or a stuck value without a magnitude).
    """
    if not scen.faults:
        return scen
    if all(f.magnitude is None for f in scen.faults):
        return None
    k0 = math.ceil(min(f.onset for f in scen.faults) * spec.fs - 1e-9)

    def median_index(sc: Scenario) -> float:
        key = json.dumps([sc.to_dict(), snr, straddle], sort_keys=True, default=str)
        if key not in _SEVERITY_MEMO:
            _, win, det, _ = _windows_and_index(spec, sc, snr, straddle)
            _SEVERITY_MEMO[key] = _post_onset_median(det, win.start, k0)
        return _SEVERITY_MEMO[key]

    cur = scen
    for _ in range(5):
        D = median_index(cur)
        if not math.isfinite(D):
            return None
        if D > 0:
            out = _scaled(cur, math.sqrt(severity / D))
            # A fault whose admissible magnitudes cannot reach the multiple (within
            # a factor 2) has no place in the sweep.
            if out.faults == cur.faults or _at_bound(out):
                reached = median_index(out)
                if not severity / 2 <= reached <= 2 * severity:
                    return None
            return out
        cur = _scaled(cur, 3.0)
        if _at_bound(cur):
            return None
    return None


def _at_bound(scen: Scenario) -> bool:

    for f in scen.faults:
        if f.magnitude is None:
            continue
        low, high, _ = MAGNITUDE_RANGES[str(f.mode)]
        if f.magnitude in (low, high) or (f.mode == "loss" and f.magnitude >= 0.95):
            return True
    return False


def make_dataset(
    preset: str,
    *,
    seed: int = 0,
    snr_db: float | str | None = "default",
    condition: str = "nominal",
    straddle: str = "last",
    severity: float | None = None,
    progress: bool = False,
) -> Dataset:
    """Simulate a preset's records and split them by record into train/val/test.

    Every window gets its detectability index (:attr:`Split.detectability`)
    from the record's paired fault-free run (:mod:`fdi.datasets.motor_nuisance`).

    Parameters
    ----------
    preset : {"paper", "limit", "extended"}
        Which data set (module docstring).
    seed : int
        Fixes every scenario (faults, operating points, noise).
    snr_db : float or None, optional
        Measurement SNR in dB; defaults to the preset's (30 dB); ``None``
        gives noiseless measurements.  The scenarios do not depend on it, so
        an SNR sweep sees the same faults at every level.
    condition : {"nominal", "shifted"}
        ``"shifted"`` perturbs the test records' motor and load profile.
    straddle : {"last", "drop", "majority"}
        Window labelling rule at onsets (:mod:`fdi.data.windows`); the
        window that straddles an onset is kept and labelled by its last
        sample by default.
    severity : float, optional
        If given (> 0), every fault is rescaled so that the median index of
        its record's windows after the onset is ``severity`` times the limit
        (the severity sweep); the magnitudes drawn from the preset's ranges
        only fix the sign and the scenario.  Records whose fault cannot reach
        the multiple with an admissible magnitude are left out (their
        scenarios are absent from :attr:`Dataset.scenarios`).
    progress : bool
        Show a progress bar over records.

    Returns
    -------
    Dataset
    """
    check_choice("preset", preset, tuple(PRESETS))
    check_choice("condition", condition, ("nominal", "shifted"))
    check_choice("straddle", straddle, ("last", "drop", "majority"))
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"seed must be a non-negative int; found {seed!r}")
    if severity is not None:
        if (
            isinstance(severity, bool)
            or not isinstance(severity, (int, float, np.integer, np.floating))
            or not math.isfinite(float(severity))
            or severity <= 0
        ):
            raise ParameterError(
                f"severity must be a finite number > 0 (a multiple of the detection limit); "
                f"found {severity!r}"
            )
        severity = float(severity)
    spec = PRESETS[preset]
    snr: float | None
    if isinstance(snr_db, str):
        if snr_db != "default":
            raise ParameterError(f"snr_db must be a number, None or 'default'; found {snr_db!r}")
        snr = spec.snr_db
    else:
        snr = None if snr_db is None else check_finite_number("snr_db", snr_db)
    scenarios = _scenarios(spec, preset, int(seed), condition)
    if severity is not None:
        kept = [_severity_scenario(spec, sc, snr, severity, straddle) for sc in scenarios]
        scenarios = [sc for sc in kept if sc is not None]
    from tqdm.auto import tqdm

    window_len = round(spec.window * spec.fs)
    n_classes = max(spec.classes) + 1
    per_split: dict[str, tuple[list[Any], list[int], list[Record], list[Any], list[Any]]] = {
        s: ([], [], [], [], []) for s in _SPLITS
    }
    channels: tuple[str, ...] = ()
    for scen in tqdm(scenarios, desc=f"{preset} records", unit="rec", disable=not progress):
        rec, win, det, twin = _windows_and_index(spec, scen, snr, straddle)
        channels = win.channels
        ws, gs, rs, ds, ps = per_split[scen.split]
        ws.append(win)
        gs.append(scen.index)
        rs.append(rec)
        ds.append(det)
        ps.append(twin)
    splits = {
        name: stack_split(ws, gs, channels, tuple(rs), window_len, n_classes, ds, tuple(ps))
        for name, (ws, gs, rs, ds, ps) in per_split.items()
    }
    return Dataset(
        preset=preset,
        seed=int(seed),
        condition=condition,
        snr_db=snr,
        fs=spec.fs,
        window_len=window_len,
        class_names=CLASS_NAMES[:n_classes],
        scenarios=tuple(scenarios),
        **splits,
    )


#: Multiples of the detection limit of the severity sweep's data sets ``severity-<m>``.
SEVERITY_MULTIPLES: tuple[float, ...] = (0.3, 1.0, 3.0, 10.0, 30.0, 100.0)


def _preset_train_records(preset: str) -> int:
    """Count the records a preset gives for training (train plus val, per class).

    The same arithmetic as the split of :func:`make_dataset` (by record, per
    class, ``round(train * n)`` and ``max(1, round(val * n))``), without
    simulating anything.
    """
    spec = PRESETS[preset]
    total = 0
    for count in spec.records_per_class.values():
        total += round(spec.split[0] * count) + max(1, round(spec.split[1] * count))
    return int(total)


def _preset_loader(preset: str) -> Callable[..., Dataset]:
    def load(*, seed: int, snr_db: Any, condition: str) -> Dataset:
        return make_dataset(preset, seed=seed, snr_db=snr_db, condition=condition)

    load.__name__ = f"load_{preset}"
    return load


def _severity_loader(multiple: float) -> Callable[..., Dataset]:
    def load(*, seed: int, snr_db: Any, condition: str) -> Dataset:
        return make_dataset(
            "limit", seed=seed, snr_db=snr_db, condition=condition, severity=multiple
        )

    load.__name__ = f"load_severity_{multiple:g}"
    return load


def motor_datasets() -> tuple[DatasetSpec, ...]:
    """Return the DC-motor data sets a suite can name: every preset and the severity sweep.

    Returns
    -------
    tuple of DatasetSpec
        One spec per :data:`PRESETS` entry (conditions ``nominal`` and
        ``shifted``) and one ``severity-<m>`` per :data:`SEVERITY_MULTIPLES`
        (the ``limit`` preset's faults rescaled to ``m`` times the detection
        limit; its ``train_records`` is an upper bound, since records that
        cannot reach the multiple are left out).
    """
    specs = [
        DatasetSpec(
            preset,
            _preset_loader(preset),
            ("nominal", "shifted"),
            f"DC motor, fdi.datasets.make_dataset({preset!r})",
            _preset_train_records(preset),
        )
        for preset in PRESETS
    ]
    limit_records = _preset_train_records("limit")
    specs += [
        DatasetSpec(
            f"severity-{multiple:g}",
            _severity_loader(multiple),
            ("nominal",),
            f"DC motor, the limit preset's faults rescaled to {multiple:g}x the detection limit",
            limit_records,
        )
        for multiple in SEVERITY_MULTIPLES
    ]
    return tuple(specs)
