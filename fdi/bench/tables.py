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

Table 3 has two latency columns, both median / p99 of ``perf_counter_ns``
in a warm process: per window (``predict_proba`` on one whole window) and
per sample (one ``update(x_t)`` of the streaming API, a decision at every
new sample); a method without that API shows ``n/a`` there
(:data:`STREAM_NA`).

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

import math
from collections import defaultdict
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from fdi.bench.cells import (
    _CLASS_NAMES,
    PAPER_PRESETS,
    REFERENCE_LABEL,
    LoopColumn,
    Table,
    Windows,
    _ci,
    _ci_words,
    _dataset_keys,
    _family,
    _first,
    _fmt,
    _interval_cell,
    _keys,
    _labels,
    _limit_cell,
    _match,
    _metrics_by_key,
    _seeds,
    _undetectable,
    _values,
    detection_limit,
    interval_of,
    records_to_reach,
    seed_words,
    severity_multiple,
)
from fdi.metrics import Interval

__all__ = [
    "LITERATURE",
    "REFERENCE_LABEL",
    "STREAM_NA",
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


#: Figures the paper quotes from the literature (its Table 4); NOT measured here.
LITERATURE = (
    ("Rossi et al. (quoted)", "97.8", "~25"),
    ("Zhang & Liu (quoted)", "98.1", "8"),
    ("Gupta & Patel (quoted)", "96.5", "5"),
    ("Seed paper, hybrid LSTM-FNN (claimed)", "98.4", "< 15"),
)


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
                _stream_cell(rows, lab, w0),
                _interval_cell(rows, mk, windows, lab, {**low_snr, "snr": 20.0}),
                _interval_cell(rows, mk, windows, lab, {**low_snr, "snr": 10.0}),
                ", ".join(handled) or "none",
                loop.cells.get(lab, "–"),
                flops,
                records_to_reach(rows, lab),
            ]
        )
    for lab, fam, cell in loop.extra:
        out.append([lab, fam, *["–"] * 9, cell, "–", "–"])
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
            "Per-window latency median / p99 (µs)",
            "Per-sample latency median / p99 (µs)",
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
        "at those levels. Latency: perf_counter_ns around one decision in a warm process, median "
        "/ p99 over the calls, mean over seeds; per window: predict_proba on one whole window "
        "(what a window classifier costs per decision); per sample: one update(x_t) of the "
        "streaming API after reset_stream(), fed the samples of consecutive test windows one at "
        "a time (the first window untimed), i.e. the cost of a new decision at every sample "
        "(the model-based diagnosers recompute their last window there, so their two columns "
        f"are close); {STREAM_NA}: the method has no per-sample path (no reset_stream/update) "
        "and decides on whole windows only; –: not measured. " + loop.caption(),
    )


#: Table 3's per-sample latency cell of a method without the streaming API.
STREAM_NA = "n/a"


def _stream_cell(rows: Sequence[dict[str, Any]], label: str, where: dict[str, Any]) -> str:
    """Per-sample latency ``median / p99`` (µs), ``n/a`` without the API, ``–`` unmeasured.

    ``n/a`` needs the jobs' ``has_stream_api = 0``: rows without that metric
    (latency off, or written before it existed) were not measured.
    """
    med = _values(rows, label, "stream_latency_median_us", **where)
    if med:
        p99 = _values(rows, label, "stream_latency_p99_us", **where)
        return _fmt(med, digits=0, pm=False) + " / " + _fmt(p99, digits=0, pm=False)
    if any(v == 0.0 for v in _values(rows, label, "has_stream_api", **where)):
        return STREAM_NA
    return "–"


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
