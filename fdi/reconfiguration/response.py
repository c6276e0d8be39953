r"""Reconfiguration response: metrics of one run and the benchmark over fault classes.

:func:`response_metrics` measures a :class:`~fdi.reconfiguration.loop.ClosedLoopResult`
after the fault onset :math:`t_0` (tracking error :math:`e = r - \omega` on
the *true* speed, :math:`h = 1/f_s`):

* ``iae`` :math:`= h \sum_{t_k \ge t_0} |e_k|`, ``ise`` :math:`= h \sum e_k^2`,
  ``peak_deviation`` :math:`= \max |e_k|`;
* ``recovery_time``: from :math:`t_0` until the speed enters the band
  :math:`|e| \le 0.02\,|r|` for good (0 if it never leaves it, ``inf`` if it
  does not come back before the end of the run);
* ``detection_delay``, ``isolation_delay``: from :math:`t_0` to the first
  sample the diagnoser reports any fault, and the true class;
* ``first_class``: the first class other than 0 the diagnoser reports
  from :math:`t_0` on (0 if none; -1 unknown), and ``diagnoser_failed``: 1
  if the diagnoser raised or returned no class in the run (the loop then
  ran on the nominal law);
* ``reconfiguration_delay``: to the first sample computed with a
  reconfigured law, which is the total response latency :math:`t_{resp}` of
  eq. (14) in plant time (evidence gathering, decision and one sample of
  actuation);
* ``compute_*``: the measured wall time per step of :math:`t_{proc}`,
  :math:`t_{inference}`, :math:`t_{act}` and their sum (eq. 14 as computing
  time), median and 99th percentile, and the fraction of steps over a 1 ms
  (1 kHz) budget; ``cpu_*`` the same for the thread's CPU time (without the
  operating system's preemptions);
* with the paired fault-free run (``healthy=``): its IAE over the same
  window, the noise floor of the loop, and ``iae_excess`` = IAE minus it
  (the fault's own cost; negative when the reconfigured loop tracks better
  than the healthy one, e.g. on a less noisy virtual sensor).

:func:`run_response_benchmark` runs fault class x diagnoser x {no
reconfiguration, reconfiguration, oracle} on seeded scenarios
(:data:`BENCHMARK_FAULTS`) and returns one row (a dict) per run;
:func:`response_table` and :func:`criteria` summarise them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from fdi._validation import check_in_range
from fdi.control import speed_controller
from fdi.diagnosis.bank import motor_diagnoser
from fdi.diagnosis.streaming import OracleDiagnoser
from fdi.exceptions import ParameterError
from fdi.faults import CLASS_NAMES, Fault
from fdi.metrics import detection_delay
from fdi.plants.dc_motor import DCMotor
from fdi.reconfiguration.loop import LoopScenario, simulate_closed_loop
from fdi.reconfiguration.policies import NoReconfiguration, default_policy
from fdi.simulate import simulate

__all__ = [
    "BENCHMARK_FAULTS",
    "benchmark_scenario",
    "calibrate_motor_diagnoser",
    "criteria",
    "response_metrics",
    "response_table",
    "run_response_benchmark",
    "run_response_case",
]

#: Faults of the benchmark, per class (onset set by the scenario).
BENCHMARK_FAULTS: dict[int, dict[str, Any]] = {
    1: {"kind": "actuator", "target": "drive", "mode": "loss", "magnitude": 0.4},
    2: {"kind": "sensor", "target": "speed", "mode": "bias", "magnitude": 0.05},
    3: {"kind": "mechanical", "target": "load", "mode": "step", "magnitude": 0.3},
    4: {"kind": "electrical", "target": "supply", "mode": "sag", "magnitude": 0.3},
    5: {"kind": "software", "target": "speed", "mode": "frozen", "magnitude": None},
}

#: Benchmark operating point: fractions of the rated speed and torque.
_SETPOINT = 0.5
_LOAD = 0.2
_BUDGET_NS = 1_000_000  # 1 kHz


def response_metrics(
    result: Any, onset: float | None = None, *, band: float = 0.02, healthy: Any = None
) -> dict[str, float]:
    """Response metrics of a closed-loop run after the fault onset (module docstring).

    Parameters
    ----------
    result : ClosedLoopResult
        The run.
    onset : float, optional
        Onset time in s; default the earliest fault onset of the run (a run
        without faults needs it).
    band : float
        Relative half width of the recovery band (0.02: +-2 %).
    healthy : ClosedLoopResult, optional
        The paired fault-free run (same scenario, seed and controller).

    Returns
    -------
    dict of str to float
        Times in seconds, IAE in rad, ISE in rad^2/s, peak deviation in
        rad/s, compute times in microseconds; ``inf`` for an event that never
        happened, ``nan`` where a metric does not apply (isolation without a
        fault).
    """
    for name in ("t", "speed", "reference", "diagnosis", "events", "compute_ns", "fs"):
        if not hasattr(result, name):
            raise TypeError(f"result must be a ClosedLoopResult; found {type(result).__name__}")
    band = check_in_range("band", band, 1e-9, 1.0)
    fs = float(result.fs)
    if onset is None:
        if not result.faults:
            raise ParameterError("onset is required for a run without faults; found None")
        onset = min(f.onset for f in result.faults)
    t = result.t
    if not 0.0 <= onset <= t[-1]:
        raise ParameterError(f"onset must lie in [0, {t[-1]:g}] s; found {onset!r}")
    k0 = round(onset * fs)
    e = result.reference[k0:] - result.speed[k0:]
    ae = np.abs(e)
    out: dict[str, float] = {
        "iae": float(ae.sum() / fs),
        "ise": float((e * e).sum() / fs),
        "peak_deviation": float(ae.max()),
    }
    outside = ae > band * np.abs(result.reference[k0:])
    if not outside.any():
        out["recovery_time"] = 0.0
    elif outside[-1]:
        out["recovery_time"] = math.inf
    else:
        last = int(np.flatnonzero(outside)[-1])
        out["recovery_time"] = (last + 1) / fs
    diag = result.diagnosis
    out["detection_delay"] = detection_delay(diag != 0, k0, fs)
    after_onset = diag[k0:]
    shown = after_onset[after_onset != 0]
    out["first_class"] = float(shown[0]) if shown.size else 0.0
    failure = getattr(result, "meta", {}).get("diagnoser_failure")
    out["diagnoser_failed"] = 0.0 if failure is None else 1.0
    true_class = int(result.labels[k0]) if k0 < result.labels.size else 0
    if true_class == 0:
        out["isolation_delay"] = math.nan
    else:
        out["isolation_delay"] = detection_delay(diag == true_class, k0, fs)
    rec = [ev.sample for ev in result.events if ev.kind == "reconfiguration"]
    after = [s for s in rec if s > k0]
    out["reconfiguration_delay"] = (min(after) - k0) / fs if after else math.inf
    out["t_resp_plant"] = out["reconfiguration_delay"]
    out["reconfigurations_before_onset"] = float(sum(1 for s in rec if s <= k0))
    ns = np.asarray(result.compute_ns, dtype=float)
    total = ns.sum(axis=1)
    for j, part in enumerate(("proc", "inference", "act")):
        out[f"compute_{part}_median_us"] = float(np.median(ns[:, j]) / 1e3)
    out["compute_median_us"] = float(np.median(total) / 1e3)
    out["compute_p99_us"] = float(np.percentile(total, 99) / 1e3)
    out["compute_over_1khz"] = float(np.mean(total > _BUDGET_NS))
    cpu = getattr(result, "cpu_ns", None)
    if cpu is not None:
        c = np.asarray(cpu, dtype=float)
        out["cpu_median_us"] = float(np.median(c) / 1e3)
        out["cpu_p99_us"] = float(np.percentile(c, 99) / 1e3)
        out["cpu_over_1khz"] = float(np.mean(c > _BUDGET_NS))
    if healthy is not None:
        eh = healthy.reference[k0:] - healthy.speed[k0:]
        out["iae_healthy"] = float(np.abs(eh).sum() / fs)
        out["iae_excess"] = out["iae"] - out["iae_healthy"]
    return out


def calibrate_motor_diagnoser(
    motor: Any,
    fs: float,
    *,
    records: int = 20,
    duration: float = 5.0,
    snr_db: float = 30.0,
    false_alarm_rate: float = 1e-4,
    seed: int = 1000,
) -> Any:
    """Return the model-based diagnoser calibrated on fault-free closed-loop records.

    ``records`` runs of ``duration`` s of the benchmark operating point under
    the motor's nominal PI controller (:func:`fdi.simulate.simulate`, seeds
    ``seed, seed + 1, ...``, disjoint from the benchmark's), then
    :func:`~fdi.diagnosis.bank.motor_diagnoser`.
    """
    p = motor.params
    healthy = [
        simulate(
            motor,
            duration=duration,
            fs=fs,
            snr_db=snr_db,
            controller=speed_controller(motor, fs),
            setpoint=_SETPOINT * p.w_rated,
            load=_LOAD * p.T_rated,
            seed=seed + s,
        )
        for s in range(records)
    ]
    return motor_diagnoser(motor, fs, healthy, false_alarm_rate=false_alarm_rate)


def benchmark_scenario(
    motor: Any,
    fault_class: int,
    seed: int,
    fs: float,
    snr_db: float,
    duration: float,
    onset: float,
) -> LoopScenario:
    """Build the closed-loop scenario of one case of the response benchmark.

    Parameters
    ----------
    motor : DCMotor
        The plant; its rated speed and torque scale the setpoint and the load.
    fault_class : int
        0 (fault-free) or a key of :data:`BENCHMARK_FAULTS`.
    seed : int
        Scenario seed (noise and fault draws).
    fs, snr_db, duration, onset : float
        Sampling rate (Hz), measurement SNR (dB), run length and fault onset (s).

    Returns
    -------
    LoopScenario
        Constant setpoint and load, the class's benchmark fault at ``onset``.
    """
    p = motor.params
    faults: tuple[Fault, ...] = ()
    if fault_class != 0:
        faults = (Fault(onset=onset, **BENCHMARK_FAULTS[fault_class]),)
    return LoopScenario(
        duration=duration,
        fs=fs,
        setpoint=_SETPOINT * p.w_rated,
        load=_LOAD * p.T_rated,
        faults=faults,
        snr_db=snr_db,
        seed=seed,
    )


def run_response_case(
    motor: Any,
    fault_class: int,
    seed: int,
    diagnosers: Mapping[str, Any],
    *,
    fs: float = 2000.0,
    snr_db: float = 30.0,
    duration: float = 1.0,
    onset: float = 0.5,
    policy: Callable[[], Any] | None = None,
    controller: Callable[[], Any] | None = None,
) -> dict[str, Any]:
    """All arms of one (class, seed): the results by arm name, and the paired healthy run.

    Returns a dict with keys ``"healthy"``, ``"oracle"`` and, per
    diagnoser name ``d``, ``"none/d"`` and ``"reconfigure/d"``, each a
    :class:`~fdi.reconfiguration.loop.ClosedLoopResult`, and ``"scenario"``.
    ``policy`` and ``controller`` are factories (default
    :func:`~fdi.reconfiguration.policies.default_policy` and the motor's
    nominal PI).
    """
    if fault_class not in (0, *BENCHMARK_FAULTS):
        raise ParameterError(
            f"fault_class must be 0 or one of {sorted(BENCHMARK_FAULTS)}; found {fault_class!r}"
        )
    if not diagnosers:
        raise ParameterError("diagnosers must name at least one diagnoser; found none")
    make_policy = default_policy if policy is None else policy

    def make_controller() -> Any:
        return speed_controller(motor, fs) if controller is None else controller()

    sc = benchmark_scenario(motor, fault_class, seed, fs, snr_db, duration, onset)
    sigma = sc.noise_std(motor)
    out: dict[str, Any] = {"scenario": sc}

    def run(diag: Any, pol: Any, scen: Any) -> Any:
        return simulate_closed_loop(motor, make_controller(), diag, pol, scen, noise_std=sigma)

    out["healthy"] = run(OracleDiagnoser((), fs, sc.n), NoReconfiguration(), sc.without_faults())
    for name, diag in diagnosers.items():
        out[f"none/{name}"] = run(diag, NoReconfiguration(), sc)
        out[f"reconfigure/{name}"] = run(diag, make_policy(), sc)
    out["oracle"] = run(OracleDiagnoser(sc.faults, fs, sc.n), make_policy(), sc)
    return out


def run_response_benchmark(
    seeds: Sequence[int] = (0, 1, 2),
    quick: bool = False,
    *,
    motor: Any = None,
    fs: float = 2000.0,
    snr_db: float = 30.0,
    classes: Sequence[int] = (0, 1, 2, 3, 4, 5),
    diagnosers: Mapping[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """Fault class x diagnoser x {none, reconfigure, oracle} (module docstring).

    LoopScenario: the maxon RE 40 at half its rated speed against a fifth of its
    rated torque (constant setpoint and load), SNR ``snr_db``, the fault of
    :data:`BENCHMARK_FAULTS` at 0.5 s, metrics over the 0.5 s after it
    (``quick``: 0.3 s after an onset at 0.3 s and half the calibration data).

    Parameters
    ----------
    seeds : sequence of int
        LoopScenario seeds (profiles and noise).
    quick : bool
        Shorter runs and calibration, for smoke tests.
    motor : DCMotor, optional
        Default ``DCMotor()``.
    fs, snr_db : float
        Sampling rate and SNR.
    classes : sequence of int
        Fault classes (0: healthy runs, for false reconfigurations).
    diagnosers : mapping of str to diagnoser, optional
        Streaming diagnosers by name; default ``{"model-based":
        calibrate_motor_diagnoser(...)}``.  A learned model enters through
        :class:`~fdi.diagnosis.streaming.ProbaDiagnoser`.

    Returns
    -------
    list of dict
        One row per run: ``fault_class``, ``class_name``, ``fault``,
        ``diagnoser``, ``arm`` (``none``, ``reconfigure`` or ``oracle``),
        ``seed`` and the :func:`response_metrics`.
    """
    motor = DCMotor() if motor is None else motor
    if diagnosers is None:
        # 11 x (5 s - warm-up) > 1e5 healthy samples: the least a 1e-4 threshold rests on.
        cal = {"records": 11} if quick else {}
        diagnosers = {"model-based": calibrate_motor_diagnoser(motor, fs, snr_db=snr_db, **cal)}
    duration, onset = (0.6, 0.3) if quick else (1.0, 0.5)
    rows: list[dict[str, Any]] = []
    for c in classes:
        spec = (
            "none"
            if c == 0
            else "/".join(str(BENCHMARK_FAULTS[c][k]) for k in ("kind", "target", "mode"))
        )
        mag = None if c == 0 else BENCHMARK_FAULTS[c]["magnitude"]
        if mag is not None:
            spec += f" {mag:g}"
        for seed in seeds:
            res = run_response_case(
                motor, c, seed, diagnosers, fs=fs, snr_db=snr_db, duration=duration, onset=onset
            )
            healthy = res["healthy"]
            for key, r in res.items():
                if key in ("scenario", "healthy"):
                    continue
                arm, _, dname = key.partition("/")
                row: dict[str, Any] = {
                    "fault_class": c,
                    "class_name": CLASS_NAMES[c],
                    "fault": spec,
                    "diagnoser": dname or "oracle",
                    "arm": arm,
                    "seed": seed,
                }
                row.update(response_metrics(r, onset, healthy=healthy))
                rows.append(row)
    return rows


def _median(rows: list[dict[str, Any]], key: str) -> float:
    vals = np.array([r[key] for r in rows], dtype=float)
    if np.all(np.isnan(vals)):
        return math.nan
    return float(np.nanmedian(vals))


def _fmt(x: float, scale: float = 1.0, digits: int = 3) -> str:
    if math.isnan(x):
        return "-"
    if math.isinf(x):
        return "never"
    return f"{x * scale:.{digits}g}"


def response_table(rows: Sequence[dict[str, Any]]) -> str:
    """Markdown table of the medians over seeds, one line per (class, diagnoser, arm).

    The headline is the fault's own IAE, the excess over the paired fault-free
    run (``iae_excess``; ``-`` without one); the whole IAE is beside it.
    """
    rows = list(rows)
    if not rows:
        raise ParameterError("rows must hold at least one benchmark row; found none")
    groups: dict[tuple[int, str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["fault_class"], r["arm"], r["diagnoser"]), []).append(r)
    order = {"none": 0, "reconfigure": 1, "oracle": 2}
    head = (
        "| class | fault | arm | diagnoser | fault's IAE (rad) | whole IAE (rad) | ISE | "
        "peak (rad/s) | recovery (ms) | detect (ms) | isolate (ms) | t_resp plant (ms) | "
        "compute median / p99 (us) | seeds |"
    )
    lines = [head, "|" + "---|" * 14]
    for key in sorted(groups, key=lambda k: (k[0], order.get(k[1], 9), k[2])):
        g = groups[key]
        r0 = g[0]
        excess = _median(g, "iae_excess") if "iae_excess" in r0 else math.nan
        lines.append(
            f"| {r0['fault_class']} {r0['class_name']} | {r0['fault']} | {r0['arm']} | "
            f"{r0['diagnoser']} | {_fmt(excess)} | {_fmt(_median(g, 'iae'))} | "
            f"{_fmt(_median(g, 'ise'))} | {_fmt(_median(g, 'peak_deviation'))} | "
            f"{_fmt(_median(g, 'recovery_time'), 1e3)} | "
            f"{_fmt(_median(g, 'detection_delay'), 1e3)} | "
            f"{_fmt(_median(g, 'isolation_delay'), 1e3)} | "
            f"{_fmt(_median(g, 't_resp_plant'), 1e3)} | "
            f"{_fmt(_median(g, 'compute_median_us'))} / {_fmt(_median(g, 'compute_p99_us'))} | "
            f"{len(g)} |"
        )
    return "\n".join(lines)


def criteria(
    rows: Sequence[dict[str, Any]], diagnoser: str | None = None
) -> dict[int, dict[str, Any]]:
    """Return the acceptance numbers per fault class (medians over seeds).

    For each class with a fault, on the fault's own IAE (the excess over the
    paired fault-free run, the headline): ``cut_excess`` = 1 -
    excess(reconfigure) / excess(none) and ``ratio_oracle_excess`` =
    excess(reconfigure) / excess(oracle); on the whole IAE, beside it:
    ``cut`` and ``ratio_oracle``.  A ratio whose denominator is not positive
    (e.g. an oracle on a virtual sensor that tracks better than the healthy
    loop) is undefined: NaN.  The diagnoser is the best one (lowest median
    excess IAE of its reconfigured runs; the whole IAE where rows have no
    excess) unless ``diagnoser`` names one; ``worse_than_none`` lists the
    diagnosers whose reconfigured median excess IAE is above that of no
    reconfiguration, and ``t_resp`` the median plant time from onset to
    the reconfigured command per diagnoser (s; ``inf`` if never).
    """
    rows = list(rows)
    out: dict[int, dict[str, Any]] = {}
    for c in sorted({r["fault_class"] for r in rows if r["fault_class"] != 0}):
        rc = [r for r in rows if r["fault_class"] == c]
        names = sorted({r["diagnoser"] for r in rc if r["arm"] == "reconfigure"})
        if diagnoser is not None:
            names = [n for n in names if n == diagnoser]
        if not names:
            continue
        key = "iae_excess" if all("iae_excess" in r for r in rc) else "iae"

        def arm(a: str, n: str, rc: list[dict[str, Any]] = rc) -> list[dict[str, Any]]:
            return [r for r in rc if r["arm"] == a and r["diagnoser"] == n]

        iae = {n: _median(arm("reconfigure", n), key) for n in names}
        best = min(names, key=iae.__getitem__)
        worse = [n for n in names if iae[n] > _median(arm("none", n), key)]
        t_resp = {n: _median(arm("reconfigure", n), "t_resp_plant") for n in names}
        rec = [r for r in rc if r["arm"] == "reconfigure" and r["diagnoser"] == best]
        none = [r for r in rc if r["arm"] == "none" and r["diagnoser"] == best]
        orc = [r for r in rc if r["arm"] == "oracle"]
        v: dict[str, Any] = {"diagnoser": best, "worse_than_none": worse, "t_resp": t_resp}
        for suffix, key in (("", "iae"), ("_excess", "iae_excess")):
            if not all(key in r for r in rec + none + orc):
                continue
            a, b, o = _median(rec, key), _median(none, key), _median(orc, key)
            # A ratio of costs needs positive costs: an excess IAE <= 0 (the arm
            # tracks at least as well as the healthy loop) leaves it undefined.
            v[f"cut{suffix}"] = 1.0 - a / b if b > 0 else math.nan
            v[f"ratio_oracle{suffix}"] = a / o if o > 0 else math.nan
        out[c] = v
    return out
