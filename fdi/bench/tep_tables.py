"""Tennessee Eastman tables: the per-fault detection table and the 18-class comparison.

* :func:`detection_metrics` - sample-level detection rate, false-alarm rate
  and detection delay of one run's alarm sequence, as Chiang, Russell &
  Braatz (2001, ch. 10) count them: the detection rate is the fraction of the
  samples taken after the onset that are in alarm, the false-alarm rate the
  fraction of healthy samples in alarm, and the detection delay the time from
  the onset to the first alarm that starts ``consecutive`` (default 6)
  consecutive alarms, their guard against counting a single false alarm as a
  detection;
* :func:`detection_rows` - those numbers as tidy rows (method, IDV, run,
  metric, value);
* :func:`detection_table` and :func:`delay_table` - the table laid out like
  Chiang et al.'s: one row per IDV with its Downs & Vogel description, one
  column per detector, and a last row with the false-alarm rate on the
  healthy test runs;
* :func:`classification_table` - accuracy and macro-F1 of every method on
  the nominal and the fresh-seed test runs, and the drop, from the harness's
  tidy rows (:func:`fdi.bench.tidy_rows`).
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fdi.bench.tables import Table
from fdi.exceptions import ParameterError, ShapeError
from fdi.metrics import first_detection

__all__ = [
    "classification_table",
    "delay_table",
    "detection_metrics",
    "detection_rows",
    "detection_table",
]


def detection_metrics(
    alarms: Any,
    t: Any,
    onset: float | None,
    *,
    consecutive: int = 6,
) -> dict[str, float]:
    """Sample-level detection numbers of one run (module docstring).

    Parameters
    ----------
    alarms : array_like of shape (n,)
        0/1 alarm of every sample.
    t : array_like of shape (n,)
        Sample times in seconds.
    onset : float or None
        Disturbance onset in seconds; ``None`` for a healthy run.
    consecutive : int
        Alarms in a row that make a detection (for the delay).

    Returns
    -------
    dict
        ``false_alarm_rate`` (samples at or before the onset, or all samples
        of a healthy run; NaN if there are none), and for a faulty run
        ``detection_rate`` (samples after the onset) and ``delay_s`` (``inf``
        when never detected).
    """
    a = np.asarray(alarms).reshape(-1)
    tt = np.asarray(t, dtype=float).reshape(-1)
    if a.shape != tt.shape:
        raise ShapeError(f"alarms and t must have the same length; found {a.shape} and {tt.shape}")
    if not np.isin(a, (0, 1)).all():
        raise ParameterError("alarms must hold only 0 and 1; found other values")
    if isinstance(consecutive, bool) or not isinstance(consecutive, int) or consecutive < 1:
        raise ParameterError(f"consecutive must be an int >= 1; found {consecutive!r}")
    a = a.astype(bool)
    if onset is None:
        return {"false_alarm_rate": float(a.mean()) if a.size else math.nan}
    after = tt > onset
    out = {
        "false_alarm_rate": float(a[~after].mean()) if (~after).any() else math.nan,
        "detection_rate": float(a[after].mean()) if after.any() else math.nan,
    }
    tp = tt[after]
    hit = first_detection(a[after], consecutive=consecutive)
    delay = math.inf if hit is None else float(tp[hit] - onset)
    out["delay_s"] = delay
    return out


def detection_rows(
    method: str,
    idv: int,
    run: int,
    alarms: NDArray[Any],
    t: NDArray[np.float64],
    onset: float | None,
    *,
    consecutive: int = 6,
    **extra: Any,
) -> list[dict[str, Any]]:
    """:func:`detection_metrics` of one run as tidy rows.

    Parameters
    ----------
    method : str
        Detector label.
    idv : int
        Disturbance number (0 for a healthy run).
    run : int
        Run number within the IDV.
    alarms, t, onset, consecutive
        As :func:`detection_metrics`.
    **extra
        More columns copied into every row (e.g. ``seed``).

    Returns
    -------
    list of dict
        ``{"method", "idv", "run", "metric", "value", **extra}`` per metric.
    """
    m = detection_metrics(alarms, t, onset, consecutive=consecutive)
    return [
        {"method": method, "idv": int(idv), "run": int(run), "metric": k, "value": v, **extra}
        for k, v in m.items()
    ]


def _group(rows: Iterable[dict[str, Any]]) -> dict[tuple[str, int, str], list[float]]:
    out: dict[tuple[str, int, str], list[float]] = defaultdict(list)
    for r in rows:
        out[(str(r["method"]), int(r["idv"]), str(r["metric"]))].append(float(r["value"]))
    return out


def _methods(rows: Sequence[dict[str, Any]]) -> list[str]:
    seen: dict[str, None] = {}
    for r in rows:
        seen.setdefault(str(r["method"]), None)
    return list(seen)


def _pct(vals: Sequence[float]) -> str:
    v = [x for x in vals if not math.isnan(x)]
    return "–" if not v else f"{100.0 * float(np.mean(v)):.1f}"


def _minutes(vals: Sequence[float]) -> str:
    if not vals:
        return "–"
    v = np.asarray(vals, dtype=float)
    if np.isinf(v).all():
        return "n.d."
    fin = v[np.isfinite(v)]
    text = f"{float(np.mean(fin)) / 60.0:.0f}"
    return text if fin.size == v.size else f"{text} ({fin.size}/{v.size})"


def _idvs(rows: Sequence[dict[str, Any]]) -> list[int]:
    return sorted({int(r["idv"]) for r in rows if int(r["idv"]) > 0})


def detection_table(
    rows: Sequence[dict[str, Any]],
    *,
    descriptions: dict[int, str] | None = None,
    caption: str = "",
) -> Table:
    """Tabulate the detection rate (%) per IDV and detector, the false-alarm rate (%) last.

    Parameters
    ----------
    rows : sequence of dict
        Tidy rows of :func:`detection_rows`; detection rates from the faulty
        runs, the last row's false-alarm rate from the runs with ``idv == 0``.
    descriptions : dict of int to str, optional
        A description column (e.g. :data:`fdi.datasets.tep.IDV_DESCRIPTIONS`).
    caption : str
        Appended to the standard caption.

    Returns
    -------
    Table
    """
    if not rows:
        raise ParameterError("detection_table needs rows; found none")
    g = _group(rows)
    methods = _methods(rows)
    header = ["IDV"] + (["Disturbance"] if descriptions else []) + methods
    body = []
    for idv in _idvs(rows):
        row = [str(idv)] + ([descriptions.get(idv, "")] if descriptions else [])
        row += [_pct(g.get((m, idv, "detection_rate"), [])) for m in methods]
        body.append(row)
    far = ["FAR"] + (["healthy test runs (false-alarm rate)"] if descriptions else [])
    far += [_pct(g.get((m, 0, "false_alarm_rate"), [])) for m in methods]
    body.append(far)
    n_runs = max((len(v) for k, v in g.items() if k[2] == "detection_rate"), default=0)
    cap = (
        "Detection rate (%): fraction of the samples after the onset in alarm, mean over "
        f"{n_runs} test run(s) per IDV; last row: false-alarm rate (%) on the healthy test runs."
    )
    return Table("tep_detection", header, body, f"{cap} {caption}".strip())


def delay_table(
    rows: Sequence[dict[str, Any]],
    *,
    descriptions: dict[int, str] | None = None,
    caption: str = "",
) -> Table:
    """Tabulate the detection delay (min) per IDV and detector; ``n.d.``: never detected.

    A mean over the runs that detected, with ``(k/n)`` when only ``k`` of the
    ``n`` runs did.

    Parameters
    ----------
    rows : sequence of dict
        Tidy rows of :func:`detection_rows`.
    descriptions : dict of int to str, optional
        A description column.
    caption : str
        Appended to the standard caption.

    Returns
    -------
    Table
    """
    if not rows:
        raise ParameterError("delay_table needs rows; found none")
    g = _group(rows)
    methods = _methods(rows)
    header = ["IDV"] + (["Disturbance"] if descriptions else []) + methods
    body = []
    for idv in _idvs(rows):
        row = [str(idv)] + ([descriptions.get(idv, "")] if descriptions else [])
        row += [_minutes(g.get((m, idv, "delay_s"), [])) for m in methods]
        body.append(row)
    cap = (
        "Detection delay (min): onset to the first of 6 consecutive alarms, mean over the "
        "runs that detected; n.d. = not detected."
    )
    return Table("tep_delay", header, body, f"{cap} {caption}".strip())


def _fmt(vals: Sequence[float]) -> str:
    v = np.asarray([x for x in vals if not math.isnan(x)], dtype=float) * 100.0
    if v.size == 0:
        return "–"
    if v.size == 1:
        return f"{v[0]:.1f}"
    return f"{v.mean():.1f} ± {v.std(ddof=1):.1f}"


def classification_table(
    rows: Sequence[dict[str, Any]],
    *,
    nominal: str = "nominal",
    fresh: str = "fresh-seed",
    caption: str = "",
) -> Table:
    """Accuracy and macro-F1 (%) per method, nominal and fresh-seed test runs, and the drop.

    Parameters
    ----------
    rows : sequence of dict
        The harness's tidy rows (columns ``label``, ``condition``, ``seed``,
        ``metric``, ``value``).
    nominal, fresh : str
        The two conditions.
    caption : str
        Appended to the standard caption.

    Returns
    -------
    Table
        Columns: method, accuracy and macro-F1 on each condition (mean ± std
        over seeds), and the drop nominal - fresh-seed in percentage points
        (mean over the seeds that have both).
    """
    if not rows:
        raise ParameterError("classification_table needs rows; found none")
    vals: dict[tuple[str, str, str], dict[int, float]] = defaultdict(dict)
    labels: dict[str, None] = {}
    for r in rows:
        if r["metric"] in ("accuracy", "f1_macro"):
            labels.setdefault(str(r["label"]), None)
            vals[(str(r["label"]), str(r["condition"]), str(r["metric"]))][int(r["seed"])] = float(
                r["value"]
            )
    body = []
    for lab in labels:
        row = [lab]
        for metric in ("accuracy", "f1_macro"):
            a = vals.get((lab, nominal, metric), {})
            b = vals.get((lab, fresh, metric), {})
            row += [_fmt(list(a.values())), _fmt(list(b.values()))]
        for metric in ("accuracy", "f1_macro"):
            a = vals.get((lab, nominal, metric), {})
            b = vals.get((lab, fresh, metric), {})
            both = sorted(set(a) & set(b))
            row.append(
                f"{100.0 * float(np.mean([a[s] - b[s] for s in both])):+.1f}" if both else "–"
            )
        body.append(row)
    n_seeds = max((len(v) for v in vals.values()), default=0)
    header = [
        "Method",
        "Accuracy (%)",
        "Accuracy, fresh seeds (%)",
        "Macro-F1 (%)",
        "Macro-F1, fresh seeds (%)",
        "Accuracy drop (pp)",
        "Macro-F1 drop (pp)",
    ]
    cap = (
        f"18-class TEP problem (healthy + IDV 1-20 without 3, 9, 15), window level; mean ± std "
        f"over {n_seeds} seed(s). Fresh seeds: models trained on the same runs with the same "
        "seed, scored on test runs from a seed family disjoint from the nominal test runs'."
    )
    return Table("tep_classification", header, body, f"{cap} {caption}".strip())
