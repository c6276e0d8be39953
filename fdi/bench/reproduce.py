"""``fdi reproduce``: every study of the paper, measured, into one results folder and REPORT.md.

The studies are the suite files of ``benchmarks/suites`` (:data:`STUDIES`):
Table 3 (and Table 4 from the same runs), the SNR sweep, the learning curve,
the robustness (shifted-condition) study and the extended preset.  Their jobs
run as one grid (a job shared by two studies, e.g. the 30 dB nominal runs,
runs once), cached under ``<out>/cache`` so an interrupted reproduction
resumes where it stopped.  Then the tables (Markdown and CSV under
``<out>/tables``), the figures (the ``fdi.figures`` entry points, i.e.
:mod:`paper_figures`, under ``<out>/figures``) and ``<out>/REPORT.md`` are
written from the results files alone: the tidy rows of ``results.csv`` and,
for the accuracies' bootstrap intervals, the per-window outcomes in
``artefacts.json`` (:func:`fdi.bench.results.read_windows`).  Results of a
``severity`` study (data sets ``severity-<m>``) add the severity and
detection-limit tables and a "Severity sweep" section.

``quick=True`` applies each suite's ``[quick]`` overrides (one seed, fewer SNR
levels and training sizes, fewer LSTM epochs): the same pipeline in about two
minutes on two cores, for CI and first contact.
"""

from __future__ import annotations

import json
import math
import os
import time
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

from fdi.bench.results import manifest, read_tidy, read_windows, write_results
from fdi.bench.runner import run_jobs
from fdi.bench.suite import Suite, load_suite
from fdi.bench.tables import (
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
from fdi.exceptions import ParameterError

__all__ = [
    "PERF_SCRIPTS",
    "STUDIES",
    "default_suites_dir",
    "make_figures",
    "reproduce",
    "run_performance",
    "run_reconfiguration",
    "write_examples",
    "write_tables",
]

#: The suite files that ``fdi reproduce`` runs, in report order.
STUDIES = ("table3", "snr_sweep", "learning_curve", "robustness", "extended", "severity")

#: Performance benchmarks (scripts under ``benchmarks/``) and their arguments,
#: run one at a time after the grid so nothing else competes for the cores.
PERF_SCRIPTS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("online_latency.py", ()),
    ("patternnet_speed.py", ("--scipy-runs", "1")),  # one MINPACK fit takes 1-2 min
    ("lstm_speed.py", ()),
    ("mpc_speed.py", ()),
    ("detection_delay.py", ("--seeds", "10")),
)


def default_suites_dir() -> Path:
    """``benchmarks/suites`` of the source tree this package was installed from."""
    return Path(__file__).resolve().parents[2] / "benchmarks" / "suites"


def _load_suites(suites_dir: Path, quick: bool) -> list[Suite]:
    if not suites_dir.is_dir():
        raise ParameterError(
            f"suites_dir {str(suites_dir)!r} does not exist; pass the folder holding "
            f"{', '.join(s + '.toml' for s in STUDIES)} (benchmarks/suites of the source tree)"
        )
    missing = [s for s in STUDIES if not (suites_dir / f"{s}.toml").is_file()]
    if missing:
        raise ParameterError(
            f"suites_dir {str(suites_dir)!r} lacks {', '.join(m + '.toml' for m in missing)}"
        )
    return [load_suite(suites_dir / f"{s}.toml", quick=quick) for s in STUDIES]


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


def _reconfiguration_cells(out: Path, rows: list[dict[str, Any]]) -> dict[str, str]:
    """Table 3's reconfiguration column from ``out/reconfiguration.json`` if present.

    The closed loop runs the online model-based diagnoser (residuals + CUSUM,
    :func:`fdi.reconfiguration.response.calibrate_motor_diagnoser`) and the
    learned ones of :data:`fdi.bench.closed_loop.DEFAULT_LEARNED` (window
    classifiers trained on closed-loop records, in a
    :class:`~fdi.reconfiguration.WindowDiagnoser`); each row gets its own
    diagnoser's numbers, and a method that was not in the loop says so.
    """
    p = out / "reconfiguration.json"
    if not p.is_file():
        return {}
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return {}
    if not isinstance(data, dict):
        return {}
    by = data.get("summary_by_diagnoser", {})
    by = by if isinstance(by, dict) else {}
    model_based = str(by.get("model-based", data.get("summary", "")))
    cells = {}
    for r in rows:
        fam, method = r.get("family"), str(r.get("method", ""))
        if fam == "model-based":
            cells[r["label"]] = f"online loop: {model_based}" if model_based else "measured"
        elif method in by:
            cells[r["label"]] = f"window diagnoser in the loop: {by[method]}"
        elif fam in ("learned", "rule"):
            cells[r["label"]] = "not run in the loop"
    return cells


