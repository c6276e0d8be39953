"""Observer banks (DOS, GOS): stacking, structured residuals and their fault signatures."""

from __future__ import annotations

import control
import numpy as np
import pytest
from sklearn.base import clone
from sklearn.exceptions import NotFittedError

from fdi.exceptions import ParameterError, ShapeError
from fdi.faults import Fault
from fdi.plants.dc_motor import DCMotor
from fdi.plants.three_tank import ThreeTank
from fdi.residuals.banks import (
    DedicatedObserverScheme,
    GeneralizedObserverScheme,
    SensorSignature,
)
from fdi.residuals.base import record_signals
from fdi.residuals.luenberger import DEFAULT_BANDWIDTH_FRACTION, LuenbergerObserver
from fdi.simulate import simulate

FS = 2000.0
SCHEMES = [DedicatedObserverScheme, GeneralizedObserverScheme]
#: Noiseless residuals predicted insensitive must stay at the numerical floor
#: (relative to the channel's rated value); sensitive ones must rise above
#: DETECT, three orders of magnitude higher (the weakest sensitive residual of
#: the motor, dos[current]:speed under a 5 % current bias, reaches 4.3e-4).
FLOOR, DETECT = 1e-9, 1e-6


def _bank(cls, **kw):
    return cls(fs=FS, bandwidth_hz=50.0, **kw).fit(DCMotor())


def _rated(bank):
    rated = DCMotor().rated
    return np.array([rated[name.split(":")[1]] for name in bank.residual_names_])


# ----------------------------------------------------------------- structure
def test_residual_names_and_observer_outputs():
    dos = _bank(DedicatedObserverScheme)
    assert dos.residual_names_ == (
        "dos[current]:current",
        "dos[current]:speed",
        "dos[speed]:current",
        "dos[speed]:speed",
    )
    assert dos.observer_outputs_ == (("current",), ("speed",))
    gos = _bank(GeneralizedObserverScheme)
    assert gos.residual_names_ == (
        "gos[~current]:current",
        "gos[~current]:speed",
        "gos[~speed]:current",
        "gos[~speed]:speed",
    )
    assert gos.observer_outputs_ == (("speed",), ("current",))
    assert gos.form_.F.shape == (4, 4)
    assert gos.form_.H.shape == (4, 4)


@pytest.mark.parametrize("cls", SCHEMES)
def test_sub_observers_equal_single_luenberger_observers(cls):
    # Each block is an ordinary observer driven by its outputs: the residual on a
    # driving output equals that of a LuenbergerObserver on those outputs alone.
    rec = simulate(DCMotor(), duration=0.5, fs=FS, snr_db=30.0, seed=4)
    bank = _bank(cls)
    U, Y = record_signals(rec, bank.model_)
    R = bank.residuals(U, Y)
    for i, used in enumerate(bank.observer_outputs_):
        single = LuenbergerObserver(fs=FS, bandwidth_hz=50.0, outputs=list(used)).fit(DCMotor())
        cols = [bank.model_.outputs.index(o) for o in used]
        np.testing.assert_allclose(bank.L_[i][:, cols], single.L_, rtol=1e-12, atol=0)
        others = [j for j in range(len(bank.model_.outputs)) if j not in cols]
        assert np.all(bank.L_[i][:, others] == 0.0)
        Us, Ys = record_signals(rec, single.model_)
        Rs = single.residuals(Us, Ys)
        names = [f"{bank._scheme}[{bank._label(bank.model_.outputs, i)}]:{o}" for o in used]
        got = R[:, [bank.residual_names_.index(n) for n in names]]
        rated = np.array([DCMotor().rated[o] for o in used])
        np.testing.assert_allclose(got, Rs, rtol=1e-8, atol=FLOOR * np.max(rated))
        np.testing.assert_allclose(np.sort(np.abs(bank.poles_[i])), np.sort(np.abs(single.poles_)))


@pytest.mark.parametrize("cls", SCHEMES)
def test_bank_batch_equals_looped_update(cls):
    rec = simulate(DCMotor(), duration=1.0, fs=FS, snr_db=30.0, seed=5)
    bank = _bank(cls)
    U, Y = record_signals(rec, bank.model_)
    R = bank.residuals(U, Y)
    assert R.shape == (U.shape[0], 4)
    bank.reset()
    R_loop = np.array([bank.update(u, y) for u, y in zip(U, Y, strict=True)])
    np.testing.assert_allclose(R, R_loop, rtol=1e-10, atol=1e-10 * np.max(np.abs(R_loop)))
    assert np.min(np.std(R, axis=0) / _rated(bank)) > 1e-3  # not a comparison of zeros


@pytest.mark.parametrize("cls", SCHEMES)
def test_bank_healthy_noiseless_residuals_are_zero(cls):
    rec = simulate(DCMotor(), duration=1.0, fs=FS, seed=6)
    bank = _bank(cls)
    R = bank.residuals(*record_signals(rec, bank.model_))
    assert np.all(np.abs(R) <= FLOOR * _rated(bank))


