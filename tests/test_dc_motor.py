"""DC motor: parameters, linear model against outside oracles, integration accuracy."""

from __future__ import annotations

import dataclasses
import math

import control
import numpy as np
import pytest
import scipy.integrate
import scipy.signal

from fdi.control import speed_controller
from fdi.faults import Fault
from fdi.plants.dc_motor import PRESETS, DCMotor, DCMotorParams
from fdi.profiles import steps
from fdi.simulate import simulate

FS = 2000.0


def test_default_motor_matches_datasheet_time_constants():
    p = DCMotorParams()
    # maxon RE 40 148877 data sheet: mechanical time constant 4.67 ms.
    assert p.tau_m == pytest.approx(4.67e-3, rel=0.01)
    assert p.tau_e == pytest.approx(0.0823e-3 / 0.317, rel=1e-12)
    # Speed constant 317 rpm/V and torque constant 30.2 mNm/A agree in SI units.
    assert p.Ke == pytest.approx(p.Kt, rel=0.005)
    # No-load point: 24 V gives about 7580 rpm.
    w0 = DCMotor(p).steady_state(24.0, 0.0)[1]
    assert w0 * 60 / (2 * math.pi) == pytest.approx(7580, rel=0.01)
    assert set(PRESETS) == {"maxon-re40-148877", "ctms"}


def test_ctms_transfer_function_matches_textbook():
    # CTMS "DC Motor Speed: System Modeling": P(s) = K / ((J s + b)(L s + R) + K^2).
    motor = DCMotor("ctms")
    sys = motor.state_space()
    K, J, b, L, R = 0.01, 0.01, 0.1, 0.5, 1.0
    oracle = control.tf([K], np.polymul([J, b], [L, R]) + np.array([0, 0, K**2]))
    ours = control.ss2tf(sys[1, 0])  # voltage -> speed
    w = np.logspace(-2, 3, 50)
    np.testing.assert_allclose(
        ours(1j * w), oracle(1j * w), rtol=1e-10, err_msg="speed/voltage frequency response"
    )


