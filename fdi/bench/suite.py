"""Suite files: which data, conditions, SNR levels, seeds and methods a study runs.

A suite is a TOML file (the studies of ``fdi reproduce`` under ``fdi/bench/suites/``)::

    [suite]
    name = "table3"
    description = "Every method on the paper preset"
    study = "table3"              # how REPORT.md presents it (free text for user suites)

    [data]
    presets = ["paper"]
    conditions = ["nominal"]      # or "shifted"
    snr_db = ["default", 15, 10]  # "default" is the preset's own level
    seeds = [0, 1, 2]
    train_records = ["all"]       # or integers: a learning curve

    [metrics]
    latency = true                # per-window and per-sample latency (perf_counter_ns)
    delay = true                  # detection delay on the test records + reference LLR

    [[methods]]
    name = "svm"                  # a registry name (fdi.bench.available_methods)
    params = { C = 10.0 }         # passed to the factory
    label = "SVM (C=10)"          # optional display name

    [quick]                       # optional overrides for ``--quick``
    data = { seeds = [0] }
    params = { lstm-fnn = { epochs = 20 } }

:func:`load_suite` validates all of it and names the offending key.
:meth:`Suite.jobs` expands the grid method x preset x condition x SNR x seed x
training size into :class:`~fdi.bench.jobs.Job` objects.
"""

from __future__ import annotations

import copy
import inspect
import itertools
import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fdi.bench.jobs import Job
from fdi.bench.registry import get_dataset, get_method
from fdi.exceptions import ParameterError

__all__ = ["SNR_DB_RANGE", "MethodEntry", "Suite", "load_suite", "parse_suite"]

_DATA_KEYS = {"presets", "conditions", "snr_db", "seeds", "train_records"}
_METRIC_KEYS = {"latency", "delay"}
_TOP_KEYS = {"suite", "data", "metrics", "methods", "quick"}


@dataclass(frozen=True)
class MethodEntry:
    """One ``[[methods]]`` entry: registry name, factory params, display label."""

    name: str
    params: dict[str, Any] = field(default_factory=dict)
    label: str = ""


@dataclass(frozen=True)
class Suite:
    """A parsed suite file (see the module docstring)."""

    name: str
    description: str
    study: str
    presets: tuple[str, ...]
    conditions: tuple[str, ...]
    snr_db: tuple[float | str | None, ...]
    seeds: tuple[int, ...]
    train_records: tuple[int | str, ...]
    methods: tuple[MethodEntry, ...]
    latency: bool = True
    delay: bool = True
    source: str = ""

    def jobs(self) -> list[Job]:
        """Expand the grid into jobs, in a stable order."""
        out = []
        for m, preset, cond, snr, seed, n_rec in itertools.product(
            self.methods,
            self.presets,
            self.conditions,
            self.snr_db,
            self.seeds,
            self.train_records,
        ):
            out.append(
                Job(
                    suite=self.name,
                    study=self.study,
                    method=m.name,
                    label=m.label or m.name,
                    params=m.params,
                    preset=preset,
                    condition=cond,
                    snr_db=snr,
                    seed=seed,
                    train_records=n_rec,
                    latency=self.latency,
                    delay=self.delay,
                )
            )
        return out


#: Bounds of a numeric ``[data] snr_db`` level, in dB.
SNR_DB_RANGE: tuple[float, float] = (-20.0, 120.0)

#: A name that becomes a path component (the suite name: ``results/<name>``).
_SAFE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")


def _list(where: str, value: Any) -> list[Any]:
    if not isinstance(value, list) or not value:
        raise ParameterError(f"{where} must be a non-empty list; found {value!r}")
    return value


def _unique(where: str, values: list[Any]) -> None:
    seen: list[Any] = []
    for v in values:
        if v in seen:
            raise ParameterError(f"{where}: every value must appear once; found {v!r} twice")
        seen.append(v)


def _check_keys(where: str, table: Any, allowed: set[str]) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise ParameterError(f"[{where}] must be a table; found {type(table).__name__}")
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ParameterError(
            f"unknown key(s) {', '.join(unknown)} in [{where}]; "
            f"expected {', '.join(sorted(allowed))}"
        )
    return table


