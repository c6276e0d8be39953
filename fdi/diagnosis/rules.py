"""A rule-based diagnoser: thresholds on the residuals and a fixed expert rule table.

The "traditional rule-based" method of the paper's Table 3.  The thresholds
are those of :class:`~fdi.diagnosis.ModelBasedDiagnoser` (each residual
statistic calibrated on healthy windows for ``false_alarm_rate``); the class
is NOT learned from faulty data but read off a fixed table derived from the
structure of the residuals (which faults each one can see):

1. supply-voltage or vibration-mean statistic alarms -> **sensor** (a healthy
   bus sits at its rating and a healthy accelerometer has zero mean);
2. load-estimate or vibration-power statistic alarms, no observer residual
   alarms -> **mechanical** (the load estimate uses only current and speed, so
   it is blind to the drive);
3. both observer residuals (current and speed) alarm -> **actuator** (a drive
   fault moves both consistently);
4. exactly one observer residual alarms -> **sensor**;
5. an observer residual and a mechanical statistic together -> **mechanical**;
6. no alarm -> **healthy**.

Classes absent from the training labels are never predicted: a rule that
would give one falls back to the most frequent faulty training class.

``reset_stream()`` and ``update(x_t)`` apply the table at every sample, to
the window of the last samples (:meth:`ModelBasedDiagnoser.update_alarms`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.validation import check_is_fitted

from fdi.diagnosis.window import ModelBasedDiagnoser

__all__ = ["RuleBasedDiagnoser"]

_HEALTHY, _ACTUATOR, _SENSOR, _MECHANICAL = 0, 1, 2, 3
#: The statistics the rule table reads.
_RULE_STATISTICS = (
    "uio_current",
    "uio_speed",
    "load_estimate",
    "vibration_power",
    "supply_voltage",
    "vibration_mean",
)


class RuleBasedDiagnoser(ClassifierMixin, BaseEstimator):
    """Residual thresholds plus the fixed rule table of the module docstring.

    Parameters
    ----------
    false_alarm_rate : float
        Per-window, per-statistic false-alarm rate of the thresholds.
    plant : DCMotor, optional
        The nominal model (default ``DCMotor()``).
    fs : float
        Sampling rate of the windows.

    Attributes
    ----------
    diagnoser_ : ModelBasedDiagnoser
        The fitted residuals and thresholds (its learned signatures are unused).
    classes_ : ndarray
        Classes seen in ``fit``.
    """

    def __init__(self, false_alarm_rate: float = 0.01, plant: Any = None, fs: float = 2000.0):
        self.false_alarm_rate = false_alarm_rate
        self.plant = plant
        self.fs = fs

    def fit(self, X: Any, y: Any) -> RuleBasedDiagnoser:
        """Calibrate the residual thresholds on the healthy windows of ``X``.

        Parameters
        ----------
        X : array_like of shape (n_windows, window_len, n_channels)
        y : array_like of shape (n_windows,)
            Integer classes, 0 healthy.
        """
        self.diagnoser_ = ModelBasedDiagnoser(
            plant=self.plant, fs=self.fs, false_alarm_rate=self.false_alarm_rate
        ).fit(X, y)
        self.classes_ = np.asarray(self.diagnoser_.classes_)
        y = np.asarray(y)
        faulty = y[y != _HEALTHY]
        self.fallback_ = int(np.bincount(faulty).argmax()) if faulty.size else _HEALTHY
        return self

    def _rules(self, A: NDArray[np.bool_]) -> NDArray[np.int64]:
        names = self.diagnoser_.statistic_names_
        idx = {n: names.index(n) for n in _RULE_STATISTICS}
        obs_i, obs_w = A[:, idx["uio_current"]], A[:, idx["uio_speed"]]
        mech = A[:, idx["load_estimate"]] | A[:, idx["vibration_power"]]
        raw = A[:, idx["supply_voltage"]] | A[:, idx["vibration_mean"]]
        out = np.full(A.shape[0], _HEALTHY, dtype=np.int64)
        out[obs_i ^ obs_w] = _SENSOR
        out[obs_i & obs_w] = _ACTUATOR
        out[mech] = _MECHANICAL
        out[raw] = _SENSOR
        known = np.isin(out, self.classes_)
        out[~known] = self.fallback_
        return out

    def _check_fitted(self) -> None:
        if not hasattr(self, "diagnoser_"):
            check_is_fitted(self, "diagnoser_")

    def _one_hot(self, pred: NDArray[np.int64]) -> NDArray[np.float64]:
        P = np.zeros((pred.size, self.classes_.size))
        P[np.arange(pred.size), np.searchsorted(self.classes_, pred)] = 1.0
        return P

    def predict(self, X: Any) -> NDArray[np.int64]:
        """Apply the rule table to each window's alarm pattern."""
        self._check_fitted()
        return self._rules(np.asarray(self.diagnoser_.alarms(X), dtype=bool))

    def predict_proba(self, X: Any) -> NDArray[np.float64]:
        """One-hot of :meth:`predict` (a rule gives no graded confidence)."""
        return self._one_hot(self.predict(X))

    def reset_stream(self) -> RuleBasedDiagnoser:
        """Start a new stream (:meth:`ModelBasedDiagnoser.reset_stream` of ``diagnoser_``).

        Returns
        -------
        RuleBasedDiagnoser
            ``self``.

        Raises
        ------
        sklearn.exceptions.NotFittedError
            Before ``fit``.
        """
        self._check_fitted()
        self.diagnoser_.reset_stream()
        return self

    def update(self, x_t: Any) -> NDArray[np.float64]:
        """Feed one sample; return the one-hot class of the window that ends with it.

        ``predict_proba`` of the last ``window_len_`` samples since
        :meth:`reset_stream`, NaN-padded at the front until that many have
        come: the rule table on
        :meth:`ModelBasedDiagnoser.update_alarms` (which reruns the batch
        kernel on the buffered window; its docstring has the errors).

        Parameters
        ----------
        x_t : array_like of shape (n_channels,)
            One sample of every channel (NaN: lost).

        Returns
        -------
        ndarray of shape (n_classes,)

        Raises
        ------
        sklearn.exceptions.NotFittedError
            Before ``fit``.
        """
        self._check_fitted()
        alarms = self.diagnoser_.update_alarms(x_t)
        return self._one_hot(self._rules(alarms[None]))[0]
