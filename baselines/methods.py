"""Factories that bind the learned baselines to the harness's method names.

Registered through the ``fdi.methods`` entry-point group in ``pyproject.toml``
(``fdi`` itself never imports :mod:`baselines`).  Each factory takes the
suite file's ``params`` as keyword arguments and returns a fresh estimator;
the attributes ``fdi_family``, ``fdi_label`` and ``fdi_description`` name it
in the tables.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

# The package face imports each estimator's module on first use, so loading the
# registry (``fdi bench --list``) imports neither scikit-learn nor PyTorch.
import baselines

__all__ = ["fnn_window", "knn", "lstm_fnn", "patternnet_lm", "patternnet_scg", "svm"]


def _tag(label: str, description: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    def deco(fn: Callable[..., Any]) -> Callable[..., Any]:
        fn.fdi_family = "learned"  # type: ignore[attr-defined]
        fn.fdi_label = label  # type: ignore[attr-defined]
        fn.fdi_description = description  # type: ignore[attr-defined]
        return fn

    return deco


@_tag("SVM", "RBF support-vector classifier on window features")
def svm(**params: Any) -> Any:
    """:class:`baselines.svm.SVMClassifier` on window features."""
    return baselines.SVMClassifier(**params)


@_tag("kNN", "k-nearest neighbours on window features")
def knn(**params: Any) -> Any:
    """:class:`baselines.knn.KNNClassifier` on window features."""
    return baselines.KNNClassifier(**params)


@_tag("PatternNet (LM)", "Shallow FNN, 10 tansig units, trainlm, per-sample 5-channel input")
def patternnet_lm(**params: Any) -> Any:
    """:class:`baselines.patternnet.PatternNet` as Table 3 configures it (trainlm)."""
    return baselines.PatternNet(**{"trainer": "trainlm", **params})


@_tag("PatternNet (SCG)", "Shallow FNN, 10 tansig units, trainscg, per-sample input")
def patternnet_scg(**params: Any) -> Any:
    """:class:`baselines.patternnet.PatternNet` with patternnet's own default trainer."""
    return baselines.PatternNet(**{"trainer": "trainscg", **params})


@_tag("FNN (window features)", "Shallow FNN, trainlm, on window features")
def fnn_window(**params: Any) -> Any:
    """:class:`baselines.patternnet.PatternNet` on window features (trainlm)."""
    return baselines.PatternNet(**{"trainer": "trainlm", "features": "window", **params})


@_tag("LSTM-FNN", "Hybrid LSTM + feed-forward head (the paper's proposed model)")
def lstm_fnn(**params: Any) -> Any:
    """:class:`baselines.lstm_fnn.LSTMFNN`, the paper's hybrid."""
    return baselines.LSTMFNN(**params)