def run_reconfiguration(out: Path, *, quick: bool) -> Path:
    """Run the reconfiguration-response benchmark; write ``out/reconfiguration.json``.

    Fault class x {online model-based diagnoser, the learned diagnosers of
    :data:`fdi.bench.closed_loop.DEFAULT_LEARNED` that are registered, oracle}
    x {no reconfiguration, reconfiguration} on the closed speed loop
    (:func:`fdi.reconfiguration.response.run_response_benchmark`; one seed with
    ``quick``, three otherwise), its Markdown table, the IAE cuts per class and
    diagnoser, the acceptance table and the time series of seed 0 for the figure.
    """
    from fdi.bench.closed_loop import DEFAULT_LEARNED, train_learned_diagnosers
    from fdi.bench.registry import available_methods
    from fdi.plants import DCMotor
    from fdi.reconfiguration.response import (
        BENCHMARK_FAULTS,
        calibrate_motor_diagnoser,
        criteria,
        response_table,
        run_response_benchmark,
        run_response_case,
    )

    motor = DCMotor()
    fs = 2000.0
    seeds = (0,) if quick else (0, 1, 2)
    diag = calibrate_motor_diagnoser(motor, fs, records=11 if quick else 20)
    known = set(available_methods())
    learned, infos = train_learned_diagnosers(
        [m for m in DEFAULT_LEARNED.split(",") if m in known], motor, fs, quick=quick
    )
    rows = run_response_benchmark(
        seeds=seeds, quick=quick, motor=motor, fs=fs, diagnosers={"model-based": diag, **learned}
    )
    crit = criteria(rows)
    names = {1: "actuator", 2: "sensor", 3: "mechanical", 4: "electrical", 5: "software"}

    # Table 3's cell: the IAE change that reconfiguration brings, per class (whole IAE,
    # and in brackets the fault's own, the excess over the paired fault-free run).
    def _pct(v: dict[str, Any], key: str) -> str:
        x = v.get(key, math.nan)
        return "n/a" if not math.isfinite(x) else f"{-100 * x:+.0f} %"

    def _summary(cr: dict[int, dict[str, Any]]) -> str:
        return "IAE " + ", ".join(
            f"{names.get(c, c)} {_pct(v, 'cut')} ({_pct(v, 'cut_excess')})"
            for c, v in cr.items()
            if "cut" in v
        )

    summary = _summary(criteria(rows, diagnoser="model-based"))
    by_diagnoser = {
        name: _summary(criteria(rows, diagnoser=name)) for name in ("model-based", *learned)
    }
    crit_table = _criteria_table(crit, names)
    duration, onset = (0.6, 0.3) if quick else (1.0, 0.5)
    series: dict[str, Any] = {}
    for c in sorted(BENCHMARK_FAULTS):
        res = run_response_case(
            motor, c, 0, {"model-based": diag}, fs=fs, duration=duration, onset=onset
        )
        none, rec = res["none/model-based"], res["reconfigure/model-based"]
        sel = (none.t >= onset - 0.1) & (none.t <= onset + 0.3)
        series[names[c]] = {
            "t": none.t[sel][::2].tolist(),
            "reference": none.reference[sel][::2].tolist(),
            "speed_none": none.speed[sel][::2].tolist(),
            "speed_reconf": rec.speed[sel][::2].tolist(),
            "u_none": none.command[sel][::2].tolist(),
            "u_reconf": rec.command[sel][::2].tolist(),
            "diagnosis": rec.diagnosis[sel][::2].astype(int).tolist(),
            "onset": onset,
        }
    md = response_table(rows)
    caption = (
        f"Reconfiguration response, closed speed loop, SNR 30 dB, fault at {onset} s, "
        f"medians over {len(seeds)} seed(s); IAE over the {duration - onset:.1f} s after the "
        "onset. Cut = 1 - IAE(reconfigure)/IAE(none); t_resp is eq. (14) in plant time."
    )
    if infos:
        caption += (
            " Learned diagnosers: window classifiers trained on closed-loop runs of the same "
            "faults at the same operating point (other seeds, which favours them), held-out "
            "window accuracy "
            + ", ".join(f"{i['method']} {i['heldout_accuracy']:.3f}" for i in infos)
            + "."
        )
    tab = Table.from_markdown("reconfiguration", md, caption)
    data = {
        "table": {"header": tab.header, "rows": tab.rows, "caption": caption},
        "criteria_table": {
            "header": crit_table.header,
            "rows": crit_table.rows,
            "caption": crit_table.caption,
        },
        "criteria": {str(k): v for k, v in crit.items()},
        "summary": summary,
        "summary_by_diagnoser": by_diagnoser,
        "learned": [
            {
                k: v
                for k, v in i.items()
                if isinstance(v, (int, float, str)) or k.startswith("heldout")
            }
            for i in infos
        ],
        "timeseries": series,
    }
    return _write_text(out / "reconfiguration.json", json.dumps(data, default=str))


