"""Run a suite's jobs locally (joblib) or on a Dask cluster, cached and resumable.

Every job writes its result to ``<out>/cache/<key>.json`` atomically (a
temporary file renamed into place) from inside the worker, the moment it
finishes, so an interrupted sweep (Ctrl-C, a killed worker, a lost node)
loses no finished job and a rerun computes only the missing keys.  A key
hashes the job's whole configuration (:attr:`fdi.bench.jobs.Job.key`), so
editing one method's parameters recomputes exactly that method's jobs.

Parallelism is joblib's: ``n_jobs`` local worker processes (loky), or
``scheduler="tcp://host:8786"`` to send the jobs to a running
``dask.distributed`` scheduler through joblib's ``dask`` backend (the extra
``cluster``; ``scheduler="local"`` starts a :class:`distributed.LocalCluster`,
and ``dask-jobqueue`` gives a SLURM/PBS cluster whose ``scheduler_address``
goes here).  Each worker limits BLAS and torch to ``threads`` threads (default
1 when several jobs run at once) so the jobs do not oversubscribe the cores.

Worker lifetime: a local worker process dies with the process that started
the sweep.  loky's workers otherwise outlive a parent killed by SIGKILL (they
notice only when they ask for the next task, so a long job keeps computing
and writing cache entries).  The first task that runs in a child of the
dispatching process starts a daemon thread there that checks every
:data:`WATCHDOG_INTERVAL_S` seconds whether the process is still the
dispatcher's child (``os.getppid()``; an orphan is re-parented) and ends the
process at once if not; a task that starts after the dispatcher died ends
its worker at once.  This needs no extra dependency and no platform call, and
it avoids the pitfall of Linux's ``PR_SET_PDEATHSIG``, which fires when the
*thread* that forked the worker ends (loky starts replacement workers from
its manager thread).  Dask workers are left to their nannies.

A Dask scheduler address is checked before any work: the client connects
with a timeout of :data:`SCHEDULER_TIMEOUT_S` seconds, and an unreachable
address raises :class:`~fdi.exceptions.SchedulerError` naming it.  An error
raised by a method inside a job arrives as :class:`~fdi.exceptions.JobError`
naming the method, the job and the original error.
"""

from __future__ import annotations

import json
import os
import threading
import time
from collections.abc import Generator, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from fdi.bench.jobs import Job, describe_job, run_job
from fdi.bench.registry import get_method
from fdi.data.record import atomic_write
from fdi.exceptions import JobError, ParameterError, SchedulerError

__all__ = ["SCHEDULER_TIMEOUT_S", "WATCHDOG_INTERVAL_S", "cache_path", "load_cached", "run_jobs"]

#: Seconds a worker's watchdog waits between two checks of its parent.
WATCHDOG_INTERVAL_S = 0.5
#: Seconds to wait for a Dask scheduler to answer before it counts as unreachable.
SCHEDULER_TIMEOUT_S = 5.0

_WATCHDOG: dict[str, int] = {}
_WATCHDOG_LOCK = threading.Lock()


def _watch_parent(parent: int, interval: float) -> None:
    """Daemon-thread body: end this process once it is no longer a child of ``parent``."""
    while True:
        time.sleep(interval)
        if os.getppid() != parent:
            os._exit(1)  # the dispatcher is gone: no cleanup, no further cache writes


def _ensure_watchdog(parent: int | None) -> None:
    """In a local worker of the dispatcher ``parent``, start the parent watchdog once.

    Nothing happens for ``parent=None`` (a serial run or a Dask worker, whose
    nanny looks after it) or in the dispatcher itself.  A worker whose
    dispatcher is already gone when its task starts ends at once.
    """
    if parent is None or os.getpid() == parent:
        return
    if os.getppid() != parent:
        os._exit(1)  # the dispatcher died while this task was queued
    with _WATCHDOG_LOCK:
        if _WATCHDOG.get("pid") == os.getpid():
            return
        _WATCHDOG["pid"] = os.getpid()
        threading.Thread(
            target=_watch_parent,
            args=(parent, WATCHDOG_INTERVAL_S),
            name="fdi-parent-watchdog",
            daemon=True,
        ).start()


