"""Shared test configuration.

* hypothesis runs deterministically (no unseeded randomness);
* every test process computes on one thread (BLAS, OpenMP, torch): the suite
  runs as two pytest-xdist workers (``addopts`` in ``pyproject.toml``), so two
  single-threaded processes use the two cores of the reference machine
  without oversubscribing them, and the numbers do not depend on how many
  cores a machine has.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from hypothesis import HealthCheck, settings  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

threadpool_limits(limits=1)  # libraries already loaded before this file

settings.register_profile(
    "deterministic",
    derandomize=True,
    deadline=None,
    max_examples=25,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile("deterministic")
