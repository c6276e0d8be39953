"""Tidy results: one row per job and metric, written as CSV and Parquet with a manifest.

Columns of the tidy table (:data:`COLUMNS`): the job's key, suite, study,
method (registry name), label, family, preset, condition, snr_db (as given:
a number, ``default`` or ``none``), snr_db_resolved (the level actually used),
seed, train_records, metric and value.  The per-job artefacts (confusion
matrices, ROC curves, training histories, timelines and the per-window
outcomes ``windows``) stay in the cache's JSON files; :func:`write_results`
copies them into ``artefacts.json`` so that the figures and tables need only
the results folder.  :func:`read_windows` reads the per-window outcomes back,
keyed by job key, for the tables' bootstrap intervals (the rows of
``results.csv`` carry the key to join on).

Units of the metrics: rates and accuracies of the job grid are per test
window (``false_alarm_rate``: healthy windows decided faulty;
``missed_detection_rate``: faulty windows decided healthy;
:func:`fdi.metrics.window_error_rates`); names ending ``_s`` are seconds,
``_us`` microseconds, ``_windows``/``_records`` counts; the closed-loop
study's delays are seconds of simulated time.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import platform
import subprocess
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from fdi.bench.jobs import window_data
from fdi.bench.registry import available_methods
from fdi.data.record import atomic_write
from fdi.exceptions import ParameterError

__all__ = ["COLUMNS", "manifest", "read_tidy", "read_windows", "tidy_rows", "write_results"]

COLUMNS = (
    "key",
    "suite",
    "study",
    "method",
    "label",
    "family",
    "preset",
    "condition",
    "snr_db",
    "snr_db_resolved",
    "seed",
    "train_records",
    "metric",
    "value",
)


def tidy_rows(results: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Flatten job results into tidy rows (one per job and metric)."""
    specs = available_methods()
    rows = []
    for res in results:
        j = res["job"]
        fam = specs[j["method"]].family if j["method"] in specs else "user"
        snr = j["snr_db"]
        base = {
            "key": res["key"],
            "suite": j["suite"],
            "study": j["study"],
            "method": j["method"],
            "label": j["label"],
            "family": fam,
            "preset": j["preset"],
            "condition": j["condition"],
            "snr_db": "none" if snr is None else str(snr),
            "snr_db_resolved": res.get("snr_db_resolved"),
            "seed": int(j["seed"]),
            "train_records": str(j["train_records"]),
        }
        for m, v in sorted(res["metrics"].items()):
            rows.append({**base, "metric": m, "value": float(v)})
    return rows


def _git_commit() -> str | None:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            cwd=Path(__file__).resolve().parent,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def manifest(
    *, suites: Sequence[Any], stats: dict[str, Any], wall_time_s: float, extra: Any = None
) -> dict[str, Any]:
    """Provenance of a results folder: suite hashes, versions, commit, machine, seeds, time."""
    import hashlib
    from importlib.metadata import PackageNotFoundError, version

    vers: dict[str, str | None] = {}
    for pkg in (
        "fdi-lab",
        "numpy",
        "scipy",
        "control",
        "filterpy",
        "scikit-learn",
        "torch",
        "cvxpy",
        "joblib",
    ):
        try:
            vers[pkg] = version(pkg)
        except PackageNotFoundError:
            vers[pkg] = None
    suite_info = []
    for s in suites:
        blob = json.dumps(
            {"name": s.name, "jobs": [j.key for j in s.jobs()]}, sort_keys=True
        ).encode()
        suite_info.append(
            {
                "name": s.name,
                "source": s.source,
                "hash": hashlib.sha256(blob).hexdigest()[:16],
                "n_jobs": len(s.jobs()),
                "seeds": list(s.seeds),
                "snr_db": [str(x) for x in s.snr_db],
                "methods": [m.label or m.name for m in s.methods],
            }
        )
    return {
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "suites": suite_info,
        "versions": vers,
        "git_commit": _git_commit(),
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "python": platform.python_version(),
            "cpu_count": os.cpu_count(),
        },
        "jobs": stats,
        "wall_time_s": wall_time_s,
        **({"extra": extra} if extra is not None else {}),
    }


def _csv_text(rows: Sequence[dict[str, Any]]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(COLUMNS), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r[k] is None else r[k]) for k in COLUMNS})
    return buf.getvalue()