def cache_path(out: str | os.PathLike[str], job: Job) -> Path:
    """Where the result of ``job`` is cached under the results folder ``out``."""
    return Path(out) / "cache" / f"{job.key}.json"


def load_cached(out: str | os.PathLike[str], job: Job) -> dict[str, Any] | None:
    """Return the cached result of ``job`` or None (a corrupt file counts as missing)."""
    p = cache_path(out, job)
    if not p.is_file():
        return None
    try:
        res = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    return res if isinstance(res, dict) and res.get("key") == job.key else None


def _execute(job: Job, factory: Any, out: str, threads: int | None) -> dict[str, Any]:
    """Worker side: run one job under a thread limit and cache its result atomically."""
    from threadpoolctl import threadpool_limits

    prev = None
    if threads is not None:
        import torch

        prev = torch.get_num_threads()
        torch.set_num_threads(threads)
    try:
        with threadpool_limits(limits=threads):
            try:
                res = run_job(job, factory)
            except JobError:
                raise
            except Exception as exc:
                raise JobError(f"{describe_job(job)} failed: {type(exc).__name__}: {exc}") from exc
    finally:
        if prev is not None:
            import torch

            torch.set_num_threads(prev)
    text = json.dumps(res, allow_nan=True)
    atomic_write(cache_path(out, job), lambda tmp: tmp.write_text(text, encoding="utf-8"))
    return res


