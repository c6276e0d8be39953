"""Can a winding-resistance fault be isolated apart from an actuator loss with this sensor set?

The DC-motor loop measures current, supply voltage, speed and temperature.  An
actuator loss scales the winding voltage (``i ~ (eta v - Ke w) / R``); a winding
resistance increase scales the whole current equation (``i ~ (v - Ke w) / R'``).
Both lower the current through the same equation, so the question is one of
information: over the samples after the onset, are the two faults' effects on
the current separable from each other within the measurement noise?

For each seed, at the reconfiguration benchmark's operating point (constant
setpoint 0.5 w_rated, load 0.2 T_rated, SNR 30 dB), the script

1. runs the closed loop (nominal PI, no reconfiguration) with a 40 % actuator
   loss and with a winding-resistance increase (default: doubled), and reports
   what the model-based diagnoser
   (``fdi.reconfiguration.calibrate_motor_diagnoser``) isolates each as;
2. computes, along the winding fault's own trajectory, the sensitivities of the
   next current sample to the two fault parameters (the exact ZOH current
   equation of the motor, differentiated numerically): ``s_eta`` (drive
   effectiveness) and ``s_R`` (winding resistance), and reports
   - their cosine over the first N samples after the onset (1 = the same
     direction: no record of these signals can tell the two apart),
   - the part of the winding fault's current signature orthogonal to every
     actuator-loss signature, in units of the current noise (the
     Gauss-Markov bound: the largest z a test of "winding, not actuator" can
     reach on N samples), and the samples needed for it to reach 3.

Run::

    python benchmarks/winding_isolation.py            # 5 seeds
    python benchmarks/winding_isolation.py --seeds 2
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import time

import numpy as np

from fdi.control import speed_controller
from fdi.diagnosis.streaming import OracleDiagnoser
from fdi.faults import CLASS_NAMES, Fault
from fdi.plants import DCMotor
from fdi.reconfiguration import LoopScenario, calibrate_motor_diagnoser, simulate_closed_loop
from fdi.reconfiguration.policies import NoReconfiguration

FS = 2000.0
ONSET = 0.5
WINDOWS = (10, 20, 40, 100, 400)


def _scenario(motor: DCMotor, fault: Fault | None, seed: int) -> LoopScenario:
    p = motor.params
    return LoopScenario(
        duration=1.0,
        fs=FS,
        setpoint=0.5 * p.w_rated,
        load=0.2 * p.T_rated,
        faults=() if fault is None else (fault,),
        snr_db=30.0,
        seed=seed,
    )


def _current_step(motor: DCMotor, i: float, w: float, v: float, load: float) -> float:
    """Next current of the exact ZOH model from (i, w) under voltage v and load."""
    sysd = motor.state_space(FS)
    A, B = np.asarray(sysd.A), np.asarray(sysd.B)
    return float(A[0, 0] * i + A[0, 1] * w + B[0, 0] * v + B[0, 1] * load)


def _sensitivities(motor: DCMotor, res: object, k0: int) -> tuple[np.ndarray, np.ndarray]:
    """d i_{k+1} / d eta and d i_{k+1} / d R along the run from the onset on."""
    p = motor.params
    dR = 1e-4 * p.R
    bumped = DCMotor(dataclasses.replace(p, R=p.R + dR))
    i, w = res.current, res.speed  # type: ignore[attr-defined]
    v, load = res.applied, res.load  # type: ignore[attr-defined]
    s_eta, s_R = [], []
    for k in range(k0, i.size - 1):
        base = _current_step(motor, i[k], w[k], v[k], load[k])
        s_eta.append(_current_step(motor, i[k], w[k], 1.001 * v[k], load[k]) - base)
        s_R.append(_current_step(bumped, i[k], w[k], v[k], load[k]) - base)
    return np.array(s_eta) / 1e-3, np.array(s_R) / dR


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=5, help="scenario seeds 0..N-1 (default 5)")
    parser.add_argument(
        "--loss", type=float, default=0.4, help="actuator loss fraction (default 0.4)"
    )
    parser.add_argument(
        "--resistance",
        type=float,
        default=1.0,
        help="winding resistance increase, a fraction (default 1.0: doubled)",
    )
    args = parser.parse_args(argv)
    start = time.perf_counter()
    motor = DCMotor()
    p = motor.params
    diag = calibrate_motor_diagnoser(motor, FS)
    r_mag = args.resistance
    faults = {
        "actuator loss": Fault(
            kind="actuator", target="drive", mode="loss", magnitude=args.loss, onset=ONSET
        ),
        "winding resistance": Fault(
            kind="electrical",
            target="winding",
            mode="resistance",
            magnitude=r_mag,
            onset=ONSET,
        ),
    }
    k0 = round(ONSET * FS)
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, python "
        f"{platform.python_version()}; DC motor maxon RE 40, fs {FS:g} Hz, SNR 30 dB; "
        f"actuator loss {args.loss:g} against winding resistance +{100 * r_mag:.0f} %"
    )
    cos: dict[int, list[float]] = {n: [] for n in WINDOWS}
    zperp: dict[int, list[float]] = {n: [] for n in WINDOWS}
    need: list[float] = []
    for seed in range(args.seeds):
        isolated = {}
        for name, f in faults.items():
            sc = _scenario(motor, f, seed)
            res = simulate_closed_loop(
                motor, speed_controller(motor, FS), diag, NoReconfiguration(), sc
            )
            post = res.diagnosis[k0:]
            nz = post[post != 0]
            first = int(nz[0]) if nz.size else 0
            isolated[name] = (first, int(post[-1]))
            if name == "winding resistance":
                oracle = simulate_closed_loop(
                    motor,
                    speed_controller(motor, FS),
                    OracleDiagnoser(sc.faults, FS, sc.n),
                    NoReconfiguration(),
                    sc,
                )
                s_eta, s_R = _sensitivities(motor, oracle, k0)
                sigma_i = float(oracle.meta["noise_std"][0])
                # The winding fault's effect on the current, delta_R * s_R, against the
                # best actuator-loss fit delta_eta * s_eta: the orthogonal rest over sigma.
                dR = r_mag * p.R
                for n in WINDOWS:
                    a, b = s_eta[:n], s_R[:n]
                    c = float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))
                    cos[n].append(c)
                    resid = dR * (b - (a @ b) / (a @ a) * a)
                    zperp[n].append(float(np.linalg.norm(resid) / sigma_i))
                z = [
                    float(
                        np.linalg.norm(
                            dR
                            * (
                                s_R[:n]
                                - (s_eta[:n] @ s_R[:n]) / (s_eta[:n] @ s_eta[:n]) * s_eta[:n]
                            )
                        )
                        / sigma_i
                    )
                    for n in range(2, s_eta.size + 1)
                ]
                reach = next((i + 2 for i, v in enumerate(z) if v >= 3.0), None)
                need.append(np.inf if reach is None else reach / FS)
        text = ", ".join(
            f"{name}: first {CLASS_NAMES[a] if a >= 0 else 'unknown'}, "
            f"end {CLASS_NAMES[b] if b >= 0 else 'unknown'}"
            for name, (a, b) in isolated.items()
        )
        print(f"seed {seed}: model-based diagnoser isolates {text}")
    print("current sensitivities to drive effectiveness and winding resistance (medians):")
    for n in WINDOWS:
        print(
            f"  first {n:4d} samples ({1e3 * n / FS:5.1f} ms): cosine "
            f"{np.median(cos[n]):.6f}, winding-not-actuator evidence "
            f"{np.median(zperp[n]):.2f} sigma"
        )
    print(
        "samples to 3 sigma of winding-not-actuator evidence (median over seeds): "
        f"{1e3 * float(np.median(need)):.1f} ms"
        if np.all(np.isfinite(need))
        else "winding-not-actuator evidence never reaches 3 sigma in the run for some seeds"
    )
    print(f"total {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
