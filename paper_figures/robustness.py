"""Robustness: test accuracy under the nominal and the shifted condition, per method.

Study ``robustness``.  Each method is trained on nominal data and tested
once on nominal data and once on the shifted condition (an unseen motor and
load profile, :mod:`fdi.datasets.motor`).  Two bars per method (nominal solid,
shifted hatched, both in the method's colour): the mean over seeds, error
bars ±1 sample standard deviation when there are several seeds; the change
in percentage points is printed above each pair.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from fdi.plotting import house_style, new_figure, save_figure
from paper_figures._common import (
    MissingData,
    ResultsFolder,
    by_label,
    cli,
    prepare_out_dir,
    run_figure,
    spread,
)

__all__ = ["CONDITIONS", "STEM", "draw", "main", "make"]

STEM = "robustness"
CONDITIONS = ("nominal", "shifted")


def draw(folder: ResultsFolder, out_dir: Path) -> list[Path]:
    """Draw the robustness bars into ``out_dir``; return the PNG and PDF."""
    from matplotlib.patches import Patch
    from matplotlib.ticker import PercentFormatter

    stats: dict[str, dict[str, tuple[tuple[float, float, float, float], int]]] = {}
    for cond in CONDITIONS:
        for lab, rs in by_label(folder.runs("robustness", condition=cond)).items():
            acc = [r.metrics.get("accuracy", math.nan) for r in rs]
            stats.setdefault(lab, {})[cond] = (spread(acc), len(rs))
    stats = {lab: s for lab, s in stats.items() if any(math.isfinite(v[0][0]) for v in s.values())}
    if not stats:
        raise MissingData("results.csv has no accuracy of study 'robustness'")
    labels = [lab for lab in folder.labels if lab in stats]
    x = np.arange(len(labels))
    w = 0.38
    multi = any(n > 1 for s in stats.values() for _, n in s.values())
    with house_style():
        fig, ax = new_figure(figsize=(max(7.0, 1.2 + 0.85 * len(labels)), 4.6))
        try:
            for i, lab in enumerate(labels):
                st = folder.style(lab)
                tops = []
                for k, cond in enumerate(CONDITIONS):
                    if cond not in stats[lab]:
                        continue
                    (mean, sd, _, _), n = stats[lab][cond]
                    if not math.isfinite(mean):
                        continue
                    ax.bar(
                        x[i] + (k - 0.5) * w,
                        mean,
                        w * 0.92,
                        color=st.color if k == 0 else "white",
                        edgecolor=st.color,
                        hatch=None if k == 0 else "///",
                        lw=1.2,
                        yerr=sd if n > 1 else None,
                        capsize=2,
                        error_kw={"elinewidth": 0.8},
                    )
                    tops.append(mean + (sd if n > 1 else 0.0))
                got = [stats[lab].get(c, ((math.nan,) * 4, 0))[0][0] for c in CONDITIONS]
                if all(math.isfinite(g) for g in got):
                    ax.text(
                        x[i],
                        max(tops) + 0.02,
                        f"{100 * (got[1] - got[0]):+.1f} pp",
                        ha="center",
                        va="bottom",
                        fontsize=7,
                    )
            ax.set_xticks(x)
            ax.set_xticklabels(
                labels,
                rotation=25 if len(labels) > 4 else 0,
                ha="right" if len(labels) > 4 else "center",
            )
            ax.set_ylim(0, 1.1)
            ax.yaxis.set_major_formatter(PercentFormatter(xmax=1.0))
            ax.set_ylabel("test accuracy")
            ax.grid(axis="x", visible=False)
            ax.legend(
                handles=[
                    Patch(facecolor="0.45", edgecolor="0.45", label="nominal test"),
                    Patch(
                        facecolor="white",
                        edgecolor="0.45",
                        hatch="///",
                        label="shifted test (unseen motor and load)",
                    ),
                ],
                loc="upper left",
                bbox_to_anchor=(1.01, 1.0),
            )
            spread_s = "error bars: ±1 s.d. over seeds" if multi else "one seed"
            ax.set_title(
                f"Robustness: accuracy nominal vs shifted test (study robustness; {spread_s})\n"
                "number above a pair: shifted minus nominal, percentage points"
            )
            fig.tight_layout()
            return save_figure(fig, out_dir, STEM)
        finally:
            fig.clear()


def make(results_dir: str | os.PathLike[str], out_dir: str | os.PathLike[str]) -> list[Path]:
    """Write ``robustness.png``/``.pdf`` to ``out_dir``; [] (with a warning) if no data.

    Parameters
    ----------
    results_dir : path-like
        Results folder (``results.csv``).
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
    """Command line: ``python -m paper_figures.robustness RESULTS_DIR [--out DIR]``."""
    return cli(make, f"python -m paper_figures.{STEM}", (__doc__ or STEM).partition("\n")[0], argv)


if __name__ == "__main__":
    raise SystemExit(main())
