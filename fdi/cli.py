"""The ``fdi`` command.

``fdi simulate``
    one scenario to a ``.npz`` record (and an optional plot);
``fdi dataset``
    a labelled data-set preset, split by record, to a directory;
``fdi reproduce``
    every study of the seed paper, measured: tables, figures and REPORT.md;
``fdi bench``
    any suite file (TOML) through the same harness;
``fdi figures``
    regenerate the figures of a results folder.

Run ``fdi COMMAND --help`` for the options.  Every error prints one line on
stderr and nothing half-written is left behind (an output folder the command
created is removed again while it holds no file):

* status 2: an argument, a suite, a method or a scheduler address is wrong;
  the line names the argument, the method and its job, or the address;
* status 1: the system refused a file operation (an :class:`OSError`; the
  line names the path) or a worker process died;
* status 130: interrupted (Ctrl-C).

``fdi --debug COMMAND ...`` shows the full traceback instead of the line.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

from fdi import __version__
from fdi.faults import MODES, Fault

# Each command imports what it runs inside its handler: the whole stack (numba,
# python-control, matplotlib, the harness) takes seconds to import, and
# ``fdi --help`` or a usage error must not wait for it.  These deferred imports
# point down the layers only (lint-imports checks them like any other).

__all__ = ["main", "parse_fault"]

_T = TypeVar("_T")

_FAULT_HELP = """\
Fault spec: KIND/TARGET[/MODE][=MAGNITUDE][@ONSET][,key=value...]
  e.g.  actuator/drive/loss=0.2@1.0
        sensor/speed/bias=0.05@2
        software/current/dropout=0.1@1,profile=intermittent,period=0.4
        electrical/winding=0.5@1,profile=incipient,ramp_time=2
