"""Per-sample streaming of the window classifiers (SVM, kNN, PatternNet).

``update(x_t)`` must return ``predict_proba`` of the buffered window: the
last ``window_len`` samples, oldest first, NaN before the stream's start.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from sklearn.exceptions import NotFittedError

from baselines.features import DC_MOTOR_CHANNELS
from baselines.knn import KNNClassifier
from baselines.patternnet import PatternNet
from baselines.svm import SVMClassifier
from fdi.exceptions import ParameterError, ShapeError

L = 40  # window length of the tiny models
C = len(DC_MOTOR_CHANNELS)
ATOL = 1e-9  # the streaming contract, on probabilities


def _signals(rng: np.random.Generator, n: int, k: int) -> np.ndarray:
    """``(n, 7)`` samples of class ``k`` on the DC-motor channel layout (positive, noisy)."""
    t = np.arange(n) / 2000.0
    x = np.empty((n, C))
    x[:, 0] = 2.0 + 0.1 * rng.normal(size=n) + (0.8 if k == 1 else 0.0)  # current
    x[:, 1] = 24.0 + 0.05 * rng.normal(size=n)  # supply voltage
    x[:, 2] = (
        300.0 + 2.0 * rng.normal(size=n) + (30.0 * np.sin(2 * np.pi * 150 * t) if k == 2 else 0.0)
    )
    x[:, 3] = 40.0 + 0.01 * rng.normal(size=n)  # temperature
    x[:, 4] = 0.2 * rng.normal(size=n)  # vibration
    x[:, 5] = 12.0 + 0.1 * rng.normal(size=n)  # voltage command
    x[:, 6] = 300.0  # setpoint: constant
    return x


def _windows(seed: int, n_per_class: int = 8, length: int = L) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    X = np.stack([_signals(rng, length, k) for k in range(3) for _ in range(n_per_class)])
    y = np.repeat(np.arange(3), n_per_class)
    return X, y


def _stream(seed: int, length: int = L) -> np.ndarray:
    """A stream of three class segments with dropouts, a spike and a step."""
    rng = np.random.default_rng(seed)
    S = np.concatenate([_signals(rng, 2 * length, k) for k in (0, 1, 2)])
    S[length // 2, 0] = np.nan  # one lost sample
    S[length + 3 : length + 9, 2] = np.nan  # a dropout in one channel
    S[2 * length + 5, :] = np.nan  # a lost sample of every channel
    S[3 * length, 4] = 25.0  # a spike
    S[4 * length :, 6] = 350.0  # a setpoint step
    return S


def _padded(S: np.ndarray, length: int) -> np.ndarray:
    return np.vstack([np.full((length - 1, S.shape[1]), np.nan), S])


MODELS: dict[str, Callable[[], Any]] = {
    "svm-window": lambda: SVMClassifier(random_state=5000),
    "svm-sample": lambda: SVMClassifier(features="sample", random_state=5000),
    "knn-distance": lambda: KNNClassifier(n_neighbors=3),
    "knn-uniform": lambda: KNNClassifier(n_neighbors=4, weights="uniform"),
    "patternnet-window": lambda: PatternNet(features="window", epochs=20, random_state=5000),
    "patternnet-sample": lambda: PatternNet(epochs=20, random_state=5000),
}


@pytest.fixture(scope="module")
def data() -> tuple[np.ndarray, np.ndarray]:
    return _windows(5001)


@pytest.fixture(scope="module")
def fitted(data: tuple[np.ndarray, np.ndarray]) -> dict[str, Any]:
    X, y = data
    return {name: make().fit(X, y) for name, make in MODELS.items()}


def _check_stream(model: Any, S: np.ndarray, length: int) -> np.ndarray:
    pad = _padded(S, length)
    model.reset_stream()
    out = []
    for k in range(S.shape[0]):
        p = model.update(S[k])
        ref = model.predict_proba(pad[k : k + length][None])[0]
        np.testing.assert_allclose(p, ref, rtol=0, atol=ATOL, err_msg=f"sample {k}")
        out.append(p)
    return np.array(out)


@pytest.mark.parametrize("name", list(MODELS))
def test_update_equals_predict_proba_on_buffered_window(name: str, fitted: dict[str, Any]) -> None:
    model = fitted[name]
    assert model.window_len_ == L
    S = _stream(5002)
    P = _check_stream(model, S, L)
    assert P.shape == (6 * L, 3)
    np.testing.assert_allclose(P.sum(axis=1), 1.0, atol=1e-12)
    # most steps take the incremental path: only the warm-up and the dropouts at the
    # window's front are computed on the whole window
    feats = model._stream["features"]
    assert feats.exact_steps <= L - 1 + 6 + 1 + 1
    if hasattr(feats, "refreshes"):
        assert 5 <= feats.refreshes < S.shape[0] // 4


@pytest.mark.parametrize("name", ["svm-window", "knn-distance", "patternnet-window"])
def test_reset_stream_reproduces_a_run(name: str, fitted: dict[str, Any]) -> None:
    model = fitted[name]
    S = _stream(5003)
    assert model.reset_stream() is model
    first = np.array([model.update(x) for x in S])
    model.reset_stream()
    again = np.array([model.update(x) for x in S])
    np.testing.assert_array_equal(first, again)


def test_before_the_buffer_is_full_the_window_is_nan_padded(fitted: dict[str, Any]) -> None:
    model = fitted["svm-window"].reset_stream()
    S = _stream(5004)[:5]
    for k in range(5):
        p = model.update(S[k])
    window = np.vstack([np.full((L - 5, C), np.nan), S])
    np.testing.assert_allclose(p, model.predict_proba(window[None])[0], rtol=0, atol=ATOL)


def test_binary_svm_and_physics_residual_features_stream_exactly() -> None:
    length = 48  # more than the UIO transient the residual features skip
    X, y = _windows(5005, n_per_class=6, length=length)
    S = _stream(5006, length)[: 3 * length]
    binary = SVMClassifier(random_state=5000).fit(X, (y > 0).astype(int))
    _check_stream(binary, S, length)
    model = SVMClassifier(random_state=5000, physics="dc-motor", residuals=True).fit(X, y)
    _check_stream(model, S[: 2 * length], length)


def test_two_d_fit_streams_one_row(data: tuple[np.ndarray, np.ndarray]) -> None:
    X, y = data
    F = X.mean(axis=1)
    model = KNNClassifier(n_neighbors=3).fit(F, y)
    assert model.window_len_ == 1
    np.testing.assert_array_equal(model.update(F[0]), model.predict_proba(F[:1])[0])


@pytest.mark.parametrize("make", [SVMClassifier, KNNClassifier, PatternNet])
def test_update_before_fit_raises(make: Callable[[], Any]) -> None:
    with pytest.raises(NotFittedError, match="not fitted"):
        make().update(np.zeros(C))
    with pytest.raises(NotFittedError, match="not fitted"):
        make().reset_stream()


@pytest.mark.parametrize("name", ["svm-window", "knn-uniform", "patternnet-sample"])
def test_wrong_length_sample_raises(name: str, fitted: dict[str, Any]) -> None:
    model = fitted[name].reset_stream()
    with pytest.raises(ShapeError, match=r"x_t must have shape \(7,\)"):
        model.update(np.zeros(C - 1))
    with pytest.raises(ShapeError, match="x_t"):
        model.update(np.zeros((1, C)))


def test_bad_window_len_and_probability_false(data: tuple[np.ndarray, np.ndarray]) -> None:
    X, y = data
    model = KNNClassifier(n_neighbors=3).fit(X, y)
    with pytest.raises(ParameterError, match="window_len must be an int >= 2"):
        model.reset_stream(window_len=1)
    plain = SVMClassifier(probability=False).fit(X, y)
    with pytest.raises(ParameterError, match="probability=True"):
        plain.update(X[0, 0])


def test_saved_models_stream_after_load(
    fitted: dict[str, Any], tmp_path: Any, data: tuple[np.ndarray, np.ndarray]
) -> None:
    S = _stream(5007)[: 2 * L]
    for name in ("svm-window", "patternnet-window"):
        model = fitted[name]
        path = tmp_path / f"{name}.safetensors"
        model.save(path)
        loaded = type(model).load(path)
        assert loaded.window_len_ == L
        model.reset_stream()
        np.testing.assert_allclose(
            np.array([loaded.update(x) for x in S]),
            np.array([model.update(x) for x in S]),
            rtol=0,
            atol=ATOL,
        )


def test_unknown_window_len_asks_for_one(fitted: dict[str, Any]) -> None:
    model = fitted["patternnet-window"]
    saved = model.window_len_
    try:
        model.window_len_ = None  # a model loaded from a file that does not record it
        with pytest.raises(ParameterError, match=r"reset_stream\(window_len=\.\.\.\)"):
            model.reset_stream()
        model.reset_stream(window_len=L)
        assert model.update(np.zeros(C)).shape == (3,)
    finally:
        model.window_len_ = saved
        model.reset_stream()


def test_refit_starts_a_new_stream(data: tuple[np.ndarray, np.ndarray]) -> None:
    X, y = data
    model = KNNClassifier(n_neighbors=3).fit(X, y)
    S = _stream(5008)
    for x in S[:L]:
        model.update(x)
    model.fit(X, y)
    p = model.update(S[0])
    window = np.vstack([np.full((L - 1, C), np.nan), S[:1]])
    np.testing.assert_allclose(p, model.predict_proba(window[None])[0], rtol=0, atol=ATOL)
