"""Figures refuse a malformed results.csv and a results folder that gives no figure."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from fdi.bench.results import COLUMNS, read_tidy
from fdi.exceptions import ParameterError
from paper_figures import make_all


def _row(**kw: object) -> dict[str, object]:
    base: dict[str, object] = {
        "key": "k1",
        "suite": "mine",
        "study": "mine",
        "method": "svm",
        "label": "SVM",
        "family": "learned",
        "preset": "limit",
        "condition": "nominal",
        "snr_db": "30.0",
        "snr_db_resolved": 30.0,
        "seed": 0,
        "train_records": "all",
        "metric": "accuracy",
        "value": 0.9,
    }
    base.update(kw)
    return base


def _write(path: Path, rows: list[dict[str, object]]) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    f = path / "results.csv"
    with f.open("w", encoding="utf-8", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(COLUMNS), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    return f


def test_read_tidy_round_trip(tmp_path: Path) -> None:
    _write(tmp_path, [_row(), _row(metric="f1", value="nan", snr_db_resolved="")])
    rows = read_tidy(tmp_path)
    assert rows[0]["value"] == 0.9 and rows[0]["seed"] == 0
    assert rows[1]["snr_db_resolved"] is None


def test_row_with_fewer_fields_names_file_and_line(tmp_path: Path) -> None:
    f = _write(tmp_path, [_row(), _row(metric="f1")])
    lines = f.read_text(encoding="utf-8").splitlines()
    lines[2] = ",".join(lines[2].split(",")[:5])
    f.write_text("\n".join(lines) + "\n", encoding="utf-8")
    with pytest.raises(
        ParameterError,
        match=r"'.*results\.csv' line 3: expected 14 fields as in the header; found 5",
    ):
        read_tidy(f)


def test_truncated_file_without_final_line_break(tmp_path: Path) -> None:
    f = _write(tmp_path, [_row(), _row(metric="f1", value=0.875)])
    text = f.read_text(encoding="utf-8")
    f.write_text(text[:-3], encoding="utf-8")  # cut inside the last value
    with pytest.raises(
        ParameterError, match=r"'.*results\.csv' line 3: the last row has no line break"
    ):
        read_tidy(f)


def test_header_missing_columns(tmp_path: Path) -> None:
    f = tmp_path / "results.csv"
    f.write_text("key,suite,metric,value\nk,s,accuracy,1.0\n", encoding="utf-8")
    with pytest.raises(
        ParameterError,
        match=r"'.*results\.csv' line 1: the header lacks column\(s\) study, method",
    ):
        read_tidy(f)


@pytest.mark.parametrize(
    ("row", "match"),
    [
        (_row(value="high"), r"line 2: column 'value' must be a number; found 'high'"),
        (_row(seed="x"), r"line 2: column 'seed' must be an integer; found 'x'"),
        (_row(snr_db_resolved="loud"), r"line 2: column 'snr_db_resolved' must be a number"),
    ],
)
def test_bad_cells_name_line_and_column(
    tmp_path: Path, row: dict[str, object], match: str
) -> None:
    f = _write(tmp_path, [row])
    with pytest.raises(ParameterError, match=match):
        read_tidy(f)


def test_empty_and_missing_files(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match=r"results file '.*results\.csv' does not exist"):
        read_tidy(tmp_path)
    (tmp_path / "results.csv").write_text("", encoding="utf-8")
    with pytest.raises(ParameterError, match=r"'.*results\.csv' is empty; expected a header"):
        read_tidy(tmp_path)


def test_make_all_refuses_a_truncated_results_csv(tmp_path: Path) -> None:
    f = _write(tmp_path / "res", [_row(), _row(metric="f1")])
    f.write_text(f.read_text(encoding="utf-8")[:-10], encoding="utf-8")
    with pytest.raises(ParameterError, match=r"'.*results\.csv' line 3: the last row"):
        make_all(tmp_path / "res", tmp_path / "out")


def test_make_all_on_a_custom_suite_folder_raises_naming_each_need(tmp_path: Path) -> None:
    res = tmp_path / "res"
    _write(res, [_row(), _row(seed=1, key="k2")])
    with pytest.raises(ParameterError) as info:
        make_all(res, tmp_path / "out")
    msg = str(info.value)
    assert msg.startswith(f"no figure could be drawn from the results folder {str(res)!r}")
    assert "fig07_signals: examples.json not found" in msg
    assert "fig11_metrics: no accuracy/precision/recall/F1 for study 'table3'" in msg
    assert "learning_curve: results.csv has no accuracy and train_records of study" in msg
    assert "snr_sweep: results.csv has no runs of study 'snr'" in msg


def test_make_all_on_an_empty_folder_raises(tmp_path: Path) -> None:
    (tmp_path / "res").mkdir()
    with pytest.raises(
        ParameterError, match=r"no figure could be drawn .*fig09_roc: results.csv not found"
    ):
        make_all(tmp_path / "res", tmp_path / "out")


def test_make_all_reports_progress_before_each_figure(tmp_path: Path) -> None:
    from paper_figures import FIGURES

    (tmp_path / "res").mkdir()
    seen: list[tuple[int, int, str]] = []
    with pytest.raises(ParameterError, match="no figure could be drawn"):
        make_all(tmp_path / "res", tmp_path / "out", progress=lambda *a: seen.append(a))
    assert seen == [(i, len(FIGURES), name) for i, name in enumerate(FIGURES, 1)]
