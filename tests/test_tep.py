"""The Tennessee Eastman loader (small generated runs), its harness presets and tables."""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from fdi.bench.tep_tables import (
    classification_table,
    delay_table,
    detection_metrics,
    detection_rows,
    detection_table,
)
from fdi.data.dataset import Split
from fdi.datasets import tep
from fdi.datasets.tep import (
    CHANNELS,
    INPUTS,
    TEP_CLASSES,
    TEP_PRESETS,
    TEPDisturbance,
    TEPPreset,
    load_tep,
    run_plan,
    run_seed,
    simulate_tep,
)
from fdi.exceptions import ParameterError, ShapeError

# Short runs: 3 h sampled every 3 min, the disturbance at 1 h, no warm-up (the
# warm-up has its own tests below; the presets' 36 h would make every test slow).
RUN: dict[str, Any] = {"duration_h": 3.0, "onset_h": 1.0, "warmup_h": 0.0}
TINY = TEPPreset(
    name="tep-tiny",
    idvs=(0, 1, 4),
    class_of={0: 0, 1: 1, 4: 2},
    class_names=("healthy", "idv01", "idv04"),
    runs={"train": 1, "val": 1, "test": 1},
    healthy_runs={"train": 2, "val": 1, "test": 1},
    duration_h=3.0,
    onset_h=1.0,
    warmup_h=0.5,
    window=6,
    stride=3,
)


@pytest.fixture(scope="module", autouse=True)
def _cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """One run cache for the module (the tests share their runs), and the tiny preset."""
    root = tmp_path_factory.mktemp("fdi-cache")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("FDI_CACHE", str(root))
        mp.setitem(TEP_PRESETS, "tep-tiny", TINY)
        yield root


# ------------------------------------------------------------------ no simulator needed
def test_run_seeds_are_odd_distinct_and_deterministic() -> None:
    seeds = {
        run_seed(s, fam, idv, r)
        for s in (0, 1)
        for fam in ("train", "val", "test", "fresh")
        for idv in (0, 1, 2)
        for r in (0, 1)
    }
    assert len(seeds) == 2 * 4 * 3 * 2
    assert all(s % 2 == 1 and 1 <= s < 2**31 for s in seeds)
    assert run_seed(3, "test", 5, 1) == run_seed(3, "test", 5, 1)


def test_run_plan_families_and_sizes() -> None:
    nominal = run_plan("tep", seed=0)
    fresh = run_plan("tep", seed=0, condition="fresh-seed")
    assert len(nominal) == len(fresh) == len(TEP_CLASSES) * 6
    for a, b in zip(nominal, fresh, strict=True):
        if a.split == "test":
            assert b.family == "fresh" and a.family == "test" and a.seed != b.seed
        else:
            assert a == b
    assert len({r.seed for r in nominal}) == len(nominal)  # no two runs share a seed
    assert {r.idv for r in nominal} == set(TEP_CLASSES)
    assert 3 not in TEP_CLASSES and 9 not in TEP_CLASSES and 15 not in TEP_CLASSES
    assert len(TEP_CLASSES) == 18
    detect = run_plan("tep-detect", seed=0)
    assert {r.idv for r in detect} == set(range(21))


def test_disturbance_spec() -> None:
    d = TEPDisturbance(idv=14, onset=3600.0)
    assert (d.kind, d.target, d.mode, d.fault_class) == ("process", "idv14", "sticking", 14)
    np.testing.assert_array_equal(d.activation(np.array([3599.0, 3600.0, 3780.0])), [0, 0, 1])
    assert d.to_dict()["idv"] == 14
    with pytest.raises(ParameterError, match=r"idv must lie in \[1, 28\]"):
        TEPDisturbance(idv=29, onset=0.0)
    with pytest.raises(TypeError, match="idv must be an int"):
        TEPDisturbance(idv=1.5, onset=0.0)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="onset must be finite and >= 0"):
        TEPDisturbance(idv=1, onset=-1.0)


