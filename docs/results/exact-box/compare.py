#!/usr/bin/env python3
"""Exact-geometry success and compute medians over common successes, from `bomp bench` JSON lines.

    python3 docs/results/exact-box/compare.py BEFORE.jsonl NOW.jsonl

For each method in NOW: picks, exact successes (of all picks, and of the picks whose target is
not covered), start_in_collision and target_covered counts; and, over the scenes both files
solve with success, the compute-time medians and the mean execution times.
"""
import json
import statistics as st
import sys


def load(path):
    by_method = {}
    with open(path) as f:
        for line in f:
            r = json.loads(line)
            by_method.setdefault(r["method"], {})[r["scene"]] = r
    return by_method


def main(before_path, now_path):
    before, now = load(before_path), load(now_path)
    for m, a in now.items():
        n = len(a)
        exact = sum(1 for r in a.values() if r["success"] and r["exact_ok"])
        sic = sum(1 for r in a.values() if r["status"] in ("start_in_collision", "StartInCollision"))
        cov = sum(1 for r in a.values() if r["status"] == "target_covered")
        print(f"{m}: picks {n}, exact {exact} ({100 * exact / n:.1f} %), "
              f"exact of uncovered {exact}/{n - cov} ({100 * exact / max(1, n - cov):.1f} %), "
              f"start_in_collision {sic}, target_covered {cov}")
        b = before.get(m)
        if not b:
            continue
        common = [s for s in a if s in b and a[s]["success"] and b[s]["success"]]
        if not common:
            continue
        mb = st.median(b[s]["compute_s"] for s in common)
        ma = st.median(a[s]["compute_s"] for s in common)
        eb = st.mean(b[s]["execution_s"] for s in common)
        ea = st.mean(a[s]["execution_s"] for s in common)
        print(f"   {len(common)} common successes: compute median {mb:.3f} s -> {ma:.3f} s "
              f"({ma / mb:.2f}x), execution mean {eb:.3f} s -> {ea:.3f} s")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
