"""Figure 12: diagnosed vs true class over time on one faulty test record, for a few methods.

Study ``table3`` at 30 dB, seed 0 (the smallest seed present if 0 is not).
The ``timeline`` artefact of a job is the class a method assigns to each
window of a sliding window (10 ms step) over the first faulty test record of
the seed's data set, so every method is shown on the same record.  Shown:
the LSTM-FNN, then the most accurate method of each family (model-based,
learned, rule), at most :data:`MAX_METHODS` in all.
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

__all__ = ["MAX_METHODS", "SEED", "SNR_DB", "STEM", "draw", "main", "make", "pick_runs"]


def _class_name(c: int) -> str:
    """Return the name of class ``c`` (:data:`fdi.faults.CLASS_NAMES`), else ``class c``."""
    return CLASS_NAMES[c] if 0 <= c < len(CLASS_NAMES) else f"class {c}"


STEM = "fig12_timeline"
SNR_DB = 30.0
SEED = 0
MAX_METHODS = 4
_FAMILIES = ("model-based", "learned", "rule", "user")


def pick_runs(runs: list[Run], limit: int = MAX_METHODS) -> list[Run]:
    """Pick the LSTM-FNN (most accurate such label) and the most accurate run of each family.

    Runs without a timeline are ignored; at most ``limit`` runs, in that order.
    """

    def acc(r: Run) -> float:
        a = r.metrics.get("accuracy", math.nan)
        return a if math.isfinite(a) else -math.inf

    usable = [r for r in runs if (r.artefacts.get("timeline") or {}).get("t")]
    chosen: list[Run] = []
    lstm = [r for r in usable if r.method == "lstm-fnn"]
    if lstm:
        chosen.append(max(lstm, key=acc))
    for fam in _FAMILIES:
        taken = {r.label for r in chosen}
        cands = [r for r in usable if r.family == fam and r.label not in taken]
        if cands:
            chosen.append(max(cands, key=acc))
    taken = {r.label for r in chosen}
    rest = sorted((r for r in usable if r.label not in taken), key=acc, reverse=True)
    return (chosen + rest)[: max(limit, 0)]


def draw(folder: ResultsFolder, out_dir: Path) -> list[Path]:
    """Draw Figure 12 into ``out_dir``; return the PNG and PDF."""
    seed = folder.pick_seed("table3", SNR_DB, SEED)
    runs = pick_runs(folder.runs("table3", snr=SNR_DB, seed=seed, with_artefacts=True))
    if not runs:
        raise MissingData(
            f"no timeline artefacts for study 'table3' at {SNR_DB:g} dB, seed {seed}"
        )
    names = list(runs[0].artefacts.get("class_names") or [])
    with house_style():
        fig, axes = new_figure(
            len(runs), 1, figsize=(9.8, 1.55 * len(runs) + 1.0), sharex=True, squeeze=False
        )
        try:
            for ax, run in zip(axes[:, 0], runs, strict=True):
                tl = run.artefacts["timeline"]
                t = np.asarray(tl["t"], dtype=float)
                pred = np.asarray(tl["pred"], dtype=float)
                true = np.asarray(tl["true"], dtype=float)
                if not (t.shape == pred.shape == true.shape):
                    raise MissingData(
                        f"timeline of {run.label} has t, pred, true of unequal length"
                    )
                st = folder.style(run.label)
                ax.step(t, true, where="post", color="#9e9ac8", lw=4.0, alpha=0.55, label="true")
                ax.step(t, pred, where="post", color=st.color, lw=1.3, label="diagnosed")
                for f in tl.get("faults") or []:
                    if isinstance(f, dict) and "onset" in f:
                        ax.axvline(float(f["onset"]), color="C3", ls="--", lw=0.9)
                ids = np.unique(np.concatenate([true, pred])).astype(int)
                ticks = np.arange(max(len(names), int(ids.max()) + 1))
                ax.set_yticks(ticks)
                ax.set_yticklabels(
                    [names[i] if i < len(names) else _class_name(int(i)) for i in ticks]
                )
                ax.set_ylim(-0.5, ticks[-1] + 0.5)
                agree = float(np.mean(pred == true))
                ax.set_title(
                    f"{run.label} ({run.family}): {100 * agree:.0f}% of this record's windows "
                    f"correct (test accuracy {100 * run.metrics.get('accuracy', math.nan):.1f}%)",
                    loc="left",
                )
                ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=6.5)
            axes[-1, 0].set_xlabel("time [s] (end of the window)")
            fig.suptitle(
                f"Figure 12 - diagnosed vs true class on one faulty test record "
                f"(study table3, {SNR_DB:g} dB, seed {seed}); dashed: fault onset"
            )
            fig.tight_layout()
            return save_figure(fig, out_dir, STEM)
        finally:
            fig.clear()


def make(results_dir: str | os.PathLike[str], out_dir: str | os.PathLike[str]) -> list[Path]:
    """Write ``fig12_timeline.png``/``.pdf`` to ``out_dir``; [] (with a warning) if no data.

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
    """Command line: ``python -m paper_figures.fig12_timeline RESULTS_DIR [--out DIR]``."""
    return cli(make, f"python -m paper_figures.{STEM}", (__doc__ or STEM).partition("\n")[0], argv)


if __name__ == "__main__":
    raise SystemExit(main())
