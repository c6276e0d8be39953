"""The :class:`Record`: one simulated (or measured) run, and its safe file format."""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fdi.exceptions import ParameterError, ShapeError
from fdi.faults import CLASS_NAMES, Fault

__all__ = ["FORMAT_VERSION", "Record", "atomic_write", "load_record", "save_record"]

#: Version of the ``.npz`` layout written by :func:`save_record`.
FORMAT_VERSION = 1

_ARRAYS = ("t", "u", "y", "y_clean", "labels", "multilabels", "x", "reference")


@dataclass(frozen=True, eq=False)
class Record:
    """One run of a plant: inputs, measurements, ground truth and labels.

    All arrays are ``(n_samples, n_signals)``.

    Attributes
    ----------
    t : ndarray of shape (n,)
        Sample times in seconds, ``k / fs``.
    u : ndarray of shape (n, m)
        Plant inputs in the order of the plant's ``state_space``: for the DC
        motor the commanded voltage (before any actuator fault acts) and the
        nominal load-torque profile (without any ``load`` fault).  Real drives
        rarely measure the load: a method that uses ``u[:, 1]`` must say so.
    y : ndarray of shape (n, p)
        Measured channels, with noise and faults; NaN marks a lost sample.
    y_clean : ndarray of shape (n, p)
        The same channels without measurement noise (sensor and software
        faults included).
    labels : ndarray of shape (n,)
        Integer fault class per sample (0 healthy).  With concurrent faults
        this is the class of the earliest-onset active fault.
    fs : float
        Sampling rate in Hz.
    channels : tuple of str
        Names of the columns of ``y``.
    inputs : tuple of str
        Names of the columns of ``u``.
    faults : tuple of Fault
        The injected faults.
    meta : dict
        JSON-serialisable facts: plant and its parameters, seed, SNR, noise
        standard deviations, loop mode, ...
    multilabels : ndarray of shape (n, n_classes), optional
        Boolean: which fault classes are active at each sample.
    x : ndarray of shape (n, s), optional
        True plant states (``meta["state_names"]``).
    reference : ndarray of shape (n,), optional
        Setpoint of the closed loop (``None`` in open loop).
    """

    t: NDArray[np.float64]
    u: NDArray[np.float64]
    y: NDArray[np.float64]
    y_clean: NDArray[np.float64]
    labels: NDArray[np.int64]
    fs: float
    channels: tuple[str, ...]
    inputs: tuple[str, ...]
    faults: tuple[Fault, ...] = ()
    meta: dict[str, Any] = field(default_factory=dict)
    multilabels: NDArray[np.bool_] | None = None
    x: NDArray[np.float64] | None = None
    reference: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        n = np.shape(self.t)[0] if np.ndim(self.t) == 1 else -1
        if n < 0:
            raise ShapeError(f"t must be 1-D; found shape {np.shape(self.t)}")
        expect = {
            "u": (n, len(self.inputs)),
            "y": (n, len(self.channels)),
            "y_clean": (n, len(self.channels)),
            "labels": (n,),
        }
        for name, shape in expect.items():
            got = np.shape(getattr(self, name))
            if got != shape:
                raise ShapeError(f"Record.{name} must have shape {shape}; found {got}")
        if self.multilabels is not None and np.shape(self.multilabels)[0] != n:
            raise ShapeError(
                f"Record.multilabels must have {n} rows; found {np.shape(self.multilabels)}"
            )
        if self.x is not None and np.shape(self.x)[0] != n:
            raise ShapeError(f"Record.x must have {n} rows; found {np.shape(self.x)}")
        if self.reference is not None and np.shape(self.reference) != (n,):
            raise ShapeError(
                f"Record.reference must have shape {(n,)}; found {np.shape(self.reference)}"
            )
        if not (np.isfinite(self.fs) and self.fs > 0):
            raise ParameterError(f"Record.fs must be finite and > 0; found {self.fs!r}")

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.t.shape[0])

    def channel(self, name: str, *, clean: bool = False) -> NDArray[np.float64]:
        """Return one measured channel by name.

        Parameters
        ----------
        name : str
            Channel name, one of :attr:`channels`.
        clean : bool
            Return the noiseless column of ``y_clean`` instead of ``y``.
        """
        if name not in self.channels:
            raise ParameterError(
                f"Unknown channel {name!r}; expected one of {', '.join(self.channels)}"
            )
        data = self.y_clean if clean else self.y
        return data[:, self.channels.index(name)]

    @property
    def class_names(self) -> tuple[str, ...]:
        """Names of the fault classes, indexed by label."""
        return CLASS_NAMES


