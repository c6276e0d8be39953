"""Model-based diagnosers: the window classifier and the online chain."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.metrics import f1_score

from fdi.datasets import make_dataset
from fdi.decision import CUSUM, GLR, ChiSquareTest
from fdi.diagnosis.online import OnlineDiagnoser
from fdi.diagnosis.window import DECISIONS, PAPER_CHANNELS, RESIDUALS, ModelBasedDiagnoser
from fdi.exceptions import ParameterError, ShapeError
from fdi.faults import Fault
from fdi.isolation import SignatureMatrix
from fdi.metrics import classification_summary
from fdi.plants import DCMotor
from fdi.residuals import KalmanResidual, LuenbergerObserver, record_signals
from fdi.simulate import simulate

FS = 2000.0
PAPER_COLUMNS = {name: i for i, name in enumerate(PAPER_CHANNELS)}
#: The variants of the benchmark registry (fdi.bench.builtin).
REGISTRY_VARIANTS = {
    ("uio", "mean"),
    ("luenberger", "cusum"),
    ("kalman", "chi2"),
    ("parity", "glr"),
    ("bank", "mean"),
}


@pytest.fixture(scope="module")
def paper():
    return make_dataset("limit", seed=0)


@pytest.fixture(scope="module")
def fitted(paper):
    return ModelBasedDiagnoser().fit(paper.train.X, paper.train.y)


def test_window_classifier_face(paper, fitted):
    proba = fitted.predict_proba(paper.test.X)
    assert proba.shape == (paper.test.y.size, 4)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    pred = fitted.predict(paper.test.X)
    np.testing.assert_array_equal(pred, fitted.classes_[proba.argmax(axis=1)])
    np.testing.assert_array_equal(
        pred, ModelBasedDiagnoser().fit(paper.train.X, paper.train.y).predict(paper.test.X)
    )  # deterministic
    s = classification_summary(paper.test.y, pred, labels=[0, 1, 2, 3])
    # Performance floors (pyod style): well above the majority-class rate (0.37)
    # and actuator faults, which the UIO sees directly, found nearly always.
    assert s["accuracy"] > 0.5
    recall_actuator = s["confusion"][1][1] / sum(s["confusion"][1])
    assert recall_actuator > 0.9
    healthy_alarm = fitted.alarms(paper.test.X)[paper.test.y == 0].mean()
    assert healthy_alarm < 3 * fitted.false_alarm_rate
    assert "| actuator |" in fitted.signature_table()


def test_window_classifier_errors(paper):
    m = ModelBasedDiagnoser()
    with pytest.raises(NotFittedError):
        m.predict(paper.test.X)
    with pytest.raises(ShapeError, match=r"X must have shape \(n_windows, window_len, 7\)"):
        m.fit(paper.train.X[:, :, :5], paper.train.y)
    with pytest.raises(ParameterError, match="at least 20 healthy windows"):
        m.fit(paper.train.X[paper.train.y > 0], paper.train.y[paper.train.y > 0])
    with pytest.raises(ParameterError, match=r"channels must include .* missing voltage_cmd"):
        ModelBasedDiagnoser(
            channels=("current", "voltage", "speed", "temperature", "vibration", "x", "setpoint")
        ).fit(paper.train.X, paper.train.y)
    with pytest.raises(ParameterError, match=r"false_alarm_rate must lie in \(0, 0.5\)"):
        ModelBasedDiagnoser(false_alarm_rate=0.7).fit(paper.train.X, paper.train.y)
    assert clone(m).get_params() == m.get_params()


# ------------------------------------------------------- residual/decision variants
@pytest.fixture(scope="module")
def variants(paper):
    """Every (residual, decision) variant fitted on the paper training windows."""
    return {
        (r, d): ModelBasedDiagnoser(residual=r, decision=d).fit(paper.train.X, paper.train.y)
        for r in RESIDUALS
        for d in DECISIONS
    }


def test_default_is_uio_mean(paper, fitted):
    m = ModelBasedDiagnoser(residual="uio", decision="mean").fit(paper.train.X, paper.train.y)
    np.testing.assert_array_equal(m.alarms(paper.test.X), fitted.alarms(paper.test.X))
    assert fitted.statistic_names_ == (
        "uio_current",
        "uio_speed",
        "load_estimate",
        "supply_voltage",
        "vibration_mean",
        "vibration_power",
    )


@pytest.mark.parametrize("decision", DECISIONS)
@pytest.mark.parametrize("residual", RESIDUALS)
def test_variant_beats_chance_on_held_out_records(paper, variants, residual, decision):
    m = variants[residual, decision]
    X, y = paper.test.X, paper.test.y  # records never seen in fit
    proba = m.predict_proba(X)
    assert proba.shape == (y.size, 4)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    pred = m.predict(X)
    n_res = {"bank": 4}.get(residual, 2)
    assert len(m.statistic_names_) == m.thresholds_.size == n_res + 4
    s = classification_summary(y, pred, labels=[0, 1, 2, 3])
    majority = np.bincount(y).max() / y.size  # 0.37 (healthy)
    # Measured on the paper preset, seed 0: accuracy 0.58-0.73 and macro-F1 0.38-0.66
    # over the 20 variants; the floors sit well above chance (majority rate 0.37,
    # macro-F1 of a uniform guess about 0.25) and below the weakest variant.
    assert s["accuracy"] > max(0.5, majority + 0.1)
    assert f1_score(y, pred, average="macro") > 0.3
    # Calibrated for 1 % alarms per healthy window and statistic; measured <= 1.5 %.
    assert m.alarms(X)[y == 0].mean() < 3 * m.false_alarm_rate
    if (residual, decision) in REGISTRY_VARIANTS:  # deterministic: refit, same posterior
        again = clone(m).fit(paper.train.X, paper.train.y)
        np.testing.assert_array_equal(again.predict_proba(X), proba)


@pytest.mark.parametrize("residual", RESIDUALS)
def test_batched_residuals_equal_the_generator_window_by_window(paper, variants, residual):
    m = variants[residual, "cusum"]
    X = paper.test.X[::20]
    load = m._load_estimate(X)
    R = m._generator_residuals(X, load)
    gen = m.generator_
    cur, spd, cmd = (PAPER_COLUMNS[c] for c in ("current", "speed", "voltage_cmd"))
    for i in range(X.shape[0]):
        Y = X[i][:, [cur, spd]]
        signals = {"voltage": X[i][:, cmd], "load": load[i]}
        U = np.column_stack([signals[name] for name in gen.model_.inputs])
        # The residual is a small difference of signals in the hundreds (speed in rad/s):
        # rounding of the two computations differs by ~1e-14 of the signals' size.
        tol = 1e-12 * max(np.abs(U).max(), np.abs(Y).max())
        np.testing.assert_allclose(R[i], gen.residuals(U, Y), rtol=1e-9, atol=tol)
        np.testing.assert_allclose(
            load[i], m.load_.residuals(X[i][:, [cmd]], Y)[:, 0], rtol=1e-9, atol=tol
        )


@pytest.mark.parametrize("residual", ["kalman", "parity"])
def test_window_statistics_equal_the_sequential_detectors(paper, variants, residual):
    """CUSUM, chi-square and GLR statistics against fdi.decision's streaming detectors."""
    X = paper.test.X[::25]
    n_eff = X.shape[1] - variants[residual, "mean"].warmup
    for decision in ("cusum", "chi2", "glr"):
        m = variants[residual, decision]
        R = m._generator_residuals(X, m._load_estimate(X))[:, m.warmup :]
        stats = m._residual_statistics(R)
        Z = (R - m.residual_loc_) / m.residual_scale_
        for i in range(X.shape[0]):
            if decision == "chi2":
                S = m.residual_chol_ @ m.residual_chol_.T
                det = ChiSquareTest(S=S, scale="none", window=n_eff).fit(Z[i])
                det.reset()
                nis = [det.update(z) for z in Z[i]][-1]  # streaming path
                np.testing.assert_allclose(stats[i].sum(), nis, rtol=1e-9)
                continue
            for j in range(Z.shape[2]):
                z = Z[i][:, [j]]
                if decision == "cusum":
                    det = CUSUM(drift=0.5, h=1.0, scale="none").fit(z)
                else:
                    det = GLR(window=n_eff, h=1.0, scale="none").fit(z)
                det.reset()
                best = max(det.update(zk) for zk in z)
                np.testing.assert_allclose(stats[i, j], best, rtol=1e-9)


