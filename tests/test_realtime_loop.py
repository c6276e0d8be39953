"""Per-sample diagnosis in the closed loop: directional residual, covering isolation, learned
streaming adapters, the loop's fallback on a failing diagnoser, and the onset windows."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from fdi.control import speed_controller
from fdi.control.estimators import StateEstimate
from fdi.data import onset_windows
from fdi.diagnosis import OracleDiagnoser, ProbaDiagnoser
from fdi.diagnosis.bank import ResidualBank, ResidualTest
from fdi.diagnosis.streaming import confirm_decisions
from fdi.diagnosis.virtual_sensor import VirtualSensorResidual
from fdi.exceptions import ParameterError, ShapeError
from fdi.isolation import SignatureMatrix, isolate_class, isolate_covering
from fdi.plants import DCMotor
from fdi.plants.augmented import augmented_motor_model
from fdi.reconfiguration import LoopScenario, calibrate_motor_diagnoser, simulate_closed_loop
from fdi.reconfiguration.policies import NoReconfiguration, default_policy
from fdi.reconfiguration.response import benchmark_scenario, response_metrics
from fdi.residuals import LuenbergerObserver

MOTOR = DCMotor()
FS = 2000.0

#: Rows uio, torque, supply, vs+, vs- (the signature of motor_diagnoser).
SIG = SignatureMatrix(
    np.array(
        [[1, 0, 0, 0, 1], [1, 1, 0, 1, 0], [1, 1, 0, 0, 1], [0, 1, 0, 0, 1], [1, 0, 1, 0, 1]]
    ).T,
    residuals=["uio", "torque", "supply", "vs+", "vs-"],
    faults=["actuator", "sensor_high", "sensor_low", "mechanical", "supply"],
    classes={"actuator": 1, "sensor_high": 2, "sensor_low": 2, "mechanical": 3, "supply": 4},
)


@pytest.mark.parametrize(
    ("pattern", "expected"),
    [
        ([0, 0, 0, 1, 0], 2),  # vs+ alone: only the high-reading sensor column covers it
        ([1, 0, 0, 0, 0], 1),  # uio alone: the actuator column needs the fewest more alarms
        ([1, 0, 0, 0, 1], 1),
        ([0, 0, 1, 0, 0], 4),
        ([0, 1, 0, 0, 1], 3),
        ([1, 1, 0, 0, 0], 2),  # the two sensor columns tie: one class
        ([0, 0, 0, 0, 0], 0),
        ([1, 1, 1, 1, 1], -1),  # no column covers it: the nearest columns tie across classes
    ],
)
def test_isolate_covering_takes_the_columns_that_contain_the_alarms(pattern, expected):
    assert isolate_covering(pattern, SIG) == expected


def test_covering_counts_a_fired_residual_where_the_nearest_column_ties():
    # A fault whose column has three residuals, one of which fired first: the nearest
    # column counts the two still quiet as mismatches and ties with the other fault.
    sig = SignatureMatrix(
        [[1, 0], [1, 0], [1, 0], [0, 1]], faults=["a", "b"], classes={"a": 1, "b": 3}
    )
    assert isolate_class([1, 0, 0, 0], sig) == -1
    assert isolate_covering([1, 0, 0, 0], sig) == 1


def test_isolate_covering_on_many_patterns_and_errors():
    A = np.array([[0, 0, 0, 1, 0], [1, 0, 0, 0, 0], [1, 1, 1, 1, 1]])
    np.testing.assert_array_equal(isolate_covering(A, SIG), [2, 1, -1])
    with pytest.raises(TypeError, match="signature must be a SignatureMatrix"):
        isolate_covering(A, [[1]])
    with pytest.raises(ShapeError, match="Incompatible dimensions of alarms"):
        isolate_covering([1, 0], SIG)


def _loop(fault_class: int, seed: int = 3, duration: float = 0.6, onset: float = 0.3):
    sc = benchmark_scenario(MOTOR, fault_class, seed, FS, 30.0, duration, onset)
    return simulate_closed_loop(
        MOTOR,
        speed_controller(MOTOR, FS),
        OracleDiagnoser(sc.faults, FS, sc.n),
        NoReconfiguration(),
        sc,
    )


def test_virtual_sensor_residual_streams_as_its_batch_and_points_by_fault():
    vs = VirtualSensorResidual(fs=FS, bandwidth_hz=50.0).fit(MOTOR)
    assert vs.form_.F.shape == (3, 3) and vs.L_.shape == (3, 1)
    # The observer is the current-only Luenberger observer of the load-augmented model.
    obs = LuenbergerObserver(fs=FS, bandwidth_hz=50.0, outputs=("current",)).fit(
        augmented_motor_model(MOTOR, FS)
    )
    np.testing.assert_allclose(vs.L_, obs.L_)
    k0 = 600
    means = {}
    for c in (1, 2, 3):
        res = _loop(c)
        U, Y = res.command[:, None], res.y[:, [0, 2]]
        R = vs.residuals(U, Y)[:, 0]
        vs.reset()
        Rs = np.array([vs.update(u, y)[0] for u, y in zip(U, Y, strict=True)])
        np.testing.assert_allclose(Rs, R, rtol=1e-10, atol=1e-9)
        sd = R[200:k0].std()
        means[c] = R[k0 : k0 + 10].mean() / sd
    assert means[2] > 2.0  # a speed reading biased high: positive at once
    assert means[1] < -2.0  # an actuator loss: the estimate runs above the true speed
    assert abs(means[3]) < 2.0  # a load step: inside the observer's model
    with pytest.raises(ParameterError, match="bandwidth_hz must be below fs / 2"):
        VirtualSensorResidual(fs=FS, bandwidth_hz=1500.0).fit(MOTOR)
    with pytest.raises(TypeError, match="plant must be a DC motor"):
        VirtualSensorResidual(fs=FS).fit(object())


@pytest.fixture(scope="module")
def bank():
    return calibrate_motor_diagnoser(MOTOR, FS, records=11)


def test_the_bank_isolates_a_speed_sensor_bias_first_as_a_sensor_fault(bank):
    assert [r for t in bank.tests for r in t.rows] == ["uio", "torque", "supply", "vs+", "vs-"]
    assert bank.isolation == "covering"
    sc = benchmark_scenario(MOTOR, 2, 7, FS, 30.0, 0.6, 0.3)
    res = simulate_closed_loop(MOTOR, speed_controller(MOTOR, FS), bank, NoReconfiguration(), sc)
    k0 = 600
    post = res.diagnosis[k0:]
    assert np.all(res.diagnosis[:k0] == 0)
    assert post[post != 0][0] == 2
    assert np.flatnonzero(post == 2)[0] <= 8  # within 4 ms
    assert bank.latched_[3] and not bank.latched_[4]  # vs+ fired, vs- did not


def test_bank_update_refuses_bad_samples_before_any_state_change(bank):
    bank.reset()
    y = np.array([1.0, 24.0, 300.0, 25.0])
    with pytest.raises(ShapeError, match=r"update needs u of 2 numbers .* found \(3,\)"):
        bank.update(np.zeros(3), y)
    with pytest.raises(ShapeError, match="update needs u of 2 numbers"):
        bank.update(np.zeros(2), y[:3])
    with pytest.raises(ParameterError, match="u must be finite"):
        bank.update(np.array([np.nan, 0.0]), y)
    assert bank.k_ == 0


def test_a_directional_test_needs_a_cusum_on_one_residual(bank):
    det = bank.tests[0].detector
    with pytest.raises(ParameterError, match="directional test 'x' needs a CUSUM"):
        ResidualTest("x", object(), None, (), ("voltage",), directional=True)
    with pytest.raises(TypeError, match="directional must be a bool"):
        ResidualTest("x", det, None, (), ("voltage",), directional=1)
    t = ResidualTest("vs", bank.tests[3].detector, bank.tests[3].generator, directional=True)
    assert t.rows == ("vs+", "vs-")
    with pytest.raises(ParameterError, match="isolation must be one of"):
        ResidualBank(
            [t],
            SignatureMatrix([[1], [0]], residuals=["vs+", "vs-"], classes={"f1": 2}),
            isolation="first",
        )


class _PrefixModel:
    """Probabilities from the mean of the first channel since the last reset (a prefix model)."""

    classes_ = np.array([0, 1])
    stream_memory = "prefix"

    def reset_stream(self):
        self.s, self.n = 0.0, 0
        return self

    def update(self, x):
        self.s += float(x[0])
        self.n += 1
        return self._proba(self.s / self.n)

    @staticmethod
    def _proba(m):
        p = 1.0 / (1.0 + np.exp(-(m - 5.0)))
        return np.array([1.0 - p, p])

    def predict_proba(self, X):
        return np.array([self._proba(w[:, 0].mean()) for w in X])


def test_staggered_streams_decide_on_the_last_window_of_a_prefix_model():
    model = _PrefixModel()
    d = ProbaDiagnoser(model, channels=("current",), restart_every=20, streams=4, min_proba=0.0)
    assert d.min_window == 16
    rng = np.random.default_rng(0)
    xs = rng.normal(4.0, 2.0, 200)
    xs[120:] += 3.0
    checked = 0
    for k, x in enumerate(xs):
        d.update([0.0, 0.0], [x, 0.0, 0.0, 0.0])
        if k < 15:
            assert d.proba_ is None and d.fault_class_ == 0  # window still too short
            continue
        m = d.window_length()
        assert 16 <= m <= 20
        np.testing.assert_allclose(
            d.proba_, model.predict_proba(xs[None, k - m + 1 : k + 1, None])[0]
        )
        checked += 1
    assert checked == 185
    with pytest.raises(ParameterError, match=r"streams must lie in 1\.\.restart_every"):
        ProbaDiagnoser(model, channels=("current",), restart_every=4, streams=5)
    with pytest.raises(ParameterError, match=r"streams must lie in 1\.\.restart_every"):
        ProbaDiagnoser(model, channels=("current",), streams=2)
    with pytest.raises(ParameterError, match="below must be one of"):
        ProbaDiagnoser(model, channels=("current",), below="zero")
    with pytest.raises(ShapeError, match="update needs u of 2 values"):
        d.update([0.0], [1.0, 0.0, 0.0, 0.0])


def test_confirmation_replay_equals_the_streaming_reports():
    model = _PrefixModel()
    xs = np.r_[np.full(60, 4.0), np.full(5, 9.0), np.full(20, 4.0), np.full(80, 12.0)]
    for confirm, below, p in ((1, "unknown", 0.0), (4, "healthy", 0.9), (8, "unknown", 0.95)):
        d = ProbaDiagnoser(
            copy.deepcopy(model),
            channels=("current",),
            confirm=confirm,
            min_proba=p,
            below=below,
        )
        out, P = [], []
        for x in xs:
            out.append(d.update([0.0, 0.0], [x, 0.0, 0.0, 0.0]))
            P.append(d.proba_)
        replay = confirm_decisions(
            np.array(P), model.classes_, confirm=confirm, min_proba=p, below=below
        )
        np.testing.assert_array_equal(replay, out)
    with pytest.raises(ShapeError, match=r"proba must have shape \(n_samples, 2\)"):
        confirm_decisions(np.zeros((3, 3)), [0, 1], confirm=1)
    with pytest.raises(ParameterError, match="confirm must be an int >= 1"):
        confirm_decisions(np.zeros((3, 2)), [0, 1], confirm=0)


def test_the_loop_falls_back_to_the_nominal_law_when_the_diagnoser_fails():
    sc = benchmark_scenario(MOTOR, 1, 0, FS, 30.0, 0.3, 0.1)

    class Fails:
        def __init__(self, what):
            self.what = what

        def reset(self):
            self.k = 0

        def update(self, u, y):
            self.k += 1
            if self.k > 260:
                if self.what == "raise":
                    raise RuntimeError("model file corrupt")
                return float("nan")
            return 1 if self.k > 220 else 0

    for what, text in (("raise", "raised RuntimeError: model file corrupt"), ("nan", "nan")):
        res = simulate_closed_loop(
            MOTOR, speed_controller(MOTOR, FS), Fails(what), default_policy(), sc
        )
        fail = res.events_of("diagnoser_failure")
        assert len(fail) == 1 and fail[0].sample == 260 and text in fail[0].detail
        rec = res.events_of("reconfiguration")
        assert rec[-1].sample == 261 and "nominal law (diagnoser failed)" in rec[-1].detail
        assert res.meta["diagnoser_failure"]["sample"] == 260
        assert np.all(res.diagnosis[260:] == 0)
        assert response_metrics(res, 0.1)["diagnoser_failed"] == 1.0
        assert np.all(np.isfinite(res.speed))


def test_onset_windows_end_just_after_the_onset():
    res = _loop(2, duration=0.4, onset=0.2)
    rec = res.to_record()
    w = onset_windows(rec, length=100, delays=[0, 5, 500])
    assert w.X.shape == (2, 100, 6)  # the window ending 500 samples late runs off the record
    np.testing.assert_array_equal(w.start + 99, [400, 405])
    np.testing.assert_array_equal(w.y, [2, 2])
    np.testing.assert_array_equal(w.X[1, -1, :4], rec.y[405, :4])
    healthy = _loop(0, duration=0.4, onset=0.2).to_record()
    assert onset_windows(healthy, length=100, delays=[5]).X.shape[0] == 0
    with pytest.raises(ParameterError, match="delays must be a sequence of ints >= 0"):
        onset_windows(rec, length=100, delays=[-1])
    with pytest.raises(ParameterError, match="length must be an int in"):
        onset_windows(rec, length=0, delays=[1])


def test_state_estimate_steps_equal_the_matrix_form():
    obs = LuenbergerObserver(fs=FS, bandwidth_hz=50.0, outputs=("current", "speed")).fit(
        augmented_motor_model(MOTOR, FS)
    )
    est = StateEstimate(obs).reset([1.0, 300.0, 0.01])
    x = np.array([1.0, 300.0, 0.01])
    rng = np.random.default_rng(1)
    for _ in range(50):
        y = np.array([1.0, 300.0]) + rng.normal(0, [0.01, 1.0])
        v = 12.0 + rng.normal()
        x = x + est.M @ (y - est.C @ x)
        np.testing.assert_allclose(est.correct(y), x, rtol=1e-12)
        x = est.A @ x + est.B @ [v]
        est.predict_values([v])
        np.testing.assert_allclose(est.x_, x, rtol=1e-12)
    before = est.x_
    est.correct_values([np.nan, 300.0])  # a lost reading: no measurement update
    np.testing.assert_array_equal(est.x_, before)
    assert np.all(np.isnan(est.residual_))
    with pytest.raises(ParameterError, match="u must be finite"):
        est.predict_values([np.inf])
    np.testing.assert_array_equal(est.x_, before)
    with pytest.raises(ShapeError, match=r"Incompatible dimensions of u; expected \(1,\)"):
        est.predict([1.0, 2.0])


def test_loop_scenario_runs_with_a_healthy_learned_stand_in():
    sc = LoopScenario(duration=0.2, fs=FS, setpoint=200.0, load=0.01, seed=0)
    res = simulate_closed_loop(
        MOTOR,
        speed_controller(MOTOR, FS),
        ProbaDiagnoser(_PrefixModel(), channels=("current",), restart_every=40, streams=2),
        NoReconfiguration(),
        sc,
    )
    assert res.meta["diagnoser_failure"] is None and np.all(res.diagnosis == 0)
    assert res.compute_ns.shape == (sc.n, 3)


def test_a_learned_diagnoser_with_a_stream_decides_every_sample():
    from fdi.bench.closed_loop import (
        CLEAR_AFTER,
        CONFIRM_CANDIDATES,
        MIN_PROBA_CANDIDATES,
        _report_measures,
        _stream_reports,
        closed_loop_records,
        learned_diagnoser,
    )

    kw = {"classes": (0, 5), "duration": 0.6, "onset_range": (0.2, 0.3)}
    recs = (
        closed_loop_records(MOTOR, FS, seeds=(5000, 5001), **kw),
        closed_loop_records(MOTOR, FS, seeds=(5100,), **kw),
    )
    common = {"seeds": (5000, 5001), "heldout_seeds": (5100,), "records": recs, **kw}
    d, info = learned_diagnoser("knn", MOTOR, FS, params={"n_neighbors": 3}, **common)
    assert isinstance(d, ProbaDiagnoser)
    assert info["decide"] == "sample" and info["hop"] == 1
    assert d.restart_every is None and d.streams == 1  # a ring buffer: never restarted
    assert d.clear_after == CLEAR_AFTER and d.below == "healthy"
    assert info["confirm"] in CONFIRM_CANDIDATES and info["min_proba"] in MIN_PROBA_CANDIDATES
    cal = info["reporting_calibration"]
    assert len(next(v for k, v in cal.items() if k.startswith("grid"))) == len(
        CONFIRM_CANDIDATES
    ) * len(MIN_PROBA_CANDIDATES)
    # The chosen rule reports nothing before the held-out onsets (if any rule manages it).
    assert info["heldout_false_report_rate"] == 0.0 or cal["false_records"] > 0
    # The held-out measures, replayed from the recorded probabilities, are those of
    # streaming the diagnoser itself through the held-out records.
    _, bad, total, lags = _report_measures(_stream_reports(d, recs[1]))
    assert info["heldout_false_report_rate"] == bad / total
    assert info["heldout_isolation_delay_s"] == {
        c: float(np.median(v)) / FS for c, v in sorted(lags.items())
    }
    # The onset windows: two more training windows per faulty record than the plain cut.
    plain = learned_diagnoser(
        "knn", MOTOR, FS, params={"n_neighbors": 3}, onset_delays=None, decide="window", **common
    )[1]
    assert info["train_windows"] > plain["train_windows"]
    with pytest.raises(ParameterError, match="decide must be one of"):
        learned_diagnoser("knn", MOTOR, FS, decide="hop", **common)
