"""Per-sample latency of the online diagnoser and batch residual throughput, against peers.

1. ``OnlineDiagnoser.update`` for the DC motor with two residual generators
   (Luenberger observer and Kalman filter on current and speed), a CUSUM on
   each and isolation from the alarm pattern: median and p99 per sample,
   measured with ``perf_counter_ns`` in a warm process, side by side with
   filterpy's ``KalmanFilter.predict()`` + ``update()`` alone on the same data.
2. Batch residuals of the Luenberger observer over a 10^6-sample record,
   side by side with ``control.forced_response`` on the same error system
   (``x+ = F x + G [u; y]``, ``r = H x + J [u; y]``).

Run::

    python benchmarks/online_latency.py
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import control
import numpy as np
from filterpy.kalman import KalmanFilter

from fdi.decision import CUSUM
from fdi.diagnosis.online import OnlineDiagnoser
from fdi.faults import Fault
from fdi.isolation import SignatureMatrix
from fdi.plants import DCMotor
from fdi.residuals import KalmanResidual, LuenbergerObserver, record_signals
from fdi.simulate import simulate

FS = 2000.0


def _percentiles(ns: list[int]) -> tuple[float, float]:
    a = np.asarray(ns, dtype=float) / 1e3
    return float(np.median(a)), float(np.percentile(a, 99))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--samples", type=int, default=100_000, help="streaming samples timed")
    parser.add_argument("--batch", type=int, default=1_000_000, help="batch record length")
    args = parser.parse_args(argv)
    motor = DCMotor()
    outs = ("current", "speed")
    healthy = [simulate(motor, duration=2.0, fs=FS, snr_db=30.0, seed=100 + s) for s in range(3)]
    Yh = np.concatenate([r.y[:, [0, 2]] for r in healthy])
    gens = [
        LuenbergerObserver(fs=FS, bandwidth_hz=50.0, outputs=outs).fit(motor),
        KalmanResidual(fs=FS, outputs=outs, whiten=True).fit(motor, Y=Yh),
    ]
    dets = []
    for g in gens:
        R = np.concatenate([g.residuals(*record_signals(r, g.model_)) for r in healthy])
        dets.append(CUSUM(drift=0.5, false_alarm_rate=1e-3).fit(R))
    sig = SignatureMatrix(
        [[1, 1, 0], [1, 0, 1]],
        residuals=["luenberger", "kalman"],
        faults=["a", "b", "c"],
        classes={"a": 1, "b": 2, "c": 3},
    )
    online = OnlineDiagnoser(gens, dets, signature=sig)
    # Half healthy, half with a speed-sensor bias: the timed path includes the
    # alarms and their isolation.
    fault = Fault(
        kind="sensor", target="speed", mode="bias", magnitude=0.03, onset=0.5 * args.samples / FS
    )
    rec = simulate(motor, duration=args.samples / FS, fs=FS, snr_db=30.0, seed=7, faults=[fault])
    U, Y = record_signals(rec, gens[0].model_)
    U_l, Y_l = U.tolist(), Y.tolist()

    # Warm up (JIT compile, caches), then time every call.
    for u, y in zip(U_l[:2000], Y_l[:2000], strict=True):
        online.update(u, y)
    online.reset()
    t_diag: list[int] = []
    alarms = 0
    clock = time.perf_counter_ns
    for u, y in zip(U_l, Y_l, strict=True):
        t0 = clock()
        c = online.update(u, y)
        t_diag.append(clock() - t0)
        alarms += c != 0

    m = gens[1].model_
    kf = KalmanFilter(dim_x=2, dim_z=2, dim_u=2)
    kf.F, kf.B, kf.H = m.A.copy(), m.B.copy(), m.C.copy()
    kf.Q, kf.R, kf.P = gens[1].Q_.copy(), gens[1].R_.copy(), gens[1].P_.copy()
    Ua, Ya = np.asarray(U), np.asarray(Y)
    for k in range(2000):
        kf.predict(u=Ua[k])
        kf.update(Ya[k])
    t_kf: list[int] = []
    for k in range(Ua.shape[0]):
        uk, yk = Ua[k], Ya[k]
        t0 = clock()
        kf.predict(u=uk)
        kf.update(yk)
        t_kf.append(clock() - t0)

    med_d, p99_d = _percentiles(t_diag)
    med_k, p99_k = _percentiles(t_kf)
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, "
        f"python {platform.python_version()}"
    )
    print(
        f"OnlineDiagnoser.update (Luenberger + Kalman + 2 CUSUM + isolation), "
        f"{len(t_diag)} samples ({alarms} with an alarm): median {med_d:.2f} us, "
        f"p99 {p99_d:.2f} us"
    )
    print(
        f"filterpy KalmanFilter.predict()+update() alone: median {med_k:.2f} us, "
        f"p99 {p99_k:.2f} us"
    )
    print(f"ratio filterpy / diagnoser (median): {med_k / med_d:.1f}x")

    # Batch residual throughput against python-control on the same error system.
    obs = gens[0]
    n = args.batch
    rng = np.random.default_rng(0)
    Ub = np.column_stack([rng.uniform(5, 20, n), rng.uniform(0, 0.05, n)])
    Yb = np.column_stack([rng.normal(1, 0.1, n), rng.normal(400, 10, n)])
    runs = []
    for _ in range(7):  # repeated: the first calls pay for fresh memory pages
        t0 = time.perf_counter()
        R = obs.residuals(Ub, Yb)
        runs.append(time.perf_counter() - t0)
    t_ours = float(np.median(runs))
    f = obs.form_
    err_sys = control.ss(f.F, f.G, f.H, f.J, obs.model_.dt)
    W = np.hstack([Ub, Yb])
    x0 = obs.initial_state(Ub[0], Yb[0])
    t0 = time.perf_counter()
    ref = control.forced_response(err_sys, U=W.T, X0=x0).outputs.T
    t_ctrl = time.perf_counter() - t0
    err = float(np.max(np.abs(R - ref)) / np.max(np.abs(ref)))
    print(
        f"batch residuals, {n} samples, median of 7 runs: {n / t_ours / 1e6:.1f} M samples/s "
        f"({t_ours:.3f} s; best {n / min(runs) / 1e6:.1f} M/s); "
        f"control.forced_response {n / t_ctrl / 1e6:.2f} M samples/s ({t_ctrl:.2f} s); "
        f"ratio {t_ctrl / t_ours:.0f}x; max relative difference {err:.1e}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
