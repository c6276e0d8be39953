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
import os
import sys
import time
from collections.abc import Callable
from dataclasses import asdict
from importlib import resources
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

import fdi.plotting
from fdi import __version__
from fdi.bench.closed_loop import (
    CLEAR_AFTER,
    CONFIRM_CANDIDATES,
    DEFAULT_LEARNED,
    LEARNED_PARAMS,
    MIN_PROBA_CANDIDATES,
    ONSET_DELAYS,
    train_learned_diagnosers,
    training_seeds,
)
from fdi.bench.registry import available_methods
from fdi.bench.report import (
    LOOP_MODEL_BASED,
    _change_cell,
    _criteria_table,
    _extra_tables,
    _iae_changes,
    _report,
    _write_text,
    write_tables,
)
from fdi.bench.results import manifest, read_tidy, write_results
from fdi.bench.runner import run_jobs
from fdi.bench.suite import Suite, load_suite
from fdi.bench.tables import (
    Table,
)
from fdi.data.record import atomic_write
from fdi.datasets.motor import PRESETS, example_records
from fdi.diagnosis.bank import motor_diagnoser
from fdi.exceptions import ParameterError
from fdi.faults import CLASS_NAMES
from fdi.plants import DCMotor
from fdi.reconfiguration.policies import DEFAULT_ACT_WITHIN, default_policy
from fdi.reconfiguration.response import (
    BENCHMARK_FAULTS,
    calibrate_motor_diagnoser,
    criteria,
    response_table,
    run_response_benchmark,
    run_response_case,
)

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


def config_key(config: dict[str, Any]) -> str:
    """SHA-256 (hex, 24 characters) of a study's configuration and the package version.

    The same recipe as a job's key (:attr:`fdi.bench.jobs.Job.key`), for the
    studies that run outside the job grid.
    """
    blob = json.dumps({"config": config, "fdi": __version__}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:24]


def closed_loop_config(*, quick: bool) -> dict[str, Any]:
    """Return everything that determines the closed-loop study's results (its cache key).

    The motor's parameters, the sampling rate, the scenario seeds, the
    calibration records of the model-based diagnoser, the learned diagnosers
    (those of :data:`fdi.bench.closed_loop.DEFAULT_LEARNED` that are
    registered) with their parameters and training seeds, their reporting
    rule's settings, the defaults of the residual bank
    (:func:`~fdi.diagnosis.bank.motor_diagnoser`) and of the policy table
    (:func:`~fdi.reconfiguration.policies.default_policy`), the faults and the
    window of the figure's time series.
    """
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
        "learned_rule": {
            "decide": "sample",
            "onset_delays": list(ONSET_DELAYS),
            "confirm_candidates": list(CONFIRM_CANDIDATES),
            "min_proba_candidates": list(MIN_PROBA_CANDIDATES),
            "clear_after": CLEAR_AFTER,
        },
        "bank": _defaults(motor_diagnoser),
        "policy": {
            **_defaults(default_policy),
            "act_within": {str(c): s for c, s in sorted(DEFAULT_ACT_WITHIN.items())},
        },
    }


def _defaults(fn: Callable[..., Any]) -> dict[str, Any]:
    """Return the keyword defaults of ``fn`` that are plain values (part of a cache key)."""
    out = {}
    for name, p in inspect.signature(fn).parameters.items():
        d = p.default
        if d is not inspect.Parameter.empty and (
            d is None or isinstance(d, (bool, int, float, str))
        ):
            out[name] = d
    return out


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


def _closed_loop_study(config: dict[str, Any]) -> dict[str, Any]:
    """Compute the closed-loop study of :func:`run_reconfiguration` for ``config``."""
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