def _criteria_table(crit: dict[int, dict[str, Any]], names: dict[int, str]) -> Table:
    """Return the acceptance numbers per class (:func:`~fdi.reconfiguration.criteria`)."""

    def f(x: Any, pct: bool = False) -> str:
        x = float(x) if x is not None else math.nan
        if not math.isfinite(x):
            return "undefined"
        return f"{100 * x:.0f} %" if pct else f"{x:.2f}x"

    rows = []
    for c, v in crit.items():
        ok = []
        for cut, rat in (("cut", "ratio_oracle"), ("cut_excess", "ratio_oracle_excess")):
            a, b = float(v.get(cut, math.nan)), float(v.get(rat, math.nan))
            if not (math.isfinite(a) and math.isfinite(b)):
                ok.append("undefined")
            else:
                ok.append("yes" if a >= 0.8 and b <= 2.0 else "no")
        rows.append(
            [
                f"{c} {names.get(c, c)}",
                str(v.get("diagnoser", "")),
                f(v.get("cut"), True),
                f(v.get("ratio_oracle")),
                f(v.get("cut_excess"), True),
                f(v.get("ratio_oracle_excess")),
                ok[0],
                ok[1],
            ]
        )
    caption = (
        "Acceptance numbers (issue: for sensor and actuator faults a cut >= 80 % and an IAE "
        "within 2x of the oracle's), best diagnoser per class, medians over seeds. Whole IAE, "
        "and the fault's own: the excess over the paired fault-free run (the healthy loop's "
        "noise floor, common to every arm, taken out). A ratio is undefined where its "
        "denominator is not positive (an arm that tracks better than the healthy loop)."
    )
    return Table(
        "reconfiguration_criteria",
        [
            "class",
            "best diagnoser",
            "IAE cut",
            "IAE / oracle",
            "excess cut",
            "excess / oracle",
            "met (IAE)",
            "met (excess)",
        ],
        rows,
        caption,
    )


def make_figures(
    results_dir: str | os.PathLike[str], out_dir: str | os.PathLike[str] | None = None
) -> list[Path]:
    """Regenerate the figures of a results folder through the ``fdi.figures`` entry points."""
    res = Path(results_dir)
    if not (res / "results.csv").is_file() or not (res / "artefacts.json").is_file():
        raise ParameterError(
            f"results_dir {str(res)!r} holds no results.csv/artefacts.json; run "
            "`fdi reproduce` or `fdi bench` first"
        )
    dest = Path(out_dir) if out_dir is not None else res / "figures"
    dest.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    eps = list(entry_points(group="fdi.figures"))
    if not eps:
        raise ParameterError(
            "no figure modules are installed (entry-point group 'fdi.figures'); install the "
            "project with `pip install -e .` from its source tree"
        )
    for ep in eps:
        paths += list(ep.load()(res, dest))
    return paths


def write_examples(out: Path, *, preset: str = "paper", seed: int = 0) -> Path:
    """Save one test record per class (Figure 7's signals) as ``out/examples.json``."""
    from fdi.data.presets import PRESETS, example_records
    from fdi.faults import CLASS_NAMES

    picked = example_records(preset, seed=seed)
    data = {
        "preset": preset,
        "seed": seed,
        "snr_db": PRESETS[preset].snr_db,
        "class_names": list(CLASS_NAMES[: max(PRESETS[preset].classes) + 1]),
        "records": {
            str(c): {
                "fs": rec.fs,
                "channels": list(rec.channels),
                "t": rec.t.tolist(),
                "y": rec.y.tolist(),
                "labels": rec.labels.astype(int).tolist(),
                "faults": [f.to_dict() for f in rec.faults],
            }
            for c, rec in sorted(picked.items())
        },
    }
    text = json.dumps(data, allow_nan=True)
    return atomic_write(out / "examples.json", lambda p: p.write_text(text, encoding="utf-8"))


