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

import threading
from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Any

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
_STATE = {"builtin": False, "entry_points": False}


def _check_name(name: Any) -> str:
    if not isinstance(name, str):
        raise TypeError(f"name must be a str; found {type(name).__name__}")
    ok = name and all(c.isalnum() or c in "-_." for c in name) and name == name.lower()
    if not ok:
        raise ParameterError(
            f"name must be non-empty lower-case letters, digits, '-', '_' or '.'; found {name!r}"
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
    """
    _check_name(name)
    if not callable(factory):
        raise TypeError(f"factory must be callable; found {type(factory).__name__}")
    if family not in _FAMILIES:
        raise ParameterError(f"family must be one of {', '.join(_FAMILIES)}; found {family!r}")
    spec = MethodSpec(name, factory, family, description, label or name)
    with _LOCK:
        if name in _REGISTRY and not overwrite and _REGISTRY[name].factory is not factory:
            raise ParameterError(
                f"method {name!r} is already registered (by {_REGISTRY[name].factory!r}); "
                "pass overwrite=True to replace it"
            )
        _REGISTRY[name] = spec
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
    """Register the built-in methods and the entry points, once per process."""
    if not _STATE["builtin"]:
        _STATE["builtin"] = True
        from fdi.bench import builtin

        builtin.register_builtin()
    if not _STATE["entry_points"]:
        _STATE["entry_points"] = True
        for name, obj in _plugins(ENTRY_POINT_GROUP, set(_REGISTRY)):
            if isinstance(obj, MethodSpec):
                register(
                    name,
                    obj.factory,
                    family=obj.family,
                    description=obj.description,
                    label=obj.label,
                )
            else:
                register(
                    name,
                    obj,
                    family=getattr(obj, "fdi_family", "user"),
                    description=getattr(obj, "fdi_description", ""),
                    label=getattr(obj, "fdi_label", ""),
                )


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
@dataclass(frozen=True)
class DatasetSpec:
    """A data set a suite can name in ``[data] presets``.

    Attributes
    ----------
    name : str
        The preset name.
    loader : callable
        ``loader(seed=int, snr_db=float | "default" | None, condition=str)``
        returns a :class:`fdi.data.Dataset` (train/val/test splits by record).
    conditions : tuple of str
        The conditions the loader accepts.
    description : str
        One line for listings.
    """

    name: str
    loader: Callable[..., Any]
    conditions: tuple[str, ...] = ("nominal",)
    description: str = ""


_DATASETS: dict[str, DatasetSpec] = {}
_DATA_STATE = {"loaded": False}


def register_dataset(
    name: str,
    loader: Callable[..., Any],
    *,
    conditions: tuple[str, ...] = ("nominal",),
    description: str = "",
    overwrite: bool = False,
) -> DatasetSpec:
    """Bind a preset name to a data-set loader (see :class:`DatasetSpec`)."""
    _check_name(name)
    if not callable(loader):
        raise TypeError(f"loader must be callable; found {type(loader).__name__}")
    spec = DatasetSpec(name, loader, tuple(conditions), description)
    with _LOCK:
        if name in _DATASETS and not overwrite and _DATASETS[name].loader is not loader:
            raise ParameterError(
                f"data set {name!r} is already registered; pass overwrite=True to replace it"
            )
        _DATASETS[name] = spec
    return spec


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
    if _DATA_STATE["loaded"]:
        return
    _DATA_STATE["loaded"] = True
    from fdi.data.presets import PRESETS

    for preset in PRESETS:
        if preset not in _DATASETS:
            register_dataset(
                preset,
                _paper_loader(preset),
                conditions=("nominal", "shifted"),
                description=f"DC motor, fdi.data.make_dataset({preset!r})",
            )
    for multiple in SEVERITY_MULTIPLES:
        name = f"severity-{multiple:g}"
        if name not in _DATASETS:
            register_dataset(
                name,
                _severity_loader(multiple),
                description=f"DC motor, the limit preset's faults rescaled to {multiple:g}x "
                "the detection limit",
            )
    for name, obj in _plugins(DATASET_ENTRY_POINT_GROUP, set(_DATASETS)):
        if isinstance(obj, DatasetSpec):
            register_dataset(
                name, obj.loader, conditions=obj.conditions, description=obj.description
            )
        else:
            register_dataset(name, obj)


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
