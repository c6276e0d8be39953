"""Compare the per-job caches of two ``fdi reproduce`` runs on every non-timing metric.

A partial check of two full reproductions: jobs are matched by their cache
key (the hash of the job's configuration) and every metric that is not a
wall-clock measurement (:func:`compare_results.is_timing`) must agree, as
well as the per-window outcomes.  Jobs present in only one cache are counted,
not compared.

Usage::

    python benchmarks/compare_caches.py BEFORE/cache AFTER/cache
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from compare_results import is_timing


def _load(folder: Path) -> dict[str, dict[str, object]]:
    if not folder.is_dir():
        raise SystemExit(f"compare_caches: error: {folder} is not a folder")
    out = {}
    for p in sorted(folder.glob("*.json")):
        data = json.loads(p.read_text(encoding="utf-8"))
        if "metrics" in data:
            out[p.stem] = data
    return out


def _same(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def main(argv: list[str] | None = None) -> int:
    """Run the comparison; return 0 when every common job agrees, else 1."""
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    args = ap.parse_args(argv)
    a, b = _load(args.before), _load(args.after)
    common = sorted(set(a) & set(b))
    bad = []
    values = 0
    for key in common:
        ma, mb = a[key]["metrics"], b[key]["metrics"]
        assert isinstance(ma, dict) and isinstance(mb, dict)
        names = sorted(n for n in set(ma) | set(mb) if not is_timing(n))
        values += len(names)
        diff = [n for n in names if not _same(ma.get(n), mb.get(n))]
        wa = a[key].get("artefacts", {}).get("windows")  # type: ignore[union-attr]
        wb = b[key].get("artefacts", {}).get("windows")  # type: ignore[union-attr]
        if wa != wb:
            diff.append("artefacts.windows")
        if diff:
            bad.append((key, diff))
    print(
        f"{len(common)} jobs in both caches ({len(a)} before, {len(b)} after), "
        f"{values} non-timing values compared: {len(bad)} jobs differ"
    )
    for key, diff in bad[:10]:
        print(f"  {key}: {', '.join(diff[:8])}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
