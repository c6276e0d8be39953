"""One conformance test over every public generator, detector, diagnoser and estimator.

The contract (:mod:`fdi.protocols`, scikit-learn's estimator rules):

* the defaults construct (``Cls()``), and ``get_params`` names exactly the
  constructor's parameters;
* ``clone`` round-trips the parameters and drops the fitted state; the
  clone, fitted again, gives the same numbers;
* ``fit`` returns ``self``;
* streaming (``reset`` then ``update`` per sample) equals the batch method;
* the missing-sample rule: a NaN measurement (or residual) is a lost sample,
  held over by every path alike, never an error; a non-finite known input
  raises :class:`~fdi.exceptions.ParameterError`.

The coverage tests at the end fail when a package face gains a public
generator, detector or streaming diagnoser that is not listed here.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from sklearn.base import BaseEstimator, clone

import fdi.datadriven
import fdi.decision
import fdi.diagnosis
import fdi.residuals
from fdi.control import speed_controller
from fdi.data.record import Record
from fdi.datadriven import PCASPE, PCAT2, PCAWindowDetector
from fdi.decision import (
    CUSUM,
    GLR,
    AdaptiveThreshold,
    ChiSquareTest,
    Confirmed,
    Detector,
    ThresholdDetector,
)
from fdi.diagnosis import (
    CHANNELS,
    INPUTS,
    IntegrityCheck,
    ModelBasedDiagnoser,
    OnlineDiagnoser,
    OracleDiagnoser,
    ProbaDiagnoser,
    ResidualBank,
    RuleBasedDiagnoser,
    ScriptedDiagnoser,
    SelectSignals,
    WindowDiagnoser,
    motor_diagnoser,
)
from fdi.exceptions import ParameterError
from fdi.faults import Fault
from fdi.plants import DCMotor, ThreeTank
from fdi.protocols import StreamingDetector, StreamingDiagnoser, StreamingGenerator
from fdi.reconfiguration import LoopScenario, NoReconfiguration, simulate_closed_loop
from fdi.residuals import (
    DedicatedObserverScheme,
    ExtendedKalmanResidual,
    GeneralizedObserverScheme,
    KalmanResidual,
    LinearResidualGenerator,
    LuenbergerObserver,
    ParitySpace,
    ResidualGenerator,
    UnknownInputEstimator,
    UnknownInputObserver,
    record_signals,
)
from fdi.simulate import simulate

FS_MOTOR = 2000.0
FS_TANK = 1.0
MOTOR = DCMotor()
TANK = ThreeTank()


@pytest.fixture(scope="module")
def records() -> dict[str, Record]:
    return {
        "motor": simulate(MOTOR, duration=0.2, fs=FS_MOTOR, snr_db=30.0, seed=0),
        "tank": simulate(TANK, duration=80.0, fs=FS_TANK, snr_db=30.0, seed=0),
    }


PLANTS = {"motor": (MOTOR, FS_MOTOR), "tank": (TANK, FS_TANK)}


def _init_params(cls: type) -> set[str]:
    sig = inspect.signature(cls.__init__)
    return {n for n, p in sig.parameters.items() if n != "self" and p.kind is not p.VAR_KEYWORD}


def _same_params(a: BaseEstimator, b: BaseEstimator) -> None:
    pa, pb = a.get_params(deep=False), b.get_params(deep=False)
    assert pa.keys() == pb.keys()
    for k, v in pa.items():
        w = pb[k]
        if isinstance(v, BaseEstimator):
            _same_params(v, w)
        else:
            np.testing.assert_equal(v, w, err_msg=k)


# =============================================================== residual generators
#: Every public residual generator, on the plant it is designed for (the EKF
#: is written for the three-tank system's nonlinear model).
GENERATORS: dict[type, str] = {
    LuenbergerObserver: "motor",
    KalmanResidual: "motor",
    ExtendedKalmanResidual: "tank",
    ParitySpace: "motor",
    UnknownInputObserver: "motor",
    UnknownInputEstimator: "motor",
    DedicatedObserverScheme: "motor",
    GeneralizedObserverScheme: "motor",
}
GEN_IDS = [c.__name__ for c in GENERATORS]


@pytest.fixture(scope="module", params=list(GENERATORS), ids=GEN_IDS)
def generator(request: pytest.FixtureRequest, records: dict[str, Record]) -> dict[str, Any]:
    cls = request.param
    plant, fs = PLANTS[GENERATORS[cls]]
    gen = cls(fs=fs)
    fitted = gen.fit(plant)
    U, Y = record_signals(records[GENERATORS[cls]], gen.model_)
    return {"cls": cls, "gen": gen, "fitted": fitted, "plant": plant, "U": U, "Y": Y}


def test_generator_defaults_construct(generator: dict[str, Any]) -> None:
    cls = generator["cls"]
    bare = cls()
    assert set(bare.get_params()) == _init_params(cls)


def test_generator_fit_returns_self_and_meets_the_protocol(generator: dict[str, Any]) -> None:
    assert generator["fitted"] is generator["gen"]
    assert isinstance(generator["gen"], StreamingGenerator)


def test_generator_clone_round_trip(generator: dict[str, Any]) -> None:
    gen, U, Y = generator["gen"], generator["U"], generator["Y"]
    twin = clone(gen)
    _same_params(twin, gen)
    assert not hasattr(twin, "model_")
    np.testing.assert_array_equal(
        twin.fit(generator["plant"]).residuals(U, Y), gen.residuals(U, Y)
    )


def test_generator_streaming_equals_batch_over_a_lost_sample(generator: dict[str, Any]) -> None:
    gen, U, Y = generator["gen"], generator["U"], generator["Y"].copy()
    k = Y.shape[0] // 3
    Y[k, 0] = np.nan
    batch = gen.residuals(U, Y)
    gen.reset()
    stream = np.array([gen.update(u, y) for u, y in zip(U, Y, strict=True)])
    np.testing.assert_allclose(stream, batch, rtol=1e-9, atol=1e-9)
    # the lost sample gives a NaN residual row and nothing else does
    assert np.isnan(batch[k]).all()
    assert np.isfinite(np.delete(batch, k, axis=0)).all()


def test_generator_refuses_a_nonfinite_known_input(generator: dict[str, Any]) -> None:
    gen, U, Y = generator["gen"], generator["U"].copy(), generator["Y"]
    gen.reset()
    bad = U[0].copy()
    bad[0] = np.inf
    with pytest.raises(ParameterError, match=r"u must be finite \(the known inputs\)"):
        gen.update(bad, Y[0])
    U[3, 0] = np.nan
    with pytest.raises(ParameterError, match=r"\bU\b"):
        gen.residuals(U, Y)


# ========================================================================= detectors
def _confirmed() -> Confirmed:
    return Confirmed(CUSUM())


#: Every public detector, built with its defaults (``Confirmed`` wraps one).
DETECTORS: dict[type, Callable[[], Detector]] = {
    ThresholdDetector: ThresholdDetector,
    CUSUM: CUSUM,
    GLR: GLR,
    ChiSquareTest: ChiSquareTest,
    AdaptiveThreshold: AdaptiveThreshold,
    Confirmed: _confirmed,
    PCAT2: PCAT2,
    PCASPE: PCASPE,
}
DET_IDS = [c.__name__ for c in DETECTORS]


@pytest.fixture(scope="module")
def residual_data() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(20261222)
    healthy = rng.standard_normal((12_000, 2))
    test = rng.standard_normal((600, 2))
    test[400:, 0] += 2.0
    test[150, 1] = np.nan
    return healthy, test


@pytest.fixture(scope="module", params=list(DETECTORS), ids=DET_IDS)
def detector(
    request: pytest.FixtureRequest, residual_data: tuple[np.ndarray, np.ndarray]
) -> dict[str, Any]:
    det = DETECTORS[request.param]()
    fitted = det.fit(residual_data[0])
    return {"cls": request.param, "det": det, "fitted": fitted}


def test_detector_defaults_construct(detector: dict[str, Any]) -> None:
    cls = detector["cls"]
    bare = cls(CUSUM()) if cls is Confirmed else cls()
    assert set(bare.get_params(deep=False)) == _init_params(cls)


def test_detector_fit_returns_self_and_meets_the_protocol(detector: dict[str, Any]) -> None:
    assert detector["fitted"] is detector["det"]
    assert isinstance(detector["det"], StreamingDetector)


def test_detector_clone_round_trip(
    detector: dict[str, Any], residual_data: tuple[np.ndarray, np.ndarray]
) -> None:
    det = detector["det"]
    twin = clone(det)
    _same_params(twin, det)
    assert not hasattr(twin, "threshold_")
    healthy, test = residual_data
    np.testing.assert_array_equal(
        twin.fit(healthy).decision_function(test), det.decision_function(test)
    )


def test_detector_streaming_equals_batch_over_a_lost_sample(
    detector: dict[str, Any], residual_data: tuple[np.ndarray, np.ndarray]
) -> None:
    det = detector["det"]
    test = residual_data[1]
    batch = det.decision_function(test)
    alarms = det.predict(test)
    det.reset()
    stream, alarm = [], []
    for r in test:
        stream.append(det.update(r))
        alarm.append(det.alarm_)
    np.testing.assert_allclose(stream, batch, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(alarm, alarms)
    # a lost residual sample repeats the last score
    assert batch[150] == batch[149]
    assert np.isfinite(batch).all()


# ========================================================== streaming diagnosers
FS = FS_MOTOR


@pytest.fixture(scope="module")
def loop_records() -> dict[str, Any]:
    """Closed-loop runs of the motor: three healthy, one with a speed-sensor bias."""
    w0 = 0.5 * MOTOR.params.w_rated
    load = 0.2 * MOTOR.params.T_rated
    fault = Fault(kind="sensor", target="speed", mode="bias", magnitude=0.05, onset=0.5)

    def run(seed: int, faults: tuple[Fault, ...]) -> Record:
        sc = LoopScenario(duration=1.0, fs=FS, setpoint=w0, load=load, faults=faults, seed=seed)
        res = simulate_closed_loop(
            MOTOR,
            speed_controller(MOTOR, FS),
            OracleDiagnoser(faults, FS, sc.n),
            NoReconfiguration(),
            sc,
        )
        return res.to_record()

    healthy = [run(300 + s, ()) for s in range(3)]
    return {"healthy": healthy, "faulty": run(11, (fault,)), "fault": fault}


def _loop_samples(rec: Record) -> tuple[np.ndarray, np.ndarray]:
    """Per-sample ``u`` (:data:`INPUTS`) and ``y`` (:data:`CHANNELS`), as the loop feeds them."""
    assert tuple(rec.channels) == CHANNELS and rec.reference is not None
    u = np.column_stack([rec.u[:, 0], rec.reference])
    assert u.shape[1] == len(INPUTS)
    return u, rec.y


class _MeanProba:
    """A stand-in streaming model for :class:`ProbaDiagnoser` (class 1 only above 1e9 A)."""

    classes_ = np.array([0, 1])

    def reset_stream(self) -> None:
        self.n = 0

    def update(self, x_t: np.ndarray) -> np.ndarray:
        self.n += 1
        p1 = float(x_t[0] > 1e9)
        return np.array([1.0 - p1, p1])


class _WindowModel:
    """A stand-in window classifier for :class:`WindowDiagnoser` (class 1 only above 1e9 A)."""

    classes_ = np.array([0, 1])

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        p1 = (np.asarray(X)[:, :, 0].mean(axis=1) > 1e9).astype(float)
        return np.column_stack([1.0 - p1, p1])


def _online(loop: dict[str, Any]) -> SelectSignals:
    healthy = loop["healthy"]
    gen = LuenbergerObserver(fs=FS, inputs=("voltage",), outputs=("current", "speed")).fit(MOTOR)
    R = np.concatenate([gen.residuals(*record_signals(r, gen.model_)) for r in healthy])
    det = CUSUM(false_alarm_rate=1e-2).fit(R)
    return SelectSignals(
        OnlineDiagnoser([gen], [det]),
        inputs=("voltage_cmd",),
        channels=("current", "speed"),
    )


#: Every public streaming diagnoser of :mod:`fdi.diagnosis`, built on the loop records.
DIAGNOSERS: dict[type, Callable[[dict[str, Any]], Any]] = {
    OnlineDiagnoser: lambda loop: _online(loop).diagnoser,
    SelectSignals: _online,
    ResidualBank: lambda loop: motor_diagnoser(MOTOR, FS, loop["healthy"], false_alarm_rate=1e-2),
    IntegrityCheck: lambda loop: IntegrityCheck(),
    OracleDiagnoser: lambda loop: OracleDiagnoser([loop["fault"]], FS, loop["faulty"].t.size),
    ScriptedDiagnoser: lambda loop: ScriptedDiagnoser([(0.6, 2)], fs=FS),
    ProbaDiagnoser: lambda loop: ProbaDiagnoser(_MeanProba()),
    WindowDiagnoser: lambda loop: WindowDiagnoser(_WindowModel(), window=20, hop=10),
}
DIAG_IDS = [c.__name__ for c in DIAGNOSERS]


def _feed(diag: Any, u: np.ndarray, y: np.ndarray, *, online_inputs: bool) -> list[int]:
    if (
        online_inputs
    ):  # a bare OnlineDiagnoser takes its generators' (voltage_cmd), (current, speed)
        return [int(diag.update(ui[:1], yi[[0, 2]])) for ui, yi in zip(u, y, strict=True)]
    return [int(diag.update(ui, yi)) for ui, yi in zip(u, y, strict=True)]


@pytest.mark.parametrize("cls", list(DIAGNOSERS), ids=DIAG_IDS)
def test_diagnoser_protocol_reset_and_lost_samples(
    cls: type, loop_records: dict[str, Any]
) -> None:
    diag = DIAGNOSERS[cls](loop_records)
    assert isinstance(diag, cls)
    assert isinstance(diag, StreamingDiagnoser)
    u, y = _loop_samples(loop_records["faulty"])
    bare = cls is OnlineDiagnoser
    diag.reset()
    first = _feed(diag, u, y, online_inputs=bare)
    diag.reset()
    assert _feed(diag, u, y, online_inputs=bare) == first  # reset starts a new record
    assert set(first) <= {-1, 0, 1, 2, 3, 4, 5}
    # a lost sample (NaN measurement) is no error and leaves the decision where it was
    y_lost = y.copy()
    k = int(0.75 * y.shape[0])
    y_lost[k] = np.nan
    diag.reset()
    lost = _feed(diag, u, y_lost, online_inputs=bare)
    assert lost[k] == lost[k - 1]
    # a non-finite known input is refused where the diagnoser reads it
    if cls in (OnlineDiagnoser, SelectSignals, ResidualBank):
        bad = u[0].copy()
        bad[0] = np.nan
        diag.reset()
        with pytest.raises(ParameterError, match=r"\bu\b"):
            diag.update(bad[:1] if bare else bad, y[0, [0, 2]] if bare else y[0])


def test_online_diagnoser_streaming_equals_batch(loop_records: dict[str, Any]) -> None:
    online = _online(loop_records).diagnoser
    gen, det = online.generators[0], online.detectors[0]
    rec = loop_records["faulty"]
    U, Y = record_signals(rec, gen.model_)
    Y = Y.copy()
    Y[Y.shape[0] // 2, 1] = np.nan
    batch = det.predict(gen.residuals(U, Y)).astype(bool)
    online.reset()
    stream = []
    for u, y in zip(U, Y, strict=True):
        online.update(u, y)
        stream.append(online.alarm_)
    np.testing.assert_array_equal(stream, batch)
    assert batch.any()  # the fault is detected, so the comparison covers alarms


# ============================================================= window estimators
def _windows(n_channels: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    y = np.arange(90) % 3
    X = rng.standard_normal((90, 50, n_channels))
    X[y == 1, :, 0] += 1.0
    X[y == 2, :, 1] -= 1.0
    return X, y


#: The learned estimators whose defaults must fit any (n, T, C) X.
LEARNED = ["SVMClassifier", "KNNClassifier", "PatternNet", "LSTMFNN", "WindowFeatures"]


@pytest.mark.parametrize("name", LEARNED)
def test_learned_defaults_fit_any_channel_count(name: str) -> None:
    import baselines

    cls = getattr(baselines, name)
    X, y = _windows(3)
    est = cls()
    assert set(est.get_params()) == _init_params(cls)
    assert est.fit(X, y) is est
    twin = clone(est)
    _same_params(twin, est)
    if hasattr(est, "predict"):
        assert est.predict(X[:6]).shape == (6,)
    else:
        assert est.transform(X[:6]).shape[0] == 6


#: Every window classifier with the per-sample streaming API (``reset_stream``/``update``).
STREAMING_CLASSIFIERS = ["SVMClassifier", "KNNClassifier", "PatternNet", "LSTMFNN"]


@pytest.mark.parametrize("name", STREAMING_CLASSIFIERS)
def test_learned_streaming_equals_predict_proba_of_its_window(name: str) -> None:
    """``update(x_t)`` after ``reset_stream()`` is ``predict_proba`` of the window behind it.

    A ring-buffer model decides on its last ``window_len_`` samples (NaN-padded
    at the start); a ``stream_memory = "prefix"`` model on every sample since
    the reset.  A lost sample (a NaN row) is part of the stream.
    """
    import baselines

    X, y = _windows(3)
    est = getattr(baselines, name)().fit(X, y)
    T = est.window_len_
    stream = np.concatenate([X[0], X[1][: T // 2]])
    stream[T + 3] = np.nan
    est.reset_stream()
    for k, x in enumerate(stream):
        p = est.update(x)
        if getattr(est, "stream_memory", "window") == "prefix":
            window = stream[None, : k + 1]
        else:
            window = np.full((1, T, stream.shape[1]), np.nan)
            seen = stream[max(0, k + 1 - T) : k + 1]
            window[0, T - len(seen) :] = seen
        if k % 7 == 0 or k == len(stream) - 1:
            ref = est.predict_proba(window)[0]
            np.testing.assert_allclose(p, ref, atol=2e-5 if name == "LSTMFNN" else 1e-9)
    est.reset_stream()
    np.testing.assert_allclose(
        est.update(stream[0]),
        est.predict_proba(
            np.concatenate(
                [np.full((1, T - 1, stream.shape[1]), np.nan), stream[None, :1]], axis=1
            )
            if getattr(est, "stream_memory", "window") != "prefix"
            else stream[None, :1]
        )[0],
        atol=2e-5 if name == "LSTMFNN" else 1e-9,
    )


def test_model_based_window_estimators_follow_the_estimator_rules() -> None:
    """The motor-model diagnosers and the PCA window detector: defaults, clone, fit -> self.

    They read the DC-motor window layout (``fdi.diagnosis.PAPER_CHANNELS``)
    or need many healthy windows, so they fit on a small motor data set.
    """
    from fdi.datasets import make_dataset

    ds = make_dataset("paper-small", seed=0)
    Xtr, ytr = ds.train.X, ds.train.y
    for cls in (ModelBasedDiagnoser, RuleBasedDiagnoser):
        est = cls()
        assert set(est.get_params()) == _init_params(cls)
        assert est.fit(Xtr, ytr) is est
        _same_params(clone(est), est)
        assert est.predict(Xtr[:4]).shape == (4,)
    pca = PCAWindowDetector(false_alarm_rate=0.2)
    assert set(PCAWindowDetector().get_params()) == _init_params(PCAWindowDetector)
    assert pca.fit(Xtr, (ytr > 0).astype(int)) is pca
    _same_params(clone(pca), pca)


# ========================================================================= coverage
def _public(module: Any, base: type) -> set[type]:
    return {
        obj
        for name in module.__all__
        if inspect.isclass(obj := getattr(module, name))
        and issubclass(obj, base)
        and not inspect.isabstract(obj)
    }


def test_every_public_generator_is_covered() -> None:
    public = _public(fdi.residuals, ResidualGenerator) - {
        ResidualGenerator,
        LinearResidualGenerator,
    }
    assert public == set(GENERATORS)


def test_every_public_detector_is_covered() -> None:
    public = (_public(fdi.decision, Detector) | _public(fdi.datadriven, Detector)) - {Detector}
    assert public == set(DETECTORS)


def test_every_public_streaming_diagnoser_is_covered() -> None:
    public = {
        obj
        for name in fdi.diagnosis.__all__
        if inspect.isclass(obj := getattr(fdi.diagnosis, name))
        and hasattr(obj, "update")
        and hasattr(obj, "reset")
        and obj is not fdi.diagnosis.StreamingDiagnoser
    }
    assert public == set(DIAGNOSERS)
