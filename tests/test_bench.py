"""The benchmark harness: registry, suites, cached/resumable runs, Dask parity, tables, CLI."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from sklearn.base import BaseEstimator, ClassifierMixin

from fdi.bench import (
    available_methods,
    get_method,
    load_suite,
    parse_suite,
    read_tidy,
    register,
    run_jobs,
    run_suite,
    unregister,
)
from fdi.bench.jobs import Job, load_job_dataset
from fdi.bench.runner import cache_path
from fdi.bench.tables import snr_table, summary_table, table3
from fdi.cli import main
from fdi.exceptions import ParameterError

# Metrics that measure this machine's speed, not the method: they differ between runs.
TIMING = {
    "train_time_s",
    "predict_time_s",
    "latency_median_us",
    "latency_p99_us",
    "stream_latency_median_us",
    "stream_latency_p99_us",
}


class CentroidDetector(ClassifierMixin, BaseEstimator):
    """Toy user detector: nearest class centroid of the window means of every channel."""

    def __init__(self, shrink: float = 0.0) -> None:
        self.shrink = shrink

    def fit(self, X: Any, y: Any) -> CentroidDetector:
        F = np.nan_to_num(np.nanmean(np.asarray(X, float), axis=1))
        self.mu_, self.sd_ = F.mean(0), F.std(0) + 1e-12
        Z = (F - self.mu_) / self.sd_
        self.classes_ = np.unique(y)
        self.centroids_ = np.array([(1 - self.shrink) * Z[y == c].mean(0) for c in self.classes_])
        return self

    def predict_proba(self, X: Any) -> np.ndarray:
        F = np.nan_to_num(np.nanmean(np.asarray(X, float), axis=1))
        Z = (F - self.mu_) / self.sd_
        d = ((Z[:, None, :] - self.centroids_[None]) ** 2).sum(-1)
        e = np.exp(-(d - d.min(1, keepdims=True)))
        return e / e.sum(1, keepdims=True)

    def predict(self, X: Any) -> np.ndarray:
        return self.classes_[self.predict_proba(X).argmax(1)]


class ExplodingDetector(CentroidDetector):
    """Interrupts the sweep in fit (as Ctrl-C would) when ``boom`` is set."""

    def __init__(self, shrink: float = 0.0, boom: bool = False) -> None:
        super().__init__(shrink)
        self.boom = boom

    def fit(self, X: Any, y: Any) -> ExplodingDetector:
        if self.boom:
            raise KeyboardInterrupt
        return super().fit(X, y)


@pytest.fixture(autouse=True)
def toy_methods() -> Any:
    register("toy-centroid", CentroidDetector, description="toy", label="Toy", overwrite=True)
    register("toy-boom", ExplodingDetector, label="Boom", overwrite=True)
    yield
    for name in ("toy-centroid", "toy-boom"):
        if name in available_methods():
            unregister(name)


def _doc(methods: list[dict[str, Any]], **data: Any) -> dict[str, Any]:
    return {
        "suite": {"name": "t", "study": "table3"},
        "data": {"presets": ["limit"], "snr_db": [30], "seeds": [0], **data},
        "methods": methods,
    }


def _metrics(results: list[dict[str, Any]]) -> list[dict[str, float]]:
    return [{k: v for k, v in r["metrics"].items() if k not in TIMING} for r in results]


# ------------------------------------------------------------------ registry
def test_builtin_and_entry_point_methods_are_registered() -> None:
    names = available_methods()
    for n in (
        "uio-mean",
        "kalman-chi2",
        "luenberger-cusum",
        "parity-glr",
        "observer-bank",
        "rule-threshold",
        "svm",
        "knn",
        "patternnet-lm",
        "lstm-fnn",
    ):
        assert n in names
    assert names["svm"].family == "learned"
    assert names["uio-mean"].family == "model-based"


def test_registry_errors() -> None:
    with pytest.raises(ParameterError, match=r"unknown method 'nope'; registered: .*svm"):
        get_method("nope")
    with pytest.raises(ParameterError, match="name must be non-empty lower-case"):
        register("Bad Name", CentroidDetector)
    with pytest.raises(TypeError, match="factory must be callable; found int"):
        register("x", 3)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="family must be one of"):
        register("x", CentroidDetector, family="magic")
    with pytest.raises(ParameterError, match="already registered"):
        register("svm", CentroidDetector)
    with pytest.raises(ParameterError, match="not registered"):
        unregister("never-registered")
    with pytest.raises(ParameterError, match="rejected its params"):
        get_method("toy-centroid").build({"nonsense": 1})


# ------------------------------------------------------------------ suites
@pytest.mark.parametrize(
    ("doc", "match"),
    [
        ({"suite": {"name": "x"}, "methods": [{"name": "svm"}], "extra": 1}, "unknown key"),
        ({"suite": {}, "methods": [{"name": "svm"}]}, "name must be a non-empty string"),
        ({"suite": {"name": "x"}}, "at least one \\[\\[methods\\]\\]"),
        ({"suite": {"name": "x"}, "methods": [{"name": "zzz"}]}, "unknown method 'zzz'"),
        (
            {"suite": {"name": "x"}, "data": {"presets": ["tiny"]}, "methods": [{"name": "svm"}]},
            "unknown preset 'tiny'",
        ),
        (
            {"suite": {"name": "x"}, "data": {"seeds": [-1]}, "methods": [{"name": "svm"}]},
            "non-negative integers",
        ),
        (
            {"suite": {"name": "x"}, "data": {"snr_db": ["loud"]}, "methods": [{"name": "svm"}]},
            "snr_db: expected numbers",
        ),
        (
            {"suite": {"name": "x"}, "data": {"seeds": []}, "methods": [{"name": "svm"}]},
            "must be a non-empty list",
        ),
        (
            {"suite": {"name": "x"}, "data": {"train_records": [1]}, "methods": [{"name": "svm"}]},
            "integers >= 2",
        ),
        (
            {
                "suite": {"name": "x"},
                "data": {"conditions": ["odd"]},
                "methods": [{"name": "svm"}],
            },
            "accepts 'nominal' or 'shifted'; found 'odd'",
        ),
        (
            {"suite": {"name": "x"}, "methods": [{"name": "svm"}, {"name": "svm"}]},
            "share the label",
        ),
        (
            {"suite": {"name": "x"}, "methods": [{"name": "svm", "params": 3}]},
            "params must be a table",
        ),
        (
            {"suite": {"name": "x"}, "metrics": {"latency": "yes"}, "methods": [{"name": "svm"}]},
            "must be true or false",
        ),
    ],
)
def test_suite_errors(doc: dict[str, Any], match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        parse_suite(doc)


def test_suite_files_parse_and_expand(tmp_path: Path) -> None:
    suites = Path(__file__).resolve().parents[1] / "fdi" / "bench" / "suites"
    for f in sorted(suites.glob("*.toml")):
        full, quick = load_suite(f), load_suite(f, quick=True)
        assert 0 < len(quick.jobs()) <= len(full.jobs())
    sweep = load_suite(suites / "snr_sweep.toml")
    levels = sorted(x for x in sweep.snr_db if isinstance(x, float))
    assert levels[0] == 0 and levels[-1] == 40 and max(np.diff(levels)) <= 10
    assert len(sweep.seeds) >= 1  # one data-set seed; intervals come from the test records
    assert len(load_suite(suites / "table3.toml").seeds) >= 3
    bad = tmp_path / "bad.toml"
    bad.write_text("[suite\nname=", encoding="utf-8")
    with pytest.raises(ParameterError, match="not valid TOML"):
        load_suite(bad)
    with pytest.raises(ParameterError, match="does not exist"):
        load_suite(tmp_path / "missing.toml")


def test_job_key_depends_on_configuration_only() -> None:
    a = Job(suite="s", study="x", method="svm", label="A", params={"C": 1.0})
    b = Job(suite="other", study="y", method="svm", label="B", params={"C": 1.0})
    c = Job(suite="s", study="x", method="svm", label="A", params={"C": 2.0})
    assert a.key == b.key != c.key


# ------------------------------------------------------------------ runs
def test_user_detector_joins_the_tables(tmp_path: Path) -> None:
    suite = parse_suite(
        _doc([{"name": "toy-centroid"}, {"name": "rule-threshold"}], presets=["paper-small"])
    )
    summary = run_suite(suite, tmp_path, progress=False)
    assert [r[0] for r in summary.rows] == ["Toy", "Rule-based"]
    rows = read_tidy(tmp_path)
    acc = [r["value"] for r in rows if r["label"] == "Toy" and r["metric"] == "accuracy"]
    assert len(acc) == 1 and 0.0 <= acc[0] <= 1.0
    # The harness scores what the detector does: refit by hand on train+val, test split.
    ds = load_job_dataset("paper-small", 0, 30.0, "nominal")
    own = CentroidDetector().fit(
        np.concatenate([ds.train.X, ds.val.X]), np.concatenate([ds.train.y, ds.val.y])
    )
    assert acc[0] == pytest.approx(np.mean(own.predict(ds.test.X) == ds.test.y), abs=1e-12)
    t3 = table3(rows)
    assert any(r[0] == "Toy" for r in t3.rows)
    assert "Toy" in summary.markdown()
    man = json.loads((tmp_path / "manifest.json").read_text())
    assert man["suites"][0]["n_jobs"] == 2 and man["versions"]["numpy"]
    assert (tmp_path / "results.parquet").stat().st_size > 0
    import pyarrow.parquet as pq

    assert pq.read_table(tmp_path / "results.parquet").num_rows == len(rows)
    metrics = {r["metric"] for r in rows if r["label"] == "Toy"}
    for m in (
        "f1_macro",
        "auc_macro",
        "false_alarm_rate",
        "missed_detection_rate",
        "latency_median_us",
        "latency_p99_us",
        "delay_median_s",
        "reference_delay_median_s",
        "train_time_s",
        "train_windows",
    ):
        assert m in metrics


def test_cache_resume_and_partial_recompute(tmp_path: Path) -> None:
    doc = _doc([{"name": "toy-centroid"}, {"name": "toy-boom"}], seeds=[0])
    suite = parse_suite(doc)
    first, st = run_jobs(suite.jobs(), tmp_path, progress=False)
    assert st["computed"] == 2 and st["cached"] == 0
    again, st = run_jobs(suite.jobs(), tmp_path, progress=False)
    assert st["computed"] == 0 and st["cached"] == 2
    assert _metrics(again) == _metrics(first)
    # Editing one method's params recomputes that method's jobs only.
    doc["methods"][0]["params"] = {"shrink": 0.5}
    edited = parse_suite(doc)
    _, st = run_jobs(edited.jobs(), tmp_path, progress=False)
    assert st["computed"] == 1 and st["cached"] == 1


def test_interrupted_sweep_resumes_without_recomputing(tmp_path: Path) -> None:
    ok = {"name": "toy-centroid"}
    boom = {"name": "toy-boom", "params": {"boom": True}}
    jobs = parse_suite(_doc([ok, boom])).jobs()
    with pytest.raises(KeyboardInterrupt):
        run_jobs(jobs, tmp_path, progress=False)
    finished = cache_path(tmp_path, jobs[0])
    assert finished.is_file()  # the job that finished before the interrupt is kept
    stamp = finished.stat().st_mtime_ns
    assert not list((tmp_path / "cache").glob("*.tmp"))  # nothing half-written
    # Resume (the interrupting condition gone): only the unfinished job runs.
    jobs2 = parse_suite(_doc([ok, {"name": "toy-boom", "params": {"boom": True}}])).jobs()
    register("toy-boom", CentroidDetector_with_boom_ignored, label="Boom", overwrite=True)
    res, st = run_jobs(jobs2, tmp_path, progress=False)
    assert st == {**st, "computed": 1, "cached": 1}
    assert finished.stat().st_mtime_ns == stamp
    fresh, _ = run_jobs(jobs2, tmp_path / "fresh", progress=False)
    assert _metrics(res) == _metrics(fresh)


def CentroidDetector_with_boom_ignored(shrink: float = 0.0, boom: bool = False) -> Any:
    """The same detector once the interruption is over (same params, same key)."""
    return CentroidDetector(shrink)


def test_run_jobs_errors(tmp_path: Path) -> None:
    jobs = parse_suite(_doc([{"name": "toy-centroid"}])).jobs()
    with pytest.raises(ParameterError, match="n_jobs must be an int >= 1; found 0"):
        run_jobs(jobs, tmp_path, n_jobs=0)
    with pytest.raises(ParameterError, match="share a configuration"):
        run_jobs(jobs + jobs, tmp_path)
    with pytest.raises(ParameterError, match="scheduler must be 'local' or an address"):
        run_jobs(jobs, tmp_path, scheduler="nowhere", progress=False)
    # Suite loading refuses train_records=999 for 'limit'; a job built directly
    # (or a data set of unknown size) meets the same guard when its data is built.
    with pytest.raises(ParameterError, match="at most 49 training records; found 999"):
        parse_suite(_doc([{"name": "toy-centroid"}], train_records=[999]))
    big = [dataclasses.replace(j, train_records=999) for j in jobs]
    with pytest.raises(ParameterError, match="exceeds the"):
        run_jobs(big, tmp_path, progress=False)


def test_serial_and_dask_local_cluster_agree(tmp_path: Path) -> None:
    pytest.importorskip("distributed")
    doc = _doc([{"name": "svm"}, {"name": "rule-threshold"}], presets=["paper-small"])
    doc["metrics"] = {"latency": False, "delay": False}
    jobs = parse_suite(doc).jobs()
    serial, _ = run_jobs(jobs, tmp_path / "serial", progress=False)
    # Dask's default dashboard port taken (as by another sweep on the machine): the local
    # cluster must still start.
    import socket

    with socket.socket() as busy:
        with contextlib.suppress(OSError):  # already taken by someone else: fine too
            busy.bind(("", 8787))
            busy.listen()
        dask, st = run_jobs(jobs, tmp_path / "dask", scheduler="local", n_jobs=2, progress=False)
    assert st["computed"] == len(jobs)
    assert _metrics(serial) == _metrics(dask)
    assert [r["artefacts"]["confusion"] for r in serial] == [
        r["artefacts"]["confusion"] for r in dask
    ]


def test_learning_curve_subsamples_records(tmp_path: Path) -> None:
    jobs = parse_suite(_doc([{"name": "toy-centroid"}], train_records=[4, "all"])).jobs()
    res, _ = run_jobs(jobs, tmp_path, progress=False)
    assert res[0]["metrics"]["train_records"] == 4
    assert res[1]["metrics"]["train_records"] > 4
    assert res[0]["metrics"]["train_windows"] < res[1]["metrics"]["train_windows"]


def test_tables_render_from_rows() -> None:
    rows = []
    for snr, acc in ((30.0, 0.9), (15.0, 0.7), (10.0, 0.5)):
        for seed, d in ((0, 0.01), (1, -0.01)):
            for metric, value in (("accuracy", acc + d), ("latency_median_us", 12.0)):
                rows.append(
                    dict(
                        key=f"k{snr}{seed}",
                        suite="s",
                        study="snr",
                        method="m",
                        label="M",
                        family="user",
                        preset="paper",
                        condition="nominal",
                        snr_db=str(snr),
                        snr_db_resolved=snr,
                        seed=seed,
                        train_records="all",
                        metric=metric,
                        value=value,
                    )
                )
    t = snr_table(rows)
    assert t.header == ["Method", "30 dB", "15 dB", "10 dB"]
    assert t.rows[0][1] == "0.90 ± 0.01"
    assert "| M |" in t.markdown() and t.csv().startswith("Method,30 dB")
    s = summary_table(rows)
    assert s.rows[0][1] == "6"
    assert not math.isnan(float(s.rows[0][2].split(" ")[0]))


def test_cli_bench_list_and_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "--list"]) == 0
    assert "uio-mean" in capsys.readouterr().out
    suite = tmp_path / "s.toml"
    suite.write_text(
        '[suite]\nname = "cli"\n[data]\npresets = ["paper-small"]\nsnr_db = [30]\nseeds = [0]\n'
        '[metrics]\nlatency = false\ndelay = false\n[[methods]]\nname = "toy-centroid"\n',
        encoding="utf-8",
    )
    assert main(["bench", str(suite), "--out", str(tmp_path / "r"), "--jobs", "1", "--quiet"]) == 0
    assert (tmp_path / "r" / "results.csv").is_file()
    assert main(["bench", str(tmp_path / "nope.toml")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["bench"]) == 2
    assert main(["figures", str(tmp_path / "empty")]) == 2
    assert "holds no results.csv" in capsys.readouterr().err


def test_dataset_registry(tmp_path: Path) -> None:
    from fdi.bench.registry import available_datasets, get_dataset, register_dataset

    assert {"paper", "extended"} <= set(available_datasets())
    assert get_dataset("paper").conditions == ("nominal", "shifted")
    with pytest.raises(ParameterError, match="unknown preset 'nope'; expected one of"):
        get_dataset("nope")
    with pytest.raises(TypeError, match="loader must be callable"):
        register_dataset("x-data", "not callable")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="already registered"):
        register_dataset("paper", lambda **kw: None)

    calls: list[dict[str, Any]] = []

    def tiny(*, seed: int, snr_db: Any, condition: str) -> Any:
        calls.append({"seed": seed, "snr_db": snr_db, "condition": condition})
        return load_job_dataset("limit", seed, snr_db, "nominal")

    register_dataset("tiny-paper", tiny, conditions=("nominal",), overwrite=True)
    doc = _doc([{"name": "toy-centroid"}])
    doc["data"]["presets"] = ["tiny-paper"]
    doc["metrics"] = {"latency": False, "delay": False}
    res, _ = run_jobs(parse_suite(doc).jobs(), tmp_path, progress=False)
    assert calls == [{"seed": 0, "snr_db": 30.0, "condition": "nominal"}]
    assert res[0]["job"]["preset"] == "tiny-paper" and 0 <= res[0]["metrics"]["accuracy"] <= 1
    doc["data"]["conditions"] = ["shifted"]
    with pytest.raises(ParameterError, match="preset 'tiny-paper' accepts 'nominal'"):
        parse_suite(doc)


def test_reproduce_writes_report_tables_and_figures(tmp_path: Path) -> None:
    from fdi.bench.reproduce import STUDIES, reproduce

    suites = tmp_path / "suites"
    suites.mkdir()
    for study in STUDIES:
        preset = {"extended": "extended", "severity": "severity-1"}.get(study, "paper-small")
        conds = '["nominal", "shifted"]' if study == "robustness" else '["nominal"]'
        sizes = '[8, "all"]' if study == "learning_curve" else '["all"]'
        name = {"snr_sweep": "snr", "learning_curve": "learning"}.get(study, study)
        (suites / f"{study}.toml").write_text(
            f'[suite]\nname = "{study}"\nstudy = "{name}"\n[data]\npresets = ["{preset}"]\n'
            f"conditions = {conds}\nsnr_db = [30]\nseeds = [0]\ntrain_records = {sizes}\n"
            '[[methods]]\nname = "toy-centroid"\n',
            encoding="utf-8",
        )
    out = tmp_path / "results"
    out.mkdir()
    tab = {"header": ["a", "b"], "rows": [["1", "2"]], "caption": "c"}
    (out / "tep.json").write_text(json.dumps({"table": tab}), encoding="utf-8")
    # The toy keeps no training history: Figure 8 is skipped with a warning.
    with pytest.warns(Warning, match="fig08_training skipped"):
        report = reproduce(out, suites_dir=suites, progress=False, reconfiguration=False)
    text = report.read_text(encoding="utf-8")
    for head in (
        "## Table 3, measured",
        "## SNR sweep",
        "## Learning curve",
        "## Robustness",
        "## Extended preset",
        "## Severity sweep",
        "## Tennessee Eastman process",
        "## Performance benchmarks",
    ):
        assert head in text
    assert "| Toy |" in text and "(quoted)" in text
    assert "Known-signature reference (upper bound)" in text
    for stem in ("fig09_roc", "fig10_confusion", "fig11_metrics", "snr_sweep", "severity"):
        assert (out / "figures" / f"{stem}.png").stat().st_size > 1000
    assert (out / "tables" / "table3.csv").read_text().startswith("Method,Family")
    with pytest.raises(ParameterError, match="lacks"):
        (suites / "extended.toml").unlink()
        reproduce(out, suites_dir=suites, progress=False)
