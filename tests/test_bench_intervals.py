"""Bootstrap-by-record intervals, the detection probability, per-window artefacts and Table 3."""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from scipy.stats import norm
from sklearn.base import BaseEstimator, ClassifierMixin

from fdi.bench import register, run_jobs, unregister
from fdi.bench.jobs import (
    INTERVAL_METRICS,
    Job,
    _interval_metrics,
    decode_index,
    encode_index,
    window_data,
    window_values,
)
from fdi.bench.registry import register_dataset
from fdi.bench.results import read_tidy, read_windows, write_results
from fdi.bench.tables import REFERENCE_LABEL, interval_of, snr_table, table3
from fdi.exceptions import ParameterError, ShapeError
from fdi.metrics import bootstrap_interval, detection_probability

Z = norm.ppf(0.999)


# ------------------------------------------------------------------ bootstrap
def test_bootstrap_equal_records_give_a_zero_width_interval() -> None:
    # every record holds one correct and one wrong window: every resample has accuracy 1/2
    v = np.tile([1.0, 0.0], 30)
    g = np.repeat(np.arange(30), 2)
    iv = bootstrap_interval(v, g, seed=4)
    assert iv == (0.5, 0.5, 0.5)


def test_bootstrap_two_records_hand_computed() -> None:
    # records A (3 windows, all right) and B (1 window, wrong): a resample is AA (1), AB
    # or BA (3/4) or BB (0), so the 2.5 % and 97.5 % quantiles are 0 and 1.
    iv = bootstrap_interval([1, 1, 1, 0], ["a", "a", "a", "b"], n_resamples=2000, seed=0)
    assert iv.estimate == 0.75 and iv.low == 0.0 and iv.high == 1.0
    lo, hi = bootstrap_interval([1, 1, 1, 0], ["a", "a", "a", "b"], confidence=0.4, seed=0)[1:]
    assert lo == hi == 0.75  # the middle 40 % of {0: 1/4, 3/4: 1/2, 1: 1/4}


def test_bootstrap_matches_the_normal_approximation_for_many_records() -> None:
    rng = np.random.default_rng(7)
    k, n = 400, 5
    p = rng.uniform(0.5, 1.0, k)  # record-level accuracy varies: windows are dependent
    v = (rng.random((k, n)) < p[:, None]).astype(float)
    g = np.repeat(np.arange(k), n)
    iv = bootstrap_interval(v.ravel(), g, n_resamples=4000, seed=1)
    half = 1.96 * v.mean(axis=1).std(ddof=1) / math.sqrt(k)
    assert iv.low < iv.estimate < iv.high
    assert iv.estimate == pytest.approx(v.mean(), abs=1e-12)
    assert (iv.high - iv.low) / 2 == pytest.approx(half, rel=0.1)
    # resampling windows instead would ignore the within-record dependence: narrower
    naive = 1.96 * v.std(ddof=1) / math.sqrt(v.size)
    assert naive < half
    assert bootstrap_interval(v.ravel(), g, seed=3) == bootstrap_interval(v.ravel(), g, seed=3)


def test_bootstrap_errors() -> None:
    with pytest.raises(ShapeError, match=r"1-D of one length; found \(3,\) and \(2,\)"):
        bootstrap_interval([1, 0, 1], [0, 1])
    with pytest.raises(ParameterError, match="at least one window"):
        bootstrap_interval([], [])
    with pytest.raises(ParameterError, match="must be finite; found 1 non-finite"):
        bootstrap_interval([1.0, math.nan], [0, 1])
    with pytest.raises(ParameterError, match="n_resamples must be an int >= 1; found 0"):
        bootstrap_interval([1.0], [0], n_resamples=0)
    with pytest.raises(ParameterError, match=r"confidence must be in \(0, 1\); found 1.0"):
        bootstrap_interval([1.0], [0], confidence=1.0)


