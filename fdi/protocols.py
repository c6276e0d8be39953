"""The streaming protocols: one sample in, one answer out, after an explicit ``reset``.

Every online part of the framework has the same two-call shape, checked
structurally (:class:`typing.Protocol`, ``isinstance`` works at run time):

* :class:`StreamingGenerator`: a fitted residual generator
  (:mod:`fdi.residuals`); ``update(u, y)`` takes the known inputs and the
  measurements of one sample and returns its residual vector.
* :class:`StreamingDetector`: a fitted detector (:mod:`fdi.decision`,
  :mod:`fdi.datadriven`); ``update(r)`` takes one residual sample and returns
  its score, setting ``alarm_``.
* :class:`StreamingDiagnoser`: what the closed loop
  (:func:`fdi.reconfiguration.simulate_closed_loop`) calls every sample;
  ``update(u, y)`` returns a fault class (0 healthy, -1 unknown).

The rules they share (checked for every public estimator by
``tests/test_conformance.py``): ``reset()`` starts a new record; streaming a
record after ``reset()`` gives the batch method's numbers (``residuals``,
``decision_function``); a lost measurement (NaN in ``y`` or ``r``) is held
over, never an error, while a non-finite known input raises
:class:`~fdi.exceptions.ParameterError` wherever the known inputs are read
(the generators, :class:`~fdi.diagnosis.OnlineDiagnoser`,
:class:`~fdi.diagnosis.ResidualBank`).
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

__all__ = ["StreamingDetector", "StreamingDiagnoser", "StreamingGenerator"]


@runtime_checkable
class StreamingGenerator(Protocol):
    """A residual generator run one sample at a time."""

    def reset(self, x0: Any = None) -> Any:
        """Clear the filter state (``x0``: initial estimate; default: the generator's rule)."""
        ...

    def update(self, u: Any, y: Any) -> NDArray[np.float64]:
        """Process one sample; return the residual ``(n_residuals,)`` (NaN for a lost ``y``)."""
        ...


@runtime_checkable
class StreamingDetector(Protocol):
    """A detector run one residual sample at a time."""

    def reset(self) -> Any:
        """Clear the statistic for a new record."""
        ...

    def update(self, r: Any) -> float:
        """Process one residual sample; return its score (a NaN sample repeats the last)."""
        ...


@runtime_checkable
class StreamingDiagnoser(Protocol):
    """What the closed loop needs from a diagnoser (``onset_`` is optional)."""

    def reset(self) -> Any:
        """Clear the state for a new run."""
        ...

    def update(self, u: Any, y: Any) -> int:
        """Process one sample; return the class (0 healthy, -1 unknown)."""
        ...
