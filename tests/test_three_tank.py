"""Tests of the nonlinear three-tank plant."""

from __future__ import annotations

import json
import math

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fdi.exceptions import ParameterError, ShapeError
from fdi.faults import Fault
from fdi.plants.three_tank import ThreeTank, ThreeTankParams

FS = 1.0


@pytest.fixture
def plant() -> ThreeTank:
    return ThreeTank()


def _run(plant, u, faults=(), oversample=10, fs=FS):
    t = np.arange(u.shape[0]) / fs
    return plant.run(
        t=t, fs=fs, u=u, faults=faults, rng=np.random.default_rng(0), oversample=oversample
    )


def _inputs(plant, n, seed=1):
    t = np.arange(n) / FS
    return plant.default_inputs(t, np.random.default_rng(seed))


def _rhs_ref(h, q, prm, mu=None, leak=(0.0, 0.0, 0.0)):
    """Independent transcription of the mass balances (states h1, h2, h3)."""
    mu13, mu32, mu20 = (prm.mu13, prm.mu32, prm.mu20) if mu is None else mu
    h1, h2, h3 = h
    sn, g = prm.Sn, prm.g
    q13 = mu13 * sn * np.sign(h1 - h3) * np.sqrt(2 * g * abs(h1 - h3))
    q32 = mu32 * sn * np.sign(h3 - h2) * np.sqrt(2 * g * abs(h3 - h2))
    q20 = mu20 * sn * np.sqrt(2 * g * max(h2, 0.0))
    l1, l2, l3 = (
        c * sn * np.sqrt(2 * g * max(hi, 0.0)) for c, hi in zip(leak, (h1, h2, h3), strict=True)
    )
    return np.array([q[0] - q13 - l1, q[1] + q32 - q20 - l2, q13 - q32 - l3]) / prm.A


# ----------------------------------------------------------------- parameters


def test_params_defaults_and_meta(plant):
    prm = plant.params
    assert (prm.A, prm.Sn, prm.mu13, prm.mu32, prm.mu20) == (0.0154, 5e-5, 0.5, 0.5, 0.675)
    assert (prm.g, prm.h_max, prm.q_max) == (9.81, 0.62, 1e-4)
    meta = plant.to_meta()
    assert meta["plant"] == "three_tank"
    assert meta["params"]["A"] == 0.0154
    json.dumps(meta)
    assert plant.rated == {"h1": 0.62, "h2": 0.62, "h3": 0.62}
    assert plant.states == ("h1", "h2", "h3")
    assert plant.inputs == ("q1", "q2")
    assert plant.channels == ("h1", "h2", "h3")
    assert plant.feedback_channel is None
    assert plant.fault_targets["actuator"] == ("pump1", "pump2")
    assert plant.signature_frequencies([], _run(plant, _inputs(plant, 5))) == {}


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("A", float("nan"), r"ThreeTankParams\.A must be finite"),
        ("mu13", -0.5, r"ThreeTankParams\.mu13 must be > 0; found -0\.5"),
        ("h_max", 0.0, r"ThreeTankParams\.h_max must be > 0"),
        ("q_max", float("inf"), r"ThreeTankParams\.q_max must be finite"),
    ],
)
def test_bad_params(field, value, match):
    with pytest.raises(ParameterError, match=match):
        ThreeTankParams(**{field: value})


def test_params_type_checked():
    with pytest.raises(TypeError, match="params must be a ThreeTankParams"):
        ThreeTank(params={"A": 1.0})


# --------------------------------------------------------------- steady state


@pytest.mark.parametrize("frac", [(0.35, 0.35), (0.4, 0.1), (0.1, 0.5), (0.0, 0.6), (0.3, 0.0)])
def test_steady_state_is_equilibrium(plant, frac):
    q = np.array(frac) * plant.params.q_max
    h = plant.steady_state(q)
    assert h[0] >= h[2] >= h[1] >= 0.0
    rate = plant.derivative(h, q)
    # |A dh/dt| relative to the throughput.
    assert np.max(np.abs(rate)) * plant.params.A <= 1e-12 * q.sum()
    np.testing.assert_allclose(_rhs_ref(h, q, plant.params), 0.0, atol=1e-12 * q.sum())


