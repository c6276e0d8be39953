"""Effect of the labelling rule at a fault onset on every method's accuracy.

The data sets keep the window that straddles an onset and label it by its
last sample (``straddle="last"``).  This script scores the same trained
models of a results folder twice: on every test window, and without the
straddling windows (what ``straddle="drop"`` would leave), with 95 %
bootstrap-by-record intervals.  In each faulty test record the straddling
window is its first fault-labelled one (windows are stored in time order).

    python benchmarks/labelling_rule.py results --study table3 --snr 30
"""

from __future__ import annotations

import argparse
from collections import defaultdict

import numpy as np

from fdi.bench.results import read_tidy, read_windows
from fdi.metrics import bootstrap_interval


def _straddling(record: np.ndarray, y: np.ndarray) -> np.ndarray:
    mask = np.zeros(y.size, dtype=bool)
    for r in np.unique(record):
        idx = np.flatnonzero((record == r) & (y != 0))
        if idx.size:
            mask[idx[0]] = True
    return mask


def main(argv: list[str] | None = None) -> int:
    """Print the accuracy with and without the straddling windows per method."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("results", help="a results folder written by fdi reproduce or fdi bench")
    ap.add_argument("--study", default="table3")
    ap.add_argument("--snr", type=float, default=30.0)
    args = ap.parse_args(argv)
    rows = read_tidy(args.results)
    windows = read_windows(args.results)
    keys: dict[str, set[str]] = defaultdict(set)
    for r in rows:
        if r.get("study") != args.study:
            continue
        try:
            snr = float(r.get("snr_db_resolved", r.get("snr_db")))
        except (TypeError, ValueError):
            continue
        if snr == args.snr and r.get("condition", "nominal") == "nominal":
            keys[str(r["label"])].add(str(r["key"]))
    print("| Method | All windows (last rule) | Without straddling windows (drop rule) |")
    print("|---|---|---|")
    for label in sorted(keys):
        ok_all, ok_drop, rec_all, rec_drop = [], [], [], []
        for key in sorted(keys[label]):
            w = windows.get(key)
            if w is None:
                continue
            rec = np.asarray(w["record"]) + 10**6 * len(ok_all)
            correct = np.asarray(w["y"]) == np.asarray(w["pred"])
            keep = ~_straddling(np.asarray(w["record"]), np.asarray(w["y"]))
            ok_all.append(correct)
            rec_all.append(rec)
            ok_drop.append(correct[keep])
            rec_drop.append(rec[keep])
        if not ok_all:
            continue
        cells = []
        for ok, rec in ((ok_all, rec_all), (ok_drop, rec_drop)):
            v = np.concatenate(ok).astype(float)
            g = np.concatenate(rec)
            ci = bootstrap_interval(v, g, seed=0)
            cells.append(f"{v.mean():.3f} [{ci.low:.3f}, {ci.high:.3f}]")
        print(f"| {label} | {cells[0]} | {cells[1]} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
