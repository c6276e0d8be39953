"""Severity sweep: accuracy and missed fraction vs the fault severity, per method.

Study ``severity``: the methods run on the data sets ``severity-<m>``, each
fault at ``m`` times the detectability limit of its mode (1 = the ideal
known-signature detector finds it with 50 % probability at 1e-3 false alarms
per window; :func:`fdi.bench.tables.severity_multiple` reads ``m``).  Left:
test accuracy; right: the fraction of fault windows called healthy.  The x
axis is the multiple (log scale).  Each method's line is its estimate pooled
over the seeds, the band its 95 % bootstrap-by-record interval
(:func:`fdi.bench.tables.interval_of`: from the per-window outcomes in
``artefacts.json`` when present, else the per-job interval columns); the
black line is the known-signature reference computed from the detectability
index alone.  The dotted line marks the limit (1x).

The study is optional: a results folder without it gives no figure and no
warning.
"""

from __future__ import annotations

import contextlib
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from fdi.bench.jobs import window_data
from fdi.bench.tables import REFERENCE_LABEL, interval_of, severity_multiple
from fdi.exceptions import ParameterError
from fdi.plotting import house_style, new_figure, save_figure
from paper_figures._common import (
    MissingData,
    ResultsFolder,
    Run,
    by_label,
    cli,
    prepare_out_dir,
    run_figure,
)

__all__ = ["STEM", "STUDY", "draw", "main", "make", "severity_curve"]

STEM = "severity"
STUDY = "severity"
_QUANTITIES = (
    ("accuracy", "test accuracy"),
    ("missed_detection_rate", "fault windows called healthy"),
)


def _multiple(run: Run) -> float:
    try:
        return severity_multiple(run.preset)
    except ParameterError as exc:
        raise MissingData(str(exc)) from exc


def _windows(runs: list[Run]) -> dict[str, dict[str, Any]]:
    out = {}
    for r in runs:
        try:
            w = window_data(r.artefacts.get("windows"))
        except ParameterError:
            w = None
        if w is not None:
            out[r.key] = w
    return out