def _check_path_name(where: str, value: Any) -> str:
    """``value`` if it is safe as one path component, else a ParameterError naming ``where``."""
    if not isinstance(value, str) or not value:
        raise ParameterError(f"{where} must be a non-empty string; found {value!r}")
    if not _SAFE_NAME.fullmatch(value):
        raise ParameterError(
            f"{where} becomes a folder name: expected letters, digits, '.', '_' or '-', "
            f"starting with a letter or digit (no '/', no '..'); found {value!r}"
        )
    return value


def _check_label(where: str, value: Any) -> str:
    if not isinstance(value, str):
        raise ParameterError(f"{where} must be a string; found {value!r}")
    if value and (not value.strip() or not value.isprintable()):
        raise ParameterError(
            f"{where} must be printable text on one line, not blank; found {value!r}"
        )
    return value


# ------------------------------------------------------------------ method parameters
def _named_params(obj: Any) -> set[str] | None:
    """Keyword names of ``obj``'s signature, or None when it takes ``**kwargs`` (or has none)."""
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return None
    kinds = [p.kind for p in sig.parameters.values()]
    if inspect.Parameter.VAR_KEYWORD in kinds:
        return None
    return {
        p.name
        for p in sig.parameters.values()
        if p.kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    }


def _accepted_params(factory: Any) -> tuple[set[str], str] | None:
    """Return the parameter names a factory accepts and its name, or None if unknowable.

    A factory with an explicit signature gives its keyword names; one that
    forwards ``**params`` is called once without parameters and the
    estimator it returns gives them (``get_params(deep=False)``, else its
    class signature).
    """
    names = _named_params(factory)
    what = getattr(factory, "__qualname__", None) or type(factory).__name__
    if names is not None:
        return names, what
    try:
        default = factory()
    except Exception:  # a factory that needs params: checked when built
        return None
    got: set[str] | None = None
    if callable(getattr(default, "get_params", None)):
        try:
            got = set(default.get_params(deep=False))
        except Exception:  # an odd get_params: fall back to the signature
            got = None
    if got is None:
        got = _named_params(type(default))
    return None if got is None else (got, type(default).__name__)


def _validate_estimator(est: Any) -> None:
    """Run the parameter checks an estimator offers without fitting it.

    Called, where present: the project's ``_check_params()``; scikit-learn's
    ``_validate_params()`` (estimators with ``_parameter_constraints``); and,
    for wrappers that build a scikit-learn model in ``fit`` through
    ``_make_model(seed, y)``, the same check on that model and every
    estimator nested in it (so ``C=-10`` of an SVM wrapper is caught here).
    """
    check = getattr(est, "_check_params", None)
    if callable(check):
        check()
    models: list[Any] = [est]
    make = getattr(est, "_make_model", None)
    if callable(make):
        try:
            inner = make(0, np.array([0, 0, 1, 1]))
        except Exception:  # the wrapper's own rules apply when it is fitted
            inner = None
        if inner is not None:
            models.append(inner)
            if callable(getattr(inner, "get_params", None)):
                models += list(inner.get_params(deep=True).values())
    for m in models:
        if getattr(type(m), "_parameter_constraints", None) and callable(
            getattr(m, "_validate_params", None)
        ):
            m._validate_params()


def _check_method_params(where: str, mname: str, factory: Any, params: dict[str, Any]) -> None:
    """Check a method's params against its factory without fitting anything."""
    accepted = _accepted_params(factory)
    if accepted is not None:
        names, what = accepted
        unknown = sorted(set(params) - names)
        if unknown:
            raise ParameterError(
                f"{where} (method {mname!r}): unknown parameter(s) {', '.join(unknown)}; "
                f"{what} accepts {', '.join(sorted(names)) or 'no parameters'}"
            )
    try:
        est = factory(**params)
        _validate_estimator(est)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{where} (method {mname!r}): {exc}") from exc


# ------------------------------------------------------------------ data values
def _snr_levels(where: str, values: list[Any]) -> list[float | str | None]:
    lo, hi = SNR_DB_RANGE
    out: list[float | str | None] = []
    for s in values:
        if s == "default" or s == "none":
            out.append(None if s == "none" else "default")
        elif isinstance(s, (int, float)) and not isinstance(s, bool):
            v = float(s)
            if not math.isfinite(v):
                raise ParameterError(f"{where}: expected finite numbers; found {s!r}")
            if not lo <= v <= hi:
                raise ParameterError(
                    f"{where}: expected levels in [{lo:g}, {hi:g}] dB; found {s!r}"
                )
            out.append(v)
        else:
            raise ParameterError(f"{where}: expected numbers, 'default' or 'none'; found {s!r}")
    _unique(where, out)
    return out


