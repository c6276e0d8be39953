"""Each fault kind changes the channels it physically should and leaves the rest alone.

Every test compares paired runs: the same seed with and without the fault.
"""

from __future__ import annotations

import numpy as np
import pytest

from fdi.control import speed_controller
from fdi.faults import FAULT_CLASSES, Fault
from fdi.plants.dc_motor import DCMotor
from fdi.simulate import simulate

FS = 2000.0
ONSET = 0.5
K0 = int(ONSET * FS)
CH = ("current", "voltage", "speed", "temperature", "vibration")


@pytest.fixture(scope="module")
def motor():
    return DCMotor()


def pair(motor, fault, *, closed=False, snr_db=None, duration=1.5, seed=11):
    kw = dict(duration=duration, fs=FS, seed=seed, snr_db=snr_db)
    if closed:
        kw["controller"] = speed_controller(motor, FS)
    return simulate(motor, **kw), simulate(motor, faults=[fault], **kw)


def changed(a, b, name, *, clean=True):
    x, y = a.channel(name, clean=clean), b.channel(name, clean=clean)
    return not np.array_equal(x, y, equal_nan=True)


def assert_identical_before_onset(healthy, faulty):
    np.testing.assert_array_equal(healthy.y[:K0], faulty.y[:K0])
    np.testing.assert_array_equal(healthy.x[:K0], faulty.x[:K0])
    assert np.all(faulty.labels[:K0] == 0)


def test_actuator_loss_changes_current_and_speed_not_bus_voltage(motor):
    f = Fault(kind="actuator", target="drive", mode="loss", magnitude=0.2, onset=ONSET)
    h, x = pair(motor, f)
    assert_identical_before_onset(h, x)
    assert x.x[K0 + 400 :, 1].mean() < 0.9 * h.x[K0 + 400 :, 1].mean()  # slower
    assert changed(h, x, "current")
    assert not changed(h, x, "voltage")  # the supply does not see the drive's loss
    np.testing.assert_array_equal(x.u, h.u)  # u is the command, before the fault acts
    assert np.all(x.labels[K0:] == FAULT_CLASSES["actuator"])


def test_actuator_bias_and_stuck(motor):
    bias = Fault(kind="actuator", target="drive", mode="bias", magnitude=0.05, onset=ONSET)
    h, x = pair(motor, bias)
    dw = x.x[-1, 1] - h.x[-1, 1]
    assert dw > 0  # +5 % of 24 V applied
    stuck = Fault(kind="actuator", target="drive", mode="stuck", onset=ONSET)
    h, x = pair(motor, stuck, duration=3.0)
    # While the command moves, a stuck drive keeps the motor at its onset operating point.
    assert np.ptp(h.x[K0 + 600 :, 1]) > 50
    # Only the load steps still move it: a few percent of the healthy swing.
    assert np.ptp(x.x[K0 + 600 :, 1]) < 0.05 * np.ptp(h.x[K0 + 600 :, 1])
    assert not changed(h, x, "voltage")


def test_speed_sensor_bias_open_loop_leaves_true_speed_and_current(motor):
    f = Fault(kind="sensor", target="speed", mode="bias", magnitude=0.05, onset=ONSET)
    h, x = pair(motor, f, snr_db=30)
    np.testing.assert_array_equal(x.x, h.x)  # true states untouched
    for ch in ("current", "voltage", "temperature", "vibration"):
        np.testing.assert_array_equal(x.channel(ch), h.channel(ch))
    diff = x.channel("speed") - h.channel("speed")
    np.testing.assert_allclose(diff[K0:], 0.05 * motor.params.w_rated, rtol=1e-9)
    np.testing.assert_array_equal(diff[:K0], 0.0)


def test_speed_sensor_bias_closed_loop_moves_the_true_speed(motor):
    f = Fault(kind="sensor", target="speed", mode="bias", magnitude=0.05, onset=ONSET)
    h, x = pair(motor, f, closed=True)
    # The loop regulates the *measured* speed, so the true speed drops by the bias.
    dw = x.x[-1, 1] - h.x[-1, 1]
    assert dw == pytest.approx(-0.05 * motor.params.w_rated, rel=0.02)
    # ... and the measured speed follows the setpoint as before: the controller masks it.
    assert abs(x.channel("speed", clean=True)[-1] - h.channel("speed", clean=True)[-1]) < 1.0