def test_argument_errors() -> None:
    with pytest.raises(ParameterError, match=r"idv must lie in \[0, 28\]"):
        simulate_tep(30, seed=1)
    with pytest.raises(TypeError, match="idv must be an int"):
        simulate_tep("1", seed=1)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="seed must be an int"):
        simulate_tep(1, seed=1.5)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match=r"seed must lie in \[1, 2\*\*32\)"):
        simulate_tep(1, seed=0)
    with pytest.raises(ParameterError, match="duration_h must be > 0"):
        simulate_tep(1, seed=1, duration_h=-1.0)
    with pytest.raises(ParameterError, match="onset_h must lie in"):
        simulate_tep(1, seed=1, duration_h=2.0, onset_h=2.0)
    with pytest.raises(ParameterError, match="sample_h must be a whole multiple"):
        simulate_tep(1, seed=1, sample_h=0.051)
    with pytest.raises(ParameterError, match="duration_h must be a whole multiple"):
        simulate_tep(1, seed=1, duration_h=2.01, onset_h=1.0)
    with pytest.raises(ParameterError, match="onset_h must be a whole multiple"):
        simulate_tep(1, seed=1, duration_h=2.0, onset_h=1.0001)
    with pytest.raises(ParameterError, match="warmup_h must be >= 0"):
        simulate_tep(1, seed=1, warmup_h=-1.0)
    with pytest.raises(ParameterError, match="warmup_h must be finite"):
        simulate_tep(1, seed=1, warmup_h=math.inf)
    with pytest.raises(TypeError, match="warmup_h must be a real number"):
        simulate_tep(1, seed=1, warmup_h="36")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="warmup_h must be a whole multiple of control"):
        simulate_tep(1, seed=1, warmup_h=0.001)
    with pytest.raises(ParameterError, match="snr_db must be 'default' for the TEP"):
        load_tep("tep-tiny", snr_db=20.0)
    with pytest.raises(ParameterError, match="preset must be one of"):
        run_plan("tep-huge")
    with pytest.raises(ParameterError, match="condition must be one of 'nominal', 'fresh-seed'"):
        run_plan("tep", condition="shifted")
    with pytest.raises(ParameterError, match="seed must be a non-negative int"):
        run_plan("tep", seed=-1)
    with pytest.raises(ParameterError, match="family must be one of"):
        run_seed(0, "holdout", 1, 0)
    with pytest.raises(ParameterError, match="replicate must be a non-negative int"):
        run_seed(0, "train", 1, -2)
    with pytest.raises(ParameterError, match="n_jobs must be an int >= 1"):
        tep.generate_runs([], "tep", n_jobs=0)


def test_detection_metrics_by_hand() -> None:
    t = np.arange(1, 21) * 180.0  # the onset at t[4] = 900 s: samples 5-19 are after it
    alarms = np.zeros(20, dtype=int)
    alarms[[1, 6, 8, 9, 10, 11, 12, 13, 15]] = 1
    m = detection_metrics(alarms, t, 900.0)
    assert m["false_alarm_rate"] == pytest.approx(1 / 5)
    assert m["detection_rate"] == pytest.approx(8 / 15)
    assert m["delay_s"] == pytest.approx(t[8] - 900.0)  # samples 8-13: six in a row
    assert detection_metrics(alarms, t, 900.0, consecutive=1)["delay_s"] == pytest.approx(360.0)
    assert detection_metrics(np.zeros(20, int), t, 900.0)["delay_s"] == math.inf
    assert detection_metrics(alarms, t, None) == {"false_alarm_rate": pytest.approx(9 / 20)}
    with pytest.raises(ShapeError, match="alarms and t must have the same length"):
        detection_metrics(alarms[:3], t, 900.0)
    with pytest.raises(ParameterError, match="alarms must hold only 0 and 1"):
        detection_metrics(alarms * 2, t, 900.0)
    with pytest.raises(ParameterError, match="consecutive must be an int >= 1"):
        detection_metrics(alarms, t, 900.0, consecutive=0)


