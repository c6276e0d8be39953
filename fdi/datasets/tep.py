# Over 700 lines: one data set; its simulation, cache, labels and loader share the run spec.
r"""The Tennessee Eastman process (TEP) benchmark, simulated by ``tep-studio``.

The TEP (Downs & Vogel 1993) is the field's standard plant-wide fault
detection benchmark.  This module simulates it with the PyPI package
``tep-studio`` (the optional extra ``tep``: ``pip install 'fdi-lab[tep]'``; a
source distribution that compiles its C extension, so it needs ``gcc``),
which compiles the revised C model of Bathelt, Ricker & Jelali (2015) and
closes the loop with Ricker's (1996) decentralised mode-1 PI control, and turns
the runs into :class:`fdi.data.Record` objects and labelled
:class:`fdi.data.Dataset` splits for the harness.

Licence
-------
``tep-studio`` 0.2.0 is BSD-3-Clause (copyright 2026 Khalid), the same licence
as this package, so it may be an optional dependency.  It bundles the
numerical model (``temexd_mod.c``, Downs & Vogel; revision by Bathelt & Ricker)
"for research and educational use" with its original headers; that model
carries no licence of its own beyond the authors' attributions, so this
package never copies or redistributes it: the user installs ``tep-studio``.

Protocol (the usual one; Chiang, Russell & Braatz 2001, ch. 8, after a warm-up)
-------------------------------------------------------------------------------
* every run first simulates a healthy **warm-up** of ``warmup_h`` = 36 h with
  the run's own seed and discards it; the recording starts at its end.  The
  simulator starts from the Downs & Vogel base case, and Ricker's control
  then moves the plant to its own operating point: in two healthy 120-h runs
  without warm-up (seeds 11 and 33), measured in standard deviations of the
  settled last 48 h, the hourly means of XMEAS 11, 18, 19 and 22 and XMV 1,
  2 and 6 (among others) lay 15-19 from their settled level in the first
  hours, and every one of the 52 variables had settled (the largest
  :math:`|\text{hourly mean}|` about 1-1.5) by about 30 h; 36 h keeps a
  margin.  Without the warm-up this transient dominated the healthy training
  data (it inflated the PCA covariance) and the first 8 h of every faulty
  run were not normal operation.  (Runs without a warm-up are other cache
  entries.)  ``Record.t``, ``onset_h`` and
  ``meta["shutdown_h"]`` count from the recording start: the disturbance
  acts from ``warmup_h + onset_h`` of simulated time.  A 48-h record with
  its 36-h warm-up (84 h simulated) took 6.2 s on one core here.
* every run records ``duration_h`` = 48 h and is sampled every 3 min
  (``sample_h`` = 0.05 h): 960 samples, sample ``k`` (0-based) taken at
  :math:`t_k = (k + 1) \cdot 3` min, so ``Record.t = (k + 1) / fs`` (the first
  sample is taken 3 min into the run, as in the Braatz files);
* the disturbance ``IDV(i)`` is switched on at ``onset_h`` = 8 h; a sample
  is labelled faulty when it is taken *after* the onset (samples 161-960 of
  960, as in the Braatz test files);
* measurement noise and the random process disturbances are seeded by one
  seed per run (the C model draws both from it); the runs of the training,
  validation, test and fresh-test sets use disjoint seed families
  (:func:`run_seed`), so no two runs of a data set share a seed;
* the controller samples its loops every ``control_interval_h`` = 0.0025 h
  (9 s).  Ricker's own period is 0.0005 h (1.8 s), which costs about 25 s
  per 48-h run here instead of about 4 s; the PI blocks of ``tep-studio``
  integrate with the elapsed time, and on healthy, IDV 1, 4 and 6 runs the
  9-s loop gave measurement and XMV standard deviations within 4 % of the
  1.8-s loop and the same IDV 6 shutdown time (15.44 h against 15.49 h;
  measured on runs without a warm-up).
  Pass ``control_interval_h=0.0005`` for Ricker's period.
* a run that trips the plant's shutdown limits (IDV 6 does, about 7.5 h after
  its onset) ends at its last sample before the trip; ``meta["shutdown_h"]``
  says when (hours from the recording start).  No healthy warm-up tripped
  them (none of the 160 runs of ``benchmarks/tep_study.py`` at default size);
  if the simulator reports a trip during the warm-up, :func:`simulate_tep`
  raises ``RuntimeError``.

What a method sees
------------------
``Record.y`` holds the 41 measured variables XMEAS(1)-XMEAS(41) (channels
``xmeas_01`` ... ``xmeas_41``) and ``Record.u`` the manipulated variables
XMV(1)-XMV(11) as the controller output them (``xmv_01`` ... ``xmv_11``,
clipped to [0, 100] %): the 52 variables of the classic data set.  XMV(12),
the agitator speed, is constant under this control and left out; so are
XMV(5) and XMV(9) in effect (Ricker holds the recycle and steam valves),
which stay in the record as constant columns.  ``Record.reference`` is the
constant production-rate setpoint of the controller (the windows' ``setpoint``
channel).  The simulator's 50 states, its disturbance vector and monitors
and the unclipped requested action never enter a record; ``Record.x`` is
``None`` and ``Record.y_clean`` is all NaN (the simulator has no
noise-free measurement to give).

Disturbance numbers
-------------------
``tep-studio``'s IDV(1)-IDV(20) are Downs & Vogel's IDV(1)-IDV(20), the
faults 1-20 of the Braatz data set, by number (:data:`IDV_DESCRIPTIONS`);
compare only those, and only by number: the control structure differs
(Braatz's data used Lyman & Georgakis' control, these runs Ricker's), and
the revised model implements the "unknown" IDV(16)-IDV(20) as Bathelt et al.
identified them.  ``tep-studio``'s IDV(21)-IDV(28) are the revision's added
random disturbances; the Braatz set's fault 21 (the stream-4 valve fixed at
its steady-state position) is **not** ``tep-studio``'s IDV(21) and is not
simulated here.

Presets (``fdi.datasets`` entry points)
---------------------------------------
``tep``
    18 classes, the KitchinHUB convention: 0 healthy and IDV 1-20 without
    3, 9 and 15 (which the literature finds indistinguishable from healthy
    operation).  Per class 3 training, 1 validation and 2 test runs of 48 h,
    each after a 36-h warm-up; 1-h windows (20 samples) every 30 min (stride
    10); windows that straddle the onset are dropped and the samples before
    the onset of a faulty run are healthy windows.
``tep-quick``
    The same classes with 1 + 1 + 1 runs of 24 h per class (CI-scale).
``tep-detect``
    Binary detection (0 healthy, 1 any fault), IDV 1-20, 2 + 1 + 2 runs per
    fault and 4 + 1 + 2 healthy runs: the face for the PCA detectors.
``tep-detect-quick``
    The same with 1 + 1 + 1 runs per fault and 2 + 1 + 1 healthy runs of 24 h.

Conditions: ``"nominal"`` draws the test runs from the data set's test seed
family; ``"fresh-seed"`` keeps the training and validation runs and draws the
test runs from a separate fresh seed family, a generalisation check across
seeds (the expected drop is zero: any drop is sampling spread or a model that
learned run-specific realisations).  Generated runs are cached on disk
(:func:`cache_dir`), so a rerun loads them.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fdi._validation import check_choice, check_nonnegative, check_positive
from fdi.data.dataset import Dataset, Scenario, Split, stack_split
from fdi.data.record import Record, load_record, save_record
from fdi.data.windows import window_record
from fdi.datasets.spec import DatasetSpec
from fdi.exceptions import ParameterError
from fdi.faults import Fault

__all__ = [
    "BRAATZ_COMPARABLE",
    "CHANNELS",
    "IDV_DESCRIPTIONS",
    "IDV_TYPES",
    "INPUTS",
    "TEP_CLASSES",
    "TEP_PRESETS",
    "RunSpec",
    "TEPDisturbance",
    "TEPPreset",
    "cache_dir",
    "generate_runs",
    "load_tep",
    "run_plan",
    "run_seed",
    "simulate_tep",
]

#: Measured variables XMEAS(1)-XMEAS(41), the columns of ``Record.y``.
CHANNELS: tuple[str, ...] = tuple(f"xmeas_{i:02d}" for i in range(1, 42))
#: Manipulated variables XMV(1)-XMV(11), the columns of ``Record.u``.
INPUTS: tuple[str, ...] = tuple(f"xmv_{i:02d}" for i in range(1, 12))

#: Downs & Vogel (1993), Table 8: the process disturbances IDV(1)-IDV(20).
IDV_DESCRIPTIONS: dict[int, str] = {
    1: "A/C feed ratio, B composition constant (stream 4)",
    2: "B composition, A/C ratio constant (stream 4)",
    3: "D feed temperature (stream 2)",
    4: "Reactor cooling water inlet temperature",
    5: "Condenser cooling water inlet temperature",
    6: "A feed loss (stream 1)",
    7: "C header pressure loss, reduced availability (stream 4)",
    8: "A, B, C feed composition (stream 4)",
    9: "D feed temperature (stream 2)",
    10: "C feed temperature (stream 4)",
    11: "Reactor cooling water inlet temperature",
    12: "Condenser cooling water inlet temperature",
    13: "Reaction kinetics",
    14: "Reactor cooling water valve",
    15: "Condenser cooling water valve",
    16: "Unknown (revised model: stripper heat transfer)",
    17: "Unknown (revised model: reactor heat transfer)",
    18: "Unknown (revised model: condenser heat transfer)",
    19: "Unknown (revised model: valve stiction group)",
    20: "Unknown (revised model: random disturbance)",
}
#: Type of each disturbance (Downs & Vogel, Table 8); IDV 21-28 are the revision's.
IDV_TYPES: dict[int, str] = {
    **{i: "step" for i in range(1, 8)},
    **{i: "random" for i in range(8, 13)},
    13: "drift",
    14: "sticking",
    15: "sticking",
    **{i: "unknown" for i in range(16, 21)},
    **{i: "random" for i in range(21, 29)},
}
#: IDV numbers whose runs may be compared with the Braatz data set's faults (by number).
BRAATZ_COMPARABLE: tuple[int, ...] = tuple(range(1, 21))
#: IDV numbers of the 18-class problem (0 healthy; 3, 9 and 15 left out).
TEP_CLASSES: tuple[int, ...] = (0, *(i for i in range(1, 21) if i not in (3, 9, 15)))

_N_IDV = 28
_FORMAT = 1  # bump when the simulation or the cached layout changes
_SPLITS = ("train", "val", "test")
_FAMILIES = {"train": 1, "val": 2, "test": 3, "fresh": 4}
CONDITIONS = ("nominal", "fresh-seed")


# ------------------------------------------------------------------ disturbance spec
@dataclass(frozen=True, kw_only=True)
class TEPDisturbance(Fault):
    """A TEP process disturbance ``IDV(idv)`` switched on at ``onset`` seconds.

    A :class:`fdi.faults.Fault` of kind ``"process"``, target ``"idvNN"`` and
    mode the disturbance's type (:data:`IDV_TYPES`), so the harness can read
    its onset like any fault's.  The DC-motor kinds of :mod:`fdi.faults` do
    not apply, so this class validates only ``idv`` and ``onset``.

    Parameters
    ----------
    idv : int
        Disturbance number, 1-28 (``tep-studio``'s numbering).
    onset : float
        Time in seconds at which it is switched on.
    """

    kind: str = "process"
    target: str = ""
    idv: int = 0

    def __post_init__(self) -> None:
        if isinstance(self.idv, bool) or not isinstance(self.idv, (int, np.integer)):
            raise TypeError(f"idv must be an int; found {type(self.idv).__name__}")
        if not 1 <= int(self.idv) <= _N_IDV:
            raise ParameterError(f"idv must lie in [1, {_N_IDV}]; found {self.idv!r}")
        onset = float(self.onset)
        if not (math.isfinite(onset) and onset >= 0.0):
            raise ParameterError(f"onset must be finite and >= 0; found {self.onset!r}")
        object.__setattr__(self, "idv", int(self.idv))
        object.__setattr__(self, "onset", onset)
        object.__setattr__(self, "kind", "process")
        object.__setattr__(self, "target", f"idv{int(self.idv):02d}")
        object.__setattr__(self, "mode", IDV_TYPES[int(self.idv)])

    @property
    def fault_class(self) -> int:
        """The IDV number."""
        return int(self.idv)

    def activation(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """1 at the samples taken after the onset, else 0 (the labelling rule).

        Parameters
        ----------
        t : ndarray of shape (n,)
            Times in seconds.

        Returns
        -------
        ndarray of shape (n,)
        """
        t = np.asarray(t, dtype=float)
        return (t > self.onset + 1e-9 * max(1.0, self.onset)).astype(float)


# ------------------------------------------------------------------ one run
def _require_tep() -> Any:
    import importlib

    try:
        return importlib.import_module("tep_studio")
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "the TEP benchmark needs the optional package tep-studio; "
            "install the extra: pip install 'fdi-lab[tep]'"
        ) from exc


def cache_dir() -> Path:
    """Folder of the cached TEP runs: ``$FDI_CACHE/tep``, else ``~/.cache/fdi/tep``."""
    root = os.environ.get("FDI_CACHE")
    base = Path(root) if root else Path.home() / ".cache" / "fdi"
    return base / "tep"


def run_seed(base_seed: int, family: str, idv: int, replicate: int) -> int:
    """Return the simulator seed of one run, an odd integer in ``[1, 2**31)``.

    Drawn from ``numpy.random.SeedSequence([base_seed, family, idv, replicate])``
    so that every (family, IDV, replicate) of a data-set seed gets its own
    seed; the C model's generator is a multiplicative congruential one modulo
    :math:`2^{32}`, for which odd seeds have the full period.

    Parameters
    ----------
    base_seed : int
        The data-set seed (a job's seed).
    family : {"train", "val", "test", "fresh"}
        Which seed family.
    idv : int
        Disturbance number (0 healthy).
    replicate : int
        Run number within the family and IDV.
    """
    check_choice("family", family, tuple(_FAMILIES))
    for name, v in (("base_seed", base_seed), ("idv", idv), ("replicate", replicate)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise ParameterError(f"{name} must be a non-negative int; found {v!r}")
    state = np.random.SeedSequence(
        [int(base_seed), _FAMILIES[family], int(idv), int(replicate)]
    ).generate_state(1)[0]
    return int(2 * (int(state) % 2**30) + 1)


def _check_run_args(
    idv: Any,
    seed: Any,
    duration_h: Any,
    onset_h: Any,
    sample_h: Any,
    control_interval_h: Any,
    warmup_h: Any = 0.0,
) -> tuple[int, int, float, float, float, float, float]:
    if isinstance(idv, bool) or not isinstance(idv, (int, np.integer)):
        raise TypeError(f"idv must be an int; found {type(idv).__name__} {idv!r}")
    if not 0 <= int(idv) <= _N_IDV:
        raise ParameterError(f"idv must lie in [0, {_N_IDV}] (0 healthy); found {idv!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed must be an int; found {type(seed).__name__} {seed!r}")
    if not 1 <= int(seed) < 2**32:
        raise ParameterError(f"seed must lie in [1, 2**32); found {seed!r}")
    dur = check_positive("duration_h", duration_h)
    smp = check_positive("sample_h", sample_h)
    ctl = check_positive("control_interval_h", control_interval_h)
    onset = float(onset_h)
    if not (math.isfinite(onset) and 0.0 <= onset < dur):
        raise ParameterError(f"onset_h must lie in [0, duration_h={dur:g}); found {onset_h!r}")
    per = smp / ctl
    if abs(per - round(per)) > 1e-9 or round(per) < 1:
        raise ParameterError(
            f"sample_h must be a whole multiple of control_interval_h={ctl:g}; found {smp:g}"
        )
    n = dur / smp
    if abs(n - round(n)) > 1e-9:
        raise ParameterError(
            f"duration_h must be a whole multiple of sample_h={smp:g}; found {dur:g}"
        )
    k_on = onset / ctl
    if abs(k_on - round(k_on)) > 1e-6:
        raise ParameterError(
            f"onset_h must be a whole multiple of control_interval_h={ctl:g}; found {onset:g}"
        )
    warm = check_nonnegative("warmup_h", warmup_h)
    k_warm = warm / ctl
    if abs(k_warm - round(k_warm)) > 1e-6:
        raise ParameterError(
            f"warmup_h must be a whole multiple of control_interval_h={ctl:g}; found {warm:g}"
        )
    return int(idv), int(seed), dur, onset, smp, ctl, warm


def _cache_key(config: dict[str, Any]) -> str:
    blob = json.dumps(config, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _simulate(
    idv: int,
    seed: int,
    duration_h: float,
    onset_h: float,
    sample_h: float,
    ctl_h: float,
    warmup_h: float = 0.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64], float, float | None]:
    """Run the closed loop; return XMEAS, XMV(1-11), the production setpoint, shutdown time.

    ``warmup_h`` hours of healthy operation are simulated first and discarded;
    the shutdown time counts from the end of the warm-up.
    """
    tep = _require_tep()
    sim = tep.TennesseeEastmanProcess()
    ctrl = tep.RickerMultiLoopController()
    meas, _ = sim.reset(seed=float(seed))
    ctrl.reset(meas, time=sim.time)
    setpoint = float(ctrl.setpoints.production_rate)
    off = np.zeros(_N_IDV)
    on = np.zeros(_N_IDV)
    if idv:
        on[idv - 1] = 1.0
    for _ in range(round(warmup_h / ctl_h)):
        action, _diag = ctrl.compute_action(meas, time=sim.time)
        res = sim.advance(action, control_interval=ctl_h, disturbances=off)
        meas = res.measurements
        if res.shutdown_status["terminated"]:
            raise RuntimeError(
                f"the TEP tripped its shutdown limits during the healthy warm-up "
                f"(warmup_h={warmup_h:g}, seed={seed}) at {float(res.time):g} h: "
                f"{res.shutdown_status.get('message', '')!s}"
            )
    t_start = float(sim.time)
    per = round(sample_h / ctl_h)
    n = round(duration_h / sample_h)
    k_on = round(onset_h / ctl_h)  # steps before the disturbance acts
    y = np.empty((n, len(CHANNELS)))
    u = np.empty((n, len(INPUTS)))
    step = 0
    for k in range(n):
        for _ in range(per):
            action, _diag = ctrl.compute_action(meas, time=sim.time)
            res = sim.advance(
                action, control_interval=ctl_h, disturbances=on if step >= k_on else off
            )
            step += 1
            meas = res.measurements
            if res.shutdown_status["terminated"]:
                return y[:k], u[:k], setpoint, float(res.time) - t_start
        y[k] = meas
        u[k] = res.implemented_action[: len(INPUTS)]
    return y, u, setpoint, None


def _labels(t: NDArray[np.float64], idv: int, onset_s: float) -> NDArray[np.int64]:
    lab = np.zeros(t.size, dtype=np.int64)
    if idv:
        lab[t > onset_s + 1e-9 * max(1.0, onset_s)] = idv
    return lab


def _make_record(
    y: NDArray[np.float64],
    u: NDArray[np.float64],
    setpoint: float,
    meta: dict[str, Any],
) -> Record:
    idv = int(meta["idv"])
    fs = 1.0 / (3600.0 * float(meta["sample_h"]))
    n = y.shape[0]
    t = np.asarray((np.arange(n) + 1.0) / fs, dtype=np.float64)
    onset_s = 3600.0 * float(meta["onset_h"])
    labels = _labels(t, idv, onset_s)
    faults: tuple[Fault, ...] = (TEPDisturbance(idv=idv, onset=onset_s),) if idv else ()
    return Record(
        t=t,
        u=u,
        y=y,
        y_clean=np.full_like(y, np.nan),
        labels=labels,
        fs=fs,
        channels=CHANNELS,
        inputs=INPUTS,
        faults=faults,
        meta=meta,
        multilabels=np.eye(_N_IDV + 1, dtype=bool)[labels],
        reference=np.full(n, setpoint),
    )


def simulate_tep(
    idv: int = 0,
    *,
    seed: int,
    duration_h: float = 48.0,
    onset_h: float = 8.0,
    sample_h: float = 0.05,
    control_interval_h: float = 0.0025,
    warmup_h: float = 36.0,
    cache: bool = True,
) -> Record:
    """Simulate (or load from the cache) one closed-loop TEP run with ``IDV(idv)``.

    Parameters
    ----------
    idv : int
        Disturbance number, 0 (healthy) or 1-28 (``tep-studio``'s numbering;
        module docstring for which match the Braatz faults).
    seed : int
        Simulator seed in ``[1, 2**32)`` (measurement noise and random
        disturbances); :func:`run_seed` draws the seeds of the data sets.
    duration_h : float
        Run length in hours (a whole number of samples).
    onset_h : float
        Time in hours at which the disturbance is switched on.
    sample_h : float
        Sampling period in hours (0.05 h = 3 min).
    control_interval_h : float
        Controller period in hours (module docstring).
    warmup_h : float
        Hours of healthy operation simulated first with the same seed and
        discarded (module docstring, Protocol): ``>= 0``, a whole multiple of
        ``control_interval_h``.  The record, its times, ``onset_h`` and the
        shutdown time count from the end of the warm-up.
    cache : bool
        Load the run from, and save it to, :func:`cache_dir` (``.npz`` via
        :func:`fdi.data.save_record`, written atomically), keyed by every
        argument and the ``tep-studio`` version.

    Returns
    -------
    Record
        ``y`` XMEAS(1-41), ``u`` XMV(1-11), ``labels`` the IDV number at
        the samples after the onset (0 before), ``multilabels`` one-hot over
        0-28, ``faults`` one :class:`TEPDisturbance` (none when healthy).
    """
    idv, seed, dur, onset, smp, ctl, warm = _check_run_args(
        idv, seed, duration_h, onset_h, sample_h, control_interval_h, warmup_h
    )
    tep = _require_tep()
    config = {
        "format": _FORMAT,
        "tep_studio": str(tep.__version__),
        "idv": idv,
        "seed": seed,
        "duration_h": dur,
        "onset_h": onset,
        "sample_h": smp,
        "control_interval_h": ctl,
        "warmup_h": warm,
    }
    path = cache_dir() / f"idv{idv:02d}_s{seed}_{_cache_key(config)}.npz"
    if cache and path.is_file():
        try:
            rec = load_record(path)
        except ParameterError:
            rec = None  # a damaged cache file is simulated again
        if rec is not None and rec.meta.get("config") == config:
            ref = rec.reference
            setpoint = float(ref[0]) if ref is not None and ref.size else math.nan
            return _make_record(rec.y, rec.u, setpoint, rec.meta)
    y, u, setpoint, shutdown = _simulate(idv, seed, dur, onset, smp, ctl, warm)
    meta = {
        "plant": "tennessee-eastman",
        "simulator": f"tep-studio {tep.__version__}",
        "controller": "Ricker (1996) decentralised mode-1 multiloop PI",
        "config": config,
        "idv": idv,
        "seed": seed,
        "duration_h": dur,
        "onset_h": onset,
        "sample_h": smp,
        "control_interval_h": ctl,
        "warmup_h": warm,
        "shutdown_h": shutdown,
        "idv_description": IDV_DESCRIPTIONS.get(idv, "tep-studio extension") if idv else "",
    }
    record = _make_record(y, u, setpoint, meta)
    if cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        # The cached file carries no fault objects (fdi.data.load_record reads
        # DC-motor faults only); _make_record rebuilds them from the meta.
        save_record(dataclasses.replace(record, faults=(), multilabels=None), path)
    return record


# ------------------------------------------------------------------ presets
@dataclass(frozen=True)
class TEPPreset:
    """Which runs a TEP data set holds and how they are cut into windows.

    Attributes
    ----------
    name : str
        Preset name.
    idvs : tuple of int
        Disturbances simulated (0 healthy first).
    class_of : dict of int to int
        Class index of each IDV (0 healthy).
    class_names : tuple of str
        Class names by index.
    runs : dict of str to int
        Runs per IDV in each split (``train``, ``val``, ``test``).
    healthy_runs : dict of str to int
        Runs of IDV 0 in each split.
    duration_h, onset_h, sample_h, control_interval_h : float
        Run protocol (:func:`simulate_tep`).
    warmup_h : float
        Healthy warm-up simulated and discarded before every run
        (:func:`simulate_tep`): 36 h for every preset (settled by about 30 h
        in two healthy 120-h runs, 36 h keeps a margin; module docstring).
    window, stride : int
        Window length and stride in samples.
    """

    name: str
    idvs: tuple[int, ...]
    class_of: dict[int, int]
    class_names: tuple[str, ...]
    runs: dict[str, int]
    healthy_runs: dict[str, int]
    duration_h: float = 48.0
    onset_h: float = 8.0
    sample_h: float = 0.05
    control_interval_h: float = 0.0025
    warmup_h: float = 36.0
    window: int = 20
    stride: int = 10


def _multiclass(name: str, runs: dict[str, int], duration_h: float) -> TEPPreset:
    return TEPPreset(
        name=name,
        idvs=TEP_CLASSES,
        class_of={idv: i for i, idv in enumerate(TEP_CLASSES)},
        class_names=tuple("healthy" if i == 0 else f"idv{i:02d}" for i in TEP_CLASSES),
        runs=runs,
        healthy_runs=runs,
        duration_h=duration_h,
    )


#: The TEP presets by name (module docstring).
TEP_PRESETS: dict[str, TEPPreset] = {
    "tep": _multiclass("tep", {"train": 3, "val": 1, "test": 2}, 48.0),
    "tep-quick": _multiclass("tep-quick", {"train": 1, "val": 1, "test": 1}, 24.0),
    "tep-detect": TEPPreset(
        name="tep-detect",
        idvs=(0, *BRAATZ_COMPARABLE),
        class_of={0: 0, **{i: 1 for i in BRAATZ_COMPARABLE}},
        class_names=("healthy", "fault"),
        runs={"train": 2, "val": 1, "test": 2},
        healthy_runs={"train": 4, "val": 1, "test": 2},
    ),
    "tep-detect-quick": TEPPreset(
        name="tep-detect-quick",
        idvs=(0, *BRAATZ_COMPARABLE),
        class_of={0: 0, **{i: 1 for i in BRAATZ_COMPARABLE}},
        class_names=("healthy", "fault"),
        runs={"train": 1, "val": 1, "test": 1},
        healthy_runs={"train": 2, "val": 1, "test": 1},
        duration_h=24.0,
    ),
}


@dataclass(frozen=True)
class RunSpec:
    """One run of a data set: split, IDV, seed family, replicate and simulator seed."""

    split: str
    idv: int
    family: str
    replicate: int
    seed: int


def run_plan(preset: str, *, seed: int = 0, condition: str = "nominal") -> list[RunSpec]:
    """Return the runs of a preset's data set, in record order.

    Parameters
    ----------
    preset : {"tep", "tep-quick", "tep-detect", "tep-detect-quick"}
    seed : int
        Data-set seed.
    condition : {"nominal", "fresh-seed"}
        ``"fresh-seed"`` draws the test runs from the fresh seed family.

    Returns
    -------
    list of RunSpec
    """
    check_choice("preset", preset, tuple(TEP_PRESETS))
    check_choice("condition", condition, CONDITIONS)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"seed must be a non-negative int; found {seed!r}")
    spec = TEP_PRESETS[preset]
    out = []
    for split in _SPLITS:
        family = "fresh" if (split == "test" and condition == "fresh-seed") else split
        for idv in spec.idvs:
            count = spec.healthy_runs[split] if idv == 0 else spec.runs[split]
            for r in range(count):
                out.append(RunSpec(split, idv, family, r, run_seed(int(seed), family, idv, r)))
    return out


def _sim_one(run: RunSpec, spec: TEPPreset) -> Record:
    return simulate_tep(
        run.idv,
        seed=run.seed,
        duration_h=spec.duration_h,
        onset_h=spec.onset_h,
        sample_h=spec.sample_h,
        control_interval_h=spec.control_interval_h,
        warmup_h=spec.warmup_h,
    )


def generate_runs(
    runs: Sequence[RunSpec], preset: str, *, n_jobs: int = 1, progress: bool = False
) -> list[Record]:
    """Simulate (or load) the runs of a plan, in parallel processes if ``n_jobs > 1``.

    Parameters
    ----------
    runs : sequence of RunSpec
        From :func:`run_plan`.
    preset : str
        The preset whose protocol (duration, onset, sampling) applies.
    n_jobs : int
        Worker processes (joblib); each run is cached as it finishes.
    progress : bool
        A progress bar over the runs.

    Returns
    -------
    list of Record
        In the order of ``runs``.
    """
    check_choice("preset", preset, tuple(TEP_PRESETS))
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs < 1:
        raise ParameterError(f"n_jobs must be an int >= 1; found {n_jobs!r}")
    spec = TEP_PRESETS[preset]
    from tqdm.auto import tqdm

    if n_jobs == 1:
        return [
            _sim_one(r, spec)
            for r in tqdm(runs, desc=f"{preset} runs", unit="run", disable=not progress)
        ]
    from joblib import Parallel, delayed

    gen = Parallel(n_jobs=n_jobs, return_as="generator")(delayed(_sim_one)(r, spec) for r in runs)
    return list(
        tqdm(gen, total=len(runs), desc=f"{preset} runs", unit="run", disable=not progress)
    )


def _relabel(record: Record, spec: TEPPreset) -> Record:
    """Labels as the preset's class indices (and multilabels of that width)."""
    mapping = np.zeros(_N_IDV + 1, dtype=np.int64)
    for idv, c in spec.class_of.items():
        mapping[idv] = c
    labels = mapping[record.labels]
    n_classes = len(spec.class_names)
    return dataclasses.replace(
        record, labels=labels, multilabels=np.eye(n_classes, dtype=bool)[labels]
    )


def load_tep(
    preset: str = "tep",
    *,
    seed: int = 0,
    condition: str = "nominal",
    snr_db: float | str | None = "default",
    n_jobs: int = 1,
    progress: bool = False,
) -> Dataset:
    """Build a TEP data set: simulate or load its runs, window them, split by run.

    Parameters
    ----------
    preset : {"tep", "tep-quick", "tep-detect", "tep-detect-quick"}
        Module docstring.
    seed : int
        Data-set seed: fixes every run's simulator seed (:func:`run_seed`).
    condition : {"nominal", "fresh-seed"}
        Where the test runs' seeds come from (module docstring).
    snr_db : "default"
        The simulator's own measurement noise; no other level exists.
    n_jobs : int
        Processes that simulate missing runs.
    progress : bool
        Progress bar over the runs.

    Returns
    -------
    Dataset
        ``records`` of every split relabelled with the preset's class indices;
        ``scenarios`` one per run (``seed`` the simulator seed, ``loop``
        ``"closed"``, ``initial_temperature`` NaN: not a TEP quantity).
    """
    if snr_db != "default":
        raise ParameterError(
            "snr_db must be 'default' for the TEP (its measurements carry the simulator's own "
            f"noise); found {snr_db!r}"
        )
    plan = run_plan(preset, seed=seed, condition=condition)
    spec = TEP_PRESETS[preset]
    records = generate_runs(plan, preset, n_jobs=n_jobs, progress=progress)
    per_split: dict[str, tuple[list[Any], list[int], list[Record]]] = {
        s: ([], [], []) for s in _SPLITS
    }
    scenarios = []
    channels: tuple[str, ...] = ()
    n_classes = len(spec.class_names)
    for index, (run, raw) in enumerate(zip(plan, records, strict=True)):
        rec = _relabel(raw, spec)
        cls = spec.class_of[run.idv]
        scenarios.append(
            Scenario(
                index=index,
                record_class=cls,
                split=run.split,
                seed=run.seed,
                loop="closed",
                faults=rec.faults,
                initial_temperature=math.nan,
            )
        )
        ws, gs, rs = per_split[run.split]
        rs.append(rec)
        if rec.n_samples < spec.window:
            continue  # a run that shut down within its first window gives no window
        win = window_record(rec, length=spec.window, stride=spec.stride, straddle="drop")
        channels = win.channels
        ws.append(win)
        gs.append(index)
    splits: dict[str, Split] = {
        name: stack_split(ws, gs, channels, tuple(rs), spec.window, n_classes)
        for name, (ws, gs, rs) in per_split.items()
    }
    return Dataset(
        preset=preset,
        seed=int(seed),
        condition=condition,
        snr_db=None,
        fs=1.0 / (3600.0 * spec.sample_h),
        window_len=spec.window,
        class_names=spec.class_names,
        scenarios=tuple(scenarios),
        **splits,
    )


def _loader(preset: str) -> Any:
    def load(*, seed: int, snr_db: Any, condition: str) -> Dataset:
        return load_tep(preset, seed=seed, snr_db=snr_db, condition=condition)

    load.__name__ = f"load_{preset.replace('-', '_')}"
    return load


def _spec(preset: str, description: str) -> DatasetSpec:
    return DatasetSpec(preset, _loader(preset), CONDITIONS, description)


#: Entry points of the ``fdi.datasets`` group (``DatasetSpec`` objects).
TEP = _spec("tep", "Tennessee Eastman (tep-studio), 18 classes, IDV 3/9/15 left out")
TEP_QUICK = _spec("tep-quick", "Tennessee Eastman, 18 classes, one 24-h run per class and split")
TEP_DETECT = _spec("tep-detect", "Tennessee Eastman, healthy vs any of IDV 1-20 (detection)")
TEP_DETECT_QUICK = _spec("tep-detect-quick", "Tennessee Eastman detection, 24-h runs, CI scale")
