"""Three-tank simulation speed against scipy's adaptive integrator.

``ThreeTank.run`` integrates the nonlinear mass balances with a fixed-step
RK4 (``oversample`` substeps per sample, inputs held over the sample).  The
peer is the same model integrated sample by sample with
``scipy.integrate.solve_ivp`` (RK45, ``rtol=1e-8``), the way a user without
the framework would write it.  The benchmark prints the time per simulated
sample of both, their ratio and the largest level difference.

Run::

    python benchmarks/three_tank_speed.py
    python benchmarks/three_tank_speed.py --samples 5000 --oversample 20
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
from scipy.integrate import solve_ivp

from fdi.plants.three_tank import ThreeTank


def _peer(plant: ThreeTank, u: np.ndarray, x0: np.ndarray) -> np.ndarray:
    x = np.empty((u.shape[0], 3))
    x[0] = x0
    for k in range(u.shape[0] - 1):
        sol = solve_ivp(
            lambda _t, h, q=u[k]: plant.derivative(h, q),
            (float(k), float(k + 1)),
            x[k],
            method="RK45",
            rtol=1e-8,
            atol=1e-10,
        )
        x[k + 1] = sol.y[:, -1]
    return x


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=2000, help="samples at fs = 1 Hz")
    parser.add_argument("--oversample", type=int, default=10, help="RK4 substeps per sample")
    parser.add_argument("--repeat", type=int, default=5, help="timed repetitions (best kept)")
    args = parser.parse_args()

    plant = ThreeTank()
    t = np.arange(args.samples, dtype=float)
    u = plant.default_inputs(t, np.random.default_rng(1))

    def ours() -> np.ndarray:
        run = plant.run(
            t=t, fs=1.0, u=u, faults=(), rng=np.random.default_rng(0), oversample=args.oversample
        )
        return np.asarray(run.x)

    x_ours = ours()  # warm-up (numba compilation, if any)
    best = min(_timed(ours) for _ in range(args.repeat))
    t0 = time.perf_counter()
    x_peer = _peer(plant, u, x_ours[0])
    peer = time.perf_counter() - t0

    print(f"machine: {platform.machine()}, {platform.python_version()}")
    print(f"samples: {args.samples}, RK4 substeps: {args.oversample}")
    print(f"ThreeTank.run     {1e6 * best / args.samples:10.2f} us/sample")
    print(f"solve_ivp (peer)  {1e6 * peer / args.samples:10.2f} us/sample")
    print(f"ratio peer/ours   {peer / best:10.1f} x")
    print(f"max |level difference| {np.max(np.abs(x_ours - x_peer)):.2e} m")


def _timed(fn: object) -> float:
    t0 = time.perf_counter()
    fn()  # type: ignore[operator]
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
