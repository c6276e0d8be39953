"""Reconfiguration response of the DC-motor speed loop: fault class x diagnoser x policy arm.

For every fault class (healthy, actuator loss, speed-sensor bias, load step,
supply sag, frozen speed reading) and seed, the closed loop of
``fdi.reconfiguration.simulate_closed_loop`` runs three ways on the same
noise: no reconfiguration (the diagnoser runs, the law never changes),
reconfiguration triggered by each diagnoser, and the oracle (perfect
diagnosis at the onset, same policies).  The diagnosers are the model-based
residual bank (with the directional virtual-sensor residual) and, with
``--learned``, classifiers of the harness's registry trained on closed-loop
records of other seeds (``fdi.bench.closed_loop.learned_diagnoser``) that
decide every sample through their streaming ``update``
(``fdi.diagnosis.ProbaDiagnoser``: the LSTM-FNN's exact streaming kernel,
its stream restarted every 0.1 s; the SVM's ring buffer with incremental
window features), a new class reported after a number of
agreeing samples calibrated on held-out records.  Metrics after the onset:
the fault's own IAE (the excess over the paired fault-free run, the
headline) and the whole IAE beside it, ISE, peak deviation, recovery into a
+-2 % band, onset to detection / isolation / control change (t_resp of eq. 14
in plant time), and the measured compute time per step.  The logic lives in
``fdi.reconfiguration.response``; this is the command line.  The last block
states each target (loop compute, t_resp, IAE cuts, the sensor bias, no
diagnoser worse than none) as met or not.

Run::

    python benchmarks/reconfiguration_response.py              # 5 seeds
    python benchmarks/reconfiguration_response.py --quick      # 1 seed, short runs, less training
    python benchmarks/reconfiguration_response.py --figure reconfiguration.png
    python benchmarks/reconfiguration_response.py --learned ""           # model-based only
    python benchmarks/reconfiguration_response.py --learned knn,svm

The learned diagnosers are trained on the benchmark's own faults at its
operating point (seeds 5000..5007; scored on held-out seeds 5100..5103): they
see the test distribution in training, the model-based diagnoser only
fault-free data.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from fdi.bench.closed_loop import DEFAULT_LEARNED
from fdi.plants import DCMotor
from fdi.reconfiguration import (
    BENCHMARK_FAULTS,
    calibrate_motor_diagnoser,
    criteria,
    response_table,
    run_response_benchmark,
    run_response_case,
)

FS = 2000.0


def _learned(
    names: str, motor: DCMotor, quick: bool
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Train the comma-separated registry methods ``names`` on closed-loop records."""
    from fdi.bench.closed_loop import train_learned_diagnosers

    methods = [n.strip() for n in names.split(",") if n.strip()]
    return train_learned_diagnosers(methods, motor, FS, quick=quick)


