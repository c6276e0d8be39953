"""Plant models with fault injection: the DC motor (primary) and the three-tank system."""

from __future__ import annotations

from fdi.plants.base import Controller, Plant, PlantRun
from fdi.plants.dc_motor import PRESETS, DCMotor, DCMotorParams, SpeedPIGains
from fdi.plants.three_tank import ThreeTank, ThreeTankParams

__all__ = [
    "PRESETS",
    "Controller",
    "DCMotor",
    "DCMotorParams",
    "Plant",
    "PlantRun",
    "SpeedPIGains",
    "ThreeTank",
    "ThreeTankParams",
]
