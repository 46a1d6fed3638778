"""Per-pick comparison of two `bomp bench` runs that differ only in the QP backend.

Usage: python3 compare.py bench_clarabel.jsonl bench_riccati.jsonl
Prints, per method both runs have: picks, picks with the same status, exact-geometry successes,
motion times within 1 % on the picks both solve, the motion-time ratio, the compute medians and
means, and the median of the per-pick compute ratio (second run / first).
"""
import json,sys,statistics as st
def load(f):
    d={}
    for line in open(f):
        r=json.loads(line); d[(r['scene'],r['method'])]=r
    return d
c=load(sys.argv[1]); r=load(sys.argv[2])
methods=sorted({k[1] for k in c} & {k[1] for k in r})
for m in methods:
    ks=[k for k in c if k[1]==m and k in r]
    same_status=sum(c[k]['status']==r[k]['status'] for k in ks)
    succ_c=sum(c[k]['exact_ok'] for k in ks); succ_r=sum(r[k]['exact_ok'] for k in ks)
    both=[k for k in ks if c[k]['success'] and r[k]['success']]
    within=sum(abs(r[k]['execution_s']/c[k]['execution_s']-1)<=0.01 for k in both)
    ratio=[r[k]['execution_s']/c[k]['execution_s'] for k in both]
    cc=[c[k]['compute_s'] for k in both]; rc=[r[k]['compute_s'] for k in both]
    print(f"{m}: {len(ks)} picks; same status {same_status}; exact success clarabel {succ_c} riccati {succ_r}; both solved {len(both)}, motion within 1%: {within}; motion ratio mean {st.mean(ratio):.4f} median {st.median(ratio):.4f} min {min(ratio):.3f} max {max(ratio):.3f}")
    print(f"   compute median clarabel {st.median(cc):.3f} riccati {st.median(rc):.3f} (ratio {st.median(rc)/st.median(cc):.3f}); mean {st.mean(cc):.3f} vs {st.mean(rc):.3f}; per-pick ratio median {st.median(b/a for a,b in zip(cc,rc)):.3f}")
