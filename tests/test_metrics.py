"""Detection/classification metrics and the reference (known-signature LLR) detector."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sklearn.metrics import f1_score

from fdi.exceptions import ParameterError, ShapeError
from fdi.faults import Fault
from fdi.metrics import (
    classification_summary,
    detection_delay,
    false_alarm_rate,
    first_detection,
    isolation_accuracy,
    missed_detection_rate,
    model_flops,
    window_error_rates,
)
from fdi.plants import DCMotor
from fdi.reference import reference_detector
from fdi.simulate import simulate


def test_detection_delay_and_misses():
    a = np.zeros(100, bool)
    a[[10, 57, 58]] = True
    assert detection_delay(a, 50, fs=10.0) == pytest.approx(0.7)
    assert detection_delay(a, 59, fs=10.0) == math.inf
    assert missed_detection_rate([a, a, np.zeros(100, bool)], [50, 59, 0]) == pytest.approx(2 / 3)
    with pytest.raises(ParameterError, match=r"onset must be a sample index in \[0, 100\)"):
        detection_delay(a, 100, fs=10.0)
    with pytest.raises(ShapeError, match="alarms must be 1-D"):
        detection_delay(np.zeros((3, 2)), 0, fs=1.0)


def test_false_alarm_rate_per_sample_and_per_hour():
    a = np.zeros(7200, bool)
    a[[100, 101, 102, 5000]] = True
    labels = np.zeros(7200, int)
    labels[6000:] = 2
    a[6500] = True  # during the fault: not a false alarm
    far = false_alarm_rate(a, labels, fs=1.0)
    assert far["per_sample"] == pytest.approx(4 / 6000)
    assert far["per_hour"] == pytest.approx(2 / (6000 / 3600))  # two alarm events
    with pytest.raises(ParameterError, match="needs healthy samples"):
        false_alarm_rate(a, np.ones(7200), fs=1.0)


def test_classification_summary_matches_sklearn_and_isolation_accuracy():
    yt = np.array([0, 0, 1, 1, 2, 2, 3, 3])
    yp = np.array([0, 1, 1, 1, 2, 3, 3, 3])
    s = classification_summary(yt, yp)
    assert s["accuracy"] == pytest.approx(6 / 8)
    assert s["f1_macro"] == pytest.approx(f1_score(yt, yp, average="macro"))
    assert s["confusion"][0] == [1, 1, 0, 0]
    assert isolation_accuracy(yt, yp, yt > 0) == pytest.approx(5 / 6)
    assert math.isnan(isolation_accuracy(yt, yp, np.zeros(8, bool)))


def test_model_flops_is_eq_12():
    # Table 3's shallow network: 5 inputs, 10 hidden, 4 outputs.
    assert model_flops([(5, 10), (10, 4)]) == 5 * 10 + 10 + 10 * 4 + 4
    with pytest.raises(ParameterError, match="layer sizes must be >= 1"):
        model_flops([(0, 3)])


@pytest.fixture(scope="module")
def motor():
    return DCMotor()


def test_reference_detector_keeps_its_false_alarm_bound(motor):
    f = Fault(kind="sensor", target="speed", mode="bias", magnitude=0.01, onset=0.5)
    exceed = []
    for seed in range(6):
        kw = dict(duration=2.0, fs=2000.0, snr_db=30.0, seed=seed)
        h, x = simulate(motor, **kw), simulate(motor, faults=[f], **kw)
        res = reference_detector(h, x, measured=h)  # test healthy data against the signature
        k0 = 1000
        exceed.append(np.mean(res.llr[k0:] > res.bound[k0:]))
    assert np.mean(exceed) < 3e-3


def test_reference_detector_detects_small_faults_fast(motor):
    f = Fault(kind="sensor", target="speed", mode="bias", magnitude=0.02, onset=0.5)
    kw = dict(duration=2.0, fs=2000.0, snr_db=30.0, seed=1)
    res = reference_detector(simulate(motor, **kw), simulate(motor, faults=[f], **kw))
    assert 0 <= res.delay < 0.05
    assert res.alarm_index >= 1000
    with pytest.raises(ParameterError, match="must carry at least one fault"):
        reference_detector(simulate(motor, **kw), simulate(motor, **kw))


# ------------------------------------------------- the k-consecutive rule and window rates
def test_first_detection_one_and_k_consecutive():
    a = np.array([0, 1, 0, 1, 1, 1, 0, 1])
    assert first_detection(a) == 1
    assert first_detection(a, 2) == 1  # from sample 2 the first alarm is sample 3
    assert first_detection(a, consecutive=3) == 3
    assert first_detection(a, 4, consecutive=3) is None
    assert first_detection(a, consecutive=9) is None
    assert detection_delay(a, 2, 10.0, consecutive=3) == pytest.approx(0.1)
    assert detection_delay(a, 0, 10.0, consecutive=4) == math.inf


def test_first_detection_errors():
    with pytest.raises(ParameterError, match="consecutive must be an int >= 1; found 0"):
        first_detection([0, 1], consecutive=0)
    with pytest.raises(ShapeError, match="alarms must be 1-D"):
        first_detection(np.zeros((2, 2)))


def test_window_error_rates_are_per_window():
    pred = np.array([0, 1, 0, 2, 0, 3])
    lab = np.array([0, 0, 0, 2, 1, 1])
    rates = window_error_rates(pred, lab)
    assert rates["false_alarm_rate"] == pytest.approx(1 / 3)
    assert rates["missed_detection_rate"] == pytest.approx(1 / 3)
    assert math.isnan(window_error_rates([1, 2], [1, 1])["false_alarm_rate"])
    with pytest.raises(ShapeError, match=r"labels must have the shape of predicted \(2,\)"):
        window_error_rates([0, 1], [0, 1, 1])
