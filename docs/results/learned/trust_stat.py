#!/usr/bin/env python3
"""Summary of the `bomp` rows of bench record files (JSON lines):

python3 docs/results/learned/trust_stat.py FILE.jsonl...

Prints the picks, exact-geometry successes, solved picks, compute median and mean, the mean
execution time of the exact successes, the fallbacks, and the QP solves per plan.
"""
import json,sys,statistics as st
for p in sys.argv[1:]:
    rs=[json.loads(l) for l in open(p)]
    rs=[r for r in rs if r["method"]=="bomp"]
    ok=[r for r in rs if r.get("exact_ok")]
    sol=[r for r in rs if r.get("success")]
    c=[r["compute_s"] for r in rs if r.get("compute_s") is not None]
    e=[r["execution_s"] for r in ok if r.get("execution_s")]
    fb=sum(1 for r in rs if r.get("fallback"))
    print(f"{p}: n={len(rs)} exact_ok={len(ok)} solved={len(sol)} med={st.median(c)*1e3:.1f}ms mean={st.mean(c)*1e3:.0f}ms exec={st.mean(e):.3f} fb={fb}")
    q=[r["qp_solves"] for r in rs if r.get("qp_solves") is not None]
    if q: print(f"   qp solves: median {st.median(q)} mean {st.mean(q):.1f} total {sum(q)}")