def test_variant_errors(paper):
    X, y = paper.train.X, paper.train.y
    with pytest.raises(
        ParameterError,
        match=r"residual must be one of 'uio', 'kalman', 'luenberger', 'parity', 'bank'; "
        r"found 'observer'",
    ):
        ModelBasedDiagnoser(residual="observer").fit(X, y)
    with pytest.raises(ParameterError, match=r"residual must be one of .*; found None"):
        ModelBasedDiagnoser(residual=None).fit(X, y)
    with pytest.raises(
        ParameterError,
        match=r"decision must be one of 'mean', 'cusum', 'chi2', 'glr'; found 'CUSUM'",
    ):
        ModelBasedDiagnoser(residual="kalman", decision="CUSUM").fit(X, y)
    m = ModelBasedDiagnoser(residual="bank", decision="glr")
    assert clone(m).get_params()["residual"] == "bank"
    with pytest.raises(NotFittedError):
        m.predict(paper.test.X)


@pytest.fixture(scope="module")
def chain():
    motor = DCMotor()
    outs = ("current", "speed")
    healthy = [simulate(motor, duration=2.0, fs=FS, snr_db=30.0, seed=100 + s) for s in range(3)]
    Yh = np.concatenate([r.y[:, [0, 2]] for r in healthy])
    gens = [
        LuenbergerObserver(fs=FS, bandwidth_hz=50.0, outputs=outs).fit(motor),
        KalmanResidual(fs=FS, outputs=outs, whiten=True).fit(motor, Y=Yh),
    ]
    dets = []
    for g in gens:
        R = np.concatenate([g.residuals(*record_signals(r, g.model_)) for r in healthy])
        dets.append(CUSUM(drift=0.5, false_alarm_rate=1e-3).fit(R))
    return motor, gens, dets


