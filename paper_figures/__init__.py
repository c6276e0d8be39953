"""The seed paper's figures, redrawn from a results folder alone (``fdi reproduce``).

One module per figure, each with ``make(results_dir, out_dir) -> list[Path]``
and a command line (``python -m paper_figures.fig09_roc RESULTS_DIR --out
DIR``); :func:`make_all` runs them all and is the ``fdi.figures`` entry point
that ``fdi reproduce`` and ``fdi figures`` call.  Each figure is written as PNG
and PDF (atomically) under a fixed file stem:

========================  ====================================================
``fig07_signals``         measured channels of one test record per class
``fig08_training``        training/validation loss per epoch (Table 3, 30 dB)
``fig09_roc``             one-vs-rest ROC per class, AUC in the legend
``fig10_confusion``       confusion matrix with recall and precision margins
``fig11_metrics``         accuracy/precision/recall/F1 per method over seeds
``fig12_timeline``        diagnosed vs true class over a faulty test record
``snr_sweep``             accuracy and detection delay vs SNR
``learning_curve``        accuracy vs number of training records
``robustness``            accuracy nominal vs shifted conditions
``reconfiguration``       speed, control and diagnosis per fault class
                          (only with ``reconfiguration.json``)
``severity``              accuracy and missed fraction vs fault severity
                          (only with study ``severity`` in ``results.csv``)
========================  ====================================================

A figure whose data the folder lacks is skipped with a
:class:`FigureSkippedWarning`; the others are still drawn.  A folder that
gives no figure at all (a custom suite's results, say) is an error
(:class:`~fdi.exceptions.ParameterError` listing what each figure needed),
and so is a truncated or malformed ``results.csv``.
"""

from __future__ import annotations

import importlib
import os
import warnings
from collections.abc import Callable
from pathlib import Path

from fdi.exceptions import ParameterError
from paper_figures._common import (
    FigureSkippedWarning,
    ResultsFolder,
    prepare_out_dir,
    try_figure,
)

__all__ = ["FIGURES", "FigureSkippedWarning", "make_all"]

#: The figure modules of :func:`make_all`, in report order (module name = file stem).
FIGURES: tuple[str, ...] = (
    "fig07_signals",
    "fig08_training",
    "fig09_roc",
    "fig10_confusion",
    "fig11_metrics",
    "fig12_timeline",
    "snr_sweep",
    "learning_curve",
    "robustness",
    "reconfiguration",
    "severity",
)


def make_all(
    results_dir: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    progress: Callable[[int, int, str], None] | None = None,
) -> list[Path]:
    """Draw every figure of a results folder; return the files written.

    Parameters
    ----------
    results_dir : path-like
        Results folder of ``fdi reproduce`` or ``fdi bench`` (``results.csv``,
        ``artefacts.json``, ``examples.json``, optional ``reconfiguration.json``).
    out_dir : path-like
        Folder for the figures (created if missing).
    progress : callable, optional
        Called as ``progress(i, n, stem)`` before the ``i``-th of the ``n``
        figures of :data:`FIGURES` is drawn.

    Returns
    -------
    list of pathlib.Path
        The PNG and PDF files written, in :data:`FIGURES` order.  A figure whose
        data is missing is skipped with a :class:`FigureSkippedWarning`; one
        that fails for another reason is skipped with the error in the warning,
        so one broken figure never costs the others (or the report).

    Raises
    ------
    ParameterError
        If ``results.csv`` is truncated or malformed (naming the file and the
        line), or if no figure could be drawn and at least one was skipped
        for missing data: the message names the folder and, per figure,
        what it needed.
    """
    folder = ResultsFolder(results_dir)
    out = prepare_out_dir(out_dir)
    if (folder.path / "results.csv").is_file():
        folder.rows  # noqa: B018 - read once up front: a malformed file raises here
    paths: list[Path] = []
    skipped: list[str] = []
    notes: list[str] = []
    for i, name in enumerate(FIGURES, 1):
        if progress is not None:
            progress(i, len(FIGURES), name)
        mod = importlib.import_module(f"paper_figures.{name}")
        try:
            got, missing = try_figure(mod.draw, folder, out)
        except Exception as exc:  # one figure's bug must not stop the others
            notes.append(f"figure {mod.STEM} failed: {type(exc).__name__}: {exc}")
            continue
        paths += got
        if missing is not None:
            skipped.append(f"{mod.STEM}: {missing}")
            notes.append(f"figure {mod.STEM} skipped: {missing}")
    if not paths and skipped:
        raise ParameterError(
            f"no figure could be drawn from the results folder {str(folder.path)!r}; "
            "what each figure needed: " + "; ".join(skipped)
        )
    for note in notes:
        warnings.warn(note, FigureSkippedWarning, stacklevel=2)
    return paths
