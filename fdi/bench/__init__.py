"""The benchmark harness: suites -> jobs -> cached results -> tidy tables -> report.

* :mod:`fdi.bench.registry` - method names bound to factories (:func:`register`) and
  data-set names bound to loaders (:func:`register_dataset`);
* :mod:`fdi.bench.suite` - suite TOML files (:func:`load_suite`);
* :mod:`fdi.bench.jobs` - one job: train on the training split, score on the test split;
* :mod:`fdi.bench.runner` - joblib or Dask execution, cached and resumable;
* :mod:`fdi.bench.results` - tidy CSV/Parquet and the manifest;
* :mod:`fdi.bench.tables` - the paper's tables, measured;
* :mod:`fdi.bench.reproduce` - ``fdi reproduce``: runs every study;
* :mod:`fdi.bench.report` - its tables and REPORT.md, from the results files.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from fdi.bench.jobs import Job, run_job
from fdi.bench.registry import (
    DATASET_ENTRY_POINT_GROUP,
    ENTRY_POINT_GROUP,
    DatasetSpec,
    MethodSpec,
    available_datasets,
    available_methods,
    get_dataset,
    get_method,
    register,
    register_dataset,
    unregister,
)
from fdi.bench.results import manifest, read_tidy, tidy_rows, write_results
from fdi.bench.runner import run_jobs
from fdi.bench.suite import Suite, load_suite, parse_suite
from fdi.bench.tables import Table, summary_table

__all__ = [
    "DATASET_ENTRY_POINT_GROUP",
    "ENTRY_POINT_GROUP",
    "DatasetSpec",
    "Job",
    "MethodSpec",
    "Suite",
    "Table",
    "available_datasets",
    "available_methods",
    "get_dataset",
    "get_method",
    "load_suite",
    "manifest",
    "parse_suite",
    "read_tidy",
    "register",
    "register_dataset",
    "run_job",
    "run_jobs",
    "run_suite",
    "summary_table",
    "tidy_rows",
    "unregister",
    "write_results",
]


def run_suite(
    suite: Suite,
    out: str | os.PathLike[str],
    *,
    n_jobs: int = 1,
    scheduler: str | None = None,
    progress: bool = True,
) -> Table:
    """Run a suite's jobs (cached), write its results folder and return the summary table.

    Parameters
    ----------
    suite : Suite
        From :func:`load_suite` or :func:`parse_suite`.
    out : path
        Results folder: ``results.csv``, ``results.parquet``, ``artefacts.json``,
        ``manifest.json`` and the job cache.
    n_jobs, scheduler
        See :func:`fdi.bench.runner.run_jobs`.
    progress : bool
        Progress bar over the jobs.
    """
    if not isinstance(suite, Suite):
        raise TypeError(
            f"suite must be a Suite (load_suite/parse_suite); found {type(suite).__name__}"
        )
    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results, stats = run_jobs(
        suite.jobs(), out, n_jobs=n_jobs, scheduler=scheduler, progress=progress, desc=suite.name
    )
    man = manifest(suites=[suite], stats=stats, wall_time_s=time.perf_counter() - t0)
    write_results(out, results, manifest_data=man)
    return summary_table(tidy_rows(results))
