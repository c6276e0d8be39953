"""fdi-lab: fault detection and isolation and fault-tolerant control of mechatronic systems.

The library half of the framework: plant models with fault injection
(:mod:`fdi.plants`, :mod:`fdi.faults`), simulation at a target SNR
(:mod:`fdi.simulate`), the data container (:mod:`fdi.data`: records,
windows, splits by record) and the labelled data sets (:mod:`fdi.datasets`),
residual generators (:mod:`fdi.residuals`, :mod:`fdi.datadriven`), decisions
(:mod:`fdi.decision`), isolation (:mod:`fdi.isolation`,
:mod:`fdi.structural`), diagnosers (:mod:`fdi.diagnosis`), controllers
(:mod:`fdi.control`) and their reconfiguration (:mod:`fdi.reconfiguration`),
metrics (:mod:`fdi.metrics`, :mod:`fdi.reference`) and the benchmark harness
(:mod:`fdi.bench`).  The streaming protocols are in :mod:`fdi.protocols`;
the layers are in ``docs/ARCHITECTURE.md``.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("fdi-lab")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0"

__all__ = ["__version__"]
