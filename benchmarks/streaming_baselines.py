"""Per-sample streaming decisions of the window classifiers vs one-window ``predict_proba``.

For the SVM, kNN and PatternNet baselines fitted on the training windows of
``fdi.datasets.make_dataset("paper", seed=...)`` (200-sample windows at
2 kHz, seven channels), a stream made of consecutive test windows of a few
records is fed sample by sample through ``update`` (the ring buffer and
incremental features of :mod:`baselines._stream_buffer`), after a warm-up
that fills the window.  Every timed step is one ``perf_counter_ns``
interval; ``predict_proba`` of one window (the same buffered window) is
timed the same way.  The table gives median, p99 and max per step, the
share of steps computed by the transformer on the whole window (a missing
first sample), the ratio of the medians, whether the p99 fits the budget
(default 100 us, the 0.5 ms sample period of the DC-motor loop leaves the
rest to the plant and controller), and the largest difference between
``update`` and ``predict_proba`` over checked steps (the contract: 1e-9).

Run: ``python benchmarks/streaming_baselines.py [--seed 5000] [--samples 2000]``
(about a minute: most of it simulating the data set and fitting).
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Callable
from typing import Any

import numba
import numpy as np
import sklearn
from threadpoolctl import threadpool_limits

from baselines.knn import KNNClassifier
from baselines.patternnet import PatternNet
from baselines.svm import SVMClassifier
from fdi.datasets import make_dataset


def _machine() -> str:
    return (
        f"machine: {platform.machine()} {platform.processor() or ''}".rstrip()
        + f", {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}, "
        f"python {platform.python_version()}, numpy {np.__version__}, "
        f"scikit-learn {sklearn.__version__}, numba {numba.__version__}"
    )


def _stream(split: Any, n_records: int) -> np.ndarray:
    """Consecutive windows of the first ``n_records`` records of ``split``, as one stream."""
    groups = np.asarray(split.groups)
    starts = np.asarray(split.start)
    parts = []
    for g in list(dict.fromkeys(groups.tolist()))[:n_records]:
        idx = np.flatnonzero(groups == g)
        parts += [split.X[i] for i in idx[np.argsort(starts[idx])]]
    return np.concatenate(parts, axis=0)


def _stats(ns: np.ndarray) -> tuple[float, float, float]:
    us = ns / 1e3
    return float(np.median(us)), float(np.percentile(us, 99)), float(us.max())


def bench(
    name: str, model: Any, S: np.ndarray, samples: int, check_every: int, budget_us: float
) -> None:
    L = int(model.window_len_)
    pad = np.vstack([np.full((L - 1, S.shape[1]), np.nan), S])
    model.reset_stream()
    warm = L + 50
    for k in range(warm):
        model.update(S[k])
    feats = model._stream["features"]
    exact0 = getattr(feats, "exact_steps", 0)
    n = min(samples, S.shape[0] - warm)
    t_up = np.empty(n, dtype=np.int64)
    worst = 0.0
    for i in range(n):
        k = warm + i
        t0 = time.perf_counter_ns()
        p = model.update(S[k])
        t_up[i] = time.perf_counter_ns() - t0
        if i % check_every == 0:
            ref = model.predict_proba(pad[k : k + L][None])[0]
            worst = max(worst, float(np.abs(p - ref).max()))
    exact = (getattr(feats, "exact_steps", 0) - exact0) / n
    window = pad[warm + n - 1 : warm + n - 1 + L][None]
    reps = 200
    t_pp = np.empty(reps, dtype=np.int64)
    for _ in range(20):
        model.predict_proba(window)
    for i in range(reps):
        t0 = time.perf_counter_ns()
        model.predict_proba(window)
        t_pp[i] = time.perf_counter_ns() - t0
    um, u99, umax = _stats(t_up)
    pm, p99, _ = _stats(t_pp)
    fits = "yes" if u99 <= budget_us else ("median only" if um <= budget_us else "no")
    print(
        f"{name:<26} {um:8.1f} {u99:8.1f} {umax:9.1f} {100 * exact:6.1f}% "
        f"{pm:9.1f} {p99:9.1f} {pm / um:7.1f}x  {fits:<11} {worst:.1e}"
    )


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=5000, help="data set seed (>= 5000)")
    ap.add_argument("--samples", type=int, default=2000, help="timed update steps per model")
    ap.add_argument("--records", type=int, default=6, help="test records in the stream")
    ap.add_argument("--budget-us", type=float, default=100.0, help="per-sample budget in us")
    ap.add_argument("--check-every", type=int, default=25, help="compare to predict_proba every N")
    ap.add_argument("--pn-epochs", type=int, default=100, help="PatternNet training epochs")
    ap.add_argument(
        "--no-physics", action="store_true", help="skip the physics + residual SVM variant"
    )
    args = ap.parse_args(argv)
    print(_machine())
    t0 = time.perf_counter()
    ds = make_dataset("paper", seed=args.seed)
    X, y = ds.train.X, ds.train.y
    S = _stream(ds.test, args.records)
    print(
        f"data: paper seed {args.seed}, {X.shape[0]} training windows of {X.shape[1]} samples x "
        f"{X.shape[2]} channels, stream of {S.shape[0]} samples ({time.perf_counter() - t0:.1f} s)"
    )
    seed = args.seed
    models: list[tuple[str, Callable[[], Any]]] = [
        ("SVM (window)", lambda: SVMClassifier(random_state=seed)),
        ("SVM (sample)", lambda: SVMClassifier(features="sample", random_state=seed)),
        ("kNN (window)", lambda: KNNClassifier()),
        (
            "PatternNet (window)",
            lambda: PatternNet(features="window", epochs=args.pn_epochs, random_state=seed),
        ),
        ("PatternNet (sample)", lambda: PatternNet(epochs=args.pn_epochs, random_state=seed)),
    ]
    if not args.no_physics:
        models.append(
            (
                "SVM (phys+residuals)",
                lambda: SVMClassifier(physics="dc-motor", residuals=True, random_state=seed),
            )
        )
    fits = f"fits {args.budget_us:g} us"
    print(
        f"{'model':<26} {'upd med':>8} {'upd p99':>8} {'upd max':>9} {'exact':>7} "
        f"{'pp med':>9} {'pp p99':>9} {'ratio':>8}  {fits:<11} max|diff|"
    )
    print(f"{'':<26} {'(us)':>8} {'(us)':>8} {'(us)':>9} {'':>7} {'(us)':>9} {'(us)':>9}")
    with threadpool_limits(limits=1):
        for name, make in models:
            model = make().fit(X, y)
            extra = ""
            if isinstance(model, SVMClassifier):
                extra = f" [{model.svc_.support_vectors_.shape[0]} SVs]"
            bench(name + extra, model, S, args.samples, args.check_every, args.budget_us)
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
