"""The method and data-set registries behave the same before and after the first lookup."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from typing import Any

import pytest

from fdi.bench import registry
from fdi.datasets import registry as data_registry
from fdi.exceptions import ParameterError


def _factory(**params: Any) -> Any:
    return object()


def _loader(*, seed: int, snr_db: Any, condition: str) -> Any:
    return None


@pytest.fixture
def fresh(monkeypatch: pytest.MonkeyPatch) -> Any:
    """The registries as a new process has them: nothing loaded yet."""
    monkeypatch.setattr(registry, "_REGISTRY", {})
    monkeypatch.setattr(registry, "_STATE", {"builtin": False, "entry_points": False})
    monkeypatch.setattr(data_registry, "_DATASETS", {})
    monkeypatch.setattr(data_registry, "_DATA_STATE", {"loaded": False})
    return registry


@pytest.mark.parametrize("name", ["svm", "kalman-chi2"])
def test_register_existing_name_raises_before_any_lookup(fresh: Any, name: str) -> None:
    with pytest.raises(ParameterError, match=rf"method '{name}' is already registered"):
        fresh.register(name, _factory)
    assert fresh.get_method(name).factory is not _factory


@pytest.mark.parametrize("name", ["svm", "kalman-chi2"])
def test_register_existing_name_raises_after_a_lookup(fresh: Any, name: str) -> None:
    fresh.get_method(name)
    with pytest.raises(ParameterError, match=rf"method '{name}' is already registered"):
        fresh.register(name, _factory)


@pytest.mark.parametrize("name", ["svm", "kalman-chi2"])
@pytest.mark.parametrize("lookup_first", [False, True])
def test_overwrite_replaces_in_both_orders(fresh: Any, name: str, lookup_first: bool) -> None:
    if lookup_first:
        fresh.get_method(name)
    fresh.register(name, _factory, overwrite=True)
    assert fresh.get_method(name).factory is _factory
    assert fresh.available_methods()[name].factory is _factory


def test_new_name_registers_before_any_lookup_and_builtins_stay(fresh: Any) -> None:
    fresh.register("my-detector", _factory, label="Mine")
    names = fresh.available_methods()
    assert names["my-detector"].label == "Mine"
    assert {"svm", "kalman-chi2", "uio-mean", "rule-threshold"} <= set(names)


@pytest.mark.parametrize("lookup_first", [False, True])
def test_register_dataset_same_in_both_orders(fresh: Any, lookup_first: bool) -> None:
    if lookup_first:
        fresh.get_dataset("paper")
    with pytest.raises(ParameterError, match="data set 'paper' is already registered"):
        fresh.register_dataset("paper", _loader)
    fresh.register_dataset("paper", _loader, overwrite=True)
    assert fresh.get_dataset("paper").loader is _loader


def test_register_dataset_argument_errors(fresh: Any) -> None:
    with pytest.raises(ParameterError, match=r"conditions must be a tuple of str; found 'x'"):
        fresh.register_dataset("mine", _loader, conditions="x")
    with pytest.raises(ParameterError, match=r"conditions must name at least one condition"):
        fresh.register_dataset("mine", _loader, conditions=())
    msg = r"train_records must be None or an int >= 1; found 0"
    with pytest.raises(ParameterError, match=msg):
        fresh.register_dataset("mine", _loader, train_records=0)


def test_dc_motor_presets_know_their_training_records(fresh: Any) -> None:
    # train + val records per class (the split of fdi.datasets.make_dataset)
    assert fresh.get_dataset("paper").train_records == 168
    assert fresh.get_dataset("paper-small").train_records == 32
    assert fresh.get_dataset("limit").train_records == 49
    assert fresh.get_dataset("severity-10").train_records == 49


@pytest.mark.parametrize("name", [".", "..", "-x", ".hidden"])
def test_names_must_start_with_a_letter_or_digit(name: str) -> None:
    with pytest.raises(ParameterError, match="name must be non-empty lower-case"):
        registry.register(name, _factory)


def test_fresh_process_register_raises_for_builtin_and_entry_point_names() -> None:
    script = textwrap.dedent(
        """
        from fdi.bench.registry import get_method, register
        from fdi.exceptions import ParameterError

        def f(**params):
            return None

        for name in ("svm", "kalman-chi2"):
            try:
                register(name, f)
            except ParameterError as exc:
                assert "already registered" in str(exc), exc
            else:
                raise SystemExit(f"register({name!r}) did not raise")
            assert get_method(name).factory is not f
        register("svm", f, overwrite=True)
        assert get_method("svm").factory is f
        print("ok")
        """
    )
    out = subprocess.run(
        [sys.executable, "-W", "error", "-c", script],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"
