"""Table cells from the tidy results: the values, intervals and words a table shows.

:class:`Table` is a captioned table with Markdown and CSV faces; the helpers
select the tidy rows of a cell (by label, metric and where-clauses), pool a
cell's per-window outcomes over seeds into an accuracy with its 95 %
bootstrap-by-record interval (:func:`interval_of`), and find the fault
severity at which a class is detected half the time
(:func:`detection_limit`).  :mod:`fdi.bench.tables` builds the paper's
tables from them; the conventions of the intervals are in its docstring.
"""

from __future__ import annotations

import csv
import io
import math
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fdi.bench.jobs import BOOTSTRAP_RESAMPLES, DETECTABLE_AT, window_values
from fdi.exceptions import ParameterError
from fdi.metrics import Interval, bootstrap_interval

__all__ = [
    "REFERENCE_LABEL",
    "LoopColumn",
    "Table",
    "Windows",
    "detection_limit",
    "interval_of",
    "records_to_reach",
    "seed_words",
    "severity_multiple",
]


#: Label of the known-signature reference rows.
REFERENCE_LABEL = "Known-signature reference (upper bound)"


#: Per-window outcomes by job key (:func:`fdi.bench.results.read_windows`).
Windows = Mapping[str, Mapping[str, Any]]


#: The presets of the paper's Table 3 regime (``paper-small`` is its quick-run size).
PAPER_PRESETS = ("paper", "paper-small")


_CLASS_NAMES = ("healthy", "actuator", "sensor", "mechanical", "electrical", "software")


@dataclass(frozen=True)
class LoopColumn:
    """Table 3's control-reconfiguration column: what the closed-loop study measured.

    Only a diagnoser that ran in the closed loop has a value; every other
    row of Table 3 shows ``–``.

    Attributes
    ----------
    cells : mapping of str to str
        Table 3 method label to its cell, for the methods that ran in the loop.
    extra : sequence of (str, str, str)
        ``(label, family, cell)`` of the diagnosers that ran in the loop but
        are no method of the table (such as the online model-based residual
        bank): one row each, ``–`` in the other columns.
    diagnosers : str
        Caption words naming the diagnosers that ran in the loop.
    what : str
        Caption words saying what a cell holds and which direction is better.
    """

    cells: Mapping[str, str] = field(default_factory=dict)
    extra: Sequence[tuple[str, str, str]] = ()
    diagnosers: str = ""
    what: str = (
        "the change in the closed speed loop's IAE that reconfiguration brings per fault "
        "class, (IAE(reconfigure) − IAE(none)) / IAE(none), new − baseline, negative = better"
    )

    def caption(self) -> str:
        """Return the caption sentence of the column."""
        if not self.cells and not self.extra:
            return "Control reconfiguration: not measured in this run (–)."
        return (
            f"Control reconfiguration: {self.what}; only the diagnosers that ran in the "
            f"loop have it ({self.diagnosers or 'see the rows'}); –: not run in the loop."
        )


