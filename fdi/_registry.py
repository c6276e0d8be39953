"""Shared pieces of the name registries: name rules and entry-point loading.

The method registry (:mod:`fdi.bench.registry`) and the data-set registry
(:mod:`fdi.datasets.registry`) name their entries the same way and find
plug-ins through entry points the same way.
"""

from __future__ import annotations

import re
import warnings
from importlib.metadata import entry_points
from typing import Any

from fdi.exceptions import ParameterError

__all__ = ["check_name", "load_entry_points"]

#: Registry names: safe as one path component (no ``/``, not ``.`` or ``..``).
_NAME = re.compile(r"[a-z0-9][a-z0-9._-]*")


def check_name(name: Any) -> str:
    """Return ``name`` if it is a valid registry name, else raise :class:`ParameterError`."""
    if not isinstance(name, str):
        raise TypeError(f"name must be a str; found {type(name).__name__}")
    if not _NAME.fullmatch(name):
        raise ParameterError(
            "name must be non-empty lower-case letters, digits, '-', '_' or '.', starting "
            f"with a letter or digit; found {name!r}"
        )
    return name


def load_entry_points(group: str, skip: set[str]) -> list[tuple[str, Any]]:
    """Load the entry points of ``group`` not named in ``skip``, as (name, object).

    A plug-in whose optional dependencies are missing is skipped with a warning.
    """
    out = []
    for ep in entry_points(group=group):
        if ep.name in skip:
            continue
        try:
            out.append((ep.name, ep.load()))
        except ImportError as exc:
            warnings.warn(
                f"entry point {ep.name!r} of {group!r} ({ep.value}) could not be imported: {exc}",
                RuntimeWarning,
                stacklevel=3,
            )
    return out
