"""Figure 7: the measured channels of one test record per fault class, fault onset marked.

Reads ``examples.json`` of a results folder (written by ``fdi reproduce``):
one column per class (healthy first), one row per measured channel, rows
sharing their y axis so that the classes can be compared; the onset of each
injected fault is a dashed line and the faulty part of the record is shaded.
Missing samples (NaN, e.g. a software dropout) are drawn as gaps.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from fdi.faults import CLASS_NAMES
from fdi.plants.dc_motor import DCMotor
from fdi.plotting import house_style, new_figure, save_figure
from paper_figures._common import (
    MissingData,
    ResultsFolder,
    cli,
    prepare_out_dir,
    run_figure,
)

__all__ = ["STEM", "draw", "main", "make"]


def _class_name(c: int) -> str:
    """Return the name of class ``c`` (:data:`fdi.faults.CLASS_NAMES`), else ``class c``."""
    return CLASS_NAMES[c] if 0 <= c < len(CLASS_NAMES) else f"class {c}"


STEM = "fig07_signals"


def _fault_text(faults: list[dict[str, Any]]) -> str:
    if not faults:
        return "no fault"
    parts = []
    for f in faults:
        desc = "/".join(str(f.get(k, "?")) for k in ("kind", "target", "mode"))
        mag = f.get("magnitude")
        mag_s = f" {float(mag):.3g}" if isinstance(mag, int | float) else ""
        parts.append(f"{desc}{mag_s} @ {float(f.get('onset', np.nan)):.2f} s")
    return "\n".join(parts)


def _records(ex: dict[str, Any]) -> list[tuple[int, dict[str, Any], np.ndarray, np.ndarray]]:
    out = []
    for key, rec in ex["records"].items():
        try:
            cls = int(key)
            t = np.asarray(rec["t"], dtype=float)
            y = np.asarray(rec["y"], dtype=float)
        except (KeyError, TypeError, ValueError) as exc:
            raise MissingData(f"examples.json record {key!r} is malformed: {exc}") from exc
        if y.ndim == 1:
            y = y[:, None]
        if t.ndim != 1 or y.ndim != 2 or y.shape[0] != t.size or t.size < 2:
            raise MissingData(
                f"examples.json record {key!r}: y must be (n_samples, n_channels) with "
                f"n_samples = len(t) >= 2; found t {t.shape}, y {y.shape}"
            )
        out.append((cls, rec, t, y))
    if not out:
        raise MissingData("examples.json holds no records")
    return sorted(out, key=lambda x: x[0])


def draw(folder: ResultsFolder, out_dir: Path) -> list[Path]:
    """Draw Figure 7 from ``folder.examples`` into ``out_dir``; return the PNG and PDF."""
    ex = folder.examples
    recs = _records(ex)
    names = list(ex.get("class_names") or [])
    channels = [str(c) for c in recs[0][1].get("channels") or []]
    n_ch = recs[0][3].shape[1]
    if len(channels) != n_ch:
        channels = [f"channel {j}" for j in range(n_ch)]
    if any(r[3].shape[1] != n_ch for r in recs):
        raise MissingData("examples.json records have different numbers of channels")
    units: dict[str, str] = dict(ex.get("units") or {})
    if not units and set(channels) <= set(DCMotor.channels):
        units = dict(DCMotor.units)
    n_cls = len(recs)
    with house_style():
        fig, axes = new_figure(
            n_ch,
            n_cls,
            figsize=(2.9 * n_cls + 0.8, 1.45 * n_ch + 1.0),
            sharex="col",
            sharey="row",
            squeeze=False,
        )
        try:
            for col, (cls, rec, t, y) in enumerate(recs):
                name = names[cls] if 0 <= cls < len(names) else _class_name(cls)
                faults = [f for f in rec.get("faults") or [] if isinstance(f, dict)]
                onsets = [float(f["onset"]) for f in faults if "onset" in f]
                axes[0, col].set_title(f"{name}\n{_fault_text(faults)}", fontsize=8)
                for row in range(n_ch):
                    ax = axes[row, col]
                    ax.plot(t, y[:, row], lw=0.5, color="C0")
                    for on in onsets:
                        ax.axvline(on, color="C3", ls="--", lw=1.0)
                    if onsets:
                        ax.axvspan(min(onsets), t[-1], color="C3", alpha=0.07, lw=0)
                    if col == 0:
                        unit = units.get(channels[row], "")
                        ax.set_ylabel(
                            f"{channels[row]}\n[{unit}]" if unit else channels[row], fontsize=8
                        )
                    if row == n_ch - 1:
                        ax.set_xlabel("time [s]")
                    ax.margins(x=0)
            snr = ex.get("snr_db")
            snr_s = f"{float(snr):g} dB SNR" if isinstance(snr, int | float) else "no noise"
            fig.suptitle(
                f"Figure 7 - one test record per class (preset {ex.get('preset', '?')}, "
                f"{snr_s}, seed {ex.get('seed', '?')})\n"
                "dashed: fault onset, shaded: faulty part of the record"
            )
            fig.tight_layout()
            return save_figure(fig, out_dir, STEM)
        finally:
            fig.clear()


def make(results_dir: str | os.PathLike[str], out_dir: str | os.PathLike[str]) -> list[Path]:
    """Write ``fig07_signals.png``/``.pdf`` to ``out_dir``; [] (with a warning) if no data.

    Parameters
    ----------
    results_dir : path-like
        Results folder holding ``examples.json``.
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
    """Command line: ``python -m paper_figures.fig07_signals RESULTS_DIR [--out DIR]``."""
    return cli(
        make, "python -m paper_figures.fig07_signals", (__doc__ or STEM).partition("\n")[0], argv
    )


if __name__ == "__main__":
    raise SystemExit(main())
