"""Support-vector classifier on window features (Table 3's "traditional SVM" baseline).

:class:`SVMClassifier` is a scikit-learn pipeline, ``StandardScaler`` then
``SVC(kernel="rbf")``, fed with the features of :mod:`baselines.features`:
windows ``(n_windows, window_len, n_channels)`` go through
:class:`~baselines.features.WindowFeatures` (``features="window"``) or
:class:`~baselines.features.SampleVector` (``features="sample"``); a plain
2-D matrix ``(n_samples, n_features)`` is used as is (``channels`` then
selects its columns).  Windows with NaN follow the missing-sample rule of
:mod:`baselines.features`; a 2-D matrix must be finite.

Probabilities are Platt's sigmoid (Platt 1999) fitted to out-of-fold SVM
decision values, through ``CalibratedClassifierCV(method="sigmoid",
ensemble=False)`` -- the replacement scikit-learn 1.9 names for the
deprecated ``SVC(probability=True)``: the folds are a shuffled
``StratifiedKFold`` seeded by ``random_state``, and the final SVM is fitted
on all the data, as libsvm does.  ``predict`` and ``decision_function``
come from that final SVM (one-vs-rest shape), so they agree with each other;
``predict_proba`` may disagree with ``predict`` near the boundary, as
libsvm's does.  For more than two classes the sigmoids are fitted one
versus rest and normalised (scikit-learn's calibration), not libsvm's
pairwise coupling.  A fitted model keeps its training data (for
:meth:`~_StaticClassifier.save`, see there).

References: J. Platt, "Probabilistic outputs for support vector machines",
1999; scikit-learn user guide, "Probability calibration" and "SVM scores
and probabilities".

Streaming: :meth:`~_StaticClassifier.update` feeds one sample and returns
``predict_proba`` of the window of the last ``window_len_`` samples (the
ring buffer and incremental features of :mod:`baselines._stream_buffer`),
the SVM evaluated on that one feature vector with numpy (``_SVMHead``: the
RBF kernel against the support vectors, libsvm's pairwise decision values,
scikit-learn's one-vs-rest form and Platt's sigmoids).

The shared machinery of the static baselines (input dispatch, persistence,
streaming) lives here in :class:`_StaticClassifier`; :mod:`baselines.knn`
reuses it.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Self

import numpy as np
from numpy.typing import NDArray
from scipy import sparse
from scipy.special import expit
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.calibration import CalibratedClassifierCV
from sklearn.model_selection import StratifiedKFold
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC
from sklearn.utils import check_random_state
from sklearn.utils.metaestimators import available_if
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, validate_data

from baselines._persist import read_bundle, write_bundle
from baselines._stream_buffer import check_sample, check_window_len, make_feature_stream
from baselines.channels import (
    DC_MOTOR_CHANNELS,
    _check_windows,
    _motor_json,
    check_model_features,
    resolve_motor,
)
from baselines.features import SampleVector, WindowFeatures
from fdi.exceptions import ParameterError, ShapeError

__all__ = ["SVMClassifier"]

_FEATURES = ("window", "sample")
_SEED_MAX = 2**31 - 1


class _StaticClassifier(ClassifierMixin, BaseEstimator):
    """Common face of the feature-based baselines (SVM, kNN); not public.

    Subclasses implement :meth:`_make_model` (the scikit-learn estimator on
    the feature matrix) and :meth:`flops`; fitted attributes are
    ``features_`` (the fitted feature transformer, ``None`` for 2-D input),
    ``model_``, ``classes_``, ``n_features_in_``, ``input_ndim_``, ``seed_``
    (the integer seed drawn from ``random_state``, kept so that a saved model
    refits identically), ``n_model_features_`` (columns seen by the model) and
    ``window_len_`` (samples per window of a 3-D fit, 1 for a 2-D fit).

    :meth:`reset_stream` and :meth:`update` decide sample by sample on a
    sliding window (:mod:`baselines._stream_buffer`); subclasses may give
    :meth:`_stream_head` a faster classifier on one feature vector.
    """

    features: str
    channels: Sequence[int] | None
    random_state: Any
    fs: float
    physics: str | None
    residuals: bool | str
    motor: Any
    channel_names: Sequence[str]

    # -- to implement -------------------------------------------------------------
    def _make_model(self, seed: int, y: NDArray[Any]) -> BaseEstimator:
        raise NotImplementedError

    def flops(self) -> int:
        """Operations of one inference; see the subclass."""
        raise NotImplementedError

    # -- input handling -----------------------------------------------------------
    @staticmethod
    def _ndim(X: Any) -> int:
        if sparse.issparse(X) or hasattr(X, "iloc"):
            return 2
        nd = getattr(X, "ndim", None)
        if isinstance(nd, int):
            return nd
        try:
            return int(np.asarray(X).ndim)
        except (TypeError, ValueError):  # ragged or odd input: let validate_data explain
            return 2

    def _columns(self, n: int) -> list[int] | None:
        if self.channels is None:
            return None
        idx = [int(c) for c in self.channels]
        if not idx or any(not 0 <= c < n for c in idx):
            raise ParameterError(
                f"channels must be indices in [0, {n}); found {list(self.channels)!r}"
            )
        return idx

    def _features(self, X: Any) -> NDArray[np.float64]:
        """Validate ``X`` against the fit and return the feature matrix the model sees."""
        ndim = self._ndim(X)
        if ndim != self.input_ndim_ and 3 in (ndim, self.input_ndim_):
            # other ranks on a 2-D fit are left to validate_data and its advice
            raise ShapeError(
                f"X must be {self.input_ndim_}-D as in fit; found a {ndim}-D array of "
                f"shape {np.shape(X)}"
            )
        if ndim == 3:
            W = _check_windows(X)
            if W.shape[2] != self.n_features_in_:
                raise ShapeError(
                    f"X has {W.shape[2]} channels; expected {self.n_features_in_} as in fit"
                )
            out: NDArray[np.float64] = self.features_.transform(W)  # type: ignore[union-attr]
            return out
        A = validate_data(self, X, reset=False, dtype=np.float64)
        return A if self.columns_ is None else A[:, self.columns_]

    # -- estimator API ------------------------------------------------------------
    def fit(self, X: Any, y: Any) -> Self:
        """Fit the features and the classifier.

        Parameters
        ----------
        X : array-like of shape (n_windows, window_len, n_channels) or (n_samples, n_features)
            Windows of :mod:`fdi.data`, or a feature matrix used as is.
        y : array-like of shape (n_samples,)
            Class labels.

        Returns
        -------
        self
        """
        seed = int(check_random_state(self.random_state).randint(_SEED_MAX))
        return self._fit(X, y, seed)

    def _fit(self, X: Any, y: Any, seed: int) -> Self:
        if self.features not in _FEATURES:
            raise ParameterError(f"features must be one of {_FEATURES}; found {self.features!r}")
        ndim = self._ndim(X)
        check_model_features(self.physics, self.residuals, self.features, ndim)
        if ndim == 2:
            X, y = validate_data(self, X, y, dtype=np.float64)  # sets n_features_in_, names
            self.features_ = None
            self.columns_ = self._columns(X.shape[1])
            self.window_len_ = 1
            F = X if self.columns_ is None else X[:, self.columns_]
        elif ndim == 3:
            X = _check_windows(X)
            y = np.asarray(y)
            if y.ndim != 1 or y.shape[0] != X.shape[0]:
                raise ShapeError(
                    f"y must be 1-D of length {X.shape[0]} (one label per window); "
                    f"found shape {y.shape}"
                )
            tr: WindowFeatures | SampleVector
            if self.features == "window":
                tr = WindowFeatures(
                    channels=self.channels,
                    fs=self.fs,
                    physics=self.physics,
                    motor=self.motor,
                    channel_names=self.channel_names,
                    residuals=self.residuals,
                )
            else:
                tr = SampleVector(channels=self.channels)
            self.features_ = tr.fit(X)
            self.columns_ = None
            self.window_len_ = int(X.shape[1])
            self.n_features_in_ = X.shape[2]
            F = tr.transform(X)
        else:
            raise ShapeError(
                "X must be 2-D (n_samples, n_features) or 3-D windows (n_windows, window_len, "
                f"n_channels); found shape {np.shape(X)}"
            )
        check_classification_targets(y)
        labels = np.unique(y)
        if labels.size < 2:
            raise ParameterError(
                "y must hold at least 2 classes to train a classifier; found 1 class "
                f"({labels[0]!r})"
            )
        self.input_ndim_ = ndim
        self.seed_ = seed
        self.n_model_features_ = F.shape[1]
        self.model_ = self._make_model(seed, y).fit(F, y)
        self.classes_ = self.model_.classes_
        self._train_X = X
        self._train_y = y
        return self

    def predict(self, X: Any) -> NDArray[Any]:
        """Predicted class of every window (sample).

        Parameters
        ----------
        X : array-like, as in :meth:`fit`

        Returns
        -------
        ndarray of shape (n_samples,)
        """
        check_is_fitted(self, "model_")
        out: NDArray[Any] = self._predictor().predict(self._features(X))
        return out

    def predict_proba(self, X: Any) -> NDArray[np.float64]:
        """Class probabilities, columns in the order of ``classes_``.

        Parameters
        ----------
        X : array-like, as in :meth:`fit`

        Returns
        -------
        ndarray of shape (n_samples, n_classes)
        """
        check_is_fitted(self, "model_")
        out: NDArray[np.float64] = self.model_.predict_proba(self._features(X))
        return out

    def _predictor(self) -> Any:
        return self.model_

    def __sklearn_tags__(self) -> Any:
        tags = super().__sklearn_tags__()
        tags.input_tags.three_d_array = True
        return tags

    # -- streaming ----------------------------------------------------------------
    def _stream_head(self) -> Any:
        """Return the classifier of one feature vector: ``f (d,) -> proba (n_classes,)``."""
        model = self.model_

        def head(f: NDArray[np.float64]) -> NDArray[np.float64]:
            out: NDArray[np.float64] = model.predict_proba(f[None])[0]
            return out

        return head

    def reset_stream(self, window_len: int | None = None) -> Self:
        """Start a new stream: an empty window (every sample missing).

        Parameters
        ----------
        window_len : int, optional
            Samples of the sliding window; default ``window_len_``, the window
            length seen in :meth:`fit`.

        Returns
        -------
        self

        Raises
        ------
        NotFittedError
            Before :meth:`fit`.
        ParameterError
            For a ``window_len`` that is not an int >= 2.
        """
        check_is_fitted(self, "model_")
        self._check_streaming()
        feats = None
        if self.input_ndim_ == 3:
            L = check_window_len(self.window_len_ if window_len is None else window_len)
            feats = make_feature_stream(self.features_, L)
        self._stream: dict[str, Any] = {
            "fitted": self.model_,
            "features": feats,
            "head": self._stream_head(),
        }
        return self

    def _check_streaming(self) -> None:
        """Raise where the fitted model has no probabilities to stream."""

    def update(self, x_t: Any) -> NDArray[np.float64]:
        """Feed one new sample; return the class probabilities of the window ending with it.

        The result is ``predict_proba`` of the last ``window_len`` samples
        since :meth:`reset_stream` (oldest first), missing samples before the
        stream's start counting as NaN, to rounding (a few ulps of the
        features; tested to 1e-9 on the probabilities).  The first call after
        :meth:`fit` starts the stream itself.  For a model fitted on a 2-D
        matrix, ``x_t`` is one row and the result its ``predict_proba``.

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
        if s is None or s["fitted"] is not getattr(self, "model_", None):
            self.reset_stream()
            s = self._stream
        v = check_sample(x_t, int(self.n_features_in_))
        if s["features"] is None:
            return self.predict_proba(v[None])[0]
        out: NDArray[np.float64] = s["head"](s["features"].update(v))
        return out

    # -- persistence --------------------------------------------------------------
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Save the hyper-parameters and the training data (refit on load).

        scikit-learn's fitted ``SVC`` / ``KNeighborsClassifier`` cannot be
        rebuilt from arrays through public API without unpickling, so the
        file (:func:`baselines._persist.write_bundle`: safetensors + JSON +
        SHA-256) stores what the model was fitted on -- the raw ``X`` as
        float64, ``y`` as indices into ``classes_`` -- with the
        hyper-parameters and the drawn seed ``seed_``; :meth:`load` refits
        deterministically and reproduces every output bit for bit (same
        library versions, which the file records).

        Parameters
        ----------
        path : path-like
            Destination (conventionally ``*.safetensors``).

        Returns
        -------
        Path
        """
        check_is_fitted(self, "model_")
        classes = np.asarray(self.classes_)
        codes = np.searchsorted(classes, self._train_y).astype(np.int64)
        params = self.get_params(deep=False)
        rs = params.get("random_state")
        if not (rs is None or isinstance(rs, (int, np.integer))):
            params["random_state"] = None  # a RandomState instance: the seed_ below suffices
        elif rs is not None:
            params["random_state"] = int(rs)
        if params.get("channels") is not None:
            params["channels"] = [int(c) for c in params["channels"]]
        params["motor"] = _motor_json(params.get("motor"))
        if params.get("channel_names") is not None:
            params["channel_names"] = [str(c) for c in params["channel_names"]]
        names = getattr(self, "feature_names_in_", None)
        meta = {
            "params": params,
            "seed": int(self.seed_),
            "classes": classes.tolist(),
            "classes_dtype": classes.dtype.str if classes.dtype != object else "object",
            "feature_names_in": None if names is None else [str(n) for n in names],
        }
        arrays = {"X": np.asarray(self._train_X, dtype=np.float64), "y": codes}
        return write_bundle(path, type(self).__name__, arrays, meta)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Self:
        """Load a model written by :meth:`save` (refits on the stored training data).

        Parameters
        ----------
        path : path-like

        Returns
        -------
        estimator
            Fitted, with outputs bit-for-bit equal to the saved model's.

        Raises
        ------
        ParameterError
            For a missing, corrupted, tampered or foreign file.
        """
        arrays, meta = read_bundle(path, cls.__name__)
        try:
            params = dict(meta["params"])
            classes = np.asarray(meta["classes"], dtype=np.dtype(meta["classes_dtype"]))
            X, codes = arrays["X"], arrays["y"]
            seed = int(meta["seed"])
            for key in ("channels", "channel_names"):  # JSON lists back to tuples
                if isinstance(params.get(key), list):
                    params[key] = tuple(params[key])
            if isinstance(params.get("motor"), dict):
                params["motor"] = resolve_motor(params["motor"])
            est = cls(**params)
        except (KeyError, TypeError) as exc:
            raise ParameterError(f"{str(path)!r} has incomplete {cls.__name__} metadata") from exc
        est._fit(X, classes[codes], seed)
        if meta.get("feature_names_in") is not None:
            est.feature_names_in_ = np.asarray(meta["feature_names_in"], dtype=object)
        return est


class SVMClassifier(_StaticClassifier):
    r"""RBF support-vector classifier on window features (scikit-learn pipeline).

    ``StandardScaler`` then ``SVC(kernel="rbf", C, gamma)``, with Platt
    probabilities (module docstring).

    Parameters
    ----------
    features : {"window", "sample"}
        Features extracted from 3-D windows: :class:`~baselines.features.WindowFeatures`
        or the per-sample vector :class:`~baselines.features.SampleVector`
        (window mean).  2-D input is used as is.
    channels : sequence of int, optional
        Channels of the windows (columns of a 2-D input) to use; default all.
    C : float
        SVM regularisation.
    gamma : {"scale", "auto"} or float
        RBF width, :math:`k(x, x') = \exp(-\gamma \lVert x - x'\rVert^2)`.
    probability : bool
        Fit Platt's sigmoid for :meth:`predict_proba` (five extra fits).
    random_state : int, RandomState or None
        Seeds the shuffled Platt cross-validation folds (the only randomness).
    fs : float
        Sampling rate in Hz of the windows (for the spectral features).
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
    svc_ : sklearn.svm.SVC
        The fitted SVM (on all the training data).
    n_features_in_ : int
        Columns of a 2-D input, channels of 3-D windows.
    """

    def __init__(
        self,
        features: str = "window",
        channels: Sequence[int] | None = None,
        C: float = 1.0,
        gamma: str | float = "scale",
        probability: bool = True,
        random_state: Any = None,
        fs: float = 2000.0,
        physics: str | None = None,
        residuals: bool | str = False,
        motor: Any = None,
        channel_names: Sequence[str] = DC_MOTOR_CHANNELS,
    ) -> None:
        self.features = features
        self.channels = channels
        self.C = C
        self.gamma = gamma
        self.probability = probability
        self.random_state = random_state
        self.fs = fs
        self.physics = physics
        self.residuals = residuals
        self.motor = motor
        self.channel_names = channel_names

    def _make_model(self, seed: int, y: NDArray[Any]) -> BaseEstimator:
        pipe = Pipeline(
            [
                ("scale", StandardScaler()),
                ("svc", SVC(kernel="rbf", C=self.C, gamma=self.gamma, random_state=seed)),
            ]
        )
        if not self.probability:
            return pipe
        n_min = int(np.unique(y, return_counts=True)[1].min())
        if n_min < 2:
            raise ParameterError(
                "probability=True needs at least 2 samples of every class for Platt's "
                f"cross-validation; found a class with {n_min} sample"
            )
        folds = StratifiedKFold(n_splits=min(5, n_min), shuffle=True, random_state=seed)
        return CalibratedClassifierCV(pipe, method="sigmoid", cv=folds, ensemble=False)

    def _predictor(self) -> Any:
        if isinstance(self.model_, CalibratedClassifierCV):
            return self.model_.calibrated_classifiers_[0].estimator
        return self.model_

    def _check_streaming(self) -> None:
        if not isinstance(self.model_, CalibratedClassifierCV):
            raise ParameterError("update streams probabilities and needs probability=True")

    def _stream_head(self) -> Any:
        return _SVMHead(self.model_)

    @property
    def svc_(self) -> SVC:
        """The fitted SVM."""
        check_is_fitted(self, "model_")
        return self._predictor().named_steps["svc"]

    @available_if(lambda self: bool(self.probability))
    def predict_proba(self, X: Any) -> NDArray[np.float64]:
        """Platt class probabilities, columns in the order of ``classes_``.

        Parameters
        ----------
        X : array-like, as in :meth:`fit`

        Returns
        -------
        ndarray of shape (n_samples, n_classes)

        Notes
        -----
        Only available with ``probability=True`` (``hasattr`` is False otherwise).
        """
        check_is_fitted(self, "model_")
        if not isinstance(self.model_, CalibratedClassifierCV):
            raise AttributeError("predict_proba is not available when probability=False")
        return super().predict_proba(X)

    def decision_function(self, X: Any) -> NDArray[np.float64]:
        """SVM decision values (for ROC curves): ``(n,)`` for 2 classes, else ``(n, k)``.

        Parameters
        ----------
        X : array-like, as in :meth:`fit`

        Returns
        -------
        ndarray
            Binary: positive favours ``classes_[1]``; multi-class: one-vs-rest
            scores, largest for the predicted class.
        """
        check_is_fitted(self, "model_")
        out: NDArray[np.float64] = self._predictor().decision_function(self._features(X))
        return out

    def flops(self) -> int:
        r"""Arithmetic operations of one inference on the feature vector.

        With :math:`d` features, :math:`n_{sv}` support vectors and :math:`k`
        classes (libsvm's one-vs-one machines), counting one operation per
        add, multiply, divide, compare or ``exp``:

        * scaling: :math:`2d` (subtract the mean, divide by the scale);
        * :math:`\lVert x\rVert^2` once: :math:`2d`;
        * RBF kernel per support vector, :math:`\exp(-\gamma(\lVert x\rVert^2 +
          \lVert s\rVert^2 - 2 x\cdot s))` with :math:`\lVert s\rVert^2`
          precomputed: :math:`2d` for the dot product, 3 to combine, 1 for
          :math:`\gamma`, 1 for ``exp``;
        * dual sums: each support vector enters the :math:`k-1` machines of its
          class, one multiply-add each: :math:`2 n_{sv}(k-1)`;
        * intercepts and votes: :math:`2 \cdot k(k-1)/2`.

        .. math:: C = 4d + n_{sv}(2d + 5) + 2 n_{sv}(k - 1) + k(k - 1)

        Feature extraction from a window and Platt's sigmoid are not counted.

        Returns
        -------
        int
        """
        svc = self.svc_
        d = int(self.n_model_features_)
        n_sv = int(svc.support_vectors_.shape[0])
        k = len(self.classes_)
        return 4 * d + n_sv * (2 * d + 5) + 2 * n_sv * (k - 1) + k * (k - 1)


class _SVMHead:
    r"""Platt probabilities of one feature vector, computed as scikit-learn does (numpy).

    ``CalibratedClassifierCV(method="sigmoid", ensemble=False)`` on the
    pipeline ``StandardScaler`` + ``SVC``: scale, the RBF kernel against every
    support vector, :math:`\exp(-\gamma(\lVert z\rVert^2 + \lVert s\rVert^2
    - 2 z \cdot s))` (one matrix-vector product with the support vectors
    scaled by :math:`2\gamma`, :math:`\gamma\lVert s\rVert^2` precomputed;
    libsvm sums the squared differences, which agrees to rounding), the
    one-vs-one decision values of libsvm (:math:`\sum` dual coefficients
    times kernel, plus the intercept; the sign flipped for two classes), for
    more classes their one-vs-rest form (votes plus the confidence sum mapped
    to :math:`(-1/3, 1/3)`), Platt's sigmoid :math:`1 / (1 + e^{a f + b})` of
    every class, normalised to sum to one (uniform where they sum to zero).
    """

    def __init__(self, model: CalibratedClassifierCV) -> None:
        cc = model.calibrated_classifiers_[0]
        scaler, svc = cc.estimator.named_steps["scale"], cc.estimator.named_steps["svc"]
        self.mean = np.asarray(scaler.mean_, dtype=np.float64)
        self.scale = np.asarray(scaler.scale_, dtype=np.float64)
        sv = np.ascontiguousarray(svc.support_vectors_, dtype=np.float64)
        self.gamma = float(svc._gamma)
        self.sv_2g = (2.0 * self.gamma) * sv
        self.sv_sq_g = -self.gamma * np.einsum("ij,ij->i", sv, sv)
        k = len(svc.classes_)
        starts = np.concatenate([[0], np.cumsum(svc._n_support)])
        dual = svc._dual_coef_
        pairs = [(i, j) for i in range(k) for j in range(i + 1, k)]
        coef = np.zeros((len(pairs), sv.shape[0]))
        conf = np.zeros((k, len(pairs)))
        self.vote_i = np.zeros((k, len(pairs)))  # pair p votes for its first class i
        for p, (i, j) in enumerate(pairs):
            si, sj = slice(starts[i], starts[i + 1]), slice(starts[j], starts[j + 1])
            coef[p, si] = dual[j - 1, si]
            coef[p, sj] = dual[i, sj]
            conf[i, p], conf[j, p] = 1.0, -1.0
            self.vote_i[i, p] = 1.0
        vote_j = np.abs(conf) - self.vote_i
        # votes = vote_i @ (dec >= 0) + vote_j @ (dec < 0), with one product
        self.vote_j_all = vote_j.sum(axis=1)
        self.vote_gain = self.vote_i - vote_j
        self.coef, self.conf = coef, conf
        self.intercept = np.asarray(svc._intercept_, dtype=np.float64)
        self.a = np.array([c.a_ for c in cc.calibrators], dtype=np.float64)
        self.b = np.array([c.b_ for c in cc.calibrators], dtype=np.float64)
        self.n_classes = k

    def __call__(self, f: NDArray[np.float64]) -> NDArray[np.float64]:
        z = (f - self.mean) / self.scale
        kern = self.sv_2g @ z  # the exponent, in place: 2 gamma s.z - gamma |s|^2 - gamma |z|^2
        kern += self.sv_sq_g
        kern -= self.gamma * (z @ z)
        np.exp(kern, out=kern)
        dec = self.coef @ kern + self.intercept
        if self.n_classes == 2:
            p1 = expit(-(self.a * -dec + self.b))
            return np.concatenate([1.0 - p1, p1])
        sc = self.conf @ dec
        votes = self.vote_j_all + self.vote_gain @ (dec >= 0)
        ovr = votes + sc / (3.0 * (np.abs(sc) + 1.0))
        proba = expit(-(self.a * ovr + self.b))
        total = proba.sum()
        if total == 0:
            return np.full(self.n_classes, 1.0 / self.n_classes)
        out: NDArray[np.float64] = proba / total
        return out
