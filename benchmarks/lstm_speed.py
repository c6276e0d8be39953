"""Speed of LSTMFNN against torch peers, side by side in one process.

Two configurations of the paper's size (hidden 64, 5 inputs, head (32,)):
``per-sample`` is the network the speed targets were set for (the LSTM steps
through every sample: ``downsample=1``, no window statistics); ``default`` is
the estimator's default front end (``downsample=4``, ``window_stats=True``:
a 100-sample window takes 25 recurrent steps).

1. Streaming decision (one LSTM cell step + head + softmax), one thread:
   ``LSTMFNN.update`` (numba kernel, and the numpy fallback) vs torch eager
   ``nn.LSTMCell`` + head with the same weights.  Targets: median <= 10 us,
   >= 4x faster than the torch peer.
2. One window 100 x 5, batch 1, one thread: ``LSTMFNN.predict_proba`` (torch
   ``inference_mode`` inside), the bare torch eager module, ``torch.jit.script``
   of it and ONNX Runtime (``ONNXPredictor``); target <= 150 us.
3. Batch throughput on 2 threads, windows/s (target >= 20k/s): torch
   ``predict_proba`` and ONNX Runtime, one call per chunk of ``batch``
   windows, median and p99 over the chunks.
4. Training on the ``paper`` preset on 2 threads (target <= 60 s), with
   record-wise early stopping (``groups``) and the channel choice made on the
   training and validation records; accuracy and macro P/R/F1 on every split.

The machine is shared: every figure is a median over repeats taken in one
process, each ratio compares numbers measured back to back.

Run::

    python benchmarks/lstm_speed.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from torch import nn

from baselines.lstm_fnn import LSTMFNN, ONNXPredictor

#: the two network configurations (module docstring)
CONFIGS: dict[str, dict[str, Any]] = {
    "per-sample": dict(downsample=1, window_stats=False),
    "default": dict(),
}

#: paper preset: every channel but the winding temperature (index 3), chosen by
#: grouped cross-validation on the training and validation records only
PAPER_CHANNELS = (0, 1, 2, 4, 5, 6)


def _stats(ns: list[int]) -> tuple[float, float]:
    a = np.asarray(ns, dtype=float) / 1e3
    return float(np.median(a)), float(np.percentile(a, 99))


def _time(fn: Callable[[], object], n: int, warm: int = 50) -> tuple[float, float]:
    """Median and p99 of ``n`` calls, in microseconds."""
    for _ in range(warm):
        fn()
    out = []
    for _ in range(n):
        t0 = time.perf_counter_ns()
        fn()
        out.append(time.perf_counter_ns() - t0)
    return _stats(out)


def _model(cfg: dict[str, Any], T: int = 100, n_in: int = 5) -> tuple[LSTMFNN, np.ndarray]:
    rng = np.random.default_rng(0)
    X = rng.normal(size=(64, T, n_in))
    y = (X[:, :, 0].mean(axis=1) > 0).astype(int) + 2 * (X[:, -1, 1] > 0)
    est = LSTMFNN(hidden_size=64, head=(32,), epochs=1, random_state=0, n_threads=1, **cfg)
    return est.fit(X, y), X


def bench_stream(est: LSTMFNN, X: np.ndarray, n: int, *, peer: bool) -> None:
    torch.set_num_threads(1)
    xs = X.reshape(-1, X.shape[2])
    k = [0]

    def ours() -> None:
        est.update(xs[k[0] % len(xs)])
        k[0] += 1

    est.reset_stream("numba")
    med_nb, p99_nb = _time(ours, n)
    est.reset_stream("numpy")
    med_np, p99_np = _time(ours, n)
    print(f"   ours numba     median {med_nb:7.2f}  p99 {p99_nb:7.2f}")
    print(f"   ours numpy     median {med_np:7.2f}  p99 {p99_np:7.2f}")
    if not peer:
        return
    net = est.model_
    sd = net.lstm.state_dict()
    cell = nn.LSTMCell(sd["weight_ih_l0"].shape[1], sd["weight_hh_l0"].shape[1])
    with torch.no_grad():
        for name in ("weight_ih", "weight_hh", "bias_ih", "bias_hh"):
            getattr(cell, name).copy_(sd[f"{name}_l0"])
    head = net.head
    mean = torch.tensor(est.mean_, dtype=torch.float32)
    scale = torch.tensor(est.scale_, dtype=torch.float32)
    state = [torch.zeros(1, cell.hidden_size), torch.zeros(1, cell.hidden_size)]
    xt = torch.tensor(xs, dtype=torch.float32)

    def torch_peer() -> None:
        with torch.inference_mode():
            x = ((xt[k[0] % len(xs)] - mean) / scale)[None]
            h, c = cell(x, (state[0], state[1]))
            state[0], state[1] = h, c
            torch.softmax(head(h), dim=-1)
        k[0] += 1

    med_t, p99_t = _time(torch_peer, n)
    print(f"   torch LSTMCell median {med_t:7.2f}  p99 {p99_t:7.2f}")
    print(f"   ratio torch/numba {med_t / med_nb:5.2f}x  (target <= 10 us, >= 4x)")


def bench_window(est: LSTMFNN, X: np.ndarray, n: int, onnx_path: str) -> None:
    torch.set_num_threads(1)
    one = X[:1]
    net = est.model_
    zt = torch.tensor((one - est.mean_) / est.scale_, dtype=torch.float32)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scripted = torch.jit.script(net)

    def ours() -> None:
        est.predict_proba(one)

    def eager() -> None:
        with torch.no_grad():
            torch.softmax(net(zt), dim=-1)

    def jit() -> None:
        with torch.no_grad():
            torch.softmax(scripted(zt), dim=-1)

    ort1 = ONNXPredictor(onnx_path, n_threads=1)
    np.testing.assert_allclose(ort1.predict_proba(one), est.predict_proba(one), atol=1e-5)
    m_o, p_o = _time(ours, n)
    m_e, p_e = _time(eager, n)
    m_j, p_j = _time(jit, n)
    m_x, p_x = _time(lambda: ort1.predict_proba(one), n)
    print(f"   ours predict_proba (validation + fill + inference_mode) {m_o:8.1f}  p99 {p_o:8.1f}")
    print(f"   torch eager module (no_grad, no validation)           {m_e:8.1f}  p99 {p_e:8.1f}")
    print(f"   torch.jit.script   (no_grad, no validation)           {m_j:8.1f}  p99 {p_j:8.1f}")
    print(f"   ONNX Runtime (ONNXPredictor, 1 thread)                {m_x:8.1f}  p99 {p_x:8.1f}")
    print(
        f"   ratio eager/ONNX {m_e / m_x:4.2f}x, eager/ours {m_e / m_o:4.2f}x (target <= 150 us)"
    )


def _throughput(
    fn: Callable[[np.ndarray], object], big: np.ndarray, batch: int, reps: int
) -> tuple[float, float]:
    """Windows/s from the median and the p99 of the per-chunk times."""
    fn(big[:batch])
    ts = []
    for _ in range(reps):
        for i in range(0, len(big) - batch + 1, batch):
            chunk = big[i : i + batch]
            t0 = time.perf_counter_ns()
            fn(chunk)
            ts.append(time.perf_counter_ns() - t0)
    a = np.asarray(ts, dtype=float) / 1e9
    return batch / float(np.median(a)), batch / float(np.percentile(a, 99))


def bench_throughput(est: LSTMFNN, X: np.ndarray, onnx_path: str, quick: bool) -> None:
    import onnxruntime as ort  # type: ignore[import-untyped]

    rng = np.random.default_rng(1)
    big = rng.normal(size=(4096, X.shape[1], X.shape[2]))
    big32 = big.astype(np.float32)
    reps = 2 if quick else 5
    # onnxruntime's own intra-op threading (what ONNXPredictor(n_threads=2) did before)
    opts = ort.SessionOptions()
    opts.intra_op_num_threads, opts.inter_op_num_threads = 2, 1
    intra = ort.InferenceSession(onnx_path, sess_options=opts, providers=["CPUExecutionProvider"])

    def run_intra(x: np.ndarray) -> object:
        return intra.run(["proba"], {"windows": x})

    par = ONNXPredictor(onnx_path, n_threads=2)  # data parallel, chunks of 64
    np.testing.assert_allclose(
        par.predict_proba(big32[:300]), est.predict_proba(big[:300]), atol=1e-5
    )
    est.set_params(n_threads=2)
    try:
        for batch in (256, 1024, 4096):
            t_med, t_p99 = _throughput(est.predict_proba, big, batch, reps)
            i_med, i_p99 = _throughput(run_intra, big32, batch, reps)
            d_med, d_p99 = _throughput(par.predict_proba, big32, batch, reps)
            print(
                f"   batch {batch:4d}: torch {t_med:7.0f} (p99 {t_p99:7.0f})  "
                f"ORT intra-op {i_med:7.0f} (p99 {i_p99:7.0f})  "
                f"ONNXPredictor {d_med:7.0f} (p99 {d_p99:7.0f})  "
                f"ratios {d_med / i_med:4.2f}x intra, {d_med / t_med:4.2f}x torch"
            )
    finally:
        est.set_params(n_threads=1)
    print("   windows/s, 2 threads, median (p99 = the slowest 1 % of calls); target >= 20000")


def bench_train() -> None:
    from sklearn.metrics import accuracy_score, precision_recall_fscore_support

    from fdi.datasets import make_dataset

    ds = make_dataset("paper", seed=0)
    print("4. training on the paper preset (defaults, 2 threads, early stopping by record)")
    for label, channels in (("all channels", None), ("no temperature", PAPER_CHANNELS)):
        est = LSTMFNN(channels=channels, random_state=0, n_threads=2)
        t0 = time.perf_counter()
        est.fit(ds.train.X, ds.train.y, groups=ds.train.groups)
        dt = time.perf_counter() - t0
        print(
            f"   {label}: {dt:6.1f} s, {est.n_iter_} epochs (best {est.best_epoch_}); "
            "target <= 60 s"
        )
        for name in ("train", "val", "test"):
            split = getattr(ds, name)
            pred = est.predict(split.X)
            p, r, f, _ = precision_recall_fscore_support(
                split.y, pred, average="macro", zero_division=0
            )
            print(
                f"     {name:5s} accuracy {accuracy_score(split.y, pred):.3f}  "
                f"macro P {p:.3f}  R {r:.3f}  F1 {f:.3f}"
            )
    print(f"   flops {est.flops()}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions, no training run")
    args = ap.parse_args()
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, torch "
          f"{torch.__version__}")  # fmt: skip
    n = 2000 if args.quick else 20000
    prev = torch.get_num_threads()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for name, cfg in CONFIGS.items():
                est, X = _model(cfg)
                path = str(est.to_onnx(os.path.join(tmp, f"{name}.onnx")))
                print(f"== {name}: {cfg or 'estimator defaults'}")
                print("1. streaming step (hidden 64, 5 inputs, 1 thread), us per sample")
                bench_stream(est, X, n, peer=name == "per-sample")
                print("2. one window 100x5, batch 1, 1 thread, us")
                bench_window(est, X, max(n // 20, 200), path)
                print("3. batch throughput")
                bench_throughput(est, X, path, args.quick)
        if not args.quick:
            bench_train()
    finally:
        torch.set_num_threads(prev)


if __name__ == "__main__":
    main()
