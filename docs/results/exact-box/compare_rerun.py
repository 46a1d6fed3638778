"""Seed 12 before and after the wall-carving fix (7aee31b): exact-geometry successes per method,
and the means/medians over the picks both runs solve exactly.

Usage (from the repository root): python3 docs/results/exact-box/compare_rerun.py [NEW.jsonl]
"""
import json,statistics as st,sys
def load(f,methods):
    d={}
    for line in open(f):
        r=json.loads(line)
        if r['method'] in methods: d[(r['scene'],r['method'])]=r
    return d
old=load('docs/results/exact-box/bench_cuboid.jsonl',{'bomp-ff','bomp-cold','uod'})
old.update(load('docs/results/learned/bench.jsonl',{'bomp'}))
new=load(sys.argv[1] if len(sys.argv) > 1 else 'docs/results/exact-box/bench_rerun_2026-12-23.jsonl',{'bomp-ff','bomp-cold','uod','bomp'})
for m in ['bomp-ff','bomp-cold','bomp','uod']:
    ko=[k for k in old if k[1]==m]; kn=[k for k in new if k[1]==m]
    eo=sum(old[k]['exact_ok'] for k in ko); en=sum(new[k]['exact_ok'] for k in kn)
    common=[k for k in kn if k in old and old[k]['exact_ok'] and new[k]['exact_ok']]
    ex_o=[old[k]['execution_s'] for k in common]; ex_n=[new[k]['execution_s'] for k in common]
    co=[old[k]['compute_s'] for k in common]; cn=[new[k]['compute_s'] for k in common]
    print(f"{m}: old {eo}/{len(ko)} ({100*eo/max(1,len(ko)):.1f}%) new {en}/{len(kn)} ({100*en/max(1,len(kn)):.1f}%); common {len(common)}: exec mean {st.mean(ex_o):.3f} -> {st.mean(ex_n):.3f}; compute median {st.median(co):.3f} -> {st.median(cn):.3f}")
