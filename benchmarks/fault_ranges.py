"""Where each fault mode of a preset sits against the detection limit.

For every faulty record of the preset (design seeds, apart from the
benchmark's 0-2), the detectability index of its windows that lie wholly
after the onset (:mod:`fdi.detectability`, in multiples of the limit) is
summarised per mode (and per sensor channel): the lowest decile and the
median, with the magnitude that would put the lowest decile at ``--target``
times the limit if the index grew with the square of the magnitude (exact
for additive faults; a first estimate for the others).  This is how the
``paper`` preset's ``PAPER_RANGES`` were found.

    python benchmarks/fault_ranges.py --preset paper --seeds 100 101
"""

from __future__ import annotations

import argparse
import math
from collections import defaultdict

import numpy as np

from fdi.datasets import make_dataset


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--preset", default="paper")
    ap.add_argument("--seeds", type=int, nargs="+", default=[100, 101])
    ap.add_argument("--snr-db", type=float, default=30.0)
    ap.add_argument("--target", type=float, default=10.0, help="multiple of the limit")
    args = ap.parse_args(argv)
    rows: dict[str, list[tuple[float, float]]] = defaultdict(list)
    for seed in args.seeds:
        ds = make_dataset(args.preset, seed=seed, snr_db=args.snr_db)
        for split in (ds.train, ds.val, ds.test):
            # The split's records are in the order of their (ascending) ids.
            for r, rec in zip(np.unique(split.groups), split.records, strict=True):
                sel = split.groups == r
                if not rec.faults:
                    continue
                f = rec.faults[0]
                k0 = math.ceil(f.onset * rec.fs - 1e-9)
                after = split.detectability[sel][split.start[sel] >= k0]
                if not after.size:
                    continue
                key = f"{f.kind}/{f.target if f.kind == 'sensor' else ''}/{f.mode}".replace(
                    "//", "/"
                )
                mag = abs(f.magnitude) if f.magnitude is not None else math.nan
                rows[key].append((float(np.min(after)), mag))
    print(
        f"{'mode':34s} {'n':>3s} {'min':>9s} {'p10':>9s} {'median':>9s}  "
        f"{'|m| range':>15s}  low for p10>={args.target:g}x"
    )
    for key in sorted(rows):
        a = np.array(rows[key])
        lo, mags = a[:, 0], a[:, 1]
        q10, med = np.quantile(lo, 0.1), np.median(lo)
        with np.errstate(divide="ignore", invalid="ignore"):
            c = lo / mags**2
        need = (
            math.sqrt(args.target / np.quantile(c, 0.1))
            if np.all(np.isfinite(c)) and np.quantile(c, 0.1) > 0
            else math.nan
        )
        print(
            f"{key:34s} {len(a):3d} {lo.min():9.3g} {q10:9.3g} {med:9.3g}  "
            f"[{np.nanmin(mags):.3g}, {np.nanmax(mags):.3g}]  {need:.3g}"
        )


if __name__ == "__main__":
    main()
