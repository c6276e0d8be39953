"""What every figure module shares: the results folder, run selection, skipping, the CLI.

A results folder (``fdi reproduce`` / ``fdi bench``) holds ``results.csv``
(tidy, one row per job and metric), ``artefacts.json`` (per job key:
confusion, ROC, history, timeline), ``examples.json`` (one test record per
class) and optionally ``reconfiguration.json``.  One job key can serve
several studies (the 30 dB nominal runs are Table 3's, the SNR sweep's, the
learning curve's "all" point and the robustness study's nominal bar), so runs
are always selected from the rows of ``results.csv`` filtered by study and
joined on ``key`` with the artefacts, never by the study stamped in
``artefacts.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from fdi.bench.results import read_tidy
from fdi.exceptions import ParameterError
from fdi.plotting import MethodStyle, method_styles

__all__ = [
    "FigureSkippedWarning",
    "MissingData",
    "ResultsFolder",
    "Run",
    "by_label",
    "cli",
    "load_json",
    "prepare_out_dir",
    "run_figure",
    "spread",
    "try_figure",
]


class FigureSkippedWarning(UserWarning):
    """A figure was not drawn because its data is missing from the results folder."""


class MissingData(Exception):
    """Raised inside a figure module when the results folder lacks what the figure needs."""


@dataclass(frozen=True)
class Run:
    """One job of one study: its identity, its metrics and (joined on key) its artefacts.

    Attributes
    ----------
    key : str
        Job key (shared between studies for identical configurations).
    study, label, method, family, preset, condition : str
        From the tidy rows.
    snr : float or None
        The SNR in dB the job used (``snr_db`` if numeric, else the resolved
        level; None for a noise-free job).
    seed : int
        Data and training seed.
    train_records : str
        The training-size setting (``all`` or a number).
    metrics : dict of str to float
        Every metric of the job.
    artefacts : dict
        The job's artefacts (empty when ``artefacts.json`` lacks the key).
    """

    key: str
    study: str
    label: str
    method: str
    family: str
    preset: str
    condition: str
    snr: float | None
    seed: int
    train_records: str
    metrics: dict[str, float] = field(default_factory=dict)
    artefacts: dict[str, Any] = field(default_factory=dict)


def _snr_of(row: dict[str, Any]) -> float | None:
    try:
        return float(row["snr_db"])
    except (TypeError, ValueError):
        res = row.get("snr_db_resolved")
        return None if res is None else float(res)


def load_json(path: Path, what: str) -> Any:
    if not path.is_file():
        raise MissingData(f"{path.name} not found in {str(path.parent)!r} ({what})")
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise MissingData(f"{path.name} in {str(path.parent)!r} is unreadable: {exc}") from exc


class ResultsFolder:
    """Lazy, cached view of a results folder for the figure modules.

    Parameters
    ----------
    path : path-like
        The results folder; it must exist (its files may be missing: each
        figure then skips with a :class:`FigureSkippedWarning`).
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        if isinstance(path, bool) or not isinstance(path, str | os.PathLike):
            raise TypeError(f"results_dir must be a path; found {type(path).__name__}")
        p = Path(path)
        if not p.is_dir():
            raise ParameterError(f"results_dir {str(p)!r} is not an existing folder")
        self.path = p

    @cached_property
    def rows(self) -> list[dict[str, Any]]:
        """The tidy rows of ``results.csv`` (see :func:`fdi.bench.results.read_tidy`).

        A missing file is missing data (:class:`MissingData`: the figures that
        need it are skipped); a truncated or malformed one raises
        :class:`~fdi.exceptions.ParameterError` naming the file and the line,
        since figures drawn from part of it would be silently wrong.
        """
        p = self.path / "results.csv"
        if not p.is_file():
            raise MissingData(f"results.csv not found in {str(self.path)!r}")
        return read_tidy(p)

    @cached_property
    def artefacts(self) -> dict[str, Any]:
        """``artefacts.json``: job key to ``{"job": ..., "artefacts": ...}``."""
        data = load_json(self.path / "artefacts.json", "per-job artefacts")
        if not isinstance(data, dict):
            raise MissingData("artefacts.json does not hold an object keyed by job key")
        return data

    @cached_property
    def examples(self) -> dict[str, Any]:
        """``examples.json``: one test record per class (Figure 7)."""
        data = load_json(self.path / "examples.json", "example records")
        if not isinstance(data, dict) or not isinstance(data.get("records"), dict):
            raise MissingData("examples.json holds no 'records' object")
        return data

    @cached_property
    def labels(self) -> list[str]:
        """Method labels in order of first appearance in ``results.csv`` (suite order)."""
        return list(dict.fromkeys(str(r["label"]) for r in self.rows))

    @cached_property
    def styles(self) -> dict[str, MethodStyle]:
        """One :class:`fdi.plotting.MethodStyle` per label of the whole folder."""
        fams = {str(r["label"]): str(r["family"]) for r in self.rows}
        return method_styles(self.labels, fams)

    def style(self, label: str) -> MethodStyle:
        """Style of ``label`` (a label outside the folder gets one of its own)."""
        return self.styles.get(label) or method_styles([label])[label]

    def runs(
        self,
        study: str,
        *,
        snr: float | None = None,
        seed: int | None = None,
        condition: str | None = None,
        with_artefacts: bool = False,
    ) -> list[Run]:
        """Select the runs of one study, optionally filtered, in suite order.

        Parameters
        ----------
        study : str
            The ``study`` column (``table3``, ``snr``, ``learning``, ...).
        snr : float, optional
            Keep runs at this SNR (dB).
        seed : int, optional
            Keep runs of this seed.
        condition : str, optional
            Keep runs of this condition (``nominal``, ``shifted``).
        with_artefacts : bool
            Join each run with its artefacts (``artefacts.json``) on ``key``.
        """
        grouped: dict[str, dict[str, Any]] = {}
        for r in self.rows:
            if r["study"] != study:
                continue
            if condition is not None and r["condition"] != condition:
                continue
            if seed is not None and r["seed"] != seed:
                continue
            rs = _snr_of(r)
            if snr is not None and (rs is None or not math.isclose(rs, snr, abs_tol=1e-9)):
                continue
            g = grouped.setdefault(str(r["key"]), {"row": r, "snr": rs, "metrics": {}})
            g["metrics"][str(r["metric"])] = float(r["value"])
        arte = self.artefacts if with_artefacts and grouped else {}
        out = []
        for key, g in grouped.items():
            r = g["row"]
            entry = arte.get(key, {}) if isinstance(arte, dict) else {}
            a = entry.get("artefacts", {}) if isinstance(entry, dict) else {}
            out.append(
                Run(
                    key=key,
                    study=study,
                    label=str(r["label"]),
                    method=str(r["method"]),
                    family=str(r["family"]),
                    preset=str(r["preset"]),
                    condition=str(r["condition"]),
                    snr=g["snr"],
                    seed=int(r["seed"]),
                    train_records=str(r["train_records"]),
                    metrics=g["metrics"],
                    artefacts=a if isinstance(a, dict) else {},
                )
            )
        order = {lab: i for i, lab in enumerate(self.labels)}
        return sorted(out, key=lambda x: (order.get(x.label, len(order)), x.seed))

    def pick_seed(self, study: str, snr: float | None, seed: int) -> int:
        """``seed`` if the study has runs of it at ``snr``, else its smallest seed there."""
        seeds = sorted({r.seed for r in self.runs(study, snr=snr)})
        if not seeds:
            at = "" if snr is None else f" at {snr:g} dB"
            raise MissingData(f"results.csv has no runs of study {study!r}{at}")
        return seed if seed in seeds else seeds[0]


