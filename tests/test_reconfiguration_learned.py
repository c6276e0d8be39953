"""Learned diagnosers in the closed loop: WindowDiagnoser and fdi.bench.closed_loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fdi.bench.closed_loop import (
    HELDOUT_SEEDS,
    TRAIN_SEEDS,
    closed_loop_records,
    learned_diagnoser,
)
from fdi.bench.registry import get_method
from fdi.data.windows import window_channels, window_record
from fdi.diagnosis import CHANNELS, INPUTS, WindowDiagnoser
from fdi.exceptions import ParameterError, ShapeError
from fdi.plants import DCMotor
from fdi.reconfiguration import response_table, run_response_benchmark
from fdi.reconfiguration.response import BENCHMARK_FAULTS

FS = 2000.0
MOTOR = DCMotor()
U = np.array([12.0, 300.0])  # voltage_cmd, setpoint
Y = np.array([1.0, 24.0, 50.0, 30.0])  # current, voltage, speed, temperature


def _stream(rec):
    """The loop's (u, y) of every sample of a closed-loop record."""
    u = np.column_stack([rec.u[:, 0], rec.reference])
    return u, rec.y


@pytest.fixture(scope="module")
def records():
    # One seed of healthy, sensor-bias and frozen-speed runs (0.6 s each).
    return closed_loop_records(
        MOTOR, FS, seeds=(5000,), classes=(0, 2, 5), duration=0.6, onset_range=(0.2, 0.3)
    )


@pytest.fixture(scope="module")
def knn(records):
    X = np.concatenate([window_record(r, length=100).X for r in records])
    y = np.concatenate([window_record(r, length=100).y for r in records])
    return get_method("knn").build({"n_neighbors": 3}).fit(X, y)


class _Scripted:
    """A model whose j-th predict_proba call returns one-hot class ``script[j]``."""

    def __init__(self, script, classes=(0, 1, 2, 3, 4, 5), peak=1.0):
        self.script = list(script)
        self.classes_ = np.array(classes)
        self.peak = peak
        self.calls = []

    def predict_proba(self, X):
        self.calls.append(np.array(X))
        c = self.script[min(len(self.calls) - 1, len(self.script) - 1)]
        p = np.full(self.classes_.size, (1.0 - self.peak) / (self.classes_.size - 1))
        p[list(self.classes_).index(c)] = self.peak
        return p[None]


def _run(diag, n):
    return [diag.update(U, Y) for _ in range(n)]


# ------------------------------------------------------------------ exact oracle
def test_window_diagnoser_equals_predict_proba_on_the_windows_of_window_record(records, knn):
    rec = records[2]  # frozen speed: the class changes inside the run
    assert tuple(window_channels(rec)) == CHANNELS + INPUTS  # the adapter's default order
    hop = 7
    seen = []

    class Spy:
        classes_ = knn.classes_

        def predict_proba(self, X):
            seen.append(np.array(X))
            return knn.predict_proba(X)

    d = WindowDiagnoser(Spy(), window=100, hop=hop)
    u, y = _stream(rec)
    probas, ks, out = [], [], []
    for k in range(rec.n_samples):
        out.append(d.update(u[k], y[k]))
        if d.decision_k_ == k:
            probas.append(d.proba_.copy())
            ks.append(k)
    # The oracle: the windows fdi.data cuts (the training representation), one per hop.
    w = window_record(rec, length=100, stride=hop, straddle="last")
    np.testing.assert_array_equal(ks, w.start + 99)
    np.testing.assert_array_equal(np.concatenate(seen), w.X)  # the very same windows
    one = np.concatenate([knn.predict_proba(w.X[j : j + 1]) for j in range(len(w.X))])
    np.testing.assert_array_equal(np.array(probas), one)
    # Batched, the neighbour distances may differ in the last bit.
    np.testing.assert_allclose(np.array(probas), knn.predict_proba(w.X), rtol=0, atol=1e-12)
    assert d.n_decisions_ == len(ks)
    # Reported class: the argmax of each decision, held in between, 0 before the first.
    pred = knn.classes_[np.argmax(one, axis=1)]
    held = np.zeros(rec.n_samples, dtype=int)
    for k0, c in zip(ks, pred, strict=True):
        held[k0:] = c
    np.testing.assert_array_equal(out, held)
    # The buffer holds the last window, oldest first.
    np.testing.assert_array_equal(d.buffered_window(), np.column_stack([y, u])[-100:])


