"""Report figures: class names on every class axis, the diagnoser named with its plot."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from fdi.faults import CLASS_NAMES


def _series(classes: dict[str, int]) -> dict[str, Any]:
    t = [0.0, 0.1, 0.2, 0.3]
    return {
        name: {
            "t": t,
            "reference": [1.0] * 4,
            "speed_none": [1.0, 0.9, 0.8, 0.7],
            "speed_reconf": [1.0, 0.95, 0.98, 1.0],
            "u_none": [0.1] * 4,
            "u_reconf": [0.2] * 4,
            "diagnosis": [0, 0, c, c],
            "onset": 0.1,
        }
        for name, c in classes.items()
    }


@pytest.fixture
def drawn(monkeypatch: pytest.MonkeyPatch) -> dict[str, Any]:
    """Capture the reconfiguration figure's tick labels and title as it is saved."""
    from paper_figures import reconfiguration

    seen: dict[str, Any] = {}

    def save(fig: Any, out_dir: Path, stem: str) -> list[Path]:
        axes = fig.axes
        n = len(axes) // 3
        seen["diagnosis"] = [[t.get_text() for t in ax.get_yticklabels()] for ax in axes[-n:]]
        seen["title"] = fig._suptitle.get_text()
        return [Path(out_dir) / f"{stem}.png"]

    monkeypatch.setattr(reconfiguration, "save_figure", save)
    return seen


def test_reconfiguration_figure_names_every_class_and_the_diagnoser(
    tmp_path: Path, drawn: dict[str, Any]
) -> None:
    from paper_figures import reconfiguration

    res = tmp_path / "res"
    res.mkdir()
    # examples.json of the four-class paper preset: the loop's classes 4 and 5 lie beyond it
    (res / "examples.json").write_text(
        json.dumps({"records": {}, "class_names": list(CLASS_NAMES[:4])}), encoding="utf-8"
    )
    data = {
        "timeseries": _series({"electrical": 4, "software": 5}),
        "timeseries_diagnoser": "model-based",
        "timeseries_diagnoser_label": "Online residual bank",
    }
    (res / "reconfiguration.json").write_text(json.dumps(data), encoding="utf-8")
    reconfiguration.make(res, tmp_path / "figs")
    assert drawn["diagnosis"] == [["healthy", "electrical"], ["healthy", "software"]]
    assert "diagnoser: Online residual bank (model-based)" in drawn["title"]


def test_reconfiguration_figure_without_names_in_its_file(
    tmp_path: Path, drawn: dict[str, Any]
) -> None:
    from paper_figures import reconfiguration

    (tmp_path / "reconfiguration.json").write_text(
        json.dumps({"timeseries": _series({"sensor": 2})}), encoding="utf-8"
    )
    reconfiguration.make(tmp_path, tmp_path / "figs")
    assert drawn["diagnosis"] == [["healthy", "sensor"]]
    assert "diagnoser: not recorded" in drawn["title"]
    assert reconfiguration.class_names({"class_names": ["h", "a"]}) == [
        "h",
        "a",
        *CLASS_NAMES[2:],
    ]


def test_report_caption_names_the_diagnoser_of_the_figure(tmp_path: Path) -> None:
    from fdi.bench.report import _series_diagnoser

    assert _series_diagnoser(tmp_path) == "not recorded"
    (tmp_path / "reconfiguration.json").write_text(
        json.dumps({"timeseries_diagnoser": "model-based"}), encoding="utf-8"
    )
    assert _series_diagnoser(tmp_path) == "model-based"


@pytest.mark.parametrize(
    "module", ["fig07_signals", "fig09_roc", "fig10_confusion", "fig12_timeline"]
)
def test_class_axes_fall_back_to_the_package_class_names(module: str) -> None:
    import importlib

    mod = importlib.import_module(f"paper_figures.{module}")
    assert [mod._class_name(c) for c in range(len(CLASS_NAMES))] == list(CLASS_NAMES)
    assert mod._class_name(len(CLASS_NAMES)) == f"class {len(CLASS_NAMES)}"
