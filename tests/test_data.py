"""Windows, labels and data-set presets: splits by record, no leakage, varied conditions."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from fdi.data import Dataset, Record, window_record
from fdi.datasets import FAULT_RANGES, make_dataset
from fdi.faults import FAULT_CLASSES, Fault
from fdi.plants.dc_motor import DCMotor
from fdi.simulate import simulate

FS = 2000.0


@pytest.fixture(scope="module")
def paper() -> Dataset:
    return make_dataset("limit", seed=0, straddle="drop")


@pytest.fixture(scope="module")
def onset_record() -> Record:
    f = Fault(kind="actuator", target="drive", magnitude=0.2, onset=0.2975)
    return simulate(DCMotor(), duration=1.0, fs=FS, faults=[f], seed=0)


def test_labels_zero_before_onset_class_after(onset_record: Record) -> None:
    k0 = round(0.2975 * FS)
    assert np.all(onset_record.labels[:k0] == 0)
    assert np.all(onset_record.labels[k0:] == FAULT_CLASSES["actuator"])


def test_window_straddling_rules(onset_record: Record) -> None:
    k0 = round(0.2975 * FS)
    drop = window_record(onset_record, length=100, straddle="drop")
    assert drop.X.shape == (19, 100, 7)  # 20 windows, the one across the onset dropped
    assert not np.any((drop.start < k0) & (drop.start + 100 > k0))
    last = window_record(onset_record, length=100, straddle="last")
    maj = window_record(onset_record, length=100, straddle="majority")
    across = int(np.flatnonzero((last.start < k0) & (last.start + 100 > k0))[0])
    assert last.y[across] == 1  # the last sample is faulty
    assert maj.y[across] == 0  # 95 healthy samples of 100
    np.testing.assert_array_equal(last.X[across], maj.X[across])
    # Windows carry the five channels and the known inputs.
    assert drop.channels == (
        "current",
        "voltage",
        "speed",
        "temperature",
        "vibration",
        "voltage_cmd",
        "setpoint",
    )
    np.testing.assert_array_equal(drop.X[0, :, 5], onset_record.u[:100, 0])
    np.testing.assert_array_equal(drop.X[0, :, 6], 0.0)  # no setpoint in open loop


def test_stride_overlap(onset_record: Record) -> None:
    w = window_record(onset_record, length=200, stride=50, straddle="last")
    assert w.X.shape[0] == (2000 - 200) // 50 + 1
    np.testing.assert_array_equal(w.X[1, :150], w.X[0, 50:])


def test_paper_preset_sizes_classes_and_loops(paper: Dataset) -> None:
    sizes = {
        k: paper_split.y.size
        for k, paper_split in (("train", paper.train), ("val", paper.val), ("test", paper.test))
    }
    total = sum(sizes.values())
    assert 750 <= total <= 950  # 60 records of 1.5 s less the windows across an onset
    assert sizes["train"] / total == pytest.approx(0.70, abs=0.05)
    assert paper.train.X.shape[1:] == (200, 7)
    for split in (paper.train, paper.val, paper.test):
        assert set(np.unique(split.y)) == {0, 1, 2, 3}
        assert split.closed_loop.any() and not split.closed_loop.all()
    assert paper.class_names == ("healthy", "actuator", "sensor", "mechanical")


def test_splits_are_by_record_and_share_no_window(paper: Dataset) -> None:
    groups = [set(s.groups.tolist()) for s in (paper.train, paper.val, paper.test)]
    assert (
        not (groups[0] & groups[1]) and not (groups[0] & groups[2]) and not (groups[1] & groups[2])
    )
    digests = [
        {hashlib.sha1(x.tobytes()).hexdigest() for x in s.X}
        for s in (paper.train, paper.val, paper.test)
    ]
    assert not (digests[0] & digests[1]) and not (digests[0] & digests[2])
    # Every scenario's split is the split its windows landed in.
    by_index = {s.index: s.split for s in paper.scenarios}
    for name, split in (("train", paper.train), ("val", paper.val), ("test", paper.test)):
        assert all(by_index[g] == name for g in set(split.groups.tolist()))


def test_record_seeds_are_distinct(paper: Dataset) -> None:
    seeds = [s.seed for s in paper.scenarios]
    assert len(set(seeds)) == len(seeds)


def test_operating_conditions_do_not_identify_the_class(paper: Dataset) -> None:
    # The mean commanded voltage of each record spans overlapping ranges in every class.
    means: dict[int, list[float]] = {}
    for name in ("train", "val", "test"):
        split = getattr(paper, name)
        scens = [s for s in paper.scenarios if s.split == name]
        for rec, scen in zip(split.records, scens, strict=True):
            means.setdefault(scen.record_class, []).append(float(rec.u[:, 0].mean()))
    lows = max(min(v) for v in means.values())
    highs = min(max(v) for v in means.values())
    assert lows < highs  # a common range of operating points exists


def test_fault_sizes_within_documented_ranges(paper: Dataset) -> None:
    for scen in paper.scenarios:
        assert (scen.record_class == 0) == (len(scen.faults) == 0)
        for f in scen.faults:
            assert f.mode is not None and f.magnitude is not None
            target = "*" if f.kind in ("sensor", "software") else f.target
            low, high, signed = FAULT_RANGES[(f.kind, target, f.mode)]
            if high > 0:
                assert low <= abs(f.magnitude) <= high
                if not signed:
                    assert f.magnitude > 0
            assert f.kind in ("actuator", "sensor", "mechanical")
            assert f.fault_class == scen.record_class
    mags = [
        float(f.magnitude)
        for s in paper.scenarios
        for f in s.faults
        if f.mode == "loss" and f.magnitude is not None
    ]
    assert min(mags) < 0.1 < max(mags)  # sizes reach towards the detection limit


def test_default_rule_keeps_the_window_across_the_onset(paper: Dataset) -> None:
    kept = make_dataset("limit", seed=0)
    n_faulty = sum(1 for s in kept.scenarios if s.faults)
    total = sum(s.y.size for s in (kept.train, kept.val, kept.test))
    dropped = sum(s.y.size for s in (paper.train, paper.val, paper.test))
    assert total - dropped == n_faulty  # one straddling window per faulty record


def test_make_dataset_is_deterministic(paper: Dataset) -> None:
    again = make_dataset("limit", seed=0, straddle="drop")
    np.testing.assert_array_equal(again.train.X, paper.train.X)
    np.testing.assert_array_equal(again.test.y, paper.test.y)
    other = make_dataset("limit", seed=1, snr_db=None)
    assert other.train.X.shape[1:] == paper.train.X.shape[1:]
    assert [s.faults for s in other.scenarios] != [s.faults for s in paper.scenarios]
    assert other.snr_db is None
    r = other.train.records[0]
    np.testing.assert_array_equal(r.y, r.y_clean)


def test_shifted_condition_perturbs_only_the_test_records() -> None:
    ds = make_dataset("limit", seed=0, condition="shifted")
    for s in ds.scenarios:
        if s.split == "test":
            assert s.shifted and set(s.param_scale) == {"R", "L", "J", "b", "K"}
            assert all(0.9 <= v <= 1.1 for v in s.param_scale.values())
        else:
            assert not s.shifted and not s.param_scale
    rec = ds.test.records[0]
    load = rec.u[:, 1]
    assert np.mean(np.diff(load) != 0) > 0.5  # ramps and a sinusoid, not steps
    train_load = ds.train.records[0].u[:, 1]
    assert np.mean(np.diff(train_load) != 0) < 0.01


def test_extended_preset_has_six_classes_concurrency_and_profiles() -> None:
    ds = make_dataset("extended", seed=0, snr_db=20.0)
    y = np.concatenate([ds.train.y, ds.val.y, ds.test.y])
    Y = np.concatenate([ds.train.Y, ds.val.Y, ds.test.Y])
    assert set(np.unique(y)) == set(range(6))
    assert Y.shape[1] == 6
    assert np.any(Y[:, 1:].sum(axis=1) >= 2)  # concurrent faults, multi-label
    assert np.all(Y[np.arange(y.size), y])  # the single label is one of the active ones
    profiles = {f.profile for s in ds.scenarios for f in s.faults}
    assert profiles == {"abrupt", "incipient", "intermittent"}
    kinds = {f.kind for s in ds.scenarios for f in s.faults}
    assert kinds == {"actuator", "sensor", "mechanical", "electrical", "software"}


# ------------------------------------------------------------------ record files
def _tiny_record(labels: Any, multilabels: Any = None) -> Record:
    n = 6
    return Record(
        t=np.arange(n) / 10.0,
        u=np.zeros((n, 1)),
        y=np.zeros((n, 2)),
        y_clean=np.zeros((n, 2)),
        labels=np.asarray(labels),
        fs=10.0,
        channels=("a", "b"),
        inputs=("v",),
        multilabels=multilabels,
    )


def _with_arrays(path: Path, **changes: Any) -> None:
    """Rewrite the .npz at ``path`` with some arrays replaced (or removed if None)."""
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    for k, v in changes.items():
        if v is None:
            arrays.pop(k, None)
        else:
            arrays[k] = v
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


@pytest.mark.parametrize(
    ("labels", "err", "match"),
    [
        (np.full(6, 42), "ParameterError", r"labels must be class indices in \[0, 6\); found 42"),
        (
            np.full(6, -1),
            "ParameterError",
            r"labels must be class indices in \[0, 6\); found -1 \(6 of 6",
        ),
        (np.full(6, 1.5), "ParameterError", r"labels must be integer class indices; found dtype"),
        (np.array(42), "ShapeError", r"labels must be 1-D .* shape \(6,\); found shape \(\)"),
    ],
)
def test_load_record_checks_labels(tmp_path: Path, labels: Any, err: str, match: str) -> None:
    from fdi import exceptions
    from fdi.data import load_record, save_record

    path = save_record(_tiny_record(np.zeros(6, dtype=np.int64)), tmp_path / "r.npz")
    _with_arrays(path, labels=labels)
    with pytest.raises(getattr(exceptions, err), match=rf"'.*r\.npz': {match}"):
        load_record(path)


def test_load_record_labels_follow_the_multilabel_width(tmp_path: Path) -> None:
    from fdi.data import load_record, save_record
    from fdi.exceptions import ParameterError

    multi = np.zeros((6, 9), dtype=bool)
    multi[:, 8] = True
    rec = _tiny_record(np.full(6, 8), multilabels=multi)  # more classes than the DC motor's
    path = save_record(rec, tmp_path / "wide.npz")
    assert load_record(path).labels.tolist() == [8] * 6
    _with_arrays(path, labels=np.full(6, 9))
    with pytest.raises(ParameterError, match=r"class indices in \[0, 9\); found 9"):
        load_record(path)


def test_load_record_without_n_classes_uses_the_class_list(tmp_path: Path) -> None:
    """A file whose header has no n_classes is checked against the six DC-motor classes."""
    import json

    from fdi.data import load_record, save_record
    from fdi.exceptions import ParameterError

    path = save_record(_tiny_record(np.zeros(6, dtype=np.int64)), tmp_path / "old.npz")
    with np.load(path, allow_pickle=False) as data:
        header = json.loads(str(data["header"]))
    del header["n_classes"]
    _with_arrays(path, header=np.array(json.dumps(header)))
    assert load_record(path).labels.tolist() == [0] * 6
    _with_arrays(path, labels=np.full(6, 6))
    with pytest.raises(ParameterError, match=r"class indices in \[0, 6\); found 6"):
        load_record(path)


def test_load_record_refuses_an_empty_file(tmp_path: Path) -> None:
    from fdi.data import load_record
    from fdi.exceptions import ParameterError

    empty = tmp_path / "empty.npz"
    empty.write_bytes(b"")
    with pytest.raises(ParameterError, match=r"'.*empty\.npz' is empty \(0 bytes\)"):
        load_record(empty)
    cut = tmp_path / "cut.npz"
    cut.write_bytes(b"PK")
    with pytest.raises(ParameterError, match=r"'.*cut\.npz' is not a readable fdi-lab record"):
        load_record(cut)