def test_buffered_window_before_full_and_missing_channels_are_nan():
    model = _Scripted([0])
    d = WindowDiagnoser(model, window=4, channels=("speed", "vibration", "voltage_cmd"))
    d.update(U, Y)
    d.update(U, Y + 1.0)
    win = d.buffered_window()
    assert np.isnan(win[:2]).all()
    np.testing.assert_array_equal(win[2:, 0], [50.0, 51.0])
    assert np.isnan(win[2:, 1]).all()  # the loop has no vibration channel
    np.testing.assert_array_equal(win[2:, 2], [12.0, 12.0])
    assert model.calls == []  # no decision before the buffer is full


# ------------------------------------------------------------------ hop, hold, confirm
def test_decisions_every_hop_once_full_and_held_in_between():
    model = _Scripted([0, 3, 3, 1])
    d = WindowDiagnoser(model, window=10, hop=5)
    out = _run(d, 29)
    assert len(model.calls) == 4  # decisions at k = 9, 14, 19, 24
    assert all(c.shape == (1, 10, 6) for c in model.calls)
    assert out[:14] == [0] * 14
    assert out[14:24] == [3] * 10
    assert out[24:] == [1] * 5
    d.reset()
    assert d.k_ == 0 and d.fault_class_ == 0 and d.onset_ is None and d.proba_ is None


def test_confirm_needs_agreeing_decisions_and_ignores_a_blip():
    model = _Scripted([0, 2, 0, 2, 2, 2, 0])
    d = WindowDiagnoser(model, window=10, hop=5, confirm=2)
    out = _run(d, 44)
    # decisions at 9, 14, 19, 24, 29, 34, 39: the blip at 14 is not reported; 2 is
    # reported at 29 (second agreeing decision), and 0 at 39 would need another.
    assert out[:29] == [0] * 29
    assert out[29:] == [2] * 15
    assert d.decision_ == 0
    assert _run(d, 5)[-1] == 0  # the second healthy decision, at 44


def test_min_proba_reports_unknown():
    d = WindowDiagnoser(_Scripted([2], peak=0.5), window=3, hop=1, min_proba=0.6)
    assert _run(d, 3) == [0, 0, -1]
    assert d.onset_ == 0


# ------------------------------------------------------------------ onset estimate
def test_onset_is_the_first_window_of_the_episode_clipped_to_the_lookback():
    # decisions at 9, 14, 19, 24: window starts 0, 5, 10, 15
    d = WindowDiagnoser(_Scripted([0, 0, 2]), window=10, hop=5)
    _run(d, 20)
    assert d.fault_class_ == 2 and d.onset_ == 10
    # A decision of another class opens the episode: the onset is its window's start.
    d = WindowDiagnoser(_Scripted([0, 1, 2, 2]), window=10, hop=5, confirm=2)
    out = _run(d, 25)
    assert out[-1] == 2 and d.onset_ == 5
    # Clipped to the controller history: at k = 24 the oldest kept sample is 24 - 12 + 1.
    d = WindowDiagnoser(_Scripted([0, 1, 2, 2]), window=10, hop=5, confirm=2, lookback=12)
    _run(d, 25)
    assert d.onset_ == 13
    # A calibrated lag: the reporting sample minus the lag of the class (window start else).
    d = WindowDiagnoser(_Scripted([0, 0, 2]), window=10, hop=5, onset_lag={2: 4, 3: 1})
    _run(d, 20)
    assert d.onset_ == 19 - 4
    d = WindowDiagnoser(_Scripted([0, 0, 1]), window=10, hop=5, onset_lag={2: 4})
    _run(d, 20)
    assert d.onset_ == 10
    d = WindowDiagnoser(_Scripted([0, 0, 1]), window=10, hop=5, onset_lag=30, lookback=12)
    _run(d, 20)
    assert d.onset_ == 19 - 12 + 1
    d = WindowDiagnoser(_Scripted([1]), window=10, hop=5, onset_lag=30)
    _run(d, 10)
    assert d.onset_ == 0  # never before the run
    # Back to healthy: no onset.
    d = WindowDiagnoser(_Scripted([2, 0]), window=10, hop=5)
    _run(d, 10)
    assert d.onset_ == 0
    _run(d, 5)
    assert d.fault_class_ == 0 and d.onset_ is None