# ------------------------------------------------------------------ detection probability
def test_detection_probability_oracles() -> None:
    assert detection_probability(1.0) == 0.5  # the limit: 50 % by definition
    assert detection_probability(0.0) == pytest.approx(1e-3, rel=1e-9)  # Phi(-z) = P_FA
    assert detection_probability(0.0) == norm.cdf(-Z)
    assert detection_probability(4.0) == pytest.approx(0.999, rel=1e-12)  # Phi(2z - z)
    d = np.array([0.3, 3.0, 30.0])
    assert np.allclose(detection_probability(d), norm.cdf(np.sqrt(d * Z**2) - Z))
    out = detection_probability([math.inf, math.nan])
    assert out[0] == 1.0 and math.isnan(out[1])
    # another false-alarm rate moves the curve: Phi(z sqrt(D) - z_pfa)
    assert detection_probability(1.0, pfa=0.05) == pytest.approx(norm.cdf(Z - norm.ppf(0.95)))
    with pytest.raises(ParameterError, match=r"index must be >= 0.*found -0.5"):
        detection_probability([1.0, -0.5])
    with pytest.raises(ParameterError, match=r"pfa must be in \(0, 1\); found 0"):
        detection_probability(1.0, pfa=0)


def test_detection_probability_agrees_with_the_index_module() -> None:
    det = pytest.importorskip("fdi.detectability")
    d = np.array([0.0, 0.3, 1.0, 3.0, 100.0])
    assert np.allclose(detection_probability(d), det.detection_probability(d), atol=1e-15)
    assert math.isclose(det.D2_LIMIT, Z**2, rel_tol=1e-15)


# ------------------------------------------------------------------ per-window scores
def _case() -> tuple[np.ndarray, ...]:
    # 6 records of 4 windows: 2 healthy records, then faults of index 0.5, 2, 200, inf
    y = np.repeat([0, 0, 1, 2, 1, 2], 4)
    rec = np.repeat(np.arange(6), 4)
    index = np.where(y == 0, 0.0, np.repeat([0, 0, 0.5, 2.0, 200.0, math.inf], 4))
    pred = y.copy()
    pred[[1, 8, 9, 12]] = [1, 0, 0, 0]  # one false alarm, three misses
    return y, pred, index, rec


def test_interval_metrics_by_hand() -> None:
    y, pred, index, rec = _case()
    m = _interval_metrics(y, pred, index, rec, seed=0)
    assert m["accuracy"] == pytest.approx(20 / 24)
    # detectable: 8 healthy + the faults of index 2, 200, inf (12 windows); wrong: 1 + 1
    assert m["accuracy_detectable"] == pytest.approx(18 / 20)
    assert m["undetectable_fault_windows"] == 4
    assert m["accuracy_strong"] == 1.0  # index 200 and inf, all right
    assert m["missed_detection_rate"] == pytest.approx(3 / 16)
    pd = detection_probability([0.5, 2.0, 200.0, math.inf])
    ref = (8 * 0.999 + 4 * pd.sum()) / 24
    assert m["reference_accuracy"] == pytest.approx(ref)
    assert m["reference_accuracy_detectable"] == pytest.approx((8 * 0.999 + 4 * pd[1:].sum()) / 20)
    assert m["reference_missed_detection_rate"] == pytest.approx(1 - pd.mean())
    assert m["reference_recall_class1"] == pytest.approx((pd[0] + pd[2]) / 2)
    assert m["reference_recall_class0"] == pytest.approx(0.999)
    for name in INTERVAL_METRICS:
        lo, hi = m[f"{name}_ci_low"], m[f"{name}_ci_high"]
        assert lo <= m[name] + 1e-12 and m[name] <= hi + 1e-12, name