@pytest.mark.parametrize(
    ("mode", "magnitude", "check"),
    [
        ("gain", 0.1, lambda d, h: np.allclose(d, 0.1 * h)),
        ("drift", 0.02, lambda d, h: np.all(np.diff(d) >= 0) and d[-1] > d[0]),
        ("stuck", 0.0, lambda d, h: np.allclose(d + h, 0.0)),
    ],
)
def test_current_sensor_modes(motor, mode, magnitude, check):
    f = Fault(kind="sensor", target="current", mode=mode, magnitude=magnitude, onset=ONSET)
    h, x = pair(motor, f)
    hc = h.channel("current", clean=True)[K0:]
    d = x.channel("current", clean=True)[K0:] - hc
    assert check(d, hc)
    np.testing.assert_array_equal(x.x, h.x)


def test_sensor_noise_mode_raises_variance_only_after_onset(motor):
    f = Fault(kind="sensor", target="temperature", mode="noise", magnitude=0.02, onset=ONSET)
    h, x = pair(motor, f)
    d = x.channel("temperature", clean=True) - h.channel("temperature", clean=True)
    assert np.all(d[:K0] == 0)
    assert np.std(d[K0:]) == pytest.approx(0.02 * motor.params.T_scale, rel=0.1)


def test_load_step_is_a_disturbance_not_an_input(motor):
    f = Fault(kind="mechanical", target="load", magnitude=0.3, onset=ONSET)
    h, x = pair(motor, f)
    assert_identical_before_onset(h, x)
    np.testing.assert_array_equal(x.u, h.u)  # the recorded load is the nominal profile
    k = K0 + 200
    assert x.x[k:, 1].mean() < h.x[k:, 1].mean()
    assert x.x[k:, 0].mean() > h.x[k:, 0].mean()
    assert not changed(h, x, "voltage")


def test_friction_increase_slows_motor_and_raises_broadband_vibration(motor):
    f = Fault(kind="mechanical", target="friction", magnitude=2.0, onset=ONSET)
    h, x = pair(motor, f)
    assert x.x[-1, 1] < h.x[-1, 1]
    assert x.x[-1, 0] > h.x[-1, 0]
    vib_h = np.std(h.channel("vibration")[K0 + 100 :])
    vib_x = np.std(x.channel("vibration")[K0 + 100 :])
    assert vib_x > vib_h
    assert not changed(h, x, "voltage")


def test_supply_sag_shows_in_voltage_and_slows_motor(motor):
    f = Fault(kind="electrical", target="supply", mode="sag", magnitude=0.2, onset=ONSET)
    h, x = pair(motor, f)
    np.testing.assert_allclose(x.channel("voltage", clean=True)[K0:], 0.8 * 24.0)
    assert x.x[-1, 1] < h.x[-1, 1]
    assert x.labels[-1] == FAULT_CLASSES["electrical"]


def test_supply_ripple_is_periodic_at_ripple_frequency(motor):
    f = Fault(kind="electrical", target="supply", mode="ripple", magnitude=0.1, onset=ONSET)
    _, x = pair(motor, f)
    v = x.channel("voltage", clean=True)[K0:] - 24.0
    spec = np.abs(np.fft.rfft(v))
    freqs = np.fft.rfftfreq(v.size, 1 / FS)
    assert freqs[np.argmax(spec)] == pytest.approx(motor.params.ripple_hz, abs=2.0)


def test_winding_resistance_open_loop_lowers_current(motor):
    f = Fault(kind="electrical", target="winding", magnitude=1.0, onset=ONSET)
    h, x = pair(motor, f)
    assert_identical_before_onset(h, x)
    assert x.x[K0 + 50, 0] < h.x[K0 + 50, 0]
    assert not changed(h, x, "voltage")


