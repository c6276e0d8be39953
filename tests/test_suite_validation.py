"""Suite files are validated completely when loaded, before any data set is built."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

from fdi.bench import load_suite, parse_suite
from fdi.exceptions import ParameterError


class Toy:
    """A user method with an explicit signature (no ``**kwargs``)."""

    def __init__(self, shrink: float = 0.0) -> None:
        self.shrink = shrink

    def fit(self, X: Any, y: Any) -> Toy:
        return self

    def predict(self, X: Any) -> Any:
        return X


@pytest.fixture(autouse=True)
def toy() -> Any:
    from fdi.bench import register, unregister

    register("toy-sig", Toy, overwrite=True)
    yield
    unregister("toy-sig")


def _doc(
    data: dict[str, Any] | None = None,
    methods: list[dict[str, Any]] | None = None,
    name: Any = "x",
    **extra: Any,
) -> dict[str, Any]:
    return {
        "suite": {"name": name},
        "data": {"presets": ["limit"], **(data or {})},
        "methods": methods or [{"name": "rule-threshold"}],
        **extra,
    }


# ------------------------------------------------------------------ [data]
@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"snr_db": [math.nan]}, r"\[data\] snr_db: expected finite numbers; found nan"),
        ({"snr_db": [math.inf]}, r"\[data\] snr_db: expected finite numbers; found inf"),
        ({"snr_db": [1000]}, r"\[data\] snr_db: expected levels in \[-20, 120\] dB; found 1000"),
        ({"snr_db": [-50.0]}, r"\[data\] snr_db: expected levels in .* found -50.0"),
        ({"snr_db": [30, 30.0]}, r"\[data\] snr_db: every value must appear once; found 30.0"),
        ({"snr_db": [True]}, r"\[data\] snr_db: expected numbers, 'default' or 'none'"),
        (
            {"train_records": [1000]},
            r"\[data\] train_records: preset 'limit' offers at most 49 training records; "
            r"found 1000",
        ),
        ({"train_records": [50]}, r"at most 49 training records; found 50"),
        ({"train_records": [0]}, r"\[data\] train_records: expected 'all' or integers >= 2"),
        ({"train_records": [2.5]}, r"\[data\] train_records: expected 'all' or integers >= 2"),
        ({"train_records": [8, 8]}, r"\[data\] train_records: every value must appear once"),
        ({"seeds": [0, 0]}, r"\[data\] seeds: every value must appear once; found 0 twice"),
        ({"seeds": [1.5]}, r"\[data\] seeds: expected non-negative integers; found 1.5"),
        ({"presets": ["limit", "limit"]}, r"\[data\] presets: every value must appear once"),
        ({"presets": [3]}, r"\[data\] presets: preset must be a str; found int"),
        (
            {"conditions": ["nominal", "nominal"]},
            r"\[data\] conditions: every value must appear once",
        ),
    ],
)
def test_data_values_are_checked_at_load(data: dict[str, Any], match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        parse_suite(_doc(data))


def test_train_records_bound_uses_the_preset_split() -> None:
    ok = parse_suite(_doc({"presets": ["paper"], "train_records": [168, "all"]}))
    assert ok.train_records == (168, "all")
    with pytest.raises(ParameterError, match="preset 'paper' offers at most 168"):
        parse_suite(_doc({"presets": ["paper"], "train_records": [169]}))
    # the smallest preset of the list decides
    with pytest.raises(ParameterError, match="preset 'paper-small' offers at most 32"):
        parse_suite(_doc({"presets": ["paper", "paper-small"], "train_records": [64]}))


def test_valid_snr_levels_pass() -> None:
    s = parse_suite(_doc({"snr_db": ["default", "none", -20, 120, 15.5]}))
    assert s.snr_db == ("default", None, -20.0, 120.0, 15.5)


def test_quick_data_is_checked_and_named_even_without_quick() -> None:
    doc = _doc(quick={"data": {"snr_db": [math.nan]}})
    with pytest.raises(ParameterError, match=r"\[quick\] data snr_db: expected finite numbers"):
        parse_suite(doc)
    with pytest.raises(ParameterError, match=r"\[quick\] data snr_db: expected finite numbers"):
        parse_suite(doc, quick=True)


def test_quick_tables_name_only_methods_of_the_suite() -> None:
    with pytest.raises(ParameterError, match=r"\[quick\] methods: 'svn' is not a \[\[methods\]\]"):
        parse_suite(_doc(quick={"methods": ["svn"]}), quick=True)
    with pytest.raises(ParameterError, match=r"\[quick\] params: 'svn' is not a \[\[methods\]\]"):
        parse_suite(_doc(quick={"params": {"svn": {"C": 1.0}}}))
    with pytest.raises(ParameterError, match=r"\[quick\] params.rule-threshold must be a table"):
        parse_suite(_doc(quick={"params": {"rule-threshold": 3}}))


# ------------------------------------------------------------------ method params
def test_unknown_param_names_the_method_and_lists_the_accepted_ones() -> None:
    with pytest.raises(
        ParameterError,
        match=r"methods\[0\].params \(method 'svm'\): unknown parameter\(s\) Cx; "
        r"SVMClassifier accepts C, channel_names, channels, .*random_state",
    ):
        parse_suite(_doc(methods=[{"name": "svm", "params": {"Cx": 1.0}}]))
    with pytest.raises(
        ParameterError,
        match=r"methods\[1\].params \(method 'uio-mean'\): unknown parameter\(s\) bogus; "
        r"ModelBasedDiagnoser accepts .*false_alarm_rate",
    ):
        methods: list[dict[str, Any]] = [
            {"name": "rule-threshold"},
            {"name": "uio-mean", "params": {"bogus": 1}},
        ]
        parse_suite(_doc(methods=methods))


def test_explicit_signature_factory_is_checked() -> None:
    with pytest.raises(
        ParameterError,
        match=r"methods\[0\].params \(method 'toy-sig'\): unknown parameter\(s\) boom; "
        r"Toy accepts shrink",
    ):
        parse_suite(_doc(methods=[{"name": "toy-sig", "params": {"boom": True}}]))
    assert parse_suite(_doc(methods=[{"name": "toy-sig", "params": {"shrink": 0.5}}]))


def test_bad_param_values_name_the_method() -> None:
    with pytest.raises(
        ParameterError,
        match=r"methods\[0\].params \(method 'svm'\): The 'C' parameter of SVC must be .*"
        r"Got -10 instead",
    ):
        parse_suite(_doc(methods=[{"name": "svm", "params": {"C": -10}}]))
    with pytest.raises(
        ParameterError,
        match=r"\(method 'knn'\): The 'n_neighbors' parameter of KNeighborsClassifier",
    ):
        parse_suite(_doc(methods=[{"name": "knn", "params": {"n_neighbors": 0}}]))
    with pytest.raises(
        ParameterError, match=r"\(method 'patternnet-lm'\): hidden must be an int >= 1; found 0"
    ):
        parse_suite(_doc(methods=[{"name": "patternnet-lm", "params": {"hidden": 0}}]))


def test_quick_params_are_checked_with_the_method() -> None:
    doc = _doc(methods=[{"name": "svm"}], quick={"params": {"svm": {"C": -1.0}}})
    with pytest.raises(
        ParameterError,
        match=r"methods\[0\].params with \[quick\] params.svm \(method 'svm'\): The 'C'",
    ):
        parse_suite(doc)


# ------------------------------------------------------------------ names and labels
@pytest.mark.parametrize("name", ["../../escape", "..", ".", "a/b", "a\\b", " x", "", "-x"])
def test_suite_name_must_be_a_safe_folder_name(name: str) -> None:
    with pytest.raises(ParameterError, match=r"\[suite\] name"):
        parse_suite(_doc(name=name))


def test_suite_name_with_dots_and_dashes_passes() -> None:
    assert parse_suite(_doc(name="My_suite-2.1")).name == "My_suite-2.1"


@pytest.mark.parametrize("label", ["a\nb", "   ", "tab\there"])
def test_labels_are_printable_single_lines(label: str) -> None:
    with pytest.raises(ParameterError, match=r"methods\[0\].label must be printable text"):
        parse_suite(_doc(methods=[{"name": "rule-threshold", "label": label}]))


def test_suite_description_and_study_must_be_strings() -> None:
    doc = _doc()
    doc["suite"]["study"] = 3
    with pytest.raises(ParameterError, match=r"\[suite\] study must be a string; found 3"):
        parse_suite(doc)


def test_load_suite_reports_the_key(tmp_path: Path) -> None:
    f = tmp_path / "s.toml"
    f.write_text(
        '[suite]\nname = "s"\n[data]\npresets = ["limit"]\nsnr_db = [nan]\n'
        '[[methods]]\nname = "rule-threshold"\n',
        encoding="utf-8",
    )
    msg = r"\[data\] snr_db: expected finite numbers; found nan"
    with pytest.raises(ParameterError, match=msg):
        load_suite(f)
