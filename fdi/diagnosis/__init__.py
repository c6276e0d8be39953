"""Diagnosis: window classifiers, the online diagnoser and the streaming diagnosers of the loop.

* :class:`ModelBasedDiagnoser` (:mod:`fdi.diagnosis.window`): residuals,
  window statistics and isolation behind the scikit-learn classifier face,
  scored on the same windows as the learned baselines;
  :class:`RuleBasedDiagnoser` (:mod:`fdi.diagnosis.rules`): fixed thresholds
  on the same statistics.
* :class:`OnlineDiagnoser` (:mod:`fdi.diagnosis.online`): generators and
  detectors one sample at a time through one fused compiled kernel.
* Streaming diagnosers for the closed loop (:mod:`fdi.diagnosis.streaming`):
  the :class:`StreamingDiagnoser` protocol, :class:`OracleDiagnoser`,
  :class:`ScriptedDiagnoser`, :class:`ProbaDiagnoser`,
  :class:`WindowDiagnoser`, :class:`SelectSignals`, :class:`IntegrityCheck`.
* The DC-motor residual bank (:mod:`fdi.diagnosis.bank`):
  :class:`ResidualBank`, :class:`ResidualTest`, :func:`motor_diagnoser`,
  :func:`torque_model`.
"""

from __future__ import annotations

from fdi.diagnosis.bank import ResidualBank, ResidualTest, motor_diagnoser, torque_model
from fdi.diagnosis.online import OnlineDiagnoser
from fdi.diagnosis.rules import RuleBasedDiagnoser
from fdi.diagnosis.streaming import (
    CHANNELS,
    INPUTS,
    IntegrityCheck,
    OracleDiagnoser,
    ProbaDiagnoser,
    ScriptedDiagnoser,
    SelectSignals,
    StreamingDiagnoser,
    WindowDiagnoser,
)
from fdi.diagnosis.window import DECISIONS, PAPER_CHANNELS, RESIDUALS, ModelBasedDiagnoser

__all__ = [
    "CHANNELS",
    "DECISIONS",
    "INPUTS",
    "PAPER_CHANNELS",
    "RESIDUALS",
    "IntegrityCheck",
    "ModelBasedDiagnoser",
    "OnlineDiagnoser",
    "OracleDiagnoser",
    "ProbaDiagnoser",
    "ResidualBank",
    "ResidualTest",
    "RuleBasedDiagnoser",
    "ScriptedDiagnoser",
    "SelectSignals",
    "StreamingDiagnoser",
    "WindowDiagnoser",
    "motor_diagnoser",
    "torque_model",
]
