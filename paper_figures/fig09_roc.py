"""Figure 9: one-vs-rest ROC curves per class, one line per method, AUC in the legend.

Study ``table3`` at 30 dB, seed 0 (the smallest seed present if 0 is not).
The curves are the ``roc`` artefacts (false- and true-positive rates of the
method's class score, one class against the rest); the AUC in the legend is
the measured ``auc_class{c}`` metric of ``results.csv`` (the trapezoidal area
under the stored curve, Fawcett 2006 §7, when the metric is absent).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from fdi.faults import CLASS_NAMES
from fdi.plotting import house_style, new_figure, save_figure
from paper_figures._common import (
    MissingData,
    ResultsFolder,
    Run,
    cli,
    prepare_out_dir,
    run_figure,
)

__all__ = ["SEED", "SNR_DB", "STEM", "auc_of", "draw", "main", "make"]


def _class_name(c: int) -> str:
    """Return the name of class ``c`` (:data:`fdi.faults.CLASS_NAMES`), else ``class c``."""
    return CLASS_NAMES[c] if 0 <= c < len(CLASS_NAMES) else f"class {c}"


STEM = "fig09_roc"
SNR_DB = 30.0
SEED = 0


def auc_of(run: Run, cls: str) -> float:
    """AUC of class ``cls`` for a run: its ``auc_class{cls}`` metric, else the curve's area.

    The fallback is the trapezoidal rule over the stored ROC points (Fawcett
    2006, "An introduction to ROC analysis", eq. for AUC by trapezoids).
    """
    m = run.metrics.get(f"auc_class{cls}")
    if m is not None and math.isfinite(m):
        return float(m)
    curve = (run.artefacts.get("roc") or {}).get(cls) or {}
    fpr = np.asarray(curve.get("fpr", []), dtype=float)
    tpr = np.asarray(curve.get("tpr", []), dtype=float)
    if fpr.size < 2 or fpr.shape != tpr.shape:
        return math.nan
    return float(np.trapezoid(tpr, fpr))


def draw(folder: ResultsFolder, out_dir: Path) -> list[Path]:
    """Draw Figure 9 into ``out_dir``; return the PNG and PDF."""
    seed = folder.pick_seed("table3", SNR_DB, SEED)
    runs = [
        r
        for r in folder.runs("table3", snr=SNR_DB, seed=seed, with_artefacts=True)
        if r.artefacts.get("roc")
    ]
    if not runs:
        raise MissingData(f"no ROC artefacts for study 'table3' at {SNR_DB:g} dB, seed {seed}")
    classes = sorted({c for r in runs for c in r.artefacts["roc"]}, key=lambda c: int(c))
    names = list(runs[0].artefacts.get("class_names") or [])
    n = len(classes)
    ncols = 2 if n == 4 else min(n, 3)
    nrows = math.ceil(n / ncols)
    with house_style():
        fig, axes = new_figure(
            nrows, ncols, figsize=(4.6 * ncols, 4.3 * nrows + 0.5), squeeze=False
        )
        try:
            for ax in axes.flat[n:]:
                ax.set_visible(False)
            for ax, c in zip(axes.flat, classes, strict=False):
                ax.plot([0, 1], [0, 1], color="0.75", lw=0.7, ls="-", label="chance (AUC 0.5)")
                for r in runs:
                    curve = r.artefacts["roc"].get(c)
                    if not curve:
                        continue
                    st = folder.style(r.label)
                    ax.plot(
                        curve["fpr"],
                        curve["tpr"],
                        color=st.color,
                        ls=st.linestyle,
                        lw=1.4,
                        label=f"{r.label} (AUC {auc_of(r, c):.3f})",
                    )
                ic = int(c)
                cname = names[ic] if 0 <= ic < len(names) else _class_name(ic)
                ax.set_title(f"{cname} vs rest")
                ax.set_xlim(-0.01, 1.01)
                ax.set_ylim(-0.01, 1.01)
                ax.set_aspect("equal")
                ax.set_xlabel("false-positive rate")
                ax.set_ylabel("true-positive rate")
                ax.legend(loc="lower right", fontsize=6.5)
            fig.suptitle(
                f"Figure 9 - one-vs-rest ROC per class (study table3, {SNR_DB:g} dB, seed {seed})"
            )
            fig.tight_layout()
            return save_figure(fig, out_dir, STEM)
        finally:
            fig.clear()


def make(results_dir: str | os.PathLike[str], out_dir: str | os.PathLike[str]) -> list[Path]:
    """Write ``fig09_roc.png``/``.pdf`` to ``out_dir``; [] (with a warning) if no data.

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
    """Command line: ``python -m paper_figures.fig09_roc RESULTS_DIR [--out DIR]``."""
    return cli(make, f"python -m paper_figures.{STEM}", (__doc__ or STEM).partition("\n")[0], argv)


if __name__ == "__main__":
    raise SystemExit(main())
