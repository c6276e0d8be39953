"""Cutting records into labelled windows for classifiers.

A window is ``length`` consecutive samples; windows start every ``stride``
samples.  The window's channels are the record's measured channels followed
by its *known inputs*: every input except ``load`` (which real drives rarely
measure) as ``<name>_cmd``, then ``setpoint`` (0 in open loop, where there is
none; ``Windows.closed_loop`` tells the two apart).

Straddling rule (a window that contains samples of more than one label set,
e.g. across a fault onset):

``"drop"`` (default)
    the window is left out, so every kept window is purely healthy or purely
    faulty;
``"last"``
    the window takes the label of its last sample (what a causal detector
    deciding at the end of the window should report);
``"majority"``
    the window takes the most frequent label (ties go to the last sample's).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fdi._validation import check_choice
from fdi.data.record import Record
from fdi.exceptions import ParameterError
from fdi.faults import CLASS_NAMES

__all__ = [
    "STRADDLE_RULES",
    "Windows",
    "fill_missing",
    "onset_windows",
    "window_channels",
    "window_record",
]

STRADDLE_RULES = ("drop", "last", "majority")


@dataclass(frozen=True)
class Windows:
    """Windows cut from one record.

    Attributes
    ----------
    X : ndarray of shape (n_windows, length, n_channels)
    y : ndarray of shape (n_windows,)
        Integer class of each window.
    Y : ndarray of shape (n_windows, n_classes)
        Boolean multi-label targets (concurrent faults).
    start : ndarray of shape (n_windows,)
        Index of each window's first sample in the record.
    channels : tuple of str
    closed_loop : bool
    """

    X: NDArray[np.float64]
    y: NDArray[np.int64]
    Y: NDArray[np.bool_]
    start: NDArray[np.int64]
    channels: tuple[str, ...]
    closed_loop: bool


def window_channels(record: Record) -> tuple[str, ...]:
    """Names of the channels that :func:`window_record` produces for ``record``."""
    known = tuple(f"{name}_cmd" for name in record.inputs if name != "load")
    return (*record.channels, *known, "setpoint")


def _full_matrix(record: Record) -> NDArray[np.float64]:
    known = [i for i, name in enumerate(record.inputs) if name != "load"]
    ref = np.zeros(record.n_samples) if record.reference is None else record.reference
    return np.column_stack([record.y, record.u[:, known], ref])


def _check_window_length(record: Any, length: Any) -> int:
    """Check ``record`` (a Record) and ``length`` (1 to its length); return its length."""
    if not isinstance(record, Record):
        raise TypeError(f"record must be a Record; found {type(record).__name__}")
    n = record.n_samples
    if (
        isinstance(length, bool)
        or not isinstance(length, (int, np.integer))
        or not 1 <= length <= n
    ):
        raise ParameterError(f"length must be an int in [1, {n}]; found {length!r}")
    return int(n)


def window_record(
    record: Record,
    *,
    length: int,
    stride: int | None = None,
    straddle: str = "drop",
) -> Windows:
    """Cut one record into windows (module docstring for the straddling rule).

    Parameters
    ----------
    record : Record
        The record.
    length : int
        Samples per window (>= 1, <= the record length).
    stride : int, optional
        Samples between window starts; defaults to ``length`` (no overlap).
    straddle : {"drop", "last", "majority"}
        Rule for windows that contain more than one label.
    """
    n = _check_window_length(record, length)
    stride = length if stride is None else stride
    if isinstance(stride, bool) or not isinstance(stride, (int, np.integer)) or stride < 1:
        raise ParameterError(f"stride must be an int >= 1; found {stride!r}")
    check_choice("straddle", straddle, STRADDLE_RULES)
    length, stride = int(length), int(stride)
    starts = np.arange(0, n - length + 1, stride)
    idx = starts[:, None] + np.arange(length)[None, :]
    labels = record.labels[idx]
    multi = (
        record.multilabels
        if record.multilabels is not None
        else np.eye(len(CLASS_NAMES), dtype=bool)[record.labels]
    )
    multi_w = multi[idx]  # (nw, length, n_classes)
    pure = np.all(multi_w == multi_w[:, -1:, :], axis=(1, 2)) & np.all(
        labels == labels[:, -1:], axis=1
    )
    if straddle == "drop":
        keep = pure
        y = labels[:, -1]
    elif straddle == "last":
        keep = np.ones(starts.size, dtype=bool)
        y = labels[:, -1]
    else:
        keep = np.ones(starts.size, dtype=bool)
        counts = np.stack([(labels == c).sum(axis=1) for c in range(len(CLASS_NAMES))], axis=1)
        best = counts.max(axis=1, keepdims=True)
        last = labels[:, -1]
        y = np.where(
            counts[np.arange(starts.size), last] == best[:, 0], last, counts.argmax(axis=1)
        )
    Y = multi_w[:, -1, :].copy()
    if straddle == "majority":
        Y = multi_w.mean(axis=1) >= 0.5
        Y[np.arange(starts.size), y] = True
    data = _full_matrix(record)
    return Windows(
        X=data[idx[keep]],
        y=y[keep].astype(np.int64),
        Y=Y[keep],
        start=starts[keep].astype(np.int64),
        channels=window_channels(record),
        closed_loop=record.reference is not None,
    )


def onset_windows(record: Record, *, length: int, delays: Any) -> Windows:
    """Windows of ``record`` that end ``d`` samples after its first fault onset, for each ``d``.

    Each window holds the samples ``k0 + d - length + 1 .. k0 + d`` (``k0``
    the first onset's sample) and is labelled by its last sample (the rule
    ``straddle="last"`` of :func:`window_record`): the windows a causal
    detector deciding every sample sees just after an onset, which a cut at
    a fixed stride rarely gives.  Windows that would start before the first
    sample or end after the last are left out; a record without faults gives
    none.

    Parameters
    ----------
    record : Record
        The record.
    length : int
        Samples per window.
    delays : sequence of int
        Samples from the onset to each window's last sample (>= 0).
    """
    n = _check_window_length(record, length)
    d = np.asarray(delays)
    if d.ndim != 1 or not np.issubdtype(d.dtype, np.integer) or np.any(d < 0):
        raise ParameterError(f"delays must be a sequence of ints >= 0; found {delays!r}")
    ends = np.empty(0, dtype=np.int64)
    if record.faults:
        k0 = round(min(f.onset for f in record.faults) * record.fs)
        ends = k0 + d.astype(np.int64)
        ends = ends[(ends - length + 1 >= 0) & (ends < n)]
    idx = (ends - length + 1)[:, None] + np.arange(length)[None, :]
    multi = (
        record.multilabels
        if record.multilabels is not None
        else np.eye(len(CLASS_NAMES), dtype=bool)[record.labels]
    )
    return Windows(
        X=_full_matrix(record)[idx],
        y=record.labels[ends].astype(np.int64),
        Y=multi[ends].copy(),
        start=(ends - length + 1).astype(np.int64),
        channels=window_channels(record),
        closed_loop=record.reference is not None,
    )


def fill_missing(X: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Fill NaN samples of windows by holding the last valid value.

    Per channel, a gap takes the last valid value before it, a leading gap the
    first valid value, and a channel with no valid sample 0.

    Parameters
    ----------
    X : ndarray of shape (n_windows, window_len, n_channels)

    Returns
    -------
    filled : ndarray, same shape
    missing : ndarray of shape (n_windows, n_channels)
        Fraction of missing samples per window and channel.
    """
    miss = ~np.isfinite(X)
    frac = miss.mean(axis=1)
    if not miss.any():
        return X, frac
    L = X.shape[1]
    idx = np.where(miss, -1, np.arange(L)[None, :, None])
    idx = np.maximum.accumulate(idx, axis=1)
    first = np.argmax(~miss, axis=1)  # first valid sample (0 if none)
    idx = np.where(idx < 0, first[:, None, :], idx)
    filled = np.take_along_axis(X, idx, axis=1)
    filled = np.where(np.isfinite(filled), filled, 0.0)  # channels with no valid sample
    return filled, frac
