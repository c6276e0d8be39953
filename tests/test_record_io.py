"""Saving and loading records and data sets: exact round trips, no pickle, no partial files."""

from __future__ import annotations

import json
import os
import stat
import zipfile
from pathlib import Path

import numpy as np
import pytest

import fdi
from fdi.control import speed_controller
from fdi.data.dataset import Dataset
from fdi.data.record import (
    FORMAT_VERSION,
    Record,
    atomic_write,
    load_record,
    save_record,
)
from fdi.datasets.motor import make_dataset
from fdi.exceptions import ParameterError
from fdi.faults import Fault
from fdi.plants.dc_motor import DCMotor
from fdi.plants.three_tank import ThreeTank
from fdi.simulate import simulate

ARRAYS = ("t", "u", "y", "y_clean", "labels", "multilabels", "x", "reference")
SPLITS = ("train", "val", "test")

OPEN_FAULTS = (
    Fault(kind="actuator", target="drive", mode="loss", magnitude=0.25, onset=0.05),
    Fault(
        kind="sensor",
        target="speed",
        mode="bias",
        magnitude=-0.04,
        onset=0.08,
        profile="incipient",
        ramp_time=0.05,
    ),
    Fault(
        kind="software",
        target="current",
        mode="dropout",
        magnitude=0.3,
        onset=0.1,
        profile="intermittent",
        period=0.04,
        duty=0.5,
    ),
)
CLOSED_FAULTS = (
    Fault(kind="mechanical", target="load", mode="step", magnitude=0.2, onset=0.1, duration=0.05),
    Fault(kind="software", target="speed", mode="frozen", onset=0.12),
)


def _files(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir())


@pytest.fixture(scope="module")
def records() -> dict[str, Record]:
    motor = DCMotor()
    return {
        "open": simulate(motor, duration=0.2, fs=2000.0, faults=OPEN_FAULTS, snr_db=30.0, seed=4),
        "closed": simulate(
            motor,
            duration=0.2,
            fs=2000.0,
            faults=CLOSED_FAULTS,
            snr_db=25.0,
            seed=5,
            controller=speed_controller(motor, 2000.0),
        ),
        "tank": simulate(
            ThreeTank(),
            duration=30.0,
            fs=1.0,
            seed=2,
            faults=[Fault(kind="mechanical", target="leak1", magnitude=0.3, onset=10.0)],
        ),
    }


@pytest.fixture(params=["open", "closed", "tank"])
def record(request: pytest.FixtureRequest, records: dict[str, Record]) -> Record:
    return records[request.param]


@pytest.fixture(scope="module")
def dataset() -> Dataset:
    return make_dataset("limit", seed=0)