# ------------------------------------------------------------------ errors
def test_window_diagnoser_errors():
    m = _Scripted([0])
    with pytest.raises(TypeError, match="model must have predict_proba"):
        WindowDiagnoser(object(), window=10)
    for name in ("window", "hop", "confirm", "lookback"):
        for bad in (0, True, 2.5):
            with pytest.raises(ParameterError, match=f"{name} must be an int >= 1"):
                WindowDiagnoser(m, **{"window": 10, name: bad})
    with pytest.raises(ParameterError, match="onset_lag must be an int >= 0"):
        WindowDiagnoser(m, window=10, onset_lag=-1)
    with pytest.raises(ParameterError, match="onset_lag must be an int >= 0"):
        WindowDiagnoser(m, window=10, onset_lag={1: 2.5})
    with pytest.raises(ParameterError, match="onset_lag keys must be int classes"):
        WindowDiagnoser(m, window=10, onset_lag={"1": 2})
    with pytest.raises(ParameterError, match=r"min_proba must lie in \[0, 1\]"):
        WindowDiagnoser(m, window=10, min_proba=1.5)
    with pytest.raises(TypeError, match="min_proba must be a number"):
        WindowDiagnoser(m, window=10, min_proba="0.5")
    with pytest.raises(TypeError, match="channels must be a sequence of names"):
        WindowDiagnoser(m, window=10, channels="speed")
    with pytest.raises(ParameterError, match="channels must name at least one"):
        WindowDiagnoser(m, window=10, channels=())
    with pytest.raises(ParameterError, match="Unknown channel 'sped'"):
        WindowDiagnoser(m, window=10, channels=("current", "sped"))
    with pytest.raises(ParameterError, match="classes is None and the model has no classes_"):
        WindowDiagnoser(type("M", (), {"predict_proba": lambda self, X: X})(), window=10)
    with pytest.raises(ParameterError, match="classes must be a non-empty sequence of int"):
        WindowDiagnoser(m, window=10, classes=[0.5, 1.5])
    d = WindowDiagnoser(m, window=2)
    with pytest.raises(ShapeError, match="update needs u of 2 values"):
        d.update(U, Y[:3])
    d = WindowDiagnoser(m, window=1, classes=[0, 1])  # the model returns 6 columns
    with pytest.raises(ShapeError, match=r"predict_proba must return shape \(1, 2\)"):
        d.update(U, Y)