def _train_sizes(where: str, values: list[Any], specs: list[Any]) -> tuple[int | str, ...]:
    for n in values:
        if n != "all" and (isinstance(n, bool) or not isinstance(n, int) or n < 2):
            raise ParameterError(f"{where}: expected 'all' or integers >= 2; found {n!r}")
    _unique(where, values)
    for ds in specs:
        avail = getattr(ds, "train_records", None)
        if avail is None:
            continue
        too_many = [n for n in values if n != "all" and n > avail]
        if too_many:
            raise ParameterError(
                f"{where}: preset {ds.name!r} offers at most {avail} training records; "
                f"found {too_many[0]!r}"
            )
    return tuple(values)


def parse_suite(doc: dict[str, Any], *, quick: bool = False, source: str = "") -> Suite:
    """Validate a suite document (the parsed TOML) and build the :class:`Suite`.

    Everything is checked here, before any data set is built, and an error
    names the table and key (``[data] snr_db``, ``methods[2].params``):

    * ``[suite] name`` becomes the results folder ``results/<name>``: letters,
      digits, ``.``, ``_`` and ``-``, starting with a letter or digit;
    * ``[data]``: known presets and conditions; ``snr_db`` levels finite and
      within :data:`SNR_DB_RANGE` (or ``"default"``, ``"none"``); seeds
      non-negative integers; ``train_records`` ``"all"`` or integers >= 2, and
      no more than the records a preset offers for training where the
      registry knows that count (:attr:`~fdi.bench.registry.DatasetSpec.train_records`);
      no value twice in one list;
    * every method's ``params`` (with the ``[quick]`` ones merged in): names
      the factory (or the estimator it returns) accepts, and values the
      estimator's own parameter checks accept (:func:`_validate_estimator`);
      labels printable one-line text, unique;
    * the ``[quick]`` overrides are validated too when ``quick`` is false,
      so a suite that loads also loads with ``--quick``.

    Parameters
    ----------
    doc : dict
        The TOML document.
    quick : bool
        Apply the ``[quick]`` overrides.
    source : str
        Where the document came from (for error messages and the manifest).

    Returns
    -------
    Suite

    Raises
    ------
    ParameterError
        For any invalid table, key or value.
    """
    suite = _parse(doc, quick=quick, source=source)
    if not quick and isinstance(doc.get("quick"), dict) and doc["quick"]:
        _parse(doc, quick=True, source=source)
    return suite