def test_unknown_index_gives_nan_and_keeps_the_plain_scores() -> None:
    y, pred, _, rec = _case()
    m = _interval_metrics(y, pred, np.full(y.size, math.nan), rec, seed=0)
    assert m["accuracy"] == pytest.approx(20 / 24) and m["accuracy_ci_low"] <= m["accuracy"]
    for name in ("accuracy_detectable", "accuracy_strong", "reference_accuracy"):
        assert math.isnan(m[name]) and math.isnan(m[f"{name}_ci_high"])
    assert math.isnan(m["undetectable_fault_windows"])
    assert window_values("reference_accuracy", y, pred, np.full(y.size, math.nan)) is None
    with pytest.raises(ParameterError, match="unknown score 'precision'"):
        window_values("precision", y, pred, np.zeros(y.size))
    with pytest.raises(ShapeError, match="one length"):
        window_values("accuracy", y, pred[:-1], np.zeros(y.size))


def test_index_encoding_is_strict_json_and_reads_back() -> None:
    enc = encode_index([1.5, math.nan, math.inf, 0.0])
    text = json.dumps(enc, allow_nan=False)  # strict JSON: no NaN/Infinity tokens
    assert json.loads(text) == [1.5, None, "inf", 0.0]
    back = decode_index(json.loads(text))
    assert back[0] == 1.5 and math.isnan(back[1]) and back[2] == math.inf and back[3] == 0
    loose = decode_index([None, "Infinity", "-inf", float("nan"), math.inf, "2.5", 3])
    assert np.isnan(loose[[0, 3]]).all() and loose[1] == loose[4] == math.inf
    assert loose[2] == -math.inf and loose[5] == 2.5 and loose[6] == 3.0
    with pytest.raises(ParameterError, match="entry 1 is 'big'; expected a number, null or 'inf'"):
        decode_index([1.0, "big"])
    with pytest.raises(ParameterError, match="entry 0 is a bool"):
        decode_index([True])
    with pytest.raises(
        ParameterError, match=r"must all have 3 entries \(as .y.\); found \{.record.: 2\}"
    ):
        window_data({"windows": {"record": [0, 0], "y": [0, 1, 1], "pred": [0, 1, 1]}})
    assert window_data({"confusion": []}) is None


# ------------------------------------------------------------------ run_job end to end
class MeanThreshold(ClassifierMixin, BaseEstimator):
    """Toy detector: class = nearest class mean of the window mean."""

    def fit(self, X: Any, y: Any) -> MeanThreshold:
        f = np.asarray(X, float).mean(axis=(1, 2))
        self.classes_ = np.unique(y)
        self.mu_ = np.array([f[y == c].mean() for c in self.classes_])
        return self

    def predict(self, X: Any) -> np.ndarray:
        f = np.asarray(X, float).mean(axis=(1, 2))
        return self.classes_[np.abs(f[:, None] - self.mu_[None]).argmin(1)]


def _split(rng: np.random.Generator, n_rec: int, first: int, with_index: bool) -> Any:
    y = np.repeat(np.arange(n_rec) % 3, 5)
    g = np.repeat(np.arange(first, first + n_rec), 5)
    X = y[:, None, None] * 1.0 + rng.normal(0, 0.6, (y.size, 8, 2))
    det = (
        np.where(y == 0, 0.0, np.tile([0.5, 2.0, math.inf, 30.0, 300.0], n_rec))
        if with_index
        else None
    )
    ns = SimpleNamespace(X=X, y=y, groups=g, records=())
    if with_index:
        ns.detectability = det
    return ns


def _tiny(with_index: bool) -> Any:
    def load(*, seed: int, snr_db: Any, condition: str) -> Any:
        rng = np.random.default_rng(seed)
        return SimpleNamespace(
            train=_split(rng, 12, 0, with_index),
            val=_split(rng, 3, 100, with_index),
            test=_split(rng, 9, 200, with_index),
            class_names=("healthy", "actuator", "sensor"),
            snr_db=None,
        )

    return load


@pytest.fixture
def tiny_setup() -> Any:
    register("toy-mean", MeanThreshold, label="MeanT", overwrite=True)
    register_dataset("tiny-index", _tiny(True), overwrite=True)
    register_dataset("tiny-noindex", _tiny(False), overwrite=True)
    yield
    unregister("toy-mean")