def test_closed_loop_records_errors():
    kw = {"seeds": (5000,)}
    with pytest.raises(TypeError, match="seeds must be a sequence of int"):
        closed_loop_records(MOTOR, FS, seeds=5000)
    with pytest.raises(ParameterError, match="seeds must hold at least one seed"):
        closed_loop_records(MOTOR, FS, seeds=())
    with pytest.raises(ParameterError, match="seeds must hold non-negative ints"):
        closed_loop_records(MOTOR, FS, seeds=(-1,))
    with pytest.raises(ParameterError, match="seeds must not repeat a seed"):
        closed_loop_records(MOTOR, FS, seeds=(5000, 5000))
    with pytest.raises(ParameterError, match="classes must be distinct values among"):
        closed_loop_records(MOTOR, FS, classes=(0, 7), **kw)
    with pytest.raises(ParameterError, match="onset_range must satisfy 0 <= low <= high"):
        closed_loop_records(MOTOR, FS, onset_range=(0.5, 1.2), duration=1.0, **kw)
    with pytest.raises(ParameterError, match="onset_range must be a pair"):
        closed_loop_records(MOTOR, FS, onset_range=(0.5,), **kw)
    with pytest.raises(TypeError, match="reconfigured must be a bool"):
        closed_loop_records(MOTOR, FS, reconfigured=1, **kw)
    with pytest.raises(ParameterError, match="duration must be > 0"):
        closed_loop_records(MOTOR, FS, duration=0.0, **kw)


def test_learned_diagnoser_errors(records):
    kw = {"seeds": (5000,), "heldout_seeds": (5100,)}
    with pytest.raises(ParameterError, match=r"heldout_seeds must be disjoint.*\[5000\]"):
        learned_diagnoser("knn", MOTOR, FS, seeds=(5000, 5001), heldout_seeds=(5000,))
    with pytest.raises(ParameterError, match="unknown method 'no-such'"):
        learned_diagnoser("no-such", MOTOR, FS, **kw)
    with pytest.raises(TypeError, match="method must be a registry name"):
        learned_diagnoser(3, MOTOR, FS, **kw)
    with pytest.raises(TypeError, match="params must be a mapping"):
        learned_diagnoser("knn", MOTOR, FS, params=[1], **kw)
    with pytest.raises(ParameterError, match="window_s \\* fs must give at least 2 samples"):
        learned_diagnoser("knn", MOTOR, FS, window_s=1e-4, **kw)
    with pytest.raises(ParameterError, match="straddle must be one of"):
        learned_diagnoser("knn", MOTOR, FS, straddle="first", **kw)
    with pytest.raises(ParameterError, match="onset must be one of 'lag', 'window'"):
        learned_diagnoser("knn", MOTOR, FS, onset="start", **kw)
    with pytest.raises(TypeError, match="random_state must be an int"):
        learned_diagnoser("knn", MOTOR, FS, random_state=None, **kw)
    with pytest.raises(ParameterError, match="rejected its params"):
        learned_diagnoser("knn", MOTOR, FS, params={"k": 3}, records=(records, records), **kw)
    with pytest.raises(TypeError, match="records must be a pair"):
        learned_diagnoser("knn", MOTOR, FS, records=records, **kw)
    with pytest.raises(TypeError, match="the held-out records must be a non-empty list"):
        learned_diagnoser("knn", MOTOR, FS, records=(records, []), **kw)
    with pytest.raises(ParameterError, match="sampled at fs = 1000 Hz; found 2000"):
        learned_diagnoser("knn", MOTOR, 1000.0, records=(records, records), **kw)
    with pytest.raises(ParameterError, match="window_s = 1 s is longer than the records"):
        learned_diagnoser("knn", MOTOR, FS, window_s=1.0, records=(records, records), **kw)