def run_performance(out: Path, *, bench_dir: Path | None = None, timeout_s: float = 600.0) -> Path:
    """Run the performance benchmarks and save their printed output as ``performance.json``.

    Each script runs in its own process (``sys.executable SCRIPT ARGS``) with a
    timeout; its stdout goes verbatim into REPORT.md.  A script that is missing
    or fails is recorded as such, with its exit status and the end of stderr.
    """
    import subprocess
    import sys

    bdir = bench_dir if bench_dir is not None else default_suites_dir().parent
    sections: list[dict[str, Any]] = []
    for script, argv in PERF_SCRIPTS:
        path = bdir / script
        cmd = ["python", f"benchmarks/{script}", *argv]
        if not path.is_file():
            sections.append({"name": script, "command": " ".join(cmd), "status": "missing"})
            continue
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(
                [sys.executable, str(path), *argv],
                capture_output=True,
                text=True,
                timeout=timeout_s,
                check=False,
            )
            status = "ok" if proc.returncode == 0 else f"exit {proc.returncode}"
            text = proc.stdout if proc.returncode == 0 else proc.stdout + proc.stderr[-2000:]
        except subprocess.TimeoutExpired:
            status, text = f"timed out after {timeout_s:.0f} s", ""
        sections.append(
            {
                "name": script,
                "command": " ".join(cmd),
                "status": status,
                "output": text,
                "wall_time_s": time.perf_counter() - t0,
            }
        )
    return _write_text(out / "performance.json", json.dumps({"sections": sections}, indent=1))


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
        lines.append(fig("reconfiguration", "Speed, control and diagnosis per fault class"))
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


def reproduce(
    out: str | os.PathLike[str],
    *,
    quick: bool = False,
    n_jobs: int = 1,
    scheduler: str | None = None,
    suites_dir: str | os.PathLike[str] | None = None,
    progress: bool = True,
    figures: bool = True,
    performance: bool = False,
    reconfiguration: bool = True,
) -> Path:
    """Run every study, write results, tables, figures and ``REPORT.md``; return its path.

    Parameters
    ----------
    out : path
        Results folder (created; a previous run's cache in it is reused).
    quick : bool
        Apply the suites' ``[quick]`` overrides.
    n_jobs, scheduler : see :func:`fdi.bench.runner.run_jobs`.
    suites_dir : path, optional
        Folder of the study suites; default ``benchmarks/suites`` of the source tree.
    progress : bool
        Progress bar.
    figures : bool
        Also draw the figures (matplotlib).
    performance : bool
        Also run the performance benchmarks (:func:`run_performance`, about
        4 minutes on 2 cores: they time peers such as MINPACK that are slow by nature).
    reconfiguration : bool
        Run the reconfiguration-response benchmark (:func:`run_reconfiguration`).
    """
    t0 = time.perf_counter()
    out = Path(out)
    sdir = Path(suites_dir) if suites_dir is not None else default_suites_dir()
    suites = _load_suites(sdir, quick)
    out.mkdir(parents=True, exist_ok=True)
    all_jobs = [j for s in suites for j in s.jobs()]
    unique = list({j.key: j for j in all_jobs}.values())
    _, stats = run_jobs(
        unique, out, n_jobs=n_jobs, scheduler=scheduler, progress=progress, desc="reproduce"
    )
    results = []
    for s in suites:
        res, _ = run_jobs(s.jobs(), out, progress=False)  # all cached now: re-stamped per suite
        results += res
    man = manifest(
        suites=suites,
        stats={**stats, "total": len(all_jobs), "unique": len(unique)},
        wall_time_s=time.perf_counter() - t0,
        extra={"mode": "quick" if quick else "full", "n_jobs": n_jobs, "scheduler": scheduler},
    )
    write_examples(out)
    if reconfiguration:
        run_reconfiguration(out, quick=quick)
    if performance:
        run_performance(out)
    write_results(out, results, manifest_data=man)
    rows = read_tidy(out)
    tables = write_tables(out, rows, extra=_extra_tables(out))
    figs = make_figures(out) if figures else []
    man["wall_time_s"] = time.perf_counter() - t0
    text = _report(out, tables, figs, man, quick)
    return atomic_write(out / "REPORT.md", lambda p: p.write_text(text, encoding="utf-8"))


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