def severity_curve(
    runs: list[Run], metric: str, windows: dict[str, dict[str, Any]] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Multiples (ascending) and, for each, ``(estimate, low, high)`` of one score.

    Parameters
    ----------
    runs : list of Run
        Runs of the severity study (one method, or one run per data set for
        a reference score).
    metric : str
        A score of :func:`fdi.bench.jobs.window_values` (``accuracy``,
        ``missed_detection_rate``, ``reference_accuracy``, ...).
    windows : dict, optional
        Decoded per-window outcomes by job key.

    Returns
    -------
    x : ndarray of shape (n,)
        The multiples with a finite estimate.
    est : ndarray of shape (n, 3)
        Estimate, low and high bound (NaN bounds where no interval is known).
    """
    metrics = {r.key: r.metrics for r in runs}
    by_m: dict[float, list[str]] = {}
    for r in runs:
        by_m.setdefault(_multiple(r), []).append(r.key)
    xs, vals = [], []
    for m in sorted(by_m):
        iv = interval_of(metric, by_m[m], metrics, windows)
        if iv is None:  # rows without intervals: the mean over seeds
            v = [metrics[k][metric] for k in by_m[m] if metric in metrics[k]]
            v = [x for x in v if math.isfinite(x)]
            trip = (float(np.mean(v)), math.nan, math.nan) if v else (math.nan,) * 3
        else:
            trip = (iv.estimate, iv.low, iv.high)
        if math.isfinite(trip[0]):
            xs.append(m)
            vals.append(trip)
    return np.asarray(xs, dtype=float), np.asarray(vals, dtype=float).reshape(-1, 3)


def _one_per_dataset(runs: list[Run]) -> list[Run]:
    seen: dict[tuple[Any, ...], Run] = {}
    for r in runs:
        seen.setdefault((r.preset, r.condition, r.snr, r.seed), r)
    return list(seen.values())


def draw(folder: ResultsFolder, out_dir: Path) -> list[Path]:
    """Draw the severity sweep into ``out_dir``; return the PNG and PDF ([] without the study)."""
    from matplotlib.ticker import FuncFormatter, NullFormatter, PercentFormatter

    runs = folder.runs(STUDY)
    if not runs:
        return []
    # Without artefacts.json, the per-job interval columns only.
    with contextlib.suppress(MissingData):
        runs = folder.runs(STUDY, with_artefacts=True)
    windows = _windows(runs)
    groups = by_label(runs)
    n_seeds = len({r.seed for r in runs})
    refs = _one_per_dataset(runs)
    with house_style():
        fig, axes = new_figure(1, 2, figsize=(13.5, 4.6))
        try:
            xs_all: list[float] = []
            for ax, (metric, words) in zip(axes, _QUANTITIES, strict=True):
                for lab, rs in groups.items():
                    st = folder.style(lab)
                    x, v = severity_curve(rs, metric, windows)
                    if not x.size:
                        continue
                    ax.plot(x, v[:, 0], **st.line_kwargs(), label=lab)
                    band = np.isfinite(v[:, 1:]).all(axis=1)
                    if band.any():
                        ax.fill_between(
                            x[band], v[band, 1], v[band, 2], color=st.color, alpha=0.13, lw=0
                        )
                    xs_all += x.tolist()
                x, v = severity_curve(refs, f"reference_{metric}", windows)
                if x.size:
                    ax.plot(
                        x,
                        v[:, 0],
                        color="k",
                        lw=2.0,
                        marker="*",
                        markersize=7,
                        label=REFERENCE_LABEL,
                        zorder=5,
                    )
                    band = np.isfinite(v[:, 1:]).all(axis=1)
                    if band.any():
                        ax.fill_between(
                            x[band], v[band, 1], v[band, 2], color="k", alpha=0.10, lw=0
                        )
                    xs_all += x.tolist()
                ax.axvline(1.0, color="0.3", ls=":", lw=1.0, label="detectability limit (1×)")
                ax.set_xscale("log")
                ax.set_ylim(-0.02, 1.02)
                ax.yaxis.set_major_formatter(PercentFormatter(xmax=1.0))
                ax.set_xlabel("fault severity (multiple of the detectability limit, log scale)")
                ax.set_ylabel(words)
                ax.set_title(f"{words} vs severity")
            if not xs_all:
                raise MissingData(f"results.csv has no accuracy of study {STUDY!r}")
            ticks = sorted(set(xs_all) | {1.0})
            for ax in axes:
                ax.set_xticks(ticks)
                ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
                ax.xaxis.set_minor_formatter(NullFormatter())
            axes[0].legend(loc="lower right", ncols=2 if len(groups) > 5 else 1)
            spread = (
                f"pooled over {n_seeds} seeds" if n_seeds > 1 else "one seed"
            ) + ", band 95 % bootstrap-by-record interval"
            fig.suptitle(f"Severity sweep (study {STUDY}; {spread})")
            fig.tight_layout()
            return save_figure(fig, out_dir, STEM)
        finally:
            fig.clear()


def make(results_dir: str | os.PathLike[str], out_dir: str | os.PathLike[str]) -> list[Path]:
    """Write ``severity.png``/``.pdf`` to ``out_dir``; [] without the severity study.

    Parameters
    ----------
    results_dir : path-like
        Results folder (``results.csv``, optionally ``artefacts.json``).
    out_dir : path-like
        Output folder (created).

    Returns
    -------
    list of pathlib.Path
        The written files.
    """
    folder = ResultsFolder(results_dir)
    return run_figure(STEM, draw, folder, prepare_out_dir(out_dir))


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python -m paper_figures.severity RESULTS_DIR [--out DIR]``."""
    return cli(make, f"python -m paper_figures.{STEM}", (__doc__ or STEM).partition("\n")[0], argv)


if __name__ == "__main__":
    raise SystemExit(main())
