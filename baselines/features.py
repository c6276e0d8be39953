"""Features for the learned baselines, as scikit-learn transformers.

Inputs are the windows of :mod:`fdi.data`, ``(n_windows, window_len,
n_channels)``; a plain 2-D matrix ``(n_samples, n_features)`` passes through
:class:`SampleVector` unchanged.

Missing samples (NaN from dropouts) follow one documented rule everywhere:
inside a window each channel's gaps are filled by holding the last valid
value (the first valid value for a leading gap; 0 for a channel with no
valid sample), and :class:`WindowFeatures` appends the fraction of missing
samples of every channel as one more feature, so a dropout is visible to
the classifier instead of silently repaired.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted

from baselines.channels import (
    DC_MOTOR_CHANNELS,
    RESIDUAL_GENERATORS,
    _channel_index,
    _check_channel_names,
    _check_windows,
    check_model_features,
    resolve_motor,
)
from baselines.residual_features import ResidualFeatures
from fdi.data.windows import fill_missing
from fdi.exceptions import ParameterError, ShapeError

__all__ = [
    "DC_MOTOR_CHANNELS",
    "FEATURES",
    "PHYSICS",
    "PHYSICS_FEATURES",
    "RESIDUAL_GENERATORS",
    "TRACKING_FEATURES",
    "VIBRATION_FEATURES",
    "SampleVector",
    "WindowFeatures",
    "check_model_features",
    "fill_missing",
    "resolve_motor",
]

#: Per-channel window features of :class:`WindowFeatures`, in output order
#: (``band_energy`` expands to ``n_bands`` columns).
FEATURES: tuple[str, ...] = (
    "mean",
    "rms",
    "std",
    "peak",
    "crest",
    "skewness",
    "kurtosis",
    "band_energy",
    "dominant_freq",
)


#: Plant models that ``WindowFeatures(physics=...)`` knows.
PHYSICS: tuple[str, ...] = ("dc-motor",)

#: Physics features of ``physics="dc-motor"`` (names get the prefix ``phys_``), in
#: output order; the per-channel slopes and :data:`TRACKING_FEATURES` follow them.
PHYSICS_FEATURES: tuple[str, ...] = (
    "elec_res_mean",
    "elec_res_std",
    "elec_res_slope",
    "torque_mean",
    "torque_std",
    "torque_slope",
    "drive_gain",
    "speed_per_volt",
    "friction_share",
    "resistance_ratio",
    "corr_v_i",
    "corr_v_w",
    "corr_i_w",
    "bus_dev",
    "bus_std",
)

#: Closed-loop tracking features (present when ``channel_names`` has ``"setpoint"``).
TRACKING_FEATURES: tuple[str, ...] = ("track_err_mean", "track_err_std")

#: Speed-synchronous vibration features (present when ``channel_names`` has
#: ``"vibration"``).
VIBRATION_FEATURES: tuple[str, ...] = ("vib_dc", "vib_1x_ratio", "vib_bearing", "vib_rest_ratio")


#: Channels the DC-motor physics features need (by name, in ``channel_names``).
_PHYSICS_NEEDS: tuple[str, ...] = ("current", "voltage", "speed", "voltage_cmd")

#: Regularisation of the ratio features, as a fraction of the rated value of
#: the denominator: ``a / b`` is computed as ``a b / (b**2 + (eps rated)**2)``.
_RATIO_EPS = 0.01


class SampleVector(TransformerMixin, BaseEstimator):
    """The raw per-sample channel vector (Table 3's input layer), one row per window.

    For windows, each window becomes the vector of its channels reduced over
    time (``reduce="mean"``: the window mean; ``"last"``: the last sample),
    after the missing-sample rule; a 2-D matrix passes through (column
    selection applied).

    Parameters
    ----------
    channels : sequence of int, optional
        Channel (column) indices to keep; default all.  The paper-faithful
        choice is the five measured channels, ``(0, 1, 2, 3, 4)``.
    reduce : {"mean", "last"}
        How a window is reduced to one vector.
    """

    def __init__(self, channels: Sequence[int] | None = None, reduce: str = "mean") -> None:
        self.channels = channels
        self.reduce = reduce

    def fit(self, X: Any, y: Any = None) -> SampleVector:
        """Record the input layout."""
        X = np.asarray(X, dtype=float)
        if X.ndim not in (2, 3):
            raise ShapeError(f"X must be 2-D or 3-D; found shape {X.shape}")
        if self.reduce not in ("mean", "last"):
            raise ParameterError(f"reduce must be 'mean' or 'last'; found {self.reduce!r}")
        self.n_channels_ = X.shape[-1]
        self.channels_ = _channel_index(self.channels, self.n_channels_)
        self.n_features_in_ = X.shape[-1]
        return self

    def transform(self, X: Any) -> NDArray[np.float64]:
        """Return ``(n, len(channels))``."""
        check_is_fitted(self, "channels_")
        X = np.asarray(X, dtype=float)
        if X.shape[-1] != self.n_channels_:
            raise ShapeError(
                f"X has {X.shape[-1]} channels; expected {self.n_channels_} as in fit"
            )
        if X.ndim == 2:
            out = X[:, self.channels_]
            return np.where(np.isfinite(out), out, 0.0)
        filled, _ = fill_missing(_check_windows(X))
        sel = filled[:, :, self.channels_]
        return sel.mean(axis=1) if self.reduce == "mean" else sel[:, -1, :]


def _ls_slope(W: NDArray[np.float64], fs: float) -> NDArray[np.float64]:
    r"""Least-squares slope over time (per second) of every window and column.

    ``W`` is ``(n, L, ...)``; with :math:`t_k = k / f_s` the slope of the line
    fitted by least squares is :math:`\sum_k (t_k - \bar t) x_k / \sum_k (t_k -
    \bar t)^2` (what ``numpy.polyfit(t, x, 1)[0]`` returns).
    """
    t = np.arange(W.shape[1]) / fs
    tc = t - t.mean()
    out: NDArray[np.float64] = np.tensordot(tc / (tc @ tc), W, axes=(0, 1))
    return out


@functools.lru_cache(maxsize=16)
def _derivative_matrix(L: int, m: int, fs: float) -> NDArray[np.float64]:
    """``(L, L)`` matrix of the local least-squares derivative (quadratic fit over ``m``).

    Row ``k`` fits a quadratic by least squares to the ``m`` samples centred
    on ``k`` (the first or last ``m`` samples of the window near its edges)
    and differentiates it at ``k``: the Savitzky--Golay derivative of
    ``scipy.signal.savgol_filter(x, m, 2, deriv=1, mode="interp")``.
    """
    h = m // 2
    tau = (np.arange(m) - h) / fs
    fit = np.linalg.pinv(np.vander(tau, 3, increasing=True))  # (3, m): coefficients c0, c1, c2
    D = np.zeros((L, L))
    start = np.clip(np.arange(L) - h, 0, L - m)
    for k, s0 in enumerate(start.tolist()):  # L rows, once per (L, m, fs)
        at = (k - s0 - h) / fs
        D[k, s0 : s0 + m] = fit[1] + 2.0 * at * fit[2]
    D.setflags(write=False)
    return D


def _derivative(W: NDArray[np.float64], fs: float, window: int) -> NDArray[np.float64]:
    """Per-sample time derivative of ``W`` ``(n, L, c)`` along axis 1 (class docstring)."""
    L = W.shape[1]
    m = min(window, L if L % 2 else L - 1)
    if m < 3:  # two samples: the difference quotient (exact for a line)
        return np.gradient(W, 1.0 / fs, axis=1)
    n, _, c = W.shape
    flat = np.ascontiguousarray(W.transpose(1, 0, 2)).reshape(L, n * c)  # one GEMM
    out: NDArray[np.float64] = (
        (_derivative_matrix(L, m, float(fs)) @ flat).reshape(L, n, c).transpose(1, 0, 2)
    )
    return out


def _ratio(num: NDArray[np.float64], den: NDArray[np.float64], eps: float) -> NDArray[np.float64]:
    """``num / den`` regularised near ``den = 0``: ``num den / (den**2 + eps**2)``."""
    out: NDArray[np.float64] = num * den / (den**2 + eps**2)
    return out


def _flat(std: NDArray[np.float64], mean: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Where a window's channel is constant (the rule of the standardised moments)."""
    out: NDArray[np.bool_] = std <= 1e-9 * np.maximum(1.0, np.abs(mean))
    return out


def _corr(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Pearson correlation over axis 1 of ``(n, L)`` arrays; 0 if either is constant."""
    am, bm = a.mean(axis=1), b.mean(axis=1)
    da, db = a - am[:, None], b - bm[:, None]
    sa, sb = np.sqrt((da**2).mean(axis=1)), np.sqrt((db**2).mean(axis=1))
    flat = _flat(sa, am) | _flat(sb, bm)
    c = (da * db).mean(axis=1) / np.where(flat, 1.0, sa * sb)
    out: NDArray[np.float64] = np.where(flat, 0.0, np.clip(c, -1.0, 1.0))
    return out


def _channel_block(W: NDArray[np.float64], fs: float, n_bands: int) -> NDArray[np.float64]:
    """Per-channel features of filled windows, ``(n, c, 8 + n_bands)`` in :data:`FEATURES` order.

    ``W`` is ``(n, L, c)``, already filled (missing-sample rule); the last
    axis of the result holds mean, RMS, standard deviation, peak, crest
    factor, skewness, excess kurtosis, the ``n_bands`` band energies and the
    dominant frequency (:class:`WindowFeatures`).
    """
    mean = W.mean(axis=1)
    rms = np.sqrt((W**2).mean(axis=1))
    std = W.std(axis=1)
    peak = np.abs(W).max(axis=1)
    crest = peak / np.maximum(rms, 1e-300)
    # Standardised moments (biased, as scipy.stats.skew/kurtosis), 0 for a
    # constant channel where they are undefined.
    flat = _flat(std, mean)
    Z = (W - mean[:, None, :]) / np.where(flat, 1.0, std)[:, None, :]
    sk = np.where(flat, 0.0, (Z**3).mean(axis=1))
    ku = np.where(flat, 0.0, (Z**4).mean(axis=1) - 3.0)
    spec = np.abs(np.fft.rfft(W - mean[:, None, :], axis=1)) ** 2  # (n, F, c)
    freqs = np.fft.rfftfreq(W.shape[1], 1.0 / fs)
    band = _band_index(freqs, fs, n_bands)
    total = np.maximum(spec.sum(axis=1), 1e-300)
    energies = np.stack(
        [spec[:, band == b, :].sum(axis=1) / total for b in range(n_bands)], axis=2
    )  # (n, c, bands)
    dom = np.where(flat, 0.0, freqs[np.argmax(spec, axis=1)])
    stats = np.stack([mean, rms, std, peak, crest, sk, ku], axis=2)  # (n, c, 7)
    out: NDArray[np.float64] = np.concatenate([stats, energies, dom[:, :, None]], axis=2)
    return out


def _band_index(freqs: NDArray[np.floating[Any]], fs: float, n_bands: int) -> NDArray[np.intp]:
    """Band of every periodogram frequency: ``n_bands`` equal bands from 0 to ``fs / 2``."""
    edges = np.linspace(0.0, fs / 2.0, n_bands + 1)
    band = np.searchsorted(edges, freqs, side="right") - 1
    out: NDArray[np.intp] = np.clip(band, 0, n_bands - 1)
    return out


class WindowFeatures(TransformerMixin, BaseEstimator):
    r"""Time- and frequency-domain features of every channel of every window.

    Per channel (:data:`FEATURES`): mean, RMS, standard deviation, peak
    (largest absolute value), crest factor (peak / RMS), skewness, excess
    kurtosis, ``n_bands`` relative band energies of the periodogram (equal
    bands from 0 to fs/2, mean removed, summing to 1) and the dominant
    frequency (Hz) of the mean-removed spectrum; then the fraction of
    missing samples per channel (module docstring).

    With ``physics="dc-motor"`` the features that relate the channels
    through the motor equations (:mod:`fdi.plants.dc_motor`) follow, in
    this order (names ``phys_<name>``, then ``ch<c>_slope``, then
    ``phys_track_err_*``).  Channels are found by name in ``channel_names``:
    current :math:`i`, supply voltage :math:`V_{bus}`, speed
    :math:`\omega`, commanded voltage :math:`v_{cmd}` and, if present, the
    setpoint :math:`\omega^*`.  Motor parameters :math:`R, L, K_e, K_t, J, b`
    and the rated values :math:`V_n, T_n, \omega_n` come from ``motor``.
    The drive applies :math:`v_w = \eta\, v_{cmd} V_{bus} / V_n` with
    :math:`\eta = 1` when healthy, so the physics uses the nominal winding
    voltage :math:`\hat v_w = v_{cmd} V_{bus} / V_n`.  Time derivatives are
    local least-squares slopes: the Savitzky--Golay derivative of a quadratic
    fitted to the ``deriv_window`` samples centred on each sample (near the
    window's edges, to its first or last ``deriv_window`` samples), as
    ``scipy.signal.savgol_filter(x, deriv_window, 2, deriv=1,
    mode="interp")``; exact for signals quadratic in time.  A window shorter
    than ``deriv_window`` uses its largest odd number of samples, a window of
    two samples the difference quotient.  "Slope" is the least-squares slope
    of a per-sample series over the whole window (per second), as
    ``numpy.polyfit(t, x, 1)[0]``.

    ``elec_res_mean``, ``elec_res_std``, ``elec_res_slope``
        The electrical-equation residual, scaled by :math:`V_n`,

        .. math:: e = \left(\hat v_w - R i - K_e \omega - L \frac{di}{dt}\right) / V_n,

        per sample, then its window mean, standard deviation and slope.  It
        is 0 for the healthy motor; a drive effectiveness :math:`\eta` gives
        :math:`e = (1 - \eta)\, \hat v_w / V_n` (the commanded voltage the
        winding did not get), a winding resistance :math:`R + \Delta R` gives
        :math:`e = \Delta R\, i / V_n`.
    ``torque_mean``, ``torque_std``, ``torque_slope``
        The torque that the mechanical equation leaves for the load, scaled
        by :math:`T_n`,

        .. math:: \tau = \left(K_t i - b \omega - J \frac{d\omega}{dt}\right) / T_n,

        per sample, then mean, standard deviation and slope; under a
        constant load torque :math:`T_{load}` it equals :math:`T_{load} / T_n`.
    ``drive_gain``
        :math:`\overline{R i + K_e \omega + L\,di/dt} \,/\, \overline{\hat v_w}`
        (window means): the share of the commanded winding voltage the
        winding uses, an estimate of :math:`\eta` (1 when healthy).
    ``speed_per_volt``
        :math:`K_e \bar\omega / \overline{\hat v_w}`: the back-EMF share of
        the winding voltage (speed per effective volt, made dimensionless).
    ``friction_share``
        :math:`b \bar\omega / (K_t \bar i)`: the share of the motor torque that
        viscous friction explains (1 at no load, smaller under load, larger
        with increased friction).
    ``resistance_ratio``
        :math:`\overline{\hat v_w - K_e \omega - L\,di/dt} \,/\, (R \bar i)`:
        the winding resistance that explains the current, relative to
        :math:`R` (1 when healthy, :math:`1 + \Delta R / R` with a resistance
        fault, :math:`\eta`-dependent with a drive fault).
    ``corr_v_i``, ``corr_v_w``, ``corr_i_w``
        Pearson correlations over the window of :math:`(\hat v_w, i)`,
        :math:`(\hat v_w, \omega)` and :math:`(i, \omega)`; 0 where a signal
        is constant over the window.
    ``bus_dev``, ``bus_std``
        The measured supply against its rating: :math:`\overline{V_{bus}} / V_n - 1`
        and the standard deviation of :math:`V_{bus} / V_n` over the window
        (the drive's supply is nominally constant at :math:`V_n`).
    ``ch<c>_slope``
        Least-squares slope (per second) of every channel in ``channels``.
    ``track_err_mean``, ``track_err_std``
        Only when ``channel_names`` contains ``"setpoint"``: mean and standard
        deviation of the tracking error :math:`(\omega^* - \omega) / \omega_n`;
        0 for a window whose setpoint is 0 throughout (open loop, where the
        windows carry a zero setpoint).

    ``vib_dc``, ``vib_1x_ratio``, ``vib_bearing``, ``vib_rest_ratio``
        Only when ``channel_names`` contains ``"vibration"``: a
        speed-synchronous (order) analysis.  With the shaft angle
        :math:`\theta(t) = \int \omega\, dt` from the measured speed, the
        window's vibration is fitted by least squares with
        :math:`c_0 + a \sin\theta + b \cos\theta + a_B \sin\kappa\theta +
        b_B \cos\kappa\theta` (:math:`\kappa` the bearing-defect order);
        then :math:`c_0 / A` (an offset), the 1x amplitude over the imbalance
        amplitude expected at that speed, :math:`\sqrt{a^2+b^2} / (A \rho^2)`
        (a gain), the defect-order amplitude over :math:`A |\rho|` (bearing
        wear), and the RMS of what the fit leaves over the expected broadband
        level :math:`\sigma_{bb}(0.2 + |\rho|)` (friction), with
        :math:`\rho = \bar\omega / \omega_n` and :math:`A, \sigma_{bb}` the
        motor's imbalance and broadband vibration at rated speed.

    The ratios are regularised, :math:`a / b \to a b / (b^2 +
    \epsilon^2)` with :math:`\epsilon` 1 % of the rated value of the
    denominator (:math:`V_n`, :math:`T_n` or :math:`R I_n`), so they stay
    bounded near a zero command.  With ``residuals`` the model residuals of
    :class:`~baselines.residual_features.ResidualFeatures` follow last.

    Parameters
    ----------
    channels : sequence of int, optional
        Channels to use for the per-channel features, missing fractions and
        slopes (default all).  The physics features and the residuals use
        the channels they need, by name, whatever ``channels`` selects; with
        ``physics`` or ``residuals`` set, ``channels=()`` leaves the
        per-channel features out and keeps only those.
    fs : float
        Sampling rate in Hz (for the dominant frequency, derivatives and slopes).
    n_bands : int
        Number of spectral bands.
    physics : {None, "dc-motor"}
        Append the DC-motor physics features (above).  ``None`` (default)
        keeps to the per-channel features, for windows of any plant.
    motor : DCMotorParams, str, mapping or None
        Motor parameters of the physics and the residual generator
        (:func:`resolve_motor`); ``None``: ``DCMotorParams()``.
    channel_names : sequence of str
        Name of every channel of the windows, in order (default
        :data:`DC_MOTOR_CHANNELS`); checked against the windows in
        :meth:`fit` when ``physics`` or ``residuals`` is set.
    deriv_window : int
        Odd number of samples (>= 3) of the local least-squares derivative.
    residuals : bool or {"uio", "luenberger"}
        Append the residual features of
        :class:`~baselines.residual_features.ResidualFeatures` with this
        generator (``True``: ``"uio"``); ``False`` (default): none.

    Attributes
    ----------
    channels_ : list of int
        Channels of the per-channel features.
    feature_names_ : tuple of str
        Names of the output columns.
    motor_ : DCMotorParams
        The motor parameters used (with ``physics`` or ``residuals``).
    residuals_ : ResidualFeatures or None
        The fitted residual-feature transformer.
    """

    def __init__(
        self,
        channels: Sequence[int] | None = None,
        fs: float = 2000.0,
        n_bands: int = 4,
        physics: str | None = None,
        motor: Any = None,
        channel_names: Sequence[str] = DC_MOTOR_CHANNELS,
        deriv_window: int = 21,
        residuals: bool | str = False,
    ) -> None:
        self.channels = channels
        self.fs = fs
        self.n_bands = n_bands
        self.physics = physics
        self.motor = motor
        self.channel_names = channel_names
        self.deriv_window = deriv_window
        self.residuals = residuals

    def _residual_generator(self) -> str | None:
        r = self.residuals
        if r is False or r is None:
            return None
        if r is True:
            return RESIDUAL_GENERATORS[0]
        if isinstance(r, str) and r in RESIDUAL_GENERATORS:
            return r
        raise ParameterError(
            f"residuals must be a bool or one of {RESIDUAL_GENERATORS}; found {r!r}"
        )

    def fit(self, X: Any, y: Any = None) -> WindowFeatures:
        """Record the input layout and the feature names; design the residual generator.

        Parameters
        ----------
        X : array-like of shape (n_windows, window_len, n_channels)
            Windows.
        y : ignored

        Returns
        -------
        WindowFeatures
            ``self``.

        Raises
        ------
        ParameterError
            For an invalid parameter, or ``channel_names`` that do not match
            the windows (with ``physics`` or ``residuals``).
        ShapeError
            If ``X`` is not 3-D windows of at least 2 samples.
        """
        X = _check_windows(X)
        if not (isinstance(self.n_bands, (int, np.integer)) and self.n_bands >= 1):
            raise ParameterError(f"n_bands must be an int >= 1; found {self.n_bands!r}")
        if not (np.isfinite(self.fs) and self.fs > 0):
            raise ParameterError(f"fs must be finite and > 0; found {self.fs!r}")
        if self.physics is not None and self.physics not in PHYSICS:
            raise ParameterError(
                f"physics must be None or one of {PHYSICS}; found {self.physics!r}"
            )
        dw = self.deriv_window
        if isinstance(dw, bool) or not isinstance(dw, (int, np.integer)) or dw < 3 or dw % 2 == 0:
            raise ParameterError(f"deriv_window must be an odd int >= 3; found {dw!r}")
        generator = self._residual_generator()
        self.n_channels_ = X.shape[2]
        model_features = self.physics is not None or generator is not None
        self.channels_ = _channel_index(self.channels, self.n_channels_, model_features)
        names = []
        for c in self.channels_:
            for f in FEATURES:
                if f == "band_energy":
                    names += [f"ch{c}_band{b}" for b in range(self.n_bands)]
                else:
                    names.append(f"ch{c}_{f}")
        names += [f"ch{c}_missing" for c in self.channels_]
        self.residuals_: Any = None
        if model_features:
            self.motor_ = resolve_motor(self.motor)
        if self.physics is not None:
            cn = _check_channel_names(
                self.channel_names, self.n_channels_, _PHYSICS_NEEDS, f"physics={self.physics!r}"
            )
            self.physics_index_ = {
                c: cn.index(c) for c in (*_PHYSICS_NEEDS, "setpoint") if c in cn
            }
            names += [f"phys_{f}" for f in PHYSICS_FEATURES]
            names += [f"ch{c}_slope" for c in self.channels_]
            if "setpoint" in self.physics_index_:
                names += [f"phys_{f}" for f in TRACKING_FEATURES]
            if "vibration" in cn:
                self.physics_index_["vibration"] = cn.index("vibration")
                names += [f"phys_{f}" for f in VIBRATION_FEATURES]
        if generator is not None:
            self.residuals_ = ResidualFeatures(
                generator=generator,
                fs=self.fs,
                motor=self.motor_,
                channel_names=self.channel_names,
            ).fit(X)
            names += list(self.residuals_.feature_names_)
        self.feature_names_ = tuple(names)
        return self

    def get_feature_names_out(self, input_features: Any = None) -> NDArray[np.str_]:
        """Names of the output columns."""
        check_is_fitted(self, "feature_names_")
        return np.asarray(self.feature_names_, dtype=object)

    def transform(self, X: Any) -> NDArray[np.float64]:
        """Return ``(n_windows, n_features)``, columns in the order of ``feature_names_``."""
        check_is_fitted(self, "channels_")
        X = _check_windows(X)
        if X.shape[2] != self.n_channels_:
            raise ShapeError(f"X has {X.shape[2]} channels; expected {self.n_channels_} as in fit")
        filled, missing = fill_missing(X)
        block = _channel_block(filled[:, :, self.channels_], float(self.fs), int(self.n_bands))
        cols = [block.reshape(X.shape[0], -1)] if self.channels_ else []
        cols += [missing[:, c] for c in self.channels_]
        if self.physics is not None:
            cols += self._physics(filled)
        out = np.column_stack(cols) if cols else np.empty((X.shape[0], 0))
        if self.residuals_ is not None:
            out = np.hstack([out, self.residuals_._features(filled)])
        return out

    def _physics(self, filled: NDArray[np.float64]) -> list[NDArray[np.float64]]:
        """Return the DC-motor physics columns (class docstring) of filled windows."""
        p = self.motor_
        ix = self.physics_index_
        fs = float(self.fs)
        i = filled[:, :, ix["current"]]
        w = filled[:, :, ix["speed"]]
        vbus = filled[:, :, ix["voltage"]]
        v_hat = filled[:, :, ix["voltage_cmd"]] * vbus / p.V_rated
        d = _derivative(np.stack([i, w], axis=2), fs, int(self.deriv_window))
        used = p.R * i + p.Ke * w + p.L * d[:, :, 0]
        series = np.stack(
            [(v_hat - used) / p.V_rated, (p.Kt * i - p.b * w - p.J * d[:, :, 1]) / p.T_rated],
            axis=2,
        )  # (n, L, 2): electrical residual, torque
        s_mean, s_std, s_slope = series.mean(axis=1), series.std(axis=1), _ls_slope(series, fs)
        v_mean, i_mean, w_mean = v_hat.mean(axis=1), i.mean(axis=1), w.mean(axis=1)
        cols = [s_mean[:, 0], s_std[:, 0], s_slope[:, 0], s_mean[:, 1], s_std[:, 1], s_slope[:, 1]]
        cols += [
            _ratio(used.mean(axis=1), v_mean, _RATIO_EPS * p.V_rated),
            _ratio(p.Ke * w_mean, v_mean, _RATIO_EPS * p.V_rated),
            _ratio(p.b * w_mean, p.Kt * i_mean, _RATIO_EPS * p.T_rated),
            _ratio(
                (v_hat - used).mean(axis=1) + p.R * i_mean,
                p.R * i_mean,
                _RATIO_EPS * p.R * p.I_rated,
            ),
            _corr(v_hat, i),
            _corr(v_hat, w),
            _corr(i, w),
            vbus.mean(axis=1) / p.V_rated - 1.0,
            vbus.std(axis=1) / p.V_rated,
        ]
        slopes = _ls_slope(filled[:, :, self.channels_], fs)
        cols += [slopes[:, j] for j in range(len(self.channels_))]
        if "setpoint" in ix:
            sp = filled[:, :, ix["setpoint"]]
            err = (sp - w) / p.w_rated
            open_loop = np.all(sp == 0.0, axis=1)
            cols += [
                np.where(open_loop, 0.0, err.mean(axis=1)),
                np.where(open_loop, 0.0, err.std(axis=1)),
            ]
        if "vibration" in ix:
            cols += self._vibration(filled[:, :, ix["vibration"]], w)
        return cols

    def _vibration(
        self, v: NDArray[np.float64], w: NDArray[np.float64]
    ) -> list[NDArray[np.float64]]:
        """Speed-synchronous (order) analysis of the vibration (class docstring)."""
        p = self.motor_
        fs = float(self.fs)
        # Shaft angle from the measured speed (trapezoidal), from 0 at each window's start.
        theta = np.concatenate(
            [np.zeros((w.shape[0], 1)), np.cumsum(0.5 * (w[:, 1:] + w[:, :-1]), axis=1) / fs],
            axis=1,
        )
        k = p.bearing_order
        basis = np.stack(
            [
                np.ones_like(theta),
                np.sin(theta),
                np.cos(theta),
                np.sin(k * theta),
                np.cos(k * theta),
            ],
            axis=2,
        )  # (n, L, 5)
        G = np.einsum("nla,nlb->nab", basis, basis) + 1e-9 * np.eye(5)
        c = np.linalg.solve(G, np.einsum("nla,nl->na", basis, v)[:, :, None])[:, :, 0]
        rest = v - np.einsum("nla,na->nl", basis, c)
        rho = np.abs(w.mean(axis=1)) / p.w_rated
        a1 = np.hypot(c[:, 1], c[:, 2])
        ab = np.hypot(c[:, 3], c[:, 4])
        bb = p.vib_broadband * (0.2 + rho)
        return [
            c[:, 0] / p.vib_imbalance,
            _ratio(a1, p.vib_imbalance * rho**2, _RATIO_EPS * p.vib_imbalance),
            _ratio(ab, p.vib_imbalance * rho, _RATIO_EPS * p.vib_imbalance),
            _ratio(np.sqrt((rest**2).mean(axis=1)), bb, _RATIO_EPS * p.vib_broadband),
        ]