class Table:
    """A small table: header, rows of strings, caption; renders Markdown and CSV."""

    def __init__(
        self, name: str, header: Sequence[str], rows: Sequence[Sequence[str]], caption: str
    ):
        self.name = name
        self.header = list(header)
        self.rows = [list(r) for r in rows]
        self.caption = caption

    @classmethod
    def from_markdown(cls, name: str, text: str, caption: str) -> Table:
        """Parse a GitHub Markdown table (header, rule, rows) into a :class:`Table`."""
        lines = [ln.strip() for ln in text.strip().splitlines() if ln.strip().startswith("|")]
        cells = [[c.strip() for c in ln.strip("|").split("|")] for ln in lines]
        if len(cells) < 2:
            raise ValueError(f"text holds no Markdown table; found {len(lines)} table lines")
        return cls(name, cells[0], cells[2:], caption)

    def markdown(self) -> str:
        """Render GitHub-flavoured Markdown with the caption above."""
        out = [f"*{self.caption}*", "", "| " + " | ".join(self.header) + " |"]
        out.append("|" + "|".join("---" for _ in self.header) + "|")
        out += ["| " + " | ".join(r) + " |" for r in self.rows]
        return "\n".join(out) + "\n"

    def csv(self) -> str:
        """Render the same table as CSV."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(self.header)
        w.writerows(self.rows)
        return buf.getvalue()


def _collect(
    rows: Iterable[dict[str, Any]], **where: Any
) -> dict[tuple[str, str], dict[str, list[float]]]:
    """``{(label, metric): {group: [values over seeds]}}`` filtered by ``where``."""
    out: dict[tuple[str, str], dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for r in rows:
        if all(_match(r, k, v) for k, v in where.items()):
            out[(r["label"], r["metric"])]["_"].append(r["value"])
    return out


def _match(r: dict[str, Any], k: str, v: Any) -> bool:
    if k == "snr":
        res = r["snr_db_resolved"]
        return res is not None and not math.isnan(res) and abs(float(res) - float(v)) < 1e-9
    if isinstance(v, (set, tuple, list)):
        return r[k] in v
    return bool(r[k] == v)


def _values(rows: Sequence[dict[str, Any]], label: str, metric: str, **where: Any) -> list[float]:
    return [
        r["value"]
        for r in rows
        if r["label"] == label
        and r["metric"] == metric
        and all(_match(r, k, v) for k, v in where.items())
    ]


def _first(
    rows: Sequence[dict[str, Any]], label: str, metrics: Sequence[str], where: dict[str, Any]
) -> list[float]:
    """Values of the first of ``metrics`` that the method reports."""
    for m in metrics:
        v = _values(rows, label, m, **where)
        if v:
            return v
    return []


def _fmt(vals: Sequence[float], *, scale: float = 1.0, digits: int = 3, pm: bool = True) -> str:
    v = np.asarray([x for x in vals if not math.isnan(x)], dtype=float) * scale
    if v.size == 0:
        return "–"
    if np.isinf(v).any():
        fin = v[np.isfinite(v)]
        return "∞" if fin.size == 0 else f"{np.median(v):.{digits}g}*"
    if v.size == 1 or not pm:
        return f"{v.mean():.{digits}f}"
    return f"{v.mean():.{digits}f} ± {v.std(ddof=1):.{digits}f}"


def _labels(rows: Sequence[dict[str, Any]], **where: Any) -> list[str]:
    seen: dict[str, None] = {}
    for r in rows:
        if all(_match(r, k, v) for k, v in where.items()):
            seen.setdefault(r["label"], None)
    return list(seen)


def _family(rows: Sequence[dict[str, Any]], label: str) -> str:
    for r in rows:
        if r["label"] == label:
            return str(r["family"])
    return ""


def _seeds(rows: Sequence[dict[str, Any]], **where: Any) -> int:
    return len({r["seed"] for r in rows if all(_match(r, k, v) for k, v in where.items())})


def _metrics_by_key(rows: Iterable[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Every metric of every job, keyed by job key (a key's metrics are one job's)."""
    out: dict[str, dict[str, float]] = {}
    for r in rows:
        out.setdefault(str(r["key"]), {})[str(r["metric"])] = float(r["value"])
    return out


def _keys(rows: Sequence[dict[str, Any]], label: str | None, **where: Any) -> list[str]:
    """Keys of the jobs of ``label`` (any label if None) under ``where``, in row order."""
    seen: dict[str, None] = {}
    for r in rows:
        if r["metric"] != "accuracy" or (label is not None and r["label"] != label):
            continue
        if all(_match(r, k, v) for k, v in where.items()):
            seen.setdefault(str(r["key"]), None)
    return list(seen)


