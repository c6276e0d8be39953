"""Per-sample decisions: the model-based streaming API, its latency metric and Table 3's column."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import pytest
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.exceptions import NotFittedError

from fdi.bench.jobs import Job, has_stream_api, run_job
from fdi.bench.tables import STREAM_NA, table3
from fdi.datasets import make_dataset
from fdi.decision.glr import window_glr
from fdi.diagnosis.rules import RuleBasedDiagnoser
from fdi.diagnosis.window import ModelBasedDiagnoser, WindowBuffer, _glr_windows, _median
from fdi.exceptions import JobError, ParameterError, ShapeError

STREAM_KEYS = ("stream_latency_median_us", "stream_latency_p99_us")


@pytest.fixture(scope="module")
def data() -> Any:
    return make_dataset("limit", seed=0)


@pytest.fixture(scope="module")
def stream(data: Any) -> np.ndarray:
    """Samples of three consecutive test windows, two of them partly lost (NaN)."""
    S = data.test.X[:3].reshape(-1, data.test.X.shape[2]).copy()
    S[90] = np.nan  # a whole sample lost, inside the first (padded) window
    S[250, [0, 2]] = np.nan  # current and speed lost, in a full window
    S[430] = np.nan  # a whole sample lost, in a full window
    return S


def _reference(est: Any, S: np.ndarray, t: int, L: int) -> np.ndarray:
    """``predict_proba`` of the last ``L`` samples up to ``t``, NaN-padded at the front."""
    w = np.full((L, S.shape[1]), np.nan)
    got = S[max(0, t + 1 - L) : t + 1]
    w[L - got.shape[0] :] = got
    with warnings.catch_warnings():  # a padded window's filters start from a NaN sample
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.asarray(est.predict_proba(w[None])[0])


@pytest.mark.parametrize(
    ("residual", "decision"), [("uio", "mean"), ("kalman", "chi2"), ("parity", "glr")]
)
def test_update_equals_predict_proba_of_the_buffered_window(
    data: Any, stream: np.ndarray, residual: str, decision: str
) -> None:
    m = ModelBasedDiagnoser(residual=residual, decision=decision).fit(data.train.X, data.train.y)
    L = m.window_len_
    assert m.window_len_ == data.train.X.shape[1] and has_stream_api(m)
    assert m.reset_stream() is m
    steps = [*range(0, 12), 89, 90, 91, L - 2, L - 1, L, 250, 251, 430, 431, stream.shape[0] - 1]
    got = {}
    for t, x in enumerate(stream):
        p = m.update(x)
        if t in steps:
            got[t] = p
    for t in steps:
        assert got[t].shape == (m.classes_.size,)
        np.testing.assert_allclose(got[t], _reference(m, stream, t, L), rtol=0, atol=1e-12)
    # a new stream forgets the old samples
    m.reset_stream()
    first = m.update(stream[300])
    np.testing.assert_allclose(first, _reference(m, stream[300:301], 0, L), rtol=0, atol=1e-12)


def test_rule_based_update_is_the_one_hot_of_the_buffered_window(
    data: Any, stream: np.ndarray
) -> None:
    r = RuleBasedDiagnoser().fit(data.train.X, data.train.y)
    L = r.diagnoser_.window_len_
    assert r.reset_stream() is r and has_stream_api(r)
    for t, x in enumerate(stream):
        p = r.update(x)
        if t >= L - 1 or t in (0, 90):
            np.testing.assert_array_equal(p, _reference(r, stream, t, L))
    assert p.sum() == 1.0


def test_stream_errors(data: Any) -> None:
    m = ModelBasedDiagnoser()
    with pytest.raises(NotFittedError, match="not fitted yet"):
        m.update(np.zeros(7))
    with pytest.raises(NotFittedError, match="not fitted yet"):
        m.reset_stream()
    with pytest.raises(NotFittedError, match="not fitted yet"):
        RuleBasedDiagnoser().update(np.zeros(7))
    m.fit(data.train.X, data.train.y)
    with pytest.raises(ParameterError, match=r"call reset_stream\(\) before update\(\)"):
        m.update(np.zeros(7))
    m.reset_stream()
    with pytest.raises(ShapeError, match=r"x_t must have shape \(7,\); found \(6,\)"):
        m.update(np.zeros(6))
    with pytest.raises(ShapeError, match=r"x_t must have shape \(7,\); found \(1, 7\)"):
        m.update(np.zeros((1, 7)))
    with pytest.raises(ShapeError, match=r"x_t must have shape \(3,\)"):
        WindowBuffer(4, 3).push([1.0, 2.0])


def test_window_buffer_keeps_the_last_samples_oldest_first() -> None:
    buf = WindowBuffer(3, 2)
    w = buf.push([1.0, 10.0])
    assert not buf.full
    np.testing.assert_array_equal(w[0], [[np.nan, np.nan], [np.nan, np.nan], [1.0, 10.0]])
    for k in range(2, 8):
        w = buf.push([float(k), 10.0 * k])
    assert buf.full and buf.n_seen == 7 and w.shape == (1, 3, 2)
    np.testing.assert_array_equal(w[0, :, 0], [5.0, 6.0, 7.0])


def test_window_helpers_give_numpy_numbers() -> None:
    rng = np.random.default_rng(3)
    for n in (1, 2, 7, 180):
        a = rng.standard_normal((3, n, 2))
        np.testing.assert_array_equal(_median(a), np.median(a, axis=1))
    Z = rng.standard_normal((3, 60, 2)) + 0.2
    Z[1, 10, 0] = np.nan
    want = window_glr(np.moveaxis(Z, 1, 0).reshape(60, 6), 60).max(axis=0).reshape(3, 2)
    np.testing.assert_array_equal(_glr_windows(Z), want)
    assert np.isnan(_glr_windows(Z)[1, 0]) and np.isfinite(_glr_windows(Z)[1, 1])


# ------------------------------------------------------------------ the harness
class _Centroid(ClassifierMixin, BaseEstimator):
    """Nearest class centroid of the window means; decides on whole windows only."""

    def fit(self, X: Any, y: Any) -> _Centroid:
        F = np.nan_to_num(np.nanmean(np.asarray(X, float), axis=1))
        self.classes_ = np.unique(y)
        self.centroids_ = np.array([F[y == c].mean(0) for c in self.classes_])
        return self

    def _proba(self, F: np.ndarray) -> np.ndarray:
        d = ((F[:, None, :] - self.centroids_[None]) ** 2).sum(-1)
        e = np.exp(-(d - d.min(1, keepdims=True)) / (d.max() + 1e-12))
        return e / e.sum(1, keepdims=True)

    def predict_proba(self, X: Any) -> np.ndarray:
        return self._proba(np.nan_to_num(np.nanmean(np.asarray(X, float), axis=1)))

    def predict(self, X: Any) -> np.ndarray:
        return self.classes_[self.predict_proba(X).argmax(1)]


class _StreamingCentroid(_Centroid):
    """The same, plus the per-sample API on the running mean since ``reset_stream``."""

    def reset_stream(self) -> _StreamingCentroid:
        self._sum, self._n = np.zeros(self.centroids_.shape[1]), 0
        return self

    def update(self, x_t: Any) -> np.ndarray:
        self._sum += np.nan_to_num(np.asarray(x_t, float))
        self._n += 1
        return self._proba((self._sum / self._n)[None])[0]


class _RefusingCentroid(_StreamingCentroid):
    """Has the API, but its fitted configuration cannot stream."""

    def reset_stream(self) -> _RefusingCentroid:
        raise ParameterError("update streams probabilities and needs probability=True")


class _BrokenStream(_StreamingCentroid):
    """Its update is broken: the job fails and names the step."""

    def update(self, x_t: Any) -> np.ndarray:
        raise ValueError("boom")


def _job(method: str, latency: bool = True) -> Job:
    return Job(
        suite="t",
        study="table3",
        method=method,
        label=method,
        preset="paper-small",
        snr_db=30.0,
        latency=latency,
        delay=False,
    )


def test_stream_latency_metric_only_for_methods_with_the_api() -> None:
    with_api = run_job(_job("toy-stream"), _StreamingCentroid)["metrics"]
    assert with_api["has_stream_api"] == 1.0
    assert 0.0 < with_api["stream_latency_median_us"] <= with_api["stream_latency_p99_us"]
    without = run_job(_job("toy-window"), _Centroid)["metrics"]
    assert without["has_stream_api"] == 0.0
    assert not any(k in without for k in STREAM_KEYS)
    assert without["latency_median_us"] > 0.0
    off = run_job(_job("toy-stream", latency=False), _StreamingCentroid)["metrics"]
    assert not any(k in off for k in (*STREAM_KEYS, "has_stream_api", "latency_median_us"))


def test_stream_latency_of_a_refusing_or_broken_stream() -> None:
    refused = run_job(_job("toy-refuse"), _RefusingCentroid)["metrics"]
    assert refused["has_stream_api"] == 0.0 and not any(k in refused for k in STREAM_KEYS)
    with pytest.raises(JobError, match=r"reset_stream/update \(per-sample latency\) raised "):
        run_job(_job("toy-broken"), _BrokenStream)


def test_stream_latency_keeps_the_job_key() -> None:
    # The measurement is switched by the existing latency flag: no new configuration.
    assert set(_job("x").config()) == {
        "method",
        "params",
        "preset",
        "condition",
        "snr_db",
        "seed",
        "train_records",
        "latency",
        "delay",
    }


def _rows(label: str, metrics: dict[str, float]) -> list[dict[str, Any]]:
    base = dict(
        key=f"k-{label}",
        suite="s",
        study="table3",
        method=label.lower(),
        label=label,
        family="learned",
        preset="paper",
        condition="nominal",
        snr_db="30",
        snr_db_resolved=30.0,
        seed=0,
        train_records="all",
    )
    return [{**base, "metric": k, "value": float(v)} for k, v in metrics.items()]


def test_table3_renders_the_per_sample_column_and_na() -> None:
    common = {"accuracy": 0.9, "f1_macro": 0.8, "latency_median_us": 250.0}
    rows = (
        _rows(
            "Streamer",
            {
                **common,
                "latency_p99_us": 300.0,
                "has_stream_api": 1.0,
                "stream_latency_median_us": 12.4,
                "stream_latency_p99_us": 30.6,
            },
        )
        + _rows("Windower", {**common, "latency_p99_us": 280.0, "has_stream_api": 0.0})
        + _rows("Old", {**common, "latency_p99_us": 290.0})
    )
    t = table3(rows)
    col = t.header.index("Per-sample latency median / p99 (µs)")
    assert t.header[col - 1] == "Per-window latency median / p99 (µs)"
    by = {r[0]: r for r in t.rows}
    assert by["Streamer"][col] == "12 / 31"
    assert by["Windower"][col] == STREAM_NA == "n/a"
    assert by["Old"][col] == "–"  # not measured: no has_stream_api row
    assert by["Streamer"][col - 1] == "250 / 300"
    assert all(len(r) == len(t.header) for r in t.rows)
    assert "n/a: the method has no per-sample path" in t.caption
    assert "per window: predict_proba on one whole window" in t.caption
    assert "per sample: one update(x_t)" in t.caption
    assert "| n/a |" in t.markdown()