def test_state_space_names_and_zoh_matches_scipy():
    motor = DCMotor()
    sysc = motor.state_space()
    assert sysc.dt == 0
    assert list(sysc.input_labels) == ["voltage", "load"]
    assert list(sysc.output_labels) == ["current", "speed"]
    sysd = motor.state_space(fs=FS)
    assert sysd.dt == pytest.approx(1 / FS)
    Ad, Bd, *_ = scipy.signal.cont2discrete((sysc.A, sysc.B, sysc.C, sysc.D), 1 / FS, "zoh")
    np.testing.assert_allclose(sysd.A, Ad, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(sysd.B, Bd, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("oversample", [1, 8])
def test_healthy_open_loop_record_is_exactly_the_zoh_model(oversample):
    motor = DCMotor()
    rec = simulate(motor, duration=3.0, fs=FS, seed=3, oversample=oversample)
    sysd = motor.state_space(fs=FS)
    res = control.forced_response(sysd, T=rec.t, U=rec.u.T, X0=rec.x[0, :2])
    out = res.outputs.T
    for col, name in enumerate(("current", "speed")):
        meas = rec.channel(name, clean=True)
        rel = np.max(np.abs(out[:, col] - meas)) / np.max(np.abs(meas))
        assert rel <= 1e-6, f"{name}: relative error {rel:.2e}"


def _reference_solution(motor, rec, r_scale):
    """Integrate the full nonlinear ODE sample by sample with scipy (DOP853, tight tolerances)."""
    p = motor.params
    x = np.array([rec.x[0, 0], rec.x[0, 1], rec.x[0, 2]])
    out = [x.copy()]
    for k in range(rec.n_samples - 1):
        v, tl, R = rec.u[k, 0], rec.u[k, 1], p.R * r_scale[k]

        def rhs(_t, s, v=v, tl=tl, R=R):
            i, w, T = s
            return [
                (v - R * i - p.Ke * w) / p.L,
                (p.Kt * i - p.b * w - tl) / p.J,
                (R * i**2 - (T - p.T_amb) / p.R_th) / p.C_th,
            ]

        sol = scipy.integrate.solve_ivp(
            rhs, (0, 1 / FS), x, method="DOP853", rtol=1e-11, atol=1e-12
        )
        x = sol.y[:, -1]
        out.append(x.copy())
    return np.array(out)


def test_thermal_and_electromechanical_integration_against_solve_ivp():
    motor = DCMotor(initial_temperature=40.0)
    fault = Fault(kind="electrical", target="winding", magnitude=0.5, onset=0.1)
    rec = simulate(motor, duration=0.3, fs=FS, seed=5, faults=[fault])
    r_scale = 1 + 0.5 * fault.activation(rec.t)
    ref = _reference_solution(motor, rec, r_scale)
    np.testing.assert_allclose(rec.x[:, 0], ref[:, 0], atol=1e-7 * motor.params.I_rated)
    np.testing.assert_allclose(rec.x[:, 1], ref[:, 1], atol=1e-7 * motor.params.w_rated)
    # Trapezoidal Joule power on the internal grid (oversample 8): measured max
    # error 2.5e-7 K (1.7e-6 K with oversample=1) while T moves by 0.03 K.
    err_T = np.max(np.abs(rec.x[:, 2] - ref[:, 2]))
    assert err_T < 1e-6, err_T
    assert abs(rec.x[-1, 2] - 40.0) > 1e-2  # the thermal state did evolve


def test_winding_fault_heats_the_motor_more_at_equal_current():
    motor = DCMotor()
    kw = dict(
        duration=2.0,
        fs=FS,
        seed=2,
        controller=speed_controller(motor, FS),
        setpoint=400.0,
        load=0.15,
    )
    healthy = simulate(motor, **kw)
    faulty = simulate(
        motor, faults=[Fault(kind="electrical", target="winding", magnitude=1.0, onset=0.2)], **kw
    )
    # The speed loop holds speed, so the current is set by the load: same i, double R.
    np.testing.assert_allclose(faulty.x[-500:, 0].mean(), healthy.x[-500:, 0].mean(), rtol=1e-3)
    rise_h = healthy.x[-1, 2] - healthy.x[0, 2]
    rise_f = faulty.x[-1, 2] - faulty.x[0, 2]
    assert rise_f > 1.7 * rise_h > 0


def test_speed_controller_tracks_setpoint_without_bump():
    motor = DCMotor()
    t = np.arange(int(2 * FS)) / FS
    ref = steps(t, [0.5, 1.2], [200.0, 500.0, 350.0])
    rec = simulate(
        motor,
        duration=2.0,
        fs=FS,
        controller=speed_controller(motor, FS),
        setpoint=ref,
        load=0.05,
        seed=0,
    )
    speed = rec.channel("speed", clean=True)
    # Starts at the operating point: no start-up transient.
    assert abs(speed[0] - 200.0) < 1e-9
    np.testing.assert_allclose(speed[:900], 200.0, rtol=1e-6)
    # Settles within 1 % in 0.1 s after each step (bandwidth 20 Hz).
    for t0, level in ((0.5, 500.0), (1.2, 350.0)):
        k = int((t0 + 0.1) * FS)
        window = speed[k : k + 200]
        assert np.max(np.abs(window - level)) < 0.01 * level


def test_vibration_spectrum_shows_rotation_and_bearing_orders():
    motor = DCMotor()
    p = motor.params
    w = 500.0
    kw = dict(duration=4.0, fs=FS, seed=1, controller=speed_controller(motor, FS), setpoint=w)
    healthy = simulate(motor, **kw)
    worn = simulate(
        motor, faults=[Fault(kind="mechanical", target="bearing", magnitude=1.0)], **kw
    )
    f_rot = w / (2 * math.pi)
    f_b = p.bearing_order * f_rot

    def peak_near(rec, f):
        freqs, pxx = scipy.signal.welch(rec.channel("vibration", clean=True), fs=FS, nperseg=4096)
        band = (freqs > f - 3) & (freqs < f + 3)
        floor = np.median(pxx)
        return pxx[band].max() / floor

    assert peak_near(healthy, f_rot) > 100
    assert peak_near(healthy, f_b) < 10
    assert peak_near(worn, f_b) > 100
    # Nothing else changed: the bearing signature is vibration only.
    for ch in ("current", "voltage", "speed", "temperature"):
        np.testing.assert_array_equal(worn.channel(ch), healthy.channel(ch))


def test_params_replace_and_ctms_preset():
    p = dataclasses.replace(DCMotorParams(), R=0.5)
    assert DCMotor(p).params.R == 0.5
    assert DCMotor("ctms").params.L == 0.5


def test_compiled_pi_loop_equals_the_python_loop():
    from fdi.control.pid import PIDController

    class PlainPI(PIDController):
        """A subclass: the plant then runs the interpreted loop."""

    motor = DCMotor()
    fault = Fault(kind="actuator", target="drive", mode="loss", magnitude=0.2, onset=0.3)
    recs = []
    for cls in (PIDController, PlainPI):
        base = speed_controller(motor, FS)
        ctrl = cls(
            kp=base.kp, ki=base.ki, kd=base.kd, fs=base.fs, u_min=base.u_min, u_max=base.u_max
        )
        recs.append(
            simulate(
                motor, duration=0.6, fs=FS, faults=[fault], snr_db=30, seed=5, controller=ctrl
            )
        )
    fast, slow = recs
    np.testing.assert_array_equal(fast.y, slow.y)
    np.testing.assert_array_equal(fast.u, slow.u)
    assert fast.meta["noise_std"] == slow.meta["noise_std"]


def test_distinct_pairs_equal_numpy_unique_rows() -> None:
    from fdi.plants.dc_motor import _distinct_pairs

    rng = np.random.default_rng(0)
    for n in (1, 2, 7, 50):
        for values in ([1.2], [1.2, 1.5, 0.0, -0.0], [2.0, 3.0]):
            res = rng.choice(values, n)
            bus = rng.choice([0.1, 0.2, 5.0], n)
            pairs, group = _distinct_pairs(res, bus)
            ref, inv = np.unique(np.column_stack([res, bus]), axis=0, return_inverse=True)
            np.testing.assert_array_equal(pairs, ref)
            np.testing.assert_array_equal(group, inv.reshape(-1))


def test_cached_decimation_filter_equals_scipy_decimate() -> None:

    from fdi.plants.dc_motor import _decimation_sos

    x = np.random.default_rng(1).standard_normal(4000)
    for q in (2, 5, 8):
        ours = scipy.signal.sosfilt(_decimation_sos(q).copy(), x)[::q]
        ref = scipy.signal.decimate(x, q, n=8, ftype="iir", zero_phase=False)
        np.testing.assert_array_equal(ours, ref)


def test_compiled_pi_loop_holds_over_a_lost_reading_like_the_pid():
    from fdi.control.pid import PIDController

    class PlainPI(PIDController):
        """A subclass: the plant then runs the interpreted loop (PIDController.update)."""

    motor = DCMotor()
    n = 1200
    t = np.arange(n) / FS
    u = np.column_stack([np.zeros(n), np.full(n, 0.1 * motor.params.T_rated)])
    reference = np.full(n, 0.5 * motor.params.w_rated)
    noise = np.random.default_rng(3).normal(0.0, 2.0, n)
    noise[400:405] = np.nan
    noise[700] = np.inf

    def feedback(k: int, value: float) -> float:
        return value + float(noise[k])

    feedback.additive_noise = noise  # type: ignore[attr-defined]
    runs = []
    for cls in (PIDController, PlainPI):
        base = speed_controller(motor, FS)
        ctrl = cls(kp=base.kp, ki=base.ki, fs=FS, u_min=base.u_min, u_max=base.u_max)
        runs.append(
            motor.run(
                t=t,
                fs=FS,
                u=u,
                faults=(),
                rng=np.random.default_rng(0),
                oversample=8,
                controller=ctrl,
                reference=reference,
                feedback=feedback,
            )
        )
    fast, slow = runs
    np.testing.assert_array_equal(fast.u, slow.u)
    np.testing.assert_array_equal(fast.y_true, slow.y_true)
    assert np.all(fast.u[400:405, 0] == fast.u[399, 0])  # the command held
