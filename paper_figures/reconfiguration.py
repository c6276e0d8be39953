"""Reconfiguration: speed, control input and diagnosis per fault class, with and without it.

Drawn only when the results folder holds ``reconfiguration.json`` with a
``timeseries`` entry (the reconfiguration study writes it); otherwise the
figure is skipped silently, since that study is optional.  The expected form::

    {"timeseries": {"<fault class name>": {
        "t": [...], "reference": [...],
        "speed_none": [...], "speed_reconf": [...],
        "u_none": [...], "u_reconf": [...],
        "diagnosis": [...], "onset": float}},
     "timeseries_diagnoser": "model-based",
     "timeseries_diagnoser_label": "...",
     "class_names": ["healthy", ...]}

One column per fault class; rows: speed (set-point, without and with
reconfiguration), control input (without and with) and the diagnosed class
(integer class or class name per sample), its axis labelled with the class
names (the file's ``class_names``, else :data:`fdi.faults.CLASS_NAMES`, the
classes of the closed loop).  The onset is a dashed line; the title names
the diagnoser of the time series (the file's ``timeseries_diagnoser_label``
or ``timeseries_diagnoser``; "not recorded" when the file names none).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from fdi.faults import CLASS_NAMES
from fdi.plotting import house_style, new_figure, save_figure
from paper_figures._common import (
    MissingData,
    ResultsFolder,
    cli,
    load_json,
    prepare_out_dir,
    run_figure,
)

__all__ = ["FILENAME", "STEM", "class_names", "diagnoser_name", "draw", "main", "make"]

STEM = "reconfiguration"
FILENAME = "reconfiguration.json"
_SERIES = ("reference", "speed_none", "speed_reconf", "u_none", "u_reconf", "diagnosis")


def _study(folder: ResultsFolder) -> dict[str, Any] | None:
    """Return ``reconfiguration.json`` when it holds a time series, else None."""
    p = folder.path / FILENAME
    if not p.is_file():
        return None
    data = load_json(p, "reconfiguration study")
    if not isinstance(data, dict) or "timeseries" not in data:
        return None
    ts = data["timeseries"]
    if not isinstance(ts, dict) or not ts:
        raise MissingData(f"{FILENAME}: 'timeseries' must be a non-empty object per fault class")
    return data


def diagnoser_name(data: dict[str, Any]) -> str:
    """Return the name of the diagnoser whose time series the study file holds.

    Parameters
    ----------
    data : dict
        The parsed ``reconfiguration.json``.

    Returns
    -------
    str
        ``timeseries_diagnoser_label`` (with ``timeseries_diagnoser`` in
        brackets when both are given and differ), else
        ``timeseries_diagnoser``, else ``"not recorded"``.
    """
    key = data.get("timeseries_diagnoser")
    label = data.get("timeseries_diagnoser_label")
    if label and key and str(label) != str(key):
        return f"{label} ({key})"
    return str(label or key or "not recorded")


def _arrays(name: str, entry: Any) -> tuple[np.ndarray, dict[str, np.ndarray | list[Any]], float]:
    if not isinstance(entry, dict) or "t" not in entry:
        raise MissingData(f"{FILENAME}: timeseries[{name!r}] lacks 't'")
    t = np.asarray(entry["t"], dtype=float)
    out: dict[str, np.ndarray | list[Any]] = {}
    for key in _SERIES:
        if key not in entry:
            continue
        v = entry[key]
        if key == "diagnosis":
            out[key] = list(v)
        else:
            out[key] = np.asarray(v, dtype=float)
        if len(out[key]) != t.size:
            raise MissingData(
                f"{FILENAME}: timeseries[{name!r}][{key!r}] has {len(out[key])} samples, "
                f"'t' has {t.size}"
            )
    onset = entry.get("onset")
    return t, out, float(onset) if isinstance(onset, int | float) else math.nan


def class_names(data: dict[str, Any]) -> list[str]:
    """Return the class names of the diagnosis axis.

    The closed loop diagnoses the classes of :data:`fdi.faults.CLASS_NAMES`
    (healthy and the five fault classes); the study file's ``class_names``
    take precedence where given, and any class beyond them keeps its name
    from ``CLASS_NAMES``.

    Parameters
    ----------
    data : dict
        The parsed ``reconfiguration.json``.
    """
    given = data.get("class_names")
    names = [str(c) for c in given] if isinstance(given, list) else []
    return names + list(CLASS_NAMES[len(names) :])


def draw(folder: ResultsFolder, out_dir: Path) -> list[Path]:
    """Draw the reconfiguration figure into ``out_dir``; [] when there is no time series."""
    from matplotlib.ticker import MaxNLocator

    data = _study(folder)
    if data is None:
        return []
    cols = [(name, *_arrays(name, entry)) for name, entry in data["timeseries"].items()]
    names = class_names(data)
    who = diagnoser_name(data)
    n = len(cols)
    with house_style():
        fig, axes = new_figure(
            3,
            n,
            figsize=(3.6 * n + 1.0, 6.6),
            sharex="col",
            squeeze=False,
            gridspec_kw={"height_ratios": [1.4, 1.0, 0.8]},
        )
        try:
            for c, (name, t, s, onset) in enumerate(cols):
                ax_s, ax_u, ax_d = axes[:, c]
                if "reference" in s:
                    ax_s.plot(t, s["reference"], color="k", ls=":", lw=1.0, label="set-point")
                if "speed_none" in s:
                    ax_s.plot(t, s["speed_none"], color="C3", lw=1.0, label="no reconfiguration")
                if "speed_reconf" in s:
                    ax_s.plot(t, s["speed_reconf"], color="C0", lw=1.0, label="reconfigured")
                if "u_none" in s:
                    ax_u.plot(t, s["u_none"], color="C3", lw=0.9, label="no reconfiguration")
                if "u_reconf" in s:
                    ax_u.plot(t, s["u_reconf"], color="C0", lw=0.9, label="reconfigured")
                if "diagnosis" in s:
                    d = list(s["diagnosis"])
                    if all(isinstance(v, int | float) for v in d):
                        ax_d.step(t, np.asarray(d, dtype=float), where="post", color="C2")
                        ids = sorted({int(v) for v in d if math.isfinite(v)})
                        if ids:
                            ax_d.set_yticks(ids)
                            ax_d.set_yticklabels(
                                [names[i] if 0 <= i < len(names) else f"class {i}" for i in ids]
                            )
                        else:
                            ax_d.yaxis.set_major_locator(MaxNLocator(integer=True))
                    else:
                        cats = list(dict.fromkeys(str(v) for v in d))
                        ax_d.step(t, [cats.index(str(v)) for v in d], where="post", color="C2")
                        ax_d.set_yticks(range(len(cats)))
                        ax_d.set_yticklabels(cats)
                for ax in (ax_s, ax_u, ax_d):
                    if math.isfinite(onset):
                        ax.axvline(onset, color="k", ls="--", lw=0.8)
                    ax.margins(x=0)
                ax_s.set_title(
                    f"{name} fault" + (f" @ {onset:.2f} s" if math.isfinite(onset) else "")
                )
                ax_d.set_xlabel("time [s]")
                if c == 0:
                    ax_s.set_ylabel("speed [rad/s]")
                    ax_u.set_ylabel("control input u")
                    ax_d.set_ylabel("diagnosed class")
                    ax_s.legend(loc="best")
            fig.suptitle(
                "Fault-tolerant control: response without and with reconfiguration "
                f"(diagnoser: {who}); dashed: fault onset"
            )
            fig.tight_layout()
            return save_figure(fig, out_dir, STEM)
        finally:
            fig.clear()


def make(results_dir: str | os.PathLike[str], out_dir: str | os.PathLike[str]) -> list[Path]:
    """Write ``reconfiguration.png``/``.pdf`` if ``reconfiguration.json`` has a time series.

    Parameters
    ----------
    results_dir : path-like
        Results folder.
    out_dir : path-like
        Output folder (created).

    Returns
    -------
    list of pathlib.Path
        The written files; [] (silently) without ``reconfiguration.json`` or
        its ``timeseries`` entry, [] with a warning if that entry is malformed.
    """
    folder = ResultsFolder(results_dir)
    return run_figure(STEM, draw, folder, prepare_out_dir(out_dir))


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python -m paper_figures.reconfiguration RESULTS_DIR [--out DIR]``."""
    return cli(make, f"python -m paper_figures.{STEM}", (__doc__ or STEM).partition("\n")[0], argv)


if __name__ == "__main__":
    raise SystemExit(main())