def _dataset_keys(rows: Sequence[dict[str, Any]], **where: Any) -> list[str]:
    """One job key per data set (preset, condition, SNR, seed) under ``where``.

    A reference score depends on the data alone, so any one job of a data set
    gives it; taking one per data set counts each (seed, record) once.
    """
    seen: dict[tuple[Any, ...], str] = {}
    for r in rows:
        if r["metric"] != "accuracy" or not all(_match(r, k, v) for k, v in where.items()):
            continue
        ds = (r["preset"], r["condition"], r["snr_db_resolved"], r["snr_db"], r["seed"])
        seen.setdefault(ds, str(r["key"]))
    return list(seen.values())


_NO_INTERVAL = Interval(math.nan, math.nan, math.nan)


def interval_of(
    metric: str,
    keys: Sequence[str],
    metrics: Mapping[str, Mapping[str, float]],
    windows: Windows | None = None,
    *,
    seed: int = 0,
) -> Interval | None:
    """Estimate one score over several jobs with its 95 % bootstrap-by-record interval.

    Parameters
    ----------
    metric : str
        A score of :func:`fdi.bench.jobs.window_values` (``accuracy``,
        ``accuracy_detectable``, ``missed_detection_rate``,
        ``recall_class<c>``, ``reference_accuracy``, ...).
    keys : sequence of str
        The jobs (one per seed, typically).
    metrics : mapping
        Job key to its metrics (the tidy rows' ``metric`` and ``value``).
    windows : mapping, optional
        Job key to its decoded per-window outcomes
        (:func:`fdi.bench.results.read_windows`).
    seed : int
        Seed of the pooled resampling (fixed, so tables are reproducible).

    Returns
    -------
    Interval or None
        With the windows of every job: the pooled estimate and the percentile
        interval over the pooled (job, record) clusters (module docstring).
        Else, when every job has the metric and its ``_ci_low``/``_ci_high``
        columns: the mean over the jobs with a finite estimate and interval,
        half-widths combined as ``sqrt(sum h_i^2) / n``.  NaNs when the score
        is undefined (no window in scope, or an unknown detectability index);
        None when neither source gives an interval (no key, or rows without
        the interval columns).
    """
    if not keys:
        return None
    if windows is not None and all(k in windows for k in keys):
        vals, clus = [], []
        for i, k in enumerate(keys):
            w = windows[k]
            got = window_values(metric, w["y"], w["pred"], w["detectability"])
            if got is None:
                return _NO_INTERVAL
            v, mask = got
            vals.append(v)
            clus.append(np.column_stack([np.full(v.size, i), np.asarray(w["record"])[mask]]))
        v = np.concatenate(vals)
        if v.size == 0:
            return _NO_INTERVAL
        _, inv = np.unique(np.concatenate(clus), axis=0, return_inverse=True)
        return bootstrap_interval(v, inv.reshape(-1), n_resamples=BOOTSTRAP_RESAMPLES, seed=seed)
    cols = (metric, f"{metric}_ci_low", f"{metric}_ci_high")
    if not all(all(c in metrics.get(k, {}) for c in cols) for k in keys):
        return None
    trip = np.array([[metrics[k][c] for c in cols] for k in keys], dtype=float)
    trip = trip[np.isfinite(trip).all(axis=1)]
    if trip.shape[0] == 0:
        return _NO_INTERVAL
    n = trip.shape[0]
    est = float(trip[:, 0].mean())
    lo = est - float(np.sqrt(np.sum((trip[:, 0] - trip[:, 1]) ** 2))) / n
    hi = est + float(np.sqrt(np.sum((trip[:, 2] - trip[:, 0]) ** 2))) / n
    return Interval(est, lo, hi)


