"""Compare two ``results.csv`` files of ``fdi reproduce`` on every non-timing number.

Two runs of the same configuration must give the same scores, intervals and
counts; only wall-clock measurements (training, prediction and compute
times, latencies) may differ.  Rows are matched on the job's identity
(suite, study, method, label, preset, condition, SNR, seed, training size)
and the metric name, so a job whose cache key changed is still compared.

Usage::

    python benchmarks/compare_results.py BEFORE/results.csv AFTER/results.csv
    python benchmarks/compare_results.py A.csv B.csv --rtol 1e-12 --show 20

Exit status 0 when every non-timing value agrees (NaN equals NaN), 1 when a
value differs or a row is missing on one side, 2 on bad input.
"""

from __future__ import annotations

import argparse
import csv
import math
import re
import sys
from pathlib import Path

#: The columns that identify one number of the tidy table (fdi.bench.results.COLUMNS).
IDENTITY = (
    "suite",
    "study",
    "method",
    "label",
    "preset",
    "condition",
    "snr_db",
    "seed",
    "train_records",
    "metric",
)

#: Metric names that are wall-clock measurements (they vary from run to run).
TIMING = re.compile(r"(^|_)(compute|cpu|latency|wall)(_|$)|_time_s$|_(ms|us|ns)$")


def is_timing(metric: str) -> bool:
    """Return True for a wall-clock metric (``train_time_s``, ``compute_p99_us``, ...).

    Simulated-time metrics (``recovery_time``, ``detection_delay``) are not
    timing: they are numbers of the run and must agree.
    """
    return bool(TIMING.search(metric))


def _read(path: Path) -> dict[tuple[str, ...], str]:
    if not path.is_file():
        raise SystemExit(f"compare_results: error: {path} is not a file")
    with path.open(newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        missing = [c for c in (*IDENTITY, "value") if c not in (reader.fieldnames or ())]
        if missing:
            raise SystemExit(
                f"compare_results: error: {path} lacks the column(s) {', '.join(missing)}"
            )
        rows: dict[tuple[str, ...], str] = {}
        for row in reader:
            key = tuple(row[c] for c in IDENTITY)
            if key in rows and rows[key] != row["value"]:
                raise SystemExit(f"compare_results: error: {path} holds {key} twice")
            rows[key] = row["value"]
    return rows


def _same(a: str, b: str, rtol: float) -> bool:
    if a == b:
        return True
    try:
        x, y = float(a), float(b)
    except ValueError:
        return False
    if math.isnan(x) and math.isnan(y):
        return True
    return math.isclose(x, y, rel_tol=rtol, abs_tol=0.0)


def main(argv: list[str] | None = None) -> int:
    """Run the comparison; return the exit status."""
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    ap.add_argument("before", type=Path, help="the reference results.csv")
    ap.add_argument("after", type=Path, help="the results.csv to check")
    ap.add_argument(
        "--rtol", type=float, default=0.0, help="relative tolerance (default 0: identical)"
    )
    ap.add_argument("--show", type=int, default=10, help="differences to print (default 10)")
    args = ap.parse_args(argv)
    if not (args.rtol >= 0.0 and math.isfinite(args.rtol)):
        ap.error(f"--rtol must be a finite number >= 0; found {args.rtol!r}")
    before, after = _read(args.before), _read(args.after)
    keys = [k for k in before if not is_timing(k[-1])]
    only_before = [k for k in keys if k not in after]
    only_after = [k for k in after if k not in before and not is_timing(k[-1])]
    differ = [k for k in keys if k in after and not _same(before[k], after[k], args.rtol)]
    timing = sum(1 for k in before if is_timing(k[-1]))
    print(
        f"compared {len(keys) - len(only_before)} non-timing values "
        f"({timing} timing values skipped): {len(differ)} differ, "
        f"{len(only_before)} only in {args.before}, {len(only_after)} only in {args.after}"
    )
    for what, items in (("differs", differ), ("only before", only_before)):
        for k in items[: args.show]:
            ident = dict(zip(IDENTITY, k, strict=True))
            old = before[k]
            new = after.get(k, "-")
            print(f"  {what}: {ident} before={old} after={new}")
    for k in only_after[: args.show]:
        print(f"  only after: {dict(zip(IDENTITY, k, strict=True))} after={after[k]}")
    return 1 if differ or only_before or only_after else 0


if __name__ == "__main__":
    sys.exit(main())
