"""Tests of baselines.features.WindowFeatures, its DC-motor physics features above all.

The oracles are closed forms: windows built from the motor equations with
polynomial speed profiles (on which the quadratic local least-squares
derivative is exact), numpy.polyfit for the slopes, numpy.corrcoef for the
correlations, and a noiseless simulation for the torque estimate.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from baselines.features import (
    DC_MOTOR_CHANNELS,
    FEATURES,
    PHYSICS_FEATURES,
    TRACKING_FEATURES,
    VIBRATION_FEATURES,
    WindowFeatures,
    _derivative,
    fill_missing,
    resolve_motor,
)
from fdi.data import window_channels, window_record
from fdi.exceptions import ParameterError, ShapeError
from fdi.plants.dc_motor import PRESETS, DCMotor, DCMotorParams
from fdi.simulate import simulate

P = DCMotorParams()
FS = 2000.0


@pytest.fixture
def seed() -> int:
    return 0


def motor_windows(
    n: int = 4,
    L: int = 200,
    *,
    load: float = 0.1 * P.T_rated,
    eta: float = 1.0,
    seed: int = 0,
    setpoint_offset: float | None = None,
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Windows that satisfy the motor equations exactly.

    Speed is a quadratic in time (random coefficients per window); the current
    follows from J dw/dt = Kt i - b w - load, the winding voltage from
    v_w = R i + Ke w + L di/dt, and the drive delivers eta v_cmd V_bus / V_n,
    so v_cmd = v_w V_n / (eta V_bus).  All are quadratics, on which the
    Savitzky-Golay derivative (quadratic fit) is exact.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(L) / FS
    w0 = rng.uniform(200.0, 500.0, (n, 1))
    a = rng.uniform(-2000.0, 2000.0, (n, 1))
    c = rng.uniform(-5000.0, 5000.0, (n, 1))
    vbus = rng.uniform(21.0, 25.0, (n, 1))
    w = w0 + a * t + c * t**2
    dw = a + 2.0 * c * t
    i = (P.J * dw + P.b * w + load) / P.Kt
    di = (P.J * 2.0 * c + P.b * dw) / P.Kt
    v_w = P.R * i + P.Ke * w + P.L * di
    v_cmd = v_w * P.V_rated / (eta * vbus)
    X = np.empty((n, L, 7))
    X[:, :, 0] = i
    X[:, :, 1] = vbus
    X[:, :, 2] = w
    X[:, :, 3] = rng.uniform(25.0, 60.0, (n, 1))
    X[:, :, 4] = rng.normal(0.0, 0.2, (n, L))
    X[:, :, 5] = v_cmd
    X[:, :, 6] = 0.0 if setpoint_offset is None else w + setpoint_offset * np.sin(40.0 * t)
    v_hat = v_cmd * vbus / P.V_rated
    return X, {"i": i, "w": w, "v_w": v_w, "v_hat": v_hat, "t": t}


def features(wf: WindowFeatures, X: np.ndarray) -> dict[str, np.ndarray]:
    F = wf.fit(X).transform(X)
    assert F.shape == (len(X), len(wf.feature_names_))
    return dict(zip(wf.feature_names_, F.T, strict=True))


def ratio(num: np.ndarray, den: np.ndarray, eps: float) -> np.ndarray:
    return num * den / (den**2 + eps**2)


# --------------------------------------------------------------------- physics oracles
def test_torque_equals_constant_load_and_electrical_residual_is_zero(seed):
    load = 0.17 * P.T_rated
    X, s = motor_windows(load=load, seed=seed)
    f = features(WindowFeatures(physics="dc-motor"), X)
    # Exact up to rounding: the derivative is exact on quadratics.
    np.testing.assert_allclose(f["phys_torque_mean"], load / P.T_rated, rtol=1e-9, atol=0)
    np.testing.assert_allclose(f["phys_torque_std"], 0.0, atol=1e-9)
    np.testing.assert_allclose(f["phys_torque_slope"], 0.0, atol=1e-6)
    np.testing.assert_allclose(f["phys_elec_res_mean"], 0.0, atol=1e-12)
    np.testing.assert_allclose(f["phys_elec_res_std"], 0.0, atol=1e-12)
    np.testing.assert_allclose(f["phys_elec_res_slope"], 0.0, atol=1e-9)
    eps_v = 0.01 * P.V_rated
    v_mean = s["v_hat"].mean(axis=1)
    np.testing.assert_allclose(
        f["phys_drive_gain"], ratio(s["v_w"].mean(axis=1), v_mean, eps_v), rtol=1e-9
    )
    np.testing.assert_allclose(
        f["phys_speed_per_volt"], ratio(P.Ke * s["w"].mean(axis=1), v_mean, eps_v), rtol=1e-9
    )
    np.testing.assert_allclose(
        f["phys_friction_share"],
        ratio(P.b * s["w"].mean(axis=1), P.Kt * s["i"].mean(axis=1), 0.01 * P.T_rated),
        rtol=1e-9,
    )
    # Healthy: the resistance that explains the current is R itself (up to the regularisation).
    Ri = P.R * s["i"].mean(axis=1)
    np.testing.assert_allclose(
        f["phys_resistance_ratio"], ratio(Ri, Ri, 0.01 * P.R * P.I_rated), rtol=1e-9
    )


def test_drive_efficiency_shows_in_the_electrical_residual(seed):
    # eta = 0.8: the winding gets 0.8 of the nominal v_hat = v_cmd V_bus / V_n, so
    # e = v_hat - R i - Ke w - L di/dt = (1 - 0.8) v_hat = +0.2 v_hat (per V_n).
    X, s = motor_windows(eta=0.8, seed=seed)
    f = features(WindowFeatures(physics="dc-motor"), X)
    np.testing.assert_allclose(
        f["phys_elec_res_mean"], 0.2 * s["v_hat"].mean(axis=1) / P.V_rated, rtol=1e-9
    )
    np.testing.assert_allclose(
        f["phys_elec_res_std"], 0.2 * s["v_hat"].std(axis=1) / P.V_rated, rtol=1e-6, atol=1e-12
    )
    v_mean = s["v_hat"].mean(axis=1)
    gain = ratio(0.8 * v_mean, v_mean, 0.01 * P.V_rated)
    np.testing.assert_allclose(f["phys_drive_gain"], gain, rtol=1e-9)
    assert np.all(np.abs(f["phys_drive_gain"] - 0.8) < 1e-3)
    # The mechanical side is unaffected.
    np.testing.assert_allclose(f["phys_torque_mean"], 0.1, rtol=1e-9)


def test_resistance_fault_shows_in_residual_and_resistance_ratio(seed):
    # The true winding has 1.5 R: v_w = 1.5 R i + Ke w + L di/dt.
    X, s = motor_windows(seed=seed)
    extra = 0.5 * P.R * s["i"]
    vbus = X[:, :1, 1]
    X[:, :, 5] = (s["v_w"] + extra) * P.V_rated / vbus
    f = features(WindowFeatures(physics="dc-motor"), X)
    np.testing.assert_allclose(f["phys_elec_res_mean"], extra.mean(axis=1) / P.V_rated, rtol=1e-9)
    Ri = P.R * s["i"].mean(axis=1)
    np.testing.assert_allclose(
        f["phys_resistance_ratio"], ratio(1.5 * Ri, Ri, 0.01 * P.R * P.I_rated), rtol=1e-9
    )


def test_slopes_match_polyfit(seed):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(5, 64, 7)) + np.linspace(0.0, 3.0, 64)[None, :, None] * rng.normal(
        size=(5, 1, 7)
    )
    wf = WindowFeatures(physics="dc-motor").fit(X)
    F = wf.transform(X)
    t = np.arange(64) / FS
    for c in range(7):
        got = F[:, wf.feature_names_.index(f"ch{c}_slope")]
        want = [np.polyfit(t, X[k, :, c], 1)[0] for k in range(5)]
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize(("L", "window"), [(200, 21), (64, 9), (8, 21), (9, 3)])
def test_derivative_is_savitzky_golay(L, window, seed):
    from scipy.signal import savgol_filter

    X = np.random.default_rng(seed).normal(size=(3, L, 2))
    m = min(window, L if L % 2 else L - 1)
    want = savgol_filter(X, m, 2, deriv=1, delta=1.0 / FS, axis=1, mode="interp")
    got = _derivative(X, FS, window)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())


def test_correlations_match_corrcoef(seed):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(6, 100, 7))
    X[:, :, 1] += 24.0
    f = features(WindowFeatures(physics="dc-motor"), X)
    v_hat = X[:, :, 5] * X[:, :, 1] / P.V_rated
    for name, (a, b) in {
        "corr_v_i": (v_hat, X[:, :, 0]),
        "corr_v_w": (v_hat, X[:, :, 2]),
        "corr_i_w": (X[:, :, 0], X[:, :, 2]),
    }.items():
        want = [np.corrcoef(a[k], b[k])[0, 1] for k in range(len(X))]
        np.testing.assert_allclose(f[f"phys_{name}"], want, rtol=1e-9, atol=1e-12)
    X[:, :, 0] = 1.5  # a constant current: its correlations are 0
    f = features(WindowFeatures(physics="dc-motor"), X)
    np.testing.assert_array_equal(f["phys_corr_v_i"], 0.0)
    np.testing.assert_array_equal(f["phys_corr_i_w"], 0.0)


def test_tracking_error_closed_and_open_loop(seed):
    X, _ = motor_windows(seed=seed, setpoint_offset=20.0)
    f = features(WindowFeatures(physics="dc-motor"), X)
    err = (X[:, :, 6] - X[:, :, 2]) / P.w_rated
    np.testing.assert_allclose(f["phys_track_err_mean"], err.mean(axis=1), rtol=1e-9)
    np.testing.assert_allclose(f["phys_track_err_std"], err.std(axis=1), rtol=1e-9)
    X, _ = motor_windows(seed=seed)  # open loop: setpoint 0 throughout
    f = features(WindowFeatures(physics="dc-motor"), X)
    np.testing.assert_array_equal(f["phys_track_err_mean"], 0.0)
    np.testing.assert_array_equal(f["phys_track_err_std"], 0.0)


def test_simulated_constant_load_gives_the_load():
    load = 0.2 * P.T_rated
    rec = simulate(DCMotor(), duration=2.0, fs=FS, snr_db=None, seed=3, load=load)
    w = window_record(rec, length=200)
    f = features(WindowFeatures(physics="dc-motor"), w.X)
    steady = np.ptp(w.X[:, :, 5], axis=1) == 0.0  # no voltage step inside the window
    assert 5 < steady.sum() < len(steady)
    # Observed (seed 3): steady windows 4.8e-5 off (leftovers of an earlier step),
    # windows with a step 1.3e-2 (the derivative over a 0.5 ms ZOH step response),
    # electrical residual at most 1.5e-3, drive gain within 2.6e-3 of 1.
    np.testing.assert_allclose(f["phys_torque_mean"][steady], 0.2, atol=2e-4)
    np.testing.assert_allclose(f["phys_torque_mean"], 0.2, atol=0.03)
    np.testing.assert_allclose(f["phys_elec_res_mean"], 0.0, atol=3e-3)
    np.testing.assert_allclose(f["phys_drive_gain"], 1.0, atol=5e-3)


# --------------------------------------------------------------------- layout
@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"physics": "dc-motor"},
        {"physics": "dc-motor", "channels": [0, 2]},
        {"physics": "dc-motor", "channels": ()},
        {"physics": "dc-motor", "n_bands": 2, "deriv_window": 5},
    ],
)
def test_feature_names_match_width_and_keep_the_old_order(kwargs, seed):
    X, _ = motor_windows(n=3, L=50, seed=seed)
    wf = WindowFeatures(**kwargs).fit(X)
    F = wf.transform(X)
    assert F.shape == (3, len(wf.feature_names_)) == (3, len(wf.get_feature_names_out()))
    assert len(set(wf.feature_names_)) == len(wf.feature_names_)
    channels = kwargs.get("channels")
    base = (
        WindowFeatures(channels=channels, n_bands=kwargs.get("n_bands", 4)).fit(X)
        if channels != ()
        else None
    )
    n_ch = 7 if channels is None else len(channels)
    n_base = n_ch * (len(FEATURES) - 1 + wf.n_bands) + n_ch
    if base is not None:  # the existing features come first, unchanged
        assert wf.feature_names_[:n_base] == base.feature_names_
        np.testing.assert_array_equal(F[:, :n_base], base.transform(X))
    if "physics" in kwargs:
        extra = wf.feature_names_[n_base:]
        want = [f"phys_{f}" for f in PHYSICS_FEATURES]
        want += [f"ch{c}_slope" for c in (range(7) if channels is None else channels)]
        want += [f"phys_{f}" for f in TRACKING_FEATURES]
        want += [f"phys_{f}" for f in VIBRATION_FEATURES]
        assert list(extra) == want


def test_without_setpoint_channel_no_tracking_features(seed):
    X, _ = motor_windows(n=2, seed=seed)
    names = DC_MOTOR_CHANNELS[:-1]
    wf = WindowFeatures(physics="dc-motor", channel_names=names).fit(X[:, :, :6])
    assert not any(n.startswith("phys_track") for n in wf.feature_names_)
    assert wf.transform(X[:, :, :6]).shape == (2, len(wf.feature_names_))


def test_channel_names_in_another_order(seed):
    X, _ = motor_windows(n=3, seed=seed)
    perm = [2, 0, 6, 5, 1, 3, 4]
    names = tuple(DC_MOTOR_CHANNELS[c] for c in perm)
    a = features(WindowFeatures(physics="dc-motor", channels=()), X)
    b = features(
        WindowFeatures(physics="dc-motor", channels=(), channel_names=names), X[:, :, perm]
    )
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_allclose(b[k], a[k], rtol=1e-12, atol=1e-15)


def test_other_plants_keep_working(seed):
    # Tennessee-Eastman-like windows (52 channels): channel_names is not checked.
    X = np.random.default_rng(seed).normal(size=(4, 30, 52))
    wf = WindowFeatures().fit(X)
    assert wf.transform(X).shape == (4, 52 * (len(FEATURES) + 3) + 52)


def test_missing_samples_follow_the_fill_rule(seed):
    X, _ = motor_windows(n=3, seed=seed)
    rng = np.random.default_rng(seed)
    Xn = X.copy()
    Xn[rng.random(X.shape) < 0.05] = np.nan
    Xn[0, :10, 2] = np.nan  # a leading gap
    wf = WindowFeatures(physics="dc-motor").fit(X)
    F = wf.transform(Xn)
    assert np.isfinite(F).all()
    filled, _ = fill_missing(Xn)
    G = wf.transform(filled)
    miss = np.array([n.endswith("_missing") for n in wf.feature_names_])
    np.testing.assert_array_equal(F[:, ~miss], G[:, ~miss])
    assert (F[:, miss] > 0).any() and (G[:, miss] == 0).all()


def test_short_windows(seed):
    # Two samples (the minimum): the derivative is the difference quotient.
    X, _ = motor_windows(n=2, L=2, seed=seed)
    f = features(WindowFeatures(physics="dc-motor"), X)
    assert all(np.isfinite(v).all() for v in f.values())
    X, _ = motor_windows(n=2, L=8, seed=seed)  # shorter than deriv_window: 7 samples
    f = features(WindowFeatures(physics="dc-motor"), X)
    np.testing.assert_allclose(f["phys_torque_mean"], 0.1, rtol=1e-9)


def test_motor_parameters_are_used(seed):
    ctms = DCMotorParams.ctms()
    X, _ = motor_windows(seed=seed)
    a = features(WindowFeatures(physics="dc-motor", motor="ctms"), X)
    b = features(WindowFeatures(physics="dc-motor", motor=ctms), X)
    c = features(WindowFeatures(physics="dc-motor", motor=dataclasses.asdict(ctms)), X)
    d = features(WindowFeatures(physics="dc-motor"), X)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
        np.testing.assert_array_equal(a[k], c[k])
    assert not np.allclose(a["phys_torque_mean"], d["phys_torque_mean"])


def test_resolve_motor():
    assert resolve_motor(None) == DCMotorParams()
    assert resolve_motor("ctms") is PRESETS["ctms"]
    p = DCMotorParams(R=0.5)
    assert resolve_motor(p) is p
    assert resolve_motor({"R": 0.5}) == p


# --------------------------------------------------------------------- errors
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"physics": "three-tank"}, r"physics must be None or one of \('dc-motor',\); found"),
        ({"physics": "dc-motor", "deriv_window": 4}, "deriv_window must be an odd int >= 3"),
        ({"physics": "dc-motor", "deriv_window": 1}, "deriv_window must be an odd int >= 3"),
        ({"physics": "dc-motor", "deriv_window": True}, "deriv_window must be an odd int >= 3"),
        (
            {"physics": "dc-motor", "channel_names": DC_MOTOR_CHANNELS[:6]},
            r"channel_names must name every channel of X: expected 7 names, found 6",
        ),
        (
            {"physics": "dc-motor", "channel_names": "current"},
            "channel_names must be a sequence of channel names",
        ),
        (
            {"physics": "dc-motor", "channel_names": (*DC_MOTOR_CHANNELS[:6], 7)},
            "channel_names must be strings",
        ),
        (
            {"physics": "dc-motor", "channel_names": (*DC_MOTOR_CHANNELS[:6], "current")},
            "channel_names must be distinct",
        ),
        (
            {"physics": "dc-motor", "channel_names": (*DC_MOTOR_CHANNELS[:5], "u", "setpoint")},
            r"channel_names must contain \['voltage_cmd'\] for physics='dc-motor'",
        ),
        ({"physics": "dc-motor", "motor": "re40"}, "found the unknown preset 're40'"),
        ({"physics": "dc-motor", "motor": {"Rw": 1.0}}, r"found unknown fields \['Rw'\]"),
        ({"physics": "dc-motor", "motor": 3.0}, "motor must be DCMotorParams.*found float"),
        ({"physics": "dc-motor", "motor": {"R": -1.0}}, "DCMotorParams.R"),
        ({"residuals": "kalman"}, r"residuals must be a bool or one of \('uio', 'luenberger'\)"),
        ({"channels": ()}, r"channels must be indices in \[0, 7\); found \[\]"),
    ],
)
def test_errors(kwargs, match, seed):
    X, _ = motor_windows(n=2, seed=seed)
    with pytest.raises(ParameterError, match=match):
        WindowFeatures(**kwargs).fit(X)


def test_transform_errors(seed):
    X, _ = motor_windows(n=2, seed=seed)
    wf = WindowFeatures(physics="dc-motor").fit(X)
    with pytest.raises(ShapeError, match="X has 6 channels; expected 7 as in fit"):
        wf.transform(X[:, :, :6])
    with pytest.raises(ShapeError, match="windows must hold at least 2 samples"):
        wf.transform(X[:, :1, :])


def test_vibration_order_analysis_recovers_offset_imbalance_and_defect(seed):
    # A vibration synthesised from the measured speed: offset c0, 1x amplitude
    # g * A rho^2 with a random phase, defect-order amplitude B * A |rho|, no noise.
    X, parts = motor_windows(n=3, seed=seed)
    w = parts["w"]
    theta = np.concatenate(
        [np.zeros((3, 1)), np.cumsum(0.5 * (w[:, 1:] + w[:, :-1]), axis=1) / FS], axis=1
    )
    rho = np.abs(w.mean(axis=1, keepdims=True)) / P.w_rated
    c0, g, B = 0.07, 1.3, 0.4
    X[:, :, 4] = (
        c0
        + g * P.vib_imbalance * rho**2 * np.sin(theta + 0.7)
        + B * P.vib_imbalance * rho * np.cos(P.bearing_order * theta - 0.2)
    )
    f = features(WindowFeatures(physics="dc-motor", channels=()), X)
    np.testing.assert_allclose(f["phys_vib_dc"], c0 / P.vib_imbalance, rtol=1e-6)
    eps = 0.01 * P.vib_imbalance
    a1 = g * P.vib_imbalance * rho[:, 0] ** 2
    np.testing.assert_allclose(
        f["phys_vib_1x_ratio"], ratio(a1, P.vib_imbalance * rho[:, 0] ** 2, eps), rtol=1e-6
    )
    ab = B * P.vib_imbalance * rho[:, 0]
    np.testing.assert_allclose(
        f["phys_vib_bearing"], ratio(ab, P.vib_imbalance * rho[:, 0], eps), rtol=1e-6
    )
    np.testing.assert_allclose(f["phys_vib_rest_ratio"], 0.0, atol=1e-6)


def test_dc_motor_channels_are_the_window_layout():
    rec = simulate(DCMotor(), duration=0.05, fs=FS, seed=0)
    assert window_channels(rec) == DC_MOTOR_CHANNELS