def test_bank_lost_sample_gives_nan_then_recovers():
    rec = simulate(DCMotor(), duration=0.5, fs=FS, seed=6)
    bank = _bank(DedicatedObserverScheme)
    U, Y = record_signals(rec, bank.model_)
    Y = Y.copy()
    Y[100, 0] = np.nan
    bank.reset()
    R = np.array([bank.update(u, y) for u, y in zip(U, Y, strict=True)])
    assert np.all(np.isnan(R[100]))
    assert np.all(np.isfinite(np.delete(R, 100, axis=0)))
    assert np.all(np.abs(np.delete(R, 100, axis=0)) <= FLOOR * _rated(bank))
    np.testing.assert_array_equal(bank.residuals(U, Y), R)


# ----------------------------------------------------------------- signature
def test_signature_matrices():
    dos = _bank(DedicatedObserverScheme).signature()
    assert isinstance(dos, SensorSignature)
    assert dos.columns == ("current", "speed")
    # rows: dos[current]:current, dos[current]:speed, dos[speed]:current, dos[speed]:speed
    np.testing.assert_array_equal(dos.values, [[1, 0], [1, 1], [1, 1], [0, 1]])
    assert dos["dos[speed]:current", "speed"] is True
    assert dos["dos[speed]:speed", "current"] is False
    assert dos.to_dict()["dos[current]:current"] == {"current": True, "speed": False}
    gos = _bank(GeneralizedObserverScheme).signature()
    # rows: gos[~current]:current, gos[~current]:speed, gos[~speed]:current, gos[~speed]:speed
    np.testing.assert_array_equal(gos.values, [[1, 1], [0, 1], [1, 0], [1, 1]])
    np.testing.assert_array_equal(gos.column("speed"), [True, True, False, True])
    with pytest.raises(KeyError):
        gos["gos[~speed]:torque", "speed"]
    with pytest.raises(KeyError):
        gos.column("torque")


@pytest.mark.parametrize("cls", SCHEMES)
@pytest.mark.parametrize("sensor", ["speed", "current"])
def test_sensor_bias_pattern_matches_signature(cls, sensor):
    onset = 0.5
    fault = Fault(kind="sensor", target=sensor, mode="bias", magnitude=0.05, onset=onset)
    rec = simulate(DCMotor(), duration=1.0, fs=FS, faults=[fault], seed=7)
    bank = _bank(cls)
    R = bank.residuals(*record_signals(rec, bank.model_))
    k = int(onset * FS)
    rel = np.max(np.abs(R), axis=0) / _rated(bank)
    rel_before = np.max(np.abs(R[:k]), axis=0) / _rated(bank)
    expected = bank.signature().column(sensor)
    assert np.all(rel_before <= FLOOR)
    np.testing.assert_array_equal(rel > DETECT, expected)
    assert np.all(rel[~expected] <= FLOOR)
    if cls is GeneralizedObserverScheme:
        # The observer that excludes the faulty sensor is quiet on the other output.
        other = "current" if sensor == "speed" else "speed"
        quiet = bank.residual_names_.index(f"gos[~{sensor}]:{other}")
        assert rel[quiet] <= FLOOR
        # ... and its residual on the faulty sensor is the bias itself.
        own = bank.residual_names_.index(f"gos[~{sensor}]:{sensor}")
        bias = 0.05 * DCMotor().rated[sensor]
        np.testing.assert_allclose(R[k:, own], bias, rtol=0, atol=FLOOR * DCMotor().rated[sensor])


