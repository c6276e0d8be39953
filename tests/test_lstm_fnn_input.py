"""LSTM-FNN ``fit`` refuses training data without any finite sample of a channel."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.lstm_fnn import LSTMFNN
from fdi.exceptions import ParameterError


def _small() -> LSTMFNN:
    return LSTMFNN(hidden_size=4, head=(4,), epochs=1, random_state=0, n_threads=1)


def _windows() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    return rng.normal(size=(12, 8, 3)), np.repeat([0, 1], 6)


def test_all_nan_windows_are_refused() -> None:
    X, y = _windows()
    with pytest.raises(
        ParameterError,
        match=r"X must hold finite samples of every selected channel to train on; every "
        r"value of X is NaN or inf in the 12 training window\(s\) of shape \(8, 3\)",
    ):
        _small().fit(np.full_like(X, np.nan), y)


def test_all_nan_matrix_is_refused() -> None:
    with pytest.raises(ParameterError, match="every value of X is NaN or inf"):
        _small().fit(np.full((10, 2), np.nan), np.repeat([0, 1], 5))


def test_a_channel_without_any_finite_sample_is_named() -> None:
    X, y = _windows()
    X[:, :, 1] = np.inf
    with pytest.raises(ParameterError, match=r"channel\(s\) 1 hold no finite value"):
        _small().fit(X, y)


def test_an_unselected_empty_channel_and_gaps_are_fine() -> None:
    X, y = _windows()
    X[:, :, 2] = np.nan  # not selected
    X[:5, 2:4, 0] = np.nan  # gaps: the missing-sample rule fills them
    est = LSTMFNN(
        hidden_size=4, head=(4,), epochs=1, random_state=0, n_threads=1, channels=[0, 1]
    ).fit(X, y)
    assert est.predict(X).shape == (12,)