Extra keys: profile (abrupt|incipient|intermittent), duration, ramp_time,
period, duty, rate.  Kinds and targets:
""" + "\n".join(
    f"  {kind:<11} "
    + ", ".join(t if t != "<channel>" else "any measured channel" for t in targets)
    for kind, targets in MODES.items()
)


def parse_fault(text: str) -> Fault:
    """Parse a fault from the command-line syntax (see ``fdi simulate --help``).

    Parameters
    ----------
    text : str
        ``KIND/TARGET[/MODE][=MAGNITUDE][@ONSET][,key=value...]``.

    Returns
    -------
    Fault
    """
    head, *extras = text.split(",")
    kwargs: dict[str, Any] = {}
    if "@" in head:
        head, onset = head.rsplit("@", 1)
        kwargs["onset"] = _number("onset", onset, text)
    if "=" in head:
        head, magnitude = head.split("=", 1)
        kwargs["magnitude"] = _number("magnitude", magnitude, text)
    parts = head.split("/")
    if len(parts) not in (2, 3) or not all(parts):
        raise ValueError(
            f"--fault must look like KIND/TARGET[/MODE][=MAGNITUDE][@ONSET]; found {text!r}"
        )
    kwargs["kind"], kwargs["target"] = parts[0], parts[1]
    if len(parts) == 3:
        kwargs["mode"] = parts[2]
    for item in extras:
        if "=" not in item:
            raise ValueError(f"--fault extra must be key=value; found {item!r} in {text!r}")
        key, value = item.split("=", 1)
        if key == "profile":
            kwargs[key] = value
        elif key in ("duration", "ramp_time", "period", "duty", "rate"):
            kwargs[key] = _number(key, value, text)
        else:
            raise ValueError(
                f"--fault extra key must be one of profile, duration, ramp_time, period, duty, "
                f"rate; found {key!r}"
            )
    return Fault(**kwargs)


def _number(name: str, value: str, text: str) -> float:
    try:
        return float(value)
    except ValueError:
        raise ValueError(f"--fault {name} must be a number; found {value!r} in {text!r}") from None


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fdi",
        description="Fault detection and isolation for mechatronic systems: simulate plants "
        "with injected faults and build honest labelled data sets.",
    )
    parser.add_argument("--version", action="version", version=f"fdi-lab {__version__}")
    parser.add_argument(
        "--debug",
        action="store_true",
        help="show the full traceback of an error instead of one line",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    sim = sub.add_parser(
        "simulate",
        help="simulate one scenario to a .npz record",
        description="Simulate one scenario and save it as a .npz record (JSON header, no pickle).",
        epilog=_FAULT_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sim.add_argument(
        "--plant",
        choices=("dc_motor", "three_tank"),
        default="dc_motor",
        help="plant model (default: dc_motor, the maxon RE 40 148877)",
    )
    sim.add_argument(
        "--motor",
        default=None,
        help="DC motor parameter preset: maxon-re40-148877 (default) or ctms",
    )
    sim.add_argument("--duration", type=float, default=5.0, help="record length in s (default 5)")
    sim.add_argument(
        "--fs",
        type=float,
        default=None,
        help="sampling rate in Hz (default 2000 for the motor, 1 for the tanks)",
    )
    sim.add_argument("--seed", type=int, default=0, help="seed of profile and noise (default 0)")
    sim.add_argument(
        "--snr-db",
        type=float,
        default=None,
        help="measurement SNR per channel in dB, eq. (10) (default: no noise)",
    )
    sim.add_argument(
        "--fault",
        action="append",
        default=[],
        type=str,
        metavar="SPEC",
        help="inject a fault (repeatable); syntax below",
    )
    sim.add_argument(
        "--closed-loop", action="store_true", help="run the DC motor under its PI speed controller"
    )
    sim.add_argument(
        "--max-memory",
        type=float,
        default=None,
        metavar="GIB",
        help="memory budget of the simulation in GiB (default 2); a longer record is "
        "refused before anything is allocated",
    )
    sim.add_argument("--out", required=True, help="output .npz path")
    sim.add_argument("--plot", default=None, help="also write a plot of all channels (.png/.pdf)")

    ds = sub.add_parser(
        "dataset",
        help="build a labelled data-set preset, split by record",
        description="Simulate a data-set preset and write train/val/test windows split by record "
        "(train.npz, val.npz, test.npz) and manifest.json to a directory.",
    )
    ds.add_argument(
        "--preset",
        required=True,
        choices=("paper", "paper-small", "limit", "extended"),
        help="paper: Table 3's four classes in the paper's regime (faults >= 10x the "
        "detection limit); paper-small: the same, 10 records per class; limit: faults "
        "down to and below the limit; extended: six classes, concurrent faults",
    )
    ds.add_argument("--out", required=True, help="output directory (created if missing)")
    ds.add_argument("--seed", type=int, default=0, help="data-set seed (default 0)")
    ds.add_argument(
        "--snr-db",
        type=float,
        default=None,
        help="measurement SNR in dB (default: the preset's, 30 dB)",
    )
    ds.add_argument("--noiseless", action="store_true", help="no measurement noise")
    ds.add_argument(
        "--condition",
        choices=("nominal", "shifted"),
        default="nominal",
        help="shifted: test records on a perturbed motor and an unseen load profile",
    )
    ds.add_argument(
        "--straddle",
        choices=("last", "drop", "majority"),
        default="last",
        help="label rule for windows across a fault onset (default last: kept, labelled "
        "by its last sample)",
    )
    ds.add_argument("--records", action="store_true", help="also save every full record")
    ds.add_argument("--quiet", action="store_true", help="no progress bar or summary")

    def run_options(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--jobs",
            type=int,
            default=None,
            help="local worker processes (joblib; default: all CPU cores)",
        )
        p.add_argument(
            "--scheduler",
            default=None,
            help="run on Dask: a scheduler address (tcp://host:8786) or 'local' for a "
            "LocalCluster (needs the 'cluster' extra)",
        )
        p.add_argument("--quick", action="store_true", help="apply the suites' [quick] tables")
        p.add_argument("--quiet", action="store_true", help="no progress bar or summary")

    rep = sub.add_parser(
        "reproduce",
        help="measure every method and regenerate the paper's tables and figures",
        description="Run the studies of fdi/bench/suites (Table 3/4, SNR sweep, learning "
        "curve, robustness, extended preset) as one cached, resumable grid and write "
        "results.csv/.parquet, tables/, figures/ and REPORT.md to --out. Interrupt it at "
        "any time: a rerun computes only the jobs that did not finish.",
    )
    rep.add_argument("--out", default="results", help="results folder (default results/)")
    rep.add_argument("--suites", default=None, help="folder of the study suites")
    rep.add_argument("--no-figures", action="store_true", help="tables and report only")
    rep.add_argument(
        "--perf",
        action="store_true",
        help="also run the performance benchmarks of benchmarks/ (about 4 min)",
    )
    run_options(rep)

    bench = sub.add_parser(
        "bench",
        help="run one suite file (TOML) through the harness",
        description="Expand a suite file into its jobs (method x preset x condition x SNR x "
        "seed x training size), run them cached and resumable, write results.csv/.parquet "
        "and manifest.json to --out and print a summary table. See fdi/bench/suites/ for "
        "examples and fdi.bench.suite for the format.",
    )
    bench.add_argument("suite", nargs="?", help="the suite file")
    bench.add_argument("--out", default=None, help="results folder (default results/<name>)")
    bench.add_argument("--list", action="store_true", help="list the registered methods")
    run_options(bench)

    figs = sub.add_parser(
        "figures",
        help="regenerate the figures of a results folder",
        description="Redraw every figure (PNG and PDF) from a results folder's results.csv, "
        "artefacts.json and examples.json alone.",
    )
    figs.add_argument("results", help="results folder written by fdi reproduce / fdi bench")
    figs.add_argument("--out", default=None, help="figure folder (default RESULTS/figures)")
    return parser


def _n_jobs(value: int | None) -> int:
    if value is None:
        return max(1, os.cpu_count() or 1)
    if value < 1:
        raise ValueError(f"--jobs must be >= 1; found {value}")
    return value


def _output_dir(option: str, path: str | os.PathLike[str]) -> Path | None:
    """Create the output folder ``path`` or fail naming ``option``; check it is writable.

    Returns
    -------
    Path or None
        The outermost folder this call created (to remove again if the
        command fails before writing a file), or None if ``path`` existed.
    """
    dest = Path(path)
    top = None
    for folder in (dest, *dest.parents):
        if folder.exists():
            break
        top = folder
    try:
        dest.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(
            f"{option}: cannot create directory {str(dest)!r}: {exc.strerror or exc}"
        ) from None
    try:  # a real write: os.access says yes to root on a read-only mount
        with tempfile.TemporaryFile(dir=dest):
            pass
    except OSError as exc:
        _remove_empty(dest, top)
        raise ValueError(
            f"{option}: directory {str(dest)!r} is not writable: {exc.strerror or exc}"
        ) from None
    return top


def _remove_empty(dest: Path, top: Path | None) -> None:
    """Remove ``dest`` and its parents up to ``top`` while they hold no file."""
    if top is None:
        return
    for folder in sorted((p for p in dest.rglob("*") if p.is_dir()), reverse=True):
        if not any(folder.iterdir()):
            folder.rmdir()
    for folder in (dest, *dest.parents):
        if not folder.is_dir() or any(folder.iterdir()):
            return
        folder.rmdir()
        if folder == top:
            return


def _in_output_dir(option: str, path: str | os.PathLike[str], work: Callable[[], _T]) -> _T:
    """Run ``work`` with ``path`` as a checked output folder; undo an unused new folder."""
    top = _output_dir(option, path)
    try:
        return work()
    except BaseException:
        _remove_empty(Path(path), top)
        raise


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from fdi.bench.reproduce import reproduce

    start = time.perf_counter()
    n_jobs = _n_jobs(args.jobs)
    report = _in_output_dir(
        "--out",
        args.out,
        lambda: reproduce(
            args.out,
            quick=args.quick,
            n_jobs=n_jobs,
            scheduler=args.scheduler,
            suites_dir=args.suites,
            progress=not args.quiet,
            figures=not args.no_figures,
            performance=args.perf,
        ),
    )
    if not args.quiet:
        table = (Path(args.out) / "tables" / "table3.md").read_text(encoding="utf-8")
        print(table)
        print(f"wrote {report} in {time.perf_counter() - start:.0f} s")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from fdi.bench import available_methods, load_suite, run_suite

    if args.list:
        for name, spec in available_methods().items():
            print(f"{name:<18} {spec.family:<12} {spec.description}")
        return 0
    if args.suite is None:
        raise ValueError("suite: give a suite file (or --list)")
    suite = load_suite(args.suite, quick=args.quick)
    out = Path(args.out) if args.out else Path("results") / suite.name
    n_jobs = _n_jobs(args.jobs)
    start = time.perf_counter()
    summary = _in_output_dir(
        "--out",
        out,
        lambda: run_suite(
            suite, out, n_jobs=n_jobs, scheduler=args.scheduler, progress=not args.quiet
        ),
    )
    if not args.quiet:
        print(summary.markdown())
        print(
            f"wrote {out}/results.csv, results.parquet, manifest.json in "
            f"{time.perf_counter() - start:.0f} s"
        )
    return 0


def _cmd_figures(args: argparse.Namespace) -> int:
    from fdi.bench.reproduce import make_figures

    results = Path(args.results)
    dest = Path(args.out) if args.out is not None else results / "figures"
    paths = _in_output_dir("--out", dest, lambda: make_figures(results, dest))
    for p in paths:
        print(p)
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from fdi.control import speed_controller
    from fdi.data.record import save_record
    from fdi.plants.dc_motor import DCMotor
    from fdi.plants.three_tank import ThreeTank
    from fdi.plotting import plot_record
    from fdi.simulate import simulate

    faults = [parse_fault(text) for text in args.fault]
    controller = None
    if args.plant == "dc_motor":
        motor = DCMotor(args.motor)
        fs = 2000.0 if args.fs is None else args.fs
        if args.closed_loop:
            controller = speed_controller(motor, fs)
        plant: Any = motor
    else:
        if args.motor is not None:
            raise ValueError("--motor applies to --plant dc_motor only")
        if args.closed_loop:
            raise ValueError("--closed-loop applies to --plant dc_motor only")
        plant = ThreeTank()
        fs = 1.0 if args.fs is None else args.fs
    max_bytes = None
    if args.max_memory is not None:
        if not (math.isfinite(args.max_memory) and args.max_memory > 0):
            raise ValueError(f"--max-memory must be a number of GiB > 0; found {args.max_memory}")
        max_bytes = args.max_memory * 2**30
    _check_destination("--out", args.out, (".npz",))
    if args.plot:
        _check_destination("--plot", args.plot, (".png", ".pdf"))
    record = simulate(
        plant,
        duration=args.duration,
        fs=fs,
        faults=faults,
        snr_db=args.snr_db,
        controller=controller,
        seed=args.seed,
        max_bytes=max_bytes,
    )
    path = save_record(record, args.out)
    if args.plot:
        try:
            plot = plot_record(record, args.plot)
        except BaseException:
            path.unlink(missing_ok=True)  # all or nothing
            raise
    print(f"wrote {path} ({record.n_samples} samples, {len(record.channels)} channels)")
    if args.plot:
        print(f"wrote {plot}")
    return 0


def _check_destination(option: str, path: str, suffixes: tuple[str, ...]) -> None:
    """Fail before any work if an output file could not be written."""
    dest = Path(path)
    if dest.suffix.lower() not in suffixes:
        raise ValueError(f"{option} must end in {' or '.join(suffixes)}; found {path!r}")
    parent = dest.parent
    if not parent.is_dir():
        raise ValueError(f"{option}: directory {str(parent)!r} does not exist (for {path!r})")
    if not os.access(parent, os.W_OK):
        raise ValueError(f"{option}: directory {str(parent)!r} is not writable (for {path!r})")


def _cmd_dataset(args: argparse.Namespace) -> int:
    from fdi.datasets.motor import make_dataset

    if args.noiseless and args.snr_db is not None:
        raise ValueError("--noiseless and --snr-db exclude each other")
    snr: Any = None if args.noiseless else ("default" if args.snr_db is None else args.snr_db)
    out = Path(args.out)
    created = not out.exists()
    try:  # fail before simulating if the output directory cannot be made
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"--out: cannot create directory {args.out!r}: {exc}") from None
    if not os.access(out, os.W_OK):
        raise ValueError(f"--out: directory {args.out!r} is not writable")
    start = time.perf_counter()
    try:
        ds = make_dataset(
            args.preset,
            seed=args.seed,
            snr_db=snr,
            condition=args.condition,
            straddle=args.straddle,
            progress=not args.quiet,
        )
        root = ds.save(out, records=args.records)
    except BaseException:
        if created and out.is_dir() and not any(out.iterdir()):
            out.rmdir()  # leave nothing behind
        raise
    if not args.quiet:
        man = ds.manifest()
        print(
            f"wrote {root}/{{train,val,test}}.npz and manifest.json "
            f"in {time.perf_counter() - start:.1f} s"
        )
        print(
            f"  windows {ds.train.X.shape[1]} samples x {len(ds.channels)} channels "
            f"({', '.join(ds.channels)}); SNR {ds.snr_db} dB"
        )
        for name in ("train", "val", "test"):
            counts = ", ".join(f"{k} {v}" for k, v in man["class_counts"][name].items())
            print(
                f"  {name:<5} {man['sizes'][name]:>5} windows from "
                f"{man['records'][name]:>3} records: {counts}"
            )
    return 0


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _os_error(exc: OSError) -> str:
    """One line for an OSError: what the system said and the path(s) it names."""
    what = exc.strerror or _one_line(exc)
    paths = [repr(os.fsdecode(f)) for f in (exc.filename, exc.filename2) if f is not None]
    return f"{what}: {' -> '.join(paths)}" if paths else what


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``fdi`` console script; returns the exit status.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0 on success, 2 for a wrong argument, suite, method or scheduler
        address, 1 for a refused file operation or a dead worker, 130 when
        interrupted (module docstring).  With ``--debug`` errors propagate
        with their traceback.
    """
    parser = _build_parser()
    args = parser.parse_args(argv)
    commands = {
        "simulate": _cmd_simulate,
        "dataset": _cmd_dataset,
        "reproduce": _cmd_reproduce,
        "bench": _cmd_bench,
        "figures": _cmd_figures,
    }
    try:
        return commands[args.command](args)
    except KeyboardInterrupt:
        what = (
            "finished jobs are cached; rerun to resume"
            if args.command in ("reproduce", "bench")
            else "no partial output was left"
        )
        print(f"fdi {args.command}: interrupted; {what}", file=sys.stderr)
        return 130
    except Exception as exc:
        if args.debug:
            raise
        if isinstance(exc, (ValueError, TypeError)):
            print(f"fdi {args.command}: error: {_one_line(exc)}", file=sys.stderr)
            return 2
        if isinstance(exc, OSError):
            print(f"fdi {args.command}: error: {_os_error(exc)}", file=sys.stderr)
            return 1
        if type(exc).__name__ == "TerminatedWorkerError":  # joblib/loky: a worker was killed
            print(
                f"fdi {args.command}: a worker process died ({exc.__class__.__name__}); "
                "finished jobs are cached; rerun to resume",
                file=sys.stderr,
            )
            return 1
        raise


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