def test_constant_inputs_stay_at_steady_state(plant):
    q = np.array(plant.nominal_flows)
    run = _run(plant, np.tile(q, (500, 1)))
    h = plant.steady_state(q)
    np.testing.assert_array_equal(run.x[0], h)
    assert run.meta["x0"] == pytest.approx(list(h), abs=0)
    assert np.max(np.abs(run.x - h)) <= 1e-12


def test_nominal_point_is_feasible(plant):
    h = plant.steady_state(plant.nominal_flows)
    np.testing.assert_allclose(h, [0.419, 0.219, 0.319], atol=1e-3)


def test_steady_state_errors(plant):
    qm = plant.params.q_max
    with pytest.raises(ParameterError, match=r"h1 = 0\.85\d* m, h3 = 0\.65\d* m > h_max"):
        plant.steady_state([0.5 * qm, 0.5 * qm])
    with pytest.raises(ParameterError, match=r"q\[0\] \(q1\) must be >= 0.*reverse flow"):
        plant.steady_state([-1e-6, 0.5 * qm])
    with pytest.raises(ParameterError, match=r"q\[1\] \(q2\) must be <= q_max"):
        plant.steady_state([0.1 * qm, 1.5 * qm])
    with pytest.raises(ShapeError, match=r"q must have shape \(2,\); found \(3,\)"):
        plant.steady_state([1e-5, 1e-5, 1e-5])


# --------------------------------------------------------- integration accuracy


def _reference(plant, u, mu=None, leak=None):
    """Integrate sample by sample with held inputs (and held fault coefficients)."""
    prm = plant.params
    n = u.shape[0]
    x = np.empty((n, 3))
    x[0] = plant.steady_state(u[0])
    for k in range(n - 1):
        muk = None if mu is None else mu[k]
        leakk = (0.0, 0.0, 0.0) if leak is None else leak[k]
        sol = solve_ivp(
            lambda _t, h, k=k, muk=muk, leakk=leakk: _rhs_ref(h, u[k], prm, muk, leakk),
            (k / FS, (k + 1) / FS),
            x[k],
            method="RK45",
            rtol=1e-10,
            atol=1e-12,
        )
        x[k + 1] = sol.y[:, -1]
    return x


def test_rk4_matches_solve_ivp(plant):
    u = _inputs(plant, 600, seed=3)
    run = _run(plant, u, oversample=10)
    assert run.meta == {
        "integrator": "rk4",
        "substeps": 10,
        "x0": list(run.x[0]),
        "clipped_steps": 0,
    }
    np.testing.assert_array_equal(run.y_true, run.x)
    np.testing.assert_array_equal(run.u, u)
    assert run.u is not u
    ref = _reference(plant, u)
    # Measured: max abs error 7e-14 m (1.5e-10 m with oversample=1).
    assert np.max(np.abs(run.x - ref)) <= 1e-6


def test_rk4_matches_solve_ivp_with_leak_and_clog(plant):
    u = _inputs(plant, 400, seed=4)
    faults = [
        Fault(kind="mechanical", target="leak3", magnitude=0.3, onset=100.0),
        Fault(
            kind="mechanical",
            target="clog32",
            magnitude=0.4,
            onset=150.0,
            profile="incipient",
            ramp_time=50.0,
        ),
    ]
    run = _run(plant, u, faults)
    prm = plant.params
    t = np.arange(400) / FS
    p_leak = faults[0].activation(t)
    p_clog = faults[1].activation(t)
    mu = [(prm.mu13, prm.mu32 * (1 - 0.4 * p_clog[k]), prm.mu20) for k in range(400)]
    leak = [(0.0, 0.0, 0.3 * p_leak[k]) for k in range(400)]
    ref = _reference(plant, u, mu, leak)
    # Measured: max abs error 1e-13 m.
    assert np.max(np.abs(run.x - ref)) <= 1e-6


def test_default_inputs(plant):
    t = np.arange(3000) / FS
    u = plant.default_inputs(t, np.random.default_rng(7))
    assert u.shape == (3000, 2)
    np.testing.assert_array_equal(u, plant.default_inputs(t, np.random.default_rng(7)))
    assert not np.array_equal(u, plant.default_inputs(t, np.random.default_rng(8)))
    low, high = plant.excitation_range()
    assert low == 0.2
    assert 0.39 < high < 0.41
    qm = plant.params.q_max
    assert np.all(u >= low * qm)
    assert np.all(u <= high * qm)
    for j in range(2):
        change = np.flatnonzero(np.diff(u[:, j]) != 0) + 1
        assert change.size >= 10  # persistently exciting: many steps
        holds = np.diff(np.concatenate([[0], change]))
        assert holds.min() >= 60
        assert holds.max() <= 241
    # The range keeps the levels inside the tanks: the top steady state fits.
    assert plant.steady_state([high * qm, high * qm])[0] <= 0.9 * plant.params.h_max + 1e-12
    run = _run(plant, u)
    assert run.meta["clipped_steps"] == 0


