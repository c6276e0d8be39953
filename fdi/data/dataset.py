"""Labelled data sets split by record: :class:`Scenario`, :class:`Split`, :class:`Dataset`.

A data set is a tuple of record scenarios and three splits of windows
(train, validation, test), each split cut from whole records so that no
record contributes to two splits.  :meth:`Dataset.save` writes the splits
and a manifest atomically; :func:`stack_split` builds a :class:`Split` from
the windows of its records.  The generators of data sets live in
:mod:`fdi.datasets`.
"""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import shutil
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fdi import __version__
from fdi.data.record import Record, atomic_write, save_record
from fdi.exceptions import ParameterError, ShapeError
from fdi.faults import CLASS_NAMES, Fault

__all__ = ["Dataset", "Scenario", "Split", "stack_split"]

_SPLITS = ("train", "val", "test")


@dataclass(frozen=True)
class Scenario:
    """Everything that defines one record of a data set (JSON-serialisable via ``to_dict``)."""

    index: int
    record_class: int
    split: str
    seed: int
    loop: str
    faults: tuple[Fault, ...]
    initial_temperature: float
    shifted: bool = False
    param_scale: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable form (faults as dicts)."""
        d = dataclasses.asdict(self)
        d["faults"] = [f.to_dict() for f in self.faults]
        return d


@dataclass(frozen=True)
class Split:
    """Windows of one split.

    Attributes
    ----------
    X : ndarray of shape (n_windows, window_len, n_channels)
        Measured channels then known inputs (``channels``).
    y : ndarray of shape (n_windows,)
        Integer class (0 healthy).
    Y : ndarray of shape (n_windows, n_classes)
        Boolean multi-label targets.
    groups : ndarray of shape (n_windows,)
        Index of the record each window was cut from (for grouped CV).
    start : ndarray of shape (n_windows,)
        First sample of each window in its record.
    closed_loop : ndarray of shape (n_windows,)
        Whether the record ran under the speed controller.
    channels : tuple of str
    records : tuple of Record
        The full records of this split (model-based methods run on these).
    detectability : ndarray of shape (n_windows,)
        Each window's detectability index in multiples of the limit
        :data:`fdi.detectability.D2_LIMIT` (1 = the ideal known-signature
        detector finds it half the time at 1e-3 false alarms per window;
        :mod:`fdi.datasets.motor_nuisance` for the DC motor's nuisances); 0 for
        healthy windows, ``inf`` where a noiseless channel or a dropout
        reveals the fault, NaN where unknown.  Scoring only: never an input
        of a method.
    paired : tuple of Record or None
        The paired fault-free run of each record (None for a healthy record).
    """

    X: NDArray[np.float64]
    y: NDArray[np.int64]
    Y: NDArray[np.bool_]
    groups: NDArray[np.int64]
    start: NDArray[np.int64]
    closed_loop: NDArray[np.bool_]
    channels: tuple[str, ...]
    records: tuple[Record, ...] = ()
    detectability: NDArray[np.float64] | None = None
    paired: tuple[Record | None, ...] = ()

    def __post_init__(self) -> None:
        if self.detectability is None:
            object.__setattr__(self, "detectability", np.full(self.y.size, np.nan))
        elif np.shape(self.detectability) != self.y.shape:
            raise ShapeError(
                f"detectability must have shape {self.y.shape}; "
                f"found {np.shape(self.detectability)}"
            )

    @property
    def class_counts(self) -> dict[str, int]:
        """Number of windows per class name."""
        return {CLASS_NAMES[c]: int(np.sum(self.y == c)) for c in np.unique(self.y)}


@dataclass(frozen=True)
class Dataset:
    """A preset's records and their train/val/test splits."""

    preset: str
    seed: int
    condition: str
    snr_db: float | None
    fs: float
    window_len: int
    class_names: tuple[str, ...]
    scenarios: tuple[Scenario, ...]
    train: Split
    val: Split
    test: Split

    @property
    def channels(self) -> tuple[str, ...]:
        """Window channel names."""
        return self.train.channels

    def manifest(self) -> dict[str, Any]:
        """Facts about the data set: preset, seed, sizes, class counts, versions."""
        import control
        import scipy
        import sklearn

        splits = {"train": self.train, "val": self.val, "test": self.test}
        return {
            "preset": self.preset,
            "seed": self.seed,
            "condition": self.condition,
            "snr_db": self.snr_db,
            "fs": self.fs,
            "window_len": self.window_len,
            "channels": list(self.channels),
            "class_names": list(self.class_names),
            "split_rule": "by record, stratified by record class",
            "sizes": {k: int(s.y.size) for k, s in splits.items()},
            "records": {k: len(s.records) for k, s in splits.items()},
            "class_counts": {k: s.class_counts for k, s in splits.items()},
            "scenarios": [s.to_dict() for s in self.scenarios],
            "versions": {
                "fdi-lab": __version__,
                "numpy": np.__version__,
                "scipy": scipy.__version__,
                "control": control.__version__,
                "scikit-learn": sklearn.__version__,
                "python": platform.python_version(),
            },
        }

    def save(self, out: str | os.PathLike[str], *, records: bool = False) -> Path:
        """Write ``train.npz``, ``val.npz``, ``test.npz`` and ``manifest.json`` to ``out``.

        All files are first written to a staging directory inside ``out`` and
        then renamed into place, the manifest last, so a failure or Ctrl-C
        leaves no partial file and no partial set of new files.  With
        ``records=True`` the full records go to ``out/records/<split>_<index>.npz``
        as well.
        """
        root = Path(out)
        try:
            root.mkdir(parents=True, exist_ok=True)
            staging = Path(tempfile.mkdtemp(prefix=".staging-", dir=root))
        except OSError as exc:
            raise ParameterError(f"Cannot create output directory {str(root)!r}: {exc}") from exc
        header = json.dumps(
            {"channels": list(self.channels), "class_names": list(self.class_names)}
        )
        try:
            names: list[str] = []
            for name in _SPLITS:
                split: Split = getattr(self, name)
                arrays: dict[str, Any] = {
                    "X": split.X,
                    "y": split.y,
                    "Y": split.Y,
                    "groups": split.groups,
                    "start": split.start,
                    "closed_loop": split.closed_loop,
                    "detectability": split.detectability,
                }

                def write(tmp: Path, arrays: dict[str, Any] = arrays) -> None:
                    with open(tmp, "wb") as fh:
                        np.savez_compressed(fh, header=np.array(header), **arrays)

                atomic_write(staging / f"{name}.npz", write)
                names.append(f"{name}.npz")
                if records:
                    (staging / "records").mkdir(exist_ok=True)
                    scens = [s for s in self.scenarios if s.split == name]
                    for scen, rec in zip(scens, split.records, strict=True):
                        rel = f"records/{name}_{scen.index:04d}.npz"
                        save_record(rec, staging / rel)
                        names.insert(0, rel)
            text = json.dumps(self.manifest(), indent=2)
            atomic_write(staging / "manifest.json", lambda tmp: _write_text(tmp, text))
            names.append("manifest.json")
            if records:
                (root / "records").mkdir(exist_ok=True)
            for rel in names:
                os.replace(staging / rel, root / rel)
        finally:
            shutil.rmtree(staging, ignore_errors=True)
        return root


def _write_text(path: Path, text: str) -> None:
    path.write_text(text)


def stack_split(
    windows: Sequence[Any],
    groups: Sequence[int],
    channels: tuple[str, ...],
    records: tuple[Record, ...],
    window_len: int,
    n_classes: int,
    detect: Sequence[NDArray[np.float64]] = (),
    paired: tuple[Record | None, ...] = (),
) -> Split:
    """Stack the windows of a split's records into one :class:`Split`.

    Parameters
    ----------
    windows : sequence of Windows
        The windows of each record (:func:`fdi.data.window_record`), in record order.
    groups : sequence of int
        The record index of each entry of ``windows``.
    channels : tuple of str
        Channel names of the windows.
    records : tuple of Record
        The records the windows were cut from.
    window_len : int
        Samples per window (the shape of an empty split).
    n_classes : int
        Number of classes (the width of the multi-label targets).
    detect : sequence of ndarray, optional
        Per-record detectability index of each window; zeros where not given.
    paired : tuple of Record or None, optional
        The fault-free twin of each record, where the generator has one.

    Returns
    -------
    Split
    """
    if not windows:
        c = len(channels)
        return Split(
            np.empty((0, window_len, c)),
            np.empty(0, np.int64),
            np.empty((0, n_classes), bool),
            np.empty(0, np.int64),
            np.empty(0, np.int64),
            np.empty(0, bool),
            channels,
            records,
        )
    return Split(
        X=np.concatenate([w.X for w in windows]),
        y=np.concatenate([w.y for w in windows]),
        Y=np.concatenate([w.Y[:, :n_classes] for w in windows]),
        groups=np.concatenate(
            [np.full(w.y.size, g, np.int64) for w, g in zip(windows, groups, strict=True)]
        ),
        start=np.concatenate([w.start for w in windows]),
        closed_loop=np.concatenate([np.full(w.y.size, w.closed_loop) for w in windows]),
        channels=channels,
        records=records,
        detectability=np.concatenate(detect) if detect else None,
        paired=paired,
    )