@pytest.fixture(scope="module")
def saved_dataset(dataset: Dataset, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("ds") / "nested" / "paper"
    returned = dataset.save(out)
    assert returned == out
    return out


# ------------------------------------------------------------ round trip
def test_fixture_records_are_interesting(records: dict[str, Record]) -> None:
    """The round trip is only worth something if the records carry NaN, faults and a loop."""
    assert np.isnan(records["open"].y).any()
    assert not np.isnan(records["open"].y_clean[:, 2]).any()
    assert records["closed"].reference is not None
    assert records["open"].reference is None
    assert set(np.unique(records["open"].labels)) == {0, 1}
    assert records["open"].multilabels[:, [1, 2, 5]].any(axis=0).all()


def test_round_trip_is_exact(record: Record, tmp_path: Path) -> None:
    path = save_record(record, tmp_path / "rec.npz")
    assert path == tmp_path / "rec.npz"
    loaded = load_record(path)
    for name in ARRAYS:
        a, b = getattr(record, name), getattr(loaded, name)
        if a is None:
            assert b is None, name
            continue
        a = np.asarray(a)
        assert b.dtype == a.dtype, name
        assert b.shape == a.shape, name
        assert b.tobytes() == a.tobytes(), name  # bit for bit, NaN included
    assert loaded.fs == record.fs
    assert isinstance(loaded.fs, float)
    assert loaded.channels == record.channels
    assert loaded.inputs == record.inputs
    assert isinstance(loaded.channels, tuple)
    assert loaded.faults == record.faults
    assert all(isinstance(f, Fault) for f in loaded.faults)
    assert loaded.meta == record.meta
    assert loaded.n_samples == record.n_samples


def test_round_trip_keeps_nan_positions(records: dict[str, Record], tmp_path: Path) -> None:
    rec = records["open"]
    loaded = load_record(save_record(rec, tmp_path / "nan.npz"))
    np.testing.assert_array_equal(np.isnan(loaded.y), np.isnan(rec.y))
    assert np.array_equal(loaded.y, rec.y, equal_nan=True)


def test_round_trip_of_frozen_and_duration(records: dict[str, Record], tmp_path: Path) -> None:
    loaded = load_record(save_record(records["closed"], tmp_path / "closed.npz"))
    frozen = [f for f in loaded.faults if f.mode == "frozen"]
    assert frozen and frozen[0].magnitude is None
    step = [f for f in loaded.faults if f.mode == "step"]
    assert step and step[0].duration == 0.05
    assert loaded.meta["loop"] == "closed"


def test_round_trip_record_without_optional_arrays(tmp_path: Path) -> None:
    n = 4
    rec = Record(
        t=np.arange(n) / 10.0,
        u=np.ones((n, 1)),
        y=np.full((n, 2), 0.5),
        y_clean=np.zeros((n, 2)),
        labels=np.array([0, 0, 2, 2]),
        fs=10.0,
        channels=("a", "b"),
        inputs=("v",),
        meta={"note": "hand-made", "nested": {"k": [1, 2]}},
    )
    loaded = load_record(save_record(rec, tmp_path / "small.npz"))
    assert loaded.multilabels is None and loaded.x is None and loaded.reference is None
    assert loaded.faults == ()
    assert loaded.meta == rec.meta
    np.testing.assert_array_equal(loaded.labels, rec.labels)


def test_file_loads_without_pickle(records: dict[str, Record], tmp_path: Path) -> None:
    rec = records["open"]
    path = save_record(rec, tmp_path / "plain.npz")
    with np.load(path, allow_pickle=False) as data:
        assert set(data.files) == {"header", *ARRAYS} - {"reference"}
        header = json.loads(str(data["header"]))
        for name in set(ARRAYS) - {"reference"}:
            assert data[name].dtype != object
        np.testing.assert_array_equal(data["labels"], rec.labels)
    assert header["format"] == "fdi-lab-record"
    assert header["version"] == FORMAT_VERSION
    assert header["fs"] == 2000.0
    assert header["channels"] == list(rec.channels)
    assert header["inputs"] == list(rec.inputs)
    assert [Fault.from_dict(f) for f in header["faults"]] == list(OPEN_FAULTS)
    assert zipfile.is_zipfile(path)


def test_save_overwrites_existing_file(records: dict[str, Record], tmp_path: Path) -> None:
    path = tmp_path / "rec.npz"
    save_record(records["closed"], path)
    save_record(records["open"], path)
    assert load_record(path).faults == OPEN_FAULTS
    assert _files(tmp_path) == ["rec.npz"]


def test_saved_file_respects_umask(records: dict[str, Record], tmp_path: Path) -> None:
    """A saved record gets the permissions of any new file (0o666 & ~umask), not 0o600."""
    old = os.umask(0o022)
    try:
        path = save_record(records["open"], tmp_path / "perm.npz")
    finally:
        os.umask(old)
    assert oct(stat.S_IMODE(path.stat().st_mode)) == oct(0o644)


# ---------------------------------------------------------- save errors
@pytest.mark.parametrize("name", ["rec.txt", "rec", "rec.npz.bak", "rec.NPZ"])
def test_save_requires_npz_suffix(records: dict[str, Record], tmp_path: Path, name: str) -> None:
    with pytest.raises(ParameterError, match=r"path must end in '\.npz'; found '.*" + name + "'"):
        save_record(records["open"], tmp_path / name)
    assert _files(tmp_path) == []


def test_save_to_missing_directory(records: dict[str, Record], tmp_path: Path) -> None:
    dest = tmp_path / "missing" / "rec.npz"
    with pytest.raises(
        ParameterError,
        match=r"Cannot write '.*missing/rec\.npz': directory '.*missing' does not exist",
    ):
        save_record(records["open"], dest)
    assert not (tmp_path / "missing").exists()
    assert _files(tmp_path) == []


def test_save_under_a_file(records: dict[str, Record], tmp_path: Path) -> None:
    (tmp_path / "plain").write_text("x")
    with pytest.raises(ParameterError, match=r"directory '.*plain' does not exist"):
        save_record(records["open"], tmp_path / "plain" / "rec.npz")
    assert (tmp_path / "plain").read_text() == "x"


def test_save_to_read_only_directory(records: dict[str, Record], tmp_path: Path) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("running as a user (root) who can write to a 0o500 directory")
        with pytest.raises(
            ParameterError,
            match=r"Cannot write '.*rec\.npz': directory '.*ro' "
            r"is not writable",
        ):
            save_record(records["open"], ro / "rec.npz")
        assert _files(ro) == []
    finally:
        ro.chmod(0o700)


def test_save_to_unwritable_directory_reported(
    records: dict[str, Record], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Same check without relying on file permissions (which root ignores)."""
    real_access = os.access

    def access(path: object, mode: int, *args: object, **kwargs: object) -> bool:
        if mode == os.W_OK and Path(path) == tmp_path:  # type: ignore[arg-type]
            return False
        return real_access(path, mode, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(os, "access", access)
    with pytest.raises(ParameterError, match=r"directory '.*' is not writable"):
        save_record(records["open"], tmp_path / "rec.npz")
    monkeypatch.undo()
    assert _files(tmp_path) == []


def test_save_rejects_non_record(tmp_path: Path) -> None:
    with pytest.raises(TypeError, match=r"record must be a Record; found dict"):
        save_record({"t": [0.0]}, tmp_path / "rec.npz")  # type: ignore[arg-type]
    assert _files(tmp_path) == []


# ---------------------------------------------------------- atomic write
class _Boom(RuntimeError):
    pass


def _failing_writer(tmp: Path) -> None:
    with open(tmp, "wb") as fh:
        fh.write(b"partial " * 1000)
        fh.flush()
    raise _Boom("disk full half-way")


def test_atomic_write_failure_keeps_previous_content(tmp_path: Path) -> None:
    dest = tmp_path / "out.bin"
    dest.write_bytes(b"previous content")
    with pytest.raises(_Boom, match="half-way"):
        atomic_write(dest, _failing_writer)
    assert dest.read_bytes() == b"previous content"
    assert _files(tmp_path) == ["out.bin"]  # no temporary sibling left


def test_atomic_write_failure_creates_nothing(tmp_path: Path) -> None:
    with pytest.raises(_Boom):
        atomic_write(tmp_path / "new.bin", _failing_writer)
    assert _files(tmp_path) == []


def test_atomic_write_interrupt_leaves_nothing(tmp_path: Path) -> None:
    def interrupted(tmp: Path) -> None:
        tmp.write_bytes(b"abc")
        raise KeyboardInterrupt

    dest = tmp_path / "out.bin"
    dest.write_bytes(b"old")
    with pytest.raises(KeyboardInterrupt):
        atomic_write(dest, interrupted)
    assert dest.read_bytes() == b"old"
    assert _files(tmp_path) == ["out.bin"]


def test_atomic_write_success(tmp_path: Path) -> None:
    dest = tmp_path / "out.bin"
    dest.write_bytes(b"old")
    seen: list[Path] = []

    def writer(tmp: Path) -> None:
        seen.append(tmp)
        assert tmp.parent == tmp_path and tmp != dest
        tmp.write_bytes(b"new content")

    assert atomic_write(dest, writer) == dest
    assert dest.read_bytes() == b"new content"
    assert not seen[0].exists()
    assert _files(tmp_path) == ["out.bin"]


def test_atomic_write_relative_path(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    atomic_write("rel.txt", lambda tmp: tmp.write_text("hi"))
    assert (tmp_path / "rel.txt").read_text() == "hi"


def test_atomic_write_missing_directory(tmp_path: Path) -> None:
    called: list[Path] = []
    with pytest.raises(ParameterError, match=r"directory '.*nowhere' does not exist"):
        atomic_write(tmp_path / "nowhere" / "f.bin", called.append)
    assert called == []


# ----------------------------------------------------------- load errors
def test_load_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match=r"No record file at '.*absent\.npz'"):
        load_record(tmp_path / "absent.npz")


def test_load_directory(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match=r"No record file at '.*'"):
        load_record(tmp_path)


def test_load_npz_without_header(tmp_path: Path) -> None:
    path = tmp_path / "other.npz"
    np.savez(path, a=np.arange(3))
    match = r"'.*other\.npz' is not an fdi-lab record \(no header\)"
    with pytest.raises(ParameterError, match=match):
        load_record(path)


def test_load_npz_with_foreign_header(tmp_path: Path) -> None:
    path = tmp_path / "foreign.npz"
    np.savez(path, header=np.array(json.dumps({"format": "someone-else"})), t=np.arange(3.0))
    with pytest.raises(ParameterError, match=r"'.*foreign\.npz' is not an fdi-lab record$"):
        load_record(path)


def test_load_split_file_is_not_a_record(saved_dataset: Path) -> None:
    with pytest.raises(ParameterError, match=r"'.*train\.npz' is not an fdi-lab record"):
        load_record(saved_dataset / "train.npz")


def test_load_other_format_version(records: dict[str, Record], tmp_path: Path) -> None:
    src = save_record(records["open"], tmp_path / "v1.npz")
    with np.load(src, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    header = json.loads(str(arrays.pop("header")))
    header["version"] = 99
    path = tmp_path / "v99.npz"
    np.savez(path, header=np.array(json.dumps(header)), **arrays)
    with pytest.raises(
        ParameterError, match=r"'.*v99\.npz' has record format version 99; this version reads 1"
    ):
        load_record(path)


def test_load_file_that_is_not_npz(tmp_path: Path) -> None:
    path = tmp_path / "junk.npz"
    path.write_bytes(b"this is not a zip archive\n")
    with pytest.raises(ParameterError, match=r"junk\.npz"):
        load_record(path)


def test_load_header_that_is_not_json(tmp_path: Path) -> None:
    path = tmp_path / "badheader.npz"
    np.savez(path, header=np.array("not json {"), t=np.arange(3.0))
    with pytest.raises(ParameterError, match=r"badheader\.npz"):
        load_record(path)


def test_load_header_missing_fields(tmp_path: Path) -> None:
    path = tmp_path / "partial.npz"
    header = {"format": "fdi-lab-record", "version": FORMAT_VERSION}
    np.savez(path, header=np.array(json.dumps(header)), t=np.arange(3.0))
    with pytest.raises(ParameterError, match=r"partial\.npz"):
        load_record(path)


# -------------------------------------------------------------- data set
def test_dataset_save_writes_four_files(saved_dataset: Path) -> None:
    assert _files(saved_dataset) == ["manifest.json", "test.npz", "train.npz", "val.npz"]


@pytest.mark.parametrize("split", SPLITS)
def test_dataset_split_files_match(dataset: Dataset, saved_dataset: Path, split: str) -> None:
    s = getattr(dataset, split)
    with np.load(saved_dataset / f"{split}.npz", allow_pickle=False) as data:
        assert set(data.files) == {
            "header",
            "X",
            "y",
            "Y",
            "groups",
            "start",
            "closed_loop",
            "detectability",
        }
        for key in ("X", "y", "Y", "groups", "start", "closed_loop", "detectability"):
            got, want = data[key], getattr(s, key)
            assert got.dtype == want.dtype, key
            assert got.tobytes() == want.tobytes(), key
        header = json.loads(str(data["header"]))
    assert header["channels"] == list(dataset.channels)
    assert header["class_names"] == list(dataset.class_names)
    assert s.y.size > 0


def test_dataset_manifest_matches(dataset: Dataset, saved_dataset: Path) -> None:
    man = json.loads((saved_dataset / "manifest.json").read_text())
    assert man["preset"] == "limit"
    assert man["seed"] == 0
    assert man["condition"] == "nominal"
    assert man["snr_db"] == 30.0
    assert man["fs"] == dataset.fs
    assert man["window_len"] == dataset.window_len == 200
    assert man["channels"] == list(dataset.channels)
    assert man["class_names"] == ["healthy", "actuator", "sensor", "mechanical"]
    for split in SPLITS:
        s = getattr(dataset, split)
        assert man["sizes"][split] == s.y.size == s.X.shape[0]
        assert man["records"][split] == len(s.records)
        assert man["class_counts"][split] == s.class_counts
        assert sum(man["class_counts"][split].values()) == s.y.size
    assert sum(man["records"].values()) == len(dataset.scenarios) == 60
    assert len(man["scenarios"]) == 60
    versions = man["versions"]
    assert set(versions) >= {"fdi-lab", "numpy", "scipy", "control", "scikit-learn", "python"}
    assert versions["fdi-lab"] == fdi.__version__
    assert versions["numpy"] == np.__version__
    assert man == json.loads(json.dumps(dataset.manifest()))


def test_dataset_save_into_existing_directory(dataset: Dataset, tmp_path: Path) -> None:
    (tmp_path / "keep.txt").write_text("mine")
    dataset.save(tmp_path)
    assert _files(tmp_path) == ["keep.txt", "manifest.json", "test.npz", "train.npz", "val.npz"]
    assert (tmp_path / "keep.txt").read_text() == "mine"


def test_dataset_save_under_a_file(dataset: Dataset, tmp_path: Path) -> None:
    blocker = tmp_path / "blocker"
    blocker.write_text("not a directory")
    with pytest.raises(ParameterError, match=r"Cannot create output directory '.*blocker/out'"):
        dataset.save(blocker / "out")
    assert blocker.read_text() == "not a directory"
    assert _files(tmp_path) == ["blocker"]


def test_dataset_save_onto_a_file(dataset: Dataset, tmp_path: Path) -> None:
    target = tmp_path / "file"
    target.write_text("x")
    with pytest.raises(ParameterError, match=r"Cannot create output directory '.*file'"):
        dataset.save(target)
    assert target.read_text() == "x"