# ---------------------------------------------------------------- linearisation


def _fd_jacobian(f, x0, step):
    cols = []
    for i in range(x0.size):
        e = np.zeros_like(x0)
        e[i] = step
        cols.append((f(x0 + e) - f(x0 - e)) / (2 * step))
    return np.column_stack(cols)


@pytest.mark.parametrize("h", [None, (0.5, 0.1, 0.3), (0.2, 0.1, 0.3), (0.3, 0.4, 0.35)])
def test_linearize_matches_finite_differences(plant, h):
    q = np.array(plant.nominal_flows)
    sys = plant.linearize(q, h)
    assert control.isctime(sys, strict=True)
    assert sys.input_labels == ["q1", "q2"]
    assert sys.output_labels == ["h1", "h2", "h3"]
    assert sys.state_labels == ["h1", "h2", "h3"]
    h0 = plant.steady_state(q) if h is None else np.array(h)
    a_fd = _fd_jacobian(lambda x: _rhs_ref(x, q, plant.params), h0, 1e-7)
    b_fd = _fd_jacobian(lambda v: _rhs_ref(h0, v, plant.params), q, 1e-8)
    np.testing.assert_allclose(sys.A, a_fd, rtol=1e-5, atol=1e-12)
    np.testing.assert_allclose(sys.B, b_fd, rtol=1e-5, atol=1e-12)
    np.testing.assert_array_equal(sys.C, np.eye(3))
    np.testing.assert_array_equal(sys.D, np.zeros((3, 2)))


@pytest.mark.parametrize("j", [0, 1])
def test_linear_model_predicts_small_step(plant, j):
    q0 = np.array(plant.nominal_flows)
    h0 = plant.steady_state(q0)
    n = 31
    u = np.tile(q0, (n, 1))
    u[1:, j] *= 1.01  # 1 % step at t = 1 s
    run = _run(plant, u)
    d = control.c2d(plant.linearize(q0), 1.0 / FS, "zoh")
    x = np.zeros(3)
    for k in range(n - 1):
        x = d.A @ x + d.B @ (u[k] - q0)
    dev = run.x[-1] - h0
    assert np.all(np.abs(dev) > 1e-6)
    # Measured: relative differences below 1e-3 for every level.
    np.testing.assert_allclose(dev, x, rtol=0.01)


@pytest.mark.parametrize("fs", [1.0, 10.0, 0.2])
def test_state_space_discretisation(plant, fs):
    sysc = plant.state_space()
    assert control.isctime(sysc, strict=True)
    np.testing.assert_allclose(sysc.A, plant.linearize().A, rtol=0, atol=0)
    sysd = plant.state_space(fs)
    assert control.isdtime(sysd, strict=True)
    assert sysd.dt == pytest.approx(1.0 / fs, rel=1e-15)
    ref = control.c2d(sysc, 1.0 / fs)
    for name in ("A", "B", "C", "D"):
        np.testing.assert_allclose(getattr(sysd, name), getattr(ref, name), rtol=1e-14)
    assert sysd.input_labels == ["q1", "q2"]


def test_linearize_errors(plant):
    qm = plant.params.q_max
    with pytest.raises(ParameterError, match=r"h1 - h3 = 0 makes the Jacobian singular"):
        plant.linearize(q=(0.0, 0.3 * qm))
    with pytest.raises(ParameterError, match=r"h3 - h2 = 0 makes the Jacobian singular"):
        plant.linearize(h=(0.4, 0.2, 0.2))
    with pytest.raises(ParameterError, match=r"h2 = 0 makes the Jacobian singular"):
        plant.linearize(h=(0.4, 0.0, 0.2))
    with pytest.raises(ParameterError, match=r"h\[0\] \(h1\) must lie in \[0, h_max"):
        plant.linearize(h=(0.7, 0.2, 0.3))
    with pytest.raises(ShapeError, match=r"h must have shape \(3,\)"):
        plant.linearize(h=(0.4, 0.2))
    with pytest.raises(ParameterError, match="overflow"):
        plant.linearize(q=(0.5 * qm, 0.5 * qm))


