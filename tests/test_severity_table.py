"""The severity sweep: preset names, the detection-limit interpolation, tables, figure, report."""

from __future__ import annotations

import csv
import json
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from fdi.bench.jobs import _interval_metrics, encode_index
from fdi.bench.report import _report, write_tables
from fdi.bench.results import COLUMNS, read_tidy, read_windows
from fdi.bench.tables import (
    REFERENCE_LABEL,
    detection_limit,
    detection_limit_table,
    severity_multiple,
    severity_table,
)
from fdi.exceptions import ParameterError
from fdi.metrics import detection_probability

MULTIPLES = (0.3, 1.0, 3.0, 10.0, 30.0, 100.0)


# ------------------------------------------------------------------ names
@pytest.mark.parametrize(
    ("name", "m"), [("severity-0.3", 0.3), ("severity-1", 1.0), ("severity-100", 100.0)]
)
def test_severity_multiple_parses(name: str, m: float) -> None:
    assert severity_multiple(name) == m


BAD_NAMES = ["paper", "severity-", "severity-abc", "severity--1", "severity-0", "severity-inf"]


@pytest.mark.parametrize("name", [*BAD_NAMES, "severity- 3", "Severity-3"])
def test_severity_multiple_rejects_other_names(name: str) -> None:
    with pytest.raises(
        ParameterError,
        match=rf"preset '{name}' is not a severity preset; expected 'severity-<m>' with m a "
        r"positive number",
    ):
        severity_multiple(name)


# ------------------------------------------------------------------ interpolation
def test_detection_limit_interpolates_log_linearly() -> None:
    # recall 0.3 at 1x, 0.7 at 3x: halfway in log -> sqrt(3)
    rec = [0.1, 0.3, 0.7, 0.9, 1.0, 1.0]
    assert detection_limit(MULTIPLES, rec) == pytest.approx(math.sqrt(3.0), rel=1e-12)
    # order of the points does not matter; NaN points are left out
    assert detection_limit(MULTIPLES[::-1], rec[::-1]) == pytest.approx(math.sqrt(3.0))
    rec_nan = [0.1, 0.3, math.nan, 0.9, 1.0, 1.0]  # 0.3 at 1x, 0.9 at 10x: 10**(1/3)
    assert detection_limit(MULTIPLES, rec_nan) == pytest.approx(10 ** (1 / 3))
    assert detection_limit(MULTIPLES, [0.5] * 6) == 0.0  # below the range
    assert detection_limit(MULTIPLES, [0.1] * 6) == math.inf  # never reached
    assert math.isnan(detection_limit(MULTIPLES, [math.nan] * 6))
    # exactly at a measured point: that multiple
    assert detection_limit(MULTIPLES, [0.0, 0.5, 1, 1, 1, 1]) == 1.0
    # the first upward crossing counts
    assert detection_limit(MULTIPLES, [0, 0.6, 0.2, 1, 1, 1]) == pytest.approx(
        math.exp(math.log(0.3) + 0.5 / 0.6 * (math.log(1.0) - math.log(0.3)))
    )
    # the reference's own curve crosses at the limit
    assert detection_limit(MULTIPLES, detection_probability(np.array(MULTIPLES))) == 1.0
    with pytest.raises(ParameterError, match="one length"):
        detection_limit([1.0, 2.0], [0.5])
    with pytest.raises(ParameterError, match="multiples must be positive and finite"):
        detection_limit([0.0, 2.0], [0.1, 0.6])
    with pytest.raises(ParameterError, match=r"level must be in \(0, 1\]; found 0"):
        detection_limit([1.0, 2.0], [0.1, 0.6], level=0)


# ------------------------------------------------------------------ synthetic sweep
# (label, recall of fault class 1 at each multiple, of class 2)
METHODS = {
    "Sharp": ([0.1, 0.3, 0.7, 0.9, 1.0, 1.0], [0.0, 0.0, 0.0, 0.0, 0.2, 0.4]),
    "Blunt": ([0.6, 0.8, 1.0, 1.0, 1.0, 1.0], [0.1, 0.5, 0.9, 1.0, 1.0, 1.0]),
}
N_REC = 10  # per class and seed; 10 windows per record


def _row(key: str, label: str, m: float, seed: int, metric: str, value: float) -> dict[str, Any]:
    return {
        "key": key,
        "suite": "severity",
        "study": "severity",
        "method": label.lower(),
        "label": label,
        "family": "learned",
        "preset": f"severity-{m:g}",
        "condition": "nominal",
        "snr_db": "30.0",
        "snr_db_resolved": 30.0,
        "seed": seed,
        "train_records": "all",
        "metric": metric,
        "value": value,
    }


def _sweep() -> tuple[list[dict[str, Any]], dict[str, dict[str, Any]]]:
    """Rows and windows: fault windows at index m; class recall as in METHODS."""
    rows: list[dict[str, Any]] = []
    windows: dict[str, dict[str, Any]] = {}
    for seed in (0, 1):
        y = np.repeat(np.repeat([0, 1, 2], N_REC), 10)
        rec = np.repeat(np.arange(3 * N_REC), 10)
        for j, m in enumerate(MULTIPLES):
            index = np.where(y == 0, 0.0, m)
            for label, (r1, r2) in METHODS.items():
                pred = y.copy()
                for c, r in ((1, r1[j]), (2, r2[j])):
                    idx = np.flatnonzero(y == c)
                    pred[idx[round(r * idx.size) :]] = 0  # the rest called healthy
                key = f"{label}-{m:g}-{seed}"
                met = _interval_metrics(y, pred, index, rec, seed)
                for c in range(3):
                    met[f"recall_class{c}"] = float(np.mean(pred[y == c] == c))
                rows += [_row(key, label, m, seed, k, v) for k, v in sorted(met.items())]
                windows[key] = {"record": rec, "y": y, "pred": pred, "detectability": index}
    return rows, windows


