"""Fault signature matrices, structured-residual isolation and isolability reports."""

from __future__ import annotations

from typing import Any

import control
import numpy as np
import pytest
import scipy.linalg
import scipy.signal
from sklearn.exceptions import NotFittedError

from fdi.exceptions import ParameterError, ShapeError
from fdi.faults import Fault
from fdi.isolation import (
    NO_ALARM,
    UNKNOWN,
    UNKNOWN_CLASS,
    Isolator,
    SignatureMatrix,
    isolability_report,
    isolate,
    isolate_class,
)
from fdi.plants.dc_motor import DCMotor
from fdi.residuals.base import DiscreteModel, LinearForm, LinearResidualGenerator, record_signals
from fdi.simulate import simulate
from fdi.structural import StructuralModel

FS = 2000.0


# --------------------------------------------------------------- a DC-motor observer scheme
class DedicatedObservers(LinearResidualGenerator):
    """Dedicated observer scheme built here (no other module's generators are imported).

    Observer ``A`` reads the current sensor only, observer ``B`` the speed sensor
    only (gains from ``control.place``); each gives the output errors
    ``r = y - C x_hat`` of both sensors.
    """

    def __init__(self, fs: float = FS, poles: tuple[float, float] = (0.3, 0.4)) -> None:
        self.fs = fs
        self.poles = poles

    def fit(self, plant: Any, U: Any = None, Y: Any = None) -> DedicatedObservers:
        self._fit_model(plant, self.fs, None, None)
        self.residual_names_ = ("A_current", "A_speed", "B_current", "B_speed")
        return self

    def _design(self, model: DiscreteModel) -> LinearForm:
        A, B, C, D = model.A, model.B, model.C, model.D
        nx, ny = A.shape[0], C.shape[0]
        Fs, Gs = [], []
        for j in range(ny):
            Cj, Dj = C[j : j + 1], D[j : j + 1]
            L = control.place(A.T, Cj.T, list(self.poles)).T  # (nx, 1)
            Gy = np.zeros((nx, ny))
            Gy[:, j] = L[:, 0]
            Fs.append(A - L @ Cj)
            Gs.append(np.hstack([B - L @ Dj, Gy]))
        out = np.hstack([-D, np.eye(ny)])
        return LinearForm(
            scipy.linalg.block_diag(*Fs),
            np.vstack(Gs),
            scipy.linalg.block_diag(-C, -C),
            np.vstack([out, out]),
            scipy.linalg.block_diag(A, A),
            np.vstack([B, B]),
        )

    def initial_state(self, u0: np.ndarray, y0: np.ndarray) -> np.ndarray:
        m = self.model_
        x = np.linalg.solve(np.eye(m.nx) - m.A, m.B @ u0)  # the model at rest under u0
        return np.concatenate([x, x])


# Rows A_current, A_speed, B_current, B_speed; columns current, speed, voltage (by hand:
# observer A never sees the speed sensor, so A_current ignores a speed fault; likewise
# B_speed ignores a current fault; every residual sees a wrong command).
DOS = np.array([[1, 0, 1], [1, 1, 1], [1, 1, 1], [0, 1, 1]])
DOS_FAULTS = ("current", "speed", "voltage")
DOS_CLASSES = {"current": "sensor", "speed": "sensor", "voltage": "actuator"}


@pytest.fixture(scope="module")
def observers() -> DedicatedObservers:
    return DedicatedObservers().fit(DCMotor())