def write_results(
    out: str | os.PathLike[str],
    results: Sequence[dict[str, Any]],
    *,
    manifest_data: dict[str, Any],
) -> dict[str, Path]:
    """Write ``results.csv``, ``results.parquet``, ``artefacts.json`` and ``manifest.json``.

    Each file is written atomically; the manifest comes last, so a folder
    with a manifest is complete.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = tidy_rows(results)
    paths = {
        "csv": atomic_write(
            out / "results.csv", lambda tmp: tmp.write_text(_csv_text(rows), encoding="utf-8")
        )
    }
    cols = {k: [r[k] for r in rows] for k in COLUMNS}
    cols["snr_db_resolved"] = [None if v is None else float(v) for v in cols["snr_db_resolved"]]
    table = pa.Table.from_pydict(cols)
    paths["parquet"] = atomic_write(
        out / "results.parquet", lambda tmp: pq.write_table(table, tmp)
    )
    arte = {res["key"]: {"job": res["job"], "artefacts": res["artefacts"]} for res in results}
    text = json.dumps(arte, allow_nan=True)
    paths["artefacts"] = atomic_write(
        out / "artefacts.json", lambda tmp: tmp.write_text(text, encoding="utf-8")
    )
    mtext = json.dumps(manifest_data, indent=2, default=str)
    paths["manifest"] = atomic_write(
        out / "manifest.json", lambda tmp: tmp.write_text(mtext, encoding="utf-8")
    )
    return paths


def _float_cell(src: Path, line: int, column: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ParameterError(
            f"{str(src)!r} line {line}: column {column!r} must be a number; found {text!r}"
        ) from None


def read_tidy(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """Read ``results.csv`` back into rows (values as floats, seeds as ints).

    Parameters
    ----------
    path : path-like
        The CSV file, or a results folder holding ``results.csv``.

    Returns
    -------
    list of dict
        One row per job and metric, keyed by :data:`COLUMNS`.

    Raises
    ------
    ParameterError
        Naming the file (and the line where one is at fault): missing or
        unreadable file, a header without every column of :data:`COLUMNS`,
        a row with fewer or more fields than the header, a value, seed or
        resolved SNR that is not a number, or a file that does not end with
        a line break (:func:`write_results` ends every row with one, so a
        missing final line break means the file was cut short).
    """
    p = Path(path)
    if p.is_dir():
        p = p / "results.csv"
    if not p.is_file():
        raise ParameterError(f"results file {str(p)!r} does not exist")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ParameterError(f"results file {str(p)!r} is unreadable: {exc}") from exc
    if not text.strip():
        raise ParameterError(f"results file {str(p)!r} is empty; expected a header line")
    lines = text.split("\n")
    if lines[-1] != "":
        raise ParameterError(
            f"{str(p)!r} line {len(lines)}: the last row has no line break; the file was "
            "cut short (truncated)"
        )
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        header = next(reader)
    except csv.Error as exc:
        raise ParameterError(f"{str(p)!r} line 1: malformed CSV header: {exc}") from exc
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise ParameterError(
            f"{str(p)!r} line 1: the header lacks column(s) {', '.join(missing)}; "
            f"expected {', '.join(COLUMNS)}"
        )
    rows = []
    try:
        for fields in reader:
            line = reader.line_num
            if not fields:
                continue
            if len(fields) != len(header):
                raise ParameterError(
                    f"{str(p)!r} line {line}: expected {len(header)} fields as in the header; "
                    f"found {len(fields)}"
                )
            r: dict[str, Any] = dict(zip(header, fields, strict=True))
            v = r["value"]
            r["value"] = math.nan if v in ("", "nan") else _float_cell(p, line, "value", v)
            try:
                r["seed"] = int(r["seed"])
            except ValueError:
                raise ParameterError(
                    f"{str(p)!r} line {line}: column 'seed' must be an integer; "
                    f"found {r['seed']!r}"
                ) from None
            res = r["snr_db_resolved"]
            r["snr_db_resolved"] = _float_cell(p, line, "snr_db_resolved", res) if res else None
            rows.append(r)
    except csv.Error as exc:
        raise ParameterError(f"{str(p)!r} line {reader.line_num}: malformed CSV: {exc}") from exc
    return rows


def read_windows(path: str | os.PathLike[str]) -> dict[str, dict[str, Any]]:
    """Read the per-window test outcomes of every job, keyed by job key.

    Parameters
    ----------
    path : path-like
        A results folder (its ``artefacts.json``; without one, the per-job
        files of its ``cache`` folder), or an ``artefacts.json`` file.

    Returns
    -------
    dict
        Job key to the decoded ``windows`` artefact
        (:func:`fdi.bench.jobs.window_data`: arrays ``record``, ``y``,
        ``pred``, ``detectability``).  Jobs without one (results written
        before the artefact existed) and unreadable files are left out, so
        the tables fall back to the per-job interval columns for them.
    """
    p = Path(path)
    entries: dict[str, Any] = {}
    files = [p] if p.is_file() else [p / "artefacts.json"]
    if not files[0].is_file() and (p / "cache").is_dir():
        files = sorted((p / "cache").glob("*.json"))
    for f in files:
        if not f.is_file():
            continue
        try:
            data = json.loads(f.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            continue
        if not isinstance(data, dict):
            continue
        if "key" in data and "artefacts" in data:  # one cached job
            entries[str(data["key"])] = data
        else:
            entries.update({str(k): v for k, v in data.items()})
    out: dict[str, dict[str, Any]] = {}
    for key, entry in entries.items():
        arte = entry.get("artefacts") if isinstance(entry, dict) else None
        try:
            w = window_data(arte.get("windows")) if isinstance(arte, dict) else None
        except ParameterError:
            w = None
        if w is not None:
            out[key] = w
    return out
