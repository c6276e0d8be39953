"""Measured reconfiguration response with the model-based diagnoser (seeded scenarios).

The issue asks, for sensor and actuator faults, a cut of the post-fault IAE by
>= 80 % against no reconfiguration and an IAE within 2x of the oracle's.  On
this loop (maxon RE 40 at half speed, SNR 30 dB, PI speed loop) the measured
answer is split, and the tests below check what holds:

* speed-sensor bias: the cut holds (virtual sensor); the oracle ratio does
  not (the oracle's IAE is below the healthy loop's noise floor, and the
  diagnoser needs ~5 ms to isolate, which costs more IAE than the oracle's
  whole run), so only the cut is asserted;
* actuator loss: the raw cut does not hold for any arm, the oracle's
  included (most of every arm's IAE is the healthy loop's noise floor); on
  the fault's own IAE, the excess over the paired fault-free run, both the
  cut and the oracle ratio hold (rollback to the onset estimate and a held
  integral, :meth:`ControlLaw.rollback`), and the raw oracle ratio holds.
"""

from __future__ import annotations

import numpy as np
import pytest

from fdi.control import speed_controller
from fdi.plants import DCMotor
from fdi.reconfiguration import (
    LoopScenario,
    NoReconfiguration,
    calibrate_motor_diagnoser,
    criteria,
    response_metrics,
    response_table,
    run_response_benchmark,
    run_response_case,
    simulate_closed_loop,
)

FS = 2000.0
MOTOR = DCMotor()
SEEDS = (0, 1)


@pytest.fixture(scope="module")
def diagnoser():
    # 11 records of 5 s: the 1e5 healthy samples a 1e-4 threshold needs.
    return calibrate_motor_diagnoser(MOTOR, FS, records=11)


@pytest.fixture(scope="module")
def rows(diagnoser):
    return run_response_benchmark(
        seeds=SEEDS, motor=MOTOR, fs=FS, classes=(1, 2), diagnosers={"model-based": diagnoser}
    )


def _median(rows, c, arm, key):
    return float(np.median([r[key] for r in rows if r["fault_class"] == c and r["arm"] == arm]))


def test_sensor_fault_reconfiguration_cuts_the_iae_by_80_percent(rows):
    crit = criteria(rows)[2]
    assert crit["cut"] >= 0.8
    # The virtual sensor also tracks better than the noisy real sensor did before the fault,
    # so the excess IAE is negative and its oracle ratio is undefined (not a ratio of costs).
    assert _median(rows, 2, "reconfigure", "iae_excess") < 0
    assert np.isnan(crit["ratio_oracle_excess"])


def test_actuator_fault_reconfiguration_is_within_2x_of_the_oracle(rows):
    crit = criteria(rows)[1]
    assert crit["ratio_oracle"] <= 2.0
    assert crit["cut_excess"] >= 0.8
    assert crit["ratio_oracle_excess"] <= 2.0
    # Not even perfect diagnosis cuts the raw IAE by 80 %: the noise floor is in every arm.
    assert 1.0 - _median(rows, 1, "oracle", "iae") / _median(rows, 1, "none", "iae") < 0.8
    assert _median(rows, 1, "reconfigure", "t_resp_plant") <= 0.005


def test_response_rows_and_table(rows):
    assert {r["arm"] for r in rows} == {"none", "reconfigure", "oracle"}
    assert len(rows) == 2 * len(SEEDS) * 3
    table = response_table(rows)
    assert table.count("\n") == 2 + 6 - 1
    assert "| 2 sensor | sensor/speed/bias 0.05 | reconfigure | model-based |" in table
    # Oracle runs act one sample after the onset (eq. 14 in plant time).
    assert _median(rows, 1, "oracle", "t_resp_plant") == pytest.approx(1.0 / FS)


@pytest.mark.parametrize("fault_class", [1, 2, 3, 4, 5])
def test_the_model_based_diagnoser_isolates_each_benchmark_fault_in_closed_loop(
    diagnoser, fault_class
):
    res = run_response_case(MOTOR, fault_class, 0, {"mb": diagnoser}, fs=FS, duration=0.7)
    r = res["none/mb"]
    m = response_metrics(r, 0.5)
    assert m["detection_delay"] <= 0.015
    assert m["isolation_delay"] <= 0.015
    k0 = round(0.5 * FS)
    assert np.all(r.diagnosis[:k0] == 0)  # no false alarm before the onset
    # Once isolated, the diagnosis stays on the true class.
    k_iso = k0 + round(m["isolation_delay"] * FS)
    assert np.mean(r.diagnosis[k_iso:] == fault_class) > 0.95


def test_no_false_alarm_on_a_fresh_healthy_run(diagnoser):
    p = MOTOR.params
    sc = LoopScenario(
        duration=2.0, fs=FS, setpoint=0.5 * p.w_rated, load=0.2 * p.T_rated, seed=321
    )
    res = simulate_closed_loop(
        MOTOR, speed_controller(MOTOR, FS), diagnoser, NoReconfiguration(), sc
    )
    assert np.all(res.diagnosis == 0)


def test_the_report_criteria_table_states_what_is_met(rows):
    from fdi.bench.report import _criteria_table

    crit = criteria(rows)
    tab = _criteria_table(crit, {1: "actuator", 2: "sensor"})
    by_class = {r[0]: r for r in tab.rows}
    act, sen = by_class["1 actuator"], by_class["2 sensor"]
    assert act[6] == "yes"  # the fault's own IAE is cut by more than 80 %
    assert act[2] == f"{-100 * crit[1]['cut_excess']:+.0f} %"  # negative = better
    assert act[4] == f"{-100 * crit[1]['cut']:+.0f} %"  # the whole IAE beside it
    assert float(act[7]) <= 3.0 and act[8] == "none"  # t_resp in ms; no diagnoser worse
    # The oracle's virtual sensor tracks better than the healthy loop: no ratio of costs.
    assert sen[3] == "undefined" and sen[6] == "yes"
    assert "| class | best diagnoser | fault's IAE change |" in tab.markdown()
