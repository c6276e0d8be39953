# Over 700 lines: one estimator class; its fit, streaming, persistence and export share state.
r"""The paper's hybrid LSTM-FNN classifier, with exact streaming inference.

An LSTM (Hochreiter & Schmidhuber 1997, with the forget gate of Gers et al.
2000, in PyTorch's ``nn.LSTM`` formulation) runs over each window
``(window_len, n_channels)``; its final hidden state (or, with
``attention=True``, an attention-pooled summary of all its hidden states)
feeds a feed-forward head of ``tanh`` layers ending in a softmax over the
classes.

Front end.  With ``downsample = k > 1`` the LSTM steps through the means of
non-overlapping blocks of ``k`` standardised samples,
:math:`\bar z_j = \frac{1}{|B_j|}\sum_{t \in B_j} z_t`, the last block of a
window holding the ``T mod k`` samples left over (if any): a causal box
filter and decimation (a 4-sample box at 2 kHz passes the drive's 100 Hz
vibration tone with 6 % loss and halves the rms of white sensor noise), so
a 200-sample window takes 50 recurrent steps.  With ``window_stats`` the
head also sees every channel's window mean, standard deviation and rms
first difference (a small but consistent gain in a record-wise
cross-validation on the ``paper`` preset's training and validation
records).  Per time step and layer, with gates in PyTorch's order
``(i, f, g, o)``:

.. math::

    i_t &= \sigma(W_i x_t + U_i h_{t-1} + b_i), \quad
    f_t = \sigma(W_f x_t + U_f h_{t-1} + b_f), \\
    g_t &= \tanh(W_g x_t + U_g h_{t-1} + b_g), \quad
    o_t = \sigma(W_o x_t + U_o h_{t-1} + b_o), \\
    c_t &= f_t \odot c_{t-1} + i_t \odot g_t, \qquad h_t = o_t \odot \tanh(c_t).

Attention pooling (``attention=True``) scores every top-layer state against a
learned query, :math:`e_t = v^\top h_t + a`, and pools
:math:`z = \sum_t \alpha_t h_t` with :math:`\alpha = \mathrm{softmax}(e)`
(dot-product attention, Luong et al. 2015).  Because the softmax over a
growing prefix can be kept as a running maximum, a running normaliser and a
running weighted sum (the "online softmax" of Milakov & Gimelshein 2018),
streaming stays exact for attention models too.  Block means stream
exactly as well: every sample runs the cells from the state after the last
complete block on the mean of the block so far (what the batch network does
with a partial last block) and keeps the result when the block completes.

Inputs
------
* 3-D windows ``(n_windows, window_len, n_channels)`` as :mod:`fdi.data`
  produces them; ``channels`` selects channel indices (default all).
* 2-D ``(n_samples, n_features)`` is read as windows of length 1 with
  ``n_features`` channels (so scikit-learn's common checks can run, and the
  per-sample 5-channel vector of Table 3 fits too).

Missing samples (NaN or inf) follow :func:`baselines.features.fill_missing`
before the network: hold the last valid value (first valid value for a
leading gap, 0 for a channel without any valid sample).  In streaming the
same hold-last rule applies causally; a leading gap, whose first valid value
is not known yet, is filled with the training mean of the channel (0 after
standardisation), so streaming equals batch on prefixes without a leading gap.

Training
--------
Adam (Kingma & Ba 2015) on the cross-entropy, mini-batches reshuffled every
epoch, each gradient rescaled to at most ``clip_grad_norm`` in global L2
norm (Pascanu et al. 2013), early stopping on a validation split: by record
when ``fit`` gets ``groups`` (``GroupShuffleSplit``), otherwise by window
index with ``random_state``, when windows of one record fall on both sides
and the validation curve is optimistic.  Training stops after ``patience``
epochs without a better validation score (``monitor``: the accuracy, ties
broken by the loss, or the loss) and the best-validation weights are
restored.  Per-channel standardisation (mean and standard deviation over all
samples of the training windows) is fitted on the training part only.

The defaults (``downsample=4``, ``window_stats=True``, ``learning_rate=3e-3``,
``clip_grad_norm=1``, ``patience=20``, ``monitor="val_accuracy"``) were chosen
on the ``paper`` preset's training and validation records only, by a
record-wise 4-fold cross-validation (``benchmarks/lstm_speed.py`` reports
the test split).  The former defaults (every sample, step 1e-3, no clipping)
fit 68 % of the training windows in 100 epochs, the present ones 96 % in
a fifth of the time; with the old step and no clipping they fit 70 %, so the
step size was what held training back.
Fitting does not carry over to unseen records, though: the network learns
to recognise records by their operating point, above all by the winding
temperature (a near-constant per record, drawn at random), and dropping
that channel (``channels=(0, 1, 2, 4, 5, 6)``) is what helps most.

The torch networks are in :mod:`baselines.lstm_fnn_network`, the streaming
kernels in :mod:`baselines.lstm_fnn_stream` and the ONNX runtime
(:class:`ONNXPredictor`) in :mod:`baselines.lstm_fnn_export`.
"""

from __future__ import annotations

import copy
import itertools
import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp
import torch
from numpy.typing import NDArray
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils import check_random_state
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import (
    check_array,
    check_is_fitted,
    column_or_1d,
    validate_data,
)
from torch import nn

