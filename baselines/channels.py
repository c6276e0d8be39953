"""The input layout of the learned baselines: channel names, window checks and the motor model.

The DC-motor windows of :func:`fdi.data.window_record` carry the channels
:data:`DC_MOTOR_CHANNELS`; the feature transformers of
:mod:`baselines.features` and :mod:`baselines.residual_features` check their
inputs here, and :func:`resolve_motor` turns a preset name, a mapping of
parameters or :class:`~fdi.plants.dc_motor.DCMotorParams` into the motor
model that the physics and residual features use.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fdi.diagnosis.window import PAPER_CHANNELS
from fdi.exceptions import ParameterError, ShapeError
from fdi.plants.dc_motor import PRESETS, DCMotorParams

__all__ = ["DC_MOTOR_CHANNELS", "RESIDUAL_GENERATORS", "check_model_features", "resolve_motor"]


#: Channels of the DC-motor windows of :func:`fdi.data.window_record`, in order:
#: the five measured channels, then the known inputs (commanded voltage and the
#: speed setpoint, 0 in open loop); the layout of :data:`fdi.diagnosis.PAPER_CHANNELS`.
DC_MOTOR_CHANNELS: tuple[str, ...] = PAPER_CHANNELS


#: Residual generators of :class:`baselines.residual_features.ResidualFeatures`.
RESIDUAL_GENERATORS: tuple[str, ...] = ("uio", "luenberger")


def check_model_features(physics: Any, residuals: Any, features: str, ndim: int) -> bool:
    """Say whether model features are asked for; refuse them where they cannot be computed.

    Parameters
    ----------
    physics, residuals
        The estimator's ``physics`` and ``residuals`` parameters.
    features : str
        The estimator's ``features`` parameter.
    ndim : int
        Dimensions of the training input (3 for windows).

    Returns
    -------
    bool
        True when ``physics`` or ``residuals`` is set.

    Raises
    ------
    ParameterError
        If they are set for anything but 3-D windows with ``features="window"``.
    """
    wanted = physics is not None or residuals not in (False, None)
    if wanted and (features != "window" or ndim != 3):
        raise ParameterError(
            "physics and residuals are features of 3-D windows with features='window'; "
            f"found physics={physics!r}, residuals={residuals!r} with "
            f"features={features!r} and {ndim}-D input"
        )
    return wanted


def resolve_motor(motor: Any) -> DCMotorParams:
    """Return the :class:`~fdi.plants.dc_motor.DCMotorParams` that ``motor`` names.

    Parameters
    ----------
    motor : DCMotorParams, str, mapping or None
        ``None``: the defaults ``DCMotorParams()`` (maxon RE 40 148877); a
        preset name of :data:`fdi.plants.dc_motor.PRESETS`; a mapping of
        ``DCMotorParams`` fields (what a saved model stores); or the
        parameters themselves.

    Returns
    -------
    DCMotorParams

    Raises
    ------
    ParameterError
        For an unknown preset, unknown field names, invalid values or another type.
    """
    if motor is None:
        return DCMotorParams()
    if isinstance(motor, DCMotorParams):
        return motor
    what = (
        "motor must be DCMotorParams, a mapping of its fields, a preset name "
        f"({', '.join(PRESETS)}) or None"
    )
    if isinstance(motor, str):
        if motor not in PRESETS:
            raise ParameterError(f"{what}; found the unknown preset {motor!r}")
        return PRESETS[motor]
    if isinstance(motor, Mapping):
        known = {f.name for f in dataclasses.fields(DCMotorParams)}
        bad = sorted(str(k) for k in motor if k not in known)
        if bad:
            raise ParameterError(f"{what}; found unknown fields {bad}")
        return DCMotorParams(**dict(motor))
    raise ParameterError(f"{what}; found {type(motor).__name__}")


def _motor_json(motor: Any) -> Any:
    """``motor`` in a JSON-serialisable form that :func:`resolve_motor` reads back."""
    if motor is None or isinstance(motor, str):
        return motor
    if isinstance(motor, Mapping):
        return dict(motor)
    return dataclasses.asdict(resolve_motor(motor))


def _check_channel_names(names: Any, n: int, needs: Sequence[str], what: str) -> tuple[str, ...]:
    """Validate ``channel_names`` against ``n`` channels and the names ``what`` needs."""
    if isinstance(names, str) or not isinstance(names, Sequence):
        raise ParameterError(f"channel_names must be a sequence of channel names; found {names!r}")
    out = tuple(names)
    if not all(isinstance(c, str) for c in out):
        raise ParameterError(f"channel_names must be strings; found {list(out)!r}")
    if len(out) != n:
        raise ParameterError(
            f"channel_names must name every channel of X: expected {n} names, found "
            f"{len(out)} ({list(out)!r})"
        )
    if len(set(out)) != len(out):
        raise ParameterError(f"channel_names must be distinct; found {list(out)!r}")
    missing = [c for c in needs if c not in out]
    if missing:
        raise ParameterError(
            f"channel_names must contain {missing!r} for {what}; found {list(out)!r}"
        )
    return out


def _check_windows(X: Any, name: str = "X") -> NDArray[np.float64]:
    X = np.asarray(X, dtype=float)
    if X.ndim != 3:
        raise ShapeError(
            f"{name} must be windows of shape (n_windows, window_len, n_channels); found {X.shape}"
        )
    if X.shape[1] < 2:
        raise ShapeError(f"windows must hold at least 2 samples; found window_len={X.shape[1]}")
    return X


def _channel_index(channels: Sequence[int] | None, n: int, allow_empty: bool = False) -> list[int]:
    if channels is None:
        return list(range(n))
    idx = [int(c) for c in channels]
    bad = [c for c in idx if not 0 <= c < n]
    if bad or not (idx or allow_empty):
        raise ParameterError(f"channels must be indices in [0, {n}); found {list(channels)!r}")
    return idx
