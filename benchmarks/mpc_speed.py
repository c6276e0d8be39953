"""MPC solve time per step against the 1 kHz budget, and against a problem rebuilt every step.

``fdi.reconfiguration.MPCController`` builds its quadratic programme once
with ``cvxpy.Parameter`` objects (DPP: canonicalised once) and re-solves it
each sample with OSQP, warm started, through one of two backends:
``"cvxpy"`` (``Problem.solve`` with the new parameter values) and ``"osqp"``
(the same canonical QP read once from cvxpy, its affine parameter maps probed
once, then only OSQP's vectors updated per step).  This benchmark runs the MPC
as the speed controller of the DC-motor closed loop (a setpoint step that
loads the current limit, SNR 30 dB) and reports, per backend,

1. the solve time per step (median, 99th percentile), wall time
   (``perf_counter_ns``) and the thread's CPU time (``thread_time_ns``, the
   wall time less the operating system's preemptions), and the loop's compute
   per step (observers + MPC + diagnoser), against the 1 ms (1 kHz) budget;
2. the peer: the same QP with the same numbers built as a fresh problem
   without parameters and solved cold (``warm_start=False``) at a subset of
   the steps, and the ratios; the solutions are compared.

Run::

    python benchmarks/mpc_speed.py
    python benchmarks/mpc_speed.py --fs 2000 --horizon 20
"""

from __future__ import annotations

import argparse
import os
import platform
import time
import warnings

import numpy as np

from fdi.control import MPCController
from fdi.diagnosis import OracleDiagnoser
from fdi.plants import DCMotor
from fdi.reconfiguration import LoopScenario, NoReconfiguration, simulate_closed_loop

BUDGET_US = 1000.0


def _stats(ns: list[int] | np.ndarray) -> tuple[float, float]:
    a = np.asarray(ns, dtype=float) / 1e3
    return float(np.median(a)), float(np.percentile(a, 99))


def _line(name: str, ns: list[int] | np.ndarray) -> str:
    med, p99 = _stats(ns)
    over = 100.0 * float(np.mean(np.asarray(ns, dtype=float) > BUDGET_US * 1e3))
    verdict = "meets" if p99 <= BUDGET_US else "misses"
    return (
        f"  {name:<34} median {med:8.1f} us  p99 {p99:8.1f} us  "
        f"(x{med / BUDGET_US:.2f} / x{p99 / BUDGET_US:.2f} of 1 ms: {verdict} it at p99, "
        f"{over:.1f} % of steps over)"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--fs", type=float, default=1000.0, help="loop rate in Hz (default 1000)")
    parser.add_argument("--horizon", type=int, default=10, help="MPC horizon in samples")
    parser.add_argument("--duration", type=float, default=1.0, help="closed-loop run, s")
    parser.add_argument("--peer-steps", type=int, default=100, help="steps solved by the peer")
    args = parser.parse_args(argv)
    motor = DCMotor()
    p = motor.params
    fs = args.fs
    i_lim = 2.0 * p.I_rated

    def setpoint(t: np.ndarray) -> np.ndarray:
        return np.where(t < 0.3, 0.3 * p.w_rated, 0.6 * p.w_rated)

    sc = LoopScenario(
        duration=args.duration, fs=fs, setpoint=setpoint, load=0.2 * p.T_rated, seed=0
    )
    warm = LoopScenario(duration=0.05, fs=fs, setpoint=0.3 * p.w_rated, load=0.2 * p.T_rated)
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, load average "
        f"{os.getloadavg()[0]:.1f}, python {platform.python_version()}; MPC horizon "
        f"{args.horizon} at {fs:g} Hz (sample period {1e6 / fs:.0f} us), OSQP"
    )
    medians: dict[str, float] = {}
    commands: dict[str, np.ndarray] = {}
    for backend in ("cvxpy", "osqp"):
        t0 = time.perf_counter()
        mpc = MPCController(motor, fs, horizon=args.horizon, current_limit=i_lim, backend=backend)
        build = time.perf_counter() - t0
        simulate_closed_loop(
            motor, mpc, OracleDiagnoser((), fs, warm.n), NoReconfiguration(), warm
        )
        res = simulate_closed_loop(
            motor, mpc, OracleDiagnoser((), fs, sc.n), NoReconfiguration(), sc
        )
        commands[backend] = res.command
        medians[backend] = _stats(mpc.solve_times_ns_)[0]
        print(
            f"backend {backend!r}: built in {build * 1e3:.0f} ms; {len(mpc.solve_times_ns_)} "
            f"solves, {mpc.failures_} failed; max |v| {np.max(np.abs(res.command)):.2f} V "
            f"(limit {p.V_rated:g}), max |i| {np.max(np.abs(res.current)):.2f} A "
            f"(soft limit {i_lim:.2f})"
        )
        print(_line("MPC solve, wall", mpc.solve_times_ns_))
        print(_line("MPC solve, thread CPU", mpc.solve_cpu_ns_))
        print(_line("loop step (all parts), wall", res.compute_ns.sum(axis=1)))
        print(_line("loop step (all parts), thread CPU", res.cpu_ns))
    diff = float(np.max(np.abs(commands["cvxpy"] - commands["osqp"])))
    print(
        f"same QP: largest command difference between the backends {diff:.2e} V; "
        f"speed-up osqp / cvxpy (median solve) {medians['cvxpy'] / medians['osqp']:.1f}x"
    )

    # Peer: the same numbers, a fresh problem per step (no Parameters), cold start.
    peer: list[int] = []
    gaps: list[float] = []
    steps = set(np.linspace(5, sc.n - 1, args.peer_steps).astype(int).tolist())
    mpc = MPCController(motor, fs, horizon=args.horizon, current_limit=i_lim)
    mpc.reset(u0=float(commands["cvxpy"][0]))
    rec = simulate_closed_loop(
        motor,
        MPCController(motor, fs, horizon=args.horizon, current_limit=i_lim),
        OracleDiagnoser((), fs, sc.n),
        NoReconfiguration(),
        sc,
    )
    ys = np.column_stack([rec.y[:, 0], rec.y[:, 2]])
    for k in range(sc.n):
        u_param = mpc.update(float(rec.reference[k]), ys[k])
        if k not in steps:
            continue
        t0 = time.perf_counter_ns()
        prob, v = mpc.fresh_problem()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            prob.solve(
                solver=mpc.solver,
                warm_start=False,
                eps_abs=mpc.eps,
                eps_rel=mpc.eps,
                max_iter=mpc.max_iter,
            )
        peer.append(time.perf_counter_ns() - t0)
        if v.value is not None:
            u_peer = min(max(float(v.value[0]) * p.V_rated, -p.V_rated), p.V_rated)
            gaps.append(abs(u_peer - u_param))
    med_p, p99_p = _stats(peer)
    idx = sorted(steps)
    med_w = _stats(np.asarray(mpc.solve_times_ns_)[idx])[0]
    print(
        f"peer (fresh problem without Parameters, cold start), {len(peer)} steps: "
        f"median {med_p:.0f} us, p99 {p99_p:.0f} us"
    )
    print(
        f"ratios (median): peer / cvxpy-parameterised {med_p / med_w:.1f}x, "
        f"peer / osqp backend {med_p / medians['osqp']:.0f}x; largest difference of the "
        f"applied command peer vs parameterised {max(gaps):.2e} V (solver tolerance)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