def atomic_write(path: str | os.PathLike[str], write: Callable[[Path], object]) -> Path:
    """Write a file through a temporary sibling and rename it into place.

    Either the whole new file appears at ``path`` or nothing changes: a
    failure (or Ctrl-C) half-way leaves no partial output.

    Parameters
    ----------
    path : path-like
        Destination.
    write : callable
        Called with the temporary path; must create that file.
    """
    dest = Path(path)
    parent = dest.parent if str(dest.parent) else Path(".")
    if not parent.is_dir():
        raise ParameterError(
            f"Cannot write {str(dest)!r}: directory {str(parent)!r} does not exist"
        )
    if not os.access(parent, os.W_OK):
        raise ParameterError(
            f"Cannot write {str(dest)!r}: directory {str(parent)!r} is not writable"
        )
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp", dir=parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        write(tmp_path)
        # mkstemp creates the file 0600; give it the mode a plain open() would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp_path, 0o666 & ~umask)
        os.replace(tmp_path, dest)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise
    return dest


def _n_classes(record: Record) -> int:
    """Return how many classes the labels index into (the header's ``n_classes``).

    The width of ``multilabels`` when the record has them; otherwise the
    class list :data:`fdi.faults.CLASS_NAMES`, widened to the largest label
    for plants with more classes than the DC motor.
    """
    if record.multilabels is not None and np.ndim(record.multilabels) == 2:
        return int(np.shape(record.multilabels)[1])
    labels = np.asarray(record.labels)
    top = int(labels.max()) + 1 if labels.size and labels.dtype.kind in "iu" else 0
    return max(len(CLASS_NAMES), top)


def _header(record: Record) -> dict[str, Any]:
    return {
        "format": "fdi-lab-record",
        "version": FORMAT_VERSION,
        "fs": float(record.fs),
        "channels": list(record.channels),
        "inputs": list(record.inputs),
        "faults": [f.to_dict() for f in record.faults],
        "meta": record.meta,
        "n_classes": _n_classes(record),
    }


def _check_labels(src: Path, header: dict[str, Any], arrays: dict[str, Any]) -> None:
    """Refuse labels that are not class indices of the record (see :func:`load_record`)."""
    labels = np.asarray(arrays["labels"])
    n_samples = int(np.shape(arrays["t"])[0]) if np.ndim(arrays["t"]) == 1 else -1
    if labels.ndim != 1 or labels.shape[0] != n_samples:
        raise ShapeError(
            f"{str(src)!r}: labels must be 1-D with one class index per sample, shape "
            f"({n_samples},); found shape {labels.shape}"
        )
    if labels.dtype.kind not in "iu":
        raise ParameterError(
            f"{str(src)!r}: labels must be integer class indices; found dtype {labels.dtype}"
        )
    n_classes = header.get("n_classes", len(CLASS_NAMES))
    multi = arrays.get("multilabels")
    if multi is not None:
        if np.ndim(multi) != 2 or np.shape(multi)[0] != n_samples:
            raise ShapeError(
                f"{str(src)!r}: multilabels must have shape ({n_samples}, n_classes); "
                f"found {np.shape(multi)}"
            )
        n_classes = int(np.shape(multi)[1])
    if isinstance(n_classes, bool) or not isinstance(n_classes, int) or n_classes < 1:
        raise ParameterError(
            f"{str(src)!r}: header n_classes must be an int >= 1; found {n_classes!r}"
        )
    bad = labels[(labels < 0) | (labels >= n_classes)]
    if bad.size:
        raise ParameterError(
            f"{str(src)!r}: labels must be class indices in [0, {n_classes}); "
            f"found {int(bad[0])} ({bad.size} of {labels.size} samples out of range)"
        )


