"""Residual generators: observers, Kalman filters, parity relations, banks and UIOs.

Every generator follows the interface of :class:`ResidualGenerator`
(``fit(plant)``, vectorised ``residuals(U, Y)``, streaming ``reset``/``update``)
and is designed on the discrete (ZOH) model of a plant.
"""

from __future__ import annotations

from fdi.residuals.banks import (
    DedicatedObserverScheme,
    GeneralizedObserverScheme,
    SensorSignature,
)
from fdi.residuals.base import (
    DiscreteModel,
    LinearForm,
    LinearResidualGenerator,
    ResidualGenerator,
    discrete_model,
    record_signals,
)
from fdi.residuals.ekf import ExtendedKalmanResidual
from fdi.residuals.input_estimator import UnknownInputEstimator
from fdi.residuals.kalman import KalmanResidual, estimate_noise_variance
from fdi.residuals.luenberger import LuenbergerObserver, lmi_observer_gain, place_observer_gain
from fdi.residuals.parity import ParitySpace
from fdi.residuals.uio import UnknownInputObserver

__all__ = [
    "DedicatedObserverScheme",
    "DiscreteModel",
    "ExtendedKalmanResidual",
    "GeneralizedObserverScheme",
    "KalmanResidual",
    "LinearForm",
    "LinearResidualGenerator",
    "LuenbergerObserver",
    "ParitySpace",
    "ResidualGenerator",
    "SensorSignature",
    "UnknownInputEstimator",
    "UnknownInputObserver",
    "discrete_model",
    "estimate_noise_variance",
    "lmi_observer_gain",
    "place_observer_gain",
    "record_signals",
]
