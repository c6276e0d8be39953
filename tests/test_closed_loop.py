"""Training seeds of the closed-loop learned diagnosers."""

from __future__ import annotations

import pytest

from fdi.bench.closed_loop import HELDOUT_SEEDS, TRAIN_SEEDS, training_seeds


def test_training_seeds_quick_and_full() -> None:
    assert training_seeds(quick=True) == (TRAIN_SEEDS[:4], HELDOUT_SEEDS[:2])
    assert training_seeds() == (TRAIN_SEEDS, HELDOUT_SEEDS)
    assert not set(TRAIN_SEEDS) & set(HELDOUT_SEEDS)
    with pytest.raises(TypeError, match="quick must be a bool"):
        training_seeds(quick=1)  # type: ignore[arg-type]