def test_run_job_writes_windows_and_interval_metrics(tmp_path: Path, tiny_setup: Any) -> None:
    jobs = [
        Job(
            suite="s",
            study="table3",
            method="toy-mean",
            label="MeanT",
            preset=p,
            snr_db=None,
            seed=s,
            latency=False,
            delay=False,
        )
        for p in ("tiny-index", "tiny-noindex")
        for s in (0, 1)
    ]
    res, _ = run_jobs(jobs, tmp_path, progress=False)
    cached = json.loads((tmp_path / "cache" / f"{jobs[0].key}.json").read_text())
    w = cached["artefacts"]["windows"]
    assert set(w) == {"record", "y", "pred", "detectability"} and len(w["y"]) == 45
    assert "inf" in w["detectability"] and w["record"][0] == 200
    json.dumps(w, allow_nan=False)  # the per-window artefact is strict JSON
    m = res[0]["metrics"]
    for name in INTERVAL_METRICS:
        assert f"{name}_ci_low" in m and f"{name}_ci_high" in m
    assert m["undetectable_fault_windows"] == 6  # index 0.5 on 6 of the 30 fault windows
    assert m["accuracy_ci_low"] <= m["accuracy"] <= m["accuracy_ci_high"]
    # recomputed from the artefact alone
    wd = window_data(cached["artefacts"])
    assert wd is not None
    assert m["accuracy"] == pytest.approx(np.mean(wd["pred"] == wd["y"]))
    m_no = res[2]["metrics"]
    assert math.isnan(m_no["reference_accuracy"]) and not math.isnan(m_no["accuracy_ci_low"])
    assert all(x is None for x in res[2]["artefacts"]["windows"]["detectability"])
    write_results(tmp_path, res, manifest_data={})
    rows = read_tidy(tmp_path)
    assert len({(r["key"], r["metric"]) for r in rows}) == len(rows)  # one row per job, metric
    assert {"accuracy_detectable_ci_low", "reference_accuracy", "accuracy_strong"} <= {
        r["metric"] for r in rows
    }
    win = read_windows(tmp_path)
    assert set(win) == {j.key for j in jobs}
    assert np.array_equal(win[jobs[0].key]["pred"], wd["pred"])
    (tmp_path / "artefacts.json").unlink()
    assert set(read_windows(tmp_path)) == {j.key for j in jobs}  # from the cache


# ------------------------------------------------------------------ tables
def _rows_for(
    key: str, label: str, seed: int, snr: float, metrics: dict[str, float]
) -> list[dict[str, Any]]:
    base = dict(
        key=key,
        suite="s",
        study="table3",
        method=label.lower(),
        label=label,
        family="learned",
        preset="paper",
        condition="nominal",
        snr_db=str(snr),
        snr_db_resolved=snr,
        seed=seed,
        train_records="all",
    )
    return [{**base, "metric": k, "value": float(v)} for k, v in sorted(metrics.items())]


def _synthetic_table3() -> tuple[list[dict[str, Any]], dict[str, dict[str, Any]]]:
    rng = np.random.default_rng(11)
    rows: list[dict[str, Any]] = []
    windows: dict[str, dict[str, Any]] = {}
    for seed in (0, 1):
        y = np.repeat(np.arange(20) % 4, 6)
        rec = np.repeat(np.arange(20), 6)
        index = np.where(y == 0, 0.0, np.repeat(rng.choice([0.2, 3.0, 500.0], 20), 6))
        for label, err in (("Good", 0.05), ("Poor", 0.4)):
            for snr in (30.0, 15.0):
                pred = np.where(rng.random(y.size) < err, 0, y)
                key = f"{label}{seed}{snr:g}"
                m = {"f1_macro": 0.5, "latency_median_us": 10.0, "latency_p99_us": 20.0}
                m.update(_interval_metrics(y, pred, index, rec, seed))
                for c in range(4):
                    m[f"recall_class{c}"] = float(np.mean(pred[y == c] == c))
                rows += _rows_for(key, label, seed, snr, m)
                windows[key] = {"record": rec, "y": y, "pred": pred, "detectability": index}
    return rows, windows