def by_label(runs: Iterable[Run]) -> dict[str, list[Run]]:
    """Group runs by method label, keeping their order."""
    out: dict[str, list[Run]] = {}
    for r in runs:
        out.setdefault(r.label, []).append(r)
    return out


def spread(values: Sequence[float]) -> tuple[float, float, float, float]:
    """Mean, sample standard deviation (0 for one value), min and max of the finite values.

    Returns NaNs when no value is finite.
    """
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=float)
    if v.size == 0:
        return (math.nan,) * 4
    sd = float(np.std(v, ddof=1)) if v.size > 1 else 0.0
    return float(np.mean(v)), sd, float(np.min(v)), float(np.max(v))


def prepare_out_dir(out_dir: str | os.PathLike[str]) -> Path:
    """Create ``out_dir`` if needed; refuse a path that is a file."""
    if isinstance(out_dir, bool) or not isinstance(out_dir, str | os.PathLike):
        raise TypeError(f"out_dir must be a path; found {type(out_dir).__name__}")
    p = Path(out_dir)
    if p.exists() and not p.is_dir():
        raise ParameterError(f"out_dir {str(p)!r} exists and is not a folder")
    p.mkdir(parents=True, exist_ok=True)
    return p


Draw = Callable[[ResultsFolder, Path], list[Path]]


def try_figure(
    draw: Draw, folder: ResultsFolder, out_dir: Path
) -> tuple[list[Path], MissingData | None]:
    """Draw one figure; return its files and, if its data is missing, why.

    Parameters
    ----------
    draw : callable
        The figure module's ``draw(folder, out_dir)``.
    folder : ResultsFolder
        The results folder.
    out_dir : pathlib.Path
        Folder for the figure files.

    Returns
    -------
    paths : list of pathlib.Path
        The files written (empty when skipped).
    missing : MissingData or None
        What the figure needed and the folder lacks; None when it was drawn
        (or had nothing to draw without being asked to).
    """
    try:
        return draw(folder, out_dir), None
    except MissingData as exc:
        return [], exc


def run_figure(stem: str, draw: Draw, folder: ResultsFolder, out_dir: Path) -> list[Path]:
    """Draw one figure; on missing data warn (:class:`FigureSkippedWarning`) and return []."""
    paths, missing = try_figure(draw, folder, out_dir)
    if missing is not None:
        warnings.warn(f"figure {stem} skipped: {missing}", FigureSkippedWarning, stacklevel=3)
    return paths


def cli(
    make: Callable[[Path, Path], list[Path]],
    prog: str,
    description: str,
    argv: Sequence[str] | None = None,
) -> int:
    """Command line of one figure module: ``RESULTS_DIR [--out DIR]``; prints the files."""
    parser = argparse.ArgumentParser(prog=prog, description=description)
    parser.add_argument("results_dir", help="results folder written by fdi reproduce / fdi bench")
    parser.add_argument(
        "--out", default=None, help="folder for the PNG and PDF (default RESULTS_DIR/figures)"
    )
    args = parser.parse_args(argv)
    res = Path(args.results_dir)
    out = Path(args.out) if args.out is not None else res / "figures"
    try:
        paths = make(res, out)
    except (ParameterError, TypeError) as exc:
        parser.error(str(exc))
    for p in paths:
        print(p)
    return 0
