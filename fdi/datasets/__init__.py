"""Benchmark data sets as :class:`fdi.data.Dataset` loaders, and their registry.

* :mod:`fdi.datasets.motor` - the DC-motor presets ``paper``, ``paper-small``,
  ``limit`` and ``extended`` (:func:`make_dataset`), simulated and split by
  record, every window with its detectability index
  (:mod:`fdi.datasets.motor_nuisance`) and every record with its paired
  fault-free twin;
* :mod:`fdi.datasets.tep` - the Tennessee Eastman process, simulated by the
  optional package ``tep-studio`` (extra ``tep``); presets ``tep``,
  ``tep-quick`` and ``tep-detect`` join through the ``fdi.datasets``
  entry-point group.  Importing this package never imports that simulator;
* :mod:`fdi.datasets.registry` - :func:`register_dataset`,
  :func:`get_dataset`, :func:`available_datasets` over :class:`DatasetSpec`.
"""

from __future__ import annotations

from fdi.datasets.motor import (
    FAULT_RANGES,
    PAPER_RANGES,
    PRESETS,
    SEVERITY_MULTIPLES,
    example_records,
    healthy_twin,
    make_dataset,
    motor_datasets,
)
from fdi.datasets.registry import available_datasets, get_dataset, register_dataset
from fdi.datasets.spec import DatasetSpec

__all__ = [
    "FAULT_RANGES",
    "PAPER_RANGES",
    "PRESETS",
    "SEVERITY_MULTIPLES",
    "DatasetSpec",
    "available_datasets",
    "example_records",
    "get_dataset",
    "healthy_twin",
    "make_dataset",
    "motor_datasets",
    "register_dataset",
]