def test_table3_shows_intervals_the_detectable_column_and_the_reference_row() -> None:
    rows, windows = _synthetic_table3()
    t = table3(rows, windows=windows)
    assert t.header[2:5] == [
        "Accuracy (30 dB)",
        "Accuracy on detectable windows",
        "Undetectable fault windows",
    ]
    labels = [r[0] for r in t.rows]
    assert labels == ["Good", "Poor", REFERENCE_LABEL]
    good = t.rows[0]
    # pooled over both seeds: correct windows over windows
    keys = ["Good030", "Good130"]
    pooled = np.mean(np.concatenate([windows[k]["pred"] == windows[k]["y"] for k in keys]))
    est, lo, hi = (
        float(x) for x in good[2].replace("[", "").replace("]", "").replace(",", "").split()
    )
    assert est == pytest.approx(pooled, abs=5e-4) and lo <= est <= hi and hi - lo > 0
    undet = sum(
        int(np.sum((windows[k]["y"] != 0) & (windows[k]["detectability"] < 1))) for k in keys
    )
    assert good[4] == str(undet) and t.rows[2][4] == str(undet)
    ref = t.rows[2]
    pd = [
        np.where(windows[k]["y"] == 0, 0.999, detection_probability(windows[k]["detectability"]))
        for k in keys
    ]
    assert float(ref[2].split()[0]) == pytest.approx(np.mean(np.concatenate(pd)), abs=5e-4)
    assert ref[1] == "reference" and "[" in ref[3]
    # the 20 dB column holds the reference only where the methods ran at 20 dB
    i20 = t.header.index("Accuracy 20 dB")
    assert ref[i20] == "–" and all(r[i20] == "–" for r in t.rows[:2])
    assert "| Known-signature reference (upper bound) | reference |" in t.markdown()
    # from results.csv alone: the per-job interval columns, combined over seeds
    t_rows = table3(rows)
    assert [r[0] for r in t_rows.rows] == labels
    est2 = float(t_rows.rows[0][2].split()[0])
    per_seed = [
        next(r["value"] for r in rows if r["key"] == k and r["metric"] == "accuracy") for k in keys
    ]
    assert est2 == pytest.approx(np.mean(per_seed), abs=5e-4)
    assert t_rows.rows[0][4] == str(undet)


def test_table_cells_fall_back_and_intervals_combine() -> None:
    mk = {
        "a": {"accuracy": 0.8, "accuracy_ci_low": 0.7, "accuracy_ci_high": 0.85},
        "b": {"accuracy": 0.9, "accuracy_ci_low": 0.8, "accuracy_ci_high": 0.95},
    }
    iv = interval_of("accuracy", ["a"], mk)
    assert iv == (0.8, 0.7, 0.85)
    iv = interval_of("accuracy", ["a", "b"], mk)
    assert iv is not None
    assert iv.estimate == pytest.approx(0.85)
    assert iv.low == pytest.approx(0.85 - math.sqrt(0.1**2 + 0.1**2) / 2)
    assert iv.high == pytest.approx(0.85 + math.sqrt(0.05**2 + 0.05**2) / 2)
    assert interval_of("accuracy", [], mk) is None
    assert interval_of("accuracy", ["a"], {"a": {"accuracy": 0.8}}) is None  # old rows
    # an SNR table from old rows (no interval columns) keeps mean ± std
    rows = []
    for seed, acc in ((0, 0.91), (1, 0.89)):
        rows += [
            dict(r, study="snr") for r in _rows_for(f"k{seed}", "M", seed, 30.0, {"accuracy": acc})
        ]
    assert snr_table(rows).rows[0][1] == "0.90 ± 0.01"
