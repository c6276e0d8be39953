"""k-nearest-neighbour classifier on window features (a scikit-learn pipeline).

:class:`KNNClassifier` is ``StandardScaler`` then ``KNeighborsClassifier``
on the features of :mod:`baselines.features`, with the same input rules,
persistence (hyper-parameters + training data, refit on load) and
classifier face as :class:`baselines.svm.SVMClassifier`, streaming included
(:meth:`~baselines.svm._StaticClassifier.update`, with one numpy query
against the training features per sample).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.base import BaseEstimator
from sklearn.neighbors import KNeighborsClassifier
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted

from baselines.channels import DC_MOTOR_CHANNELS
from baselines.svm import _StaticClassifier

__all__ = ["KNNClassifier"]


class KNNClassifier(_StaticClassifier):
    """k-nearest-neighbour classifier on window features (scikit-learn pipeline).

    Parameters
    ----------
    features : {"window", "sample"}
        Features extracted from 3-D windows: :class:`~baselines.features.WindowFeatures`
        or the per-sample vector :class:`~baselines.features.SampleVector`
        (window mean).  2-D input is used as is.
    channels : sequence of int, optional
        Channels of the windows (columns of a 2-D input) to use; default all.
    n_neighbors : int
        Number of neighbours.
    weights : {"uniform", "distance"}
        Vote weighting of ``KNeighborsClassifier``.
    random_state : int, RandomState or None
        Accepted for the common interface of the baselines; kNN draws no random
        numbers, so it has no effect on the result.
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
    n_features_in_ : int
        Columns of a 2-D input, channels of 3-D windows.
    """

    def __init__(
        self,
        features: str = "window",
        channels: Sequence[int] | None = None,
        n_neighbors: int = 5,
        weights: str = "distance",
        random_state: Any = None,
        fs: float = 2000.0,
        physics: str | None = None,
        residuals: bool | str = False,
        motor: Any = None,
        channel_names: Sequence[str] = DC_MOTOR_CHANNELS,
    ) -> None:
        self.features = features
        self.channels = channels
        self.n_neighbors = n_neighbors
        self.weights = weights
        self.random_state = random_state
        self.fs = fs
        self.physics = physics
        self.residuals = residuals
        self.motor = motor
        self.channel_names = channel_names

    def _make_model(self, seed: int, y: NDArray[Any]) -> BaseEstimator:
        return Pipeline(
            [
                ("scale", StandardScaler()),
                ("knn", KNeighborsClassifier(n_neighbors=self.n_neighbors, weights=self.weights)),
            ]
        )

    def _stream_head(self) -> Any:
        return _KNNHead(self.model_)

    def decision_function(self, X: Any) -> NDArray[np.float64]:
        """Scores for ROC curves, from the neighbour vote.

        Binary: ``p(classes_[1]) - p(classes_[0])`` of :meth:`predict_proba`
        (positive favours ``classes_[1]``); multi-class: the probabilities
        themselves, largest for the predicted class.

        Parameters
        ----------
        X : array-like, as in :meth:`fit`

        Returns
        -------
        ndarray of shape (n_samples,) or (n_samples, n_classes)
        """
        P = self.predict_proba(X)
        if P.shape[1] == 2:
            out: NDArray[np.float64] = P[:, 1] - P[:, 0]
            return out
        return P

    def flops(self) -> int:
        r"""Arithmetic operations of one inference on the feature vector (brute force).

        With :math:`d` features, :math:`n` training samples and :math:`k`
        neighbours, one operation per add, multiply, divide, compare or square
        root: scaling :math:`2d`; :math:`\lVert x\rVert^2` once, :math:`2d`;
        per training sample the squared distance
        :math:`\lVert x\rVert^2 + \lVert t\rVert^2 - 2 x\cdot t` with
        :math:`\lVert t\rVert^2` precomputed, :math:`2d + 3`; selection of the
        :math:`k` nearest, about :math:`n` comparisons; the vote, :math:`3k`
        (square root, inverse distance, accumulate).

        .. math:: C = 4d + n(2d + 4) + 3k

        Feature extraction from a window is not counted.

        Returns
        -------
        int
        """
        check_is_fitted(self, "model_")
        d = int(self.n_model_features_)
        n = int(self.model_.named_steps["knn"].n_samples_fit_)
        k = int(self.n_neighbors)
        return 4 * d + n * (2 * d + 4) + 3 * k


class _KNNHead:
    r"""Neighbour vote of one feature vector, computed as scikit-learn does (numpy).

    Scale, the squared distances to every training sample
    (:math:`\lVert t\rVert^2 - 2 t \cdot z + \lVert z\rVert^2` for the brute
    force that scikit-learn picks for many features, the sum of squared
    differences for its trees), the ``n_neighbors`` nearest, and their vote:
    uniform, or weighted by the inverse distance (a training sample at
    distance 0 takes the whole vote with any others at 0), normalised to
    sum to one.
    """

    def __init__(self, model: Any) -> None:
        scaler, knn = model.named_steps["scale"], model.named_steps["knn"]
        self.mean = np.asarray(scaler.mean_, dtype=np.float64)
        self.scale = np.asarray(scaler.scale_, dtype=np.float64)
        self.fit_X = np.ascontiguousarray(knn._fit_X, dtype=np.float64)
        self.fit_sq = np.einsum("ij,ij->i", self.fit_X, self.fit_X)
        self.brute = knn._fit_method == "brute"
        self.y = np.asarray(knn._y, dtype=np.intp)
        self.k = int(knn.n_neighbors)
        self.uniform = knn.weights == "uniform"
        self.n_classes = len(knn.classes_)

    def __call__(self, f: NDArray[np.float64]) -> NDArray[np.float64]:
        z = (f - self.mean) / self.scale
        if self.brute:
            d2 = self.fit_X @ z
            d2 *= -2.0
            d2 += self.fit_sq
            d2 += z @ z
        else:
            diff = self.fit_X - z
            d2 = np.einsum("ij,ij->i", diff, diff)
        k = self.k
        idx = np.argpartition(d2, k - 1)[:k] if k < d2.size else np.arange(d2.size)
        if self.uniform:
            w = np.ones(idx.size)
        else:
            dist = np.sqrt(np.maximum(d2[idx], 0.0))
            zero = dist == 0.0
            w = zero.astype(np.float64) if zero.any() else 1.0 / dist
        votes = np.bincount(self.y[idx], weights=w, minlength=self.n_classes)
        out: NDArray[np.float64] = votes / votes.sum()
        return out