from baselines._persist import read_bundle, write_bundle
from baselines.features import fill_missing
from baselines.lstm_fnn_export import ONNXPredictor, _drop_unused_outputs
from baselines.lstm_fnn_network import (
    _N_STATS,
    _as_int_tuple,
    _check_float,
    _check_int,
    _double_net,
    _Exportable,
    _Net,
)
from baselines.lstm_fnn_stream import _HAVE_NUMBA, _STREAM_DTYPE, _NumpyStream, _stream_step_nb
from fdi.exceptions import ParameterError, ShapeError
from fdi.metrics import model_flops

__all__ = ["LSTMFNN", "ONNXPredictor"]


#: Hyper-parameters that files saved before they existed were trained with.
_LEGACY_PARAMS: dict[str, Any] = {
    "downsample": 1,
    "window_stats": False,
    "learning_rate": 1e-3,
    "clip_grad_norm": None,
    "patience": 10,
    "monitor": "val_loss",
}


class LSTMFNN(ClassifierMixin, BaseEstimator):
    r"""Hybrid LSTM + feed-forward classifier of windows (the paper's proposed model).

    See the module docstring for the model, the input conventions, the
    missing-sample rule and the training procedure.

    Parameters
    ----------
    hidden_size : int
        LSTM hidden (and cell) state size per layer.
    num_layers : int
        Stacked LSTM layers.
    head : sequence of int
        Widths of the tanh hidden layers of the feed-forward head (may be
        empty); a linear layer to the classes and a softmax follow.
    attention : bool
        Pool all top-layer hidden states by dot-product attention instead of
        taking the final hidden state.
    channels : sequence of int, optional
        Channel indices of the windows to use; default all.
    downsample : int
        Front end: the LSTM runs on the means of non-overlapping blocks of
        ``downsample`` standardised samples (the last block of a window may
        be partial and is averaged over the samples it has), so a window of
        ``T`` samples takes ``ceil(T / downsample)`` recurrent steps.  1 feeds
        every sample.  Causal; streaming stays exact (:meth:`update`).
    window_stats : bool
        Append three statistics of every selected channel over the window
        (of the standardised samples :math:`z_t`, before ``downsample``) to
        the head's input, beside the LSTM summary: the mean, the standard
        deviation :math:`\sqrt{\mathrm{var}(z) + 10^{-6}}` and the rms first
        difference :math:`\sqrt{\sum_{t \ge 2} (z_t - z_{t-1})^2 / T + 10^{-6}}`
        (a high-pass energy: the broadband part of a fast signal such as the
        vibration, which block means remove).  Streaming keeps running sums.
    epochs : int
        Maximum number of training epochs.
    batch_size : int
        Mini-batch size (capped at the number of training windows).
    learning_rate : float
        Adam step size.
    weight_decay : float
        Adam's L2 penalty.
    clip_grad_norm : float, optional
        Rescale each mini-batch gradient to at most this global L2 norm
        (``torch.nn.utils.clip_grad_norm_``) before the Adam step; ``None``
        does not clip.
    patience : int
        Epochs without a better validation score before training stops.
    monitor : {"val_accuracy", "val_loss"}
        The early-stopping score: the validation accuracy (ties broken by
        the lower loss), or the validation cross-entropy.  On unseen records
        the loss can rise (confident errors) while the accuracy still
        improves; a record-wise cross-validation on the ``paper`` preset's
        training and validation records found the accuracy the better
        stopping signal (module docstring, Training).
    validation_fraction : float
        Fraction held out for early stopping, in ``[0, 1)``: of the *groups*
        when ``fit`` gets ``groups`` (scikit-learn's ``GroupShuffleSplit``
        with ``random_state``, so no record is on both sides), else of the
        windows, drawn by index.  0 (or too little data for a split with
        both sides non-empty) trains on everything for ``epochs`` epochs.
    standardize : bool
        Standardise every selected channel with the training mean and
        standard deviation.
    random_state : int, RandomState or None
        Seeds the validation split, the weight initialisation and the
        shuffling; a fixed int gives bit-identical fits on one machine.
    n_threads : int, optional
        ``torch.set_num_threads`` during ``fit``/``predict`` (the previous
        value is restored afterwards); default leaves torch's setting.

    Attributes
    ----------
    window_len_ : int
        Window length seen in ``fit`` (the default of :meth:`flops`).
    classes_ : ndarray of shape (n_classes,)
        Sorted class labels (any values); the network predicts their indices.
    n_features_in_ : int
        Number of channels (last axis) seen in ``fit``.
    channels_ : list of int
        Selected channel indices.
    mean_, scale_ : ndarray of shape (n_selected,)
        Standardisation (0 and 1 if ``standardize=False``).
    history_ : dict of str to list of float
        Per epoch: ``train_loss``, ``train_accuracy`` (running means over the
        epoch's mini-batches), ``val_loss``, ``val_accuracy`` (NaN without a
        validation split), for Figure 8.
    best_epoch_ : int
        Epoch (0-based) whose weights were restored.
    validation_ : {"groups", "windows", "none"}
        How the early-stopping split was drawn in the last ``fit``.
    validation_groups_ : ndarray
        The group ids held out for early stopping (sorted; empty unless
        ``validation_ == "groups"``).
    n_iter_ : int
        Epochs run.
    model_ : torch.nn.Module
        The trained network (logits out).
    stream_memory : str
        ``"prefix"`` (a class constant): :meth:`update` returns the
        probabilities of every sample since :meth:`reset_stream`, not of a
        sliding window (the streaming adapters restart it;
        :class:`fdi.diagnosis.ProbaDiagnoser`).
    """

    stream_memory = "prefix"

    def __init__(
        self,
        hidden_size: int = 64,
        num_layers: int = 1,
        head: Sequence[int] = (32,),
        attention: bool = False,
        channels: Sequence[int] | None = None,
        downsample: int = 4,
        window_stats: bool = True,
        epochs: int = 100,
        batch_size: int = 64,
        learning_rate: float = 3e-3,
        weight_decay: float = 0.0,
        clip_grad_norm: float | None = 1.0,
        patience: int = 20,
        monitor: str = "val_accuracy",
        validation_fraction: float = 0.15,
        standardize: bool = True,
        random_state: int | np.random.RandomState | None = None,
        n_threads: int | None = None,
    ) -> None:
        self.hidden_size = hidden_size
        self.num_layers = num_layers
        self.head = head
        self.attention = attention
        self.channels = channels
        self.downsample = downsample
        self.window_stats = window_stats
        self.epochs = epochs
        self.batch_size = batch_size
        self.learning_rate = learning_rate
        self.weight_decay = weight_decay
        self.clip_grad_norm = clip_grad_norm
        self.patience = patience
        self.monitor = monitor
        self.validation_fraction = validation_fraction
        self.standardize = standardize
        self.random_state = random_state
        self.n_threads = n_threads

    # ------------------------------------------------------------------ helpers
    def __sklearn_tags__(self) -> Any:
        tags = super().__sklearn_tags__()
        # NaN/inf are handled by the documented missing-sample rule.
        tags.input_tags.allow_nan = True
        return tags

    def _check_params(self) -> None:
        _check_int(self.hidden_size, "hidden_size", 1)
        _check_int(self.num_layers, "num_layers", 1)
        _as_int_tuple(self.head, "head")
        _check_int(self.downsample, "downsample", 1)
        _check_int(self.epochs, "epochs", 1)
        _check_int(self.batch_size, "batch_size", 1)
        _check_int(self.patience, "patience", 1)
        if self.monitor not in ("val_loss", "val_accuracy"):
            raise ParameterError(
                f"monitor must be 'val_loss' or 'val_accuracy'; found {self.monitor!r}"
            )
        _check_float(self.learning_rate, "learning_rate", 0.0, math.inf, incl_low=False)
        _check_float(self.weight_decay, "weight_decay", 0.0, math.inf, incl_low=True)
        _check_float(self.validation_fraction, "validation_fraction", 0.0, 1.0, incl_low=True)
        if self.clip_grad_norm is not None:
            _check_float(self.clip_grad_norm, "clip_grad_norm", 0.0, math.inf, incl_low=False)
        for name in ("attention", "window_stats", "standardize"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ParameterError(f"{name} must be a bool; found {getattr(self, name)!r}")
        if self.n_threads is not None:
            _check_int(self.n_threads, "n_threads", 1)

    def _windows(self, X: Any, *, reset: bool) -> NDArray[np.float64]:
        """Validate ``X`` into float windows ``(n, T, n_features_in_)``."""
        nd = 2 if sp.issparse(X) else X.ndim if hasattr(X, "ndim") else np.asarray(X).ndim
        if nd <= 2:  # 1-D and 0-D get scikit-learn's own "Reshape your data" error
            try:
                X2 = validate_data(self, X, reset=reset, ensure_all_finite=False, dtype=np.float64)
            except ValueError as exc:
                if "features" in str(exc) and not reset:
                    raise ShapeError(str(exc)) from exc
                raise
            return np.asarray(X2, dtype=np.float64)[:, None, :]
        if nd != 3:
            raise ShapeError(
                "X must be windows (n_windows, window_len, n_channels) or a 2-D matrix "
                f"(n_samples, n_features); found an array with {nd} dimension(s)"
            )
        X3 = check_array(X, allow_nd=True, ensure_all_finite=False, dtype=np.float64)
        if X3.shape[1] < 1 or X3.shape[2] < 1:
            raise ShapeError(f"X windows must be non-empty; found shape {X3.shape}")
        if reset:
            self.n_features_in_ = int(X3.shape[2])
            if hasattr(self, "feature_names_in_"):
                del self.feature_names_in_
        elif X3.shape[2] != self.n_features_in_:
            raise ShapeError(
                f"X has {X3.shape[2]} features, but {type(self).__name__} is expecting "
                f"{self.n_features_in_} features as input (channels, last axis)"
            )
        return X3

    def _prepare(self, X3: NDArray[np.float64]) -> NDArray[np.float32]:
        filled, _ = fill_missing(X3)
        Z = (filled[:, :, self.channels_] - self.mean_) / self.scale_
        return np.ascontiguousarray(Z, dtype=np.float32)

    def _build(self, n_classes: int) -> _Net:
        return _Net(
            len(self.channels_),
            int(self.hidden_size),
            int(self.num_layers),
            _as_int_tuple(self.head, "head"),
            n_classes,
            bool(self.attention),
            int(self.downsample),
            bool(self.window_stats),
        )

    class _Threads:
        def __init__(self, n: int | None) -> None:
            self.n = n
            self.prev = torch.get_num_threads()

        def __enter__(self) -> None:
            if self.n is not None:
                torch.set_num_threads(int(self.n))

        def __exit__(self, *exc: object) -> None:
            torch.set_num_threads(self.prev)

    # ------------------------------------------------------------------ fit
    def fit(self, X: Any, y: Any, groups: Any = None) -> LSTMFNN:
        """Train on windows ``X`` with labels ``y``.

        Parameters
        ----------
        X : array-like of shape (n_windows, window_len, n_channels) or (n_samples, n_features)
            Windows (2-D input: windows of length 1).
        y : array-like of shape (n_windows,)
            Class labels (any hashable values).
        groups : array-like of shape (n_windows,), optional
            Group (record) id of every window.  Given, the early-stopping
            split holds out whole groups (``GroupShuffleSplit``), so the
            validation score measures generalisation to unseen records;
            windows of one record are strongly correlated, and a split by
            window index lets the validation part leak into training.

        Returns
        -------
        self : LSTMFNN

        Raises
        ------
        ParameterError
            If a selected channel holds no finite value in any training
            window (all of ``X`` NaN or inf, for one): the missing-sample rule
            fills gaps from a channel's valid samples, and such a channel has
            none to learn from.
        """
        self._check_params()
        X3 = self._windows(X, reset=True)
        if y is None:
            raise ParameterError(
                f"{type(self).__name__} requires y to be passed, but the target y is None"
            )
        y_arr = np.asarray(y)
        if y_arr.ndim == 2 and y_arr.shape[1] == 1:
            y_arr = column_or_1d(y_arr, warn=True)  # DataConversionWarning, as sklearn
        if y_arr.ndim != 1 or y_arr.shape[0] != X3.shape[0]:
            raise ShapeError(
                f"y must be 1-D with one label per window; expected ({X3.shape[0]},) "
                f"but found {y_arr.shape}"
            )
        if y_arr.dtype.kind in "fc" and not np.isfinite(y_arr).all():
            kind = "NaN" if np.isnan(y_arr).any() else "infinity"
            raise ParameterError(f"Input y contains {kind}; labels must be finite")
        check_classification_targets(y_arr)
        self.classes_, y_idx = np.unique(y_arr, return_inverse=True)
        if self.classes_.shape[0] < 2:
            raise ParameterError(
                f"y must hold at least 2 classes; found 1 class ({self.classes_[0]!r})"
            )
        self.channels_ = self._channel_list(X3.shape[2])
        empty = [c for c in self.channels_ if not np.isfinite(X3[:, :, c]).any()]
        if empty:
            what = (
                "every value of X is NaN or inf"
                if not np.isfinite(X3).any()
                else f"channel(s) {', '.join(map(str, empty))} hold no finite value"
            )
            raise ParameterError(
                f"X must hold finite samples of every selected channel to train on; {what} "
                f"in the {X3.shape[0]} training window(s) of shape {X3.shape[1:]}"
            )
        self.window_len_ = int(X3.shape[1])
        rs = check_random_state(self.random_state)
        tr_idx, va_idx = self._split(X3.shape[0], groups, rs)
        filled, _ = fill_missing(X3)
        sel = filled[:, :, self.channels_]
        if self.standardize:
            mean = sel[tr_idx].mean(axis=(0, 1))
            std = sel[tr_idx].std(axis=(0, 1))
            self.mean_ = mean
            self.scale_ = np.where(std > 1e-12 * np.maximum(1.0, np.abs(mean)), std, 1.0)
        else:
            self.mean_ = np.zeros(len(self.channels_))
            self.scale_ = np.ones(len(self.channels_))
        Z = torch.from_numpy(np.ascontiguousarray((sel - self.mean_) / self.scale_, np.float32))
        Y = torch.from_numpy(y_idx.astype(np.int64))
        seed = int(rs.randint(0, 2**31 - 1))
        prev_det = torch.are_deterministic_algorithms_enabled()
        with self._Threads(self.n_threads), torch.random.fork_rng(devices=[]):
            torch.use_deterministic_algorithms(True)
            try:
                torch.manual_seed(seed)
                self._train(Z, Y, torch.from_numpy(tr_idx), torch.from_numpy(va_idx))
            finally:
                torch.use_deterministic_algorithms(prev_det)
        self._stream: dict[str, Any] | None = None
        return self

    def _split(
        self, n: int, groups: Any, rs: np.random.RandomState
    ) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """Training and validation indices (class docstring, ``validation_fraction``)."""
        frac = float(self.validation_fraction)
        if groups is not None:
            g = np.asarray(groups)
            if g.ndim != 1 or g.shape[0] != n:
                raise ShapeError(
                    f"groups must be 1-D with one group id per window; expected ({n},) "
                    f"but found {g.shape}"
                )
            if g.dtype.kind in "fc" and not np.isfinite(g).all():
                raise ParameterError("groups contains NaN or infinity; group ids must be finite")
            n_groups = np.unique(g).shape[0]
            n_val = math.ceil(frac * n_groups)  # GroupShuffleSplit's rounding
            if frac == 0.0 or n_groups - n_val < 1:
                self.validation_ = "none"
                self.validation_groups_ = np.unique(g)[:0]
                return np.arange(n), np.arange(0)
            from sklearn.model_selection import GroupShuffleSplit

            split = GroupShuffleSplit(n_splits=1, test_size=frac, random_state=rs)
            tr_idx, va_idx = next(split.split(np.zeros((n, 1)), groups=g))
            self.validation_ = "groups"
            self.validation_groups_ = np.unique(g[va_idx])
            return np.sort(tr_idx), np.sort(va_idx)
        self.validation_groups_ = np.arange(0)
        n_val = math.floor(frac * n)
        perm = rs.permutation(n)
        if n_val < 1 or n - n_val < 1:
            self.validation_ = "none"
            return np.arange(n), np.arange(0)
        self.validation_ = "windows"
        return np.sort(perm[n_val:]), np.sort(perm[:n_val])

    def _channel_list(self, n: int) -> list[int]:
        if self.channels is None:
            return list(range(n))
        try:
            idx = [int(c) for c in self.channels]
        except TypeError as exc:
            raise ParameterError(
                f"channels must be a sequence of indices in [0, {n}); found {self.channels!r}"
            ) from exc
        if not idx or any(not 0 <= c < n for c in idx) or len(set(idx)) != len(idx):
            raise ParameterError(
                f"channels must be distinct indices in [0, {n}); found {list(self.channels)!r}"
            )
        return idx

    def _train(self, Z: torch.Tensor, Y: torch.Tensor, tr: torch.Tensor, va: torch.Tensor) -> None:
        net = self._build(len(self.classes_))
        opt = torch.optim.Adam(
            net.parameters(), lr=float(self.learning_rate), weight_decay=float(self.weight_decay)
        )
        loss_fn = nn.CrossEntropyLoss()
        gen = torch.Generator().manual_seed(int(torch.randint(0, 2**31 - 1, (1,)).item()))
        hist: dict[str, list[float]] = {
            "train_loss": [],
            "train_accuracy": [],
            "val_loss": [],
            "val_accuracy": [],
        }
        bs = min(int(self.batch_size), len(tr))
        clip = None if self.clip_grad_norm is None else float(self.clip_grad_norm)
        by_loss = self.monitor == "val_loss"
        best_key: tuple[float, ...] = (math.inf, math.inf)
        best_state, best_epoch, wait = None, 0, 0
        Ztr, Ytr = Z[tr], Y[tr]
        Zva, Yva = Z[va], Y[va]
        epoch = 0
        for epoch in range(int(self.epochs)):
            net.train()
            order = torch.randperm(len(tr), generator=gen)
            tot_loss, tot_hit = 0.0, 0
            for start in range(0, len(tr), bs):
                b = order[start : start + bs]
                opt.zero_grad()
                logits = net(Ztr[b])
                loss = loss_fn(logits, Ytr[b])
                loss.backward()
                if clip is not None:
                    nn.utils.clip_grad_norm_(net.parameters(), clip)
                opt.step()
                tot_loss += float(loss.detach()) * len(b)
                tot_hit += int((logits.detach().argmax(1) == Ytr[b]).sum())
            hist["train_loss"].append(tot_loss / len(tr))
            hist["train_accuracy"].append(tot_hit / len(tr))
            if len(va):
                net.eval()
                with torch.inference_mode():
                    lv = net(Zva)
                    vloss = float(loss_fn(lv, Yva))
                    vacc = float((lv.argmax(1) == Yva).float().mean())
                hist["val_loss"].append(vloss)
                hist["val_accuracy"].append(vacc)
                key = (vloss,) if by_loss else (-vacc, vloss)
                if key < best_key:
                    best_key, best_epoch, wait = key, epoch, 0
                    best_state = copy.deepcopy(net.state_dict())
                else:
                    wait += 1
                    if wait >= int(self.patience):
                        break
            else:
                hist["val_loss"].append(math.nan)
                hist["val_accuracy"].append(math.nan)
                best_epoch = epoch
        if best_state is not None:
            net.load_state_dict(best_state)
        net.eval()
        self.model_ = net
        self.history_ = hist
        self.best_epoch_ = int(best_epoch)
        self.n_iter_ = int(epoch + 1)

    # ------------------------------------------------------------------ predict
    def predict_proba(self, X: Any) -> NDArray[np.float64]:
        """Class probabilities (softmax of the head), columns in ``classes_`` order.

        Parameters
        ----------
        X : array-like of shape (n_windows, window_len, n_channels) or (n_samples, n_features)

        Returns
        -------
        ndarray of shape (n_windows, n_classes)
        """
        check_is_fitted(self, "model_")
        Z = torch.from_numpy(self._prepare(self._windows(X, reset=False)).astype(np.float64))
        # In double precision, so that a window's probabilities do not depend on the
        # other windows of the batch (float32 kernels round by batch layout).
        with self._Threads(self.n_threads), torch.inference_mode():
            logits = _double_net(self.model_)(Z)
            p = torch.softmax(logits, dim=-1)
        return p.numpy().copy()

    def predict(self, X: Any) -> NDArray[Any]:
        """Most probable class label per window.

        Parameters
        ----------
        X : array-like of shape (n_windows, window_len, n_channels) or (n_samples, n_features)

        Returns
        -------
        ndarray of shape (n_windows,)
        """
        proba = self.predict_proba(X)  # checks fitted before classes_ is touched
        return self.classes_[np.argmax(proba, axis=1)]

    # ------------------------------------------------------------------ streaming
    def _stream_params(self) -> dict[str, Any]:
        dt = _STREAM_DTYPE
        sd = {
            k: v.detach().numpy().astype(np.float64) for k, v in self.model_.state_dict().items()
        }
        L, H = int(self.num_layers), int(self.hidden_size)
        W0 = sd["lstm.weight_ih_l0"].T
        Wr = np.zeros((max(L - 1, 1), H, 4 * H))
        U = np.zeros((L, H, 4 * H))
        b = np.zeros((L, 4 * H))
        for layer in range(L):
            if layer:
                Wr[layer - 1] = sd[f"lstm.weight_ih_l{layer}"].T
            U[layer] = sd[f"lstm.weight_hh_l{layer}"].T
            b[layer] = sd[f"lstm.bias_ih_l{layer}"] + sd[f"lstm.bias_hh_l{layer}"]
        if self.attention:
            att = np.concatenate([sd["attn.weight"].ravel(), sd["attn.bias"].ravel()])
        else:
            att = np.zeros(H + 1)
        dense = sorted(
            {int(k.split(".")[1]) for k in sd if k.startswith("head.") and k.endswith("weight")}
        )
        head = [(sd[f"head.{i}.weight"].T, sd[f"head.{i}.bias"]) for i in dense]
        sizes = [head[0][0].shape[0]] + [w.shape[1] for w, _ in head]
        hw = np.concatenate([np.concatenate([w.ravel(), bb]) for w, bb in head])

        def c(a: NDArray[Any]) -> NDArray[Any]:
            return np.ascontiguousarray(a, dtype=dt)

        return {
            "W0": c(W0),
            "Wr": c(Wr),
            "U": c(U),
            "b": c(b),
            "att": c(att),
            "use_att": bool(self.attention),
            "k_ds": int(self.downsample),
            "use_stats": bool(self.window_stats),
            "hw": c(hw),
            "sizes": np.asarray(sizes, dtype=np.int64),
            "head": [(c(w), c(bb)) for w, bb in head],
            "inv_scale": (1.0 / self.scale_).astype(np.float64),
            "norm": np.ascontiguousarray(
                np.stack([np.asarray(self.mean_, dtype=np.float64), 1.0 / self.scale_])
            ),
            "idx": np.asarray(self.channels_, dtype=np.int64),
            "max_width": int(max(sizes)),
        }

    def reset_stream(self, engine: str = "auto") -> LSTMFNN:
        """Start a new stream: zero LSTM state, empty attention pool, no held samples.

        Parameters
        ----------
        engine : {"auto", "numba", "numpy"}
            Streaming kernel: the hand-written numba cell (``"auto"`` when
            numba imports) or the vectorised numpy fallback.

        Returns
        -------
        self : LSTMFNN
        """
        check_is_fitted(self, "model_")
        if engine not in ("auto", "numba", "numpy"):
            raise ParameterError(f"engine must be 'auto', 'numba' or 'numpy'; found {engine!r}")
        if engine == "numba" and not _HAVE_NUMBA:  # pragma: no cover
            raise ParameterError("engine='numba' requested but numba is not importable")
        use_nb = _HAVE_NUMBA and engine != "numpy"
        s: dict[str, Any] | None = getattr(self, "_stream", None)
        if s is None or s["params_id"] != id(self.model_):
            s = {"params_id": id(self.model_), "p": self._stream_params()}
            self._stream = s
        p = s["p"]
        dt = _STREAM_DTYPE
        L, H = int(self.num_layers), int(self.hidden_size)
        n_in = len(self.channels_)
        st64 = np.zeros((6, n_in))  # rows: last, blk, ssum, ssq, sdd, xprev
        st64[0] = np.nan
        s.update(
            engine="numba" if use_nb else "numpy",
            ints=np.array([p["k_ds"], p["use_stats"], p["use_att"], 0, 0], np.int64),
            st64=st64,
            hc=np.zeros((4, L, H), dt),  # h, c, ht, ct
            gates=np.zeros(4 * H, dt),
            z=np.zeros(H, dt),
            att_state=np.array([-np.inf, 0.0], dt),
            acc=np.zeros(H, dt),
            buf=np.zeros((2, p["max_width"]), dt),
            out=np.zeros(len(self.classes_), dt),
            x=np.zeros(n_in, dt),
            numpy=None if use_nb else _NumpyStream(p),
            t=0,
        )
        return self

    def update(self, x_t: Any) -> NDArray[np.float64]:
        """Feed one new sample; return the class probabilities after it.

        One LSTM cell step per layer, the (running) pooling, the head and the
        softmax: the result equals ``predict_proba`` of the window made of
        every sample since :meth:`reset_stream` (to float32 rounding).  With
        ``downsample > 1`` the step runs from the state after the last
        complete block on the mean of the block so far and is kept when the
        block completes (the batch network's partial last block), so the cost
        per sample stays one cell step per layer.

        Parameters
        ----------
        x_t : array-like of shape (n_features_in_,)
            One sample of all channels (missing values: NaN, held causally).

        Returns
        -------
        ndarray of shape (n_classes,)
        """
        s = getattr(self, "_stream", None)
        if s is None or "hc" not in s:
            check_is_fitted(self, "model_")
            raise ParameterError("call reset_stream() before update()")
        v = np.asarray(x_t, dtype=np.float64)
        if v.shape != (self.n_features_in_,):
            raise ShapeError(f"x_t must have shape ({self.n_features_in_},); found {v.shape}")
        p = s["p"]
        if s["numpy"] is not None or _stream_step_nb is None:
            sel = v[p["idx"]]
            last = s["st64"][0]
            last[:] = np.where(np.isfinite(sel), sel, last)
            sel = np.where(np.isfinite(last), last, self.mean_)
            s["x"][:] = (sel - self.mean_) * p["inv_scale"]
            s["numpy"].step(s["x"], s)
        else:
            _stream_step_nb(
                v, p["idx"], p["norm"], s["ints"], s["st64"], s["x"], p["W0"], p["Wr"],
                p["U"], p["b"], s["hc"], s["gates"], s["z"], p["att"], s["att_state"],
                s["acc"], p["hw"], p["sizes"], s["buf"], s["out"],
            )  # fmt: skip
        s["t"] += 1
        return s["out"].astype(np.float64)

    # ------------------------------------------------------------------ cost
    def flops(self, window_len: int | None = None) -> dict[str, int]:
        r"""Operations per inference: eq. (12) of the paper and an honest count.

        Eq. (12), :math:`\sum_l (N_{in}^l N_{out}^l + N_{out}^l)`, over the
        layer sizes ``(n_in, H), (H, H) ... , head ..., (., n_classes)``
        (:func:`fdi.metrics.model_flops`; the head's input is ``H + 3 n_in``
        with ``window_stats``): per streaming step the LSTM layers count
        once, per window ``ceil(window_len / downsample)`` times.  The honest
        count adds the front end (per sample and channel one add for the
        block sum, per block and channel one divide; ``window_stats``: per
        sample and channel 6 for the running sums of the sample, its square
        and its squared first difference, then per channel 8 for the mean,
        the variance, two square roots with their epsilon and the mean square
        difference), and,
        per LSTM layer and step, the four gates' input and recurrent
        products (:math:`2 \cdot 4H(N_{in}+H)` flops, multiply and add), the
        4H bias adds, 3H sigmoids and 2H tanh, 4H elementwise products and
        sums of the cell update; per head layer :math:`2 N_{in} N_{out}`
        products and sums, :math:`N_{out}` biases and tanh; attention's scores,
        softmax and weighted sum; the final softmax (``4 K``: max, subtract,
        exp, divide).  A sigmoid, tanh or exp counts as one operation.

        Parameters
        ----------
        window_len : int, optional
            Window length for the per-window figures; default the length of
            the windows given to ``fit`` (1 for 2-D input).

        Returns
        -------
        dict
            ``eq12_step``, ``eq12_window``, ``honest_step``, ``honest_window``.
        """
        check_is_fitted(self, "model_")
        T = int(window_len if window_len is not None else self._window_len())
        if T < 1:
            raise ParameterError(f"window_len must be >= 1; found {window_len!r}")
        n_in, H, L = len(self.channels_), int(self.hidden_size), int(self.num_layers)
        K = len(self.classes_)
        k_ds, stats = int(self.downsample), bool(self.window_stats)
        steps = -(-T // k_ds)  # recurrent steps per window
        widths = [H + (_N_STATS * n_in if stats else 0), *_as_int_tuple(self.head, "head"), K]
        head_pairs = list(itertools.pairwise(widths))
        lstm_pairs = [(n_in, H)] + [(H, H)] * (L - 1)
        eq_lstm = model_flops(lstm_pairs)
        eq_head = model_flops(head_pairs)

        def cell(ni: int) -> int:
            return 2 * 4 * H * (ni + H) + 4 * H + 3 * H + 2 * H + 4 * H

        h_lstm = cell(n_in) + (L - 1) * cell(H)
        h_head = sum(2 * a * b + b for a, b in head_pairs) + sum(b for _, b in head_pairs[:-1])
        h_soft = 4 * K
        if self.attention:
            # per step: score (2H + 1), online softmax (max, 2 exp, 3 updates), acc (3H), z (H)
            att_step = 2 * H + 1 + 6 + 4 * H
            att_window = steps * (2 * H + 1) + 4 * steps + 2 * steps * H + H
        else:
            att_step = att_window = 0
        if k_ds > 1:
            pool_step, pool_window = 2 * n_in, T * n_in + steps * n_in
        else:
            pool_step = pool_window = 0
        if stats:
            stat_step, stat_window = 6 * n_in + 8 * n_in, 6 * T * n_in + 8 * n_in
        else:
            stat_step = stat_window = 0
        return {
            "eq12_step": eq_lstm + eq_head,
            "eq12_window": steps * eq_lstm + eq_head,
            "honest_step": pool_step + stat_step + h_lstm + att_step + h_head + h_soft,
            "honest_window": (
                pool_window + stat_window + steps * h_lstm + att_window + h_head + h_soft
            ),
        }

    def _window_len(self) -> int:
        return int(getattr(self, "window_len_", 1))

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Save weights, scaling, classes and hyper-parameters (safetensors + JSON).

        Parameters
        ----------
        path : path-like
            Destination file (conventionally ``*.safetensors``).

        Returns
        -------
        pathlib.Path
        """
        check_is_fitted(self, "model_")
        arrays: dict[str, NDArray[Any]] = {
            f"net.{k}": v.detach().numpy().copy() for k, v in self.model_.state_dict().items()
        }
        arrays["mean"] = np.asarray(self.mean_, dtype=np.float64)
        arrays["scale"] = np.asarray(self.scale_, dtype=np.float64)
        cls = self.classes_
        numeric = cls.dtype.kind in "biuf"
        if numeric:
            arrays["classes"] = np.asarray(cls)
        params = self.get_params()
        rs = params["random_state"]
        params["random_state"] = int(rs) if isinstance(rs, (int, np.integer)) else None
        params["head"] = list(_as_int_tuple(params["head"], "head"))
        if params["channels"] is not None:
            params["channels"] = [int(c) for c in params["channels"]]
        meta = {
            "params": params,
            "classes": None if numeric else [str(c) for c in cls.tolist()],
            "classes_kind": cls.dtype.kind,
            "channels": [int(c) for c in self.channels_],
            "n_features_in": int(self.n_features_in_),
            "window_len": int(self.window_len_),
            "feature_names_in": (
                [str(f) for f in self.feature_names_in_]
                if hasattr(self, "feature_names_in_")
                else None
            ),
            "history": self.history_,
            "best_epoch": self.best_epoch_,
            "n_iter": self.n_iter_,
            "validation": self.validation_,
            "validation_groups": [
                v if isinstance(v, (int, float, str)) else str(v)
                for v in self.validation_groups_.tolist()
            ],
            "validation_groups_dtype": (
                self.validation_groups_.dtype.str
                if self.validation_groups_.dtype.kind in "biufU"
                else "object"
            ),
        }
        return write_bundle(path, type(self).__name__, arrays, json.loads(json.dumps(meta)))

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> LSTMFNN:
        """Load a model written by :meth:`save` (never unpickles; integrity-checked).

        Parameters
        ----------
        path : path-like

        Returns
        -------
        LSTMFNN
        """
        arrays, meta = read_bundle(path, cls.__name__)
        try:
            # files written before these hyper-parameters existed hold models
            # trained with the values they then had
            est = cls(**(_LEGACY_PARAMS | meta["params"]))
            est.channels_ = [int(c) for c in meta["channels"]]
            est.n_features_in_ = int(meta["n_features_in"])
            est.window_len_ = int(meta["window_len"])
            if meta.get("feature_names_in") is not None:
                est.feature_names_in_ = np.asarray(meta["feature_names_in"], dtype=object)
            if "classes" in arrays:
                est.classes_ = arrays["classes"]
            else:
                est.classes_ = np.asarray(meta["classes"])
            est.mean_ = arrays["mean"]
            est.scale_ = arrays["scale"]
            est.history_ = {k: [float(v) for v in vals] for k, vals in meta["history"].items()}
            est.best_epoch_ = int(meta["best_epoch"])
            est.n_iter_ = int(meta["n_iter"])
            est.validation_ = str(meta.get("validation", "windows"))
            est.validation_groups_ = np.asarray(
                meta.get("validation_groups", []),
                dtype=np.dtype(str(meta.get("validation_groups_dtype", "<i8"))),
            )
            net = est._build(len(est.classes_))
            state = {
                k[4:]: torch.from_numpy(v.copy()) for k, v in arrays.items() if k[:4] == "net."
            }
            net.load_state_dict(state, strict=True)
        except (KeyError, TypeError, RuntimeError) as exc:
            raise ParameterError(f"{str(path)!r} does not hold a valid LSTMFNN: {exc}") from exc
        net.eval()
        est.model_ = net
        est._stream = None
        return est

    # ------------------------------------------------------------------ ONNX
    def to_onnx(self, path: str | os.PathLike[str], *, window_len: int | None = None) -> Path:
        """Export the inference graph (channel selection, scaling, LSTM, head, softmax) to ONNX.

        The graph takes float32 windows ``(batch, window_len, n_features_in_)``
        with dynamic batch and time axes, already free of NaN (apply
        :func:`baselines.features.fill_missing` first, as
        :class:`ONNXPredictor` does), and returns the class probabilities.
        The class labels are stored in the model's metadata
        (``fdi_classes``).  Uses the TorchScript-based exporter
        (``dynamo=False``), which needs no extra package.

        Parameters
        ----------
        path : path-like
            Destination ``*.onnx`` file.
        window_len : int, optional
            Length of the example window traced (any length runs afterwards).

        Returns
        -------
        pathlib.Path
        """
        check_is_fitted(self, "model_")
        import warnings

        import onnx

        T = int(window_len or max(self._window_len(), 2))
        wrapper = _Exportable(copy.deepcopy(self.model_), self.channels_, self.mean_, self.scale_)
        wrapper.eval()
        dummy = torch.zeros(1, T, self.n_features_in_, dtype=torch.float32)
        dest = Path(path)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # exporter deprecation / tracer warnings
            torch.onnx.export(
                wrapper,
                (dummy,),
                str(dest),
                dynamo=False,
                input_names=["windows"],
                output_names=["proba"],
                dynamic_axes={"windows": {0: "batch", 1: "time"}, "proba": {0: "batch"}},
                opset_version=17,
            )
        model = onnx.load(str(dest))
        _drop_unused_outputs(model)
        entry = model.metadata_props.add()
        entry.key = "fdi_classes"
        entry.value = json.dumps(self.classes_.tolist())
        onnx.save(model, str(dest))
        return dest