def run_jobs(
    jobs: Sequence[Job],
    out: str | os.PathLike[str],
    *,
    n_jobs: int = 1,
    scheduler: str | None = None,
    threads: int | None = None,
    progress: bool = True,
    desc: str = "jobs",
) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Run ``jobs`` (skipping cached ones) and return their results in job order.

    Parameters
    ----------
    jobs : sequence of Job
    out : path
        Results folder; the cache lives in ``out/cache``.
    n_jobs : int
        Local worker processes (joblib/loky); 1 runs in this process.
    scheduler : str, optional
        ``"tcp://..."`` address of a Dask scheduler, or ``"local"`` for a
        ``LocalCluster`` with ``n_jobs`` single-threaded workers.
    threads : int, optional
        BLAS/torch threads per job; default 1 when jobs run in parallel,
        else the libraries' own default.
    progress : bool
        A tqdm bar over the jobs to compute, with an ETA.
    desc : str
        The bar's label.

    Returns
    -------
    results : list of dict
        One :func:`fdi.bench.jobs.run_job` result per job.
    stats : dict
        ``computed`` and ``cached`` counts and ``wall_time_s``.
    """
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs < 1:
        raise ParameterError(f"n_jobs must be an int >= 1; found {n_jobs!r}")
    if scheduler is not None and not isinstance(scheduler, str):
        raise TypeError(f"scheduler must be a str address or 'local'; found {scheduler!r}")
    t0 = time.perf_counter()
    keys = [j.key for j in jobs]
    if len(set(keys)) != len(keys):
        dup = sorted({k for k in keys if keys.count(k) > 1})
        raise ParameterError(f"two jobs share a configuration (keys {', '.join(dup)})")
    done: dict[str, dict[str, Any]] = {}
    todo: list[Job] = []
    for j in jobs:
        cached = load_cached(out, j)
        if cached is None:
            todo.append(j)
        else:
            done[j.key] = cached
    parallel = n_jobs > 1 or scheduler is not None
    thr = threads if threads is not None else (1 if parallel else None)
    # Jobs that share a data set run as one task, in one worker, so each data set
    # is simulated once (every job is still cached the moment it finishes).
    groups: dict[tuple[str, str, str, int], list[tuple[Job, Any]]] = {}
    for j in todo:
        groups.setdefault((j.preset, j.condition, str(j.snr_db), j.seed), []).append(
            (j, get_method(j.method).factory)
        )
    from tqdm.auto import tqdm

    # Connect first: an unreachable scheduler leaves no cache folder behind.
    backend = _connect(scheduler, n_jobs) if scheduler is not None and groups else None
    try:
        (Path(out) / "cache").mkdir(parents=True, exist_ok=True)
    except BaseException:
        _close(backend)
        raise
    bar = tqdm(total=len(todo), desc=desc, unit="job", disable=not progress or not todo)
    batches = _dispatch(list(groups.values()), str(out), n_jobs, backend, thr)
    try:
        for batch in batches:
            for res in batch:
                done[res["key"]] = res
            bar.update(len(batch))
            last = batch[-1]
            bar.set_postfix_str(
                f"{last['job']['preset']} seed {last['job']['seed']}", refresh=False
            )
    finally:
        batches.close()  # stop the workers' generator before its client goes
        bar.close()
        _close(backend)
    stats = {
        "computed": len(todo),
        "cached": len(jobs) - len(todo),
        "wall_time_s": time.perf_counter() - t0,
    }
    # A result computed for another suite (same configuration) is reported
    # under the requesting job's suite, study and label.
    return [{**done[j.key], "job": asdict(j)} for j in jobs], stats


def _execute_group(
    tasks: list[tuple[Job, Any]], out: str, threads: int | None, parent: int | None = None
) -> list[dict[str, Any]]:
    """Worker side: the jobs of one data set, in order, each cached as it finishes.

    ``parent`` is the process id of the dispatcher; in a child of it the
    parent watchdog runs (module docstring).
    """
    _ensure_watchdog(parent)
    return [_execute(job, factory, out, threads) for job, factory in tasks]


def _connect(scheduler: str, n_jobs: int) -> tuple[Any, Any]:
    """Return ``(client, cluster)`` for ``scheduler``; check that it answers."""
    try:
        from distributed import Client, LocalCluster
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ParameterError(
            "scheduler needs dask.distributed; install the 'cluster' extra "
            "(pip install 'fdi-lab[cluster]')"
        ) from exc
    if scheduler == "local":
        # Dashboard on a free port (":0"): with the default 8787 a second sweep on the
        # same machine fails to start its cluster ("Port 8787 is already in use").
        cluster = LocalCluster(
            n_workers=n_jobs, threads_per_worker=1, processes=True, dashboard_address=":0"
        )
        return Client(cluster), cluster
    if not scheduler.startswith(("tcp://", "tls://", "ucx://", "inproc://")):
        raise ParameterError(
            f"scheduler must be 'local' or an address like tcp://host:8786; found {scheduler!r}"
        )
    try:
        client = Client(scheduler, timeout=SCHEDULER_TIMEOUT_S)
    except (OSError, TimeoutError) as exc:
        raise SchedulerError(
            f"scheduler: cannot reach the Dask scheduler at {scheduler} within "
            f"{SCHEDULER_TIMEOUT_S:g} s ({type(exc).__name__}); start it or check the address"
        ) from exc
    return client, None


def _close(backend: tuple[Any, Any] | None) -> None:
    if backend is None:
        return
    client, cluster = backend
    client.close()
    if cluster is not None:
        cluster.close()


def _dispatch(
    groups: list[list[tuple[Job, Any]]],
    out: str,
    n_jobs: int,
    backend: tuple[Any, Any] | None,
    threads: int | None,
) -> Generator[list[dict[str, Any]], None, None]:
    if not groups:
        return
    if backend is None and n_jobs == 1:
        for tasks in groups:
            for job, factory in tasks:
                yield [_execute(job, factory, out, threads)]
        return
    from joblib import Parallel, delayed, parallel_config

    if backend is None:
        parent = os.getpid()  # the loky workers are its children
        calls = (delayed(_execute_group)(tasks, out, threads, parent) for tasks in groups)
        yield from Parallel(n_jobs=n_jobs, backend="loky", return_as="generator_unordered")(calls)
        return
    calls = (delayed(_execute_group)(tasks, out, threads) for tasks in groups)
    with parallel_config(backend="dask"):
        yield from Parallel(n_jobs=-1, return_as="generator_unordered")(calls)