def _ci(iv: Interval | None, *, digits: int = 3, scale: float = 1.0) -> str:
    """Format ``estimate [low, high]``; bounds one digit shorter from three digits on.

    The bounds keep the estimate's digits where the shorter ones would seem to
    exclude it (``0.999 [0.999, 1.000]``, not ``0.999 [1.00, 1.00]``).
    """
    if iv is None or not math.isfinite(iv.estimate):
        return "–"
    e = iv.estimate * scale
    if not (math.isfinite(iv.low) and math.isfinite(iv.high)):
        return f"{e:.{digits}f}"
    lo, hi = iv.low * scale, iv.high * scale
    bd = digits - 1 if digits >= 3 else digits
    shown = float(f"{e:.{digits}f}")
    if not float(f"{lo:.{bd}f}") <= shown <= float(f"{hi:.{bd}f}"):
        bd = digits  # the shorter bounds would seem to exclude the estimate
    return f"{e:.{digits}f} [{lo:.{bd}f}, {hi:.{bd}f}]"


def _interval_cell(
    rows: Sequence[dict[str, Any]],
    metrics: Mapping[str, Mapping[str, float]],
    windows: Windows | None,
    label: str,
    where: dict[str, Any],
    *,
    metric: str = "accuracy",
    digits: int = 3,
    scale: float = 1.0,
) -> str:
    """Format a score of ``label`` under ``where`` with its interval (else ``mean ± std``)."""
    iv = interval_of(metric, _keys(rows, label, **where), metrics, windows)
    if iv is None:
        return _fmt(_values(rows, label, metric, **where), scale=scale, digits=digits)
    return _ci(iv, digits=digits, scale=scale)


def _undetectable(
    keys: Sequence[str],
    metrics: Mapping[str, Mapping[str, float]],
    windows: Windows | None,
) -> str:
    """Fault windows below the detectability limit, summed over the jobs ("–" if unknown)."""
    if not keys:
        return "–"
    total = 0.0
    for k in keys:
        if windows is not None and k in windows:
            w = windows[k]
            fault = np.asarray(w["y"]) != 0
            d = np.asarray(w["detectability"], dtype=float)
            n = (
                math.nan
                if np.isnan(d[fault]).any()
                else float(np.sum(fault & (d < DETECTABLE_AT)))
            )
        else:
            n = metrics.get(k, {}).get("undetectable_fault_windows", math.nan)
        if not math.isfinite(n):
            return "–"
        total += n
    return str(round(total))


def severity_multiple(preset: str) -> float:
    """Parse the multiple of the detectability limit from a ``severity-<m>`` preset name.

    Parameters
    ----------
    preset : str
        A name such as ``severity-0.3`` or ``severity-100``.

    Returns
    -------
    float
        ``m``, the severity as a multiple of the mode's limit (> 0).

    Raises
    ------
    ParameterError
        If the name is not ``severity-`` followed by a positive finite number.
    """
    prefix = "severity-"
    tail = preset[len(prefix) :] if isinstance(preset, str) and preset.startswith(prefix) else None
    m = math.nan
    if tail and tail.strip() == tail:
        try:
            m = float(tail)
        except ValueError:
            m = math.nan
    if not (math.isfinite(m) and m > 0):
        raise ParameterError(
            f"preset {preset!r} is not a severity preset; expected 'severity-<m>' with m a "
            "positive number (the multiple of the detectability limit), e.g. 'severity-3'"
        )
    return m