def test_severity_table_from_windows_and_from_rows() -> None:
    rows, windows = _sweep()
    t = severity_table(rows, windows=windows)
    assert t.header == ["Method", "Quantity"] + [f"{m:g}×" for m in MULTIPLES]
    assert [r[:2] for r in t.rows] == [
        ["Sharp", "accuracy"],
        ["Sharp", "missed (fault → healthy)"],
        ["Blunt", "accuracy"],
        ["Blunt", "missed (fault → healthy)"],
        [REFERENCE_LABEL, "accuracy"],
        [REFERENCE_LABEL, "missed (fault → healthy)"],
    ]
    # Sharp at 1x: recall 0.3 and 0.0 on the two fault classes, healthy all right
    est, lo, hi = (float(x.strip("[],")) for x in t.rows[0][3].split())
    assert est == pytest.approx((1 + 0.3 + 0.0) / 3, abs=5e-3) and lo <= est <= hi
    assert t.rows[1][3].startswith(f"{1 - 0.15:.2f} [")
    # the reference at 1x: P_D = 1/2 on every fault window
    assert t.rows[4][3].startswith(f"{(0.999 + 0.5 + 0.5) / 3:.2f} [")
    assert t.rows[5][3] == "0.50 [0.50, 0.50]"  # the same for every record: no spread
    t_rows = severity_table(rows)  # from the interval columns alone
    assert [r[:2] for r in t_rows.rows] == [r[:2] for r in t.rows]
    assert t_rows.rows[0][3].split()[0] == t.rows[0][3].split()[0]
    assert "severity-<m>" in t.caption and "30 dB" in t.caption


def test_detection_limit_table_gives_the_known_crossings() -> None:
    rows, windows = _sweep()
    for w in (windows, None):
        t = detection_limit_table(rows, windows=w)
        assert t.header == ["Method", "actuator", "sensor"]
        by = {r[0]: r[1:] for r in t.rows}
        assert by["Sharp"] == [f"{math.sqrt(3):.2g}", "> 100"]
        assert by["Blunt"] == ["< 0.3", "1"]  # class 2 reaches 0.5 exactly at 1x
        assert by[REFERENCE_LABEL] == ["1", "1"]  # by construction: a check


def _folder(path: Path, rows: list[dict[str, Any]], windows: dict[str, Any]) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    with (path / "results.csv").open("w", encoding="utf-8", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(COLUMNS), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    arte = {
        k: {
            "job": {"study": "severity"},
            "artefacts": {
                "windows": {
                    "record": v["record"].tolist(),
                    "y": v["y"].tolist(),
                    "pred": v["pred"].tolist(),
                    "detectability": encode_index(v["detectability"]),
                }
            },
        }
        for k, v in windows.items()
    }
    (path / "artefacts.json").write_text(json.dumps(arte, allow_nan=False), encoding="utf-8")
    return path


def test_severity_figure_and_report_section(tmp_path: Path) -> None:
    from paper_figures import severity

    rows, windows = _sweep()
    res = _folder(tmp_path / "res", rows, windows)
    win = read_windows(res)
    assert set(win) == set(windows)
    paths = severity.make(res, res / "figures")
    assert [p.name for p in paths] == ["severity.png", "severity.pdf"]
    assert paths[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and paths[0].stat().st_size > 20_000
    assert paths[1].read_bytes().startswith(b"%PDF-")
    # curve helper: the reference's accuracy at 1x from the windows
    folder = severity.ResultsFolder(res)
    runs = folder.runs("severity", with_artefacts=True)
    x, v = severity.severity_curve(
        severity._one_per_dataset(runs), "reference_accuracy", severity._windows(runs)
    )
    assert x.tolist() == list(MULTIPLES)
    assert v[1, 0] == pytest.approx((0.999 + 1.0) / 3)
    # the tables and the report section
    tables = write_tables(res, read_tidy(res))
    assert {"severity", "detection_limit"} <= set(tables)
    assert (res / "tables" / "detection_limit.md").is_file()
    man = {
        "machine": {"platform": "p", "cpu_count": 2, "python": "3"},
        "jobs": {"computed": 0, "cached": 0},
        "wall_time_s": 0.0,
    }
    text = _report(res, tables, paths, man, quick=True)
    assert "## Severity sweep" in text and "### Detection limit per fault class" in text
    assert "![Accuracy and missed fraction vs severity" in text
    assert text.index("## Extended preset") < text.index("## Severity sweep")


def test_no_severity_study_no_section_no_figure(tmp_path: Path) -> None:
    from paper_figures import severity

    rows = [dict(r, study="table3", preset="paper") for r in _sweep()[0][:50]]
    res = _folder(tmp_path / "res", rows, {})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert severity.make(res, tmp_path / "figs") == []
    tables = write_tables(res, read_tidy(res))
    assert "severity" not in tables and "detection_limit" not in tables
    man = {
        "machine": {"platform": "p", "cpu_count": 2, "python": "3"},
        "jobs": {"computed": 0, "cached": 0},
        "wall_time_s": 0.0,
    }
    assert "Severity sweep" not in _report(res, tables, [], man, quick=True)
    bad = [dict(r, preset="strong-3") for r in _sweep()[0][:5]]
    with pytest.raises(ParameterError, match="'strong-3' is not a severity preset"):
        severity_table(bad)
