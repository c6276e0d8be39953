"""fdi.reconfiguration controllers (PID bumpless transfer, sliding mode, MPC), the stepper."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fdi.control import MPCController, PIDController, SlidingModeController, speed_controller
from fdi.diagnosis import OracleDiagnoser
from fdi.exceptions import ParameterError, ShapeError
from fdi.faults import Fault
from fdi.plants import DCMotor
from fdi.reconfiguration import LoopScenario, NoReconfiguration, simulate_closed_loop
from fdi.simulate import simulate

FS = 2000.0
MOTOR = DCMotor()
P = MOTOR.params


# ------------------------------------------------------------------ stepper
def test_stepper_reproduces_dc_motor_run_in_closed_loop():
    faults = [
        Fault(kind="actuator", target="drive", mode="loss", magnitude=0.3, onset=0.2),
        Fault(kind="electrical", target="winding", mode="resistance", magnitude=0.5, onset=0.3),
        Fault(kind="actuator", target="drive", mode="stuck", onset=0.4),
        Fault(kind="electrical", target="supply", mode="sag", magnitude=0.2, onset=0.25),
    ]
    rec = simulate(
        MOTOR, duration=0.5, fs=FS, faults=faults, controller=speed_controller(MOTOR, FS), seed=3
    )
    st = MOTOR.stepper(t=rec.t, fs=FS, load=rec.u[:, 1], faults=faults)
    pid = speed_controller(MOTOR, FS)
    v0 = MOTOR.voltage_for_speed(rec.reference[0], rec.u[0, 1])
    pid.reset(u0=v0)
    st.reset(MOTOR.steady_state(v0, rec.u[0, 1]))
    ys, us = [], []
    for k in range(rec.n_samples):
        i, vb, w, T = st.outputs()
        ys.append((i, vb, w, T))
        u = pid.update(rec.reference[k], w)
        us.append(u)
        st.advance(u)
    ys = np.array(ys)
    np.testing.assert_array_equal(np.array(us), rec.u[:, 0])
    np.testing.assert_array_equal(ys[:, :3], rec.y[:, :3])
    np.testing.assert_allclose(ys[:, 3], rec.y[:, 3], rtol=0, atol=1e-12)


def test_stepper_errors():
    t = np.arange(10) / FS
    with pytest.raises(ShapeError, match="load must have shape"):
        MOTOR.stepper(t=t, fs=FS, load=np.zeros(9))
    with pytest.raises(ShapeError, match="t must be 1-D"):
        MOTOR.stepper(t=np.zeros((2, 2)), fs=FS, load=np.zeros(2))
    with pytest.raises(ParameterError, match="oversample must be an int"):
        MOTOR.stepper(t=t, fs=FS, load=np.zeros(10), oversample=0)
    st = MOTOR.stepper(t=t, fs=FS, load=np.zeros(10))
    with pytest.raises(ShapeError, match="x0 must be 2 finite numbers"):
        st.reset([1.0, np.nan])
    for _ in range(10):
        st.advance(1.0)
    with pytest.raises(ParameterError, match="built for 10 samples"):
        st.advance(1.0)


# ---------------------------------------------------------------------- PID
@pytest.mark.parametrize("kd", [0.0, 1e-5])
def test_pid_track_makes_the_next_output_equal_the_command_in_effect(kd):
    pid = PIDController(0.02, 4.0, kd, fs=FS, u_min=-24.0, u_max=24.0)
    pid.reset(u0=5.0)
    for k in range(20):
        pid.update(300.0, 290.0 + 0.3 * k)
    pid.track(11.7, 300.0, 296.0)
    assert pid.update(300.0, 296.0) == pytest.approx(11.7, abs=1e-12)


def test_pid_track_rejects_a_non_number():
    pid = PIDController(1.0, 1.0, fs=FS)
    with pytest.raises(TypeError, match="u must be a real number"):
        pid.track("1", 0.0, 0.0)


# ------------------------------------------------------------- sliding mode
def _smc_run(smc, snr_db=None, duration=0.3):
    def setpoint(t):
        return np.where(t < 0.1, 0.3 * P.w_rated, 0.6 * P.w_rated)

    log = []

    class Logged:
        def reset(self, u0=None):
            return smc.reset(u0)

        def update(self, r, y):
            u = smc.update(r, y)
            log.append(smc.s_)
            return u

    rec = simulate(
        MOTOR,
        duration=duration,
        fs=FS,
        snr_db=snr_db,
        controller=Logged(),
        setpoint=setpoint,
        load=0.2 * P.T_rated,
        seed=1,
    )
    return rec, np.array(log[-rec.n_samples :])


def test_smc_reaches_the_layer_in_the_reaching_time_and_settles_at_the_predicted_s():
    smc = SlidingModeController.for_motor(MOTOR, FS)
    rec, s = _smc_run(smc)
    k0 = round(0.1 * FS)
    d = 0.2 * P.T_rated / P.J  # load as an acceleration, the matched disturbance
    # Reaching time bound |s(0)| / (k - |d|) (Slotine and Li eq. 7.5), plus one sample
    # for the sampled loop.
    t_reach = (abs(s[k0]) - smc.boundary) / (smc.gain - d)
    inside = np.flatnonzero(np.abs(s[k0:]) <= smc.boundary)
    assert inside[0] <= math.ceil(t_reach * FS) + 1
    assert np.all(np.abs(s[k0 + inside[0] :]) <= smc.boundary)
    # Inside the layer, s settles where k s / Phi balances d (exact for the motor's
    # steady state), and the speed error goes to zero (integral surface).
    np.testing.assert_allclose(s[-1], smc.boundary * d / smc.gain, rtol=1e-6)
    assert abs(rec.reference[-1] - rec.x[-1, 1]) < 1e-6


def test_smc_command_steps_are_bounded_by_the_layer_gain_under_noise():
    smc = SlidingModeController.for_motor(MOTOR, FS)
    rec, _ = _smc_run(smc, snr_db=30.0)
    y = rec.channel("speed")[-300:]
    du = np.diff(rec.u[-300:, 0])
    # Inside the layer v is linear in y: |dv| <= (|a - lam| / b + k / (b Phi)) |dy| + k lam h |e|
    # / (b Phi); the last term is second order (e ~ noise) and bounded by the data here.
    gain = abs(smc.a - smc.lam) / smc.b + smc.gain / (smc.b * smc.boundary)
    e = np.abs(rec.reference[-300:] - y)
    extra = smc.gain * smc.lam / FS * np.max(e) / (smc.b * smc.boundary)
    assert np.all(np.abs(du) <= gain * np.abs(np.diff(y)) + extra + 1e-9)


def test_smc_track_is_bumpless_and_errors():
    smc = SlidingModeController.for_motor(MOTOR, FS)
    smc.track(9.5, 400.0, 390.0)
    assert smc.update(400.0, 390.0) == pytest.approx(9.5, abs=1e-9)
    with pytest.raises(ParameterError, match="bandwidth inside the boundary layer"):
        SlidingModeController(200.0, 7000.0, fs=FS, lam=100.0, gain=1e5, boundary=10.0)
    with pytest.raises(ParameterError, match="u_min must be < u_max"):
        SlidingModeController(
            200.0, 7000.0, fs=FS, lam=100.0, gain=1e3, boundary=10.0, u_min=1.0, u_max=0.0
        )
    with pytest.raises(ParameterError, match="lam must be > 0"):
        SlidingModeController(200.0, 7000.0, fs=FS, lam=0.0, gain=1e3, boundary=10.0)
    with pytest.raises(ParameterError, match="switching_voltage must be > 0"):
        SlidingModeController.for_motor(MOTOR, FS, switching_voltage=-1.0)


# ---------------------------------------------------------------------- MPC
FS_MPC = 1000.0


def _mpc_loop(mpc, snr_db=None, duration=0.25, faults=()):
    sc = LoopScenario(
        duration=duration,
        fs=FS_MPC,
        setpoint=lambda t: np.where(t < 0.05, 0.3 * P.w_rated, 0.6 * P.w_rated),
        load=0.2 * P.T_rated,
        snr_db=snr_db,
        faults=faults,
        seed=0,
    )
    return simulate_closed_loop(
        MOTOR, mpc, OracleDiagnoser((), FS_MPC, sc.n), NoReconfiguration(), sc
    )


def test_mpc_respects_voltage_slew_and_current_limits_and_is_offset_free():
    i_lim = 2.0 * P.I_rated
    mpc = MPCController(MOTOR, FS_MPC, horizon=10, current_limit=i_lim, slew_limit=3.0)
    res = _mpc_loop(mpc)
    assert mpc.failures_ == 0
    assert np.max(np.abs(res.command)) <= P.V_rated + 1e-9
    assert np.max(np.abs(np.diff(res.command))) <= 3.0 + 1e-6
    assert np.max(np.abs(res.current)) <= i_lim * (1 + 1e-3)
    assert np.max(np.abs(res.current)) > 0.99 * i_lim  # the limit is active in the step
    # The load state of the observer makes the tracking offset-free.
    assert abs(res.reference[-1] - res.speed[-1]) < 1e-3 * res.reference[-1]
    assert len(mpc.solve_times_ns_) == res.t.size
    assert mpc.status_ == "optimal"


def test_mpc_solution_matches_an_independent_interior_point_solve_of_the_same_qp():
    mpc = MPCController(
        MOTOR, FS_MPC, horizon=10, current_limit=2.0 * P.I_rated, eps=1e-7, max_iter=20000
    )
    mpc.reset(u0=10.0)
    u = mpc.update(0.6 * P.w_rated, [1.0, 0.3 * P.w_rated])
    assert mpc.status_ == "optimal"
    prob, v = mpc.fresh_problem()
    prob.solve(solver="CLARABEL")
    assert prob.status == "optimal"
    assert u == pytest.approx(float(v.value[0]) * P.V_rated, abs=2e-3)
    assert mpc.problem.is_dpp()


def test_mpc_with_the_estimated_effectiveness_recovers_tracking_after_a_loss():
    loss = Fault(kind="actuator", target="drive", mode="loss", magnitude=0.4, onset=0.0)
    plain = _mpc_loop(MPCController(MOTOR, FS_MPC, horizon=10), faults=(loss,), duration=0.15)
    informed = MPCController(MOTOR, FS_MPC, horizon=10).set_limits(effectiveness=0.6)
    fixed = _mpc_loop(informed, faults=(loss,), duration=0.15)
    k = round(0.05 * FS_MPC)
    e_plain = np.abs(plain.reference - plain.speed)[k:].sum()
    e_fixed = np.abs(fixed.reference - fixed.speed)[k:].sum()
    assert e_fixed < 0.5 * e_plain


def test_mpc_osqp_backend_solves_the_same_qp_as_cvxpy_in_closed_loop():
    loss = Fault(kind="actuator", target="drive", mode="loss", magnitude=0.4, onset=0.05)
    runs = {}
    for backend in ("cvxpy", "osqp"):
        mpc = MPCController(
            MOTOR,
            FS_MPC,
            horizon=10,
            current_limit=2.0 * P.I_rated,
            backend=backend,
            eps=1e-6,
            max_iter=4000,
        )

        class Informed:
            # The effectiveness parameter changes in the run (the matrix update path).
            def reset(self, u0=None, mpc=mpc):
                return mpc.reset(u0)

            def update(self, r, y, mpc=mpc):
                if len(mpc.solve_times_ns_) == 60:
                    mpc.set_limits(effectiveness=0.6)
                return mpc.update(r, y)

            measured = mpc.measured

        runs[backend] = (_mpc_loop(Informed(), faults=(loss,), duration=0.12), mpc)
    (a, ma), (b, mb) = runs["cvxpy"], runs["osqp"]
    assert ma.failures_ == mb.failures_ == 0
    # Same QP, two solver paths (cvxpy polishes after a matrix change): equal to the
    # solver tolerance.
    np.testing.assert_allclose(b.command, a.command, rtol=0, atol=1e-3)
    assert np.max(np.abs(b.current)) > 1.5 * P.I_rated  # a step that loads the limits


def test_mpc_errors():
    with pytest.raises(ParameterError, match="horizon must be an int >= 1"):
        MPCController(MOTOR, FS_MPC, horizon=0)
    with pytest.raises(ParameterError, match="solver must be one of"):
        MPCController(MOTOR, FS_MPC, solver="ECOS")
    with pytest.raises(ParameterError, match="measured must name channels"):
        MPCController(MOTOR, FS_MPC, measured=("voltage",))
    with pytest.raises(ParameterError, match="max_iter must be an int >= 1"):
        MPCController(MOTOR, FS_MPC, max_iter=0)
    with pytest.raises(ParameterError, match="backend must be 'cvxpy' or 'osqp'"):
        MPCController(MOTOR, FS_MPC, backend="c")
    with pytest.raises(ParameterError, match="backend='osqp' needs solver='OSQP'"):
        MPCController(MOTOR, FS_MPC, backend="osqp", solver="CLARABEL")
    mpc = MPCController(MOTOR, FS_MPC, horizon=5)
    with pytest.raises(ParameterError, match="fresh_problem needs the parameter values"):
        mpc.fresh_problem()
    with pytest.raises(ParameterError, match="y must hold the measured current, speed"):
        mpc.update(100.0, 100.0)
    with pytest.raises(ParameterError, match="current must be > 0"):
        mpc.set_limits(current=0.0)
    speed_only = MPCController(MOTOR, FS_MPC, horizon=5, measured=("speed",))
    assert math.isfinite(speed_only.update(100.0, 100.0))
