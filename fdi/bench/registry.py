"""Method registry: names bound to factories, so the harness never imports a method's module.

A *method* is anything with the classifier face of :mod:`fdi.diagnosis`:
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
from typing import Any

from fdi._registry import check_name, load_entry_points
from fdi.bench.builtin import builtin_methods
from fdi.datasets.registry import (
    DATASET_ENTRY_POINT_GROUP,
    SEVERITY_MULTIPLES,
    DatasetSpec,
    available_datasets,
    get_dataset,
    register_dataset,
)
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
# Re-entrant: a plug-in imported while loading may call register(), which loads first.
_LOAD_LOCK = threading.RLock()
_STATE = {"builtin": False, "entry_points": False}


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
    check_name(name)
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
            for name, factory, family, description, label in builtin_methods():
                _add(MethodSpec(name, factory, family, description, label), overwrite=True)
        if not _STATE["entry_points"]:
            _STATE["entry_points"] = True
            for name, obj in load_entry_points(ENTRY_POINT_GROUP, set(_REGISTRY)):
                if name in _REGISTRY:
                    continue
                check_name(name)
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
    check_name(name)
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
