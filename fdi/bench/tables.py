"""The paper's tables, measured: Markdown and CSV from the tidy results alone.

Every accuracy (and in the severity tables the missed-detection fraction)
is shown with a 95 % bootstrap-by-record interval, ``0.912 [0.88, 0.94]``
(:func:`interval_of`).  The tables take the tidy rows of ``results.csv``
and, optionally, ``windows``: the per-window test outcomes of the jobs keyed
by job key (:func:`fdi.bench.results.read_windows`, from ``artefacts.json``;
each row's ``key`` joins them).  With the windows of every job of a cell,
the estimate is pooled over the seeds (correct windows over windows) and the
interval resamples the pooled (seed, test record) clusters, 1000 times
(:func:`fdi.metrics.bootstrap_interval`).  Without them, each job's own
interval (the ``<metric>_ci_low`` and ``_ci_high`` columns of
:func:`fdi.bench.jobs.run_job`) is used: one seed shows it as is, several
show the mean over seeds with the per-seed half-widths combined as for
independent estimates, ``sqrt(sum h_i^2) / n`` on either side.  Rows written
before the interval columns existed show ``mean ± std`` over seeds, as every
other number does (the number of seeds is in the caption); nothing is copied
from the paper except Table 4's literature column, which is labelled as
quoted.

Where the test split carries a detectability index (in multiples of the
Neyman-Pearson limit, :func:`fdi.metrics.detection_probability`), Table 3
also shows the accuracy on the detectable windows and the number of fault
windows below the limit, and a row for the known-signature reference: the
expected accuracy of the ideal detector that knows each fault's signature
and isolates perfectly once it detects, computed from the index alone (one
job per data set and seed supplies it, since it does not depend on the
method).

* :func:`table3` - traditional methods vs the hybrid LSTM-FNN vs the
  model-based diagnosers (the paper's Table 3 comparison, measured);
* :func:`table4` - our measured figures beside the literature the paper quotes;
* :func:`snr_table` - accuracy (and detection delay) vs SNR;
* :func:`learning_table` - accuracy vs number of training records;
* :func:`robustness_table` - nominal vs shifted condition, with the drop;
* :func:`extended_table` - the six-class preset;
* :func:`severity_table` - accuracy and missed fraction vs the fault
  severity (study ``severity``, data sets ``severity-<m>``: the faults at
  ``m`` times their mode's detectability limit, :func:`severity_multiple`);
* :func:`detection_limit_table` - per method and fault class, the multiple of
  the limit at which the class recall reaches 50 % (:func:`detection_limit`).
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

from fdi.exceptions import ParameterError
from fdi.metrics import Interval

__all__ = [
    "LITERATURE",
    "REFERENCE_LABEL",
    "LoopColumn",
    "Table",
    "Windows",
    "detection_limit",
    "detection_limit_table",
    "extended_table",
    "interval_of",
    "learning_table",
    "robustness_table",
    "seed_words",
    "severity_multiple",
    "severity_table",
    "snr_table",
    "summary_table",
    "table3",
    "table4",
]

#: Label of the known-signature reference rows.
REFERENCE_LABEL = "Known-signature reference (upper bound)"

#: Per-window outcomes by job key (:func:`fdi.bench.results.read_windows`).
Windows = Mapping[str, Mapping[str, Any]]

#: Figures the paper quotes from the literature (its Table 4); NOT measured here.
LITERATURE = (
    ("Rossi et al. (quoted)", "97.8", "~25"),
    ("Zhang & Liu (quoted)", "98.1", "8"),
    ("Gupta & Patel (quoted)", "96.5", "5"),
    ("Seed paper, hybrid LSTM-FNN (claimed)", "98.4", "< 15"),
)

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
    from fdi.bench.jobs import BOOTSTRAP_RESAMPLES, window_values
    from fdi.metrics import bootstrap_interval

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
    from fdi.bench.jobs import DETECTABLE_AT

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


def table3(
    rows: Sequence[dict[str, Any]],
    *,
    default_snr: float = 30.0,
    reconfiguration: LoopColumn | Mapping[str, str] | None = None,
    windows: Windows | None = None,
) -> Table:
    """Build the paper's Table 3 comparison, measured (module docstring).

    Parameters
    ----------
    rows : sequence of dict
        Tidy rows (:func:`fdi.bench.results.read_tidy`).
    default_snr : float
        The SNR (dB) of the main columns.
    reconfiguration : LoopColumn or mapping, optional
        The control-reconfiguration column: a :class:`LoopColumn`, or a
        mapping of method label to cell (the methods that ran in the loop).
        Rows without a cell show ``–``; the caption says which diagnosers
        ran in the loop.
    windows : mapping, optional
        Per-window outcomes by job key (:func:`fdi.bench.results.read_windows`).
    """
    where = {"study": "table3", "preset": PAPER_PRESETS, "condition": "nominal"}
    mk = _metrics_by_key(rows)
    labels = _labels(rows, **where)
    if reconfiguration is None or isinstance(reconfiguration, LoopColumn):
        loop = reconfiguration or LoopColumn()
    else:
        loop = LoopColumn(cells=dict(reconfiguration), diagnosers=", ".join(reconfiguration))
    w0 = {**where, "snr": default_snr}
    # The lower-SNR columns take Table 3's own runs at those levels, else the SNR sweep's.
    low_snr = {**where, "study": ("table3", "snr")}
    out = []
    for lab in labels:
        handled = []
        for c in range(4):
            rec = _values(rows, lab, f"recall_class{c}", **w0)
            if c > 0 and rec and np.mean(rec) >= 0.5:
                handled.append(_CLASS_NAMES[c])
        eq12 = _first(rows, lab, ("flops_eq12_window", "flops_eq12"), w0)
        honest = _first(rows, lab, ("flops_honest_window", "flops_honest", "flops"), w0)
        flops = f"{eq12[0]:.3g}" if eq12 else "–"
        flops += f" / {honest[0]:.3g}" if honest else " / –"
        out.append(
            [
                lab,
                _family(rows, lab),
                _interval_cell(rows, mk, windows, lab, w0),
                _interval_cell(rows, mk, windows, lab, w0, metric="accuracy_detectable"),
                _undetectable(_keys(rows, lab, **w0), mk, windows),
                _fmt(_values(rows, lab, "f1_macro", **w0)),
                _fmt(_values(rows, lab, "latency_median_us", **w0), digits=0, pm=False)
                + " / "
                + _fmt(_values(rows, lab, "latency_p99_us", **w0), digits=0, pm=False),
                _interval_cell(rows, mk, windows, lab, {**low_snr, "snr": 20.0}),
                _interval_cell(rows, mk, windows, lab, {**low_snr, "snr": 10.0}),
                ", ".join(handled) or "none",
                loop.cells.get(lab, "–"),
                flops,
                records_to_reach(rows, lab),
            ]
        )
    for lab, fam, cell in loop.extra:
        out.append([lab, fam, *["–"] * 8, cell, "–", "–"])
    ref = _reference_row(rows, mk, windows, where, default_snr, low_snr)
    if ref is not None:
        out.append(ref)
    n = _seeds(rows, **where)
    return Table(
        "table3",
        [
            "Method",
            "Family",
            f"Accuracy ({default_snr:g} dB)",
            "Accuracy on detectable windows",
            "Undetectable fault windows",
            "Macro-F1",
            "Latency median / p99 (µs)",
            "Accuracy 20 dB",
            "Accuracy 10 dB",
            "Fault types handled (recall ≥ 0.5)",
            "Control reconfiguration",
            "FLOPs (eq. 12 / all ops)",
            "Records to 95 % accuracy",
        ],
        out,
        f"Table 3, measured: paper preset, test split by record, {_ci_words(n, windows)}; "
        f"{seed_words(n, what='other numbers')}. Detectable windows: the healthy ones and the "
        "fault windows whose detectability index is at least 1 (the ideal known-signature "
        "detector finds them with at least 50 % probability at 1e-3 false alarms per "
        "window); undetectable fault windows: those below it, summed over seeds. "
        f"{REFERENCE_LABEL}: that detector's expected accuracy with perfect isolation, from "
        "the index alone. The 20 and 10 dB columns pool Table 3's and the SNR sweep's runs "
        "at those levels. Latency: one window, warm process, perf_counter_ns. " + loop.caption(),
    )


def _reference_row(
    rows: Sequence[dict[str, Any]],
    mk: Mapping[str, Mapping[str, float]],
    windows: Windows | None,
    where: dict[str, Any],
    default_snr: float,
    low_snr: dict[str, Any],
) -> list[str] | None:
    """Table 3's known-signature reference row; None when no index is known.

    Its 20 and 10 dB cells take the data sets of the methods' cells at those
    levels (``low_snr``: Table 3's and the SNR sweep's).
    """

    def ref(metric: str, snr: float, scope: dict[str, Any] = where) -> Interval | None:
        return interval_of(metric, _dataset_keys(rows, **scope, snr=snr), mk, windows)

    main = ref("reference_accuracy", default_snr)
    if main is None or not math.isfinite(main.estimate):
        return None
    handled = []
    for c in range(1, 4):
        rc = ref(f"reference_recall_class{c}", default_snr)
        if rc is None:  # old rows: the per-class recall column only
            vals = [
                mk[k][f"reference_recall_class{c}"]
                for k in _dataset_keys(rows, **where, snr=default_snr)
                if f"reference_recall_class{c}" in mk.get(k, {})
            ]
            rc = Interval(float(np.mean(vals)), math.nan, math.nan) if vals else None
        if rc is not None and rc.estimate >= 0.5:
            handled.append(_CLASS_NAMES[c])
    return [
        REFERENCE_LABEL,
        "reference",
        _ci(main),
        _ci(ref("reference_accuracy_detectable", default_snr)),
        _undetectable(_dataset_keys(rows, **where, snr=default_snr), mk, windows),
        "–",
        "–",
        _ci(ref("reference_accuracy", 20.0, low_snr)),
        _ci(ref("reference_accuracy", 10.0, low_snr)),
        ", ".join(handled) or "none",
        "–",
        "–",
        "–",
    ]


def table4(
    rows: Sequence[dict[str, Any]], *, default_snr: float = 30.0, windows: Windows | None = None
) -> Table:
    """Put our measured accuracy and latency beside the literature the paper quotes."""
    where = {
        "study": "table3",
        "preset": PAPER_PRESETS,
        "condition": "nominal",
        "snr": default_snr,
    }
    mk = _metrics_by_key(rows)
    out = []
    for lab in _labels(rows, **where):
        out.append(
            [
                f"{lab} (measured here)",
                _interval_cell(rows, mk, windows, lab, where, scale=100.0, digits=1),
                _fmt(
                    _values(rows, lab, "latency_median_us", **where),
                    scale=1e-3,
                    digits=2,
                    pm=False,
                ),
            ]
        )
    out += [list(r) for r in LITERATURE]
    return Table(
        "table4",
        ["Study / method", "Accuracy (%)", "Response (ms)"],
        out,
        "Table 4: rows marked (quoted) or (claimed) are copied from the seed paper and were NOT "
        "measured here; measured rows: accuracy [95 % bootstrap-by-record interval] and "
        "per-window decision latency on this machine.",
    )


def snr_table(
    rows: Sequence[dict[str, Any]], *, metric: str = "accuracy", windows: Windows | None = None
) -> Table:
    """Tabulate accuracy (or another metric) vs SNR: a row per method, a column per level.

    The accuracy cells carry their 95 % bootstrap-by-record interval and,
    where the detectability index is known, a last row gives the
    known-signature reference's accuracy.
    """
    where = {"study": "snr", "preset": PAPER_PRESETS, "condition": "nominal"}
    mk = _metrics_by_key(rows)
    levels = sorted(
        {
            float(r["snr_db_resolved"])
            for r in rows
            if _match(r, "study", "snr") and r["snr_db_resolved"] is not None
        },
        reverse=True,
    )
    out = []
    labels = _labels(rows, **where)
    # Delays in milliseconds, rates and accuracies as fractions.
    scale, digits = (1e3, 1) if metric.endswith("_s") else (1.0, 2)
    for lab in labels:
        if metric == "accuracy":
            cells = [
                _interval_cell(rows, mk, windows, lab, {**where, "snr": s}, digits=digits)
                for s in levels
            ]
        else:
            cells = [
                _fmt(_values(rows, lab, metric, **where, snr=s), scale=scale, digits=digits)
                for s in levels
            ]
        out.append([lab, *cells])
    what = _METRIC_WORDS.get(metric, metric)
    if metric == "accuracy" and labels:
        refs = [
            interval_of("reference_accuracy", _dataset_keys(rows, **where, snr=s), mk, windows)
            for s in levels
        ]
        if any(r is not None and math.isfinite(r.estimate) for r in refs):
            out.append([REFERENCE_LABEL, *(_ci(r, digits=digits) for r in refs)])
        what += " [95 % bootstrap-by-record interval]"
    if metric == "delay_median_s" and labels:
        # The yardstick depends on the data only: one value per (level, seed).
        ref = []
        for s in levels:
            per_seed = {
                r["seed"]: r["value"]
                for r in rows
                if r["metric"] == "reference_delay_median_s"
                and all(_match(r, k, v) for k, v in {**where, "snr": s}.items())
            }
            ref.append(_fmt(list(per_seed.values()), scale=scale, digits=digits))
        out.append(["Reference detector (knows the fault)", *ref])
        what += (
            " (ms; end of the first window after the onset called faulty; read it with the "
            "false-alarm table: a method that calls everything faulty has no delay; "
            "∞: the median record is never detected)"
        )
    n = _seeds(rows, **where)
    if metric == "accuracy":
        how = _ci_words(n, windows).removeprefix("accuracy [95 % bootstrap-by-record interval], ")
    else:
        how = seed_words(n)
    return Table(
        f"snr_{metric}",
        ["Method"] + [f"{s:g} dB" for s in levels],
        out,
        f"SNR sweep: {what} on the paper test split, trained and tested at each level, {how}.",
    )


_METRIC_WORDS = {
    "accuracy": "accuracy",
    "delay_median_s": "median detection delay",
    "false_alarm_rate": "false-alarm rate (healthy test windows called faulty)",
}


def learning_table(rows: Sequence[dict[str, Any]], *, windows: Windows | None = None) -> Table:
    """Tabulate accuracy [95 % interval] vs the number of training records."""
    where = {"study": "learning"}
    mk = _metrics_by_key(rows)
    sizes: set[int] = set()
    keys: dict[tuple[str, int], list[str]] = defaultdict(list)
    acc: dict[tuple[str, int], list[float]] = defaultdict(list)
    keyed = {(r["key"], r["metric"]): r["value"] for r in rows if r["study"] == "learning"}
    for r in rows:
        if r["study"] == "learning" and r["metric"] == "accuracy":
            n = int(keyed[(r["key"], "train_records")])
            sizes.add(n)
            acc[(r["label"], n)].append(r["value"])
            keys[(r["label"], n)].append(str(r["key"]))

    def cell(lab: str, n: int) -> str:
        iv = interval_of("accuracy", keys.get((lab, n), []), mk, windows)
        return _fmt(acc.get((lab, n), []), digits=2) if iv is None else _ci(iv, digits=2)

    cols = sorted(sizes)
    out = [[lab] + [cell(lab, n) for n in cols] for lab in _labels(rows, **where)]
    return Table(
        "learning_curve",
        ["Method"] + [f"{n} records" for n in cols],
        out,
        f"Learning curve: test {_ci_words(_seeds(rows, **where), windows)}, vs training records.",
    )


def robustness_table(rows: Sequence[dict[str, Any]], *, windows: Windows | None = None) -> Table:
    """Compare nominal and shifted conditions (unseen motor ±10 %, load profile).

    The change column is new minus baseline, as every change in the report:
    the mean shifted accuracy minus the mean nominal one over seeds, so a
    negative change is a loss of accuracy under the shift.
    """
    where = {"study": "robustness"}
    mk = _metrics_by_key(rows)
    out = []
    for lab in _labels(rows, **where):
        nom = _values(rows, lab, "accuracy", study="robustness", condition="nominal")
        sh = _values(rows, lab, "accuracy", study="robustness", condition="shifted")
        change = (np.mean(sh) - np.mean(nom)) if nom and sh else math.nan
        out.append(
            [
                lab,
                _interval_cell(rows, mk, windows, lab, {**where, "condition": "nominal"}),
                _interval_cell(rows, mk, windows, lab, {**where, "condition": "shifted"}),
                "–" if math.isnan(change) else f"{change:+.3f}",
            ]
        )
    n = _seeds(rows, **where)
    over = " of the means over seeds" if n > 1 else ""
    return Table(
        "robustness",
        ["Method", "Accuracy nominal", "Accuracy shifted", "Change (shifted − nominal)"],
        out,
        f"Robustness: paper preset, shifted test records, {_ci_words(n, windows)}; "
        f"change: shifted minus nominal accuracy{over} (new − baseline; negative = worse "
        "under the shift).",
    )


def extended_table(rows: Sequence[dict[str, Any]], *, windows: Windows | None = None) -> Table:
    """Tabulate the six-class preset: accuracy [95 % interval], macro-F1, per-class recall."""
    where = {"study": "extended", "preset": "extended"}
    mk = _metrics_by_key(rows)
    n = _seeds(rows, **where)
    out = []
    for lab in _labels(rows, **where):
        out.append(
            [
                lab,
                _interval_cell(rows, mk, windows, lab, where),
                _fmt(_values(rows, lab, "f1_macro", **where)),
            ]
            + [_fmt(_values(rows, lab, f"recall_class{c}", **where), digits=2) for c in range(6)]
        )
    return Table(
        "extended",
        ["Method", "Accuracy", "Macro-F1"] + [f"recall {c}" for c in _CLASS_NAMES],
        out,
        f"Extended preset (six classes, 25 % concurrent faults), "
        f"{_ci_words(n, windows)}; {seed_words(n, what='the others')}.",
    )


def _severity_groups(rows: Sequence[dict[str, Any]]) -> dict[float, set[str]]:
    """Multiple of the limit to the presets of study ``severity`` that carry it."""
    out: dict[float, set[str]] = defaultdict(set)
    for r in rows:
        if r["study"] == "severity":
            out[severity_multiple(str(r["preset"]))].add(str(r["preset"]))
    return dict(sorted(out.items()))


def _severity_caption(rows: Sequence[dict[str, Any]], what: str) -> str:
    snrs = sorted(
        {
            "none" if r["snr_db_resolved"] is None else f"{float(r['snr_db_resolved']):g} dB"
            for r in rows
            if r["study"] == "severity"
        }
    )
    return (
        f"Severity sweep (data sets severity-<m>: each fault at m times the detectability "
        f"limit of its mode; SNR {', '.join(snrs) or '–'}; "
        f"{_seed_count(_seeds(rows, study='severity'))}): {what}"
    )


def _seed_count(n: int) -> str:
    return f"{n} seed" if n == 1 else f"{n} seeds"


def severity_table(rows: Sequence[dict[str, Any]], *, windows: Windows | None = None) -> Table:
    """Tabulate accuracy and the missed fraction vs the severity multiple, per method.

    Two rows per method: the accuracy and the fraction of fault windows
    called healthy (``missed_detection_rate``), each with its 95 %
    bootstrap-by-record interval, one column per multiple of the limit
    (study ``severity``); then the same two rows for the known-signature
    reference, from the detectability index alone.

    Parameters
    ----------
    rows : sequence of dict
        Tidy rows; those of study ``severity`` are used (their presets must
        be ``severity-<m>``, :func:`severity_multiple`).
    windows : mapping, optional
        Per-window outcomes by job key (:func:`fdi.bench.results.read_windows`).
    """
    groups = _severity_groups(rows)
    mk = _metrics_by_key(rows)
    quantities = (("accuracy", "accuracy"), ("missed_detection_rate", "missed (fault → healthy)"))
    out = []
    for lab in _labels(rows, study="severity"):
        for metric, words in quantities:
            out.append(
                [lab, words]
                + [
                    _interval_cell(
                        rows,
                        mk,
                        windows,
                        lab,
                        {"study": "severity", "preset": pr},
                        metric=metric,
                        digits=2,
                    )
                    for pr in groups.values()
                ]
            )
    for metric, words in quantities:
        ivs = [
            interval_of(
                f"reference_{metric}",
                _dataset_keys(rows, study="severity", preset=pr),
                mk,
                windows,
            )
            for pr in groups.values()
        ]
        if any(iv is not None and math.isfinite(iv.estimate) for iv in ivs):
            out.append([REFERENCE_LABEL, words, *(_ci(iv, digits=2) for iv in ivs)])
    return Table(
        "severity",
        ["Method", "Quantity"] + [f"{m:g}×" for m in groups],
        out,
        _severity_caption(
            rows,
            "accuracy and the fraction of fault windows called healthy, each with its 95 % "
            "bootstrap-by-record interval"
            + (", pooled over seeds" if windows and _seeds(rows, study="severity") > 1 else "")
            + f"; {REFERENCE_LABEL}: the ideal known-signature detector at 1e-3 false alarms "
            "per window, perfect isolation once it detects.",
        ),
    )


def detection_limit_table(
    rows: Sequence[dict[str, Any]], *, windows: Windows | None = None, level: float = 0.5
) -> Table:
    """Tabulate, per method and fault class, the multiple at which the class recall reaches 50 %.

    The recall of each fault class at each measured multiple (pooled over
    seeds when the windows are given, else the mean over seeds) is
    interpolated log-linearly (:func:`detection_limit`); ``< m_min`` when the
    smallest multiple already reaches the level, ``> m_max`` when none does.
    The reference row applies the same to the known-signature detector's
    expected recall, computed from the index: 1 by construction of the
    severity data sets, so it checks them.

    Parameters
    ----------
    rows : sequence of dict
        Tidy rows of study ``severity`` (presets ``severity-<m>``).
    windows : mapping, optional
        Per-window outcomes by job key.
    level : float
        The recall to reach.
    """
    groups = _severity_groups(rows)
    mk = _metrics_by_key(rows)
    classes = sorted(
        {
            int(str(r["metric"]).removeprefix("recall_class"))
            for r in rows
            if r["study"] == "severity" and str(r["metric"]).startswith("recall_class")
        }
        - {0}
    )
    ms = list(groups)
    lo, hi = (min(ms), max(ms)) if ms else (math.nan, math.nan)

    def limit(metric: str, key_sets: list[list[str]]) -> str:
        rec = []
        for ks in key_sets:
            iv = interval_of(metric, ks, mk, windows)
            if iv is None:  # rows without windows: the mean of the column
                vals = [mk[k][metric] for k in ks if metric in mk.get(k, {})]
                rec.append(float(np.nanmean(vals)) if np.isfinite(vals).any() else math.nan)
            else:
                rec.append(iv.estimate)
        return _limit_cell(detection_limit(ms, rec, level), lo, hi)

    out = []
    for lab in _labels(rows, study="severity"):
        ks = [_keys(rows, lab, study="severity", preset=pr) for pr in groups.values()]
        out.append([lab] + [limit(f"recall_class{c}", ks) for c in classes])
    ref_ks = [_dataset_keys(rows, study="severity", preset=pr) for pr in groups.values()]
    ref = [limit(f"reference_recall_class{c}", ref_ks) for c in classes]
    if any(c != "–" for c in ref):
        out.append([REFERENCE_LABEL, *ref])
    names = [_CLASS_NAMES[c] if c < len(_CLASS_NAMES) else f"class {c}" for c in classes]
    return Table(
        "detection_limit",
        ["Method", *names],
        out,
        _severity_caption(
            rows,
            f"the multiple of the detectability limit at which each fault class's recall "
            f"reaches {100 * level:g} %, interpolated log-linearly between the measured "
            f"multiples ({', '.join(f'{m:g}' for m in ms) or '–'}); the reference row, computed "
            "the same way from the detectability index, is 1 where the data sets put the "
            "faults at the stated multiple (a check).",
        ),
    )


def summary_table(rows: Sequence[dict[str, Any]], *, windows: Windows | None = None) -> Table:
    """One line per method over all of a suite's jobs (what ``fdi bench`` prints)."""
    metrics = (
        ("f1_macro", "Macro-F1", 1.0, 3),
        ("false_alarm_rate", "FAR", 1.0, 3),
        ("missed_detection_rate", "MDR", 1.0, 3),
        ("latency_median_us", "Latency (µs)", 1.0, 0),
        ("train_time_s", "Train (s)", 1.0, 2),
    )
    mk = _metrics_by_key(rows)
    out = []
    for lab in _labels(rows):
        out.append(
            [
                lab,
                str(len({r["key"] for r in rows if r["label"] == lab})),
                _interval_cell(rows, mk, windows, lab, {}),
            ]
            + [_fmt(_values(rows, lab, m), scale=s, digits=d) for m, _, s, d in metrics]
        )
    return Table(
        "summary",
        ["Method", "Jobs", "Accuracy"] + [h for _, h, _, _ in metrics],
        out,
        "Over every job of the suite (all presets, SNR levels and seeds): accuracy "
        "[95 % bootstrap-by-record interval], the others mean ± std.",
    )