def test_tables_layout() -> None:
    t = np.arange(1, 41, dtype=np.float64) * 180.0
    rows = []
    for run in (0, 1):
        hit = np.r_[np.zeros(10, int), np.ones(30, int)]
        rows += detection_rows("PCA-T²", 1, run, hit, t, 1800.0, seed=0)
        rows += detection_rows("PCA-SPE", 1, run, np.zeros(40, int), t, 1800.0)
        rows += detection_rows(
            "PCA-T²", 0, run, np.r_[np.ones(2, int), np.zeros(38, int)], t, None
        )
        rows += detection_rows("PCA-SPE", 0, run, np.zeros(40, int), t, None)
    table = detection_table(rows, descriptions={1: "A/C feed ratio"})
    assert table.header == ["IDV", "Disturbance", "PCA-T²", "PCA-SPE"]
    assert table.rows[0] == ["1", "A/C feed ratio", "100.0", "0.0"]
    assert table.rows[-1][0] == "FAR" and table.rows[-1][2:] == ["5.0", "0.0"]
    assert "2 test run(s)" in table.caption
    delays = delay_table(rows)
    assert delays.rows == [["1", "3", "n.d."]]  # first sample after the onset: 3 min
    assert "| 1 | 3 | n.d. |" in delays.markdown()
    tidy = [
        {"label": "SVM", "condition": c, "seed": s, "metric": m, "value": v}
        for c, base in (("nominal", 0.9), ("fresh-seed", 0.85))
        for s in (0, 1)
        for m, v in (("accuracy", base + 0.01 * s), ("f1_macro", base - 0.1))
    ]
    cls = classification_table(tidy)
    assert cls.rows[0][0] == "SVM"
    assert cls.rows[0][1] == "90.5 ± 0.7" and cls.rows[0][2] == "85.5 ± 0.7"
    assert cls.rows[0][5:] == ["+5.0", "+5.0"]
    for fn in (detection_table, delay_table, classification_table):
        with pytest.raises(ParameterError, match="needs rows; found none"):
            fn([])


def test_every_preset_warms_up_36_hours() -> None:
    for name in ("tep", "tep-quick", "tep-detect", "tep-detect-quick"):
        assert TEP_PRESETS[name].warmup_h == 36.0


class _FakeResult:
    def __init__(self, time: float, terminated: bool) -> None:
        self.time = time
        self.measurements = np.full(41, time)
        self.implemented_action = np.full(12, 50.0)
        self.shutdown_status = {"terminated": terminated, "message": "fake trip"}


class _FakeSim:
    """A stand-in simulator that trips its shutdown limits at ``trip_h`` of simulated time."""

    trip_h = 0.0

    def __init__(self) -> None:
        self.time = 0.0

    def reset(self, *, seed: float) -> tuple[np.ndarray, dict[str, object]]:
        self.time = 0.0
        return np.zeros(41), {}

    def advance(
        self, action: object, *, control_interval: float, disturbances: object
    ) -> _FakeResult:
        self.time += control_interval
        return _FakeResult(self.time, self.time >= self.trip_h - 1e-9)


class _FakeCtrl:
    class setpoints:  # mirrors tep-studio's attribute name
        production_rate = 22.9

    def reset(self, meas: object, *, time: float) -> None:
        pass

    def compute_action(self, meas: object, *, time: float) -> tuple[np.ndarray, dict[str, object]]:
        return np.full(12, 50.0), {}


