#!/usr/bin/env python3
"""Compares two bench record files (JSON lines) pick by pick.

python3 docs/results/code-shape/compare.py BEFORE.jsonl AFTER.jsonl

Prints how many records differ in status, success, exact-geometry result, failed checks,
fallback, execution time or max jerk (1e-9 relative), and per method the compute-time medians,
means and the distribution of the per-pick ratio after/before (machine noise shows there), and,
where both files have them, the QP solves (deterministic: no timing noise).
"""
import json
import statistics as st
import sys


def load(path):
    out = {}
    with open(path) as f:
        for line in f:
            r = json.loads(line)
            out[(r["scene"], r["method"], r["seed"])] = r
    return out


def main(before_path, after_path):
    a, b = load(before_path), load(after_path)
    common = sorted(set(a) & set(b))
    print(f"records: before {len(a)}, after {len(b)}, common {len(common)}")
    diffs = []
    for k in common:
        x, y = a[k], b[k]
        for f in ["status", "success", "exact_ok", "failed_checks", "fallback"]:
            if x.get(f) != y.get(f):
                diffs.append((k, f, x.get(f), y.get(f)))
        for f in ["execution_s", "max_jerk"]:
            u, v = x.get(f), y.get(f)
            if (u is None) != (v is None) or (u is not None and abs(u - v) > 1e-9 * max(1.0, abs(u))):
                diffs.append((k, f, u, v))
    print(f"records with a different result: {len(diffs)}")
    for d in diffs[:20]:
        print("  ", d)
    for m in sorted({k[1] for k in common}):
        keys = [k for k in common if k[1] == m]
        ok = [k for k in keys if a[k].get("success") and b[k].get("success")]
        if not ok:
            continue
        ca = [a[k]["compute_s"] for k in ok]
        cb = [b[k]["compute_s"] for k in ok]
        ratios = sorted(y / x for x, y in zip(ca, cb) if x > 0)
        n = len(ratios)
        print(
            f"{m:10s} {len(ok):4d} successes: compute median {st.median(ca)*1e3:7.1f} -> {st.median(cb)*1e3:7.1f} ms,"
            f" mean {st.mean(ca)*1e3:7.1f} -> {st.mean(cb)*1e3:7.1f} ms;"
            f" per-pick ratio median {st.median(ratios):.3f} (p10 {ratios[n//10]:.3f}, p90 {ratios[9*n//10]:.3f});"
            f" exact-geometry successes {sum(1 for k in keys if a[k].get('exact_ok'))} -> {sum(1 for k in keys if b[k].get('exact_ok'))}"
        )
        # QP solves (records from 2026-12-24 on): the effort without the machine's timing noise.
        counted = [k for k in keys if a[k].get("qp_solves") is not None and b[k].get("qp_solves") is not None]
        qa = [a[k]["qp_solves"] for k in counted]
        qb = [b[k]["qp_solves"] for k in counted]
        if counted:
            print(
                f"{'':10s} QP solves over the {len(counted)} planned picks: median {st.median(qa)} -> {st.median(qb)},"
                f" total {sum(qa)} -> {sum(qb)}"
            )


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
