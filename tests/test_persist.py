"""Model files: the SHA-256 covers the metadata as well as the arrays."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from safetensors.numpy import load_file, save_file

from baselines._persist import VERSION, read_bundle, write_bundle
from fdi.exceptions import ParameterError


def _rewrite_header(path: Path, edit: Any) -> None:
    """Apply ``edit`` to the JSON header of a bundle, keeping its arrays and digest."""
    from safetensors import safe_open

    with safe_open(str(path), framework="np") as fh:
        header = json.loads(fh.metadata()["fdi"])
    arrays = load_file(str(path))
    edit(header)
    save_file(arrays, str(path), metadata={"fdi": json.dumps(header)})


@pytest.fixture
def bundle(tmp_path: Path) -> Path:
    arrays = {"w": np.arange(6, dtype=np.float64).reshape(2, 3), "b": np.zeros(3)}
    meta = {"channels": [0, 1, 2], "classes": ["a", "b"], "scale": (1.0, 2.0)}
    return write_bundle(tmp_path / "m.safetensors", "Toy", arrays, meta)


def test_round_trip(bundle: Path) -> None:
    arrays, meta = read_bundle(bundle, "Toy")
    assert meta == {"channels": [0, 1, 2], "classes": ["a", "b"], "scale": [1.0, 2.0]}
    np.testing.assert_array_equal(arrays["w"], np.arange(6.0).reshape(2, 3))


@pytest.mark.parametrize(
    "edit",
    [
        lambda h: h["meta"].__setitem__("channels", [0, 1, 7]),
        lambda h: h["meta"].__setitem__("extra", 1),
        lambda h: h["meta"].pop("classes"),
        lambda h: h["meta"].__setitem__("scale", [1.0, 2.5]),
    ],
)
def test_edited_metadata_is_refused_naming_the_file(bundle: Path, edit: Any) -> None:
    _rewrite_header(bundle, edit)
    with pytest.raises(
        ParameterError,
        match=r"'.*m\.safetensors' failed its integrity check \(SHA-256\), which covers the "
        r"arrays and the metadata",
    ):
        read_bundle(bundle, "Toy")


def test_edited_arrays_are_still_refused(bundle: Path) -> None:
    from safetensors import safe_open

    with safe_open(str(bundle), framework="np") as fh:
        text = fh.metadata()["fdi"]
    arrays = load_file(str(bundle))
    arrays["w"][0, 0] = 99.0
    save_file(arrays, str(bundle), metadata={"fdi": text})
    with pytest.raises(ParameterError, match="failed its integrity check"):
        read_bundle(bundle, "Toy")


def test_metadata_key_order_does_not_matter(bundle: Path) -> None:
    def reorder(h: dict[str, Any]) -> None:
        h["meta"] = dict(reversed(list(h["meta"].items())))

    _rewrite_header(bundle, reorder)
    _, meta = read_bundle(bundle, "Toy")
    assert meta["channels"] == [0, 1, 2]


def test_file_of_the_previous_layout_gets_a_clear_error(bundle: Path) -> None:
    _rewrite_header(bundle, lambda h: h.__setitem__("version", 1))
    with pytest.raises(
        ParameterError,
        match=rf"'.*m\.safetensors' is an fdi-lab model file of version 1; this version reads "
        rf"{VERSION} \(written by an older fdi-lab .*fit and save the model again\)",
    ):
        read_bundle(bundle, "Toy")


def test_header_without_a_meta_object_is_refused(bundle: Path) -> None:
    _rewrite_header(bundle, lambda h: h.__setitem__("meta", [1, 2]))
    with pytest.raises(ParameterError, match=r"'.*m\.safetensors' has no metadata object"):
        read_bundle(bundle, "Toy")


def test_foreign_format_is_refused(bundle: Path) -> None:
    _rewrite_header(bundle, lambda h: h.__setitem__("format", "other"))
    with pytest.raises(ParameterError, match=r"is not an fdi-lab model file; expected format"):
        read_bundle(bundle, "Toy")


def test_kind_swapped_in_the_header_is_refused(bundle: Path) -> None:
    _rewrite_header(bundle, lambda h: h.__setitem__("kind", "Other"))
    with pytest.raises(ParameterError, match="failed its integrity check"):
        read_bundle(bundle, "Other")


def test_svm_with_edited_channels_is_refused_at_load(tmp_path: Path) -> None:
    from baselines.svm import SVMClassifier

    rng = np.random.default_rng(0)
    X = rng.normal(size=(12, 3))
    y = np.repeat([0, 1], 6)
    path = SVMClassifier(channels=[0, 1], probability=False).fit(X, y).save(tmp_path / "s.st")
    _rewrite_header(path, lambda h: h["meta"]["params"].__setitem__("channels", [0, 9]))
    with pytest.raises(ParameterError, match=r"'.*s\.st' failed its integrity check"):
        SVMClassifier.load(path)


def test_metadata_that_is_not_json_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match="metadata of Toy is not JSON-serialisable"):
        write_bundle(tmp_path / "x.safetensors", "Toy", {"w": np.zeros(1)}, {"f": object()})