# ----------------------------------------------------------------------- faults

ONSET = 200.0
N = 600


def _paired(plant, fault, u=None):
    u = _inputs(plant, N, seed=11) if u is None else u
    healthy = _run(plant, u)
    faulty = _run(plant, u, [fault])
    k0 = int(ONSET * FS)
    # Identical up to and including the onset sample (x[k0] is the state at
    # the onset; the fault first acts over the sample that starts there).
    np.testing.assert_array_equal(faulty.x[: k0 + 1], healthy.x[: k0 + 1])
    assert np.any(faulty.x[k0 + 1] != healthy.x[k0 + 1])
    return healthy.x, faulty.x, k0


# expected sign of (faulty - healthy) at the end of the run, per level (h1, h2, h3)
@pytest.mark.parametrize(
    ("kind", "target", "mode", "magnitude", "signs"),
    [
        ("actuator", "pump1", "loss", 0.5, (-1, -1, -1)),
        ("actuator", "pump2", "loss", 0.5, (-1, -1, -1)),
        ("actuator", "pump1", "bias", 0.1, (1, 1, 1)),
        ("actuator", "pump2", "bias", 0.1, (1, 1, 1)),
        ("mechanical", "leak1", "leak", 0.3, (-1, -1, -1)),
        ("mechanical", "leak2", "leak", 0.3, (-1, -1, -1)),
        ("mechanical", "leak3", "leak", 0.3, (-1, -1, -1)),
        ("mechanical", "clog13", "clog", 0.3, (1, -1, -1)),
        ("mechanical", "clog32", "clog", 0.3, (1, -1, 1)),
        ("mechanical", "clog20", "clog", 0.3, (1, 1, 1)),
    ],
)
def test_fault_effect_direction(plant, kind, target, mode, magnitude, signs):
    fault = Fault(kind=kind, target=target, mode=mode, magnitude=magnitude, onset=ONSET)
    healthy, faulty, k0 = _paired(plant, fault)
    diff = faulty - healthy
    after = slice(k0 + 150, None)  # once the lags have responded
    for i, sign in enumerate(signs):
        assert np.all(sign * diff[after, i] > 1e-4), (target, i)


def test_pump1_loss_lowers_all_levels_from_onset(plant):
    fault = Fault(kind="actuator", target="pump1", mode="loss", magnitude=0.4, onset=ONSET)
    healthy, faulty, k0 = _paired(plant, fault)
    diff = faulty - healthy
    # Tank 1 drops right away, tanks 3 and 2 follow; nothing is ever higher.
    assert diff[k0 + 1, 0] < -1e-5
    assert np.all(diff[k0 + 1 :] <= 0.0)


def test_leak3_loses_the_leak_flow(plant):
    q = np.array(plant.nominal_flows)
    u = np.tile(q, (6000, 1))  # slowest time constant is about 470 s
    fault = Fault(kind="mechanical", target="leak3", magnitude=0.2, onset=ONSET)
    _, faulty, _ = _paired(plant, fault, u)
    # The faulty plant settles where tank 2 drains the pumped flow minus the leak.
    prm = plant.params
    h_end = faulty[-1]
    leak = 0.2 * prm.Sn * math.sqrt(2 * prm.g * h_end[2])
    out = prm.mu20 * prm.Sn * math.sqrt(2 * prm.g * h_end[1])
    assert out + leak == pytest.approx(q.sum(), rel=1e-6)
    assert leak > 0.05 * q.sum()


def test_pump_stuck_holds_the_flow(plant):
    u = _inputs(plant, N, seed=12)
    k0 = int(ONSET * FS)
    fault = Fault(kind="actuator", target="pump1", mode="stuck", onset=ONSET, duration=200.0)
    t = np.arange(N) / FS
    applied = plant.applied_flows(t, u, [fault])
    frozen = u.copy()
    frozen[k0 : k0 + 200, 0] = u[k0, 0]
    np.testing.assert_array_equal(applied, frozen)
    assert np.ptp(u[k0 : k0 + 200, 0]) > 0  # the command moved meanwhile
    faulty = _run(plant, u, [fault])
    np.testing.assert_array_equal(faulty.x, _run(plant, frozen).x)
    np.testing.assert_array_equal(faulty.u, u)  # the record keeps the command

    at = Fault(kind="actuator", target="pump2", mode="stuck", magnitude=0.05, onset=ONSET)
    applied = plant.applied_flows(t, u, [at])
    np.testing.assert_array_equal(applied[k0:, 1], 0.05 * plant.params.q_max)
    np.testing.assert_array_equal(applied[:k0], u[:k0])


