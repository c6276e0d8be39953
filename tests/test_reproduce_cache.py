"""``fdi reproduce`` on a computed folder: the closed-loop cache, kept figures, progress lines."""

from __future__ import annotations

import json
import sys
import types
from pathlib import Path
from typing import Any

import pytest

from fdi.bench import report
from fdi.bench import reproduce as rep


@pytest.fixture
def fake_study(monkeypatch: pytest.MonkeyPatch) -> list[dict[str, Any]]:
    """Replace the closed-loop computation by a stub that records its calls."""
    calls: list[dict[str, Any]] = []

    def study(config: dict[str, Any]) -> dict[str, Any]:
        calls.append(config)
        return {"summary_by_diagnoser": {"model-based": "actuator -50 % (-60 %)"}}

    monkeypatch.setattr(rep, "_closed_loop_study", study)
    return calls


def test_closed_loop_study_is_cached_by_its_configuration(
    tmp_path: Path, fake_study: list[dict[str, Any]]
) -> None:
    p = rep.run_reconfiguration(tmp_path, quick=True)
    assert p == tmp_path / "reconfiguration.json" and len(fake_study) == 1
    data = json.loads(p.read_text(encoding="utf-8"))
    key = rep.config_key(rep.closed_loop_config(quick=True))
    assert data["key"] == key and data["config"]["quick"] is True
    cached = rep.closed_loop_cache_path(tmp_path, quick=True)
    assert cached.name == f"closed-loop-{key}.json" and cached.is_file()
    # a rerun of the same configuration computes nothing, even without the output file
    p.unlink()
    rep.run_reconfiguration(tmp_path, quick=True)
    assert len(fake_study) == 1 and json.loads(p.read_text(encoding="utf-8"))["key"] == key
    # another configuration has another key and is computed
    assert rep.config_key(rep.closed_loop_config(quick=False)) != key
    rep.run_reconfiguration(tmp_path, quick=False)
    assert len(fake_study) == 2
    # a corrupt cache file counts as missing; cache=False always computes
    cached.write_text("{", encoding="utf-8")
    rep.run_reconfiguration(tmp_path, quick=True)
    rep.run_reconfiguration(tmp_path, quick=True, cache=False)
    assert len(fake_study) == 4
    assert not list((tmp_path / "cache").glob("*.tmp*"))