@pytest.fixture(scope="module")
def paired_runs(observers: DedicatedObservers) -> dict[str, tuple[np.ndarray, np.ndarray, float]]:
    """Residuals of noise-free paired runs: fault -> (R_faulty, R_healthy, fault size)."""
    motor = DCMotor()
    common: dict[str, Any] = {"duration": 0.5, "fs": FS, "seed": 11}
    healthy = simulate(motor, **common)
    U, Y = record_signals(healthy, observers.model_)
    R_h = observers.residuals(U, Y)
    specs = {
        "current": Fault(kind="sensor", target="current", mode="bias", magnitude=0.05, onset=0.1),
        "speed": Fault(kind="sensor", target="speed", mode="bias", magnitude=-0.04, onset=0.1),
        "voltage": Fault(kind="actuator", target="drive", mode="bias", magnitude=0.05, onset=0.1),
    }
    out = {}
    for name, fault in specs.items():
        rec = simulate(motor, faults=[fault], **common)
        Uf, Yf = record_signals(rec, observers.model_)
        if fault.kind == "sensor":
            col = rec.channels.index(fault.target)
            size = float(rec.y[-1, col] - healthy.y[-1, col])  # the bias as injected
        else:
            size = fault.value * motor.params.V_rated  # fraction of the rated voltage
        out[name] = (observers.residuals(Uf, Yf), R_h, size)
    return out


# --------------------------------------------------------------- isolate
def dos_signature() -> SignatureMatrix:
    return SignatureMatrix(
        DOS,
        ("A_current", "A_speed", "B_current", "B_speed"),
        DOS_FAULTS,
        classes=DOS_CLASSES,
    )


def test_gos_by_hand_isolates_the_three_patterns() -> None:
    # Generalised observer scheme, two sensors: residual "no_current" comes from an
    # observer that ignores the current sensor, "no_speed" from one that ignores speed.
    S = SignatureMatrix(
        [[0, 1, 1], [1, 0, 1]],
        ("no_current", "no_speed"),
        DOS_FAULTS,
        classes=DOS_CLASSES,
    )
    assert isolate([0, 1], S) == 0  # only the observer that uses the current: current
    assert isolate([1, 0], S) == 1
    assert isolate([1, 1], S) == 2  # both: the command
    assert isolate([0, 0], S) == NO_ALARM
    batch = isolate(np.array([[0, 1], [1, 0], [1, 1], [0, 0]], dtype=bool), S)
    np.testing.assert_array_equal(batch, [0, 1, 2, NO_ALARM])
    np.testing.assert_array_equal(isolate_class([[0, 1], [1, 0], [1, 1], [0, 0]], S), [2, 2, 1, 0])
    np.testing.assert_array_equal(S.labels(batch), ["current", "speed", "voltage", "none"])


def test_isolate_nearest_column_and_ties() -> None:
    S = dos_signature()
    # Columns: current 1110, speed 0111, voltage 1111.
    assert isolate([1, 1, 1, 0], S) == 0  # exact
    assert isolate([1, 1, 0, 0], S) == 0  # distances 1, 3, 2
    assert isolate([0, 0, 1, 1], S) == 1  # distances 3, 1, 2
    assert isolate([0, 1, 1, 0], S) == UNKNOWN  # distances 1, 1, 2: a tie
    assert isolate([1, 1, 0, 0], S, max_distance=0) == UNKNOWN
    assert isolate([1, 1, 1, 0], S, max_distance=0) == 0
    # The tie is between two sensor faults: the class is still known.
    assert isolate_class([0, 1, 1, 0], S) == 2
    assert isolate_class([1, 1, 1, 1], S) == 1
    # 1001: current 1110 is 3 away, speed 0111 is 3 away, voltage 1111 is 2 away.
    assert isolate([1, 0, 0, 1], S) == 2
    # A tie between classes: 0110 with a matrix where current is an actuator fault.
    S2 = SignatureMatrix(DOS, None, DOS_FAULTS, classes={"current": 1, "speed": 2, "voltage": 1})
    assert isolate_class([0, 1, 1, 0], S2) == UNKNOWN_CLASS
    assert S.labels(UNKNOWN) == "unknown"


