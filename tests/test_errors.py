"""Bad input gets a clear error: the right class, naming the argument and what was found."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from fdi.control import speed_controller
from fdi.control.pid import PIDController
from fdi.data.record import Record
from fdi.data.windows import window_record
from fdi.datasets.motor import make_dataset
from fdi.exceptions import (
    FaultSpecError,
    NyquistError,
    NyquistWarning,
    ParameterError,
    ShapeError,
)
from fdi.faults import Fault
from fdi.plants.dc_motor import DCMotor, DCMotorParams
from fdi.plants.three_tank import ThreeTank
from fdi.profiles import random_steps, steps
from fdi.simulate import simulate

NAN = float("nan")
INF = float("inf")
#: A short motor record: 400 samples.
SHORT = {"duration": 0.2, "fs": 2000.0}
N_SHORT = 400


@pytest.fixture(scope="module")
def motor() -> DCMotor:
    return DCMotor()


@pytest.fixture(scope="module")
def tank() -> ThreeTank:
    return ThreeTank()


@pytest.fixture(scope="module")
def record(motor: DCMotor) -> Record:
    return simulate(
        motor,
        **SHORT,
        seed=1,
        faults=[Fault(kind="actuator", target="drive", magnitude=0.2, onset=0.1)],
    )


def _loss(**kw: object) -> Fault:
    return Fault(kind="actuator", target="drive", mode="loss", magnitude=0.2, **kw)


# ----------------------------------------------------------------- classes
@pytest.mark.parametrize(
    ("cls", "base"),
    [
        (ParameterError, ValueError),
        (ShapeError, ParameterError),
        (ShapeError, ValueError),
        (FaultSpecError, ParameterError),
        (FaultSpecError, ValueError),
        (NyquistError, ParameterError),
        (NyquistError, ValueError),
        (NyquistWarning, UserWarning),
    ],
)
def test_error_classes_subclass_builtins(cls: type, base: type) -> None:
    assert issubclass(cls, base)


def test_nyquist_warning_is_not_an_error() -> None:
    assert issubclass(NyquistWarning, Warning)
    assert not issubclass(NyquistWarning, ValueError)


def test_caught_as_value_error(motor: DCMotor) -> None:
    """A caller that knows nothing of fdi can catch with ``except ValueError``."""
    with pytest.raises(ValueError, match=r"fs must be > 0; found -1\.0"):
        simulate(motor, duration=0.2, fs=-1.0)


# ---------------------------------------------------------- simulate args
@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"duration": 0.2, "fs": 0.0}, ParameterError, r"fs must be > 0; found 0\.0"),
        ({"duration": 0.2, "fs": -2000.0}, ParameterError, r"fs must be > 0; found -2000\.0"),
        ({"duration": 0.2, "fs": NAN}, ParameterError, r"fs must be finite; found nan"),
        ({"duration": 0.2, "fs": INF}, ParameterError, r"fs must be finite; found inf"),
        ({"duration": 0.2, "fs": "2000"}, TypeError, r"fs must be a real number; found str"),
        ({"duration": 0.0, "fs": 2000.0}, ParameterError, r"duration must be > 0; found 0\.0"),
        ({"duration": -0.2, "fs": 2000.0}, ParameterError, r"duration must be > 0; found -0\.2"),
        ({"duration": NAN, "fs": 2000.0}, ParameterError, r"duration must be finite; found nan"),
        ({"duration": INF, "fs": 2000.0}, ParameterError, r"duration must be finite; found inf"),
        ({"duration": None, "fs": 2000.0}, TypeError, r"duration must be a real number"),
        (
            {"duration": 0.0005, "fs": 2000.0},
            ParameterError,
            r"duration \* fs must give at least 2 samples; found 0\.0005 s at 2000 Hz",
        ),
        (
            {"duration": 1.0, "fs": 1.0},
            ParameterError,
            r"at least 2 samples; found 1 s at 1 Hz",
        ),
        ({**SHORT, "snr_db": NAN}, ParameterError, r"snr_db must be finite; found nan"),
        ({**SHORT, "snr_db": INF}, ParameterError, r"snr_db must be finite; found inf"),
        ({**SHORT, "snr_db": -INF}, ParameterError, r"snr_db must be finite; found -inf"),
        ({**SHORT, "snr_db": "30"}, TypeError, r"snr_db must be a real number; found str"),
        ({**SHORT, "seed": -1}, ParameterError, r"seed must be a non-negative int; found -1"),
        ({**SHORT, "seed": 1.5}, ParameterError, r"seed must be a non-negative int; found 1\.5"),
        ({**SHORT, "seed": True}, ParameterError, r"seed must be a non-negative int; found True"),
        (
            {**SHORT, "oversample": 0},
            ParameterError,
            r"oversample must be an int in \[1, 12\]; found 0",
        ),
        (
            {**SHORT, "oversample": 13},
            ParameterError,
            r"oversample must be an int in \[1, 12\]; found 13",
        ),
        ({**SHORT, "oversample": 2.0}, ParameterError, r"oversample must be an int .*found 2\.0"),
        (
            {**SHORT, "nyquist": "bogus"},
            ParameterError,
            r"nyquist must be one of 'raise', 'warn', 'ignore'; found 'bogus'",
        ),
        ({**SHORT, "nyquist": None}, ParameterError, r"nyquist must be one of .*; found None"),
    ],
)
def test_simulate_rejects_bad_scalars(
    motor: DCMotor, kwargs: dict, exc: type[Exception], match: str
) -> None:
    with pytest.raises(exc, match=match):
        simulate(motor, **kwargs)


def test_simulate_rejects_non_plant() -> None:
    with pytest.raises(TypeError, match=r"plant must be a fdi\.plants\.Plant; found str"):
        simulate("dc_motor", **SHORT)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("faults", "match"),
    [
        (["actuator/drive/loss=0.2"], r"faults must be a sequence of Fault; found str"),
        (
            [{"kind": "actuator", "target": "drive"}],
            r"faults must be a sequence of Fault; found dict",
        ),
    ],
)
def test_simulate_rejects_non_fault(motor: DCMotor, faults: list, match: str) -> None:
    with pytest.raises(TypeError, match=match):
        simulate(motor, **SHORT, faults=faults)


def test_simulate_accepts_a_single_fault(motor: DCMotor) -> None:
    rec = simulate(motor, **SHORT, faults=_loss(onset=0.1))
    assert rec.faults == (_loss(onset=0.1),)


# ------------------------------------------------------ profile arguments
@pytest.mark.parametrize(
    ("name", "value", "match"),
    [
        ("command", np.zeros(3), r"command must have shape \(400,\); found \(3,\)"),
        ("command", np.zeros((N_SHORT, 2)), r"command must have shape \(400,\); found \(400, 2\)"),
        ("command", np.zeros(N_SHORT + 1), r"command must have shape \(400,\); found \(401,\)"),
        (
            "command",
            lambda t: np.zeros((t.size, 1)),
            r"command must have shape \(400,\); found \(400, 1\)",
        ),
        ("load", np.zeros(10), r"load must have shape \(400,\); found \(10,\)"),
        ("load", np.zeros((2, N_SHORT)), r"load must have shape \(400,\); found \(2, 400\)"),
        ("load", lambda t: t[:-1], r"load must have shape \(400,\); found \(399,\)"),
    ],
)
def test_profile_wrong_shape(motor: DCMotor, name: str, value: object, match: str) -> None:
    with pytest.raises(ShapeError, match=match):
        simulate(motor, **SHORT, **{name: value})


def test_setpoint_wrong_shape(motor: DCMotor) -> None:
    with pytest.raises(ShapeError, match=r"setpoint must have shape \(400,\); found \(5,\)"):
        simulate(motor, **SHORT, controller=speed_controller(motor, 2000.0), setpoint=np.ones(5))


@pytest.mark.parametrize("name", ["command", "load"])
@pytest.mark.parametrize("bad", [NAN, INF])
def test_profile_not_finite(motor: DCMotor, name: str, bad: float) -> None:
    value = np.full(N_SHORT, 1.0)
    value[7] = bad
    match = rf"{name} must be finite everywhere; found NaN or inf"
    with pytest.raises(ParameterError, match=match):
        simulate(motor, **SHORT, **{name: value})


def test_setpoint_without_controller(motor: DCMotor) -> None:
    with pytest.raises(ParameterError, match=r"setpoint needs a controller.*pass command="):
        simulate(motor, **SHORT, setpoint=100.0)


def test_command_with_controller(motor: DCMotor) -> None:
    with pytest.raises(ParameterError, match=r"command is the open-loop input.*pass setpoint"):
        simulate(motor, **SHORT, controller=speed_controller(motor, 2000.0), command=12.0)


def test_controller_without_update(motor: DCMotor) -> None:
    match = r"controller must have reset\(\) and update.*found object"
    with pytest.raises(TypeError, match=match):
        simulate(motor, **SHORT, controller=object())  # type: ignore[arg-type]


def test_controller_on_three_tank(motor: DCMotor, tank: ThreeTank) -> None:
    match = r"three_tank has no closed-loop mode; pass controller=None"
    with pytest.raises(ParameterError, match=match):
        simulate(tank, duration=20.0, fs=1.0, controller=speed_controller(motor, 1.0))


def test_load_on_three_tank(tank: ThreeTank) -> None:
    with pytest.raises(ParameterError, match=r"three_tank has no load input; found load=0\.01"):
        simulate(tank, duration=20.0, fs=1.0, load=0.01)


# ------------------------------------------------------------ plant params
@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"R": NAN}, ParameterError, r"DCMotorParams\.R must be finite; found nan"),
        ({"R": INF}, ParameterError, r"DCMotorParams\.R must be finite; found inf"),
        ({"R": 0.0}, ParameterError, r"DCMotorParams\.R must be > 0; found 0\.0"),
        ({"L": -1e-3}, ParameterError, r"DCMotorParams\.L must be > 0; found -0\.001"),
        ({"J": -1}, ParameterError, r"DCMotorParams\.J must be > 0; found -1\.0"),
        ({"Kt": NAN}, ParameterError, r"DCMotorParams\.Kt must be finite; found nan"),
        ({"b": -INF}, ParameterError, r"DCMotorParams\.b must be finite; found -inf"),
        ({"V_rated": 0}, ParameterError, r"DCMotorParams\.V_rated must be > 0; found 0\.0"),
        ({"w_rated": -5.0}, ParameterError, r"DCMotorParams\.w_rated must be > 0; found -5\.0"),
        ({"R_th": INF}, ParameterError, r"DCMotorParams\.R_th must be finite; found inf"),
        ({"T_amb": NAN}, ParameterError, r"DCMotorParams\.T_amb must be finite; found nan"),
        (
            {"bearing_harmonics": 0},
            ParameterError,
            r"DCMotorParams\.bearing_harmonics must be an int >= 1; found 0",
        ),
        (
            {"bearing_harmonics": 2.0},
            ParameterError,
            r"DCMotorParams\.bearing_harmonics must be an int >= 1; found 2\.0",
        ),
        ({"R": "1"}, TypeError, r"DCMotorParams\.R must be a real number; found str '1'"),
        ({"J": None}, TypeError, r"DCMotorParams\.J must be a real number; found NoneType"),
    ],
)
def test_dc_motor_params_rejected(kwargs: dict, exc: type[Exception], match: str) -> None:
    with pytest.raises(exc, match=match):
        DCMotorParams(**kwargs)


def test_negative_ambient_temperature_is_allowed() -> None:
    assert DCMotorParams(T_amb=-20.0).T_amb == -20.0


def test_unknown_motor_preset() -> None:
    with pytest.raises(
        ParameterError,
        match=r"Unknown DC motor preset 'maxon-re50'; expected one of maxon-re40-148877, ctms",
    ):
        DCMotor("maxon-re50")


def test_motor_params_wrong_type() -> None:
    match = r"params must be DCMotorParams, a preset name or None; found 42"
    with pytest.raises(TypeError, match=match):
        DCMotor(42)  # type: ignore[arg-type]


def test_motor_initial_temperature_nan() -> None:
    with pytest.raises(ParameterError, match=r"initial_temperature must be finite; found nan"):
        DCMotor(initial_temperature=NAN)


# ------------------------------------------------------- fault construction
@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        (
            {"kind": "thermal", "target": "winding"},
            FaultSpecError,
            r"Unknown fault kind 'thermal'; expected one of actuator, sensor, mechanical",
        ),
        ({"kind": None, "target": "drive"}, FaultSpecError, r"Unknown fault kind None"),
        (
            {"kind": "mechanical", "target": "gearbox", "magnitude": 0.1},
            FaultSpecError,
            r"Unknown target 'gearbox' for fault kind 'mechanical'; "
            r"expected one of friction, load, "
            r"bearing",
        ),
        (
            {"kind": "actuator", "target": "motor", "magnitude": 0.1},
            FaultSpecError,
            r"Unknown target 'motor' for fault kind 'actuator'; expected one of drive",
        ),
        (
            {"kind": "electrical", "target": "friction", "magnitude": 0.1},
            FaultSpecError,
            r"Unknown target 'friction' for fault kind 'electrical'; "
            r"expected one of supply, winding",
        ),
        (
            {"kind": "sensor", "target": ""},
            FaultSpecError,
            r"Fault target must be a non-empty string; found ''",
        ),
        (
            {"kind": "sensor", "target": 3},
            FaultSpecError,
            r"Fault target must be a non-empty string; found 3",
        ),
        (
            {"kind": "actuator", "target": "drive", "mode": "melt", "magnitude": 0.1},
            FaultSpecError,
            r"Unknown mode 'melt' for fault actuator/drive; expected one of loss, bias, "
            r"stuck",
        ),
        (
            {"kind": "sensor", "target": "speed", "mode": "frozen"},
            FaultSpecError,
            r"Unknown mode 'frozen' for fault sensor/speed; expected one of bias, drift",
        ),
        (
            {"kind": "actuator", "target": "drive", "magnitude": 1.5},
            FaultSpecError,
            r"magnitude of fault actuator/drive/loss must lie in \[0, 1\]; found 1\.5",
        ),
        (
            {"kind": "actuator", "target": "drive", "magnitude": -0.1},
            FaultSpecError,
            r"magnitude of fault actuator/drive/loss must lie in \[0, 1\]; found -0\.1",
        ),
        (
            {"kind": "electrical", "target": "supply", "mode": "sag", "magnitude": 0.95},
            FaultSpecError,
            r"magnitude of fault electrical/supply/sag must lie in \[0, 0\.9\]; found 0\.95",
        ),
        (
            {"kind": "electrical", "target": "supply", "mode": "swell", "magnitude": 0.6},
            FaultSpecError,
            r"electrical/supply/swell must lie in \[0, 0\.5\]; found 0\.6",
        ),
        (
            {"kind": "sensor", "target": "speed", "mode": "gain", "magnitude": -1.0},
            FaultSpecError,
            r"sensor/\w+/gain must lie in \[-0\.9, 1\]; found -1\.0",
        ),
        (
            {"kind": "software", "target": "speed", "mode": "dropout", "magnitude": 1.01},
            FaultSpecError,
            r"software/\w+/dropout must lie in \[0, 1\]; found 1\.01",
        ),
        (
            {"kind": "actuator", "target": "drive"},
            FaultSpecError,
            r"magnitude is required for fault \w+/\w+/loss; found None",
        ),
        (
            {"kind": "sensor", "target": "speed", "mode": "bias"},
            FaultSpecError,
            r"magnitude is required for fault \w+/\w+/bias; found None",
        ),
        (
            {"kind": "mechanical", "target": "bearing"},
            FaultSpecError,
            r"magnitude is required for fault \w+/\w+/wear; found None",
        ),
        (
            {"kind": "software", "target": "speed", "mode": "frozen", "magnitude": 0.0},
            FaultSpecError,
            r"magnitude of fault software/\w+/frozen must be None .*; found 0\.0",
        ),
        (
            {"kind": "software", "target": "speed", "mode": "frozen", "magnitude": 0.5},
            FaultSpecError,
            r"magnitude of fault software/\w+/frozen must be None .*; found 0\.5",
        ),
        (
            {"kind": "actuator", "target": "drive", "magnitude": NAN},
            ParameterError,
            r"magnitude must be finite; found nan",
        ),
        (
            {"kind": "actuator", "target": "drive", "magnitude": INF},
            ParameterError,
            r"magnitude must be finite; found inf",
        ),
        (
            {"kind": "actuator", "target": "drive", "magnitude": "0.1"},
            TypeError,
            r"magnitude must be a real number; found str '0\.1'",
        ),
        (
            {"kind": "actuator", "target": "drive", "magnitude": True},
            TypeError,
            r"magnitude must be a real number; found bool True",
        ),
        (
            {"kind": "actuator", "target": "drive", "magnitude": 0.1, "onset": -0.5},
            ParameterError,
            r"onset must be >= 0; found -0\.5",
        ),
        (
            {"kind": "actuator", "target": "drive", "magnitude": 0.1, "onset": NAN},
            ParameterError,
            r"onset must be finite; found nan",
        ),
        (
            {"kind": "actuator", "target": "drive", "magnitude": 0.1, "profile": "sudden"},
            FaultSpecError,
            r"profile must be one of abrupt, incipient, intermittent; found 'sudden'",
        ),
        (
            {"kind": "actuator", "target": "drive", "magnitude": 0.1, "profile": "Abrupt"},
            FaultSpecError,
            r"profile must be one of .*; found 'Abrupt'",
        ),
        (
            {"kind": "actuator", "target": "drive", "magnitude": 0.1, "duration": 0.0},
            FaultSpecError,
            r"duration must be > 0 or None; found 0\.0",
        ),
        (
            {"kind": "actuator", "target": "drive", "magnitude": 0.1, "duration": NAN},
            ParameterError,
            r"duration must be finite; found nan",
        ),
        (
            {"kind": "actuator", "target": "drive", "magnitude": 0.1, "ramp_time": 0.0},
            FaultSpecError,
            r"ramp_time must be > 0; found 0\.0",
        ),
        (
            {"kind": "actuator", "target": "drive", "magnitude": 0.1, "period": -1.0},
            FaultSpecError,
            r"period must be > 0; found -1\.0",
        ),
        (
            {"kind": "actuator", "target": "drive", "magnitude": 0.1, "duty": 0.0},
            FaultSpecError,
            r"duty must lie in \(0, 1\]; found 0\.0",
        ),
        (
            {"kind": "actuator", "target": "drive", "magnitude": 0.1, "duty": 1.5},
            FaultSpecError,
            r"duty must lie in \(0, 1\]; found 1\.5",
        ),
        (
            {
                "kind": "software",
                "target": "speed",
                "mode": "spike",
                "magnitude": 0.1,
                "rate": 0.0,
            },
            FaultSpecError,
            r"rate must lie in \(0, 1\]; found 0\.0",
        ),
    ],
)
def test_fault_rejected(kwargs: dict, exc: type[Exception], match: str) -> None:
    with pytest.raises(exc, match=match):
        Fault(**kwargs)


def test_fault_optional_magnitudes_take_defaults() -> None:
    assert Fault(kind="software", target="speed", mode="dropout").magnitude == 1.0
    assert Fault(kind="software", target="speed", mode="stale").magnitude == 0.5
    assert Fault(kind="software", target="speed", mode="frozen").magnitude is None
    assert Fault(kind="actuator", target="drive", mode="stuck").magnitude is None


def test_fault_from_dict_rejects_non_dict() -> None:
    with pytest.raises(TypeError, match=r"fault spec must be a dict; found list"):
        Fault.from_dict([("kind", "actuator")])  # type: ignore[arg-type]


# --------------------------------------------- fault against the plant
@pytest.mark.parametrize(
    ("fault", "match"),
    [
        (
            Fault(kind="sensor", target="sped", magnitude=0.1),
            r"Unknown target 'sped' for fault kind 'sensor' on dc_motor; "
            r"expected one of its channels current, voltage, speed",
        ),
        (
            Fault(kind="software", target="h1", mode="frozen"),
            r"Unknown target 'h1' for fault kind 'software' on dc_motor; "
            r"expected one of its channels current",
        ),
        (
            Fault(kind="actuator", target="pump1", magnitude=0.1),
            r"dc_motor does not support fault kind 'actuator' on "
            r"target 'pump1'; expected one of drive",
        ),
        (
            Fault(kind="mechanical", target="leak1", magnitude=0.1),
            r"dc_motor does not support fault kind 'mechanical' on "
            r"target 'leak1'; expected one of friction, load, bearing",
        ),
    ],
)
def test_fault_target_unknown_to_dc_motor(motor: DCMotor, fault: Fault, match: str) -> None:
    with pytest.raises(FaultSpecError, match=match):
        simulate(motor, **SHORT, faults=[fault])


@pytest.mark.parametrize(
    ("fault", "match"),
    [
        (
            Fault(kind="mechanical", target="friction", magnitude=0.5),
            r"three_tank does not "
            r"support fault kind 'mechanical' on target 'friction'; "
            r"expected one of leak1, leak2, leak3",
        ),
        (
            Fault(kind="actuator", target="drive", magnitude=0.5),
            r"three_tank does not support fault kind 'actuator' on "
            r"target 'drive'; expected one of pump1, pump2",
        ),
        (
            Fault(kind="electrical", target="supply", mode="sag", magnitude=0.5),
            r"three_tank has no faults of kind 'electrical'; found target 'supply'",
        ),
        (
            Fault(kind="sensor", target="speed", magnitude=0.1),
            r"Unknown target 'speed' for fault kind 'sensor' on three_tank; "
            r"expected one of its channels h1, h2, h3",
        ),
    ],
)
def test_fault_target_unknown_to_three_tank(tank: ThreeTank, fault: Fault, match: str) -> None:
    with pytest.raises(FaultSpecError, match=match):
        simulate(tank, duration=20.0, fs=1.0, faults=[fault])


@pytest.mark.parametrize("onset", [0.2, 0.25, 5.0])
def test_onset_at_or_after_end_of_record(motor: DCMotor, onset: float) -> None:
    with pytest.raises(
        FaultSpecError,
        match=rf"fault onset must lie inside the record \[0, 0\.1995\] s \(the last sample\); "
        rf"found {onset:g} s "
        r"for actuator/drive",
    ):
        simulate(motor, **SHORT, faults=[_loss(onset=onset)])


def test_onset_on_last_sample_is_accepted_and_labelled(motor: DCMotor) -> None:
    rec = simulate(motor, **SHORT, faults=[_loss(onset=(N_SHORT - 1) / 2000.0)])
    assert rec.labels[-1] == 1
    assert np.count_nonzero(rec.labels) == 1


def test_onset_after_last_sample_is_rejected(motor: DCMotor) -> None:
    """An onset between the last sample (0.1995 s) and the duration (0.2 s) acts on no sample.

    The record would list a fault that no sample shows or is labelled with, so
    it is an onset outside the sampled record.
    """
    with pytest.raises(FaultSpecError, match=r"fault onset must lie inside the record"):
        simulate(motor, **SHORT, faults=[_loss(onset=0.1999)])


# ---------------------------------------------------------------- Nyquist
_BEARING = Fault(kind="mechanical", target="bearing", magnitude=0.5, onset=0.1)
# 12 V holds the motor near 60 Hz shaft frequency: the imbalance (60 Hz) passes
# at fs = 200 Hz, the bearing harmonics (2 x 3.05 x 60 Hz) do not.
_SLOW = {"duration": 0.5, "fs": 200.0, "command": 12.0, "seed": 1}


def test_low_fs_healthy_motor_passes(motor: DCMotor) -> None:
    rec = simulate(motor, **_SLOW)
    assert rec.meta["signature_hz"]["imbalance"] < 100.0


def test_nyquist_error_for_bearing_fault(motor: DCMotor) -> None:
    with pytest.raises(
        NyquistError,
        match=r"fs = 200 Hz violates eq\. \(11\) fs >= 2 f_max for bearing at \d+\.\d Hz; "
        r"use fs >= \d+ Hz",
    ) as info:
        simulate(motor, **_SLOW, faults=[_BEARING])
    assert "imbalance" not in str(info.value)
    suggested = float(re.search(r"use fs >= (\d+) Hz", str(info.value)).group(1))
    bearing = float(re.search(r"bearing at (\d+\.\d) Hz", str(info.value)).group(1))
    assert suggested == pytest.approx(2 * bearing, abs=1.0)


def test_nyquist_error_for_imbalance_at_speed(motor: DCMotor) -> None:
    """At full voltage the shaft turns at over 100 Hz: fs = 200 Hz is too slow, even healthy."""
    with pytest.raises(NyquistError, match=r"fs = 200 Hz violates .* imbalance at \d+\.\d Hz"):
        simulate(motor, duration=0.5, fs=200.0, command=24.0)


def test_nyquist_warn(motor: DCMotor) -> None:
    with pytest.warns(NyquistWarning, match=r"fs = 200 Hz violates eq\. \(11\).*bearing at"):
        rec = simulate(motor, **_SLOW, faults=[_BEARING], nyquist="warn")
    assert rec.meta["signature_hz"]["bearing"] > 100.0
    assert rec.n_samples == 100


def test_nyquist_warn_points_at_the_caller(motor: DCMotor) -> None:
    with pytest.warns(NyquistWarning) as caught:
        simulate(motor, **_SLOW, faults=[_BEARING], nyquist="warn")
    assert caught[0].filename == __file__


def test_nyquist_ignore(motor: DCMotor) -> None:
    rec = simulate(motor, **_SLOW, faults=[_BEARING], nyquist="ignore")
    assert rec.meta["signature_hz"]["bearing"] > 100.0


def test_nyquist_ripple(motor: DCMotor) -> None:
    ripple = Fault(kind="electrical", target="supply", mode="ripple", magnitude=0.1, onset=0.1)
    with pytest.raises(NyquistError, match=r"ripple at 100\.0 Hz; use fs >= 200 Hz"):
        simulate(motor, duration=0.5, fs=150.0, command=6.0, faults=[ripple])


# ------------------------------------------------------------ windowing
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"length": 0}, r"length must be an int in \[1, 400\]; found 0"),
        ({"length": -5}, r"length must be an int in \[1, 400\]; found -5"),
        ({"length": 401}, r"length must be an int in \[1, 400\]; found 401"),
        ({"length": 20.0}, r"length must be an int in \[1, 400\]; found 20\.0"),
        ({"length": True}, r"length must be an int in \[1, 400\]; found True"),
        ({"length": 20, "stride": 0}, r"stride must be an int >= 1; found 0"),
        ({"length": 20, "stride": -1}, r"stride must be an int >= 1; found -1"),
        ({"length": 20, "stride": 2.5}, r"stride must be an int >= 1; found 2\.5"),
        (
            {"length": 20, "straddle": "first"},
            r"straddle must be one of 'drop', 'last', 'majority'; found 'first'",
        ),
    ],
)
def test_window_record_rejected(record: Record, kwargs: dict, match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        window_record(record, **kwargs)


def test_window_record_non_record() -> None:
    with pytest.raises(TypeError, match=r"record must be a Record; found ndarray"):
        window_record(np.zeros((10, 2)), length=2)  # type: ignore[arg-type]


def test_window_record_full_length_is_allowed(record: Record) -> None:
    win = window_record(record, length=N_SHORT, straddle="last")
    assert win.X.shape[:2] == (1, N_SHORT)


# ------------------------------------------------------------- data sets
@pytest.mark.parametrize(
    ("args", "kwargs", "match"),
    [
        (
            ("tep",),
            {},
            r"preset must be one of 'paper', 'paper-small', 'limit', 'extended'; found 'tep'",
        ),
        (
            ("Paper",),
            {},
            r"preset must be one of 'paper', 'paper-small', 'limit', 'extended'; found 'Paper'",
        ),
        (
            ("paper",),
            {"condition": "drifted"},
            r"condition must be one of 'nominal', 'shifted'; found 'drifted'",
        ),
        (("paper",), {"seed": -1}, r"seed must be a non-negative int; found -1"),
        (("paper",), {"seed": 0.5}, r"seed must be a non-negative int; found 0\.5"),
        (
            ("paper",),
            {"snr_db": "loud"},
            r"snr_db must be a number, None or 'default'; found 'loud'",
        ),
        (("paper",), {"snr_db": NAN}, r"snr_db must be finite; found nan"),
        (
            ("paper",),
            {"straddle": "middle"},
            r"straddle must be one of 'last', 'drop', 'majority'; found 'middle'",
        ),
    ],
)
def test_make_dataset_rejected(args: tuple, kwargs: dict, match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        make_dataset(*args, **kwargs)


# ---------------------------------------------------------------- Record
def _record_arrays(n: int = 5) -> dict:
    return {
        "t": np.arange(n) / 10.0,
        "u": np.zeros((n, 2)),
        "y": np.zeros((n, 3)),
        "y_clean": np.zeros((n, 3)),
        "labels": np.zeros(n, dtype=np.int64),
        "fs": 10.0,
        "channels": ("a", "b", "c"),
        "inputs": ("v", "w"),
    }


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"t": np.zeros((5, 1))}, r"t must be 1-D; found shape \(5, 1\)"),
        ({"u": np.zeros((4, 2))}, r"Record\.u must have shape \(5, 2\); found \(4, 2\)"),
        ({"u": np.zeros((5, 3))}, r"Record\.u must have shape \(5, 2\); found \(5, 3\)"),
        ({"inputs": ("v",)}, r"Record\.u must have shape \(5, 1\); found \(5, 2\)"),
        ({"y": np.zeros((5, 2))}, r"Record\.y must have shape \(5, 3\); found \(5, 2\)"),
        ({"channels": ("a", "b")}, r"Record\.y must have shape \(5, 2\); found \(5, 3\)"),
        (
            {"y_clean": np.zeros((6, 3))},
            r"Record\.y_clean must have shape \(5, 3\); found \(6, 3\)",
        ),
        ({"labels": np.zeros((5, 1))}, r"Record\.labels must have shape \(5,\); found \(5, 1\)"),
        (
            {"multilabels": np.zeros((4, 6), bool)},
            r"Record\.multilabels must have 5 rows; found \(4, 6\)",
        ),
        ({"x": np.zeros((6, 2))}, r"Record\.x must have 5 rows; found \(6, 2\)"),
        ({"reference": np.zeros(4)}, r"Record\.reference must have shape \(5,\); found \(4,\)"),
    ],
)
def test_record_shape_mismatch(changes: dict, match: str) -> None:
    with pytest.raises(ShapeError, match=match):
        Record(**{**_record_arrays(), **changes})


@pytest.mark.parametrize("fs", [0.0, -1.0, NAN, INF])
def test_record_bad_fs(fs: float) -> None:
    with pytest.raises(ParameterError, match=rf"Record\.fs must be finite and > 0; found {fs!r}"):
        Record(**{**_record_arrays(), "fs": fs})


def test_record_unknown_channel(record: Record) -> None:
    with pytest.raises(ParameterError, match=r"Unknown channel 'sped'; expected one of current, "):
        record.channel("sped")


# ------------------------------------------------------------ controller
@pytest.mark.parametrize(
    ("args", "kwargs", "match"),
    [
        (
            (1.0, 1.0),
            {"fs": 100.0, "u_min": 1.0, "u_max": 0.0},
            r"u_min must be < u_max; found u_min=1\.0, u_max=0\.0",
        ),
        (
            (1.0, 1.0),
            {"fs": 100.0, "u_min": 2.0, "u_max": 2.0},
            r"u_min must be < u_max; found u_min=2\.0, u_max=2\.0",
        ),
        (
            (1.0, 1.0),
            {"fs": 100.0, "u_min": NAN},
            r"u_min must be < u_max; found u_min=nan, u_max=inf",
        ),
        (
            (1.0, 1.0),
            {"fs": 100.0, "u_max": NAN},
            r"u_min must be < u_max; found u_min=-inf, u_max=nan",
        ),
        ((-1.0, 1.0), {"fs": 100.0}, r"kp must be >= 0; found -1\.0"),
        ((1.0, -1.0), {"fs": 100.0}, r"ki must be >= 0; found -1\.0"),
        ((1.0, 1.0, -0.1), {"fs": 100.0}, r"kd must be >= 0; found -0\.1"),
        ((1.0, NAN), {"fs": 100.0}, r"ki must be finite; found nan"),
        ((1.0, 1.0), {"fs": 0.0}, r"fs must be > 0; found 0\.0"),
        ((1.0, 1.0), {"fs": 100.0, "n_filter": 0.0}, r"n_filter must be > 0; found 0\.0"),
        (
            (1.0, 1.0),
            {"fs": 100.0, "tracking_time": -1.0},
            r"tracking_time must be > 0; found -1\.0",
        ),
        ((1.0, 1.0), {"fs": 100.0, "tracking_time": NAN}, r"tracking_time must be > 0; found nan"),
    ],
)
def test_pid_rejected(args: tuple, kwargs: dict, match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        PIDController(*args, **kwargs)


def test_pid_reset_rejects_nan() -> None:
    pid = PIDController(1.0, 1.0, fs=100.0, u_min=-1.0, u_max=1.0)
    with pytest.raises(ParameterError, match=r"u0 must be finite; found nan"):
        pid.reset(u0=NAN)


def test_pid_limits_hold() -> None:
    pid = PIDController(10.0, 0.0, fs=100.0, u_min=-1.0, u_max=2.0)
    assert pid.update(100.0, 0.0) == 2.0
    assert pid.update(-100.0, 0.0) == -1.0
    assert math.isfinite(pid.update(0.0, NAN))


# --------------------------------------------------------------- profiles
def test_random_steps_high_below_low() -> None:
    t = np.arange(10) / 10.0
    with pytest.raises(ParameterError, match=r"high must be >= low; found low=2\.0, high=1\.0"):
        random_steps(t, np.random.default_rng(0), low=2.0, high=1.0, hold=(0.1, 0.2))


def test_random_steps_bad_hold() -> None:
    t = np.arange(10) / 10.0
    with pytest.raises(ParameterError, match=r"hold must be > 0; found 0\.0"):
        random_steps(t, np.random.default_rng(0), low=0.0, high=1.0, hold=(0.0, 0.2))


def test_steps_level_count() -> None:
    match = r"levels must have len\(times\) \+ 1 = 3 entries; found 2"
    with pytest.raises(ShapeError, match=match):
        steps(np.arange(5.0), [1.0, 2.0], [0.0, 1.0])
