"""PatternNet speed vs its peers, side by side in one process.

(1) One-sample prediction: ``PatternNet.predict_one`` vs
    ``sklearn.neural_network.MLPClassifier.predict`` on one sample, with the
    same weights (mapminmax folded into the MLP's first layer, tanh hidden,
    softmax out).  Targets: <= 10 us and >= 20x.
(2) trainlm on 10,000 samples (5 features, 4 classes, synthetic): time to
    reach within 1 % of its own converged training MSE, vs
    ``scipy.optimize.least_squares(method="lm")`` (MINPACK) on the same SSE
    problem from the same initial weights, with the same analytic Jacobian,
    both on one thread (see ``bench_trainlm``).  Targets: <= 1 s and >= 3x.

Run: ``python benchmarks/patternnet_speed.py [--pn-runs 7] [--scipy-runs 3]``
(about 6 minutes on a busy 2-core machine, almost all of it MINPACK).
"""

from __future__ import annotations

import argparse
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.optimize import least_squares
from sklearn.exceptions import ConvergenceWarning
from sklearn.neural_network import MLPClassifier
from threadpoolctl import threadpool_limits

from baselines.patternnet import PatternNet
from baselines.patternnet_network import _Net


def _data(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.RandomState(seed)
    X = rng.randn(n, 5) * [1.0, 3.0, 50.0, 0.2, 1.0] + [0.0, 24.0, 300.0, 40.0, 0.0]
    s = (X[:, 0] + (X[:, 1] - 24) / 3 + 0.5 * rng.randn(n)) > 0
    t = ((X[:, 2] - 300) / 50 + np.sin(X[:, 4] * 2)) > 0
    return X, s.astype(int) + 2 * t.astype(int)


def _median_us(fn: Callable[[], object], reps: int) -> float:
    for _ in range(200):
        fn()
    ts = np.empty(reps)
    for i in range(reps):
        t0 = time.perf_counter()
        fn()
        ts[i] = time.perf_counter() - t0
    return float(np.median(ts) * 1e6)


def bench_predict_one() -> None:
    X, y = _data(2000)
    pn = PatternNet(random_state=0).fit(X, y)
    mlp = MLPClassifier(hidden_layer_sizes=(10,), activation="tanh", max_iter=1, random_state=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        mlp.fit(X, y)
    # same network: mapminmax folded into layer 1 (all 5 inputs kept here)
    assert len(pn.keep_) == X.shape[1]
    mlp.coefs_ = [pn._W1f.T.copy(), pn.W2_.T.copy()]
    mlp.intercepts_ = [pn._b1f.copy(), pn.b2_.copy()]
    assert mlp.out_activation_ == "softmax"
    np.testing.assert_array_equal(mlp.predict(X), pn.predict(X))
    np.testing.assert_allclose(mlp.predict_proba(X), pn.predict_proba(X), atol=1e-12)
    x = X[7]
    x2 = X[7:8]
    t_pn = _median_us(lambda: pn.predict_one(x), 20000)
    t_mlp = _median_us(lambda: mlp.predict(x2), 5000)
    t_pn_batch1 = _median_us(lambda: pn.predict(x2), 5000)
    print("(1) predict one sample (median over reps)")
    print(f"    PatternNet.predict_one      {t_pn:8.2f} us")
    print(f"    PatternNet.predict (1 row)  {t_pn_batch1:8.2f} us")
    print(f"    MLPClassifier.predict       {t_mlp:8.2f} us")
    print(f"    ratio MLP / predict_one     {t_mlp / t_pn:8.1f} x   (target <= 10 us, >= 20x)")


class _Reached(Exception):
    """Raised inside the residual function to stop a timed run at the threshold."""


def _scipy_lm(
    net: _Net,
    Z: np.ndarray,
    T: np.ndarray,
    w0: np.ndarray,
    stop_at: float | None = None,
) -> tuple[list[tuple[float, float]], Any]:
    """MINPACK LM from ``w0``; every residual evaluation traced as (seconds, MSE).

    With ``stop_at`` the run is cut at the first evaluation whose MSE is at or
    below it (the time to get there is all that is wanted of a repeat).
    """
    trace: list[tuple[float, float]] = []
    t0 = time.perf_counter()

    def fun(w: np.ndarray) -> np.ndarray:
        _, yhat = net.forward(w, Z)
        e = (yhat - T).ravel()
        mse = float(e @ e) / T.size
        trace.append((time.perf_counter() - t0, mse))
        if stop_at is not None and mse <= stop_at:
            raise _Reached
        return e

    def jac(w: np.ndarray) -> np.ndarray:
        return net.residuals_jacobian(w, Z, T)[1]

    t0 = time.perf_counter()
    try:
        res = least_squares(fun, w0, jac=jac, method="lm", max_nfev=1000)
    except _Reached:
        return trace, None
    return trace, res


def _first_time(trace: list[tuple[float, float]], level: float) -> float:
    return next((t for t, v in trace if v <= level), float("inf"))


def bench_trainlm(pn_runs: int = 7, scipy_runs: int = 3) -> None:
    """Time to within 1 % of the converged training MSE, PatternNet vs MINPACK.

    Same data, same mapminmax-scaled inputs, same initial weights, same SSE of
    the softmax outputs, same analytic Jacobian (given to MINPACK), one
    thread for both: PatternNet's default ``n_threads=1`` limits BLAS to one
    thread inside ``fit`` and MINPACK runs under ``threadpool_limits(1)``.
    PatternNet's time is its whole ``fit`` (division, scaling, training),
    MINPACK's the time from the call to its first residual evaluation at or
    below the level.  "Converged": PatternNet after 1000 epochs (its MSE moves
    by < 0.1 % over the last 700), MINPACK at its own termination.  Also
    reported: the time of each to the common level 1.01 x the lower of the
    two converged MSEs.
    """
    X, y = _data(10_000, seed=1)
    kw: dict[str, Any] = {"divide": (1.0, 0.0, 0.0), "random_state": 0, "min_grad": 0.0}
    # epochs=0: the initial (Nguyen-Widrow) weights and the mapminmax scaling.
    init = PatternNet(epochs=0, **kw).fit(X, y)
    Z = init._mapminmax(X)
    T = np.eye(4)[np.searchsorted(init.classes_, y)]
    net = _Net(Z.shape[1], 10, 4)
    w0 = np.concatenate([init.W1_.ravel(), init.b1_, init.W2_.ravel(), init.b2_])

    # PatternNet converged reference, then the time to within 1 % of it.
    ref = PatternNet(epochs=1000, **kw).fit(X, y)
    h = np.asarray(ref.history_["train_loss"])
    mse_pn = float(h[-1])
    runs, epochs_1pc = [], 0
    for _ in range(pn_runs):
        m = PatternNet(epochs=1000, goal=1.01 * mse_pn, **kw).fit(X, y)
        runs.append(m.fit_time_)
        epochs_1pc = m.n_epochs_
    t_pn = float(np.median(runs))

    with threadpool_limits(limits=1):
        t0 = time.perf_counter()
        trace, res = _scipy_lm(net, Z, T, w0)
        t_sp_total = time.perf_counter() - t0
        assert res is not None
        mse_sp = 2.0 * float(res.cost) / T.size
        sp_runs = [_first_time(trace, 1.01 * mse_sp)]
        for _ in range(scipy_runs - 1):
            tr, _ = _scipy_lm(net, Z, T, w0, stop_at=1.01 * mse_sp)
            sp_runs.append(_first_time(tr, 1.01 * mse_sp))
    t_sp = float(np.median(sp_runs))
    common = 1.01 * min(mse_pn, mse_sp)
    e_common = int(np.argmax(h <= common))
    if common == 1.01 * mse_pn:  # PatternNet's own level: the runs above timed it
        t_pn_common = t_pn
    else:
        t_pn_common = PatternNet(epochs=1000, goal=common, **kw).fit(X, y).fit_time_
    t_sp_common = _first_time(trace, common)

    print("(2) trainlm on 10,000 samples x 5 features, 4 classes (10 hidden, 104 weights)")
    print(
        f"    PatternNet trainlm: converged MSE {mse_pn:.6g} ({ref.n_epochs_} epochs, "
        f"{ref.stop_reason_}, {1e3 * ref.fit_time_ / ref.n_epochs_:.1f} ms/epoch); "
        f"within 1 %: {t_pn:.3f} s ({epochs_1pc} epochs; median of {pn_runs}: "
        f"{', '.join(f'{t:.3f}' for t in runs)})"
    )
    print(
        f"    scipy least_squares(lm): converged MSE {mse_sp:.6g} "
        f"({res.nfev} nfev, {t_sp_total:.1f} s); within 1 %: {t_sp:.3f} s "
        f"(median of {scipy_runs}: {', '.join(f'{t:.3f}' for t in sp_runs)})"
    )
    print(f"    ratio scipy / PatternNet   {t_sp / t_pn:8.1f} x   (target <= 1 s, >= 3x)")
    sp_common = "never reached" if t_sp_common == float("inf") else f"{t_sp_common:.3f} s"
    print(
        f"    common level {common:.6g}: PatternNet {t_pn_common:.3f} s ({e_common} epochs), "
        f"scipy {sp_common}"
    )


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pn-runs", type=int, default=7, help="timed PatternNet fits (median)")
    ap.add_argument(
        "--scipy-runs", type=int, default=3, help="timed MINPACK runs (median; ~5 min for 3)"
    )
    args = ap.parse_args()
    bench_predict_one()
    bench_trainlm(pn_runs=args.pn_runs, scipy_runs=args.scipy_runs)