def _parse(doc: dict[str, Any], *, quick: bool, source: str) -> Suite:

    doc = copy.deepcopy(doc)
    _check_keys("top level", doc, _TOP_KEYS)
    head = _check_keys("suite", doc.get("suite", {}), {"name", "description", "study"})
    name = _check_path_name("[suite] name", head.get("name"))
    for key in ("description", "study"):
        if key in head and not isinstance(head[key], str):
            raise ParameterError(f"[suite] {key} must be a string; found {head[key]!r}")
    data = _check_keys("data", doc.get("data", {}), _DATA_KEYS)
    metrics = _check_keys("metrics", doc.get("metrics", {}), _METRIC_KEYS)
    quick_tab = _check_keys("quick", doc.get("quick", {}), {"data", "params", "methods"})
    methods_raw = doc.get("methods")
    qdata = _check_keys("quick.data", quick_tab.get("data", {}), _DATA_KEYS)
    origin = {k: "[data]" for k in data}
    if quick:
        data.update(qdata)
        origin.update({k: "[quick] data" for k in qdata})
    if methods_raw is not None and not isinstance(methods_raw, list):
        raise ParameterError(
            f"[[methods]] must be an array of tables; found {type(methods_raw).__name__}"
        )
    all_names = [m.get("name") for m in (methods_raw or []) if isinstance(m, dict)]
    if quick and "methods" in quick_tab:
        keep = _list("[quick] methods", quick_tab["methods"])
        for k in keep:
            if k not in all_names:
                raise ParameterError(
                    f"[quick] methods: {k!r} is not a [[methods]] name of this suite; "
                    f"expected some of {', '.join(repr(n) for n in all_names)}"
                )
        methods_raw = [m for m in (methods_raw or []) if m.get("name") in set(keep)]
    if not isinstance(methods_raw, list) or not methods_raw:
        raise ParameterError("a suite needs at least one [[methods]] entry; found none")
    qparams = _check_keys(
        "quick.params", quick_tab.get("params", {}), set(quick_tab.get("params", {}))
    )
    for k, v in qparams.items():
        if k not in all_names:
            raise ParameterError(
                f"[quick] params: {k!r} is not a [[methods]] name of this suite; "
                f"expected some of {', '.join(repr(n) for n in all_names)}"
            )
        if not isinstance(v, dict):
            raise ParameterError(f"[quick] params.{k} must be a table; found {v!r}")
    methods = []
    seen = set()
    for i, m in enumerate(methods_raw):
        where = f"methods[{i}]"
        _check_keys(where, m, {"name", "params", "label"})
        mname = m.get("name")
        if not isinstance(mname, str):
            raise ParameterError(f"{where}.name must be a string; found {mname!r}")
        spec = get_method(mname)  # unknown names fail here, listing the registered ones
        params = m.get("params", {})
        if not isinstance(params, dict):
            raise ParameterError(f"{where}.params must be a table; found {params!r}")
        pwhere = f"{where}.params"
        if quick and mname in qparams:
            params = {**params, **qparams[mname]}
            pwhere = f"{where}.params with [quick] params.{mname}"
        _check_method_params(pwhere, mname, spec.factory, params)
        label = _check_label(f"{where}.label", m.get("label", ""))
        label = label or spec.label or mname
        key = label
        if key in seen:
            raise ParameterError(f"{where}: two methods share the label {key!r}; give one a label")
        seen.add(key)
        methods.append(MethodEntry(mname, params, label))

    def at(key: str) -> str:
        return f"{origin.get(key, '[data]')} {key}"

    preset_list = _list(at("presets"), data.get("presets", ["paper"]))
    specs = []
    for p in preset_list:
        try:
            specs.append(get_dataset(p))
        except (ParameterError, TypeError) as exc:
            raise ParameterError(f"{at('presets')}: {exc}") from None
    _unique(at("presets"), preset_list)
    presets = tuple(preset_list)
    cond_list = _list(at("conditions"), data.get("conditions", ["nominal"]))
    for c in cond_list:
        for ds in specs:
            if c not in ds.conditions:
                raise ParameterError(
                    f"{at('conditions')}: preset {ds.name!r} accepts "
                    f"{' or '.join(repr(x) for x in ds.conditions)}; found {c!r}"
                )
    _unique(at("conditions"), cond_list)
    conditions = tuple(cond_list)
    snrs = _snr_levels(at("snr_db"), _list(at("snr_db"), data.get("snr_db", ["default"])))
    seed_list = _list(at("seeds"), data.get("seeds", [0]))
    for s in seed_list:
        if isinstance(s, bool) or not isinstance(s, int) or s < 0:
            raise ParameterError(f"{at('seeds')}: expected non-negative integers; found {s!r}")
    _unique(at("seeds"), seed_list)
    seeds = tuple(seed_list)
    sizes = _train_sizes(
        at("train_records"), _list(at("train_records"), data.get("train_records", ["all"])), specs
    )
    for k in _METRIC_KEYS:
        if k in metrics and not isinstance(metrics[k], bool):
            raise ParameterError(f"[metrics] {k} must be true or false; found {metrics[k]!r}")
    return Suite(
        name=name,
        description=str(head.get("description", "")),
        study=str(head.get("study", name)),
        presets=presets,
        conditions=conditions,
        snr_db=tuple(snrs),
        seeds=seeds,
        train_records=sizes,
        methods=tuple(methods),
        latency=bool(metrics.get("latency", True)),
        delay=bool(metrics.get("delay", True)),
        source=source,
    )


def load_suite(path: str | os.PathLike[str], *, quick: bool = False) -> Suite:
    """Read and validate a suite TOML file (module docstring)."""
    p = Path(path)
    if not p.is_file():
        raise ParameterError(f"suite file {str(p)!r} does not exist")
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"suite file {str(p)!r} is not valid TOML: {exc}") from exc
    return parse_suite(doc, quick=quick, source=str(p))
