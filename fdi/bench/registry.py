"""Method registry: names bound to factories, so the harness never imports a method's module.

A *method* is anything with the classifier face of :mod:`fdi.diagnoser`:
``fit(X, y)`` on windows ``(n_windows, window_len, n_channels)`` and
``predict(X)``, ideally ``predict_proba`` or ``decision_function`` (for ROC
curves).  The harness looks methods up by name:

* the model-based diagnosers of :mod:`fdi` register themselves here
  (:mod:`fdi.bench.builtin`);
* other packages register through the ``fdi.methods`` entry-point group
  (``baselines`` does so in this project's ``pyproject.toml``), which is how
  ``fdi`` reaches the learned baselines without importing them;
* a user registers a new detector with one call::

      from fdi.bench import register
      register("my-detector", MyDetector, family="user", description="...")

The factory is called with the method's ``params`` from the suite file as
keyword arguments and must return a fresh, unfitted estimator.
"""

from __future__ import annotations

import re
import threading
from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Any

from fdi.datasets.spec import DatasetSpec
from fdi.exceptions import ParameterError

__all__ = [
    "DATASET_ENTRY_POINT_GROUP",
    "ENTRY_POINT_GROUP",
    "SEVERITY_MULTIPLES",
    "DatasetSpec",
    "MethodSpec",
    "available_datasets",
    "available_methods",
    "get_dataset",
    "get_method",
    "register",
    "register_dataset",
    "unregister",
]

#: Entry-point group scanned for methods of other packages.
ENTRY_POINT_GROUP = "fdi.methods"
#: Entry-point group scanned for data sets (suite ``presets``) of other packages.
DATASET_ENTRY_POINT_GROUP = "fdi.datasets"

_FAMILIES = ("model-based", "learned", "rule", "user")
#: Registry names: safe as one path component (no ``/``, not ``.`` or ``..``).
_NAME = re.compile(r"[a-z0-9][a-z0-9._-]*")


@dataclass(frozen=True)
class MethodSpec:
    """A registered method.

    Attributes
    ----------
    name : str
        Registry name (lower case, ``-`` separated), as written in suite files.
    factory : callable
        ``factory(**params)`` returns a fresh unfitted estimator.
    family : str
        ``"model-based"``, ``"learned"``, ``"rule"`` or ``"user"`` (grouping in
        the tables).
    description : str
        One line for tables and ``fdi bench --list``.
    label : str
        Display name in tables and figures (defaults to ``name``).
    """

    name: str
    factory: Callable[..., Any]
    family: str = "user"
    description: str = ""
    label: str = ""

    def build(self, params: dict[str, Any] | None = None) -> Any:
        """Call the factory with ``params``; a bad parameter names the method."""
        try:
            return self.factory(**(params or {}))
        except TypeError as exc:
            raise ParameterError(
                f"method {self.name!r} rejected its params {sorted(params or {})}: {exc}"
            ) from exc


_REGISTRY: dict[str, MethodSpec] = {}
_LOCK = threading.Lock()
# Re-entrant: a plug-in imported while loading may call register(), which loads first.
_LOAD_LOCK = threading.RLock()
_STATE = {"builtin": False, "entry_points": False}


def _check_name(name: Any) -> str:
    if not isinstance(name, str):
        raise TypeError(f"name must be a str; found {type(name).__name__}")
    if not _NAME.fullmatch(name):
        raise ParameterError(
            "name must be non-empty lower-case letters, digits, '-', '_' or '.', starting "
            f"with a letter or digit; found {name!r}"
        )
    return name


def register(
    name: str,
    factory: Callable[..., Any],
    *,
    family: str = "user",
    description: str = "",
    label: str = "",
    overwrite: bool = False,
) -> MethodSpec:
    """Bind ``name`` to ``factory`` so suite files can name the method.

    Parameters
    ----------
    name : str
        Registry name, lower case (e.g. ``"my-detector"``).
    factory : callable
        Called as ``factory(**params)``; returns a fresh unfitted estimator
        with ``fit(X, y)`` and ``predict(X)``.
    family : {"model-based", "learned", "rule", "user"}
        Grouping in the tables.
    description, label : str
        One-line description and display name.
    overwrite : bool
        Replace an existing registration instead of raising.

    Returns
    -------
    MethodSpec

    Raises
    ------
    ParameterError
        If ``name`` is already registered to another factory and
        ``overwrite`` is false.  The built-in methods and the entry points
        are loaded before the check, so the outcome does not depend on
        whether anything was looked up before.
    """
    _check_name(name)
    if not callable(factory):
        raise TypeError(f"factory must be callable; found {type(factory).__name__}")
    if family not in _FAMILIES:
        raise ParameterError(f"family must be one of {', '.join(_FAMILIES)}; found {family!r}")
    _load()
    return _add(MethodSpec(name, factory, family, description, label or name), overwrite)


def _add(spec: MethodSpec, overwrite: bool) -> MethodSpec:
    """Store ``spec`` (no loading of built-ins or entry points; they call this)."""
    with _LOCK:
        old = _REGISTRY.get(spec.name)
        if old is not None and not overwrite and old.factory is not spec.factory:
            raise ParameterError(
                f"method {spec.name!r} is already registered (by {old.factory!r}); "
                "pass overwrite=True to replace it"
            )
        _REGISTRY[spec.name] = spec
    return spec


