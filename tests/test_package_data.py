"""Package data: the study suites ship inside the wheel and are found where installed.

The wheel is built offline (``pip wheel --no-deps --no-build-isolation``) from a
copy of the packaged sources under ``tmp_path``, so the build writes nothing
(``build/``, ``*.egg-info``) into the source tree and no stale build output of
an earlier build can leak into it.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from fdi.bench.reproduce import STUDIES, _load_suites, default_suites_dir
from fdi.exceptions import ParameterError

ROOT = Path(__file__).resolve().parents[1]
SOURCE_SUITES = ROOT / "fdi" / "bench" / "suites"
#: What the wheel is built from: the build configuration and the packages it finds.
PACKAGED = ("pyproject.toml", "README.md", "fdi", "baselines", "paper_figures")


def _suite_names(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.glob("*.toml"))


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Build the project's wheel once for this module and return its path."""
    src = tmp_path_factory.mktemp("src")
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info", "build")
    for name in PACKAGED:
        path = ROOT / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=ignore)
        else:
            shutil.copy2(path, src / name)
    dist = tmp_path_factory.mktemp("dist")
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation"]
    proc = subprocess.run(
        [*cmd, "--no-index", "--quiet", str(src), "-w", str(dist)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    (whl,) = dist.glob("fdi_lab-*.whl")
    return whl


def test_source_tree_has_every_study_suite() -> None:
    assert {f"{s}.toml" for s in STUDIES} <= set(_suite_names(SOURCE_SUITES))


def test_wheel_ships_every_suite(wheel: Path) -> None:
    with zipfile.ZipFile(wheel) as zf:
        shipped = {n for n in zf.namelist() if n.startswith("fdi/bench/suites/")}
        expected = {f"fdi/bench/suites/{n}" for n in _suite_names(SOURCE_SUITES)}
        assert expected and expected <= shipped
        for name in expected:
            assert zf.read(name) == (ROOT / name).read_bytes()


def test_default_suites_dir_lists_the_source_suites() -> None:
    found = default_suites_dir()
    assert found.is_dir()
    assert _suite_names(found) == _suite_names(SOURCE_SUITES)


def test_missing_suites_dir_names_the_default(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match=r"does not exist.*fdi/bench/suites"):
        _load_suites(tmp_path / "nowhere", quick=True)
