"""Tests of baselines.residual_features and of the model features in the learned baselines."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone

from baselines.features import WindowFeatures, fill_missing
from baselines.knn import KNNClassifier
from baselines.patternnet import PatternNet
from baselines.residual_features import RESIDUAL_STATS, ResidualFeatures
from baselines.svm import SVMClassifier
from fdi.data import window_record
from fdi.exceptions import ParameterError, ShapeError
from fdi.faults import Fault
from fdi.plants.dc_motor import DCMotor, DCMotorParams
from fdi.simulate import simulate

FS = 2000.0
LOSS = Fault(kind="actuator", target="drive", mode="loss", magnitude=0.3, onset=0.2)


@pytest.fixture(scope="module")
def healthy() -> np.ndarray:
    rec = simulate(DCMotor(), duration=0.5, fs=FS, snr_db=30, seed=0)
    return window_record(rec, length=200).X


@pytest.fixture(scope="module")
def faulty() -> tuple[np.ndarray, np.ndarray]:
    rec = simulate(DCMotor(), duration=0.5, fs=FS, snr_db=30, seed=0, faults=[LOSS])
    w = window_record(rec, length=200)
    return w.X, w.start


def _generator_signals(rf: ResidualFeatures, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    U = np.column_stack([np.zeros(len(x)) if c is None else x[:, c] for c in rf.u_columns_])
    return U, x[:, rf.y_columns_]


# --------------------------------------------------------------------- ResidualFeatures
@pytest.mark.parametrize("generator", ["uio", "luenberger"])
def test_vectorised_run_equals_the_generator(generator, healthy, faulty):
    X = np.concatenate([healthy, faulty[0]])
    rf = ResidualFeatures(generator=generator).fit(X)
    R = rf.residual_windows(X)
    assert R.shape == (len(X), 200, 2)
    for k, x in enumerate(X):
        want = rf.generator_.residuals(*_generator_signals(rf, x)) / rf.scale_
        np.testing.assert_allclose(R[k], want, rtol=0, atol=1e-10 * np.abs(want).max())
    F = rf.transform(X)
    Rs = R[:, rf.skip_ :, :]
    want = np.stack([Rs.mean(axis=1), np.sqrt((Rs**2).mean(axis=1)), Rs.std(axis=1)], axis=2)
    np.testing.assert_allclose(F, want.reshape(len(X), -1), rtol=1e-12)
    assert rf.feature_names_ == tuple(
        f"res_{r}_{s}" for r in ("current", "speed") for s in RESIDUAL_STATS
    )


def test_default_skip_from_the_slowest_observer_mode():
    X = np.zeros((1, 200, 7))
    uio = ResidualFeatures().fit(X)
    rho = np.max(np.abs(np.linalg.eigvals(uio.generator_.form_.F)))
    assert uio.skip_ == int(np.ceil(np.log(1e-3) / np.log(rho))) == 32
    assert ResidualFeatures(generator="luenberger").fit(X).skip_ == 22
    assert ResidualFeatures(skip=5).fit(X).skip_ == 5


def test_healthy_means_near_zero_fault_means_far(healthy, faulty):
    rf = ResidualFeatures().fit(healthy)
    names = list(rf.feature_names_)
    j = names.index("res_current_mean")
    H = rf.transform(healthy)
    # Observed (seed 0): |mean| <= 0.115 I_n for the healthy windows, about 7.5 I_n
    # after the 30 % drive loss; the noise-driven rms is about 0.4 I_n in both.
    assert np.all(np.abs(H[:, j]) < 0.2)
    Xf, start = faulty
    F = rf.transform(Xf)
    after = start >= 400  # onset 0.2 s at 2 kHz
    assert after.sum() >= 2 and (~after).sum() >= 1
    assert np.all(np.abs(F[after, j]) > 25 * np.abs(H[:, j]).max())
    assert np.all(np.abs(F[after, names.index("res_speed_mean")]) > 0.03)
    # Before the onset the record is the healthy one.
    np.testing.assert_allclose(F[~after], H[: (~after).sum()], rtol=1e-12)


def test_nan_windows_are_filled_first(healthy, seed=0):
    X = healthy.copy()
    X[np.random.default_rng(seed).random(X.shape) < 0.02] = np.nan
    rf = ResidualFeatures().fit(healthy)
    F = rf.transform(X)
    assert np.isfinite(F).all()
    np.testing.assert_array_equal(F, rf.transform(fill_missing(X)[0]))


def test_window_features_append_the_residuals(healthy):
    wf = WindowFeatures(physics="dc-motor", residuals=True).fit(healthy)
    F = wf.transform(healthy)
    assert F.shape == (len(healthy), len(wf.feature_names_))
    rf = ResidualFeatures().fit(healthy)
    np.testing.assert_array_equal(F[:, -len(rf.feature_names_) :], rf.transform(healthy))
    assert wf.feature_names_[-len(rf.feature_names_) :] == rf.feature_names_
    only = WindowFeatures(residuals="luenberger", channels=()).fit(healthy)
    assert (
        only.feature_names_ == ResidualFeatures(generator="luenberger").fit(healthy).feature_names_
    )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"generator": "kalman"}, r"generator must be one of \('uio', 'luenberger'\)"),
        ({"skip": -1}, "skip must be None or an int >= 0; found -1"),
        ({"skip": 2.5}, "skip must be None or an int >= 0; found 2.5"),
        ({"fs": 0.0}, "fs must be finite and > 0; found 0.0"),
        ({"fs": "2k"}, "fs must be finite and > 0; found '2k'"),
        ({"bandwidth_hz": 1500.0}, "bandwidth_hz must be below the Nyquist frequency"),
        ({"channel_names": ("a",) * 7}, "channel_names must be distinct"),
        (
            {"channel_names": ("current", "voltage", "speed", "t", "vib", "u", "setpoint")},
            r"channel_names must contain \['voltage_cmd'\] for ResidualFeatures",
        ),
        ({"motor": "nope"}, "found the unknown preset 'nope'"),
    ],
)
def test_errors(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        ResidualFeatures(**kwargs).fit(np.zeros((1, 50, 7)))


def test_transform_errors(healthy):
    with pytest.raises(ParameterError, match="expected 5 names, found 7"):
        ResidualFeatures().fit(healthy[:, :, :5])
    rf = ResidualFeatures().fit(healthy)
    with pytest.raises(ShapeError, match="X has 6 channels; expected 7 as in fit"):
        rf.transform(healthy[:, :, :6])
    with pytest.raises(ShapeError, match=r"windows of 32 samples leave none after skip=32"):
        rf.transform(healthy[:, :32])
    with pytest.raises(ShapeError, match="X has 6 channels"):
        rf.residual_windows(healthy[:, :, :6])


# --------------------------------------------------------------------- estimators
FAULTS = {
    0: [],
    1: [Fault(kind="actuator", target="drive", mode="loss", magnitude=0.15)],
    4: [Fault(kind="electrical", target="winding", mode="resistance", magnitude=1.0)],
}


def _records(seeds: range) -> tuple[np.ndarray, np.ndarray]:
    Xs, ys = [], []
    for faults in FAULTS.values():
        for s in seeds:
            rec = simulate(DCMotor(), duration=1.0, fs=FS, snr_db=30, seed=s, faults=faults)
            w = window_record(rec, length=200)
            Xs.append(w.X)
            ys.append(w.y)
    return np.concatenate(Xs), np.concatenate(ys)


@pytest.fixture(scope="module")
def records() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    X, y = _records(range(4))
    Xt, yt = _records(range(100, 103))
    return X, y, Xt, yt


def _model_feature_cases() -> list[dict[str, object]]:
    return [
        {"physics": "dc-motor"},
        {"residuals": True},
        {"physics": "dc-motor", "residuals": "luenberger", "motor": "maxon-re40-148877"},
        {"physics": "dc-motor", "residuals": True, "channels": (), "motor": DCMotorParams()},
    ]


def test_physics_features_help_the_svm(records):
    # Healthy, 15 % drive loss and doubled winding resistance, 4 training and 3 test
    # records per class.  Observed: 0.41 without model features, 0.66 with physics,
    # 0.70 with physics and residuals, 1.0 with the model features alone (channels=()).
    X, y, Xt, yt = records
    acc = {}
    for name, kw in {
        "none": {},
        "physics": {"physics": "dc-motor"},
        "model only": {"physics": "dc-motor", "residuals": True, "channels": ()},
    }.items():
        est = SVMClassifier(random_state=0, **kw).fit(X, y)
        acc[name] = float(np.mean(est.predict(Xt) == yt))
    assert acc["none"] < 0.6
    assert acc["physics"] > acc["none"] + 0.15
    assert acc["model only"] >= 0.85


@pytest.mark.parametrize("cls", [SVMClassifier, KNNClassifier])
@pytest.mark.parametrize("kwargs", _model_feature_cases())
def test_static_classifiers_forward_and_round_trip(cls, kwargs, records, tmp_path):
    X, y, Xt, _ = records
    est = cls(random_state=0, **kwargs)
    params = est.get_params()
    for key in ("physics", "residuals", "motor", "channel_names"):
        assert key in params
    assert clone(est).get_params() == params
    est.fit(X, y)
    wf = est.features_
    assert isinstance(wf, WindowFeatures)
    for key in ("physics", "residuals", "motor", "channel_names"):
        assert getattr(wf, key) == params[key]
    assert est.n_model_features_ == len(wf.feature_names_)
    back = cls.load(est.save(tmp_path / "m.safetensors"))
    assert back.get_params() == params
    np.testing.assert_array_equal(back.predict_proba(Xt), est.predict_proba(Xt))


@pytest.mark.parametrize("kwargs", _model_feature_cases())
def test_patternnet_forwards_and_round_trips(kwargs, records, tmp_path):
    X, y, Xt, _ = records
    est = PatternNet(features="window", epochs=20, random_state=0, **kwargs)
    params = est.get_params()
    assert clone(est).get_params() == params
    est.fit(X, y)
    assert isinstance(est.transformer_, WindowFeatures)
    assert est.transformer_.physics == params["physics"]
    assert est.transformer_.residuals == params["residuals"]
    path = tmp_path / "pn.safetensors"
    est.save(path)
    back = PatternNet.load(path)
    assert back.get_params() == params
    np.testing.assert_array_equal(back.predict_proba(Xt), est.predict_proba(Xt))
    assert back._n_raw_features() == len(est.transformer_.feature_names_)


@pytest.mark.parametrize(
    "make",
    [
        lambda **k: SVMClassifier(**k),
        lambda **k: KNNClassifier(**k),
        lambda **k: PatternNet(epochs=2, **k),
    ],
)
def test_model_features_need_window_features(make, records):
    X, y, _, _ = records
    with pytest.raises(ParameterError, match="physics and residuals are features of 3-D windows"):
        make(features="sample", physics="dc-motor").fit(X, y)
    with pytest.raises(ParameterError, match="physics and residuals are features of 3-D windows"):
        make(features="window", residuals=True).fit(X.mean(axis=1), y)


def test_patternnet_rejects_unknown_physics(records):
    X, y, _, _ = records
    with pytest.raises(ParameterError, match="physics must be None or one of"):
        PatternNet(features="window", physics="tank").fit(X, y)
