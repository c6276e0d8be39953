"""Records, windows and labelled data sets split by record.

* :class:`Record` and its safe ``.npz`` format (:func:`save_record`, :func:`load_record`);
* :func:`window_record`: windows with a documented straddling rule;
* :func:`make_dataset`: the ``paper``, ``paper-small``, ``limit`` and ``extended``
  presets, split by record, every window with its detectability index
  (:mod:`fdi.detectability`, :mod:`fdi.data.motor_nuisance`).
"""

from __future__ import annotations

from fdi.data.presets import (
    FAULT_RANGES,
    PAPER_RANGES,
    PRESETS,
    Dataset,
    Scenario,
    Split,
    healthy_twin,
    make_dataset,
)
from fdi.data.record import Record, atomic_write, load_record, save_record
from fdi.data.windows import STRADDLE_RULES, Windows, window_channels, window_record

__all__ = [
    "FAULT_RANGES",
    "PAPER_RANGES",
    "PRESETS",
    "STRADDLE_RULES",
    "Dataset",
    "Record",
    "Scenario",
    "Split",
    "Windows",
    "atomic_write",
    "healthy_twin",
    "load_record",
    "make_dataset",
    "save_record",
    "window_channels",
    "window_record",
]
