"""simulate(): SNR per eq. (10), determinism, closed-loop feedback, other plants."""

from __future__ import annotations

import numpy as np
import pytest

from fdi.control import speed_controller
from fdi.control.pid import PIDController
from fdi.faults import Fault
from fdi.plants.dc_motor import DCMotor
from fdi.plants.three_tank import ThreeTank
from fdi.simulate import simulate

FS = 2000.0


def measured_snr(rec):
    noise = rec.y - rec.y_clean
    return 10 * np.log10(np.mean(rec.y_clean**2, axis=0) / np.mean(noise**2, axis=0))


@pytest.mark.parametrize("snr_db", [30.0, 10.0, 0.0])
def test_snr_of_every_channel_within_0p3_db_open_loop(snr_db):
    rec = simulate(DCMotor(), duration=10.0, fs=FS, snr_db=snr_db, seed=4)
    np.testing.assert_allclose(measured_snr(rec), snr_db, atol=0.3)


@pytest.mark.parametrize("snr_db", [30.0, 10.0])
def test_snr_of_every_channel_within_0p3_db_closed_loop(snr_db):
    motor = DCMotor()
    rec = simulate(
        motor, duration=10.0, fs=FS, snr_db=snr_db, seed=4, controller=speed_controller(motor, FS)
    )
    np.testing.assert_allclose(measured_snr(rec), snr_db, atol=0.3)


def test_noise_level_comes_from_the_fault_free_run():
    motor = DCMotor()
    f = Fault(kind="electrical", target="supply", mode="sag", magnitude=0.5, onset=1.0)
    healthy = simulate(motor, duration=3.0, fs=FS, snr_db=20, seed=8)
    faulty = simulate(motor, duration=3.0, fs=FS, snr_db=20, seed=8, faults=[f])
    assert faulty.meta["noise_std"] == healthy.meta["noise_std"]
    # ... so the faulty record's own SNR on the sagging voltage is lower than requested.
    assert measured_snr(faulty)[1] < 20 - 1.0


def test_same_seed_identical_different_seed_different():
    motor = DCMotor()
    kw = dict(
        duration=1.0,
        fs=FS,
        snr_db=25.0,
        faults=[Fault(kind="mechanical", target="load", magnitude=0.2, onset=0.4)],
    )
    a = simulate(motor, seed=1, **kw)
    b = simulate(motor, seed=1, **kw)
    c = simulate(motor, seed=2, **kw)
    for name in ("t", "u", "y", "y_clean", "labels", "x"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.meta == b.meta
    assert not np.allclose(a.y - a.y_clean, c.y - c.y_clean)
    assert not np.array_equal(a.u, c.u)  # another random operating profile


@pytest.mark.parametrize(
    "fault",
    [
        None,
        Fault(kind="sensor", target="speed", mode="bias", magnitude=0.03, onset=0.4),
        Fault(kind="software", target="speed", mode="stale", magnitude=0.3, onset=0.4),
        Fault(kind="software", target="speed", mode="dropout", magnitude=0.2, onset=0.4),
    ],
)
def test_controller_saw_exactly_the_recorded_speed(fault):
    motor = DCMotor()
    faults = [] if fault is None else [fault]
    rec = simulate(
        motor,
        duration=1.0,
        fs=FS,
        snr_db=30.0,
        seed=5,
        faults=faults,
        controller=speed_controller(motor, FS),
    )
    # Replay the recorded measurement through a fresh copy of the controller.
    pid: PIDController = speed_controller(motor, FS)
    pid.reset(u0=motor.voltage_for_speed(rec.reference[0], rec.u[0, 1]))
    speed = rec.channel("speed")
    replay = np.array([pid.update(r, y) for r, y in zip(rec.reference, speed, strict=True)])
    np.testing.assert_array_equal(replay, rec.u[:, 0])
    assert rec.meta["loop"] == "closed"


def test_three_tank_through_simulate_with_measurement_faults():
    tank = ThreeTank()
    f = Fault(kind="sensor", target="h2", mode="bias", magnitude=0.05, onset=300.0)
    leak = Fault(kind="mechanical", target="leak3", magnitude=0.3, onset=300.0)
    # 6000 samples: the sample noise power scatters by sqrt(2/6000) = 0.08 dB.
    h = simulate(tank, duration=6000.0, fs=1.0, snr_db=30.0, seed=0)
    x = simulate(tank, duration=6000.0, fs=1.0, snr_db=30.0, seed=0, faults=[f, leak])
    np.testing.assert_array_equal(h.y[:300], x.y[:300])
    assert x.x[-1, 2] < h.x[-1, 2]  # tank 3 leaks
    d = x.y_clean[:, 1] - h.y_clean[:, 1]
    # At onset the reading jumps by the bias; the leak reaches h2 only later.
    assert d[300] == pytest.approx(0.05 * 0.62, rel=1e-3)
    assert d[-1] < d[300]
    np.testing.assert_allclose(measured_snr(h), 30.0, atol=0.3)
    assert x.labels[299] == 0 and x.labels[300] == 3