def test_shutdown_during_and_after_the_warmup(monkeypatch: pytest.MonkeyPatch) -> None:
    """A trip in the warm-up is an error; a trip after it counts from the recording start."""
    import types

    fake = types.SimpleNamespace(
        TennesseeEastmanProcess=_FakeSim, RickerMultiLoopController=_FakeCtrl, __version__="0"
    )
    monkeypatch.setattr(tep, "_require_tep", lambda: fake)
    monkeypatch.setattr(_FakeSim, "trip_h", 0.5)
    with pytest.raises(RuntimeError, match="tripped its shutdown limits during the healthy warm"):
        simulate_tep(0, seed=1, duration_h=1.0, onset_h=0.5, warmup_h=1.0, cache=False)
    monkeypatch.setattr(_FakeSim, "trip_h", 1.5)  # 0.5 h into the recording: 9 samples kept
    rec = simulate_tep(0, seed=1, duration_h=1.0, onset_h=0.5, warmup_h=1.0, cache=False)
    assert rec.meta["shutdown_h"] == pytest.approx(0.5) and rec.n_samples == 9
    assert rec.meta["warmup_h"] == 1.0
    np.testing.assert_allclose(rec.y[:, 0], 1.0 + 0.05 * np.arange(1, 10))


def test_presets_are_registered_through_entry_points() -> None:
    from fdi.bench.registry import available_methods, get_dataset

    for name in ("tep", "tep-quick", "tep-detect"):
        assert get_dataset(name).conditions == ("nominal", "fresh-seed")
    methods = available_methods()
    for name in ("pca-t2", "pca-spe", "dpca-t2", "dpca-spe"):
        assert name in methods
    assert methods["pca-t2"].label == "PCA-T²"


# ------------------------------------------------------------------ simulated runs
tep_studio = pytest.importorskip("tep_studio")


def test_record_shapes_labels_and_cache(_cache: Path) -> None:
    rec = simulate_tep(1, seed=101, **RUN)
    n = 60
    assert rec.y.shape == (n, 41) and rec.u.shape == (n, 11)
    assert rec.channels == CHANNELS and rec.inputs == INPUTS
    assert rec.fs == pytest.approx(1 / 180)
    np.testing.assert_allclose(rec.t, (np.arange(n) + 1) * 180.0)
    # Sample k is taken at (k + 1) * 3 min: samples 0-19 (up to 1 h) are healthy.
    assert (rec.labels[:20] == 0).all() and (rec.labels[20:] == 1).all()
    assert rec.multilabels is not None and rec.multilabels.shape == (n, 29)
    assert (rec.multilabels.argmax(axis=1) == rec.labels).all()
    (fault,) = rec.faults
    assert isinstance(fault, TEPDisturbance) and fault.onset == 3600.0 and fault.idv == 1
    assert rec.x is None and np.isnan(rec.y_clean).all()
    assert rec.reference is not None and np.ptp(rec.reference) == 0.0
    assert np.isfinite(rec.y).all() and ((rec.u >= 0) & (rec.u <= 100)).all()
    json.dumps(rec.meta)  # only JSON facts in the meta, no arrays
    assert rec.meta["shutdown_h"] is None and rec.meta["seed"] == 101
    (path,) = _cache.glob("tep/idv01_s101_*.npz")
    stamp = path.stat().st_mtime_ns
    again = simulate_tep(1, seed=101, **RUN)
    assert path.stat().st_mtime_ns == stamp  # loaded, not simulated and written again
    np.testing.assert_array_equal(again.y, rec.y)
    np.testing.assert_array_equal(again.u, rec.u)
    assert again.faults == rec.faults
    assert rec.meta["warmup_h"] == 0.0 and rec.meta["config"]["warmup_h"] == 0.0
    # Another protocol is another cache entry; so is another warm-up.
    simulate_tep(1, seed=101, duration_h=2.0, onset_h=1.0, warmup_h=0.0)
    assert len(list(_cache.glob("tep/idv01_s101_*.npz"))) == 2
    warm = simulate_tep(1, seed=101, **{**RUN, "warmup_h": 0.25})
    assert len(list(_cache.glob("tep/idv01_s101_*.npz"))) == 3
    assert warm.meta["warmup_h"] == 0.25 and not np.allclose(warm.y, rec.y)
    path.write_bytes(b"not an npz")  # a damaged cache file is simulated again
    np.testing.assert_array_equal(simulate_tep(1, seed=101, **RUN).y, rec.y)
    assert path.stat().st_size > 1000


