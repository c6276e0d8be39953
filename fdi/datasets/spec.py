"""The description of a data set that a benchmark suite can name.

:class:`DatasetSpec` binds a preset name to its loader; the harness
(:func:`fdi.bench.registry.register_dataset`, the ``fdi.datasets`` entry
points) keeps them by name, and the data-set modules build them without
importing the harness.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["DatasetSpec"]


@dataclass(frozen=True)
class DatasetSpec:
    """A data set a suite can name in ``[data] presets``.

    Attributes
    ----------
    name : str
        The preset name.
    loader : callable
        ``loader(seed=int, snr_db=float | "default" | None, condition=str)``
        returns a :class:`fdi.data.Dataset` (train/val/test splits by record).
    conditions : tuple of str
        The conditions the loader accepts.
    description : str
        One line for listings.
    train_records : int or None
        How many records the loader's data set offers for training (its
        train and validation splits, which a job trains on), or ``None``
        where that is not known without building the data set.  Suite
        loading checks ``[data] train_records`` against it.
    """

    name: str
    loader: Callable[..., Any]
    conditions: tuple[str, ...] = ("nominal",)
    description: str = ""
    train_records: int | None = None
