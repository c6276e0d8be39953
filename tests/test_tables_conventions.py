"""Report tables: the reconfiguration column, seed wording and the sign of every change."""

from __future__ import annotations

import math
from typing import Any

import pytest

from fdi.bench.tables import (
    REFERENCE_LABEL,
    LoopColumn,
    extended_table,
    learning_table,
    robustness_table,
    seed_words,
    severity_table,
    snr_table,
    table3,
)


def _rows(
    label: str,
    metrics: dict[str, float],
    *,
    seed: int = 0,
    study: str = "table3",
    method: str | None = None,
    family: str = "learned",
    preset: str = "paper",
    condition: str = "nominal",
    snr: float = 30.0,
) -> list[dict[str, Any]]:
    base = dict(
        key=f"{study}-{label}-{seed}-{condition}-{preset}-{snr:g}",
        suite="s",
        study=study,
        method=method or label.lower(),
        label=label,
        family=family,
        preset=preset,
        condition=condition,
        snr_db=str(snr),
        snr_db_resolved=snr,
        seed=seed,
        train_records="all",
    )
    return [{**base, "metric": k, "value": float(v)} for k, v in sorted(metrics.items())]


def _table3_rows(seeds: tuple[int, ...] = (0,)) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    for seed in seeds:
        for label, method, fam in (
            ("UIO + mean", "uio-mean", "model-based"),
            ("Kalman + chi2", "kalman-chi2", "model-based"),
            ("SVM", "svm", "learned"),
        ):
            rows += _rows(
                label,
                {"accuracy": 0.8 + 0.01 * seed, "f1_macro": 0.7 + 0.01 * seed},
                seed=seed,
                method=method,
                family=fam,
            )
    return rows


def test_reconfiguration_value_only_in_the_row_of_the_diagnoser_that_ran() -> None:
    loop = LoopColumn(
        cells={"SVM": "actuator -2 % (-3 %)"},
        extra=[("Online residual bank (closed loop only)", "model-based", "actuator -67 %")],
        diagnosers="the online residual bank; SVM",
    )
    t = table3(_table3_rows(), reconfiguration=loop)
    col = t.header.index("Control reconfiguration")
    by = {r[0]: r for r in t.rows}
    assert by["UIO + mean"][col] == "–" and by["Kalman + chi2"][col] == "–"
    assert by["SVM"][col] == "actuator -2 % (-3 %)"
    bank = by["Online residual bank (closed loop only)"]
    assert bank[1] == "model-based" and bank[col] == "actuator -67 %"
    assert all(c == "–" for i, c in enumerate(bank[2:], 2) if i != col)
    assert "the online residual bank; SVM" in t.caption and "negative = better" in t.caption
    # without the closed-loop study no row claims a value
    plain = table3(_table3_rows())
    assert {r[col] for r in plain.rows} == {"–"}
    assert "Control reconfiguration: not measured" in plain.caption


def test_seed_words_give_a_spread_only_for_several_seeds() -> None:
    assert seed_words(3) == "mean ± std over 3 seeds"
    one = seed_words(1)
    assert "±" not in one and "seed(s)" not in one and "1 seed" in one
    assert seed_words(0) == "no runs"


@pytest.mark.parametrize("seeds", [(0,), (0, 1, 2)])
def test_captions_say_one_seed_or_the_spread_over_seeds(seeds: tuple[int, ...]) -> None:
    rows = _table3_rows(seeds)
    for s in seeds:
        for cond, acc in (("nominal", 0.9), ("shifted", 0.7)):
            rows += _rows("SVM", {"accuracy": acc}, seed=s, study="robustness", condition=cond)
        for snr in (30.0, 10.0):
            rows += _rows(
                "SVM",
                {"accuracy": 0.9, "delay_median_s": 0.02, "false_alarm_rate": 0.01},
                seed=s,
                study="snr",
                snr=snr,
            )
        rows += _rows("SVM", {"accuracy": 0.6}, seed=s, study="extended", preset="extended")
        rows += _rows(
            "SVM",
            {"accuracy": 0.6, "train_records": 8.0},
            seed=s,
            study="learning",
        )
        rows += _rows(
            "SVM",
            {"accuracy": 0.6, "missed_detection_rate": 0.1},
            seed=s,
            study="severity",
            preset="severity-3",
        )
    captions = [
        table3(rows).caption,
        snr_table(rows, metric="accuracy").caption,
        snr_table(rows, metric="delay_median_s").caption,
        snr_table(rows, metric="false_alarm_rate").caption,
        robustness_table(rows).caption,
        extended_table(rows).caption,
        learning_table(rows).caption,
        severity_table(rows).caption,
    ]
    for cap in captions:
        assert "seed(s)" not in cap
        if len(seeds) == 1:
            assert "±" not in cap and "1 seed" in cap and "over 1 seed" not in cap
        else:
            assert f"{len(seeds)} seeds" in cap
    if len(seeds) > 1:
        assert "mean ± std over 3 seeds" in snr_table(rows, metric="delay_median_s").caption


def test_robustness_change_is_new_minus_baseline() -> None:
    rows = _rows("SVM", {"accuracy": 0.9}, study="robustness", condition="nominal")
    rows += _rows("SVM", {"accuracy": 0.7}, study="robustness", condition="shifted")
    t = robustness_table(rows)
    assert t.header[-1] == "Change (shifted − nominal)"
    assert t.rows[0][-1] == "-0.200"
    assert "new − baseline" in t.caption and "negative = worse" in t.caption


def test_table3_reference_row_is_at_the_levels_of_its_columns() -> None:
    rows: list[dict[str, Any]] = []
    for snr, acc in ((30.0, 0.99), (20.0, 0.9), (15.0, 0.5), (10.0, 0.7)):
        rows += _rows(
            "SVM",
            {
                "accuracy": 0.8,
                "reference_accuracy": acc,
                "reference_accuracy_ci_low": acc - 0.01,
                "reference_accuracy_ci_high": acc + 0.01,
                "accuracy_ci_low": 0.7,
                "accuracy_ci_high": 0.9,
            },
            snr=snr,
            study="table3" if snr in (30.0, 15.0) else "snr",
        )
    t = table3(rows)
    ref = next(r for r in t.rows if r[0] == REFERENCE_LABEL)
    i20, i10 = t.header.index("Accuracy 20 dB"), t.header.index("Accuracy 10 dB")
    assert ref[i20].startswith("0.900") and ref[i10].startswith("0.700")
    assert math.isclose(float(ref[2].split()[0]), 0.99)
