"""ONNX runtime of the LSTM-FNN classifier.

:class:`ONNXPredictor` runs a model written by
:meth:`baselines.lstm_fnn.LSTMFNN.to_onnx` in onnxruntime on the CPU, with
the estimator's missing-sample rule and 2-D convention, optionally sharing
the windows out over a pool of threads.  :func:`_drop_unused_outputs` blanks
the LSTM outputs of an exported graph that nothing reads.
"""

from __future__ import annotations

import itertools
import json
import os
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.features import fill_missing
from baselines.lstm_fnn_network import _check_int
from fdi.exceptions import ParameterError, ShapeError

__all__ = ["ONNXPredictor"]


def _drop_unused_outputs(model: Any) -> None:
    """Blank the optional LSTM outputs nothing reads, so onnxruntime never writes them.

    Without attention only the final state ``Y_h`` is used; the exporter still
    names the whole-sequence output ``Y`` (``(T, 1, B, H)`` floats), which the
    runtime would otherwise fill at every step.  ONNX marks an omitted
    optional output by the empty name.
    """
    used = {name for node in model.graph.node for name in node.input}
    used |= {out.name for out in model.graph.output}
    for node in model.graph.node:
        if node.op_type == "LSTM":
            for i, name in enumerate(node.output):
                if name and name not in used:
                    node.output[i] = ""


class ONNXPredictor:
    """onnxruntime inference of a model written by :meth:`LSTMFNN.to_onnx`.

    Applies the missing-sample rule and the 2-D convention of
    :class:`LSTMFNN`, then runs the exported graph on the CPU.

    With ``n_threads > 1`` the windows are shared out by *data parallelism*:
    the batch is cut into ``n_threads`` or more equal chunks of at most
    ``batch_size`` windows, each run by one single-threaded
    ``InferenceSession.run`` call (thread-safe in onnxruntime, which releases
    the GIL) on a pool of ``n_threads`` Python threads.  The recurrence is a
    chain of small matrix products, one per time step; on 2 cores,
    independent chunks of 64 windows ran 1.3-1.4 times faster than
    onnxruntime's own intra-op threads on batches of 1024 and more
    (``benchmarks/lstm_speed.py`` times both ways).  Windows are independent,
    so only the float32 rounding of the matrix products, whose blocking
    follows the chunk size, can differ (a few 1e-8).

    Parameters
    ----------
    path : path-like
        ``*.onnx`` file written by :meth:`LSTMFNN.to_onnx`.
    n_threads : int, optional
        Threads to use: ``None`` leaves onnxruntime's default (intra-op
        threads on every core), 1 runs on the calling thread, more share
        chunks out as above.
    batch_size : int
        Most windows per ``run`` call when ``n_threads > 1`` (64 measured
        fastest for the 100 x 5 window, hidden 64, on 2 cores).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        n_threads: int | None = None,
        batch_size: int = 64,
    ) -> None:
        import onnxruntime as ort  # type: ignore[import-untyped]

        if n_threads is not None:
            _check_int(n_threads, "n_threads", 1)
        _check_int(batch_size, "batch_size", 1)
        self.n_threads = n_threads
        self.batch_size = int(batch_size)
        opts = ort.SessionOptions()
        if n_threads is not None:
            opts.intra_op_num_threads = 1 if n_threads > 1 else int(n_threads)
            opts.inter_op_num_threads = 1  # one graph, run sequentially
        self.session = ort.InferenceSession(
            str(path), sess_options=opts, providers=["CPUExecutionProvider"]
        )
        self._pool: Any = None
        if n_threads is not None and n_threads > 1:
            from concurrent.futures import ThreadPoolExecutor

            self._pool = ThreadPoolExecutor(int(n_threads), thread_name_prefix="onnx-lstm")
        meta = self.session.get_modelmeta().custom_metadata_map
        if "fdi_classes" not in meta:
            raise ParameterError(f"{str(path)!r} is not an LSTMFNN ONNX export (no fdi_classes)")
        self.classes_ = np.asarray(json.loads(meta["fdi_classes"]))

    def predict_proba(self, X: Any) -> NDArray[np.float64]:
        """Class probabilities, as :meth:`LSTMFNN.predict_proba`.

        Parameters
        ----------
        X : array-like of shape (n_windows, window_len, n_channels) or (n_samples, n_features)

        Returns
        -------
        ndarray of shape (n_windows, n_classes)
        """
        X = np.asarray(X)
        if X.ndim == 2:
            X = X[:, None, :]
        if X.ndim != 3:
            raise ShapeError(f"X must be 2-D or 3-D; found shape {X.shape}")
        X32 = np.ascontiguousarray(X, dtype=np.float32)
        if not np.isfinite(X32).all():  # the missing-sample rule, only when needed
            X32 = np.ascontiguousarray(fill_missing(X32.astype(np.float64))[0], dtype=np.float32)
        n = X32.shape[0]
        if self._pool is None or n < 2:
            (p,) = self.session.run(["proba"], {"windows": X32})
            return np.asarray(p, dtype=np.float64)
        workers = int(self.n_threads or 1)
        n_chunks = max(workers, -(-n // self.batch_size))
        n_chunks = min(n, -(-n_chunks // workers) * workers)  # whole rounds for the pool
        bounds = np.linspace(0, n, n_chunks + 1).astype(int)
        jobs = [
            self._pool.submit(self.session.run, ["proba"], {"windows": X32[a:b]})
            for a, b in itertools.pairwise(bounds)
        ]
        return np.concatenate([np.asarray(j.result()[0], dtype=np.float64) for j in jobs])

    def predict(self, X: Any) -> NDArray[Any]:
        """Most probable class label per window.

        Parameters
        ----------
        X : array-like

        Returns
        -------
        ndarray of shape (n_windows,)
        """
        proba = self.predict_proba(X)  # checks fitted before classes_ is touched
        return self.classes_[np.argmax(proba, axis=1)]