def _figure(path: Path, motor: DCMotor, diagnoser: Any, seed: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    classes = sorted(BENCHMARK_FAULTS)
    fig, axes = plt.subplots(3, len(classes), figsize=(4.2 * len(classes), 8.5), sharex=True)
    for j, c in enumerate(classes):
        res = run_response_case(motor, c, seed, {"model-based": diagnoser}, fs=FS)
        none, rec = res["none/model-based"], res["reconfigure/model-based"]
        t = none.t
        spec = BENCHMARK_FAULTS[c]
        ax = axes[0, j]
        ax.plot(t, none.reference, "k--", lw=0.8, label="reference")
        ax.plot(t, none.speed, lw=0.8, label="no reconfiguration")
        ax.plot(t, rec.speed, lw=0.8, label="reconfiguration")
        ax.set_title(f"{c} {spec['kind']}/{spec['target']}/{spec['mode']}", fontsize=9)
        ax.set_ylabel("speed (rad/s)")
        ax.set_ylim(0.0, 1.6 * float(np.max(none.reference)))
        ax = axes[1, j]
        ax.plot(t, none.command, lw=0.6, label="no reconfiguration")
        ax.plot(t, rec.command, lw=0.6, label="reconfiguration")
        ax.set_ylabel("command (V)")
        ax = axes[2, j]
        ax.step(t, none.labels, where="post", lw=1.2, label="true class")
        ax.step(t, rec.diagnosis, where="post", lw=0.8, label="diagnosis")
        for ev in rec.events_of("reconfiguration"):
            ax.axvline(ev.time, color="r", lw=0.5)
        ax.set_ylabel("class")
        ax.set_xlabel("time (s)")
        ax.set_xlim(0.4, 0.7)
    axes[0, 0].legend(fontsize=7)
    axes[1, 0].legend(fontsize=7)
    axes[2, 0].legend(fontsize=7)
    fig.suptitle(
        f"DC motor speed loop, SNR 30 dB, seed {seed}: faults at 0.5 s (red: control changes)"
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _diagnoser_summary(name: str, rows: list[dict[str, Any]]) -> str:
    """Delays over the faulty runs, false diagnoses and compute per step of one diagnoser."""
    mine = [r for r in rows if r["diagnoser"] == name]
    faulty = [r for r in mine if r["fault_class"] != 0]
    healthy = [r for r in mine if r["fault_class"] == 0]
    parts = [f"  {name}:"]
    if faulty:
        det = np.array([r["detection_delay"] for r in faulty])
        iso = np.array([r["isolation_delay"] for r in faulty])
        parts.append(
            f"detection delay median {1e3 * np.median(det):.1f} ms (detected "
            f"{100 * np.mean(np.isfinite(det)):.0f} % of runs), isolation delay median "
            f"{1e3 * np.median(iso):.1f} ms (isolated {100 * np.mean(np.isfinite(iso)):.0f} %);"
        )
    if healthy:
        false = np.mean([np.isfinite(r["detection_delay"]) for r in healthy])
        parts.append(f"healthy runs with a fault diagnosed after t0: {100 * false:.0f} %;")

    def med(key: str) -> float:
        return float(np.median([r[key] for r in mine]))

    parts.append(
        f"compute per step (wall, median over runs): median {med('compute_median_us'):.1f} us, "
        f"p99 {med('compute_p99_us'):.1f} us (worst run "
        f"{max(r['compute_p99_us'] for r in mine):.1f} us), inference part median "
        f"{med('compute_inference_median_us'):.1f} us; thread CPU p99 {med('cpu_p99_us'):.1f} us"
    )
    return " ".join(parts)


def _num(x: float) -> str:
    return "undefined" if not math.isfinite(x) else f"{x:.3f}"


def _met(ok: bool) -> str:
    return "met" if ok else "NOT met"


def _targets(rows: list[dict[str, Any]], names: list[str]) -> list[str]:
    """State each target of the benchmark as met or not, with its numbers."""
    out = []

    def runs(**kw: Any) -> list[dict[str, Any]]:
        return [r for r in rows if all(r[k] == v for k, v in kw.items())]

    for name in names:
        mine = runs(diagnoser=name)
        p99 = float(np.median([r["compute_p99_us"] for r in mine]))
        med = float(np.median([r["compute_median_us"] for r in mine]))
        cpu = float(np.median([r["cpu_p99_us"] for r in mine]))
        line = (
            f"loop compute per sample, {name}: median {med:.1f} us, p99 {p99:.1f} us "
            f"(median over runs; thread CPU p99 {cpu:.1f} us)"
        )
        if name in ("model-based", "lstm-fnn"):
            line += f": p99 <= 100 us {_met(p99 <= 100.0)}"
        out.append(line)
    faulty = sorted({r["fault_class"] for r in rows if r["fault_class"] != 0})
    # Classes whose policy changes the law (the oracle's t_resp is finite): a policy that
    # keeps the nominal law (the load step's) has no t_resp.
    acting = [
        c
        for c in faulty
        if math.isfinite(
            float(np.median([r["t_resp_plant"] for r in runs(arm="oracle", fault_class=c)]))
        )
    ]
    for name, limit, classes in (
        ("lstm-fnn", 15.0, acting),
        ("model-based", 3.0, [c for c in (1, 2, 4, 5) if c in acting]),
    ):
        if name not in names:
            continue
        per = {
            c: 1e3
            * float(
                np.median(
                    [
                        r["t_resp_plant"]
                        for r in runs(diagnoser=name, arm="reconfigure", fault_class=c)
                    ]
                )
            )
            for c in classes
        }
        text = ", ".join(f"{c}: {v:.1f}" for c, v in per.items())
        ok = all(v <= limit for v in per.values())
        out.append(f"t_resp {name} (ms) per class {text}: <= {limit:g} ms {_met(ok)}")
    if "model-based" in names:
        cuts = []
        for c in [c for c in (1, 2, 4, 5) if c in faulty]:
            for rec in runs(diagnoser="model-based", arm="reconfigure", fault_class=c):
                none = runs(diagnoser="model-based", arm="none", fault_class=c, seed=rec["seed"])
                b = none[0]["iae_excess"]
                cuts.append((c, rec["seed"], 1.0 - rec["iae_excess"] / b if b > 0 else math.nan))
        worst = min(cuts, key=lambda x: x[2] if math.isfinite(x[2]) else -math.inf)
        ok = all(math.isfinite(x[2]) and x[2] >= 0.8 for x in cuts)
        out.append(
            "model-based cut of the fault's own IAE on classes 1, 2, 4, 5, every seed: worst "
            f"{_num(worst[2])} (class {worst[0]}, seed {worst[1]}): >= 0.8 {_met(ok)}"
        )
        sensor = runs(diagnoser="model-based", arm="reconfigure", fault_class=2)
        if sensor:
            iso = 1e3 * float(np.median([r["isolation_delay"] for r in sensor]))
            first = [int(r["first_class"]) for r in sensor]
            whole = float(np.median([r["iae"] for r in sensor]))
            orc = float(np.median([r["iae"] for r in runs(arm="oracle", fault_class=2)]))
            ok = iso <= 2.0 and all(f == 2 for f in first) and whole <= 2.0 * orc
            out.append(
                f"speed-sensor bias, model-based: isolated in {iso:.1f} ms, first class per "
                f"seed {first}, whole IAE {whole:.4f} = {whole / orc:.2f}x the oracle's: "
                f"isolated as a sensor fault first, <= 2 ms, <= 2x {_met(ok)}"
            )
    worse = []
    for c in faulty:
        for name in names:
            key = "iae_excess"
            a = float(
                np.median([r[key] for r in runs(diagnoser=name, arm="reconfigure", fault_class=c)])
            )
            b = float(np.median([r[key] for r in runs(diagnoser=name, arm="none", fault_class=c)]))
            if a > b:
                worse.append(f"{name} on class {c} ({a:.3f} > {b:.3f})")
    out.append(
        "no diagnoser makes a class worse than no reconfiguration (fault's own IAE): "
        + (_met(True) if not worse else _met(False) + ": " + "; ".join(worse))
    )
    failed = [r for r in rows if r.get("diagnoser_failed")]
    out.append(
        f"runs in which a diagnoser failed (loop fell back to the nominal law): {len(failed)}"
    )
    return out


def _clean(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return v


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=5, help="scenario seeds (default 5)")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="1 seed, short runs, half the learned diagnosers' training and held-out records",
    )
    parser.add_argument("--figure", type=Path, default=None, help="write the figure (PNG)")
    parser.add_argument("--json", type=Path, default=None, help="write the rows as JSON")
    parser.add_argument(
        "--learned",
        default=DEFAULT_LEARNED,
        metavar="NAMES",
        help=(
            "comma-separated registry names of learned diagnosers to train on closed-loop "
            f"records and add next to the model-based one (default {DEFAULT_LEARNED!r}; "
            "'' for none; params: fdi.bench.closed_loop.LEARNED_PARAMS)"
        ),
    )
    args = parser.parse_args(argv)
    start = time.perf_counter()
    motor = DCMotor()
    seeds = (0,) if args.quick else tuple(range(args.seeds))
    diag = calibrate_motor_diagnoser(motor, FS, records=11 if args.quick else 20)
    learned, infos = _learned(args.learned, motor, args.quick)
    diagnosers = {"model-based": diag, **learned}
    t_bench = time.perf_counter()
    rows = run_response_benchmark(
        seeds=seeds, quick=args.quick, motor=motor, fs=FS, diagnosers=diagnosers
    )
    t_bench = time.perf_counter() - t_bench
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, python "
        f"{platform.python_version()}; DC motor maxon RE 40, fs {FS:g} Hz, SNR 30 dB, "
        f"{len(seeds)} seed(s); medians over seeds"
    )
    for info in infos:
        recall = ", ".join(f"{c}: {v:.2f}" for c, v in info["heldout_recall"].items())
        delays = ", ".join(
            f"{c}: {1e3 * v:.0f}" for c, v in info["heldout_isolation_delay_s"].items()
        )
        print(
            f"learned {info['method']} {info['params'] or '(defaults)'}: trained on "
            f"{info['train_windows']} windows of {info['train_records']} closed-loop records "
            f"(seeds {info['seeds'][0]}..{info['seeds'][-1]}) in {info['train_time_s']:.1f} s "
            f"(records simulated in {info['simulate_time_s']:.1f} s); held-out window accuracy "
            f"{info['heldout_accuracy']:.3f} on {info['heldout_windows']} windows of "
            f"{info['heldout_records']} records (seeds {info['heldout_seeds'][0]}.."
            f"{info['heldout_seeds'][-1]}); recall per class {recall}; streaming isolation "
            f"delay on the held-out faulty records (median per class, ms) {delays}; window "
            f"{info['window']} samples (straddling windows: {info['straddle']}), "
            + (
                f"a decision every sample ({info['streams']} stream(s)"
                + (
                    f" restarted every {info['restart_every']} samples"
                    if info["restart_every"]
                    else ", ring buffer"
                )
                + f"), confirm {info['confirm']} samples at min_proba {info['min_proba']:g} "
                f"(held-out false-report rate {info['heldout_false_report_rate']:.2g} per "
                "fault-free sample)"
                if info["decide"] == "sample"
                else f"a decision every {info['hop']} samples, confirm {info['confirm']}"
            )
            + f", onset lag per class (samples) {info['onset_lag'] or 'none (window start)'}"
        )
    print(response_table(rows))
    print()
    print(
        "Per class, best diagnoser (lowest fault's IAE); cut = 1 - IAE(reconf)/IAE(none), "
        "ratio = IAE(reconf)/IAE(oracle), on the fault's own IAE, then on the whole IAE:"
    )
    for c, v in criteria(rows).items():
        parts = ", ".join(
            f"{k} {_num(v[k])}"
            for k in ("cut_excess", "ratio_oracle_excess", "cut", "ratio_oracle")
            if k in v
        )
        print(f"  class {c}: {v['diagnoser']}: {parts}")
    print()
    print("Per diagnoser, over its runs (none and reconfigure arms, all classes and seeds):")
    for name in diagnosers:
        print(_diagnoser_summary(name, rows))
    total = np.array([r["compute_median_us"] for r in rows])
    p99 = np.array([r["compute_p99_us"] for r in rows])
    over = np.array([r["compute_over_1khz"] for r in rows])
    cpu99 = np.array([r["cpu_p99_us"] for r in rows])
    cpu_over = np.array([r["cpu_over_1khz"] for r in rows])
    print(
        f"compute per step over all runs (wall): median of medians {np.median(total):.1f} us, "
        f"median p99 {np.median(p99):.1f} us, worst p99 {np.max(p99):.1f} us; "
        f"steps over the 1 ms (1 kHz) budget: {100 * np.mean(over):.3f} %"
    )
    print(
        f"  thread CPU time: median p99 {np.median(cpu99):.1f} us, worst p99 "
        f"{np.max(cpu99):.1f} us; steps over 1 ms: {100 * np.mean(cpu_over):.3f} % "
        f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores: the wall-time "
        "tail is the scheduler's)"
    )
    print()
    print("Targets (medians over seeds unless stated):")
    for line in _targets(rows, list(diagnosers)):
        print("  " + line)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(
            json.dumps([{k: _clean(v) for k, v in r.items()} for r in rows], indent=1)
        )
        print(f"rows written to {args.json}")
    if args.figure is not None:
        _figure(args.figure, motor, diag, seeds[0])
        print(f"figure written to {args.figure}")
    print(
        f"benchmark runs {t_bench:.1f} s; total {time.perf_counter() - start:.1f} s "
        f"(load average {os.getloadavg()[0]:.1f}: other jobs share the cores, timings inflated)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