def test_config_key_hashes_the_configuration_and_the_version(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    a = rep.config_key({"x": 1})
    assert a == rep.config_key({"x": 1}) != rep.config_key({"x": 2}) and len(a) == 24
    monkeypatch.setattr(rep, "__version__", "999")
    assert rep.config_key({"x": 1}) != a


def _study_file(out: Path) -> None:
    data = {
        "iae_change_by_diagnoser": {
            "model-based": {"actuator": {"iae": -0.67, "iae_excess": -0.86}},
            "svm": {"actuator": {"iae": 0.05, "iae_excess": float("nan")}},
        },
        "diagnosers": {
            "model-based": {"label": rep.LOOP_MODEL_BASED[0], "method": None},
            "svm": {"label": "svm", "method": "svm", "family": "learned"},
        },
    }
    (out / "reconfiguration.json").write_text(json.dumps(data), encoding="utf-8")


def test_table3_gets_the_loop_numbers_only_where_the_diagnoser_ran(tmp_path: Path) -> None:
    from fdi.bench.tables import table3

    _study_file(tmp_path)
    rows = []
    for label, method, fam in (
        ("UIO + mean", "uio-mean", "model-based"),
        ("Observer bank", "observer-bank", "model-based"),
        ("SVM", "svm", "learned"),
        ("kNN", "knn", "learned"),
    ):
        rows.append(
            dict(
                key=method,
                study="table3",
                method=method,
                label=label,
                family=fam,
                preset="paper",
                condition="nominal",
                snr_db="30",
                snr_db_resolved=30.0,
                seed=0,
                metric="accuracy",
                value=0.8,
            )
        )
    loop = report._reconfiguration_cells(tmp_path, rows)
    t = table3(rows, reconfiguration=loop)
    col = t.header.index("Control reconfiguration")
    by = {r[0]: r[col] for r in t.rows}
    assert by["UIO + mean"] == by["Observer bank"] == by["kNN"] == "–"
    assert by["SVM"] == "actuator +5 % (n/a)"
    assert by[rep.LOOP_MODEL_BASED[0]] == "actuator -67 % (-86 %)"
    assert rep.LOOP_MODEL_BASED[1] in t.caption and "SVM" in t.caption


def test_criteria_table_reports_changes_new_minus_baseline() -> None:
    crit = {
        1: {
            "diagnoser": "model-based",
            "cut": 0.67,
            "ratio_oracle": 1.2,
            "cut_excess": 1.03,
            "ratio_oracle_excess": 1.5,
        }
    }
    t = rep._criteria_table(crit, {1: "actuator"})
    assert t.header[2] == "fault's IAE change" and t.header[4] == "whole IAE change"
    assert t.rows[0][2] == "-103 %" and t.rows[0][4] == "-67 %"
    assert t.rows[0][6] == "yes"  # the fault's own IAE: -103 % meets the -80 % target
    assert t.rows[0][7] == "-" and t.rows[0][8] == "none"  # no t_resp, no worse diagnoser
    crit[1]["cut_excess"] = float("nan")
    crit[1]["t_resp"] = {"model-based": 0.002}
    crit[1]["worse_than_none"] = ["svm"]
    row = rep._criteria_table(crit, {1: "actuator"}).rows[0]
    assert row[2] == "undefined" and row[6] == "undefined" and row[7] == "2.0" and row[8] == "svm"
    assert "negative = better" in t.caption and "new − baseline" in t.caption


def _results_folder(path: Path) -> Path:
    path.mkdir()
    (path / "results.csv").write_text("a\n1\n", encoding="utf-8")
    (path / "artefacts.json").write_text("{}", encoding="utf-8")
    (path / "manifest.json").write_text('{"wall_time_s": 1}', encoding="utf-8")
    return path


@pytest.fixture
def fake_figures(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """An ``fdi.figures`` entry point drawing two figures, ``a`` and ``b``, into files."""
    drawn: list[str] = []
    pkg = types.ModuleType("fake_figures_pkg")

    def make_all(res: Path, dest: Path, progress: Any = None) -> list[Path]:
        out = []
        for i, stem in enumerate(("a", "b"), 1):
            if progress is not None:
                progress(i, 2, stem)
            drawn.append(stem)
            p = Path(dest) / f"{stem}.png"
            p.write_bytes(b"png " + stem.encode())
            out.append(p)
        return out

    make_all.__module__ = pkg.__name__
    pkg.make_all = make_all  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, pkg.__name__, pkg)

    class EntryPoint:
        name = "fake"

        def load(self) -> Any:
            return make_all

    monkeypatch.setattr(rep, "entry_points", lambda group: [EntryPoint()])
    return drawn


def test_figures_with_unchanged_inputs_are_kept(tmp_path: Path, fake_figures: list[str]) -> None:
    res = _results_folder(tmp_path / "res")
    lines: list[str] = []
    first = rep.make_figures(res, progress=lines.append, reuse=True)
    assert [p.name for p in first] == ["a.png", "b.png"] and fake_figures == ["a", "b"]
    assert lines == ["figures fake…", "figures 1/2 a", "figures 2/2 b"]
    # same inputs (the manifest does not count): kept, not redrawn
    (res / "manifest.json").write_text('{"wall_time_s": 2}', encoding="utf-8")
    lines.clear()
    assert rep.make_figures(res, progress=lines.append, reuse=True) == first
    assert fake_figures == ["a", "b"]
    assert lines == ["figures fake: inputs unchanged, 2 files kept"]
    # a changed input, a missing output file, or no reuse: redrawn
    (res / "results.csv").write_text("a\n2\n", encoding="utf-8")
    rep.make_figures(res, reuse=True)
    assert len(fake_figures) == 4
    (res / "figures" / "b.png").unlink()
    rep.make_figures(res, reuse=True)
    assert len(fake_figures) == 6
    rep.make_figures(res)
    assert len(fake_figures) == 8


def test_reproduce_prints_a_line_per_phase(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    fake_study: list[dict[str, Any]],
) -> None:
    from fdi.bench import runner

    suites = tmp_path / "suites"
    suites.mkdir()
    for study in rep.STUDIES:
        (suites / f"{study}.toml").write_text(
            f'[suite]\nname = "{study}"\nstudy = "{study}"\n[data]\npresets = ["paper-small"]\n'
            'seeds = [0]\n[[methods]]\nname = "rule-threshold"\n',
            encoding="utf-8",
        )
    result = {"metrics": {"accuracy": 1.0}, "artefacts": {}}

    def run_jobs(jobs: Any, out: Any, **kw: Any) -> tuple[list[dict[str, Any]], dict[str, Any]]:
        res = [{**result, "key": j.key, "job": {}} for j in jobs]
        return res, {"computed": 0, "cached": len(res), "wall_time_s": 0.0}

    monkeypatch.setattr(rep, "run_jobs", run_jobs)
    monkeypatch.setattr(runner, "run_jobs", run_jobs)
    monkeypatch.setattr(rep, "write_examples", lambda out: out / "examples.json")
    monkeypatch.setattr(rep, "write_results", lambda out, results, manifest_data: None)
    monkeypatch.setattr(rep, "read_tidy", lambda out: [])
    monkeypatch.setattr(rep, "write_tables", lambda out, rows, extra: _tables())

    def make_figures(out: Path, progress: Any, reuse: bool) -> list[Path]:
        assert reuse
        progress("figures 1/1 x")
        return []

    monkeypatch.setattr(rep, "make_figures", make_figures)
    rep.reproduce(tmp_path / "out", suites_dir=suites, progress=True)
    err = [ln.split(" [")[0] for ln in capsys.readouterr().err.splitlines()]
    assert err == [
        "reproduce: grid: 1 jobs, all from the cache",
        "reproduce: example records…",
        "reproduce: closed-loop study…",
        "reproduce: results files…",
        "reproduce: tables…",
        "reproduce: figures 1/1 x",
        "reproduce: report",
    ]
    rep.reproduce(tmp_path / "out", suites_dir=suites, progress=True)
    assert "reproduce: closed-loop study: from the cache" in capsys.readouterr().err
    rep.reproduce(tmp_path / "quiet", suites_dir=suites, progress=False)
    assert capsys.readouterr().err == ""


def _tables() -> dict[str, Any]:
    from fdi.bench.tables import Table

    names = (
        "table3",
        "table4",
        "snr_accuracy",
        "snr_delay",
        "snr_far",
        "learning_curve",
        "robustness",
        "extended",
    )
    return {n: Table(n, ["a"], [["1"]], n) for n in names}


def test_example_records_are_kept_when_their_key_matches(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls: list[str] = []

    def example_records(preset: str, *, seed: int = 0) -> dict[int, Any]:
        calls.append(preset)
        return {}

    monkeypatch.setattr(rep, "example_records", example_records)
    p = rep.write_examples(tmp_path)
    assert json.loads(p.read_text(encoding="utf-8"))["key"] and calls == ["paper"]
    rep.write_examples(tmp_path)
    assert calls == ["paper"]
    rep.write_examples(tmp_path, seed=1)
    assert calls == ["paper", "paper"]


def test_the_closed_loop_key_follows_the_rule_bank_and_policy_defaults(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    key = rep.config_key(rep.closed_loop_config(quick=True))
    monkeypatch.setattr(rep, "DEFAULT_ACT_WITHIN", {1: 0.05})
    assert rep.config_key(rep.closed_loop_config(quick=True)) != key
    monkeypatch.undo()
    monkeypatch.setattr(rep, "ONSET_DELAYS", (16,))
    assert rep.config_key(rep.closed_loop_config(quick=True)) != key
    monkeypatch.undo()

    def bank(motor, fs, healthy, *, virtual_sensor_persist=3):  # another default
        raise AssertionError("not called")

    monkeypatch.setattr(rep, "motor_diagnoser", bank)
    assert rep.config_key(rep.closed_loop_config(quick=True)) != key
    monkeypatch.undo()
    assert rep.config_key(rep.closed_loop_config(quick=True)) == key