def test_isolate_ignores_undetectable_columns() -> None:
    S = SignatureMatrix([[1, 0], [0, 0]], None, ("seen", "unseen"))
    assert isolate([0, 1], S) == 0  # the only detectable fault, at distance 2
    assert isolate([0, 1], S, max_distance=1) == UNKNOWN
    S0 = SignatureMatrix([[0], [0]])
    assert isolate([1, 0], S0) == UNKNOWN
    np.testing.assert_array_equal(S0.detectable(), [False])


def test_isolator_latch_and_batch_equal_streaming() -> None:
    S = dos_signature()
    alarms = np.array(
        [[0, 0, 0, 0], [1, 0, 0, 0], [1, 1, 0, 0], [1, 1, 1, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    )
    latched = Isolator(S)
    stream = [latched.update(a) for a in alarms]
    # The latched pattern grows 1000, 1100, 1110, 1110, then 1111 (voltage).
    assert stream == [NO_ALARM, 0, 0, 0, 0, 2]
    np.testing.assert_array_equal(latched.run(alarms), stream)
    latched.reset()
    assert latched.update([0, 0, 0, 0]) == NO_ALARM
    plain = Isolator(S, latch=False)
    stream = [plain.update(a) for a in alarms]
    # 0010 alone: current 2, speed 2, voltage 3 -> tie; 0001: speed at distance 2.
    assert stream == [NO_ALARM, 0, 0, 0, UNKNOWN, 1]
    np.testing.assert_array_equal(plain.run(alarms), stream)
    by_class = Isolator(S, output="class")
    np.testing.assert_array_equal(by_class.run(alarms), [0, 2, 2, 2, 2, 1])


def test_isolate_vectorised_equals_row_by_row() -> None:
    S = dos_signature()
    rng = np.random.default_rng(5)
    A = rng.integers(0, 2, size=(300, 4))
    batch = isolate(A, S)
    rows = [isolate(a, S) for a in A]
    np.testing.assert_array_equal(batch, rows)
    np.testing.assert_array_equal(isolate_class(A, S), [isolate_class(a, S) for a in A])


# --------------------------------------------------------------- from_model
def hand_form() -> LinearForm:
    """Three decoupled first-order filters of w = [u, y1, y2]."""
    F = np.diag([0.5, 0.8, 0.5])
    G = np.array([[0.2, 1.0, 0.0], [0.3, 0.0, 1.0], [0.0, 1.0, 0.0]])
    H = np.eye(3)
    # r3 = xi3 - 2 y1 has DC gain 1/(1 - 0.5) - 2 = 0 from y1 but reacts at high frequency.
    J = np.array([[0.0, 0.5, 0.0], [0.0, 0.0, -1.0], [0.0, -2.0, 0.0]])
    return LinearForm(F, G, H, J, F, G[:, :1])


HAND_DIRECTIONS = {"a": 0, "s1": 1, "s2": 2, "both": [0.0, 1.0, 1.0]}


def test_from_model_on_a_hand_form_dc() -> None:
    S = SignatureMatrix.from_model(hand_form(), HAND_DIRECTIONS)
    assert S.faults == ("a", "s1", "s2", "both") and S.residuals == ("r1", "r2", "r3")
    np.testing.assert_array_equal(S.matrix, [[1, 1, 0, 1], [1, 0, 1, 1], [0, 0, 0, 0]])
    # Hand values: G[i, k] / (1 - F_ii) + J[i, k].
    assert S.gains is not None
    np.testing.assert_allclose(S.gains[0], [0.4, 2.5, 0.0, 2.5], atol=1e-12)
    np.testing.assert_allclose(S.gains[1], [1.5, 0.0, 4.0, 4.0], atol=1e-12)
    # Oracle: scipy's transfer polynomials (ss2tf) evaluated at z = 1 by freqz.
    for j, d in enumerate(_hand_vectors()):
        for i in range(3):
            _, h = _freqz(hand_form(), d, i, np.array([0.0]))
            assert S.gains[i, j] == pytest.approx(float(np.real(h[0])), abs=1e-12)


def _hand_vectors() -> list[np.ndarray]:
    return [np.eye(3)[0], np.eye(3)[1], np.eye(3)[2], np.array([0.0, 1.0, 1.0])]


def _freqz(f: LinearForm, d: np.ndarray, i: int, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    num, den = scipy.signal.ss2tf(f.F, f.G @ d[:, None], f.H[i : i + 1], f.J[i : i + 1] @ d)
    return scipy.signal.freqz(num[0], den, worN=w)


def test_from_model_on_a_hand_form_hinf() -> None:
    S = SignatureMatrix.from_model(hand_form(), HAND_DIRECTIONS, method="hinf")
    # r3 reacts to y1 at high frequency: 1/(-1 - 0.5) - 2 at z = -1, |.| = 8/3.
    np.testing.assert_array_equal(S.matrix, [[1, 1, 0, 1], [1, 0, 1, 1], [0, 1, 0, 1]])
    assert S.gains is not None
    w = np.linspace(0.0, np.pi, 20001)
    for j, d in enumerate(_hand_vectors()):
        for i in range(3):
            _, h = _freqz(hand_form(), d, i, w)
            # These first-order peaks sit at theta = 0 or pi, both on the grid.
            assert S.gains[i, j] == pytest.approx(float(np.abs(h).max()), rel=1e-9, abs=1e-12)
    assert S.gains[2, 1] == pytest.approx(8.0 / 3.0, rel=1e-12)


def test_from_model_dedicated_observers_match_hand_structure(
    observers: DedicatedObservers,
) -> None:
    directions = {"current": "current", "speed": "speed", "voltage": "voltage"}
    for method in ("dc", "hinf"):
        S = SignatureMatrix.from_model(observers, directions, method=method, classes=DOS_CLASSES)
        assert S.residuals == observers.residual_names_
        assert S.agrees_with(dos_signature()), S.differences(dos_signature())
    assert S.classes == {"current": 2, "speed": 2, "voltage": 1}


def test_dynamic_plant_direction_equals_the_command_convention(
    observers: DedicatedObservers,
) -> None:
    # An unrecorded extra load torque acts through the plant: direction [0, 0, G_load(z)].
    # For a generator consistent with the model this equals a fault on the recorded
    # load input, whose direction is -e_load (the plant gets u + f, the generator u).
    m = observers.model_
    G_load = control.ss(
        m.A,
        m.B[:, [1]],
        np.vstack([np.zeros((2, 2)), m.C]),
        np.vstack([np.zeros((2, 1)), m.D[:, [1]]]),
        m.dt,
    )
    S_dyn = SignatureMatrix.from_model(observers, {"extra_load": G_load})
    S_cmd = SignatureMatrix.from_model(observers, {"extra_load": "load"})
    assert S_dyn.gains is not None and S_cmd.gains is not None
    np.testing.assert_allclose(S_dyn.gains, S_cmd.gains, rtol=1e-7, atol=1e-12)
    assert S_dyn.agrees_with(S_cmd)


# --------------------------------------------------------------- from_simulation
def test_from_simulation_agrees_with_from_model_noise_free(
    observers: DedicatedObservers, paired_runs: dict[str, tuple[np.ndarray, np.ndarray, float]]
) -> None:
    sets = {k: (rf, rh) for k, (rf, rh, _) in paired_runs.items()}
    directions = {k: k for k in paired_runs}
    names = observers.residual_names_
    final = SignatureMatrix.from_simulation(sets, statistic="final", residuals=names)
    peak = SignatureMatrix.from_simulation(sets, statistic="peak", residuals=names)
    dc = SignatureMatrix.from_model(observers, directions, method="dc")
    hinf = SignatureMatrix.from_model(observers, directions, method="hinf")
    assert final.agrees_with(dc), final.differences(dc)
    assert peak.agrees_with(hinf), peak.differences(hinf)
    assert dc.agrees_with(dos_signature())
    # The settled reaction is the DC gain times the injected size (sign conventions:
    # +e for a sensor fault, -e for a fault on the command).
    assert final.gains is not None and dc.gains is not None
    for j, fault in enumerate(final.faults):
        size = paired_runs[fault][2]
        k = dc.faults.index(fault)
        np.testing.assert_allclose(
            final.gains[:, j], dc.gains[:, k] * size, rtol=1e-6, atol=1e-9 * abs(size)
        )


def test_from_simulation_threshold_against_healthy_noise() -> None:
    rng = np.random.default_rng(0)
    R_h = rng.standard_normal((4000, 2))  # unit noise on both residuals
    step = np.zeros((4000, 2))
    step[2000:, 0] = 10.0  # 10 sigma on r1
    step[2000:, 1] = 2.0  # 2 sigma on r2
    sets = {"f": (R_h + step, R_h)}
    S5 = SignatureMatrix.from_simulation(sets, threshold=5.0)
    np.testing.assert_array_equal(S5.matrix, [[1], [0]])
    S1 = SignatureMatrix.from_simulation(sets, threshold=1.0)
    np.testing.assert_array_equal(S1.matrix, [[1], [1]])
    fin = SignatureMatrix.from_simulation(sets, threshold=5.0, statistic="final", tail=0.25)
    assert fin.gains is not None
    np.testing.assert_allclose(fin.gains[:, 0], [10.0, 2.0], rtol=1e-12)


# --------------------------------------------------------------- structural + report
def motor_model() -> StructuralModel:
    return StructuralModel(
        {
            "e1": {"V", "I", "dI", "w"},
            "e2": {"Tm", "I"},
            "e3": {"dw", "T", "w"},
            "e4": {"T", "Tm", "Tl"},
            "e5": {"yi", "I"},
            "e6": {"yw", "w"},
            "e7": {"yT", "T"},
        },
        {"fR": "e1", "fi": "e5", "fw": "e6", "fT": "e7"},
        known={"V", "yi", "yw", "yT"},
        differential={"e8": ("dI", "I"), "e9": ("dw", "w")},
    )


def test_isolability_report_on_fault_diagnosis_toolbox_signatures() -> None:
    S = SignatureMatrix.from_structural(
        motor_model(),
        classes={"fR": "electrical", "fi": "sensor", "fw": "sensor", "fT": "sensor"},
    )
    assert S.residuals == ("MSO1", "MSO2", "MSO3")
    assert {tuple(c) for c in S.matrix.tolist()} == {(0, 0, 1, 1), (1, 1, 1, 0), (1, 1, 0, 1)}
    rep = isolability_report(S)
    assert rep.detectable == ("fR", "fi", "fw", "fT") and rep.undetectable == ()
    assert rep.groups == (("fR", "fi"), ("fw",), ("fT",))
    everything = {
        ("fR", "fi"),
        ("fR", "fw"),
        ("fR", "fT"),
        ("fi", "fw"),
        ("fi", "fT"),
        ("fw", "fT"),
    }
    assert set(rep.isolable_pairs) == everything - {("fR", "fi")}
    assert set(rep.distinguishable_pairs) == everything - {("fR", "fi")}
    np.testing.assert_array_equal(rep.isolability, motor_model().isolability())
    md = rep.to_markdown()
    assert "| fR | - | no | yes | yes |" in md
    assert "Not isolable from each other: {fR, fi}." in md
    # fR (winding) and fi (current sensor) share a column: the class stays unknown.
    assert isolate_class(S.column("fR"), S) == UNKNOWN_CLASS
    assert isolate(S.column("fw"), S) == 2
    assert isolate_class(S.column("fw"), S) == 2
    assert "| *class* | electrical | sensor | sensor | sensor |" in S.to_markdown()


def test_report_directed_isolability_and_undetectable() -> None:
    # a's residuals are a subset of b's: b isolable from a, not the other way round.
    S = SignatureMatrix([[1, 1, 0], [0, 1, 0]], None, ("a", "b", "c"))
    rep = isolability_report(S)
    assert rep.isolability[1, 0] and not rep.isolability[0, 1]
    assert rep.isolable_pairs == ()  # c is undetectable: isolable from nothing
    assert ("a", "b") in rep.distinguishable_pairs
    assert rep.undetectable == ("c",)
    assert "Undetectable: c." in rep.to_markdown()


# --------------------------------------------------------------- errors
def test_signature_matrix_errors() -> None:
    with pytest.raises(ShapeError, match=r"expected \(n_residuals, n_faults\) but found \(3,\)"):
        SignatureMatrix([1, 0, 1])
    with pytest.raises(ShapeError, match="at least one residual and one fault"):
        SignatureMatrix(np.zeros((0, 2)))
    with pytest.raises(ParameterError, match="entries must be 0 or 1"):
        SignatureMatrix([[2, 0]])
    with pytest.raises(ParameterError, match="entries must be 0 or 1"):
        SignatureMatrix([["a", "b"]])
    with pytest.raises(ShapeError, match="Incompatible length of faults; expected 2 names"):
        SignatureMatrix([[1, 0]], faults=("a",))
    with pytest.raises(ParameterError, match="faults must be unique; found duplicates a"):
        SignatureMatrix([[1, 0]], faults=("a", "a"))
    with pytest.raises(TypeError, match="residuals must be a sequence of names"):
        SignatureMatrix([[1, 0]], residuals="r")
    with pytest.raises(TypeError, match="residuals must hold non-empty strings"):
        SignatureMatrix([[1, 0]], residuals=[3])  # type: ignore[list-item]
    with pytest.raises(ParameterError, match="classes names unknown faults z"):
        SignatureMatrix([[1, 0]], classes={"f1": 2, "f2": 2, "z": 1})
    with pytest.raises(ParameterError, match="missing f2"):
        SignatureMatrix([[1, 0]], classes={"f1": 2})
    with pytest.raises(ParameterError, match="must lie in 1-5"):
        SignatureMatrix([[1, 0]], classes={"f1": 0, "f2": 2})
    with pytest.raises(ParameterError, match="Unknown fault class 'healthy'"):
        SignatureMatrix([[1, 0]], classes={"f1": "healthy", "f2": 2})
    with pytest.raises(TypeError, match="must be an int or a class name"):
        SignatureMatrix([[1, 0]], classes={"f1": 2.0, "f2": 2})  # type: ignore[dict-item]
    with pytest.raises(TypeError, match="classes must be a mapping"):
        SignatureMatrix([[1, 0]], classes=[2, 2])  # type: ignore[arg-type]
    with pytest.raises(ShapeError, match=r"gains; expected \(1, 2\) but found \(2,\)"):
        SignatureMatrix([[1, 0]], gains=[1.0, 0.0])
    S = SignatureMatrix([[1, 0]])
    with pytest.raises(ParameterError, match="no fault classes"):
        isolate_class([1], S)
    with pytest.raises(ParameterError, match="Unknown fault 'zz'"):
        S.column("zz")
    with pytest.raises(ParameterError, match="found 7"):
        S.labels([0, 7])
    with pytest.raises(TypeError, match="indices must be integers"):
        S.labels([0.5])
    other = SignatureMatrix([[1, 0]], faults=("f1", "g"))
    with pytest.raises(ParameterError, match="different faults; expected f1, f2 but found f1, g"):
        S.agrees_with(other)
    with pytest.raises(ParameterError, match="different residuals"):
        S.agrees_with(SignatureMatrix([[1, 0]], residuals=("q",)))
    with pytest.raises(TypeError, match="other must be a SignatureMatrix"):
        S.agrees_with([[1, 0]])  # type: ignore[arg-type]
    # Rows and columns are matched by name.
    swapped = SignatureMatrix([[0, 1]], faults=("f2", "f1"))
    assert S.agrees_with(swapped)
    assert S.differences(SignatureMatrix([[1, 1]])) == [("r1", "f2", 0, 1)]


def test_isolate_errors() -> None:
    S = dos_signature()
    with pytest.raises(ShapeError, match=r"expected \(n_samples, 4\) or \(4,\) but found \(3,\)"):
        isolate([1, 0, 1], S)
    with pytest.raises(ParameterError, match="alarms must be 0/1"):
        isolate([1, 0, 1, 2], S)
    with pytest.raises(ParameterError, match="max_distance must be None or an int >= 0"):
        isolate([1, 0, 1, 0], S, max_distance=-1)
    with pytest.raises(TypeError, match="signature must be a SignatureMatrix"):
        isolate([1, 0], [[1, 0]])  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="signature must be a SignatureMatrix"):
        isolate_class([1, 0], [[1, 0]])  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="signature must be a SignatureMatrix"):
        isolability_report([[1, 0]])  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="output must be one of 'fault', 'class'"):
        Isolator(S, output="name").reset()
    with pytest.raises(TypeError, match="latch must be a bool"):
        Isolator(S, latch=1).reset()  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="signature must be a SignatureMatrix"):
        Isolator([[1]]).reset()  # type: ignore[arg-type]
    with pytest.raises(ShapeError, match=r"alarm; expected \(4,\)"):
        Isolator(S).update(np.zeros((2, 4)))
    with pytest.raises(ShapeError, match=r"alarms; expected \(n_samples, 4\)"):
        Isolator(S).run(np.zeros(4))