def _three_tank_data(seed):
    """Data from the three-tank's own linear model (python-control), a sensor bias added later."""
    sys = ThreeTank().state_space(1.0)
    rng = np.random.default_rng(seed)
    n = 600
    U = np.repeat(rng.uniform(-2e-5, 2e-5, size=(n // 50, 2)), 50, axis=0)
    x0 = np.linalg.solve(np.eye(3) - sys.A, sys.B @ U[0])  # at rest under the first input
    resp = control.forced_response(sys, U=U.T, X0=x0)  # signals x time
    return sys, U, np.asarray(resp.outputs).T


@pytest.mark.parametrize("cls", SCHEMES)
@pytest.mark.parametrize("sensor", [0, 1, 2])
def test_three_outputs_pattern_matches_signature(cls, sensor):
    sys, U, Y = _three_tank_data(seed=8)
    bank = cls(bandwidth_hz=0.02).fit(sys)
    assert len(bank.residual_names_) == 9
    bias = np.zeros_like(Y)
    bias[300:, sensor] = 0.01  # 1 cm
    R0 = bank.residuals(U, Y)
    R = bank.residuals(U, Y + bias)
    scale = np.max(np.abs(Y))
    assert np.max(np.abs(R0)) <= FLOOR * scale
    effect = np.max(np.abs(R - R0), axis=0)
    expected = bank.signature().column(sys.output_labels[sensor])
    np.testing.assert_array_equal(effect > DETECT * 0.01, expected)
    assert np.all(effect[~expected] <= FLOOR * 0.01)


# -------------------------------------------------------------------- errors
def _hidden_state_system():
    # Two decoupled states, one per output: either output alone misses a state.
    return control.ss(
        np.diag([0.9, 0.8]), np.eye(2), np.eye(2), np.zeros((2, 2)), 0.01,
        inputs=["u1", "u2"], outputs=["ya", "yb"], states=["a", "b"],
    )  # fmt: skip


def test_dos_unobservable_subset_names_it():
    with pytest.raises(
        ParameterError, match=r"unobservable for the DOS observer ya \(outputs used: ya\)"
    ):
        DedicatedObserverScheme(poles=[-1.0, -2.0]).fit(_hidden_state_system())


def test_gos_unobservable_subset_names_it():
    with pytest.raises(
        ParameterError, match=r"unobservable for the GOS observer ~ya \(outputs used: yb\)"
    ):
        GeneralizedObserverScheme(poles=[-1.0, -2.0]).fit(_hidden_state_system())


def test_lmi_unobservable_subset_names_it():
    # The hidden mode (0.8 or 0.9) cannot be pushed below decay = 0.5 by either output alone.
    with pytest.raises(
        ParameterError,
        match=r"infeasible.*unobservable \(rank 1 < 2\).*\(for the DOS observer ya \(outputs",
    ):
        DedicatedObserverScheme(design="lmi", decay=0.5).fit(_hidden_state_system())


def test_gos_needs_two_outputs():
    with pytest.raises(ParameterError, match=r"at least 2 outputs .*found 1"):
        GeneralizedObserverScheme(fs=FS, bandwidth_hz=50.0, outputs=["speed"]).fit(DCMotor())


def test_dos_with_one_output_is_one_observer():
    dos = DedicatedObserverScheme(fs=FS, bandwidth_hz=50.0, outputs=["speed"]).fit(DCMotor())
    assert dos.residual_names_ == ("dos[speed]:speed",)


@pytest.mark.parametrize("cls", SCHEMES)
@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"poles": [-1.0, -2.0], "bandwidth_hz": 5.0}, r"exactly one of poles and .*found both"),
        ({"poles": [-1.0]}, r"expected 2 \(one per state\) but found 1"),
        ({"bandwidth_hz": 5.0, "outputs": ["torque"]}, r"Unknown output 'torque'"),
        ({"design": "lmi"}, r"design='lmi' needs decay"),
    ],
)
def test_bank_design_errors(cls, params, match):
    with pytest.raises(ParameterError, match=match):
        cls(fs=FS, **params).fit(DCMotor())


@pytest.mark.parametrize("cls", SCHEMES)
def test_bank_lmi_design(cls):
    bank = cls(fs=FS, design="lmi", decay=0.5, gain_bound=10.0).fit(DCMotor())
    for L, poles in zip(bank.L_, bank.poles_, strict=True):
        assert np.max(np.abs(poles)) <= 0.5
        assert np.linalg.norm(L, 2) <= 10.0


@pytest.mark.parametrize("cls", SCHEMES)
def test_bank_fit_and_shape_errors(cls):
    bank = cls(fs=FS, bandwidth_hz=50.0)
    assert clone(bank).get_params() == bank.get_params()
    with pytest.raises(NotFittedError, match="not fitted"):
        bank.signature()
    with pytest.raises(NotFittedError, match="not fitted"):
        bank.residuals(np.zeros((3, 2)), np.zeros((3, 2)))
    with pytest.raises(ParameterError, match=r"fs is required .*continuous StateSpace"):
        cls(bandwidth_hz=5.0).fit(DCMotor("ctms").state_space())
    bank.fit(DCMotor())
    with pytest.raises(ShapeError, match=r"dimensions of Y; expected \(n_samples, 2\)"):
        bank.residuals(np.zeros((3, 2)), np.zeros((3, 4)))
    with pytest.raises(ShapeError, match=r"dimensions of y; expected \(2,\) but found \(4,\)"):
        bank.update(np.zeros(2), np.zeros(4))


@pytest.mark.parametrize("cls", SCHEMES)
def test_bank_default_bandwidth_is_the_luenberger_default(cls):
    bank = cls(fs=FS).fit(DCMotor())
    assert bank.bandwidth_hz_ == pytest.approx(DEFAULT_BANDWIDTH_FRACTION * FS)
    explicit = cls(fs=FS, bandwidth_hz=DEFAULT_BANDWIDTH_FRACTION * FS).fit(DCMotor())
    for a, b in zip(bank.L_, explicit.L_, strict=True):
        np.testing.assert_allclose(a, b)
