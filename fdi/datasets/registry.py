"""Data-set registry: preset names bound to loaders, so a suite names its data by string.

The DC-motor presets (:func:`fdi.datasets.motor.motor_datasets`) are built in;
other packages add data sets through the ``fdi.datasets`` entry-point group
(the Tennessee Eastman presets of :mod:`fdi.datasets.tep` do so in this
project's ``pyproject.toml``); a user adds one with :func:`register_dataset`.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from fdi._registry import check_name, load_entry_points
from fdi.datasets.motor import SEVERITY_MULTIPLES, motor_datasets
from fdi.datasets.spec import DatasetSpec
from fdi.exceptions import ParameterError

__all__ = [
    "DATASET_ENTRY_POINT_GROUP",
    "SEVERITY_MULTIPLES",
    "DatasetSpec",
    "available_datasets",
    "get_dataset",
    "register_dataset",
]

#: Entry-point group scanned for data sets (suite ``presets``) of other packages.
DATASET_ENTRY_POINT_GROUP = "fdi.datasets"

_LOCK = threading.Lock()
# Re-entrant: a plug-in imported while loading may call register_dataset(), which loads first.
_LOAD_LOCK = threading.RLock()
_DATASETS: dict[str, DatasetSpec] = {}
_DATA_STATE = {"loaded": False}


def register_dataset(
    name: str,
    loader: Callable[..., Any],
    *,
    conditions: tuple[str, ...] = ("nominal",),
    description: str = "",
    overwrite: bool = False,
    train_records: int | None = None,
) -> DatasetSpec:
    """Bind a preset name to a data-set loader (see :class:`DatasetSpec`).

    Parameters
    ----------
    name : str
        Preset name, lower case.
    loader : callable
        ``loader(seed=..., snr_db=..., condition=...)`` returns a data set.
    conditions : tuple of str
        The conditions the loader accepts.
    description : str
        One line for listings.
    overwrite : bool
        Replace an existing registration instead of raising.
    train_records : int, optional
        Records available for training (:attr:`DatasetSpec.train_records`).

    Returns
    -------
    DatasetSpec

    Raises
    ------
    ParameterError
        If ``name`` is already registered to another loader and ``overwrite``
        is false.  The DC-motor presets and the entry points are loaded
        before the check, so the outcome does not depend on whether anything
        was looked up before.
    """
    check_name(name)
    if not callable(loader):
        raise TypeError(f"loader must be callable; found {type(loader).__name__}")
    conds = _check_conditions(conditions)
    n_train = _check_train_records(train_records)
    _load_datasets()
    return _add_dataset(DatasetSpec(name, loader, conds, description, n_train), overwrite)


def _check_conditions(conditions: Any) -> tuple[str, ...]:
    if isinstance(conditions, str) or not all(isinstance(c, str) for c in conditions):
        raise ParameterError(f"conditions must be a tuple of str; found {conditions!r}")
    out = tuple(conditions)
    if not out:
        raise ParameterError("conditions must name at least one condition; found ()")
    return out


def _check_train_records(value: Any) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ParameterError(f"train_records must be None or an int >= 1; found {value!r}")
    return value


def _add_dataset(spec: DatasetSpec, overwrite: bool) -> DatasetSpec:
    """Store ``spec`` (no loading of presets or entry points; they call this)."""
    with _LOCK:
        old = _DATASETS.get(spec.name)
        if old is not None and not overwrite and old.loader is not spec.loader:
            raise ParameterError(
                f"data set {spec.name!r} is already registered; pass overwrite=True to replace it"
            )
        _DATASETS[spec.name] = spec
    return spec


def _load_datasets() -> None:
    """Register the DC-motor presets and the data-set entry points, once per process."""
    with _LOAD_LOCK:
        if _DATA_STATE["loaded"]:
            return
        _DATA_STATE["loaded"] = True
        for spec in motor_datasets():
            _add_dataset(spec, overwrite=True)
        for name, obj in load_entry_points(DATASET_ENTRY_POINT_GROUP, set(_DATASETS)):
            if name in _DATASETS:
                continue
            check_name(name)
            if isinstance(obj, DatasetSpec):
                spec = DatasetSpec(
                    name, obj.loader, obj.conditions, obj.description, obj.train_records
                )
            elif callable(obj):
                spec = DatasetSpec(name, obj)
            else:
                raise TypeError(
                    f"entry point {name!r} of {DATASET_ENTRY_POINT_GROUP!r} must be a "
                    f"DatasetSpec or a callable; found {type(obj).__name__}"
                )
            _add_dataset(spec, overwrite=False)


def get_dataset(name: str) -> DatasetSpec:
    """Return the registered data set ``name`` (DC-motor presets and entry points)."""
    if not isinstance(name, str):
        raise TypeError(f"preset must be a str; found {type(name).__name__}")
    _load_datasets()
    try:
        return _DATASETS[name]
    except KeyError:
        raise ParameterError(
            f"unknown preset {name!r}; expected one of {', '.join(sorted(_DATASETS))}"
        ) from None


def available_datasets() -> dict[str, DatasetSpec]:
    """All registered data sets by name, sorted."""
    _load_datasets()
    return dict(sorted(_DATASETS.items()))