def save_record(record: Record, path: str | os.PathLike[str]) -> Path:
    """Save a record as a compressed ``.npz`` with a JSON header; no pickle.

    Parameters
    ----------
    record : Record
        The record to save.
    path : path-like
        Destination; ``.npz`` is appended by numpy if missing, so pass it.

    Returns
    -------
    pathlib.Path
        The written path.
    """
    if not isinstance(record, Record):
        raise TypeError(f"record must be a Record; found {type(record).__name__}")
    dest = Path(path)
    if dest.suffix != ".npz":
        raise ParameterError(f"path must end in '.npz'; found {str(dest)!r}")
    header = json.dumps(_header(record))
    arrays = {k: getattr(record, k) for k in _ARRAYS if getattr(record, k) is not None}

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, header=np.array(header), **arrays)

    return atomic_write(dest, write)


def load_record(path: str | os.PathLike[str]) -> Record:
    """Load a record written by :func:`save_record`.

    Loading never executes code: ``allow_pickle=False``.  The file is
    checked before a :class:`Record` is built: ``labels`` must be 1-D
    integer class indices, one per sample, in ``[0, n_classes)``, where
    ``n_classes`` is the width of ``multilabels`` if the file has them, else
    the header's ``n_classes`` (written by :func:`save_record`), else the
    six classes of :data:`fdi.faults.CLASS_NAMES`.

    Parameters
    ----------
    path : path-like
        The ``.npz`` file.

    Returns
    -------
    Record

    Raises
    ------
    ParameterError
        Naming the path, for a missing, empty, unreadable or foreign file,
        another format version, missing fields or labels that are not
        class indices of the record (:class:`~fdi.exceptions.ShapeError`
        for labels of the wrong shape).
    """
    src = Path(path)
    if not src.is_file():
        raise ParameterError(f"No record file at {str(src)!r}")
    if src.stat().st_size == 0:
        raise ParameterError(f"{str(src)!r} is empty (0 bytes); expected an fdi-lab record .npz")
    try:
        with np.load(src, allow_pickle=False) as data:
            if "header" not in data:
                raise ParameterError(f"{str(src)!r} is not an fdi-lab record (no header)")
            header = json.loads(str(data["header"]))
            arrays = {k: data[k] for k in _ARRAYS if k in data}
    except ParameterError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        # np.load reports a non-npz file as "pickled data"; json as a decode error.
        raise ParameterError(
            f"{str(src)!r} is not a readable fdi-lab record (not an .npz with a JSON header)"
        ) from exc
    if not isinstance(header, dict) or header.get("format") != "fdi-lab-record":
        raise ParameterError(f"{str(src)!r} is not an fdi-lab record")
    if header.get("version") != FORMAT_VERSION:
        raise ParameterError(
            f"{str(src)!r} has record format version {header.get('version')!r}; "
            f"this version reads {FORMAT_VERSION}"
        )
    missing = [k for k in ("fs", "channels", "inputs", "faults", "meta") if k not in header]
    missing += [k for k in ("t", "u", "y", "y_clean", "labels") if k not in arrays]
    if missing:
        raise ParameterError(f"{str(src)!r} lacks record fields {', '.join(missing)}")
    _check_labels(src, header, arrays)
    return Record(
        fs=float(header["fs"]),
        channels=tuple(header["channels"]),
        inputs=tuple(header["inputs"]),
        faults=tuple(Fault.from_dict(f) for f in header["faults"]),
        meta=header["meta"],
        **arrays,
    )
