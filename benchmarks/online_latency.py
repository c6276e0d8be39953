"""Per-sample latency of the online diagnoser and batch residual throughput, against peers.

1. ``OnlineDiagnoser.update`` for the DC motor with two residual generators
   (Luenberger observer and Kalman filter on current and speed), a CUSUM on
   each and isolation from the alarm pattern: median and p99 per sample,
   measured with ``perf_counter_ns`` in a warm process, side by side with
   filterpy's ``KalmanFilter.predict()`` + ``update()`` alone on the same data.
2. The public streaming steps on the same data (NumPy rows ``U[k]``,
   ``Y[k]``, as filterpy gets them): ``LuenbergerObserver.update`` and
   ``KalmanResidual.update`` alone, against filterpy, and the chain a user
   writes by hand (each generator's ``update`` then its CUSUM's ``update``),
   against the fused ``OnlineDiagnoser.update`` given the same rows and the
   lists of item 1.  The floor of the Python call overhead (an empty method
   with two arguments) is printed alongside.
3. Batch residuals of the Luenberger observer over a 10^6-sample record,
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
from typing import Any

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


class _Empty:
    def update(self, u: object, y: object) -> None:
        """Do nothing: the cost of a Python method call with two arguments."""


def _time_calls(f: Any, *columns: Any) -> list[int]:
    """Time ``f(*row)`` for every row of ``columns`` (nanoseconds per call)."""
    clock = time.perf_counter_ns
    out: list[int] = []
    for args in zip(*columns, strict=True):
        t0 = clock()
        f(*args)
        out.append(clock() - t0)
    return out


def _streaming_steps(
    gens: list[Any],
    dets: list[Any],
    online: OnlineDiagnoser,
    Ua: np.ndarray,
    Ya: np.ndarray,
    med_k: float,
    med_d: float,
    alarms: int,
) -> None:
    """Time the public ``update`` steps against filterpy and the fused step."""
    U_rows, Y_rows = list(Ua), list(Ya)  # float64 row views, as filterpy gets them
    names = ("LuenbergerObserver", "KalmanResidual")
    for name, g in zip(names, gens, strict=True):
        g.reset()
        _time_calls(g.update, U_rows[:2000], Y_rows[:2000])  # warm up
        g.reset()
        med, p99 = _percentiles(_time_calls(g.update, U_rows, Y_rows))
        print(f"{name}.update: median {med:.2f} us, p99 {p99:.2f} us")
        print(f"ratio filterpy / {name}.update: {med_k / med:.1f}x")
    g1, g2 = gens
    d1, d2 = dets

    def chain(u: np.ndarray, y: np.ndarray) -> None:
        d1.update(g1.update(u, y))
        d2.update(g2.update(u, y))

    def chain_alarms() -> int:
        for o in (g1, g2, d1, d2):
            o.reset()
        n = 0
        for u, y in zip(U_rows, Y_rows, strict=True):
            d1.update(g1.update(u, y))
            d2.update(g2.update(u, y))
            n += bool(d1.alarm_ or d2.alarm_)
        return n

    n_chain = chain_alarms()  # also the warm-up
    for o in (g1, g2, d1, d2):
        o.reset()
    clock = time.perf_counter_ns
    t_chain: list[int] = []
    for u, y in zip(U_rows, Y_rows, strict=True):
        t0 = clock()
        d1.update(g1.update(u, y))
        d2.update(g2.update(u, y))
        t_chain.append(clock() - t0)
    med_c, p99_c = _percentiles(t_chain)
    online.reset()
    _time_calls(online.update, U_rows[:2000], Y_rows[:2000])
    online.reset()
    med_a, p99_a = _percentiles(_time_calls(online.update, U_rows, Y_rows))
    print(
        "chain by hand (LuenbergerObserver.update -> CUSUM.update, KalmanResidual.update -> "
        f"CUSUM.update): median {med_c:.2f} us, p99 {p99_c:.2f} us per sample "
        f"({n_chain} samples with an alarm; diagnoser {alarms})"
    )
    print(
        f"OnlineDiagnoser.update on the same NumPy rows: median {med_a:.2f} us, p99 {p99_a:.2f} us"
    )
    print(f"chain / fused (NumPy rows both): {med_c / med_a:.2f}x")
    print(f"chain / fused (fused given lists, its fastest input): {med_c / med_d:.2f}x")
    # What part of the chain is Python's own call overhead (4 calls per sample).
    e = _Empty()
    d1.reset()
    med_e, _ = _percentiles(_time_calls(e.update, U_rows, Y_rows))
    r_rows = [g1.update(u, y) for u, y in zip(U_rows, Y_rows, strict=True)]
    med_d1, _ = _percentiles(_time_calls(d1.update, r_rows))
    # The compiled steps behind the two public updates, called bare (no checks, no copy).
    from fdi.decision import cusum as cusum_module
    from fdi.residuals import _lti

    g1.reset()
    g1.update(U_rows[0], Y_rows[0])  # started: the bare step below runs the filter
    buf_g, buf_d = g1._stream, d1._fast
    med_kg, _ = _percentiles(_time_calls(lambda u, y: _lti.STEP_ANY(buf_g, u, y), U_rows, Y_rows))
    med_kd, _ = _percentiles(_time_calls(lambda r: cusum_module._STEP_ANY(buf_d, r), r_rows))
    print(
        f"floor: an empty Python method call costs {med_e:.2f} us (timer included); "
        f"the bare compiled generator step {med_kg:.2f} us, CUSUM step {med_kd:.2f} us; "
        f"CUSUM.update alone {med_d1:.2f} us; the chain makes 4 such calls per sample, "
        "the fused diagnoser 1"
    )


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
    _streaming_steps(gens, dets, online, Ua, Ya, med_k, med_d, alarms)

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