def test_from_model_errors(observers: DedicatedObservers) -> None:
    form = hand_form()
    with pytest.raises(NotFittedError):
        SignatureMatrix.from_model(DedicatedObservers(), {"c": "current"})
    with pytest.raises(TypeError, match="source must be a fitted LinearResidualGenerator"):
        SignatureMatrix.from_model("gen", {"c": 0})
    with pytest.raises(ParameterError, match="method must be one of 'dc', 'hinf'"):
        SignatureMatrix.from_model(form, {"c": 0}, method="h2")
    with pytest.raises(ParameterError, match="rtol must be > 0"):
        SignatureMatrix.from_model(form, {"c": 0}, rtol=0.0)
    with pytest.raises(ParameterError, match="n_freq must be an int >= 16"):
        SignatureMatrix.from_model(form, {"c": 0}, n_freq=4)
    with pytest.raises(ParameterError, match="non-empty mapping"):
        SignatureMatrix.from_model(form, {})
    unstable = LinearForm(np.diag([1.0, 0.5, 0.5]), form.G, form.H, form.J, form.F, form.G_miss)
    with pytest.raises(ParameterError, match=r"Schur stable.*found spectral radius 1"):
        SignatureMatrix.from_model(unstable, {"c": 0})
    with pytest.raises(ParameterError, match="needs a fitted generator"):
        SignatureMatrix.from_model(form, {"c": "current"})
    with pytest.raises(ParameterError, match=r"Unknown signal 'torque'.*voltage, load, current"):
        SignatureMatrix.from_model(observers, {"c": "torque"})
    with pytest.raises(ParameterError, match="column 3 of w; expected 0-2"):
        SignatureMatrix.from_model(form, {"c": 3})
    with pytest.raises(ShapeError, match=r"fault 'c'; expected \(3,\) but found \(2,\)"):
        SignatureMatrix.from_model(form, {"c": [1.0, 0.0]})
    with pytest.raises(ParameterError, match="finite and nonzero"):
        SignatureMatrix.from_model(form, {"c": [0.0, 0.0, 0.0]})
    with pytest.raises(TypeError, match="must be a signal name, a column, a vector"):
        SignatureMatrix.from_model(form, {"c": True})
    with pytest.raises(TypeError, match="must be a signal name, a column, a vector"):
        SignatureMatrix.from_model(form, {"c": object()})
    cont = control.ss([[-1.0]], [[1.0]], np.ones((3, 1)), np.zeros((3, 1)))
    with pytest.raises(ParameterError, match="must be a discrete StateSpace"):
        SignatureMatrix.from_model(form, {"c": cont})
    wrong = control.ss([[0.5]], [[1.0]], np.ones((2, 1)), np.zeros((2, 1)), 1.0)
    with pytest.raises(ShapeError, match="expected 1 input and 3 outputs but found 1 and 2"):
        SignatureMatrix.from_model(form, {"c": wrong})
    drift = control.ss([[1.0]], [[1.0]], np.ones((3, 1)), np.zeros((3, 1)), 1.0)
    with pytest.raises(ParameterError, match="direction of fault 'c' must be Schur stable"):
        SignatureMatrix.from_model(form, {"c": drift})
    bad_j = LinearForm(form.F, form.G, form.H, form.J[:, :2], form.F, form.G_miss)
    with pytest.raises(ShapeError, match=r"dimensions of J; expected \(3, 3\) but found \(3, 2\)"):
        SignatureMatrix.from_model(bad_j, {"c": 0})
    m = observers.model_
    clash = control.ss(
        m.A, m.B, m.C, m.D, m.dt, inputs=["voltage", "load"], outputs=["load", "speed"]
    )
    with pytest.raises(ParameterError, match="'load', which is both an input and an output"):
        SignatureMatrix.from_model(DedicatedObservers().fit(clash), {"c": "load"})
    other_dt = control.ss([[0.5]], [[1.0]], np.ones((4, 1)), np.zeros((4, 1)), 0.01)
    with pytest.raises(ParameterError, match=r"has dt = 0\.01 s; expected the generator's dt"):
        SignatureMatrix.from_model(observers, {"c": other_dt})


