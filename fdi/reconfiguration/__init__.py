"""Fault-tolerant control: reconfiguration policies, the closed loop and its response benchmark.

* Policies (:mod:`fdi.reconfiguration.policies`): one method,
  ``reconfigure(diagnosis, law)``; :func:`default_policy` maps each fault
  class to its reconfiguration.  The controllers and estimators they switch
  and read live in :mod:`fdi.control`, the diagnosers in :mod:`fdi.diagnosis`.
* :func:`simulate_closed_loop` runs plant, diagnoser and policy sample by
  sample; :func:`response_metrics` and :func:`run_response_benchmark` measure
  the reconfiguration response (IAE, ISE, recovery, delays, eq. 14).
"""

from __future__ import annotations

from fdi.reconfiguration.loop import ClosedLoopResult, Event, LoopScenario, simulate_closed_loop
from fdi.reconfiguration.policies import (
    ClassPolicy,
    ControlLaw,
    Diagnosis,
    DisturbanceFeedforward,
    ElectricalDerate,
    HoldAndPredict,
    NoReconfiguration,
    Policy,
    SwitchController,
    VirtualActuator,
    VirtualSensor,
    default_policy,
)
from fdi.reconfiguration.response import (
    BENCHMARK_FAULTS,
    calibrate_motor_diagnoser,
    criteria,
    response_metrics,
    response_table,
    run_response_benchmark,
    run_response_case,
)

__all__ = [
    "BENCHMARK_FAULTS",
    "ClassPolicy",
    "ClosedLoopResult",
    "ControlLaw",
    "Diagnosis",
    "DisturbanceFeedforward",
    "ElectricalDerate",
    "Event",
    "HoldAndPredict",
    "LoopScenario",
    "NoReconfiguration",
    "Policy",
    "SwitchController",
    "VirtualActuator",
    "VirtualSensor",
    "calibrate_motor_diagnoser",
    "criteria",
    "default_policy",
    "response_metrics",
    "response_table",
    "run_response_benchmark",
    "run_response_case",
    "simulate_closed_loop",
]
