"""Small argument checks shared by the public functions (internal)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fdi.exceptions import ParameterError, ShapeError


def check_finite_number(name: str, value: Any) -> float:
    """Return ``value`` as a float, or raise if it is not a finite real number."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a real number; found {type(value).__name__} {value!r}")
    out = float(value)
    if not math.isfinite(out):
        raise ParameterError(f"{name} must be finite; found {out!r}")
    return out


def check_positive(name: str, value: Any) -> float:
    """Return ``value`` as a float, or raise if it is not finite and > 0."""
    out = check_finite_number(name, value)
    if out <= 0.0:
        raise ParameterError(f"{name} must be > 0; found {out!r}")
    return out


def check_nonnegative(name: str, value: Any) -> float:
    """Return ``value`` as a float, or raise if it is not finite and >= 0."""
    out = check_finite_number(name, value)
    if out < 0.0:
        raise ParameterError(f"{name} must be >= 0; found {out!r}")
    return out


def check_in_range(name: str, value: Any, low: float, high: float) -> float:
    """Return ``value`` as a float, or raise if it lies outside ``[low, high]``."""
    out = check_finite_number(name, value)
    if not low <= out <= high:
        raise ParameterError(f"{name} must lie in [{low:g}, {high:g}]; found {out!r}")
    return out


def check_choice(name: str, value: Any, choices: Sequence[str]) -> str:
    """Return ``value`` if it is one of ``choices``, or raise listing the valid ones."""
    if not isinstance(value, str) or value not in choices:
        raise ParameterError(
            f"{name} must be one of {', '.join(repr(c) for c in choices)}; found {value!r}"
        )
    return value


def as_signal(name: str, value: Any, n: int, *, columns: int | None = None) -> NDArray[np.float64]:
    """Turn a profile argument into a finite array of ``n`` samples.

    Parameters
    ----------
    name : str
        Argument name used in error messages.
    value : float, array_like
        A constant, or an array with ``n`` rows (and ``columns`` columns when
        ``columns`` is given).
    n : int
        Number of samples expected.
    columns : int, optional
        If given, the result has shape ``(n, columns)``; otherwise ``(n,)``.
    """
    arr = np.asarray(value, dtype=float)
    shape: tuple[int, ...] = (n,) if columns is None else (n, columns)
    if arr.ndim == 0:
        arr = np.full(shape, float(arr))
    elif columns is not None and arr.ndim == 1 and arr.shape == (columns,):
        arr = np.broadcast_to(arr, shape).copy()
    if arr.shape != shape:
        raise ShapeError(f"{name} must have shape {shape}; found {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} must be finite everywhere; found NaN or inf")
    return arr


def check_int(name: str, value: Any, low: int) -> int:
    """Return ``value`` as an int ``>= low``, or raise."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an integer; found {type(value).__name__} {value!r}")
    out = int(value)
    if out < low:
        raise ParameterError(f"{name} must be >= {low}; found {out}")
    return out


def as_residuals(name: str, R: Any, n_residuals: int | None = None) -> NDArray[np.float64]:
    """Validate a residual array ``(n_samples, n_residuals)``; NaN allowed, inf not."""
    R = np.asarray(R, dtype=float)
    expected = "n_residuals" if n_residuals is None else str(n_residuals)
    if R.ndim != 2 or (n_residuals is not None and R.shape[1] != n_residuals):
        raise ShapeError(
            f"Incompatible dimensions of {name}; expected (n_samples, {expected}) "
            f"but found {R.shape}"
        )
    if R.shape[1] == 0:
        raise ShapeError(f"{name} must have at least one residual column; found {R.shape}")
    if np.isinf(R).any():
        row = int(np.flatnonzero(np.isinf(R).any(axis=1))[0])
        raise ParameterError(
            f"{name} must not contain inf (NaN marks a lost sample); found inf in row {row}"
        )
    return R


def valid_rows(X: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Rows without any NaN."""
    return np.asarray(~np.isnan(X).any(axis=1))