def test_applied_flow_clipped_and_faults_compose(plant):
    qm = plant.params.q_max
    t = np.arange(10) / FS
    u = np.full((10, 2), 0.9 * qm)
    faults = [
        Fault(kind="actuator", target="pump1", mode="bias", magnitude=0.5, onset=2.0),
        Fault(
            kind="actuator",
            target="pump2",
            mode="loss",
            magnitude=0.5,
            onset=4.0,
            profile="incipient",
            ramp_time=4.0,
        ),
        Fault(kind="actuator", target="pump2", mode="bias", magnitude=-1.0, onset=9.0),
    ]
    applied = plant.applied_flows(t, u, faults)
    np.testing.assert_allclose(applied[:2, 0], 0.9 * qm)
    np.testing.assert_allclose(applied[2:, 0], qm)  # clipped at q_max
    p = faults[1].activation(t)
    np.testing.assert_allclose(applied[:9, 1], 0.9 * qm * (1 - 0.5 * p[:9]))
    assert applied[9, 1] == 0.0  # clipped at 0


def test_intermittent_fault_only_while_active(plant):
    u = np.tile(np.array(plant.nominal_flows), (N, 1))
    fault = Fault(
        kind="mechanical",
        target="clog20",
        magnitude=0.5,
        onset=ONSET,
        profile="intermittent",
        period=100.0,
        duty=0.5,
    )
    healthy, faulty, k0 = _paired(plant, fault, u)
    diff = faulty[:, 1] - healthy[:, 1]
    assert np.all(np.diff(diff[k0 : k0 + 51]) > 0)  # on: tank 2 fills
    assert np.all(np.diff(diff[k0 + 51 : k0 + 100]) < 0)  # off: recovers


def test_other_faults_are_ignored(plant):
    u = _inputs(plant, 100)
    faults = [
        Fault(kind="sensor", target="h1", mode="bias", magnitude=0.5, onset=10.0),
        Fault(kind="software", target="h2", mode="dropout", onset=10.0),
        Fault(kind="mechanical", target="friction", magnitude=1.0, onset=10.0),
        Fault(kind="actuator", target="drive", mode="loss", magnitude=1.0, onset=10.0),
    ]
    np.testing.assert_array_equal(_run(plant, u, faults).x, _run(plant, u).x)


def test_overflow_is_clipped(plant):
    qm = plant.params.q_max
    u = np.tile([0.35 * qm, 0.35 * qm], (600, 1))
    u[1:] = qm
    run = _run(plant, u)
    assert run.meta["clipped_steps"] > 0
    assert run.x.max() == plant.params.h_max
    assert np.all(run.x >= 0.0)


# ------------------------------------------------------------------ error paths


def test_run_errors(plant):
    u = _inputs(plant, 50)
    t = np.arange(50) / FS
    rng = np.random.default_rng(0)
    kw = {"t": t, "fs": FS, "faults": (), "rng": rng, "oversample": 10}
    with pytest.raises(ParameterError, match="ThreeTank has no closed-loop mode"):
        plant.run(u=u, controller=object(), **kw)
    with pytest.raises(ShapeError, match=r"u must have shape \(50, 2\); found \(50, 3\)"):
        plant.run(u=np.zeros((50, 3)), **kw)
    with pytest.raises(ShapeError, match=r"u must have shape \(50, 2\); found \(49, 2\)"):
        plant.run(u=u[:49], **kw)
    bad = u.copy()
    bad[0] = 0.6 * plant.params.q_max
    with pytest.raises(ParameterError, match=r"u\[0\] gives no initial steady state.*overflow"):
        plant.run(u=bad, **kw)
    with pytest.raises(ParameterError, match="oversample must be >= 1; found 0"):
        plant.run(u=u, **{**kw, "oversample": 0})
    with pytest.raises(ParameterError, match="fs must be > 0"):
        plant.run(u=u, **{**kw, "fs": -1.0})
    with pytest.raises(TypeError, match=r"faults\[0\] must be a Fault"):
        plant.run(u=u, **{**kw, "faults": [{"kind": "actuator"}]})
