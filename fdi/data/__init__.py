"""The data container: records, windows and labelled data sets split by record.

* :class:`Record` and its safe ``.npz`` format (:func:`save_record`, :func:`load_record`);
* :func:`window_record`: windows with a documented straddling rule; :func:`onset_windows`:
  the windows that end just after a fault onset;
* :class:`Dataset`, :class:`Split`, :class:`Scenario`: train/val/test windows
  cut from whole records, each window with its detectability index, and the
  paired fault-free twin of every record where the generator has one.

The generators of data sets (the DC-motor presets, the Tennessee Eastman
process) live in :mod:`fdi.datasets`.
"""

from __future__ import annotations

from fdi.data.dataset import Dataset, Scenario, Split, stack_split
from fdi.data.record import Record, atomic_write, load_record, save_record
from fdi.data.windows import (
    STRADDLE_RULES,
    Windows,
    onset_windows,
    window_channels,
    window_record,
)

__all__ = [
    "STRADDLE_RULES",
    "Dataset",
    "Record",
    "Scenario",
    "Split",
    "Windows",
    "atomic_write",
    "load_record",
    "onset_windows",
    "save_record",
    "stack_split",
    "window_channels",
    "window_record",
]
