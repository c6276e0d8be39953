"""The report of ``fdi reproduce``: its tables and REPORT.md, written from the results files.

Everything here reads a results folder and writes text into it; nothing runs
a study.  :func:`write_tables` writes every table under ``<out>/tables`` from
the tidy rows of ``results.csv`` and the per-window outcomes of
``artefacts.json``; the report's prose, the closed-loop cells of Table 3, the
reconfiguration criteria table and the performance section are formed from
the JSON files the studies left in the folder.  :mod:`fdi.bench.reproduce`
runs the studies and calls these.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from fdi.bench.results import read_windows
from fdi.bench.tables import (
    LoopColumn,
    Table,
    Windows,
    detection_limit_table,
    extended_table,
    learning_table,
    robustness_table,
    severity_table,
    snr_table,
    table3,
    table4,
)
from fdi.data.record import atomic_write
from fdi.faults import CLASS_NAMES

__all__ = ["LOOP_MODEL_BASED", "write_tables"]


def write_tables(
    out: Path,
    rows: list[dict[str, Any]],
    extra: dict[str, Table] | None = None,
    *,
    windows: Windows | None = None,
) -> dict[str, Table]:
    """Write every table of the report as Markdown and CSV under ``out/tables``.

    Parameters
    ----------
    out : Path
        The results folder.
    rows : list of dict
        Its tidy rows (:func:`fdi.bench.results.read_tidy`).
    extra : dict, optional
        Further tables by name (other studies' JSON tables).
    windows : mapping, optional
        Per-window outcomes by job key for the accuracies' intervals; read
        from ``out`` (:func:`fdi.bench.results.read_windows`) when not given.
        The ``severity`` and ``detection_limit`` tables are added only when
        the rows hold a ``severity`` study.
    """
    w = read_windows(out) if windows is None else windows
    tables = {
        "table3": table3(rows, reconfiguration=_reconfiguration_cells(out, rows), windows=w),
        "table4": table4(rows, windows=w),
        "snr_accuracy": snr_table(rows, metric="accuracy", windows=w),
        "snr_delay": snr_table(rows, metric="delay_median_s"),
        "snr_far": snr_table(rows, metric="false_alarm_rate"),
        "learning_curve": learning_table(rows, windows=w),
        "robustness": robustness_table(rows, windows=w),
        "extended": extended_table(rows, windows=w),
    }
    if any(r["study"] == "severity" for r in rows):
        tables["severity"] = severity_table(rows, windows=w)
        tables["detection_limit"] = detection_limit_table(rows, windows=w)
    tables.update(extra or {})
    tdir = out / "tables"
    tdir.mkdir(parents=True, exist_ok=True)
    for name, t in tables.items():
        for suffix, text in ((".md", t.markdown()), (".csv", t.csv())):
            _write_text(tdir / f"{name}{suffix}", text)
    return tables


def _write_text(path: Path, text: str) -> Path:
    def write(tmp: Path) -> None:
        tmp.write_text(text, encoding="utf-8")

    return atomic_write(path, write)


def _change_pct(v: dict[str, Any], key: str) -> str:
    """``v[key]`` (a relative change, new − baseline) as a signed percentage."""
    x = float(v.get(key, math.nan))
    return "n/a" if not math.isfinite(x) else f"{100 * x:+.0f} %"


def _iae_changes(cr: dict[int, dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Per class name: the relative change of the IAE and of its excess, new − baseline."""
    return {
        CLASS_NAMES[c]: {
            "iae": -float(v.get("cut", math.nan)),
            "iae_excess": -float(v.get("cut_excess", math.nan)),
        }
        for c, v in cr.items()
        if "cut" in v
    }


def _change_cell(changes: dict[str, dict[str, float]]) -> str:
    """Table 3's cell: ``actuator -67 % (-86 %), ...`` (whole IAE, in brackets its excess)."""
    return ", ".join(
        f"{name} {_change_pct(v, 'iae')} ({_change_pct(v, 'iae_excess')})"
        for name, v in changes.items()
    )


def _reconfiguration_cells(out: Path, rows: list[dict[str, Any]]) -> LoopColumn:
    """Table 3's reconfiguration column from ``out/reconfiguration.json`` if present.

    The closed loop runs the online model-based residual bank
    (:func:`fdi.reconfiguration.response.calibrate_motor_diagnoser`), which
    is no method of Table 3 and gets a row of its own, and the learned
    methods of :data:`fdi.bench.closed_loop.DEFAULT_LEARNED` (window
    classifiers trained on closed-loop records, in a
    :class:`~fdi.reconfiguration.WindowDiagnoser`), whose numbers go into
    the rows of their methods; every other row shows ``–``.
    """
    p = out / "reconfiguration.json"
    if not p.is_file():
        return LoopColumn()
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return LoopColumn()
    if not isinstance(data, dict):
        return LoopColumn()
    changes = data.get("iae_change_by_diagnoser")
    if isinstance(changes, dict):
        by = {str(k): _change_cell(v) for k, v in changes.items() if isinstance(v, dict)}
    else:  # a file without the numbers: its cells as written
        raw = data.get("summary_by_diagnoser", {})
        by = {str(k): str(v) for k, v in raw.items()} if isinstance(raw, dict) else {}
    info = data.get("diagnosers", {})
    info = info if isinstance(info, dict) else {}
    cells: dict[str, str] = {}
    learned: list[str] = []
    words: list[str] = []
    extra: list[tuple[str, str, str]] = []
    for name, cell in by.items():
        got = info.get(name)
        meta: dict[str, Any] = got if isinstance(got, dict) else {}
        method = meta.get("method", None if name == "model-based" else name)
        labels = [str(r["label"]) for r in rows if method is not None and r["method"] == method]
        labels = list(dict.fromkeys(labels))
        if labels:
            cells.update(dict.fromkeys(labels, cell))
            learned += labels
        else:
            fallback = LOOP_MODEL_BASED[0] if name == "model-based" else name
            label = str(meta.get("label") or fallback)
            extra.append((label, str(meta.get("family", "model-based")), cell))
            words.append(f"{label}: {LOOP_MODEL_BASED[1]}" if name == "model-based" else label)
    if learned:
        words.append(
            f"{', '.join(learned)}: window classifiers of those methods trained on closed-loop "
            "runs (not the models of the other columns)"
        )
    what = (
        "the change in the closed speed loop's IAE that reconfiguration brings per fault "
        "class, (IAE(reconfigure) − IAE(none)) / IAE(none), and in brackets the same for the "
        "fault's own IAE (the excess over the paired fault-free run); new − baseline, "
        "negative = better"
    )
    return LoopColumn(cells=cells, extra=extra, diagnosers="; ".join(words), what=what)


def _criteria_table(crit: dict[int, dict[str, Any]], names: dict[int, str]) -> Table:
    """Return the acceptance numbers per class (:func:`~fdi.reconfiguration.criteria`)."""

    def f(x: Any, pct: bool = False) -> str:
        x = float(x) if x is not None else math.nan
        if not math.isfinite(x):
            return "undefined"
        return f"{100 * x:+.0f} %" if pct else f"{x:.2f}x"

    def change(v: dict[str, Any], key: str) -> float:
        return -float(v.get(key, math.nan))  # a cut is minus the relative change

    rows = []
    for c, v in crit.items():
        cut = float(v.get("cut_excess", math.nan))
        met = "undefined" if not math.isfinite(cut) else ("yes" if cut >= 0.8 else "no")
        t = v.get("t_resp", {}).get(v.get("diagnoser"), math.nan)
        worse = ", ".join(v.get("worse_than_none", ())) or "none"
        rows.append(
            [
                f"{c} {names.get(c, c)}",
                str(v.get("diagnoser", "")),
                f(change(v, "cut_excess"), True),
                f(v.get("ratio_oracle_excess")),
                f(change(v, "cut"), True),
                f(v.get("ratio_oracle")),
                met,
                "never" if t == math.inf else ("-" if not math.isfinite(t) else f"{1e3 * t:.1f}"),
                worse,
            ]
        )
    caption = (
        "Acceptance numbers, best diagnoser per class (lowest fault's IAE), medians over "
        "seeds. The headline is the fault's own IAE: the excess over the paired fault-free run "
        "(the healthy loop's noise floor, common to every arm, taken out); the whole IAE is "
        "beside it. Change: (IAE(reconfigure) − IAE(none)) / IAE(none), new − baseline, "
        "negative = better; the target is a change of −80 % or less of the fault's own IAE. A "
        "ratio is undefined where its denominator is not positive (an oracle that tracks "
        "better than the healthy loop). t_resp: eq. (14) in plant time, onset to the "
        "reconfigured command. Worse than none: diagnosers whose reconfiguration raises the "
        "fault's IAE above no reconfiguration."
    )
    return Table(
        "reconfiguration_criteria",
        [
            "class",
            "best diagnoser",
            "fault's IAE change",
            "fault's IAE / oracle",
            "whole IAE change",
            "whole IAE / oracle",
            "met (fault's IAE -80 %)",
            "t_resp (ms)",
            "worse than none",
        ],
        rows,
        caption,
    )


def _performance_markdown(out: Path) -> str:
    p = out / "performance.json"
    if not p.is_file():
        return (
            "Not run this time (`fdi reproduce --perf` runs them; or run the scripts "
            "under `benchmarks/` yourself).\n"
        )
    data = json.loads(p.read_text(encoding="utf-8"))
    lines = [
        "Each benchmark times our implementation side by side with its peer in one process "
        "and prints medians, p99 and ratios; the outputs below are verbatim.",
        "",
    ]
    for sec in data.get("sections", []):
        lines += [f"### `{sec['command']}` ({sec['status']})", ""]
        if sec.get("output"):
            lines += ["```text", sec["output"].rstrip(), "```", ""]
    return "\n".join(lines) + "\n"


def _report(
    out: Path,
    tables: dict[str, Table],
    figures: list[Path],
    man: dict[str, Any],
    quick: bool,
) -> str:
    figs = {p.stem: p for p in figures if p.suffix == ".png"}

    def fig(stem: str, caption: str) -> str:
        p = figs.get(stem)
        if p is None:
            return f"*(figure {stem} not produced)*\n"
        return f"![{caption}]({p.relative_to(out).as_posix()})\n\n*{caption}*\n"

    mode = "quick (one seed, fewer levels; see each suite's [quick] table)" if quick else "full"
    lines = [
        "# Measured reproduction of the seed paper",
        "",
        f"Mode: **{mode}**. Machine: {man['machine']['platform']}, "
        f"{man['machine']['cpu_count']} CPUs, Python {man['machine']['python']}. "
        f"Commit: `{man.get('git_commit') or 'unknown'}`. "
        f"Jobs: {man['jobs']['computed']} computed, {man['jobs']['cached']} from cache; "
        f"wall time {man['wall_time_s']:.0f} s.",
        "",
        "Every number below was measured by this run on data simulated by `fdi` "
        "(records split into train/val/test by record, never by window). Rows marked "
        "*quoted* or *claimed* are copied from the paper for comparison only.",
        "",
        "## Table 3, measured",
        "",
        tables["table3"].markdown(),
        "## Table 4: measured beside the literature",
        "",
        tables["table4"].markdown(),
        "## Figure 7: signals per fault class",
        "",
        fig("fig07_signals", "Figure 7: measured channels of one test record per class"),
        "## Figure 8: training and validation loss",
        "",
        fig("fig08_training", "Figure 8: loss per epoch of the trained networks"),
        "## Figure 9: ROC curves",
        "",
        fig("fig09_roc", "Figure 9: one-vs-rest ROC per class"),
        "## Figure 10: confusion matrix",
        "",
        fig("fig10_confusion", "Figure 10: confusion matrix with row and column percentages"),
        "## Figure 11: accuracy, precision, recall, F1",
        "",
        fig("fig11_metrics", "Figure 11: macro metrics per method"),
        "## Figure 12: diagnosed vs true class over time",
        "",
        fig("fig12_timeline", "Figure 12: diagnosis over one faulty test record"),
        "## SNR sweep",
        "",
        tables["snr_accuracy"].markdown(),
        tables["snr_delay"].markdown(),
        tables["snr_far"].markdown(),
        fig("snr_sweep", "Accuracy vs SNR (mean and spread over seeds)"),
        "## Learning curve",
        "",
        tables["learning_curve"].markdown(),
        fig("learning_curve", "Accuracy vs number of training records"),
        "## Robustness: unseen motor and load profile",
        "",
        tables["robustness"].markdown(),
        fig("robustness", "Accuracy nominal vs shifted"),
        "## Extended preset",
        "",
        tables["extended"].markdown(),
    ]
    if "severity" in tables:
        lines += ["## Severity sweep", ""]
        lines += [
            "Each fault at a multiple of its mode's detectability limit (1 = the ideal "
            "known-signature detector finds it with 50 % probability at 1e-3 false alarms "
            "per window).",
            "",
            "### Accuracy and missed detections vs severity",
            "",
            tables["severity"].markdown(),
        ]
        if "detection_limit" in tables:
            lines += ["### Detection limit per fault class", ""]
            lines += [tables["detection_limit"].markdown()]
        lines.append(
            fig("severity", "Accuracy and missed fraction vs severity, with 95 % intervals")
        )
    if "reconfiguration" in tables:
        lines += ["## Fault-tolerant control: reconfiguration response", ""]
        lines += [tables["reconfiguration"].markdown()]
        if "reconfiguration_criteria" in tables:
            lines += [tables["reconfiguration_criteria"].markdown()]
        lines.append(
            fig(
                "reconfiguration",
                "Speed, control and diagnosed class per fault class, without and with "
                f"reconfiguration; diagnoser: {_series_diagnoser(out)}",
            )
        )
    tep = [k for k in ("tep", "tep_delay", "tep_classification") if k in tables]
    if tep:
        lines += ["## Tennessee Eastman process", ""]
        lines += [tables[k].markdown() for k in tep]
    lines += ["## Performance benchmarks", "", _performance_markdown(out)]
    lines += [
        "## Provenance",
        "",
        "`manifest.json` holds the suite hashes, package versions, commit and machine; "
        "`results.csv`/`results.parquet` the tidy per-job metrics; `artefacts.json` the "
        "confusion matrices, ROC curves, histories and timelines the figures use, and the "
        "per-window test outcomes behind the bootstrap intervals.",
        "",
    ]
    return "\n".join(lines)


def _series_diagnoser(out: Path) -> str:
    """Name the diagnoser of the reconfiguration figure's time series, from its JSON file."""
    try:
        data = json.loads((out / "reconfiguration.json").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return "not recorded"
    if not isinstance(data, dict):
        return "not recorded"
    label = data.get("timeseries_diagnoser_label")
    key = data.get("timeseries_diagnoser")
    if label and key and str(label) != str(key):
        return f"{label} ({key})"
    return str(label or key or "not recorded")


def _extra_tables(out: Path) -> dict[str, Table]:
    """Sections produced by other studies into the results folder (JSON tables)."""
    extra = {}
    for name in ("reconfiguration", "tep"):
        p = out / f"{name}.json"
        if not p.is_file():
            continue
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError):
            continue
        for part, suffix in (
            ("table", ""),
            ("delay", "_delay"),
            ("classification", "_classification"),
            ("criteria_table", "_criteria"),
        ):
            tab = data.get(part) if isinstance(data, dict) else None
            if isinstance(tab, dict) and {"header", "rows"} <= set(tab):
                extra[name + suffix] = Table(
                    name + suffix, tab["header"], tab["rows"], tab.get("caption", "")
                )
    return extra


#: The diagnoser of the closed loop that is no method of the harness: its label in
#: Table 3's own row and the words that say what it is.
LOOP_MODEL_BASED = (
    "Online residual bank (closed loop only)",
    "the online model-based residual bank (UIO, torque and supply residuals with two-sided "
    "CUSUMs, a virtual-sensor speed residual with one-sided CUSUMs per sign, isolation by "
    "the signature column covering the alarms; calibrated on fault-free closed-loop runs; "
    "no method of the rows above, so its own row)",
)
