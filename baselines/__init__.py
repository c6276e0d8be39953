"""Learned comparison baselines: SVM, kNN, PatternNet and the hybrid LSTM-FNN.

The public names are handed on from their modules:

* :class:`SVMClassifier` (:mod:`baselines.svm`) - RBF support-vector machine
  on window features;
* :class:`KNNClassifier` (:mod:`baselines.knn`) - k-nearest neighbours on
  window features;
* :class:`PatternNet` (:mod:`baselines.patternnet`) - MATLAB-style shallow
  feed-forward network (``trainlm`` / ``trainscg``);
* :class:`LSTMFNN` and :class:`ONNXPredictor` (:mod:`baselines.lstm_fnn`) -
  the hybrid LSTM + feed-forward classifier and its ONNX runtime;
* :class:`WindowFeatures`, :class:`SampleVector` (:mod:`baselines.features`)
  and :class:`ResidualFeatures` (:mod:`baselines.residual_features`) - the
  feature transformers the classifiers are built on.

Every name is imported on first access (module ``__getattr__``), so
``import baselines`` loads neither scikit-learn nor PyTorch; the harness's
factories in :mod:`baselines.methods` reach their class through this face, so
loading the method registry imports no estimator module.
This package imports :mod:`fdi`; :mod:`fdi` never imports it.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from baselines.features import SampleVector, WindowFeatures
    from baselines.knn import KNNClassifier
    from baselines.lstm_fnn import LSTMFNN, ONNXPredictor
    from baselines.patternnet import PatternNet
    from baselines.residual_features import ResidualFeatures
    from baselines.svm import SVMClassifier

__all__ = [
    "LSTMFNN",
    "KNNClassifier",
    "ONNXPredictor",
    "PatternNet",
    "ResidualFeatures",
    "SVMClassifier",
    "SampleVector",
    "WindowFeatures",
]

#: Public name -> the submodule that defines it.
_LAZY: dict[str, str] = {
    "KNNClassifier": "baselines.knn",
    "LSTMFNN": "baselines.lstm_fnn",
    "ONNXPredictor": "baselines.lstm_fnn",
    "PatternNet": "baselines.patternnet",
    "ResidualFeatures": "baselines.residual_features",
    "SVMClassifier": "baselines.svm",
    "SampleVector": "baselines.features",
    "WindowFeatures": "baselines.features",
}


def __getattr__(name: str) -> Any:
    """Import a public name's submodule on first access and return the name.

    Parameters
    ----------
    name : str
        One of :data:`__all__`.

    Raises
    ------
    AttributeError
        ``name`` is not a public name of the package (nor a loaded submodule).
    """
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """List the module's globals and the lazily imported public names."""
    return sorted(set(globals()) | set(__all__))