# ------------------------------------------------------------------ data and end to end
def test_closed_loop_records_are_seeded_labelled_and_disjoint_from_the_benchmark(records):
    assert not set(TRAIN_SEEDS) & set(HELDOUT_SEEDS)
    assert min(TRAIN_SEEDS + HELDOUT_SEEDS) >= 5000  # benchmark 0.., calibration 1000..
    assert [r.meta["seed"] for r in records] == [5000] * 3
    healthy, sensor, frozen = records
    assert not healthy.faults and (healthy.labels == 0).all()
    for rec, c in ((sensor, 2), (frozen, 5)):
        (f,) = rec.faults
        assert f.kind == BENCHMARK_FAULTS[c]["kind"] and f.mode == BENCHMARK_FAULTS[c]["mode"]
        assert 0.2 <= f.onset <= 0.3
        k0 = round(f.onset * FS)
        assert (rec.labels[:k0] == 0).all() and (rec.labels[k0:] == c).all()
    # Same seed: same noise, so the healthy parts of the runs are identical.
    k0 = round(sensor.faults[0].onset * FS)
    np.testing.assert_array_equal(healthy.y[:k0], sensor.y[:k0])
    again = closed_loop_records(
        MOTOR, FS, seeds=(5000,), classes=(5,), duration=0.6, onset_range=(0.2, 0.3)
    )
    np.testing.assert_array_equal(again[0].y, frozen.y)
    both = closed_loop_records(
        MOTOR,
        FS,
        seeds=(5000,),
        classes=(0, 2),
        duration=0.6,
        onset_range=(0.2, 0.3),
        reconfigured=True,
    )
    assert len(both) == 3  # healthy once, the sensor fault without and with reconfiguration
    assert both[2].meta["policy"] == "ClassPolicy" and both[1].meta["policy"] != "ClassPolicy"


def test_learned_diagnoser_runs_in_the_response_benchmark():
    kw = {"classes": (0, 5), "duration": 0.6, "onset_range": (0.2, 0.3)}
    recs = (
        closed_loop_records(MOTOR, FS, seeds=(5000, 5001), **kw),
        closed_loop_records(MOTOR, FS, seeds=(5100,), **kw),
    )
    common = {
        "params": {"n_neighbors": 3},
        "seeds": (5000, 5001),
        "heldout_seeds": (5100,),
        "decide": "window",
        "onset_delays": None,
    }
    dropped = learned_diagnoser("knn", MOTOR, FS, straddle="drop", records=recs, **common)[1]
    # 0.6 s records, 0.1 s windows: the one straddling window of a faulty run dropped,
    # and kept by the default rule (labelled by its last sample).
    assert dropped["train_windows"] == 6 + 6 + 6 + 6 - 2
    d, info = learned_diagnoser("knn", MOTOR, FS, records=recs, **common, **kw)
    assert info["train_windows"] == 6 + 6 + 6 + 6
    assert info["heldout_windows"] == dropped["heldout_windows"] == 6 + 6 - 1
    assert isinstance(d, WindowDiagnoser)
    assert (d.window, d.hop, d.confirm) == (200, 20, 3)
    assert info["channels"] == list(CHANNELS + INPUTS)
    assert info["train_records"] == 4 and info["heldout_records"] == 2
    assert 0.0 <= info["heldout_accuracy"] <= 1.0 and info["train_time_s"] > 0.0
    # The onset lag is the held-out isolation lag (the largest; one record of class 5).
    assert set(info["onset_lag"]) == {5} and d.onset_lag == info["onset_lag"]
    assert info["heldout_isolation_delay_s"][5] == info["onset_lag"][5] / FS
    rows = run_response_benchmark(
        seeds=(0,), quick=True, motor=MOTOR, fs=FS, classes=(0, 5), diagnosers={"knn": d}
    )
    mine = [r for r in rows if r["diagnoser"] == "knn"]
    assert sorted((r["fault_class"], r["arm"]) for r in mine) == [
        (0, "none"),
        (0, "reconfigure"),
        (5, "none"),
        (5, "reconfigure"),
    ]
    assert "| knn |" in response_table(rows)
    frozen = next(r for r in mine if r["fault_class"] == 5 and r["arm"] == "none")
    # A frozen reading has a zero-variance window: isolated once a window is all frozen,
    # and reported after confirm - 1 more decisions.
    assert 0.0 <= frozen["isolation_delay"] <= (d.window + (d.confirm - 1) * d.hop) / FS
    assert frozen["compute_inference_median_us"] > 0.0
    healthy = next(r for r in mine if r["fault_class"] == 0 and r["arm"] == "none")
    assert math.isinf(healthy["detection_delay"])