def detection_limit(
    multiples: Sequence[float], recalls: Sequence[float], level: float = 0.5
) -> float:
    """Return the multiple at which a recall first reaches ``level``, log-linearly interpolated.

    Between the last multiple below ``level`` and the first one at or above
    it, the recall is taken linear in ``log(multiple)``.

    Parameters
    ----------
    multiples : sequence of float
        Severities (> 0), in any order.
    recalls : sequence of float
        Recall at each multiple; NaN entries are left out.
    level : float
        The recall to reach, in (0, 1].

    Returns
    -------
    float
        The interpolated multiple; ``0.0`` when the smallest measured multiple
        already reaches ``level`` (the limit is below the range), ``inf``
        when none does, NaN when no recall is finite.

    Raises
    ------
    ParameterError
        If the lengths differ, a multiple is not positive and finite, or
        ``level`` is outside (0, 1].
    """
    m = np.asarray(multiples, dtype=float)
    r = np.asarray(recalls, dtype=float)
    if m.ndim != 1 or m.shape != r.shape:
        raise ParameterError(
            f"multiples and recalls must be 1-D of one length; found {m.shape} and {r.shape}"
        )
    if not (np.isfinite(m).all() and (m > 0).all()):
        raise ParameterError(f"multiples must be positive and finite; found {m.tolist()}")
    if not 0.0 < level <= 1.0:
        raise ParameterError(f"level must be in (0, 1]; found {level!r}")
    keep = np.isfinite(r)
    m, r = m[keep], r[keep]
    if m.size == 0:
        return math.nan
    order = np.argsort(m, kind="stable")
    m, r = m[order], r[order]
    hit = np.flatnonzero(r >= level)
    if hit.size == 0:
        return math.inf
    j = int(hit[0])
    if j == 0:
        return 0.0
    x0, x1 = math.log(m[j - 1]), math.log(m[j])
    frac = (level - r[j - 1]) / (r[j] - r[j - 1])
    return float(math.exp(x0 + frac * (x1 - x0)))


def _limit_cell(x: float, lo: float, hi: float) -> str:
    if math.isnan(x):
        return "–"
    if x == 0.0:
        return f"< {lo:g}"
    if math.isinf(x):
        return f"> {hi:g}"
    return f"{x:.2g}"


def records_to_reach(
    rows: Sequence[dict[str, Any]], label: str, target: float = 0.95, study: str = "learning"
) -> str:
    """Smallest number of training records whose mean test accuracy reaches ``target``."""
    n_of = {
        r["key"]: int(r["value"])
        for r in rows
        if r["study"] == study and r["metric"] == "train_records"
    }
    by_n: dict[int, list[float]] = defaultdict(list)
    for r in rows:
        if r["study"] == study and r["label"] == label and r["metric"] == "accuracy":
            by_n[n_of[r["key"]]].append(r["value"])
    if not by_n:
        return "–"
    for n in sorted(by_n):
        if np.mean(by_n[n]) >= target:
            return str(n)
    best_n = max(by_n, key=lambda n: float(np.mean(by_n[n])))
    return f"not reached (best {np.mean(by_n[best_n]):.2f} at {best_n})"


def seed_words(n: int, *, what: str = "") -> str:
    """Say how the numbers of a table come from ``n`` seeds, for its caption.

    Parameters
    ----------
    n : int
        Number of data-set seeds behind the numbers.
    what : str
        The numbers meant (e.g. ``"the other numbers"``); prefixed when given.

    Returns
    -------
    str
        ``"mean ± std over N seeds"`` for several seeds, ``"one seed (no spread
        over seeds)"`` for one, ``"no runs"`` for none; a cell of one seed
        shows its single value, never a ``±``.
    """
    lead = f"{what} " if what else ""
    if n > 1:
        return f"{lead}mean ± std over {n} seeds"
    if n == 1:
        return f"{lead}from 1 seed (no spread over seeds)"
    return f"{lead}no runs" if what else "no runs"


def _ci_words(n: int, windows: Windows | None) -> str:
    """Caption words for accuracy cells with their 95 % interval over ``n`` seeds.

    Several seeds: pooled over the seeds with the per-window outcomes, else the
    mean over seeds with the per-seed half-widths combined; one seed: that
    seed's own bootstrap interval.
    """
    base = "accuracy [95 % bootstrap-by-record interval]"
    if n > 1:
        how = "pooled over" if windows else "mean over"
        return f"{base}, {how} {n} seeds"
    if n == 1:
        return f"{base}, 1 seed"
    return f"{base}, no runs"
