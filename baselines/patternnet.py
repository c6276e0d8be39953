# Over 700 lines: one estimator class; its inputs, inference, persistence and export share state.
r"""PatternNet: a shallow pattern-recognition network equivalent to MATLAB's ``patternnet``.

The network is the one Table 3 of the seed paper configures in MATLAB
(``patternnet(10)``): one hidden layer of ``hidden`` tansig units and a
softmax output layer with one unit per class,

.. math::

    a = \tanh(W_1 \tilde x + b_1), \qquad y = \operatorname{softmax}(W_2 a + b_2),

on inputs :math:`\tilde x` preprocessed as patternnet's default
``inputProcessFcns = {'removeconstantrows', 'mapminmax'}`` does (MATLAB
documentation of ``patternnet``, ``removeconstantrows``, ``mapminmax``):
features that are constant on the training data are removed, the others are
mapped to ``[-1, 1]`` by

.. math:: \tilde x = (y_{max} - y_{min}) \frac{x - x_{min}}{x_{max} - x_{min}} + y_{min}

with ``x_min, x_max`` taken over the training samples.  Targets are one-hot.

Data division follows ``dividerand`` (MATLAB documentation): a seeded random
permutation of the samples given to :meth:`PatternNet.fit`, cut into
``round(0.70 n)`` training, ``round(0.15 n)`` validation and the rest test
samples.  The *test* part of dividerand is held out and never used, neither
for training nor for early stopping (MATLAB only reports its error); keep a
separate test split (the ``fdi.data`` splits) for scoring.  Early stopping
counts validation failures as MATLAB's training loop does: an epoch whose
validation loss exceeds the best one so far increments the failure count, a
new best resets it, and training stops after ``max_fail`` consecutive
failures; the best-validation weights are restored.

Trainers
--------
``"trainlm"``
    Levenberg--Marquardt (Hagan & Menhaj 1994; MATLAB ``trainlm``) on the sum
    of squared errors of the softmax outputs against the one-hot targets,
    :math:`E = \sum_{n,k} (y_{nk} - t_{nk})^2`; this is what trainlm does, since
    it only supports ``mse``/``sse`` (it needs residuals for the Jacobian).
    The losses recorded in :attr:`PatternNet.history_` are the mean squared
    error ``E / (n K)``, the figure MATLAB's training record shows.  Each epoch
    solves :math:`\Delta x = -(J^T J + \mu I)^{-1} J^T e` with the analytic
    Jacobian of the residuals; a step that lowers the SSE is taken and
    :math:`\mu \leftarrow \mu\,\mu_{dec}`, otherwise :math:`\mu \leftarrow
    \mu\,\mu_{inc}` and the step is recomputed, until :math:`\mu > \mu_{max}`.
    :math:`J^T J` and :math:`J^T e` are summed from per-sample Kronecker
    factors without forming :math:`J` (``_Net.gauss_newton``), once per epoch;
    the :math:`\mu` retries only re-solve (Cholesky) and re-evaluate the SSE.
``"trainscg"``
    Scaled conjugate gradient (Møller 1993; MATLAB ``trainscg``, with its
    defaults ``sigma = 5e-5``, ``lambda = 5e-7``) on cross-entropy,
    patternnet's default performance function.
``"adam"``
    :class:`torch.optim.Adam` (float64) on cross-entropy, full batch: one Adam
    step per epoch on all training samples, so the epoch, the validation
    check and the history mean the same as for the other trainers.

Cross-entropy is normalised like MATLAB's performance functions, by the
number of target elements: :math:`-\sum_{n,k} t_{nk}\log y_{nk} / (n K)`.

Weights are initialised by the Nguyen--Widrow rule of MATLAB's ``initnw``
for the tansig hidden layer (inputs already scaled to ``[-1, 1]``); the
softmax output layer, whose transfer function has no finite active input
range, gets uniform random weights in ``[-1, 1]`` (``rands``), as initnw does
for such layers.

Streaming: :meth:`PatternNet.update` feeds one sample and returns
``predict_proba`` of the window of the last ``window_len_`` samples (the
features of :mod:`baselines._stream_buffer`, then the network on one vector).

The network math is in :mod:`baselines.patternnet_network`, the training
loops in :mod:`baselines.patternnet_training`.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.exceptions import NotFittedError
from sklearn.utils import check_random_state
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, validate_data
from threadpoolctl import threadpool_limits

from baselines._persist import read_bundle, write_bundle
from baselines._stream_buffer import check_sample, check_window_len, make_feature_stream
from baselines.channels import (
    DC_MOTOR_CHANNELS,
    _motor_json,
    check_model_features,
    resolve_motor,
)
from baselines.features import PHYSICS, SampleVector, WindowFeatures
from baselines.patternnet_network import _Net, _softmax
from baselines.patternnet_training import _Trainers
from fdi.exceptions import ParameterError, ShapeError
from fdi.metrics import model_flops

__all__ = ["PatternNet"]

_TRAINERS = ("trainlm", "trainscg", "adam")
#: The measured channels lead :data:`~baselines.features.DC_MOTOR_CHANNELS` (then the
#: known inputs): the default ``channels`` on that layout.
_DC_MOTOR_MEASURED = 5
_FEATURES = ("sample", "window")
_YMIN, _YMAX = -1.0, 1.0


def _as_tuple(v: Any) -> Any:
    return tuple(v) if isinstance(v, list) else v


class PatternNet(ClassifierMixin, _Trainers, BaseEstimator):
    """Shallow tansig-softmax classifier equivalent to MATLAB's ``patternnet`` (module docs).

    Parameters
    ----------
    hidden : int
        Number of tansig hidden units (Table 3: 10).
    trainer : {"trainlm", "trainscg", "adam"}
        Training algorithm (module docstring).
    features : {"sample", "window"}
        For 3-D windows: ``"sample"`` feeds the window-mean channel vector of
        :class:`~baselines.features.SampleVector` (Table 3's 5-neuron input),
        ``"window"`` the :class:`~baselines.features.WindowFeatures`.  A 2-D
        matrix ``(n_samples, n_features)`` is used as is (``channels``
        ignored).
    channels : sequence of int or None, default None
        Channels of the windows to use.  ``None``: all channels of ``X``,
        except on the DC-motor window layout (``channel_names`` is
        :data:`~baselines.features.DC_MOTOR_CHANNELS` and ``X`` has its
        seven channels), where it is the five measured channels
        ``(0, 1, 2, 3, 4)`` without the known inputs ``voltage_cmd`` and
        ``setpoint`` (Table 3's 5-neuron input).
    epochs : int
        Maximum number of epochs.
    max_fail : int
        Consecutive validation failures that stop training.
    mu, mu_dec, mu_inc, mu_max : float
        trainlm's damping and its schedule (MATLAB defaults).
    min_grad : float
        Stop when the gradient norm falls below this.
    goal : float
        Stop when the training loss reaches this.
    divide : tuple of 3 floats
        dividerand's train/validation/test ratios; the test part is unused.
    learning_rate : float
        Adam's step size.
    random_state : int, RandomState or None
        Seeds the division and the initial weights.
    n_threads : int or None, default 1
        Threads of the BLAS and OpenMP pools (``threadpoolctl``) and, for the
        ``adam`` trainer, of torch (``torch.set_num_threads``) during
        :meth:`fit`; the previous settings are restored.  ``None`` leaves them
        alone.  One thread is the default because every kernel of a network
        this small is too short to share: with idle pool threads spinning
        (OpenBLAS and OpenMP workers busy-wait after each parallel region)
        on cores that other processes also need, training is many times
        slower: on a 2-core machine shared with other jobs, ``adam`` 5-40x
        with two torch threads and ``trainlm`` 5-16x with two BLAS threads
        (the spinning is the cause: with ``OMP_WAIT_POLICY=PASSIVE`` two
        torch threads are as fast as one).
    fs : float
        Sampling rate for ``features="window"``.
    physics : {None, "dc-motor"}
        Append the DC-motor physics features of
        :class:`~baselines.features.WindowFeatures` (``features="window"``
        on 3-D windows only); with ``channels=()`` the model features
        (physics, residuals) are the only ones.
    residuals : bool or {"uio", "luenberger"}
        Append the model-residual features of
        :class:`~baselines.residual_features.ResidualFeatures` with this
        generator (``True``: ``"uio"``); same restriction as ``physics``.
    motor : DCMotorParams, str, mapping or None
        Motor parameters for ``physics`` and ``residuals``
        (:func:`~baselines.features.resolve_motor`); ``None``: ``DCMotorParams()``.
    channel_names : sequence of str
        Names of the window channels, in order, for ``physics`` and
        ``residuals`` (default :data:`~baselines.features.DC_MOTOR_CHANNELS`).

    Attributes
    ----------
    classes_ : ndarray
        Class labels.
    history_ : dict of str to list of float
        Per-epoch ``train_loss``, ``val_loss`` (and ``mu`` for trainlm), entry
        0 being the initial network.
    best_epoch_ : int
        Epoch of the returned (best-validation) weights.
    stop_reason_ : str
        ``"goal"``, ``"min_grad"``, ``"mu_max"``, ``"max_fail"`` or ``"epochs"``.
    n_epochs_ : int
        Epochs run.
    fit_time_ : float
        Seconds spent in :meth:`fit`.
    window_len_ : int or None
        Samples per window seen in :meth:`fit` (1 for 2-D input), the window
        of :meth:`update`; ``None`` for a model loaded from a file that does
        not record it.
    """

    def __init__(
        self,
        hidden: int = 10,
        trainer: str = "trainlm",
        features: str = "sample",
        channels: Sequence[int] | None = None,
        epochs: int = 1000,
        max_fail: int = 6,
        mu: float = 0.001,
        mu_dec: float = 0.1,
        mu_inc: float = 10.0,
        mu_max: float = 1e10,
        min_grad: float = 1e-7,
        goal: float = 0.0,
        divide: tuple[float, float, float] = (0.70, 0.15, 0.15),
        learning_rate: float = 1e-3,
        random_state: Any = None,
        n_threads: int | None = 1,
        fs: float = 2000.0,
        physics: str | None = None,
        residuals: bool | str = False,
        motor: Any = None,
        channel_names: Sequence[str] = DC_MOTOR_CHANNELS,
    ) -> None:
        self.hidden = hidden
        self.trainer = trainer
        self.features = features
        self.channels = channels
        self.epochs = epochs
        self.max_fail = max_fail
        self.mu = mu
        self.mu_dec = mu_dec
        self.mu_inc = mu_inc
        self.mu_max = mu_max
        self.min_grad = min_grad
        self.goal = goal
        self.divide = divide
        self.learning_rate = learning_rate
        self.random_state = random_state
        self.n_threads = n_threads
        self.fs = fs
        self.physics = physics
        self.residuals = residuals
        self.motor = motor
        self.channel_names = channel_names

    # ------------------------------------------------------------------ validation
    def _check_params(self) -> None:
        def is_int(v: Any, lo: int) -> bool:
            return bool(isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= lo)

        if not is_int(self.hidden, 1):
            raise ParameterError(f"hidden must be an int >= 1; found {self.hidden!r}")
        if self.trainer not in _TRAINERS:
            raise ParameterError(f"trainer must be one of {_TRAINERS}; found {self.trainer!r}")
        if self.features not in _FEATURES:
            raise ParameterError(f"features must be one of {_FEATURES}; found {self.features!r}")
        if not is_int(self.epochs, 0):
            raise ParameterError(f"epochs must be an int >= 0; found {self.epochs!r}")
        if not is_int(self.max_fail, 1):
            raise ParameterError(f"max_fail must be an int >= 1; found {self.max_fail!r}")
        for name in ("mu", "mu_max", "learning_rate", "fs"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ParameterError(f"{name} must be a finite number > 0; found {v!r}")
        if not (0 < self.mu_dec < 1):
            raise ParameterError(f"mu_dec must be in (0, 1); found {self.mu_dec!r}")
        if not self.mu_inc > 1:
            raise ParameterError(f"mu_inc must be > 1; found {self.mu_inc!r}")
        for name in ("min_grad", "goal"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v >= 0):
                raise ParameterError(f"{name} must be a number >= 0; found {v!r}")
        div = np.asarray(self.divide, dtype=float) if np.ndim(self.divide) == 1 else None
        if div is None or div.shape != (3,) or (div < 0).any() or div[0] <= 0:
            raise ParameterError(
                "divide must be 3 ratios (train, val, test) >= 0 with train > 0; "
                f"found {self.divide!r}"
            )
        if self.n_threads is not None and not is_int(self.n_threads, 1):
            raise ParameterError(
                f"n_threads must be None or an int >= 1; found {self.n_threads!r}"
            )
        if self.physics is not None and self.physics not in PHYSICS:
            raise ParameterError(
                f"physics must be None or one of {PHYSICS}; found {self.physics!r}"
            )

    def _channels_for(self, n_channels: int) -> list[int] | None:
        """Return the ``channels`` to select from windows of ``n_channels`` (None: all).

        ``channels=None`` means all channels, except on the DC-motor window
        layout (class docstring), where it is the measured channels.
        """
        if self.channels is not None:
            return [int(c) for c in self.channels]
        names = tuple(self.channel_names)
        if names == DC_MOTOR_CHANNELS and n_channels == len(names):
            return list(range(_DC_MOTOR_MEASURED))
        return None

    def _window_features(self, n_channels: int) -> WindowFeatures:
        return WindowFeatures(
            channels=self._channels_for(n_channels),
            fs=self.fs,
            physics=self.physics,
            motor=self.motor,
            channel_names=self.channel_names,
            residuals=self.residuals,
        )

    def _features_2d(self, X: Any, *, fit: bool) -> NDArray[np.float64]:
        """Turn the input into the network's raw feature matrix."""
        if fit:
            check_model_features(self.physics, self.residuals, self.features, np.ndim(X))
            if not self._is_windows(X):
                self.transformer_: SampleVector | WindowFeatures | None = None
                self.input_ndim_ = 2
                self.window_len_: int | None = 1
                return np.asarray(X, dtype=float)  # already validated by validate_data
            Xa = np.asarray(X, dtype=float)
            if Xa.shape[0] < 1:
                raise ShapeError(f"X must hold at least 1 window; found shape {Xa.shape}")
            tr: SampleVector | WindowFeatures
            if self.features == "sample":
                tr = SampleVector(channels=self._channels_for(Xa.shape[2]))
            else:
                tr = self._window_features(Xa.shape[2])
            tr.fit(Xa)
            self.transformer_ = tr
            self.input_ndim_ = 3
            self.window_len_ = int(Xa.shape[1])
            self.n_features_in_ = Xa.shape[2]
            return np.asarray(tr.transform(Xa), dtype=float)
        if self.transformer_ is None:
            # 2-D: scikit-learn's validation (finite values, feature count, messages).
            return np.asarray(validate_data(self, X, reset=False), dtype=float)
        Xa = np.asarray(X, dtype=float)
        if Xa.ndim != 3:
            raise ShapeError(
                f"X must be windows (n_windows, window_len, n_channels) as in fit; "
                f"found shape {Xa.shape}"
            )
        if Xa.shape[-1] != self.n_features_in_:
            raise ShapeError(
                f"X has {Xa.shape[-1]} channels; expected {self.n_features_in_} as in fit"
            )
        return np.asarray(self.transformer_.transform(Xa), dtype=float)

    @staticmethod
    def _is_windows(X: Any) -> bool:
        nd = getattr(X, "ndim", None)
        if nd is None and isinstance(X, (list, tuple)):
            nd = np.asarray(X).ndim
        return nd == 3

    # ------------------------------------------------------------------ fitting
    def fit(self, X: Any, y: Any) -> PatternNet:
        """Divide the data (dividerand), scale (mapminmax) and train.

        Parameters
        ----------
        X : array-like of shape (n, n_features) or (n, window_len, n_channels)
        y : array-like of shape (n,)

        Returns
        -------
        self : PatternNet
        """
        self._check_params()
        t0 = time.perf_counter()
        if self._is_windows(X):
            y_arr = np.asarray(y)
            n_win = len(X)
            if y_arr.ndim != 1 or y_arr.shape[0] != n_win:
                raise ShapeError(
                    f"y must be 1-D with one label per window ({n_win}); found shape {y_arr.shape}"
                )
        else:
            X, y_arr = validate_data(self, X, y)
        check_classification_targets(y_arr)
        F = self._features_2d(X, fit=True)
        self.classes_, yi = np.unique(y_arr, return_inverse=True)
        if len(self.classes_) < 2:
            raise ParameterError(
                f"y must hold at least 2 classes; found {len(self.classes_)} class"
            )
        n = F.shape[0]
        rng = check_random_state(self.random_state)
        # dividerand: random permutation, round(r * n) per part, the test part unused.
        ratios = np.asarray(self.divide, dtype=float) / float(np.sum(self.divide))
        perm = rng.permutation(n)
        n_tr = max(1, round(ratios[0] * n))
        n_va = min(n - n_tr, round(ratios[1] * n))
        tr_idx, va_idx = perm[:n_tr], perm[n_tr : n_tr + n_va]
        self.divide_indices_ = {"train": tr_idx, "val": va_idx, "test": perm[n_tr + n_va :]}

        # removeconstantrows + mapminmax on the training part.
        Ft = F[tr_idx]
        xmin, xmax = Ft.min(axis=0), Ft.max(axis=0)
        keep = np.flatnonzero(xmax > xmin)  # removeconstantrows (max_range 0)
        if keep.size == 0:
            keep = np.arange(F.shape[1])[:1]  # keep one input so the network is defined
        self.keep_ = keep
        self.xoffset_ = xmin[keep]
        xrange = (xmax - xmin)[keep]
        # mapminmax: gain = (ymax - ymin) / (xmax - xmin); a zero range (only possible
        # here when every feature is constant) gets gain 1, as mapminmax does.
        self.gain_ = np.where(xrange > 0, (_YMAX - _YMIN) / np.where(xrange > 0, xrange, 1.0), 1.0)
        Z = self._mapminmax(F)
        k = len(self.classes_)
        T = np.eye(k)[yi]
        net = _Net(Z.shape[1], int(self.hidden), k)
        w0 = self._initnw(net, rng)
        with self._thread_limits():
            Xtr, Ttr, Xva, Tva = Z[tr_idx], T[tr_idx], Z[va_idx], T[va_idx]
            if self.trainer == "trainlm":
                w = self._train_lm(net, w0, Xtr, Ttr, Xva, Tva)
            elif self.trainer == "trainscg":
                w = self._train_scg(net, w0, Xtr, Ttr, Xva, Tva)
            else:
                w = self._train_adam(net, w0, Xtr, Ttr, Xva, Tva)
        self._set_weights(net, w)
        self.fit_time_ = time.perf_counter() - t0
        return self

    def _set_weights(self, net: _Net, w: NDArray[np.float64]) -> None:
        W1, b1, W2, b2 = net.unpack(w)
        self.W1_, self.b1_, self.W2_, self.b2_ = W1.copy(), b1.copy(), W2.copy(), b2.copy()
        self._fold()

    def _fold(self) -> None:
        # mapminmax folded into the first layer for the one-sample fast path.
        self._W1f = self.W1_ * self.gain_[None, :]
        self._b1f = self.b1_ + self.W1_ @ (_YMIN - self.xoffset_ * self.gain_)

    def _mapminmax(self, F: NDArray[np.float64]) -> NDArray[np.float64]:
        out: NDArray[np.float64] = (F[:, self.keep_] - self.xoffset_) * self.gain_ + _YMIN
        return out

    @contextlib.contextmanager
    def _thread_limits(self) -> Iterator[None]:
        """``n_threads`` threads for BLAS/OpenMP (threadpoolctl) and torch, restored after."""
        if self.n_threads is None:
            yield
            return
        n = int(self.n_threads)
        with threadpool_limits(limits=n):
            if self.trainer != "adam":
                yield
                return
            import torch

            prev = torch.get_num_threads()
            torch.set_num_threads(n)
            try:
                yield
            finally:
                torch.set_num_threads(prev)

    # ------------------------------------------------------------------ inference
    def predict_proba(self, X: Any) -> NDArray[np.float64]:
        """Class probabilities (softmax outputs), bare numpy forward pass.

        Parameters
        ----------
        X : array-like of shape (n, n_features) or (n, window_len, n_channels)

        Returns
        -------
        ndarray of shape (n, n_classes)
        """
        check_is_fitted(self, "W1_")
        Z = self._mapminmax(self._features_2d(X, fit=False))
        a = np.tanh(Z @ self.W1_.T + self.b1_)
        return _softmax(a @ self.W2_.T + self.b2_)

    def predict(self, X: Any) -> NDArray[Any]:
        """Predicted class labels.

        Parameters
        ----------
        X : array-like of shape (n, n_features) or (n, window_len, n_channels)

        Returns
        -------
        ndarray of shape (n,)
        """
        proba = self.predict_proba(X)
        out: NDArray[Any] = self.classes_[np.argmax(proba, axis=1)]
        return out

    def predict_one(self, x: Any) -> Any:
        """Class label of one sample, with minimal overhead.

        Parameters
        ----------
        x : array-like
            For a model fitted on 2-D data, one feature row ``(n_features,)``;
            for ``features="sample"`` on windows, one sample's channel vector
            ``(n_channels,)`` (the window mean of one sample is itself); for
            ``features="window"``, one window ``(window_len, n_channels)``.

        Returns
        -------
        label
            Element of :attr:`classes_`.
        """
        try:
            W1f = self._W1f
        except AttributeError:
            raise NotFittedError(
                "This PatternNet instance is not fitted yet; call 'fit' before predict_one"
            ) from None
        if self.input_ndim_ == 3:
            if self.features == "window":
                return self.predict(np.asarray(x, dtype=float)[None])[0]
            assert self.transformer_ is not None
            x = np.asarray(x, dtype=float)
            if x.shape != (self.n_features_in_,):
                raise ShapeError(f"x must have shape ({self.n_features_in_},); found {x.shape}")
            x = x[self.transformer_.channels_]
        else:
            x = np.asarray(x, dtype=float)
            if x.shape != (self.n_features_in_,):
                raise ShapeError(f"x must have shape ({self.n_features_in_},); found {x.shape}")
        z = self.W2_ @ np.tanh(W1f @ x[self.keep_] + self._b1f) + self.b2_
        return self.classes_[int(z.argmax())]  # argmax of softmax = argmax of its input

    # ------------------------------------------------------------------ streaming
    def reset_stream(self, window_len: int | None = None) -> PatternNet:
        """Start a new stream: an empty window (every sample missing).

        Parameters
        ----------
        window_len : int, optional
            Samples of the sliding window; default ``window_len_``, the window
            length seen in :meth:`fit`.

        Returns
        -------
        self : PatternNet

        Raises
        ------
        NotFittedError
            Before :meth:`fit`.
        ParameterError
            For a ``window_len`` that is not an int >= 2, or none known.
        """
        check_is_fitted(self, "W1_")
        feats = None
        if self.input_ndim_ == 3:
            L = check_window_len(
                getattr(self, "window_len_", None) if window_len is None else window_len
            )
            feats = make_feature_stream(self.transformer_, L)
        self._stream: dict[str, Any] = {"fitted": self.W1_, "features": feats}
        return self

    def update(self, x_t: Any) -> NDArray[np.float64]:
        """Feed one new sample; return the class probabilities of the window ending with it.

        The result is ``predict_proba`` of the last ``window_len`` samples
        since :meth:`reset_stream` (oldest first), missing samples before the
        stream's start counting as NaN, to rounding (tested to 1e-9): the
        features of :mod:`baselines._stream_buffer` (incremental for
        ``features="window"``), then the network on one vector.  The first
        call after :meth:`fit` starts the stream itself.  For a model fitted
        on a 2-D matrix, ``x_t`` is one row and the result its ``predict_proba``.

        Parameters
        ----------
        x_t : array-like of shape (n_features_in_,)
            One sample of every channel (NaN: missing).

        Returns
        -------
        ndarray of shape (n_classes,)

        Raises
        ------
        NotFittedError
            Before :meth:`fit`.
        ShapeError
            If ``x_t`` does not hold ``n_features_in_`` values.
        """
        s = getattr(self, "_stream", None)
        if s is None or s["fitted"] is not getattr(self, "W1_", None):
            self.reset_stream()
            s = self._stream
        v = check_sample(x_t, int(self.n_features_in_))
        if s["features"] is None:
            return self.predict_proba(v[None])[0]
        f = s["features"].update(v)
        z = (f[self.keep_] - self.xoffset_) * self.gain_ + _YMIN
        a = np.tanh(z[None] @ self.W1_.T + self.b1_)
        out: NDArray[np.float64] = _softmax(a @ self.W2_.T + self.b2_)[0]
        return out

    # ------------------------------------------------------------------ cost
    def flops(self) -> dict[str, Any]:
        """Operations per inference: eq. (12) and an honest count.

        Returns
        -------
        dict
            ``eq12``: :func:`fdi.metrics.model_flops` of the two layers;
            ``honest``: every arithmetic operation of one forward pass on a
            feature vector -- mapminmax (subtract, multiply, add per input),
            each layer's ``N_in N_out`` multiplies and ``N_in N_out`` adds
            (bias included), ``hidden`` tanh, and the softmax (max, K
            subtractions, K exp, K-1 adds, K divides), each transcendental
            counted as one operation; ``breakdown``: the parts.
        """
        check_is_fitted(self, "W1_")
        d, h, k = self.W1_.shape[1], self.W1_.shape[0], self.W2_.shape[0]
        br = {
            "mapminmax": 3 * d,
            "layer1_mac": 2 * d * h,
            "tanh": h,
            "layer2_mac": 2 * h * k,
            "softmax_max": k - 1,
            "softmax_sub": k,
            "softmax_exp": k,
            "softmax_sum": k - 1,
            "softmax_div": k,
        }
        return {
            "eq12": model_flops([(d, h), (h, k)]),
            "honest": int(sum(br.values())),
            "breakdown": br,
        }

    # ------------------------------------------------------------------ persistence
    def _meta_params(self) -> dict[str, Any]:
        p = self.get_params()
        if p["channels"] is not None:
            p["channels"] = [int(c) for c in p["channels"]]
        p["divide"] = [float(v) for v in p["divide"]]
        p["motor"] = _motor_json(p["motor"])
        p["channel_names"] = [str(c) for c in p["channel_names"]]
        if not (p["random_state"] is None or isinstance(p["random_state"], (int, np.integer))):
            p["random_state"] = None  # a RandomState object cannot be stored; see save()
        elif p["random_state"] is not None:
            p["random_state"] = int(p["random_state"])
        return p

    def save(self, path: str | os.PathLike[str]) -> None:
        """Save weights, scaling, classes and hyper-parameters (safetensors + JSON).

        A ``random_state`` that is a ``RandomState`` object is stored as ``None``.

        Parameters
        ----------
        path : path-like
        """
        check_is_fitted(self, "W1_")
        arrays: dict[str, NDArray[Any]] = {
            "W1": self.W1_,
            "b1": self.b1_,
            "W2": self.W2_,
            "b2": self.b2_,
            "keep": self.keep_.astype(np.int64),
            "xoffset": self.xoffset_,
            "gain": self.gain_,
        }
        for key, vals in self.history_.items():
            arrays[f"history.{key}"] = np.asarray(vals, dtype=float)
        numeric = self.classes_.dtype.kind in "biuf"
        if numeric:
            arrays["classes"] = self.classes_
        meta = {
            "params": self._meta_params(),
            "classes": None if numeric else [str(c) for c in self.classes_],
            "input_ndim": int(self.input_ndim_),
            "n_features_in": int(self.n_features_in_),
            "best_epoch": int(self.best_epoch_),
            "stop_reason": self.stop_reason_,
            "fit_time": float(self.fit_time_),
            "window_len": getattr(self, "window_len_", None),
        }
        write_bundle(path, type(self).__name__, arrays, meta)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> PatternNet:
        """Load a model written by :meth:`save`; refuses tampered or foreign files.

        Parameters
        ----------
        path : path-like

        Returns
        -------
        PatternNet
        """
        arrays, meta = read_bundle(path, cls.__name__)
        params = {k: _as_tuple(v) for k, v in meta["params"].items()}
        if isinstance(params.get("motor"), dict):
            params["motor"] = resolve_motor(params["motor"])
        est = cls(**params)
        est.W1_, est.b1_, est.W2_, est.b2_ = arrays["W1"], arrays["b1"], arrays["W2"], arrays["b2"]
        est.keep_, est.xoffset_, est.gain_ = arrays["keep"], arrays["xoffset"], arrays["gain"]
        est.classes_ = (
            arrays["classes"] if meta["classes"] is None else np.asarray(meta["classes"])
        )
        est.history_ = {
            k.split(".", 1)[1]: v.tolist() for k, v in arrays.items() if k.startswith("history.")
        }
        est.input_ndim_ = int(meta["input_ndim"])
        est.n_features_in_ = int(meta["n_features_in"])
        est.best_epoch_, est.stop_reason_ = int(meta["best_epoch"]), str(meta["stop_reason"])
        est.n_epochs_ = len(est.history_["train_loss"]) - 1
        est.fit_time_ = float(meta["fit_time"])
        wl = meta.get("window_len")
        est.window_len_ = None if wl is None else int(wl)
        est.transformer_ = None
        if est.input_ndim_ == 3:
            # The feature transformers are stateless beyond the layout: refit on a dummy.
            dummy = np.zeros((1, 2, est.n_features_in_))
            tr: SampleVector | WindowFeatures
            if est.features == "sample":
                tr = SampleVector(channels=est._channels_for(est.n_features_in_))
            else:
                tr = est._window_features(est.n_features_in_)
            est.transformer_ = tr.fit(dummy)
        est._fold()
        return est

    # ------------------------------------------------------------------ ONNX
    def to_onnx(self, path: str | os.PathLike[str]) -> None:
        """Export the network (scaling included) as an ONNX graph, float32, opset 17.

        The graph takes the raw feature matrix ``(n, n_raw_features)`` (the
        output of the feature transformer for windows, the matrix itself for
        2-D input) and returns ``probabilities`` ``(n, n_classes)``.

        Parameters
        ----------
        path : path-like
        """
        import onnx
        from onnx import TensorProto, helper, numpy_helper

        check_is_fitted(self, "W1_")
        f32 = np.float32
        n_raw = self._n_raw_features()
        inits = [
            numpy_helper.from_array(self.keep_.astype(np.int64), "keep"),
            numpy_helper.from_array(self.xoffset_.astype(f32), "xoffset"),
            numpy_helper.from_array(self.gain_.astype(f32), "gain"),
            numpy_helper.from_array(np.array(_YMIN, dtype=f32), "ymin"),
            numpy_helper.from_array(self.W1_.T.astype(f32), "W1T"),
            numpy_helper.from_array(self.b1_.astype(f32), "b1"),
            numpy_helper.from_array(self.W2_.T.astype(f32), "W2T"),
            numpy_helper.from_array(self.b2_.astype(f32), "b2"),
        ]
        nodes = [
            helper.make_node("Gather", ["X", "keep"], ["xk"], axis=1),
            helper.make_node("Sub", ["xk", "xoffset"], ["xs"]),
            helper.make_node("Mul", ["xs", "gain"], ["xg"]),
            helper.make_node("Add", ["xg", "ymin"], ["xn"]),
            helper.make_node("MatMul", ["xn", "W1T"], ["h1"]),
            helper.make_node("Add", ["h1", "b1"], ["h2"]),
            helper.make_node("Tanh", ["h2"], ["a"]),
            helper.make_node("MatMul", ["a", "W2T"], ["z1"]),
            helper.make_node("Add", ["z1", "b2"], ["z"]),
            helper.make_node("Softmax", ["z"], ["probabilities"], axis=1),
        ]
        graph = helper.make_graph(
            nodes,
            "PatternNet",
            [helper.make_tensor_value_info("X", TensorProto.FLOAT, ["n", n_raw])],
            [
                helper.make_tensor_value_info(
                    "probabilities", TensorProto.FLOAT, ["n", len(self.classes_)]
                )
            ],
            inits,
        )
        model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
        model.ir_version = 8
        onnx.checker.check_model(model)
        onnx.save(model, str(path))

    def _n_raw_features(self) -> int:
        if self.transformer_ is None:
            return int(self.n_features_in_)
        if isinstance(self.transformer_, WindowFeatures):
            return len(self.transformer_.feature_names_)
        return len(self.transformer_.channels_)

    def onnx_predict_proba(self, path: str | os.PathLike[str], X: Any) -> NDArray[np.float64]:
        """Class probabilities from an exported graph, by onnxruntime.

        Parameters
        ----------
        path : path-like
            File written by :meth:`to_onnx`.
        X : array-like
            As for :meth:`predict_proba` (features are extracted in numpy).

        Returns
        -------
        ndarray of shape (n, n_classes)
        """
        import onnxruntime as ort  # type: ignore[import-untyped]

        check_is_fitted(self, "W1_")
        F = self._features_2d(X, fit=False).astype(np.float32)
        sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        (out,) = sess.run(["probabilities"], {"X": F})
        return np.asarray(out, dtype=float)

    def __sklearn_tags__(self) -> Any:
        """Tags: a classifier on 2-D (or 3-D window) float input, no sparse input."""
        tags = super().__sklearn_tags__()
        tags.input_tags.sparse = False
        return tags
