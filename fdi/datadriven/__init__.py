r"""Data-driven classical detectors (multivariate statistical process monitoring).

* :mod:`fdi.datadriven.pca` - PCA and dynamic PCA with Hotelling's T² and the
  SPE (Q) statistic, their F, chi-square, Jackson-Mudholkar and Box limits,
  as :class:`~fdi.decision.Detector`\ s and as window classifiers for the
  harness (registry names ``pca-t2``, ``pca-spe``, ``dpca-t2``, ``dpca-spe``);
  ``ewma`` filters the rows first (MEWMA on PCA, Lowry et al. 1992) and
  ``calibrate`` sets the threshold on separate healthy data;
* :mod:`fdi.datadriven.pca_math` - the PCA model, lagged and EWMA-filtered
  rows, the control limits and parallel analysis.
"""

from __future__ import annotations

from fdi.datadriven.pca import PCASPE, PCAT2, PCAWindowDetector
from fdi.datadriven.pca_math import (
    PCAModel,
    ewma_filter,
    fit_pca,
    lagged,
    parallel_analysis,
    spe_limit,
    t2_limit,
)

__all__ = [
    "PCASPE",
    "PCAT2",
    "PCAModel",
    "PCAWindowDetector",
    "ewma_filter",
    "fit_pca",
    "lagged",
    "parallel_analysis",
    "spe_limit",
    "t2_limit",
]
