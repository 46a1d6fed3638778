#!/usr/bin/env python3
"""Summary of `bomp bench --out` JSON lines: per method, exact-geometry success over the picks,
and on the picks every method solves exactly (common successes): mean execution time, median and
mean compute time, and their ratios to bomp-cold's; plus how often the learned start fell back.

    python3 docs/results/learned/summary.py docs/results/learned/bench.jsonl [more.jsonl ...]

Later files' records replace earlier ones for the same (method, scene). NAME=FILE reads FILE
with its methods renamed NAME (one method per such file), e.g. bomp-1k=bench_bomp-1000.jsonl for
a learning-curve run.
"""
import collections
import json
import statistics as st
import sys

by = collections.defaultdict(dict)
for arg in sys.argv[1:]:
    name, path = arg.split("=", 1) if "=" in arg else (None, arg)
    for line in open(path):
        r = json.loads(line)
        by[name or r["method"]][r["scene"]] = r
methods = list(by)
common = set.intersection(*[{s for s, r in by[m].items() if r["exact_ok"]} for m in methods])
print(f"{len(common)} picks solved (exact geometry) by every method: {', '.join(methods)}")
cold = by.get("bomp-cold")
ref = None
if cold:
    c = [cold[s] for s in common]
    ref = (st.mean(r["execution_s"] for r in c), st.median(r["compute_s"] for r in c))
print("| method | exact success | exec mean (s) | exec / cold | compute median (s) | compute / cold | compute mean (s) | fell back |")
print("|---|---|---|---|---|---|---|---|")
for m in methods:
    rs = list(by[m].values())
    ok = sum(r["exact_ok"] for r in rs)
    c = [by[m][s] for s in common]
    ex = st.mean(r["execution_s"] for r in c)
    cm = st.median(r["compute_s"] for r in c)
    mean = st.mean(r["compute_s"] for r in c)
    fb = sum(r.get("fallback", False) for r in rs)
    rx = f"{ex / ref[0]:.3f}" if ref else "-"
    rc = f"{cm / ref[1]:.3f}" if ref else "-"
    print(f"| {m} | {ok}/{len(rs)} ({100 * ok / max(len(rs), 1):.1f} %) | {ex:.3f} | {rx} | {cm:.3f} | {rc} | {mean:.3f} | {fb} |")
