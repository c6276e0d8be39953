r"""Model residuals of a DC-motor residual generator as window features.

:class:`ResidualFeatures` designs one of the residual generators of
:mod:`fdi.residuals` on :class:`fdi.plants.DCMotor` at the windows' sampling
rate and runs it over every window, so a learned classifier sees what the
model-based methods see:

``"uio"`` (default)
    :class:`~fdi.residuals.UnknownInputObserver` with the load torque as the
    unknown input (default bandwidth ``fs / 20``): the residuals are
    decoupled from the load, which the windows do not carry, so they stay
    near zero for the healthy motor under any load.
``"luenberger"``
    :class:`~fdi.residuals.LuenbergerObserver` placed at ``bandwidth_hz``
    (default ``fs / 20``) with the load input set to zero: a load shows in
    its residuals as an offset.

The generator's known input is the commanded voltage (channel
``voltage_cmd``; a ``load`` input gets zeros), its outputs the measured
``current`` and ``speed``; channels are found by name in ``channel_names``.
Missing samples are filled first (:func:`baselines.features.fill_missing`).

Every window starts its own run of the generator from the generator's
initial state for the window's first sample (the equilibrium of the first
input, for the UIO fitted to the first output); residual :math:`r_j`
(output :math:`j`, scaled by its rated value: :math:`I_n` for the current,
:math:`\omega_n` for the speed) then gives three features over the samples
``skip .. L-1``:

.. math::

    \bar r_j, \qquad \sqrt{\overline{r_j^2}}, \qquad
    \sqrt{\overline{(r_j - \bar r_j)^2}}

(mean, RMS, standard deviation).  The first ``skip`` samples hold the
observer's transient from that start; by default ``skip`` is the number of
samples in which the slowest observer mode decays by :math:`10^3`,
:math:`\lceil \ln 10^{-3} / \ln \rho \rceil` with :math:`\rho` the spectral
radius of the observer's state matrix (32 samples for the default UIO at
2 kHz, 22 for the Luenberger observer).

The generator is an LTI filter of :math:`w = [u; y]`
(:class:`fdi.residuals.LinearForm`, :math:`\xi_{k+1} = F \xi_k + G w_k`,
:math:`r_k = H \xi_k + J w_k`), so the windows run together: one recursion
over the ``L`` samples of a window, each step a matrix product over all
windows at once; the initial state is linear in the first sample, and its
matrix is read from the generator once in :meth:`ResidualFeatures.fit`.
The result equals the generator's own batch ``residuals(U, Y)`` on each
window (tested).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted

from baselines.channels import (
    DC_MOTOR_CHANNELS,
    RESIDUAL_GENERATORS,
    _check_channel_names,
    _check_windows,
    resolve_motor,
)
from fdi.data.windows import fill_missing
from fdi.exceptions import ParameterError, ShapeError
from fdi.plants.dc_motor import DCMotor
from fdi.residuals import LuenbergerObserver, UnknownInputObserver

__all__ = ["RESIDUAL_STATS", "ResidualFeatures"]

#: Statistics of every residual, in output order.
RESIDUAL_STATS: tuple[str, ...] = ("mean", "rms", "std")

#: The default ``skip`` lets the slowest observer mode decay by this factor.
_TRANSIENT_DECAY = 1e-3

#: Window channel of each generator signal.
_SIGNAL_CHANNEL = {"voltage": "voltage_cmd", "current": "current", "speed": "speed"}


class ResidualFeatures(TransformerMixin, BaseEstimator):
    """Mean, RMS and standard deviation of model residuals over each window (module docstring).

    Parameters
    ----------
    generator : {"uio", "luenberger"}
        The residual generator (module docstring).
    fs : float
        Sampling rate of the windows in Hz; the generator is designed on the
        zero-order-hold model at this rate.
    motor : DCMotorParams, str, mapping or None
        Motor parameters of the model (:func:`baselines.features.resolve_motor`);
        ``None``: ``DCMotorParams()``.
    channel_names : sequence of str
        Name of every channel of the windows, in order (default
        :data:`baselines.features.DC_MOTOR_CHANNELS`); must contain
        ``"current"``, ``"speed"`` and ``"voltage_cmd"``.
    bandwidth_hz : float, optional
        Observer bandwidth in Hz; default ``fs / 20``.
    skip : int, optional
        Samples left out at the start of every window (the observer
        transient); default from the observer's slowest mode (module docstring).

    Attributes
    ----------
    generator_ : LinearResidualGenerator
        The fitted residual generator.
    skip_ : int
        Samples left out at the start of every window.
    init_map_ : ndarray of shape (n_internal, n_inputs + n_outputs)
        The generator's initial internal state as a linear map of the first
        sample's ``[u; y]``.
    feature_names_ : tuple of str
        ``res_<residual>_<stat>`` for every residual and statistic.
    n_channels_ : int
        Channels of the windows seen in :meth:`fit`.
    """

    def __init__(
        self,
        generator: str = "uio",
        fs: float = 2000.0,
        motor: Any = None,
        channel_names: Sequence[str] = DC_MOTOR_CHANNELS,
        bandwidth_hz: float | None = None,
        skip: int | None = None,
    ) -> None:
        self.generator = generator
        self.fs = fs
        self.motor = motor
        self.channel_names = channel_names
        self.bandwidth_hz = bandwidth_hz
        self.skip = skip

    def fit(self, X: Any, y: Any = None) -> ResidualFeatures:
        """Design the residual generator on the DC motor and record the layout.

        Parameters
        ----------
        X : array-like of shape (n_windows, window_len, n_channels)
            Windows (only their channel count is used).
        y : ignored

        Returns
        -------
        ResidualFeatures
            ``self``.

        Raises
        ------
        ParameterError
            For an unknown generator, an invalid ``fs``, ``bandwidth_hz``,
            ``skip`` or ``motor``, or ``channel_names`` that do not match the windows.
        """
        X = _check_windows(X)
        if self.generator not in RESIDUAL_GENERATORS:
            raise ParameterError(
                f"generator must be one of {RESIDUAL_GENERATORS}; found {self.generator!r}"
            )
        fs = self.fs
        if isinstance(fs, bool) or not isinstance(fs, (int, float, np.integer, np.floating)):
            raise ParameterError(f"fs must be finite and > 0; found {fs!r}")
        if not (np.isfinite(fs) and fs > 0):
            raise ParameterError(f"fs must be finite and > 0; found {fs!r}")
        sk = self.skip
        if sk is not None and (
            isinstance(sk, bool) or not isinstance(sk, (int, np.integer)) or sk < 0
        ):
            raise ParameterError(f"skip must be None or an int >= 0; found {sk!r}")
        names = _check_channel_names(
            self.channel_names, X.shape[2], tuple(_SIGNAL_CHANNEL.values()), "ResidualFeatures"
        )
        self.motor_ = resolve_motor(self.motor)
        plant = DCMotor(self.motor_)
        bw = float(fs) / 20.0 if self.bandwidth_hz is None else self.bandwidth_hz
        gen: Any
        if self.generator == "uio":
            gen = UnknownInputObserver(fs=float(fs), bandwidth_hz=bw)
        else:
            gen = LuenbergerObserver(fs=float(fs), bandwidth_hz=bw)
        gen.fit(plant)
        model = gen.model_
        self.u_columns_ = [
            names.index(_SIGNAL_CHANNEL[n]) if n in _SIGNAL_CHANNEL else None for n in model.inputs
        ]
        self.y_columns_ = [names.index(_SIGNAL_CHANNEL[n]) for n in model.outputs]
        rated = {"current": self.motor_.I_rated, "speed": self.motor_.w_rated}
        self.scale_ = np.array([rated[n] for n in model.outputs])
        # The initial state is linear in the first sample [u0; y0]: read its matrix
        # column by column and check it on one more point.
        nu, ny = len(model.inputs), len(model.outputs)
        basis = np.eye(nu + ny)
        S = np.column_stack([gen.initial_state(b[:nu], b[nu:]) for b in basis])
        probe = np.linspace(0.5, 1.5, nu + ny)
        ref = gen.initial_state(probe[:nu], probe[nu:])
        if not np.allclose(S @ probe, ref, rtol=1e-9, atol=1e-12 * max(1.0, np.abs(ref).max())):
            raise ParameterError(  # pragma: no cover - both generators start linearly
                f"the initial state of {type(gen).__name__} is not linear in the first sample"
            )
        self.init_map_ = S
        rho = float(np.max(np.abs(np.linalg.eigvals(gen.form_.F))))
        if sk is None:
            if not rho < 1.0:  # pragma: no cover - the designs are stable
                raise ParameterError(f"the observer is not stable (spectral radius {rho:.6g})")
            sk = 0 if rho == 0.0 else math.ceil(math.log(_TRANSIENT_DECAY) / math.log(rho))
        self.skip_ = int(sk)
        self.generator_ = gen
        self.n_channels_ = X.shape[2]
        self.feature_names_ = tuple(
            f"res_{r}_{s}" for r in gen.residual_names_ for s in RESIDUAL_STATS
        )
        return self

    def get_feature_names_out(self, input_features: Any = None) -> NDArray[np.str_]:
        """Names of the output columns."""
        check_is_fitted(self, "feature_names_")
        return np.asarray(self.feature_names_, dtype=object)

    def residual_windows(self, X: Any) -> NDArray[np.float64]:
        """Scaled residuals of every sample of every window.

        Parameters
        ----------
        X : array-like of shape (n_windows, window_len, n_channels)

        Returns
        -------
        ndarray of shape (n_windows, window_len, n_residuals)
            :math:`r_j` divided by the rated value of output :math:`j`,
            transient included (nothing skipped).
        """
        check_is_fitted(self, "generator_")
        X = _check_windows(X)
        if X.shape[2] != self.n_channels_:
            raise ShapeError(f"X has {X.shape[2]} channels; expected {self.n_channels_} as in fit")
        filled, _ = fill_missing(X)
        return self._residuals(filled)

    def _residuals(self, filled: NDArray[np.float64]) -> NDArray[np.float64]:
        n, L, _ = filled.shape
        f = self.generator_.form_
        U = np.stack(
            [np.zeros((n, L)) if c is None else filled[:, :, c] for c in self.u_columns_], axis=2
        )
        Wuy = np.concatenate([U, filled[:, :, self.y_columns_]], axis=2)  # (n, L, nu + ny)
        drive = Wuy @ f.G.T  # (n, L, nxi)
        Ft = f.F.T
        xi = Wuy[:, 0, :] @ self.init_map_.T
        states = np.empty_like(drive)
        for k in range(L):  # one step for all windows at once
            states[:, k] = xi
            xi = xi @ Ft + drive[:, k]
        R: NDArray[np.float64] = (states @ f.H.T + Wuy @ f.J.T) / self.scale_
        return R

    def _features(self, filled: NDArray[np.float64]) -> NDArray[np.float64]:
        L = filled.shape[1]
        if self.skip_ >= L:
            raise ShapeError(
                f"windows of {L} samples leave none after skip={self.skip_} (the observer "
                "transient); use longer windows or a smaller skip"
            )
        R = self._residuals(filled)[:, self.skip_ :, :]
        mean = R.mean(axis=1)
        rms = np.sqrt((R**2).mean(axis=1))
        std = R.std(axis=1)
        out: NDArray[np.float64] = np.stack([mean, rms, std], axis=2).reshape(len(R), -1)
        return out

    def transform(self, X: Any) -> NDArray[np.float64]:
        """Return ``(n_windows, 3 n_residuals)``, columns in the order of ``feature_names_``.

        Parameters
        ----------
        X : array-like of shape (n_windows, window_len, n_channels)

        Returns
        -------
        ndarray of shape (n_windows, len(feature_names_))

        Raises
        ------
        ShapeError
            If the windows have another channel count than in :meth:`fit`, or
            no sample is left after ``skip_``.
        """
        check_is_fitted(self, "generator_")
        X = _check_windows(X)
        if X.shape[2] != self.n_channels_:
            raise ShapeError(f"X has {X.shape[2]} channels; expected {self.n_channels_} as in fit")
        filled, _ = fill_missing(X)
        return self._features(filled)