def test_from_simulation_errors() -> None:
    R = np.zeros((10, 2))
    with pytest.raises(ParameterError, match="non-empty mapping"):
        SignatureMatrix.from_simulation({})
    with pytest.raises(ParameterError, match=r"must be a pair \(R_faulty, R_healthy\)"):
        SignatureMatrix.from_simulation({"f": R})  # type: ignore[dict-item]
    with pytest.raises(ShapeError, match=r"R_faulty for fault 'f'; expected \(n_samples"):
        SignatureMatrix.from_simulation({"f": (np.zeros(10), np.zeros(10))})
    with pytest.raises(ShapeError, match=r"R_healthy for fault 'f'; expected \(10, 2\)"):
        SignatureMatrix.from_simulation({"f": (R, np.zeros((9, 2)))})
    with pytest.raises(ShapeError, match="number of residuals for fault 'g'; expected 2"):
        SignatureMatrix.from_simulation({"f": (R, R), "g": (np.zeros((10, 3)),) * 2})
    bad = R.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ParameterError, match="must be finite; found NaN or inf"):
        SignatureMatrix.from_simulation({"f": (bad, R)})
    with pytest.raises(ParameterError, match="threshold must be >= 0"):
        SignatureMatrix.from_simulation({"f": (R, R)}, threshold=-1.0)
    with pytest.raises(ParameterError, match="statistic must be one of 'peak', 'final'"):
        SignatureMatrix.from_simulation({"f": (R, R)}, statistic="mean")
    with pytest.raises(ParameterError, match=r"tail must lie in \(0, 1\]"):
        SignatureMatrix.from_simulation({"f": (R, R)}, tail=0.0)
    with pytest.raises(TypeError, match="model must be a StructuralModel"):
        SignatureMatrix.from_structural({"e1": {"x"}})
    with pytest.raises(ParameterError, match="model has no faults"):
        SignatureMatrix.from_structural(StructuralModel({"e1": {"y"}}, known={"y"}))
    with pytest.raises(ParameterError, match="has no MSO set"):
        SignatureMatrix.from_structural(StructuralModel({"e1": {"x"}}, {"f": "e1"}))
