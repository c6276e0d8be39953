"""The paper's figures (paper_figures/) from a tiny synthetic results folder.

The folder is built like ``fdi reproduce`` writes one: a tidy results.csv,
artefacts.json keyed by job key (one key shared by table3, snr, learning and
robustness, stamped with only one of those studies), examples.json and,
optionally, reconfiguration.json.  Metrics are computed with scikit-learn
from seeded synthetic predictions, so the helpers are checked against it.
"""

from __future__ import annotations

import csv
import importlib
import json
import math
import os
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from sklearn.metrics import (
    auc,
    confusion_matrix,
    precision_recall_fscore_support,
    roc_auc_score,
    roc_curve,
)

import paper_figures
from fdi.bench.results import COLUMNS
from fdi.exceptions import ParameterError, ShapeError
from fdi.plotting import METHOD_COLORS, MethodStyle, method_styles, save_figure
from paper_figures import FIGURES, FigureSkippedWarning, make_all
from paper_figures._common import ResultsFolder, Run
from paper_figures.fig09_roc import auc_of
from paper_figures.fig10_confusion import confusion_margins, pick_methods
from paper_figures.fig12_timeline import pick_runs
from paper_figures.learning_curve import learning_points
from paper_figures.snr_sweep import reference_delay

ROOT = Path(__file__).resolve().parents[1]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
CLASSES = ["healthy", "actuator", "sensor"]
# (label, family, window error rate at 30 dB)
METHODS = [
    ("rule-threshold", "rule", 0.35),
    ("uio-mean", "model-based", 0.2),
    ("svm", "learned", 0.1),
    ("lstm-fnn", "learned", 0.25),
]
SEEDS = (0, 1)
# Figures of optional studies, drawn only when their inputs exist (silently absent otherwise).
STEMS = [s for s in FIGURES if s not in ("reconfiguration", "severity")]