def test_seeds_matter_and_disturbances_act() -> None:
    a = simulate_tep(0, seed=101, **RUN)
    b = simulate_tep(0, seed=103, **RUN)
    assert not np.allclose(a.y, b.y)
    assert a.labels.max() == 0 and a.faults == ()
    # IDV 1 and the healthy run with the same seed agree up to the onset, then part.
    f = simulate_tep(1, seed=101, **RUN)
    np.testing.assert_array_equal(f.y[:20], a.y[:20])
    np.testing.assert_array_equal(f.u[:20], a.u[:20])
    assert not np.allclose(f.y[40:], a.y[40:])
    # IDV 4 (reactor cooling water inlet temperature step): the temperature loop
    # opens the reactor cooling water valve XMV(10).
    g = simulate_tep(4, seed=101, **RUN)
    assert g.u[45:, 9].mean() - a.u[45:, 9].mean() > 2.0


def test_no_ground_truth_reaches_the_record() -> None:
    """An independent run through tep-studio: the record holds exactly XMEAS and XMV.

    The run has a 0.25-h warm-up: 100 healthy 9-s steps that the record leaves out.
    """
    rec = simulate_tep(4, seed=107, duration_h=1.0, onset_h=0.5, warmup_h=0.25)
    sim = tep_studio.TennesseeEastmanProcess()
    ctrl = tep_studio.RickerMultiLoopController()
    meas, _ = sim.reset(seed=107.0)
    ctrl.reset(meas, time=0.0)
    idv = np.zeros(28)
    results = []
    for step in range(500):  # 0.25 h warm-up, then 1 h of 9-s control steps
        if step == 300:
            idv[3] = 1.0
        action, _ = ctrl.compute_action(meas, time=sim.time)
        res = sim.advance(action, control_interval=0.0025, disturbances=idv)
        meas = res.measurements
        if step >= 100 and step % 20 == 19:
            results.append(res)
    assert len(results) == rec.n_samples == 20
    np.testing.assert_array_equal(rec.y, np.array([r.measurements for r in results]))
    np.testing.assert_array_equal(rec.u, np.array([r.implemented_action[:11] for r in results]))
    hidden = np.column_stack(
        [
            np.array([r.state[:38] for r in results]),
            np.array([r.disturbances for r in results]),
            np.array([r.disturbance_monitors for r in results]),
            np.array([r.concentration_monitors for r in results]),
        ]
    )
    shown = np.column_stack([rec.y, rec.u])
    for j in range(hidden.shape[1]):
        if np.ptp(hidden[:, j]) == 0.0:
            continue  # a constant hidden column matches nothing informative
        for i in range(shown.shape[1]):
            assert not np.allclose(shown[:, i], hidden[:, j], rtol=1e-9, atol=0.0), (i, j)
    ds = load_tep("tep-tiny")
    for split in (ds.train, ds.val, ds.test):
        assert split.channels == (*CHANNELS, *(f"{c}_cmd" for c in INPUTS), "setpoint")
        for r in split.records:
            assert r.x is None and r.channels == CHANNELS and r.inputs == INPUTS


def test_warmup_record_is_the_tail_of_a_longer_run() -> None:
    """Exact oracle (the simulator is deterministic): a 1-h warm-up then 2 h with the onset
    at 0.5 h are samples 20-59 of a 3-h run without warm-up with the onset at 1.5 h."""
    rec = simulate_tep(1, seed=109, duration_h=2.0, onset_h=0.5, warmup_h=1.0)
    full = simulate_tep(1, seed=109, duration_h=3.0, onset_h=1.5, warmup_h=0.0)
    assert rec.n_samples == 40 and full.n_samples == 60
    np.testing.assert_array_equal(rec.y, full.y[20:])
    np.testing.assert_array_equal(rec.u, full.u[20:])
    np.testing.assert_allclose(rec.t, (np.arange(40) + 1) * 180.0)  # from the recording start
    assert (rec.labels[:10] == 0).all() and (rec.labels[10:] == 1).all()
    np.testing.assert_array_equal(rec.labels, full.labels[20:])
    assert rec.faults[0].onset == 1800.0 and rec.meta["onset_h"] == 0.5
    assert rec.meta["warmup_h"] == 1.0 and rec.meta["shutdown_h"] is None


