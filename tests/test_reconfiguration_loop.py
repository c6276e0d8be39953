"""The closed loop (simulate_closed_loop, LoopScenario), loop diagnosers and response_metrics."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from fdi.control import speed_controller
from fdi.data.record import Record
from fdi.decision import CUSUM
from fdi.diagnosis import (
    CHANNELS,
    IntegrityCheck,
    OracleDiagnoser,
    ProbaDiagnoser,
    ResidualBank,
    ResidualTest,
    ScriptedDiagnoser,
    SelectSignals,
    motor_diagnoser,
)
from fdi.diagnosis.online import OnlineDiagnoser
from fdi.diagnosis.window import PAPER_CHANNELS
from fdi.exceptions import FaultSpecError, ParameterError, ShapeError
from fdi.faults import Fault
from fdi.isolation import SignatureMatrix
from fdi.plants import DCMotor
from fdi.reconfiguration import (
    ClosedLoopResult,
    Event,
    LoopScenario,
    NoReconfiguration,
    default_policy,
    response_metrics,
    simulate_closed_loop,
)
from fdi.residuals import LuenbergerObserver
from fdi.simulate import simulate

FS = 2000.0
MOTOR = DCMotor()
P = MOTOR.params
W0 = 0.5 * P.w_rated
LOAD = 0.2 * P.T_rated


def _scenario(faults=(), seed=2, duration=0.4, **kw):
    return LoopScenario(
        duration=duration, fs=FS, setpoint=W0, load=LOAD, faults=faults, seed=seed, **kw
    )


@pytest.mark.parametrize(
    "fault",
    [
        None,
        Fault(kind="sensor", target="speed", mode="bias", magnitude=0.05, onset=0.2),
        Fault(kind="software", target="speed", mode="dropout", magnitude=0.3, onset=0.2),
        Fault(kind="actuator", target="drive", mode="loss", magnitude=0.3, onset=0.2),
    ],
)
def test_loop_without_reconfiguration_reproduces_simulate(fault):
    faults = () if fault is None else (fault,)
    sc = _scenario(faults)
    res = simulate_closed_loop(
        MOTOR,
        speed_controller(MOTOR, FS),
        OracleDiagnoser(faults, FS, sc.n),
        NoReconfiguration(),
        sc,
    )
    rec = simulate(
        MOTOR,
        duration=sc.duration,
        fs=FS,
        snr_db=30.0,
        controller=speed_controller(MOTOR, FS),
        setpoint=W0,
        load=LOAD,
        faults=list(faults),
        seed=sc.seed,
    )
    np.testing.assert_array_equal(res.command, rec.u[:, 0])
    np.testing.assert_array_equal(res.speed, rec.x[:, 1])
    cols = [rec.channels.index(c) for c in CHANNELS]
    np.testing.assert_allclose(res.y[:, :3], rec.y[:, cols[:3]], rtol=0, atol=0)
    np.testing.assert_allclose(res.y[:, 3], rec.y[:, cols[3]], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(res.labels, rec.labels)
    np.testing.assert_allclose(res.meta["noise_std"], np.array(rec.meta["noise_std"])[cols])


def test_paired_runs_share_everything_before_the_onset_and_the_record_round_trips():
    f = Fault(kind="sensor", target="speed", mode="bias", magnitude=0.05, onset=0.2)
    sc = _scenario((f,))
    sigma = sc.noise_std(MOTOR)
    faulty = simulate_closed_loop(
        MOTOR,
        speed_controller(MOTOR, FS),
        OracleDiagnoser(sc.faults, FS, sc.n),
        default_policy(),
        sc,
        noise_std=sigma,
    )
    healthy = simulate_closed_loop(
        MOTOR,
        speed_controller(MOTOR, FS),
        OracleDiagnoser((), FS, sc.n),
        default_policy(),
        sc.without_faults(),
        noise_std=sigma,
    )
    k0 = round(0.2 * FS)
    np.testing.assert_array_equal(faulty.y[:k0], healthy.y[:k0])
    assert not np.array_equal(faulty.y[k0:], healthy.y[k0:])
    kinds = [e.kind for e in faulty.events]
    assert kinds == ["fault", "diagnosis", "reconfiguration"]
    assert faulty.events_of("reconfiguration")[0].sample == k0 + 1
    rec = faulty.to_record()
    assert isinstance(rec, Record)
    assert rec.channels == CHANNELS and rec.inputs == ("voltage", "load")
    json.dumps(rec.meta)  # JSON-serialisable
    assert rec.multilabels is not None and rec.multilabels[k0, 2] and rec.multilabels[0, 0]
    assert faulty.compute_ns.shape == (sc.n, 3) and np.all(faulty.compute_ns >= 0)


def test_scenario_validation():
    with pytest.raises(ParameterError, match="duration must be > 0"):
        LoopScenario(duration=0.0)
    with pytest.raises(ParameterError, match="at least 2 samples"):
        LoopScenario(duration=1e-4, fs=FS)
    with pytest.raises(TypeError, match="faults must be a sequence of Fault"):
        LoopScenario(duration=1.0, faults=("x",))
    with pytest.raises(FaultSpecError, match="fault onset must lie inside the run"):
        LoopScenario(
            duration=1.0,
            faults=(Fault(kind="mechanical", target="load", magnitude=0.1, onset=2.0),),
        )
    with pytest.raises(ParameterError, match="seed must be a non-negative int"):
        LoopScenario(duration=1.0, seed=-1)
    with pytest.raises(ParameterError, match="oversample must be an int"):
        LoopScenario(duration=1.0, oversample=20)
    with pytest.raises(ParameterError, match="snr_db must be finite"):
        LoopScenario(duration=1.0, snr_db=math.inf)
    sc = LoopScenario(
        duration=1.0, faults=Fault(kind="mechanical", target="load", magnitude=0.1, onset=0.5)
    )
    assert sc.n == 2000 and sc.onset == 0.5 and sc.without_faults().faults == ()
    np.testing.assert_array_equal(LoopScenario(duration=0.1, snr_db=None).noise_std(MOTOR), 0.0)


def test_simulate_closed_loop_errors():
    sc = _scenario(duration=0.01)
    pid = speed_controller(MOTOR, FS)
    diag = OracleDiagnoser((), FS, sc.n)
    with pytest.raises(TypeError, match="plant must be a DCMotor"):
        simulate_closed_loop(object(), pid, diag, NoReconfiguration(), sc)
    with pytest.raises(TypeError, match="scenario must be a LoopScenario"):
        simulate_closed_loop(MOTOR, pid, diag, NoReconfiguration(), {"duration": 1.0})
    with pytest.raises(TypeError, match="diagnoser must have reset"):
        simulate_closed_loop(MOTOR, pid, object(), NoReconfiguration(), sc)
    with pytest.raises(TypeError, match="policy must have reconfigure"):
        simulate_closed_loop(MOTOR, pid, diag, object(), sc)
    with pytest.raises(TypeError, match="controller must have reset"):
        simulate_closed_loop(MOTOR, object(), diag, NoReconfiguration(), sc)
    vib = _scenario(
        (Fault(kind="sensor", target="vibration", mode="bias", magnitude=0.1, onset=0.0),),
        duration=0.01,
    )
    with pytest.raises(FaultSpecError, match="closed-loop runs measure"):
        simulate_closed_loop(MOTOR, pid, diag, NoReconfiguration(), vib)
    tank = _scenario(
        (Fault(kind="actuator", target="pump1", mode="loss", magnitude=0.1, onset=0.0),),
        duration=0.01,
    )
    with pytest.raises(
        FaultSpecError, match="does not support fault kind 'actuator' on target 'pump1'"
    ):
        simulate_closed_loop(MOTOR, pid, diag, NoReconfiguration(), tank)
    with pytest.raises(ShapeError, match="noise_std must hold 5 finite values"):
        simulate_closed_loop(MOTOR, pid, diag, NoReconfiguration(), sc, noise_std=[1.0])


# ---------------------------------------------------------------- diagnosers
def test_oracle_and_scripted_diagnosers():
    f1 = Fault(kind="mechanical", target="load", magnitude=0.1, onset=0.005)
    f2 = Fault(
        kind="actuator", target="drive", mode="loss", magnitude=0.1, onset=0.002, duration=0.002
    )
    o = OracleDiagnoser([f1, f2], 1000.0, 10)
    out = [o.update(None, None) for _ in range(10)]
    assert out == [0, 0, 1, 1, 0, 3, 3, 3, 3, 3]
    assert o.onset_ == 2
    s = ScriptedDiagnoser([(0.003, 2), (0.006, 0)], 1000.0)
    assert [s.update(None, None) for _ in range(8)] == [0, 0, 0, 2, 2, 2, 0, 0]
    assert s.onset_ == 3
    with pytest.raises(ParameterError, match="schedule classes must lie in"):
        ScriptedDiagnoser([(0.1, 9)], 1000.0)
    with pytest.raises(TypeError, match="schedule classes must be ints"):
        ScriptedDiagnoser([(0.1, 1.5)], 1000.0)
    with pytest.raises(ParameterError, match="schedule entries must be"):
        ScriptedDiagnoser([(0.1,)], 1000.0)
    with pytest.raises(ParameterError, match="n must be an int >= 1"):
        OracleDiagnoser((), 1000.0, 0)
    with pytest.raises(TypeError, match="faults must be Fault objects"):
        OracleDiagnoser(["x"], 1000.0, 5)


class _Model:
    """A learned-model stand-in: records the samples, says 'sensor' once speed is high."""

    classes_ = np.array([0, 1, 2])

    def __init__(self):
        self.seen = []
        self.resets = 0

    def reset_stream(self):
        self.resets += 1

    def update(self, x):
        self.seen.append(np.array(x))
        return np.array([0.1, 0.1, 0.8]) if x[2] > 100.0 else np.array([0.8, 0.1, 0.1])


def test_proba_diagnoser_maps_the_loop_signals_onto_the_model_channels():
    model = _Model()
    d = ProbaDiagnoser(model)
    assert model.resets == 1
    u = np.array([12.0, 300.0])  # voltage_cmd, setpoint
    y = np.array([1.0, 24.0, 50.0, 30.0])  # current, voltage, speed, temperature
    assert d.update(u, y) == 0
    assert d.update(u, np.array([1.0, 24.0, 350.0, 30.0])) == 2
    assert d.onset_ == 1
    x = model.seen[0]
    assert list(PAPER_CHANNELS) == [
        "current",
        "voltage",
        "speed",
        "temperature",
        "vibration",
        "voltage_cmd",
        "setpoint",
    ]
    np.testing.assert_array_equal(x[[0, 1, 2, 3, 5, 6]], [1.0, 24.0, 50.0, 30.0, 12.0, 300.0])
    assert np.isnan(x[4])  # no vibration in closed loop
    assert ProbaDiagnoser(_Model(), min_proba=0.9).update(u, y) == -1
    with pytest.raises(TypeError, match="model must have update"):
        ProbaDiagnoser(object())
    with pytest.raises(TypeError, match="channels must be a sequence of names"):
        ProbaDiagnoser(model, channels="speed")
    with pytest.raises(ParameterError, match="classes is None and the model has no classes_"):
        ProbaDiagnoser(type("M", (), {"update": lambda self, x: x})())
    with pytest.raises(ParameterError, match="min_proba must lie in"):
        ProbaDiagnoser(model, min_proba=2.0)
    bad = _Model()
    bad.classes_ = np.array([0, 1])
    with pytest.raises(ShapeError, match=r"model\.update must return 2 probabilities"):
        ProbaDiagnoser(bad).update(u, y)


def test_select_signals_runs_an_online_diagnoser_on_its_own_signals():
    rec = simulate(
        MOTOR,
        duration=1.0,
        fs=FS,
        snr_db=30.0,
        controller=speed_controller(MOTOR, FS),
        setpoint=W0,
        load=LOAD,
        seed=9,
    )
    gen = LuenbergerObserver(
        fs=FS, bandwidth_hz=50.0, inputs=("voltage", "load"), outputs=("current", "speed")
    ).fit(MOTOR)
    R = gen.residuals(rec.u, rec.y[:, [0, 2]])
    det = CUSUM(false_alarm_rate=1e-2).fit(R[100:])
    online = OnlineDiagnoser([gen], [det], fused=False)  # no JIT compile in the test
    ref = [online.update(u, y) for u, y in zip(rec.u, rec.y[:, [0, 2]], strict=True)]
    online.reset()
    sel = SelectSignals(online, inputs=("voltage_cmd", "setpoint"), channels=("current", "speed"))
    # The loop's u is (voltage_cmd, setpoint): here the setpoint column carries the load.
    U = np.column_stack([rec.u[:, 0], rec.u[:, 1]])
    Y = np.column_stack([rec.y[:, 0], rec.y[:, 1], rec.y[:, 2], rec.y[:, 3]])
    got = [sel.update(u, y) for u, y in zip(U, Y, strict=True)]
    assert got == ref
    with pytest.raises(ParameterError, match="Unknown channel 'torque'"):
        SelectSignals(online, channels=("torque",))
    with pytest.raises(TypeError, match="diagnoser must have reset"):
        SelectSignals(object())


def test_integrity_check_flags_frozen_and_lost_readings():
    chk = IntegrityCheck(("speed",), repeats=3)
    rng = np.random.default_rng(0)
    ys = [np.array([1.0, 24.0, 300.0 + rng.normal(), 25.0]) for _ in range(5)]
    assert [chk.update(None, y) for y in ys] == [0] * 5
    frozen = ys[-1]
    assert [chk.update(None, frozen) for _ in range(4)] == [0, 0, 5, 5]
    assert chk.onset_ == 5
    chk.reset()
    lost = np.array([1.0, 24.0, np.nan, 25.0])
    assert [chk.update(None, lost) for _ in range(3)] == [0, 0, 5]
    with pytest.raises(ParameterError, match="repeats must be an int >= 1"):
        IntegrityCheck(repeats=0)
    with pytest.raises(ParameterError, match="Unknown channel 'vibration'"):
        IntegrityCheck(("vibration",))


def test_residual_bank_and_motor_diagnoser_errors():
    det = CUSUM(false_alarm_rate=1e-2).fit(np.random.default_rng(0).normal(24.0, 1.0, (2000, 1)))
    test = ResidualTest("supply", det, None, (), ("voltage",))
    sig = SignatureMatrix([[1]], residuals=["supply"], faults=["sag"], classes={"sag": 4})
    with pytest.raises(TypeError, match="tests must be a non-empty sequence"):
        ResidualBank([], sig)
    with pytest.raises(TypeError, match="signature must be a SignatureMatrix"):
        ResidualBank([test], [[1]])
    other = SignatureMatrix([[1]], residuals=["uio"], faults=["sag"], classes={"sag": 4})
    with pytest.raises(ParameterError, match="signature rows must be the tests in order"):
        ResidualBank([test], other)
    with pytest.raises(ParameterError, match="signature needs classes"):
        ResidualBank([test], SignatureMatrix([[1]], residuals=["supply"]))
    with pytest.raises(ParameterError, match="confirm must be an int >= 1"):
        ResidualBank([test], sig, confirm=0)
    bank = ResidualBank([test], sig, warmup=0)
    y = np.array([1.0, 24.0, 300.0, 25.0])
    assert bank.update(np.zeros(2), y) == 0  # quiet at start
    assert bank.update(np.zeros(2), np.array([1.0, 50.0, 300.0, 25.0])) == 4
    rec = simulate(MOTOR, duration=0.05, fs=FS, snr_db=30.0, seed=0)
    with pytest.raises(ParameterError, match="healthy must hold at least one"):
        motor_diagnoser(MOTOR, FS, [])
    with pytest.raises(ParameterError, match="healthy records must be longer than"):
        motor_diagnoser(MOTOR, FS, [rec])
    short = dataclasses.replace(rec, channels=("a", "b", "c", "d", "e"))
    with pytest.raises(ParameterError, match="healthy records need channel 'current'"):
        motor_diagnoser(MOTOR, FS, [short])


# ------------------------------------------------------------ response metrics
def _synthetic(base: ClosedLoopResult, k0: int) -> ClosedLoopResult:
    n = base.t.size
    ref = np.full(n, 100.0)
    speed = ref.copy()
    speed[k0 : k0 + 10] = 97.0  # 3 rad/s below for 10 samples: outside the 2 % band
    speed[k0 + 10 : k0 + 20] = 99.0  # inside the band
    diag = np.zeros(n, dtype=np.int64)
    diag[k0 + 4 :] = 1
    diag[k0 + 6 :] = 2
    labels = np.zeros(n, dtype=np.int64)
    labels[k0:] = 2
    events = [
        Event(base.t[k0 - 50], k0 - 50, "reconfiguration", "false alarm"),
        Event(base.t[k0 + 7], k0 + 7, "reconfiguration", "virtual sensor"),
    ]
    ns = np.zeros((n, 3), dtype=np.int64)
    ns[:, 0], ns[:, 1], ns[:, 2] = 10_000, 20_000, 30_000
    ns[-1] = (1_000_000, 1_000_000, 1_000_000)
    return dataclasses.replace(
        base,
        reference=ref,
        speed=speed,
        diagnosis=diag,
        labels=labels,
        events=events,
        compute_ns=ns,
    )


def test_response_metrics_on_a_constructed_response():
    sc = _scenario(duration=0.1)
    base = simulate_closed_loop(
        MOTOR, speed_controller(MOTOR, FS), OracleDiagnoser((), FS, sc.n), NoReconfiguration(), sc
    )
    k0 = 100
    res = _synthetic(base, k0)
    m = response_metrics(res, k0 / FS)
    h = 1.0 / FS
    assert m["iae"] == pytest.approx((10 * 3.0 + 10 * 1.0) * h)
    assert m["ise"] == pytest.approx((10 * 9.0 + 10 * 1.0) * h)
    assert m["peak_deviation"] == pytest.approx(3.0)
    assert m["recovery_time"] == pytest.approx(10 * h)
    assert m["detection_delay"] == pytest.approx(4 * h)
    assert m["isolation_delay"] == pytest.approx(6 * h)
    assert m["reconfiguration_delay"] == pytest.approx(7 * h) == m["t_resp_plant"]
    assert m["reconfigurations_before_onset"] == 1.0
    assert m["compute_median_us"] == pytest.approx(60.0)
    assert m["compute_proc_median_us"] == pytest.approx(10.0)
    assert m["compute_over_1khz"] == pytest.approx(1.0 / sc.n)
    healthy = dataclasses.replace(res, speed=res.reference - 0.5)
    m2 = response_metrics(res, k0 / FS, healthy=healthy)
    assert m2["iae_healthy"] == pytest.approx(0.5 * (sc.n - k0) * h)
    assert m2["iae_excess"] == pytest.approx(m["iae"] - m2["iae_healthy"])
    never = dataclasses.replace(
        res, speed=res.reference - 5.0, diagnosis=np.zeros(sc.n, dtype=np.int64), events=[]
    )
    m3 = response_metrics(never, k0 / FS)
    assert m3["recovery_time"] == math.inf and m3["detection_delay"] == math.inf
    assert m3["isolation_delay"] == math.inf and m3["reconfiguration_delay"] == math.inf
    clean = dataclasses.replace(
        res, speed=res.reference.copy(), labels=np.zeros(sc.n, dtype=np.int64)
    )
    m4 = response_metrics(clean, k0 / FS)
    assert m4["recovery_time"] == 0.0 and math.isnan(m4["isolation_delay"])


def test_response_metrics_errors():
    sc = _scenario(duration=0.02)
    res = simulate_closed_loop(
        MOTOR, speed_controller(MOTOR, FS), OracleDiagnoser((), FS, sc.n), NoReconfiguration(), sc
    )
    with pytest.raises(ParameterError, match="onset is required for a run without faults"):
        response_metrics(res)
    with pytest.raises(ParameterError, match="onset must lie in"):
        response_metrics(res, 5.0)
    with pytest.raises(ParameterError, match="band must lie in"):
        response_metrics(res, 0.0, band=0.0)
    with pytest.raises(TypeError, match="result must be a ClosedLoopResult"):
        response_metrics(object(), 0.0)