def unregister(name: str) -> None:
    """Remove ``name`` from the registry (KeyError-free: unknown names raise ParameterError)."""
    _load()
    with _LOCK:
        if name not in _REGISTRY:
            raise ParameterError(f"method {name!r} is not registered")
        del _REGISTRY[name]


def _plugins(group: str, skip: set[str]) -> list[tuple[str, Any]]:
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
            import warnings

            warnings.warn(
                f"entry point {ep.name!r} of {group!r} ({ep.value}) could not be imported: {exc}",
                RuntimeWarning,
                stacklevel=3,
            )
    return out


def _load() -> None:
    """Register the built-in methods and the entry points, once per process.

    Built-ins come first, then the entry points of :data:`ENTRY_POINT_GROUP`
    whose names are still free (a built-in name wins over a plug-in of the
    same name).  Registrations made while loading (an imported plug-in that
    registers itself) are kept.
    """
    with _LOAD_LOCK:
        if not _STATE["builtin"]:
            _STATE["builtin"] = True
            from fdi.bench import builtin

            builtin.register_builtin()
        if not _STATE["entry_points"]:
            _STATE["entry_points"] = True
            for name, obj in _plugins(ENTRY_POINT_GROUP, set(_REGISTRY)):
                if name in _REGISTRY:
                    continue
                _check_name(name)
                if isinstance(obj, MethodSpec):
                    spec = MethodSpec(
                        name, obj.factory, obj.family, obj.description, obj.label or name
                    )
                else:
                    if not callable(obj):
                        raise TypeError(
                            f"entry point {name!r} of {ENTRY_POINT_GROUP!r} must be a "
                            f"MethodSpec or a callable; found {type(obj).__name__}"
                        )
                    family = getattr(obj, "fdi_family", "user")
                    if family not in _FAMILIES:
                        raise ParameterError(
                            f"entry point {name!r} of {ENTRY_POINT_GROUP!r}: fdi_family must "
                            f"be one of {', '.join(_FAMILIES)}; found {family!r}"
                        )
                    spec = MethodSpec(
                        name,
                        obj,
                        family,
                        getattr(obj, "fdi_description", ""),
                        getattr(obj, "fdi_label", "") or name,
                    )
                _add(spec, overwrite=False)


def get_method(name: str) -> MethodSpec:
    """Return the registered method ``name`` (built-ins and entry points included)."""
    _check_name(name)
    _load()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ParameterError(
            f"unknown method {name!r}; registered: {', '.join(sorted(_REGISTRY))}"
        ) from None


def available_methods() -> dict[str, MethodSpec]:
    """All registered methods by name, sorted."""
    _load()
    return dict(sorted(_REGISTRY.items()))


# ---------------------------------------------------------------- data sets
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
    _check_name(name)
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


def _preset_train_records(preset: str) -> int:
    """Count the records a DC-motor preset gives for training (train plus val, per class).

    The same arithmetic as the split of :func:`fdi.data.make_dataset` (by
    record, per class, ``round(train * n)`` and ``max(1, round(val * n))``),
    without simulating anything.
    """
    from fdi.data.presets import PRESETS

    spec = PRESETS[preset]
    total = 0
    for count in spec.records_per_class.values():
        total += round(spec.split[0] * count) + max(1, round(spec.split[1] * count))
    return int(total)


def _paper_loader(preset: str) -> Callable[..., Any]:
    def load(*, seed: int, snr_db: Any, condition: str) -> Any:
        from fdi.data import make_dataset

        return make_dataset(preset, seed=seed, snr_db=snr_db, condition=condition)

    load.__name__ = f"load_{preset}"
    return load


#: Multiples of the detection limit of the severity sweep's data sets ``severity-<m>``.
SEVERITY_MULTIPLES: tuple[float, ...] = (0.3, 1.0, 3.0, 10.0, 30.0, 100.0)


def _severity_loader(multiple: float) -> Callable[..., Any]:
    def load(*, seed: int, snr_db: Any, condition: str) -> Any:
        from fdi.data import make_dataset

        return make_dataset(
            "limit", seed=seed, snr_db=snr_db, condition=condition, severity=multiple
        )

    load.__name__ = f"load_severity_{multiple:g}"
    return load


def _load_datasets() -> None:
    """Register the DC-motor presets and the data-set entry points, once per process."""
    with _LOAD_LOCK:
        if _DATA_STATE["loaded"]:
            return
        _DATA_STATE["loaded"] = True
        from fdi.data.presets import PRESETS

        for preset in PRESETS:
            _add_dataset(
                DatasetSpec(
                    preset,
                    _paper_loader(preset),
                    ("nominal", "shifted"),
                    f"DC motor, fdi.data.make_dataset({preset!r})",
                    _preset_train_records(preset),
                ),
                overwrite=True,
            )
        limit_records = _preset_train_records("limit")
        for multiple in SEVERITY_MULTIPLES:
            name = f"severity-{multiple:g}"
            _add_dataset(
                DatasetSpec(
                    name,
                    _severity_loader(multiple),
                    ("nominal",),
                    f"DC motor, the limit preset's faults rescaled to {multiple:g}x "
                    "the detection limit",
                    # an upper bound: records that cannot reach the multiple are left out
                    limit_records,
                ),
                overwrite=True,
            )
        for name, obj in _plugins(DATASET_ENTRY_POINT_GROUP, set(_DATASETS)):
            if name in _DATASETS:
                continue
            _check_name(name)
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