def test_dataset_splits_onset_labels_and_fresh_seeds() -> None:
    ds = load_tep("tep-tiny")
    assert ds.class_names == ("healthy", "idv01", "idv04")
    assert ds.fs == pytest.approx(1 / 180) and ds.window_len == 6 and ds.snr_db is None
    assert ds.train.X.shape[1:] == (6, 53)
    groups = [set(s.groups.tolist()) for s in (ds.train, ds.val, ds.test)]
    assert not (groups[0] & groups[1]) and not (groups[0] & groups[2])
    assert not (groups[1] & groups[2])
    assert [s.split for s in ds.scenarios].count("train") == 4
    assert all(r.meta["warmup_h"] == 0.5 for r in ds.train.records)  # the preset's warm-up
    assert set(ds.train.y.tolist()) == {0, 1, 2}
    for split in (ds.train, ds.test):
        for rec, g in zip(split.records, sorted(set(split.groups.tolist())), strict=True):
            sel = split.groups == g
            onset = min((f.onset for f in rec.faults), default=math.inf)
            end_t = (split.start[sel] + 6) * 180.0  # time of each window's last sample
            start_t = (split.start[sel] + 1) * 180.0
            y = split.y[sel]
            # Healthy before the onset, the record's class after; straddlers dropped.
            assert (y[end_t <= onset] == 0).all()
            assert (y[start_t > onset] == rec.labels.max()).all()
            assert not ((start_t <= onset) & (end_t > onset)).any()
    fresh = load_tep("tep-tiny", condition="fresh-seed")
    np.testing.assert_array_equal(fresh.train.X, ds.train.X)
    nominal_seeds = {s.seed for s in ds.scenarios if s.split == "test"}
    fresh_seeds = {s.seed for s in fresh.scenarios if s.split == "test"}
    assert not nominal_seeds & fresh_seeds
    assert not np.allclose(fresh.test.X[: len(ds.test.X)], ds.test.X[: len(fresh.test.X)])
    manifest = ds.manifest()
    assert manifest["records"] == {"train": 4, "val": 3, "test": 3}


def test_harness_job_on_tep_with_pca() -> None:
    from fdi.bench.jobs import Job, run_job
    from fdi.bench.registry import get_method, register_dataset

    def load(*, seed: int, snr_db: object, condition: str) -> object:
        ds = load_tep("tep-tiny", seed=seed, snr_db=snr_db, condition=condition)  # type: ignore[arg-type]

        # Binary face: every fault class is "fault" (1).
        def binary(split: Split) -> Split:
            return dataclasses.replace(split, y=np.minimum(split.y, 1))

        return dataclasses.replace(
            ds,
            class_names=("healthy", "fault"),
            train=binary(ds.train),
            val=binary(ds.val),
            test=binary(ds.test),
        )

    register_dataset("tep-tiny-binary", load, conditions=("nominal",), overwrite=True)
    job = Job(
        suite="t",
        study="t",
        method="pca-spe",
        label="PCA-SPE",
        params={"n_components": 5, "false_alarm_rate": 0.2},
        preset="tep-tiny-binary",
    )
    res = run_job(job, get_method("pca-spe").factory)
    m = res["metrics"]
    # Plumbing on three-hour runs (too short to judge the detector): every metric is there.
    for k in ("false_alarm_rate", "missed_detection_rate", "accuracy", "detected_fraction"):
        assert 0.0 <= m[k] <= 1.0
    assert m["delay_median_s"] >= 0.0 and m["train_windows"] > 0
    assert len(res["artefacts"]["timeline"]["pred"]) == len(res["artefacts"]["timeline"]["t"])
    assert res["artefacts"]["class_names"] == ["healthy", "fault"]
