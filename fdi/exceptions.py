"""Error and warning classes of the framework.

Every error subclasses a built-in (``ValueError`` or ``TypeError``), as in
python-control, so ``except ValueError`` keeps working for callers that do
not know this package.  Messages say which argument was wrong, what was
expected and what was found.
"""

from __future__ import annotations

__all__ = [
    "FaultSpecError",
    "JobError",
    "NyquistError",
    "NyquistWarning",
    "ParameterError",
    "SchedulerError",
    "ShapeError",
]


class ParameterError(ValueError):
    """An argument or a model parameter has an invalid value."""


class ShapeError(ParameterError):
    """An array argument has the wrong number of dimensions or the wrong shape."""


class FaultSpecError(ParameterError):
    """A fault specification names an unknown kind, target or mode, or is out of range."""


class NyquistError(ParameterError):
    """The sampling rate violates eq. (11), ``fs >= 2 f_max``, for a configured signature."""


class NyquistWarning(UserWarning):
    """Issued instead of :class:`NyquistError` when ``nyquist="warn"``."""


class JobError(ParameterError):
    """A benchmark job failed; the message names the method, the job and the original error.

    Raised by the harness (:mod:`fdi.bench.runner`) for an error of a
    method's factory, ``fit`` or ``predict`` (or an unusable prediction) and
    for any other error inside a job; the original exception is the
    ``__cause__`` where the job ran in this process.
    """


class SchedulerError(ParameterError):
    """The Dask scheduler at the given address does not answer."""