def _job(rng: np.random.Generator, err: float, n: int = 90) -> dict[str, Any]:
    """Metrics and artefacts of one synthetic job (scikit-learn computes them)."""
    k = len(CLASSES)
    y = np.repeat(np.arange(k), n // k)
    scores = rng.normal(0.0, 1.0, (y.size, k))
    scores[np.arange(y.size), y] += 2.5 * (1.0 - err)
    pred = np.where(rng.random(y.size) < err, rng.integers(0, k, y.size), y)
    cm = confusion_matrix(y, pred, labels=list(range(k)))
    p, r, f, _ = precision_recall_fscore_support(y, pred, average="macro", zero_division=0)
    roc, metrics = {}, {}
    for c in range(k):
        fpr, tpr, _ = roc_curve(y == c, scores[:, c])
        roc[str(c)] = {"fpr": fpr.tolist(), "tpr": tpr.tolist()}
        metrics[f"auc_class{c}"] = float(roc_auc_score(y == c, scores[:, c]))
    metrics.update(
        accuracy=float(np.mean(pred == y)),
        precision_macro=float(p),
        recall_macro=float(r),
        f1_macro=float(f),
    )
    t = np.round(np.arange(0.1, 1.0, 0.01), 4)
    true_tl = np.where(t >= 0.4, 1, 0)
    pred_tl = np.where(rng.random(t.size) < err, rng.integers(0, k, t.size), true_tl)
    art = {
        "confusion": cm.tolist(),
        "labels": list(range(k)),
        "class_names": CLASSES,
        "roc": roc,
        "history": {},
        "timeline": {
            "t": t.tolist(),
            "pred": pred_tl.tolist(),
            "true": true_tl.tolist(),
            "faults": [{"kind": "actuator", "target": "drive", "mode": "loss", "onset": 0.4}],
        },
    }
    return {"metrics": metrics, "artefacts": art}


def _row(
    key: str,
    study: str,
    label: str,
    fam: str,
    cond: str,
    snr: float,
    seed: int,
    train: str,
    metric: str,
    value: float,
) -> dict[str, Any]:
    return {
        "key": key,
        "suite": study,
        "study": study,
        "method": label,
        "label": label,
        "family": fam,
        "preset": "paper",
        "condition": cond,
        "snr_db": str(float(snr)),
        "snr_db_resolved": float(snr),
        "seed": seed,
        "train_records": train,
        "metric": metric,
        "value": value,
    }


def build_folder(path: Path) -> Path:
    """A results folder shaped like `fdi reproduce` output, at small size."""
    rng = np.random.default_rng(20240613)
    rows: list[dict[str, Any]] = []
    arte: dict[str, Any] = {}
    n = 0

    def add(
        studies: list[tuple[str, str]],
        label: str,
        fam: str,
        err: float,
        snr: float,
        seed: int,
        cond: str,
        train: str,
        n_train: float,
    ) -> None:
        nonlocal n
        key = f"k{n:04d}"
        n += 1
        job = _job(rng, err)
        m = dict(job["metrics"])
        m["train_records"] = n_train
        m["delay_median_s"] = (
            math.inf
            if (label == "rule-threshold" and snr == 0)
            else (0.01 + err * 0.1 * (1 + (30 - snr) / 30))
        )
        m["reference_delay_median_s"] = 0.002 * (1 + seed) * (1 + (30 - snr) / 10)
        if label == "lstm-fnn":
            ep = np.arange(1, 9)
            job["artefacts"]["history"] = {
                "train_loss": (1.2 / ep).tolist(),
                "val_loss": (1.3 / ep + 0.02).tolist(),
                "train_accuracy": (1 - 0.5 / ep).tolist(),
                "val_accuracy": (1 - 0.6 / ep).tolist(),
            }
        # Stamped with the last study only, as write_results does for a shared key.
        arte[key] = {
            "job": {"study": studies[-1][0], "method": label, "seed": seed},
            "artefacts": job["artefacts"],
        }
        for study, c in studies:
            for metric, v in sorted(m.items()):
                rows.append(_row(key, study, label, fam, c, snr, seed, train, metric, v))

    for label, fam, err in METHODS:
        for seed in SEEDS:
            e = err + 0.03 * seed
            # the 30 dB nominal job serves four studies (one key)
            add(
                [
                    ("table3", "nominal"),
                    ("snr", "nominal"),
                    ("learning", "nominal"),
                    ("robustness", "nominal"),
                ],
                label,
                fam,
                e,
                30.0,
                seed,
                "nominal",
                "all",
                40.0,
            )
            add([("table3", "nominal")], label, fam, e + 0.1, 15.0, seed, "nominal", "all", 40.0)
            for snr in (0.0, 20.0):
                add(
                    [("snr", "nominal")],
                    label,
                    fam,
                    e + (30 - snr) / 60,
                    snr,
                    seed,
                    "nominal",
                    "all",
                    40.0,
                )
            add([("learning", "nominal")], label, fam, e + 0.2, 30.0, seed, "nominal", "4", 4.0)
            add(
                [("robustness", "shifted")],
                label,
                fam,
                e + 0.15,
                30.0,
                seed,
                "shifted",
                "all",
                40.0,
            )
    path.mkdir(parents=True, exist_ok=True)
    with (path / "results.csv").open("w", encoding="utf-8", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(COLUMNS), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    (path / "artefacts.json").write_text(json.dumps(arte), encoding="utf-8")
    recs = {}
    t = np.arange(400) / 400.0
    for c, name in enumerate(CLASSES):
        y = np.column_stack([np.sin(8 * t) + 0.1 * c * (t > 0.5), 24 + rng.normal(0, 0.2, t.size)])
        y[100:110, 0] = np.nan  # a dropout gap
        faults = (
            []
            if c == 0
            else [
                {"kind": name, "target": "drive", "mode": "loss", "magnitude": 0.1, "onset": 0.5}
            ]
        )
        recs[str(c)] = {
            "fs": 400.0,
            "channels": ["current", "voltage"],
            "t": t.tolist(),
            "y": y.tolist(),
            "labels": [0] * t.size,
            "faults": faults,
        }
    ex = {"preset": "paper", "seed": 0, "snr_db": 30.0, "class_names": CLASSES, "records": recs}
    (path / "examples.json").write_text(json.dumps(ex, allow_nan=True), encoding="utf-8")
    return path


def _reconf(path: Path) -> None:
    t = np.linspace(0, 2, 200)
    ts = {}
    for name in ("actuator", "sensor"):
        ref = np.where(t > 0.2, 100.0, 0.0)
        ts[name] = {
            "t": t.tolist(),
            "reference": ref.tolist(),
            "speed_none": (ref * np.where(t > 1.0, 0.7, 1.0)).tolist(),
            "speed_reconf": (ref * np.where((t > 1.0) & (t < 1.2), 0.9, 1.0)).tolist(),
            "u_none": (ref / 10).tolist(),
            "u_reconf": (ref / 9).tolist(),
            "diagnosis": np.where(t > 1.1, CLASSES.index(name), 0).tolist(),
            "onset": 1.0,
        }
    (path / "reconfiguration.json").write_text(json.dumps({"timeseries": ts}), encoding="utf-8")


def _check_png(p: Path) -> None:
    import matplotlib.image

    assert p.read_bytes()[:8] == PNG_MAGIC, p
    img = matplotlib.image.imread(p)
    assert img.shape[0] >= 300 and img.shape[1] >= 500, (p, img.shape)
    assert p.stat().st_size > 20_000, p
    # not a blank canvas: a real figure has many distinct colours
    assert np.unique(img.reshape(-1, img.shape[-1])[::53], axis=0).shape[0] > 20, p


def _check_pdf(p: Path) -> None:
    data = p.read_bytes()
    assert data.startswith(b"%PDF-"), p
    assert b"%%EOF" in data[-64:], p
    assert p.stat().st_size > 5_000, p


@pytest.fixture(scope="module")
def drawn(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, list[Path]]:
    res = build_folder(tmp_path_factory.mktemp("res"))
    out = res / "figs"
    paths = make_all(res, out)  # warnings are errors: nothing may be skipped
    return res, out, paths


def test_make_all_writes_every_figure_as_png_and_pdf(drawn):
    _, out, paths = drawn
    expected = [out / f"{s}.{fmt}" for s in STEMS for fmt in ("png", "pdf")]
    assert paths == expected
    for p in paths:
        (_check_png if p.suffix == ".png" else _check_pdf)(p)
    # no temporary leftovers, no reconfiguration figure without its input (silently)
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in expected)


def test_reconfiguration_figure_from_its_json(tmp_path, drawn):
    res, _, _ = drawn
    from paper_figures import reconfiguration

    assert reconfiguration.make(res, tmp_path / "none") == []  # no json: silently nothing
    _reconf(res)
    try:
        paths = reconfiguration.make(res, tmp_path / "r")
    finally:
        (res / "reconfiguration.json").unlink()
    assert [p.name for p in paths] == ["reconfiguration.png", "reconfiguration.pdf"]
    _check_png(paths[0])
    _check_pdf(paths[1])


def test_reconfiguration_without_timeseries_is_silent_and_malformed_warns(tmp_path):
    from paper_figures import reconfiguration

    (tmp_path / "reconfiguration.json").write_text('{"table": {}}', encoding="utf-8")
    assert reconfiguration.make(tmp_path, tmp_path / "o") == []
    bad = {"timeseries": {"sensor": {"t": [0, 1, 2], "speed_none": [1, 2]}}}
    (tmp_path / "reconfiguration.json").write_text(json.dumps(bad), encoding="utf-8")
    with pytest.warns(FigureSkippedWarning, match=r"reconfiguration skipped: .*'speed_none'.* 2"):
        assert reconfiguration.make(tmp_path, tmp_path / "o") == []


def test_missing_inputs_skip_with_a_warning(tmp_path):
    res = build_folder(tmp_path / "res")
    (res / "results.csv").unlink()
    with pytest.warns(FigureSkippedWarning) as rec:
        paths = make_all(res, tmp_path / "out")
    assert [p.name for p in paths] == ["fig07_signals.png", "fig07_signals.pdf"]
    msgs = [str(w.message) for w in rec]
    for stem in STEMS[1:]:
        assert any(m.startswith(f"figure {stem} skipped: results.csv not found") for m in msgs)
    (res / "examples.json").unlink()
    from paper_figures import fig07_signals

    with pytest.warns(
        FigureSkippedWarning, match="fig07_signals skipped: examples.json not found"
    ):
        assert fig07_signals.make(res, tmp_path / "out2") == []


def test_figure_without_its_study_or_history_warns(tmp_path):
    res = build_folder(tmp_path / "res")
    rows = (res / "results.csv").read_text(encoding="utf-8").splitlines()
    kept = [r for r in rows if ",learning," not in r]
    (res / "results.csv").write_text("\n".join(kept) + "\n", encoding="utf-8")
    arte = json.loads((res / "artefacts.json").read_text(encoding="utf-8"))
    for v in arte.values():
        v["artefacts"]["history"] = {}
    (res / "artefacts.json").write_text(json.dumps(arte), encoding="utf-8")
    from paper_figures import fig08_training, learning_curve

    with pytest.warns(FigureSkippedWarning, match="learning_curve skipped: .*study 'learning'"):
        assert learning_curve.make(res, tmp_path / "o") == []
    with pytest.warns(FigureSkippedWarning, match="fig08_training skipped: .*training history"):
        assert fig08_training.make(res, tmp_path / "o") == []
    (res / "artefacts.json").write_text("{not json", encoding="utf-8")
    from paper_figures import fig09_roc

    with pytest.warns(
        FigureSkippedWarning, match="fig09_roc skipped: artefacts.json .*unreadable"
    ):
        assert fig09_roc.make(res, tmp_path / "o") == []


def test_one_failing_figure_does_not_stop_the_others(tmp_path, monkeypatch):
    res = build_folder(tmp_path / "res")
    mod = importlib.import_module("paper_figures.fig11_metrics")

    def boom(folder: Any, out: Path) -> list[Path]:
        raise RuntimeError("synthetic failure")

    monkeypatch.setattr(mod, "draw", boom)
    for name in FIGURES:  # only fig11 is exercised here: stub the others as empty
        if name != "fig11_metrics":
            monkeypatch.setattr(
                importlib.import_module(f"paper_figures.{name}"), "draw", lambda folder, out: []
            )
    with pytest.warns(FigureSkippedWarning, match="fig11_metrics failed: RuntimeError: synthetic"):
        assert make_all(res, tmp_path / "out") == []


def test_bad_folders_raise_clear_errors(tmp_path):
    with pytest.raises(ParameterError, match=r"results_dir '.*nowhere' is not an existing folder"):
        make_all(tmp_path / "nowhere", tmp_path / "out")
    with pytest.raises(TypeError, match="results_dir must be a path; found int"):
        make_all(3, tmp_path / "out")  # type: ignore[arg-type]
    f = tmp_path / "file.txt"
    f.write_text("x", encoding="utf-8")
    with pytest.raises(ParameterError, match=r"out_dir '.*file.txt' exists and is not a folder"):
        make_all(tmp_path, f)
    with pytest.raises(TypeError, match="out_dir must be a path; found NoneType"):
        make_all(tmp_path, None)  # type: ignore[arg-type]


def test_runs_join_artefacts_on_key_not_on_the_stamped_study(drawn):
    res, _, _ = drawn
    folder = ResultsFolder(res)
    arte = json.loads((res / "artefacts.json").read_text(encoding="utf-8"))
    runs = folder.runs("table3", snr=30.0, seed=0, with_artefacts=True)
    assert [r.label for r in runs] == [m[0] for m in METHODS]  # suite order
    for r in runs:
        assert arte[r.key]["job"]["study"] == "robustness"  # stamped with another study
        assert r.artefacts == arte[r.key]["artefacts"]
        assert r.study == "table3" and r.snr == 30.0 and r.seed == 0
    assert {r.condition for r in folder.runs("robustness")} == {"nominal", "shifted"}
    assert len(folder.runs("robustness", condition="shifted")) == len(METHODS) * len(SEEDS)
    assert folder.pick_seed("table3", 30.0, 7) == 0
    assert folder.runs("no-such-study") == []


def test_confusion_margins_match_sklearn():
    rng = np.random.default_rng(3)
    y = rng.integers(0, 4, 300)
    pred = np.where(rng.random(300) < 0.3, rng.integers(0, 3, 300), y)  # class 3 rarely predicted
    pred[pred == 3] = 2  # ... never, so its precision is undefined
    cm = confusion_matrix(y, pred, labels=[0, 1, 2, 3])
    recall, precision, acc = confusion_margins(cm)
    p, r, _, _ = precision_recall_fscore_support(y, pred, labels=[0, 1, 2, 3], zero_division=0)
    np.testing.assert_allclose(recall, r)
    np.testing.assert_allclose(precision[:3], p[:3])
    assert math.isnan(precision[3])
    assert acc == pytest.approx(np.mean(y == pred))
    with pytest.raises(ShapeError, match=r"cm must be a square .* found \(2, 3\)"):
        confusion_margins(np.zeros((2, 3)))
    with pytest.raises(ShapeError, match="finite non-negative counts"):
        confusion_margins([[1, -1], [0, 2]])


def test_auc_from_metric_else_from_the_curve():
    rng = np.random.default_rng(5)
    y = rng.integers(0, 2, 200)
    s = y + rng.normal(0, 0.8, 200)
    fpr, tpr, _ = roc_curve(y, s)
    base = {
        "key": "k",
        "study": "table3",
        "label": "m",
        "method": "m",
        "family": "learned",
        "preset": "paper",
        "condition": "nominal",
        "snr": 30.0,
        "seed": 0,
        "train_records": "all",
    }
    arte = {"roc": {"1": {"fpr": fpr.tolist(), "tpr": tpr.tolist()}}}
    run = Run(**base, metrics={}, artefacts=arte)
    assert auc_of(run, "1") == pytest.approx(auc(fpr, tpr))
    assert auc_of(run, "1") == pytest.approx(roc_auc_score(y, s))
    assert auc_of(Run(**base, metrics={"auc_class1": 0.7}, artefacts=arte), "1") == 0.7
    assert math.isnan(auc_of(Run(**base), "1"))


def _run(label: str, method: str, family: str, acc: float, seed: int = 0) -> Run:
    return Run(
        key=f"{label}{seed}",
        study="table3",
        label=label,
        method=method,
        family=family,
        preset="paper",
        condition="nominal",
        snr=30.0,
        seed=seed,
        train_records="all",
        metrics={"accuracy": acc},
        artefacts={"timeline": {"t": [0.1], "pred": [0], "true": [0]}},
    )


def test_method_picks_for_the_confusion_and_timeline_figures():
    runs = [
        _run("svm", "svm", "learned", 0.9, 0),
        _run("svm", "svm", "learned", 0.7, 1),
        _run("uio-mean", "uio-mean", "model-based", 0.85, 0),
        _run("uio-mean", "uio-mean", "model-based", 0.84, 1),
        _run("lstm-fnn", "lstm-fnn", "learned", 0.6),
        _run("rule", "rule-threshold", "rule", 0.5),
    ]
    picks = pick_methods(runs)
    # best by mean over seeds (uio 0.845 > svm 0.80), not by the best single seed
    assert [p[0] for p in picks] == ["uio-mean", "lstm-fnn"]
    assert picks[0][1] == pytest.approx(0.845) and picks[0][2] == 2
    # the LSTM-FNN is shown once when it is itself the best
    only = [_run("lstm-fnn", "lstm-fnn", "learned", 0.95), _run("svm", "svm", "learned", 0.9)]
    assert [p[0] for p in pick_methods(only)] == ["lstm-fnn"]
    seed0 = [r for r in runs if r.seed == 0]
    assert [r.label for r in pick_runs(seed0)] == ["lstm-fnn", "uio-mean", "svm", "rule"]
    assert [r.label for r in pick_runs(seed0, limit=2)] == ["lstm-fnn", "uio-mean"]


def test_learning_points_and_reference_delay():
    def r(train: str, n: float, acc: float, seed: int, snr: float, ref: float) -> Run:
        return Run(
            key=f"{train}{seed}{snr}",
            study="learning",
            label="svm",
            method="svm",
            family="learned",
            preset="paper",
            condition="nominal",
            snr=snr,
            seed=seed,
            train_records=train,
            metrics={"train_records": n, "accuracy": acc, "reference_delay_median_s": ref},
        )

    runs = [
        r("all", 40, 0.9, 0, 30, 0.1),
        r("4", 4, 0.5, 0, 30, 0.1),
        r("all", 40, 0.8, 1, 30, 0.3),
        r("4", 4, 0.6, 1, 20, 0.2),
    ]
    assert learning_points(runs) == [(4.0, [0.5, 0.6]), (40.0, [0.9, 0.8])]
    x, med = reference_delay(runs)
    np.testing.assert_array_equal(x, [20.0, 30.0])
    np.testing.assert_allclose(med, [0.2, 0.2])  # (30 dB, seed 0) counts once: median(0.1, 0.3)


def test_method_styles_are_fixed_and_distinct():
    a = method_styles(["svm", "my-new", "lstm-fnn", "other"], {"svm": "learned", "other": "rule"})
    b = method_styles(["other", "lstm-fnn", "my-new", "svm"])
    assert a["svm"].color == b["svm"].color == METHOD_COLORS["svm"]
    assert a["my-new"].color == b["my-new"].color and a["other"].color == b["other"].color
    assert len({s.color for s in a.values()}) == 4
    assert (a["svm"].linestyle, a["other"].linestyle, a["my-new"].linestyle) == ("--", ":", "-")
    assert isinstance(a["svm"], MethodStyle) and a["svm"].line_kwargs()["color"] == a["svm"].color
    many = method_styles([f"m{i}" for i in range(40)])
    assert len({s.color for s in many.values()}) >= 20
    with pytest.raises(TypeError, match="labels must be a sequence of str; found the str 'svm'"):
        method_styles("svm")


def test_save_figure_is_atomic_and_checks_its_arguments(tmp_path):
    class Broken:
        def savefig(self, path: Path, **kw: Any) -> None:
            Path(path).write_bytes(b"half")
            raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        save_figure(Broken(), tmp_path, "fig")
    assert list(tmp_path.iterdir()) == []  # nothing half-written, no temp file
    with pytest.raises(ParameterError, match=r"stem must be a non-empty name .* found 'a/b'"):
        save_figure(Broken(), tmp_path, "a/b")
    with pytest.raises(ParameterError, match=r"formats must be among .* found \['jpg'\]"):
        save_figure(Broken(), tmp_path, "fig", formats=("jpg",))
    with pytest.raises(ParameterError, match="dpi must be an int >= 10; found 0"):
        save_figure(Broken(), tmp_path, "fig", dpi=0)
    with pytest.raises(ParameterError, match=r"out_dir '.*missing' is not an existing folder"):
        save_figure(Broken(), tmp_path / "missing", "fig")


@pytest.mark.parametrize("name", FIGURES)
def test_cli_help(name, capsys):
    mod = importlib.import_module(f"paper_figures.{name}")
    with pytest.raises(SystemExit) as exc:
        mod.main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert f"python -m paper_figures.{name}" in out
    assert "results_dir" in out and "--out" in out


def test_cli_runs_and_reports_errors(drawn, tmp_path, capsys):
    res, _, _ = drawn
    from paper_figures import fig11_metrics

    assert fig11_metrics.main([str(res), "--out", str(tmp_path / "cli")]) == 0
    printed = capsys.readouterr().out.split()
    assert printed == [
        str(tmp_path / "cli" / "fig11_metrics.png"),
        str(tmp_path / "cli" / "fig11_metrics.pdf"),
    ]
    with pytest.raises(SystemExit) as exc:
        fig11_metrics.main([str(tmp_path / "nowhere")])
    assert exc.value.code == 2
    assert "is not an existing folder" in capsys.readouterr().err


def test_cli_as_module_subprocess():
    env = {**os.environ, "PYTHONWARNINGS": "error"}  # e.g. runpy's double-import warning
    out = subprocess.run(
        [sys.executable, "-m", "paper_figures.fig09_roc", "--help"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        timeout=120,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    assert "one-vs-rest ROC" in out.stdout


def test_entry_point_is_declared():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    target = meta["project"]["entry-points"]["fdi.figures"]["paper"]
    mod, _, attr = target.partition(":")
    assert getattr(importlib.import_module(mod), attr) is paper_figures.make_all


def test_confusion_drawing_puts_recall_right_and_precision_below():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from paper_figures.fig10_confusion import _draw_matrix

    cm = np.array([[8.0, 2.0], [1.0, 4.0]])  # recall 80 %, 80 %; precision 88.9 %, 66.7 %
    fig, ax = plt.subplots()
    try:
        _draw_matrix(ax, cm, ["a", "b"])
        at = {(round(t.get_position()[0], 2), round(t.get_position()[1], 2)): t.get_text()
              for t in ax.texts}  # fmt: skip
        assert [tl.get_text() for tl in ax.get_xticklabels()] == ["a", "b", "recall"]
        assert [tl.get_text() for tl in ax.get_yticklabels()] == ["a", "b", "precision"]
        assert at[(2.5, 0.38)] == "80.0%" and at[(2.5, 1.38)] == "80.0%"  # right column
        assert at[(0.5, 2.38)] == "88.9%" and at[(1.5, 2.38)] == "66.7%"  # bottom row
        assert at[(2.5, 2.38)] == "80.0%"  # accuracy 12 / 15
        assert at[(1.5, 0.42)] == "2" and at[(1.5, 0.72)] == "13.3%"  # count, share of total
    finally:
        plt.close(fig)