def test_online_fused_path_equals_generic_path_and_batch(chain):
    motor, gens, dets = chain
    f = Fault(kind="sensor", target="speed", mode="bias", magnitude=0.03, onset=0.5)
    drop = Fault(kind="software", target="current", mode="dropout", magnitude=0.05, onset=0.2)
    rec = simulate(motor, duration=1.0, fs=FS, snr_db=30.0, seed=3, faults=[f, drop])
    U, Y = record_signals(rec, gens[0].model_)
    fused = OnlineDiagnoser(gens, dets, fused=True)
    generic = OnlineDiagnoser(gens, dets, fused=False)
    pf, pg = [], []
    for u, y in zip(U, Y, strict=True):
        fused.update(u, y)
        pf.append(fused.pattern_.copy())
        generic.update(u, y)
        pg.append(generic.pattern_.copy())
    pf, pg = np.array(pf), np.array(pg)
    np.testing.assert_array_equal(pf, pg)
    # ... and both equal the batch residuals + batch detector.
    for i, (g, d) in enumerate(zip(gens, dets, strict=True)):
        batch = d.predict(g.residuals(U, Y)).astype(bool)
        np.testing.assert_array_equal(pf[:, i], batch)
    k0 = 1000
    # At 1e-3 false alarms per sample a 1000-sample healthy stretch may hold a burst.
    assert pf[:k0].any(axis=1).mean() < 0.05
    assert pf[k0 + 100 :].any(axis=1).mean() > 0.9
    assert fused.onset_ is not None
    assert fused.fault_class_ == -1  # no signature given: "fault, not isolated"


def test_online_isolation_with_signature(chain):
    motor, gens, dets = chain
    # Both generators react to a sensor fault: the pattern (1, 1) is class 2.
    sig = SignatureMatrix(
        [[1, 1], [1, 0]],
        residuals=["luenberger", "kalman"],
        faults=["speed_bias", "other"],
        classes={"speed_bias": 2, "other": 1},
    )
    online = OnlineDiagnoser(gens, dets, signature=sig)
    f = Fault(kind="sensor", target="speed", mode="bias", magnitude=0.05, onset=0.3)
    rec = simulate(motor, duration=0.8, fs=FS, snr_db=30.0, seed=4, faults=[f])
    U, Y = record_signals(rec, gens[0].model_)
    out = np.array([online.update(u, y) for u, y in zip(U, Y, strict=True)])
    assert np.mean(out[:600] != 0) < 0.05
    assert np.all(out[-100:] == 2)
    online.reset()
    assert online.onset_ is None and online.fault_class_ == 0


def test_online_errors(chain):
    _, gens, dets = chain
    with pytest.raises(ParameterError, match="one detector per generator"):
        OnlineDiagnoser(gens, dets[:1])
    with pytest.raises(ShapeError, match="signature must have 2 rows"):
        OnlineDiagnoser(
            gens, dets, signature=SignatureMatrix([[1, 0]], classes={"f1": 1, "f2": 2})
        )
    with pytest.raises(TypeError, match="signature must be a SignatureMatrix"):
        OnlineDiagnoser(gens, dets, signature=[[1, 0], [0, 1]])
    trailing = CUSUM(scale="trailing")
    with pytest.raises(ParameterError, match="fused=True needs"):
        OnlineDiagnoser(gens[:1], [trailing], fused=True)
