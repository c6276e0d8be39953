"""``fdi reproduce``: every study of the paper, measured, into one results folder and REPORT.md.

The studies are the suite files shipped in ``fdi/bench/suites`` (:data:`STUDIES`):
Table 3 (and Table 4 from the same runs), the SNR sweep, the learning curve,
the robustness (shifted-condition) study and the extended preset.  Their jobs
run as one grid (a job shared by two studies, e.g. the 30 dB nominal runs,
runs once), cached under ``<out>/cache`` so an interrupted reproduction
resumes where it stopped.  Then the tables (Markdown and CSV under
``<out>/tables``), the figures (the ``fdi.figures`` entry points, i.e.
:mod:`paper_figures`, under ``<out>/figures``) and ``<out>/REPORT.md`` are
written from the results files alone: the tidy rows of ``results.csv`` and,
for the accuracies' bootstrap intervals, the per-window outcomes in
``artefacts.json`` (:func:`fdi.bench.results.read_windows`).  The studies
outside the grid are cached the same way, by a hash of their configuration
and the package version (:func:`config_key`): the closed-loop
(reconfiguration) study under ``<out>/cache/closed-loop-<key>.json`` and the
example records in ``examples.json``; the figures of unchanged inputs are
kept, not redrawn (:func:`make_figures` with ``reuse``), so a rerun on a
computed folder only rewrites the tables and the report.  With ``progress``,
every phase after the grid prints a line to stderr.  Results of a
``severity`` study (data sets ``severity-<m>``) add the severity and
detection-limit tables and a "Severity sweep" section.

``quick=True`` applies each suite's ``[quick]`` overrides (one seed, fewer SNR
levels and training sizes, fewer LSTM epochs): the same pipeline in about two
minutes on two cores, for CI and first contact.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import asdict
from importlib import resources
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

from fdi.bench.results import manifest, read_tidy, read_windows, write_results
from fdi.bench.runner import run_jobs
from fdi.bench.suite import Suite, load_suite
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
from fdi.exceptions import ParameterError
from fdi.faults import CLASS_NAMES

__all__ = [
    "LOOP_MODEL_BASED",
    "PERF_SCRIPTS",
    "STUDIES",
    "closed_loop_cache_path",
    "closed_loop_config",
    "config_key",
    "default_suites_dir",
    "figure_inputs_key",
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
    """Folder of the study suites shipped with the package.

    Returns
    -------
    pathlib.Path
        The ``suites`` folder of the installed :mod:`fdi.bench` package
        (``fdi/bench/suites`` of the source tree in an editable install),
        holding one ``<study>.toml`` per entry of :data:`STUDIES`.
    """
    return Path(str(resources.files("fdi.bench") / "suites"))


def _source_benchmarks_dir() -> Path:
    """``benchmarks/`` of the source tree, beside the ``fdi`` package (scripts not installed)."""
    return Path(__file__).resolve().parents[2] / "benchmarks"


def _load_suites(suites_dir: Path, quick: bool) -> list[Suite]:
    if not suites_dir.is_dir():
        raise ParameterError(
            f"suites_dir {str(suites_dir)!r} does not exist; pass the folder holding "
            f"{', '.join(s + '.toml' for s in STUDIES)} "
            "(the default is fdi/bench/suites, shipped with the package)"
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


#: The diagnoser of the closed loop that is no method of the harness: its label in
#: Table 3's own row and the words that say what it is.
LOOP_MODEL_BASED = (
    "Online residual bank (closed loop only)",
    "the online model-based residual bank (UIO residuals, two-sided CUSUM, calibrated on "
    "fault-free closed-loop runs; no method of the rows above, so its own row)",
)


def config_key(config: dict[str, Any]) -> str:
    """SHA-256 (hex, 24 characters) of a study's configuration and the package version.

    The same recipe as a job's key (:attr:`fdi.bench.jobs.Job.key`), for the
    studies that run outside the job grid.
    """
    from fdi import __version__

    blob = json.dumps({"config": config, "fdi": __version__}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:24]


def closed_loop_config(*, quick: bool) -> dict[str, Any]:
    """Return everything that determines the closed-loop study's results (its cache key).

    The motor's parameters, the sampling rate, the scenario seeds, the
    calibration records of the model-based diagnoser, the learned diagnosers
    (those of :data:`fdi.bench.closed_loop.DEFAULT_LEARNED` that are
    registered) with their parameters and training seeds, the faults and the
    window of the figure's time series.
    """
    from fdi.bench.closed_loop import DEFAULT_LEARNED, LEARNED_PARAMS, training_seeds
    from fdi.bench.registry import available_methods
    from fdi.plants import DCMotor
    from fdi.reconfiguration.response import BENCHMARK_FAULTS

    known = set(available_methods())
    learned = [m for m in DEFAULT_LEARNED.split(",") if m in known]
    train, held = training_seeds(quick=quick)
    duration, onset = (0.6, 0.3) if quick else (1.0, 0.5)
    return {
        "study": "reconfiguration",
        "quick": bool(quick),
        "motor": asdict(DCMotor().params),
        "fs": 2000.0,
        "seeds": [0] if quick else [0, 1, 2],
        "calibration_records": 11 if quick else 20,
        "learned": learned,
        "learned_params": {m: LEARNED_PARAMS.get(m, {}) for m in learned},
        "train_seeds": list(train),
        "heldout_seeds": list(held),
        "faults": {str(c): f for c, f in sorted(BENCHMARK_FAULTS.items())},
        "series": {"duration": duration, "onset": onset, "diagnoser": "model-based"},
    }


def closed_loop_cache_path(out: str | os.PathLike[str], *, quick: bool) -> Path:
    """Where the closed-loop study of this configuration is cached under ``out``."""
    return Path(out) / "cache" / f"closed-loop-{config_key(closed_loop_config(quick=quick))}.json"


def _load_study(path: Path, key: str) -> str | None:
    """Return the cached study text at ``path`` if it parses and carries ``key``."""
    if not path.is_file():
        return None
    try:
        text = path.read_text(encoding="utf-8")
        data = json.loads(text)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    return text if isinstance(data, dict) and data.get("key") == key else None


def run_reconfiguration(out: Path, *, quick: bool, cache: bool = True) -> Path:
    """Run the reconfiguration-response benchmark; write ``out/reconfiguration.json``.

    Fault class x {online model-based diagnoser, the learned diagnosers of
    :data:`fdi.bench.closed_loop.DEFAULT_LEARNED` that are registered, oracle}
    x {no reconfiguration, reconfiguration} on the closed speed loop
    (:func:`fdi.reconfiguration.response.run_response_benchmark`; one seed with
    ``quick``, three otherwise), its Markdown table, the IAE changes per class
    and diagnoser, the acceptance table and the time series of seed 0 for the
    figure (of the model-based diagnoser, named in the file).

    The result is cached as ``out/cache/closed-loop-<key>.json``, the key
    hashing :func:`closed_loop_config` and the package version
    (:func:`config_key`), as the harness caches its jobs: with ``cache``, a
    rerun of the same configuration copies it instead of recomputing.
    """
    out = Path(out)
    config = closed_loop_config(quick=quick)
    key = config_key(config)
    cpath = out / "cache" / f"closed-loop-{key}.json"
    dest = out / "reconfiguration.json"
    text = _load_study(cpath, key) if cache else None
    if text is None:
        data = {"key": key, "config": config, **_closed_loop_study(config)}
        text = json.dumps(data, default=str)
        cpath.parent.mkdir(parents=True, exist_ok=True)
        _write_text(cpath, text)
    if dest.is_file() and dest.read_text(encoding="utf-8") == text:
        return dest
    return _write_text(dest, text)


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


def _closed_loop_study(config: dict[str, Any]) -> dict[str, Any]:
    """Compute the closed-loop study of :func:`run_reconfiguration` for ``config``."""
    from fdi.bench.closed_loop import train_learned_diagnosers
    from fdi.plants import DCMotor
    from fdi.reconfiguration.response import (
        BENCHMARK_FAULTS,
        calibrate_motor_diagnoser,
        criteria,
        response_table,
        run_response_benchmark,
        run_response_case,
    )

    quick = bool(config["quick"])
    motor = DCMotor()
    fs = float(config["fs"])
    seeds = tuple(config["seeds"])
    diag = calibrate_motor_diagnoser(motor, fs, records=int(config["calibration_records"]))
    learned, infos = train_learned_diagnosers(list(config["learned"]), motor, fs, quick=quick)
    rows = run_response_benchmark(
        seeds=seeds, quick=quick, motor=motor, fs=fs, diagnosers={"model-based": diag, **learned}
    )
    crit = criteria(rows)
    names = {c: CLASS_NAMES[c] for c in sorted(BENCHMARK_FAULTS)}
    changes = {
        name: _iae_changes(criteria(rows, diagnoser=name)) for name in ("model-based", *learned)
    }
    diagnosers = {
        "model-based": {"label": LOOP_MODEL_BASED[0], "method": None, "family": "model-based"},
        **{m: {"label": m, "method": m, "family": "learned"} for m in learned},
    }
    crit_table = _criteria_table(crit, names)
    duration, onset = float(config["series"]["duration"]), float(config["series"]["onset"])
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
    n = len(seeds)
    over = f"medians over {n} seeds" if n > 1 else "1 seed"
    caption = (
        f"Reconfiguration response, closed speed loop, SNR 30 dB, fault at {onset} s, "
        f"{over}; IAE over the {duration - onset:.1f} s after the onset. IAE excess: IAE "
        "minus that of the paired fault-free run (new − baseline; negative = tracks better "
        "than the healthy loop); t_resp is eq. (14) in plant time. Diagnosers: model-based = "
        f"{LOOP_MODEL_BASED[1]}"
    )
    if infos:
        caption += (
            "; learned: window classifiers trained on closed-loop runs of the same "
            "faults at the same operating point (other seeds, which favours them), held-out "
            "window accuracy "
            + ", ".join(f"{i['method']} {i['heldout_accuracy']:.3f}" for i in infos)
        )
    caption += "."
    tab = Table.from_markdown("reconfiguration", md, caption)
    return {
        "table": {"header": tab.header, "rows": tab.rows, "caption": caption},
        "criteria_table": {
            "header": crit_table.header,
            "rows": crit_table.rows,
            "caption": crit_table.caption,
        },
        "criteria": {str(k): v for k, v in crit.items()},
        "iae_change_by_diagnoser": changes,
        "summary_by_diagnoser": {k: _change_cell(v) for k, v in changes.items()},
        "diagnosers": diagnosers,
        "class_names": list(CLASS_NAMES),
        "learned": [
            {
                k: v
                for k, v in i.items()
                if isinstance(v, (int, float, str)) or k.startswith("heldout")
            }
            for i in infos
        ],
        "timeseries_diagnoser": "model-based",
        "timeseries_diagnoser_label": LOOP_MODEL_BASED[0],
        "timeseries": series,
    }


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
                f(change(v, "cut"), True),
                f(v.get("ratio_oracle")),
                f(change(v, "cut_excess"), True),
                f(v.get("ratio_oracle_excess")),
                ok[0],
                ok[1],
            ]
        )
    caption = (
        "Acceptance numbers (for sensor and actuator faults: an IAE change of −80 % or less "
        "and an IAE within 2x of the oracle's), best diagnoser per class, medians over seeds. "
        "IAE change: (IAE(reconfigure) − IAE(none)) / IAE(none), new − baseline, negative = "
        "better. Whole IAE, and the fault's own: the excess over the paired fault-free run "
        "(the healthy loop's noise floor, common to every arm, taken out). A ratio is "
        "undefined where its denominator is not positive (an arm that tracks better than the "
        "healthy loop)."
    )
    return Table(
        "reconfiguration_criteria",
        [
            "class",
            "best diagnoser",
            "IAE change",
            "IAE / oracle",
            "excess change",
            "excess / oracle",
            "met (IAE)",
            "met (excess)",
        ],
        rows,
        caption,
    )


def make_figures(
    results_dir: str | os.PathLike[str],
    out_dir: str | os.PathLike[str] | None = None,
    *,
    progress: Callable[[str], None] | None = None,
    reuse: bool = False,
) -> list[Path]:
    """Regenerate the figures of a results folder through the ``fdi.figures`` entry points.

    Parameters
    ----------
    results_dir : path-like
        Results folder (``results.csv`` and ``artefacts.json``, more optional).
    out_dir : path-like, optional
        Folder of the figures; default ``results_dir/figures``.
    progress : callable, optional
        Called with a line of progress: ``"figures <entry point>…"`` before
        each entry point, then ``"figures i/n <stem>"`` before each figure of
        an entry point that takes a ``progress`` keyword (called as
        ``progress(i, n, stem)``, as :func:`paper_figures.make_all` is).
    reuse : bool
        Keep the figures of an entry point whose inputs are unchanged instead
        of redrawing them: the inputs are the results folder's top-level
        ``.csv`` and ``.json`` files except ``manifest.json``, the source of
        the entry point's package and of :mod:`fdi.plotting`, the package
        version and the figure folder, hashed (:func:`figure_inputs_key`);
        the files written are recorded under ``results_dir/cache`` by that
        hash and kept while they all exist.  Kept figures are not redrawn,
        so the warnings of their first drawing are not repeated.

    Returns
    -------
    list of Path
        The files written (or kept), in drawing order.
    """
    import fdi.plotting

    res = Path(results_dir)
    if not (res / "results.csv").is_file() or not (res / "artefacts.json").is_file():
        raise ParameterError(
            f"results_dir {str(res)!r} holds no results.csv/artefacts.json; run "
            "`fdi reproduce` or `fdi bench` first"
        )
    dest = Path(out_dir) if out_dir is not None else res / "figures"
    dest.mkdir(parents=True, exist_ok=True)
    eps = list(entry_points(group="fdi.figures"))
    if not eps:
        raise ParameterError(
            "no figure modules are installed (entry-point group 'fdi.figures'); install the "
            "project with `pip install -e .` from its source tree"
        )
    say = progress if progress is not None else (lambda _line: None)
    inputs = _input_digests(res) if reuse else {}
    style = _source_digest(fdi.plotting)
    paths: list[Path] = []
    for ep in eps:
        fn = ep.load()
        pkg = sys.modules.get(getattr(fn, "__module__", ""), None)
        key = figure_inputs_key(ep.name, inputs, _source_digest(pkg) + style, dest)
        record = res / "cache" / f"figures-{key}.json"
        kept = _kept_figures(record, key, dest) if reuse else None
        if kept is not None:
            say(f"figures {ep.name}: inputs unchanged, {len(kept)} files kept")
            paths += kept
            continue
        say(f"figures {ep.name}…")
        if "progress" in inspect.signature(fn).parameters:
            drawn = fn(res, dest, progress=lambda i, n, stem: say(f"figures {i}/{n} {stem}"))
        else:
            drawn = fn(res, dest)
        got = [Path(p) for p in drawn]
        paths += got
        if reuse and got and all(p.parent.resolve() == dest.resolve() for p in got):
            text = json.dumps({"key": key, "entry_point": ep.name, "files": [p.name for p in got]})
            record.parent.mkdir(parents=True, exist_ok=True)
            _write_text(record, text)
    return paths


def _source_digest(module: Any) -> str:
    """Return the SHA-256 of the Python source of ``module``'s package (or the module's)."""
    h = hashlib.sha256()
    path = getattr(module, "__file__", None)
    if path is None:
        return ""
    p = Path(path)
    files = sorted(p.parent.glob("*.py")) if p.name == "__init__.py" else [p]
    for f in files:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _input_digests(res: Path) -> dict[str, str]:
    """Return the SHA-256 of each top-level ``.csv``/``.json`` file but ``manifest.json``."""
    out = {}
    for p in sorted(res.iterdir()):
        if p.is_file() and p.suffix in (".csv", ".json") and p.name != "manifest.json":
            out[p.name] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def figure_inputs_key(name: str, inputs: dict[str, str], source: str, dest: Path) -> str:
    """Hash (hex, 24 characters) of what an entry point's figures are drawn from, and where.

    Parameters
    ----------
    name : str
        The entry point's name.
    inputs : dict of str to str
        Input file name to its SHA-256.
    source : str
        Digest of the source the figure is drawn by.
    dest : Path
        The figure folder.
    """
    return config_key(
        {
            "figure": name,
            "inputs": inputs,
            "source": source,
            "dest": str(Path(dest).resolve()),
        }
    )


def _kept_figures(record: Path, key: str, dest: Path) -> list[Path] | None:
    """Return the files a figure wrote for ``key`` if recorded and all still there."""
    if not record.is_file():
        return None
    try:
        data = json.loads(record.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    if not isinstance(data, dict) or data.get("key") != key:
        return None
    files = data.get("files")
    if not isinstance(files, list) or not files:
        return None
    paths = [dest / str(f) for f in files]
    return paths if all(p.is_file() for p in paths) else None


def write_examples(out: Path, *, preset: str = "paper", seed: int = 0) -> Path:
    """Save one test record per class (Figure 7's signals) as ``out/examples.json``.

    The file carries a ``key`` hashing the preset, the seed and the package
    version (:func:`config_key`); a file of the same key is kept as it is.
    """
    from fdi.data.presets import PRESETS, example_records

    key = config_key({"study": "examples", "preset": preset, "seed": seed})
    dest = out / "examples.json"
    if _load_study(dest, key) is not None:
        return dest
    picked = example_records(preset, seed=seed)
    data = {
        "key": key,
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

    bdir = bench_dir if bench_dir is not None else _source_benchmarks_dir()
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
        Folder of the study suites; default :func:`default_suites_dir`.
    progress : bool
        Progress bar over the jobs, and a line per later phase on stderr
        (``reproduce: closed-loop study…``, ``reproduce: figures 3/11 fig09_roc``,
        ``reproduce: report``), each with the seconds elapsed.
    figures : bool
        Also draw the figures (matplotlib); a figure whose inputs are
        unchanged since the last run into ``out`` is kept, not redrawn
        (``reuse`` of :func:`make_figures`).
    performance : bool
        Also run the performance benchmarks (:func:`run_performance`, about
        4 minutes on 2 cores: they time peers such as MINPACK that are slow by nature).
    reconfiguration : bool
        Run the reconfiguration-response benchmark (:func:`run_reconfiguration`,
        cached under ``out/cache`` by its configuration).
    """
    t0 = time.perf_counter()
    say = _Phases(progress, t0)
    out = Path(out)
    sdir = Path(suites_dir) if suites_dir is not None else default_suites_dir()
    suites = _load_suites(sdir, quick)
    out.mkdir(parents=True, exist_ok=True)
    all_jobs = [j for s in suites for j in s.jobs()]
    unique = list({j.key: j for j in all_jobs}.values())
    _, stats = run_jobs(
        unique, out, n_jobs=n_jobs, scheduler=scheduler, progress=progress, desc="reproduce"
    )
    if not stats["computed"]:
        say(f"grid: {len(unique)} jobs, all from the cache")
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
    say("example records…")
    write_examples(out)
    if reconfiguration:
        cached = _load_study(
            closed_loop_cache_path(out, quick=quick),
            config_key(closed_loop_config(quick=quick)),
        )
        say("closed-loop study: from the cache" if cached else "closed-loop study…")
        run_reconfiguration(out, quick=quick)
    if performance:
        say("performance benchmarks…")
        run_performance(out)
    say("results files…")
    write_results(out, results, manifest_data=man)
    rows = read_tidy(out)
    say("tables…")
    tables = write_tables(out, rows, extra=_extra_tables(out))
    figs = make_figures(out, progress=say, reuse=True) if figures else []
    say("report")
    man["wall_time_s"] = time.perf_counter() - t0
    text = _report(out, tables, figs, man, quick)
    return atomic_write(out / "REPORT.md", lambda p: p.write_text(text, encoding="utf-8"))


class _Phases:
    """Progress of :func:`reproduce` after the job grid: a line per phase on stderr.

    Each line reads ``reproduce: <phase> [<s> s]`` (the label of the grid's
    progress bar, then the seconds since the start); nothing when disabled.
    """

    def __init__(self, enabled: bool, t0: float) -> None:
        self.enabled = enabled
        self.t0 = t0

    def __call__(self, phase: str) -> None:
        if self.enabled:
            elapsed = time.perf_counter() - self.t0
            print(f"reproduce: {phase} [{elapsed:.0f} s]", file=sys.stderr, flush=True)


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
