"""The model-based methods of :mod:`fdi`, registered under their suite names.

Each name is a :class:`~fdi.diagnoser.ModelBasedDiagnoser` with one choice of
residual generator for the current/speed residual pair and of window
statistic (the module docstring of :mod:`fdi.diagnoser` gives both):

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

__all__ = ["register_builtin"]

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
        from fdi.diagnoser import ModelBasedDiagnoser

        kw: dict[str, Any] = {"residual": residual, "decision": decision}
        kw.update(params)
        return ModelBasedDiagnoser(**kw)

    factory.__name__ = f"model_based_{residual}_{decision}"
    factory.__qualname__ = factory.__name__
    return factory


def _rule_factory(**params: Any) -> Any:
    from fdi.rules import RuleBasedDiagnoser

    return RuleBasedDiagnoser(**params)


def register_builtin() -> None:
    """Register the model-based methods (called once by the registry, before any entry point).

    The specs are stored directly, without the loading step of
    :func:`fdi.bench.registry.register` (the registry is loading when it
    calls this).
    """
    from fdi.bench.registry import MethodSpec, _add

    for name, (res, dec, label, desc) in _VARIANTS.items():
        _add(
            MethodSpec(name, _diagnoser_factory(res, dec), "model-based", desc, label),
            overwrite=True,
        )
    _add(
        MethodSpec(
            "rule-threshold",
            _rule_factory,
            "rule",
            "Threshold on the residual norm, class of the dominant residual",
            "Rule-based",
        ),
        overwrite=True,
    )
