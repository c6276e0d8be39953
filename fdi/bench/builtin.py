"""The model-based methods of :mod:`fdi`, registered under their suite names.

Each name is a :class:`~fdi.diagnosis.ModelBasedDiagnoser` with one choice of
residual generator for the current/speed residual pair and of window
statistic (the module docstring of :mod:`fdi.diagnosis` gives both):

============================  =======================================================
``uio-mean``                  unknown-input observer (load decoupled), mean statistic
``luenberger-cusum``          Luenberger observer, two-sided CUSUM
``kalman-chi2``               Kalman innovations (load as process noise), chi-square
``parity-glr``                parity space, GLR for a mean change
``observer-bank``             dedicated observer scheme (one residual per sensor)
``rule-threshold``            threshold on the residual norm, dominant-residual rule
============================  =======================================================
"""

from __future__ import annotations

from typing import Any

from fdi.diagnosis.rules import RuleBasedDiagnoser
from fdi.diagnosis.window import ModelBasedDiagnoser

__all__ = ["builtin_methods"]

_VARIANTS = {
    "uio-mean": ("uio", "mean", "UIO + mean", "Unknown-input observer, window mean test"),
    "luenberger-cusum": (
        "luenberger",
        "cusum",
        "Luenberger + CUSUM",
        "Luenberger observer residuals, two-sided CUSUM per window",
    ),
    "kalman-chi2": (
        "kalman",
        "chi2",
        "Kalman + chi2",
        "Kalman innovations (load as process noise), chi-square test",
    ),
    "parity-glr": ("parity", "glr", "Parity + GLR", "Parity-space residuals, GLR mean change"),
    "observer-bank": (
        "bank",
        "mean",
        "Observer bank",
        "Dedicated observer scheme, one residual per sensor",
    ),
}


def _diagnoser_factory(residual: str, decision: str) -> Any:
    def factory(**params: Any) -> Any:

        kw: dict[str, Any] = {"residual": residual, "decision": decision}
        kw.update(params)
        return ModelBasedDiagnoser(**kw)

    factory.__name__ = f"model_based_{residual}_{decision}"
    factory.__qualname__ = factory.__name__
    return factory


def _rule_factory(**params: Any) -> Any:

    return RuleBasedDiagnoser(**params)


def builtin_methods() -> list[tuple[str, Any, str, str, str]]:
    """List the built-in model-based methods, in registration order.

    Returns
    -------
    list of tuple
        ``(name, factory, family, description, label)`` per method: the
        fields of :class:`fdi.bench.registry.MethodSpec`, which the registry
        stores before any entry point loads.
    """
    specs: list[tuple[str, Any, str, str, str]] = [
        (name, _diagnoser_factory(res, dec), "model-based", desc, label)
        for name, (res, dec, label, desc) in _VARIANTS.items()
    ]
    specs.append(
        (
            "rule-threshold",
            _rule_factory,
            "rule",
            "Threshold on the residual norm, class of the dominant residual",
            "Rule-based",
        )
    )
    return specs