@pytest.mark.parametrize("mode", ["frozen", "dropout", "spike", "stale"])
def test_software_faults_touch_only_their_channel(motor, mode):
    f = Fault(
        kind="software",
        target="speed",
        mode=mode,
        onset=ONSET,
        magnitude=0.2 if mode == "spike" else None,
    )
    h, x = pair(motor, f, snr_db=30)
    np.testing.assert_array_equal(x.x, h.x)
    for ch in ("current", "voltage", "temperature", "vibration"):
        np.testing.assert_array_equal(x.channel(ch), h.channel(ch))
    s = x.channel("speed")[K0:]
    if mode == "frozen":
        assert np.all(s == s[0])
        assert s[0] == h.channel("speed")[K0 - 1]  # holds the last reading before onset
    elif mode == "dropout":
        assert np.all(np.isnan(s))
        assert np.all(np.isnan(x.channel("speed", clean=True)[K0:]))
    elif mode == "spike":
        d = s - h.channel("speed")[K0:]
        hits = np.flatnonzero(d)
        assert 0.005 < hits.size / d.size < 0.05
        np.testing.assert_allclose(np.abs(d[hits]), 0.2 * motor.params.w_rated)
    else:
        repeats = np.mean(np.diff(s) == 0)
        assert 0.4 < repeats < 0.6  # default stale probability 0.5
    assert np.all(x.labels[K0:] == FAULT_CLASSES["software"])


def test_paired_runs_share_noise_exactly(motor):
    f = Fault(kind="actuator", target="drive", mode="loss", magnitude=0.1, onset=ONSET)
    h, x = pair(motor, f, snr_db=20)
    # Same noise samples: y - y_clean agrees up to the rounding of the subtraction.
    np.testing.assert_allclose(h.y - h.y_clean, x.y - x.y_clean, rtol=0, atol=1e-10)
    assert h.meta["noise_std"] == x.meta["noise_std"]


def test_profiles_and_labels():
    t = np.arange(0, 3, 0.01)
    inc = Fault(
        kind="mechanical",
        target="load",
        magnitude=0.2,
        onset=1.0,
        profile="incipient",
        ramp_time=1.0,
    )
    p = inc.activation(t)
    assert np.all(p[t < 1.0] == 0)
    np.testing.assert_allclose(
        p[(t >= 1.2) & (t < 2.0)], (t[(t >= 1.2) & (t < 2.0)] - 1.0), atol=1e-12
    )
    assert np.all(p[t >= 2.0] == 1)
    inter = Fault(
        kind="mechanical",
        target="load",
        magnitude=0.2,
        onset=1.0,
        profile="intermittent",
        period=0.4,
        duty=0.25,
        duration=1.2,
    )
    q = inter.activation(t)
    assert np.all(q[t < 1.0] == 0) and np.all(q[t >= 2.2] == 0)
    assert np.mean(q[(t >= 1.0) & (t < 2.2)]) == pytest.approx(0.25, abs=0.03)


def test_concurrent_faults_give_multilabels(motor):
    f1 = Fault(kind="sensor", target="current", magnitude=0.05, onset=0.3)
    f2 = Fault(kind="mechanical", target="load", magnitude=0.2, onset=0.8, duration=0.4)
    rec = simulate(motor, duration=1.5, fs=FS, faults=[f2, f1], seed=0)
    k = int(1.0 * FS)
    assert rec.labels[k] == FAULT_CLASSES["sensor"]  # earliest onset
    assert (
        rec.multilabels[k, FAULT_CLASSES["sensor"]]
        and rec.multilabels[k, FAULT_CLASSES["mechanical"]]
    )
    assert not rec.multilabels[int(1.3 * FS), FAULT_CLASSES["mechanical"]]
    assert rec.multilabels[0, 0] and not rec.multilabels[k, 0]


def test_fault_round_trip_and_defaults():
    f = Fault(kind="actuator", target="drive", magnitude=0.1, onset=1.0)
    assert f.mode == "loss"  # first mode listed for the target
    assert Fault.from_dict(f.to_dict()) == f
    assert Fault(kind="software", target="speed", mode="dropout").magnitude == 1.0
