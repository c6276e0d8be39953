"""Figure 10: confusion matrix with the row (recall) and column (precision) percentages.

Study ``table3`` at 30 dB.  The method with the best accuracy (mean over the
seeds present) is drawn, and the LSTM-FNN beside it when that is another
method; each matrix is the seed-0 run's (the smallest seed present if 0 is
not).  Rows are the true class, columns the predicted class (scikit-learn's
layout; the paper's MATLAB plot has them transposed).  Each cell shows the
count and its share of all test windows; the right margin gives each true
class's recall and miss rate, the bottom margin each predicted class's
precision and false-discovery rate, the corner the overall accuracy and
error, as in MATLAB's ``plotconfusion``.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fdi.exceptions import ShapeError
from fdi.faults import CLASS_NAMES
from fdi.plotting import house_style, new_figure, save_figure
from paper_figures._common import (
    MissingData,
    ResultsFolder,
    Run,
    by_label,
    cli,
    prepare_out_dir,
    run_figure,
    spread,
)

__all__ = ["SEED", "SNR_DB", "STEM", "confusion_margins", "draw", "main", "make", "pick_methods"]


def _class_name(c: int) -> str:
    """Return the name of class ``c`` (:data:`fdi.faults.CLASS_NAMES`), else ``class c``."""
    return CLASS_NAMES[c] if 0 <= c < len(CLASS_NAMES) else f"class {c}"


STEM = "fig10_confusion"
SNR_DB = 30.0
SEED = 0


def confusion_margins(
    cm: ArrayLike,
) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    r"""Recall per true class, precision per predicted class and accuracy of a confusion matrix.

    With rows the true and columns the predicted class, recall is
    :math:`C_{ii} / \sum_j C_{ij}` and precision :math:`C_{jj} / \sum_i C_{ij}`
    (Sokolova & Lapalme 2009, Table 3); accuracy is the trace over the total
    (the paper's eq. 13).  An empty row or column gives NaN.

    Parameters
    ----------
    cm : array_like of shape (n_classes, n_classes)
        Counts; rows are the true class.

    Returns
    -------
    recall : ndarray of shape (n_classes,)
    precision : ndarray of shape (n_classes,)
    accuracy : float
    """
    c = np.asarray(cm, dtype=float)
    if c.ndim != 2 or c.shape[0] != c.shape[1] or c.shape[0] == 0:
        raise ShapeError(f"cm must be a square (n_classes, n_classes) array; found {c.shape}")
    if not np.all(np.isfinite(c)) or np.any(c < 0):
        raise ShapeError("cm must hold finite non-negative counts")
    d = np.diag(c)
    rows, cols, tot = c.sum(axis=1), c.sum(axis=0), c.sum()
    with np.errstate(invalid="ignore", divide="ignore"):
        recall = np.where(rows > 0, d / np.where(rows > 0, rows, 1), np.nan)
        precision = np.where(cols > 0, d / np.where(cols > 0, cols, 1), np.nan)
    acc = float(d.sum() / tot) if tot > 0 else math.nan
    return recall, precision, acc


def pick_methods(runs: list[Run]) -> list[tuple[str, float, int]]:
    """Pick the label with the best mean accuracy, then the best LSTM-FNN label if different.

    Returns
    -------
    list of (label, mean accuracy, number of seeds)
    """
    stats = []
    for label, rs in by_label(runs).items():
        mean = spread([r.metrics.get("accuracy", math.nan) for r in rs])[0]
        if math.isfinite(mean):
            stats.append((label, mean, len(rs), rs[0].method))
    if not stats:
        return []
    best = max(stats, key=lambda s: s[1])
    out = [best[:3]]
    lstm = [s for s in stats if s[3] == "lstm-fnn"]
    if lstm:
        bl = max(lstm, key=lambda s: s[1])
        if bl[0] != best[0]:
            out.append(bl[:3])
    return out


def _draw_matrix(ax: Any, cm: NDArray[np.float64], names: list[str]) -> None:
    import matplotlib

    n = cm.shape[0]
    recall, precision, acc = confusion_margins(cm)
    tot = cm.sum()
    rows = cm.sum(axis=1)
    greens, reds = matplotlib.colormaps["Greens"], matplotlib.colormaps["Reds"]
    fs_main = 9 if n <= 4 else 7.5
    fs_pct = 7 if n <= 4 else 6

    def pct(x: float) -> str:
        return "-" if not math.isfinite(x) else f"{100 * x:.1f}%"

    for i in range(n):
        for j in range(n):
            share = cm[i, j] / rows[i] if rows[i] > 0 else 0.0
            cmap = greens if i == j else reds
            color = cmap(0.12 + 0.7 * share) if cm[i, j] > 0 else (1, 1, 1, 1)
            ax.add_patch(matplotlib.patches.Rectangle((j, i), 1, 1, fc=color, ec="0.6", lw=0.5))
            dark = share > 0.55
            ax.text(
                j + 0.5,
                i + 0.42,
                f"{int(cm[i, j])}",
                ha="center",
                va="center",
                fontsize=fs_main,
                weight="bold",
                color="white" if dark else "black",
            )
            ax.text(
                j + 0.5,
                i + 0.72,
                pct(cm[i, j] / tot if tot else math.nan),
                ha="center",
                va="center",
                fontsize=fs_pct,
                color="white" if dark else "0.25",
            )
    margins = [((n, i), recall[i]) for i in range(n)]
    margins += [((j, n), precision[j]) for j in range(n)]
    margins.append(((n, n), acc))
    for (x, y), v in margins:
        corner = x == n and y == n
        ax.add_patch(
            matplotlib.patches.Rectangle(
                (x, y), 1, 1, fc="0.78" if corner else "0.9", ec="0.6", lw=0.5
            )
        )
        ax.text(
            x + 0.5,
            y + 0.38,
            pct(v),
            ha="center",
            va="center",
            fontsize=fs_pct + 0.5,
            color="#1a7f37",
            weight="bold",
        )
        ax.text(
            x + 0.5,
            y + 0.68,
            pct(1 - v) if math.isfinite(v) else "-",
            ha="center",
            va="center",
            fontsize=fs_pct,
            color="#b42318",
        )
    ax.set_xlim(0, n + 1)
    ax.set_ylim(n + 1, 0)
    ax.set_aspect("equal")
    ax.grid(False)
    ax.set_xticks(np.arange(n + 1) + 0.5)
    ax.set_xticklabels([*names, "recall"], rotation=30, ha="right")
    ax.set_yticks(np.arange(n + 1) + 0.5)
    ax.set_yticklabels([*names, "precision"])
    ax.tick_params(length=0)
    for side in ("top", "right", "bottom", "left"):
        ax.spines[side].set_visible(False)
    ax.set_xlabel("predicted class")
    ax.set_ylabel("true class")


def draw(folder: ResultsFolder, out_dir: Path) -> list[Path]:
    """Draw Figure 10 into ``out_dir``; return the PNG and PDF."""
    all_runs = folder.runs("table3", snr=SNR_DB)
    picks = pick_methods(all_runs)
    if not picks:
        raise MissingData(f"no accuracy for study 'table3' at {SNR_DB:g} dB")
    seed = folder.pick_seed("table3", SNR_DB, SEED)
    shown = {r.label: r for r in folder.runs("table3", snr=SNR_DB, seed=seed, with_artefacts=True)}
    panels = []
    for k, (label, mean, n_seeds) in enumerate(picks):
        run = shown.get(label)
        cm = (run.artefacts.get("confusion") if run is not None else None) or []
        if run is None or not cm:
            continue
        labels = list(run.artefacts.get("labels") or range(len(cm)))
        cnames = list(run.artefacts.get("class_names") or [])
        names = [
            cnames[int(c)] if 0 <= int(c) < len(cnames) else _class_name(int(c)) for c in labels
        ]
        role = "best accuracy" if k == 0 else "LSTM-FNN"
        panels.append((run, np.asarray(cm, dtype=float), names, mean, n_seeds, role))
    if not panels:
        raise MissingData(
            f"no confusion artefact for study 'table3' at {SNR_DB:g} dB, seed {seed}"
        )
    n = max(p[1].shape[0] for p in panels)
    side = 0.95 * (n + 1) + 1.6
    with house_style():
        fig, axes = new_figure(
            1, len(panels), figsize=(side * len(panels), side + 0.7), squeeze=False
        )
        try:
            for ax, (run, cm, names, mean, n_seeds, role) in zip(axes[0], panels, strict=True):
                _draw_matrix(ax, cm, names)
                seeds = f"{n_seeds} seed" + ("s" if n_seeds != 1 else "")
                ax.set_title(
                    f"{run.label} ({role}: mean {100 * mean:.1f}% over {seeds})\n"
                    f"confusion of seed {run.seed}, {int(cm.sum())} test windows"
                )
            fig.suptitle(
                f"Figure 10 - confusion matrix (study table3, {SNR_DB:g} dB); margins: "
                "recall (right), precision (bottom), accuracy (corner)"
            )
            fig.tight_layout()
            return save_figure(fig, out_dir, STEM)
        finally:
            fig.clear()


def make(results_dir: str | os.PathLike[str], out_dir: str | os.PathLike[str]) -> list[Path]:
    """Write ``fig10_confusion.png``/``.pdf`` to ``out_dir``; [] (with a warning) if no data.

    Parameters
    ----------
    results_dir : path-like
        Results folder (``results.csv`` and ``artefacts.json``).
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
    """Command line: ``python -m paper_figures.fig10_confusion RESULTS_DIR [--out DIR]``."""
    return cli(make, f"python -m paper_figures.{STEM}", (__doc__ or STEM).partition("\n")[0], argv)


if __name__ == "__main__":
    raise SystemExit(main())
